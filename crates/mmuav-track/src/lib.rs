//! Multi-object tracking after Stone Soup: predictor, updater, hypothesiser, associator, initiator, deleter.
