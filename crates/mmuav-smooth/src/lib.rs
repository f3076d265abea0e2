//! Offline trajectory completion and smoothing: AR(3) completion, smoothing B-splines (splrep parity), interpolation.
