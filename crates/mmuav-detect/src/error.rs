//! Errors of the detection stage: only invalid configurations; data problems (NaN points,
//! padding rows, empty frames) are skipped, never reported.

/// Why a detection step could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetectError {
    /// A configuration value is out of its valid range.
    #[error("invalid configuration: {field} = {value} ({why})")]
    InvalidConfig {
        field: &'static str,
        value: String,
        why: &'static str,
    },
}

impl DetectError {
    pub(crate) fn config(field: &'static str, value: impl ToString, why: &'static str) -> Self {
        DetectError::InvalidConfig {
            field,
            value: value.to_string(),
            why,
        }
    }
}

/// Checks that `v` is finite and strictly positive.
pub(crate) fn positive(field: &'static str, v: f64) -> Result<(), DetectError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(DetectError::config(field, v, "must be finite and > 0"))
    }
}

/// Checks that `v` is finite and not negative.
pub(crate) fn non_negative(field: &'static str, v: f64) -> Result<(), DetectError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(DetectError::config(field, v, "must be finite and >= 0"))
    }
}

/// Checks that `v` is within `0..=1`.
pub(crate) fn fraction(field: &'static str, v: f64) -> Result<(), DetectError> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(DetectError::config(field, v, "must be within 0..=1"))
    }
}
