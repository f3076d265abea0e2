//! Plots and a self-contained HTML report of trajectories, detections and scores.
