//! Scoring: pose MSE/RMSE and type accuracy of a submission against a truth CSV.
