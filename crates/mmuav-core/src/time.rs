//! Time as an integer number of microseconds since the Unix epoch.
//!
//! The dataset names every file by its ROS time in seconds with six decimals
//! (`1706255621.600227`). Those stems are parsed digit by digit into an `i64`: no float ever
//! touches a timestamp, so a round trip stem -> `Timestamp` -> stem is exact.

use std::fmt;
use std::str::FromStr;

/// Microseconds since the Unix epoch.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
pub struct Timestamp(i64);

/// Why a text is not a timestamp.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TimestampError {
    #[error("empty timestamp")]
    Empty,
    #[error("timestamp {0:?} is not of the form SECONDS[.FRACTION] with digits only")]
    NotDecimal(String),
    #[error("timestamp {0:?} has more than 6 decimals")]
    TooPrecise(String),
    #[error("timestamp {0:?} is out of range")]
    OutOfRange(String),
}

impl Timestamp {
    /// Microseconds in one second.
    pub const PER_SEC: i64 = 1_000_000;

    pub const fn from_micros(us: i64) -> Self {
        Self(us)
    }

    pub const fn micros(self) -> i64 {
        self.0
    }

    /// Seconds as a float, for arithmetic only (never for identity or formatting).
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 / Self::PER_SEC as f64
    }

    /// Signed difference `self - earlier` in microseconds.
    pub fn since(self, earlier: Timestamp) -> i64 {
        self.0 - earlier.0
    }

    /// Signed difference `self - earlier` in seconds (a float, for kinematics).
    pub fn secs_since(self, earlier: Timestamp) -> f64 {
        self.since(earlier) as f64 / Self::PER_SEC as f64
    }

    pub const fn offset(self, us: i64) -> Self {
        Self(self.0 + us)
    }

    /// Parses `SECONDS[.FRACTION]` with at most 6 decimals exactly. A shorter fraction is
    /// padded with zeros (`.71419` is `.714190`), which is how float-printed stems lost digits.
    pub fn parse(text: &str) -> Result<Self, TimestampError> {
        let s = text.trim();
        if s.is_empty() {
            return Err(TimestampError::Empty);
        }
        let (neg, body) = match s.strip_prefix('-') {
            Some(rest) => (true, rest),
            None => (false, s),
        };
        let (int_part, frac_part) = match body.split_once('.') {
            Some((i, f)) => (i, f),
            None => (body, ""),
        };
        let digits = |p: &str| p.bytes().all(|b| b.is_ascii_digit());
        if int_part.is_empty() || !digits(int_part) || !digits(frac_part) {
            return Err(TimestampError::NotDecimal(text.to_string()));
        }
        if frac_part.len() > 6 {
            return Err(TimestampError::TooPrecise(text.to_string()));
        }
        let range = || TimestampError::OutOfRange(text.to_string());
        let secs: i64 = int_part.parse().map_err(|_| range())?;
        let mut frac: i64 = 0;
        for b in frac_part.bytes() {
            frac = frac * 10 + i64::from(b - b'0');
        }
        for _ in frac_part.len()..6 {
            frac *= 10;
        }
        let us = secs
            .checked_mul(Self::PER_SEC)
            .and_then(|v| v.checked_add(frac))
            .ok_or_else(range)?;
        Ok(Self(if neg { -us } else { us }))
    }

    /// Number of decimals the text carried (for tolerant matching of third-party stems).
    pub fn decimals_in(text: &str) -> usize {
        text.trim().split_once('.').map_or(0, |(_, f)| f.len())
    }
}

impl FromStr for Timestamp {
    type Err = TimestampError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

impl fmt::Display for Timestamp {
    /// Seconds with exactly six decimals, the dataset's stem format.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let sign = if self.0 < 0 { "-" } else { "" };
        let a = self.0.unsigned_abs();
        write!(f, "{sign}{}.{:06}", a / 1_000_000, a % 1_000_000)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_stems_exactly() {
        let t = Timestamp::parse("1706255621.600227").unwrap();
        assert_eq!(t.micros(), 1_706_255_621_600_227);
        assert_eq!(t.to_string(), "1706255621.600227");
    }

    #[test]
    fn pads_lost_trailing_zeros() {
        assert_eq!(
            Timestamp::parse("1706255621.71419").unwrap().micros(),
            1_706_255_621_714_190
        );
        assert_eq!(Timestamp::parse("12").unwrap().micros(), 12_000_000);
        assert_eq!(Timestamp::parse("12.5").unwrap().to_string(), "12.500000");
    }

    #[test]
    fn rejects_non_decimal() {
        for bad in [
            "",
            "abc",
            "1.2.3",
            "1e9",
            "1706255621.6002271",
            ".5",
            "12.-5",
            "1 2",
        ] {
            assert!(Timestamp::parse(bad).is_err(), "{bad:?} should be rejected");
        }
        assert!(matches!(
            Timestamp::parse("99999999999999999999"),
            Err(TimestampError::OutOfRange(_))
        ));
    }

    #[test]
    fn negative_and_differences() {
        let a = Timestamp::parse("-1.5").unwrap();
        assert_eq!(a.micros(), -1_500_000);
        assert_eq!(a.to_string(), "-1.500000");
        let b = Timestamp::from_micros(500_000);
        assert_eq!(b.since(a), 2_000_000);
        assert!((b.secs_since(a) - 2.0).abs() < 1e-12);
    }
}
