//! Dynamic point analysis: window accumulation, background suppression, DBSCAN clustering, cluster features.
