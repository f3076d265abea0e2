//! Learned parts in candle: attention-LSTM cluster classifier, PointNet centre regressor, polynomial bias model.
