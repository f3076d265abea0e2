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
    /// The value does not fit in `i64` microseconds (about ±292 000 years around 1970).
    #[error("timestamp {0:?} is out of range (it does not fit in i64 microseconds)")]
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

    /// Signed difference `self - earlier` in microseconds, saturated at `i64::MIN`/`i64::MAX`
    /// where it does not fit (timestamps more than ~292 000 years apart): such a gap compares
    /// beyond every tolerance, it never wraps round to a small one. See
    /// [`Timestamp::checked_since`] where the exact value matters.
    pub const fn since(self, earlier: Timestamp) -> i64 {
        self.0.saturating_sub(earlier.0)
    }

    /// Signed difference `self - earlier` in microseconds; `None` where it does not fit in
    /// `i64`.
    pub const fn checked_since(self, earlier: Timestamp) -> Option<i64> {
        self.0.checked_sub(earlier.0)
    }

    /// Distance between two timestamps in microseconds; always exact (`u64` holds every
    /// difference of two `i64`).
    pub const fn abs_diff(self, other: Timestamp) -> u64 {
        self.0.abs_diff(other.0)
    }

    /// Signed difference `self - earlier` in seconds (a float, for kinematics). Exact in
    /// integers before the one rounding to `f64`, so also right where [`Timestamp::since`]
    /// saturates.
    pub fn secs_since(self, earlier: Timestamp) -> f64 {
        (i128::from(self.0) - i128::from(earlier.0)) as f64 / Self::PER_SEC as f64
    }

    /// `self` moved by `us` microseconds, saturated at the ends of the range.
    pub const fn offset(self, us: i64) -> Self {
        Self(self.0.saturating_add(us))
    }

    /// `self` moved by `us` microseconds; `None` where the result does not fit.
    pub const fn checked_offset(self, us: i64) -> Option<Self> {
        match self.0.checked_add(us) {
            Some(v) => Some(Self(v)),
            None => None,
        }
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
        // In i128, so that `i64::MIN` µs (whose magnitude exceeds `i64::MAX`) parses too.
        let us = i128::from(secs) * i128::from(Self::PER_SEC) + i128::from(frac);
        let us = if neg { -us } else { us };
        i64::try_from(us).map(Self).map_err(|_| range())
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
        assert_eq!(b.checked_since(a), Some(2_000_000));
        assert_eq!(a.abs_diff(b), 2_000_000);
        assert_eq!(a.offset(2_000_000), b);
    }

    #[test]
    fn far_apart_times_never_wrap() {
        let lo = Timestamp::parse("-9223372036854.775807").unwrap();
        let hi = Timestamp::parse("9223372036854.775807").unwrap();
        assert_eq!(hi.micros(), i64::MAX);
        assert_eq!(lo.micros(), -i64::MAX);
        // The true difference is 2^64 - 2 µs: no i64 holds it.
        assert_eq!(hi.checked_since(lo), None);
        assert_eq!(lo.checked_since(hi), None);
        assert_eq!(hi.since(lo), i64::MAX);
        assert_eq!(lo.since(hi), i64::MIN);
        assert_eq!(lo.abs_diff(hi), u64::MAX - 1);
        // 18 446 744 073 709.551614 s, to f64 precision.
        let secs = hi.secs_since(lo);
        assert!((secs - 18_446_744_073_709.55).abs() < 0.01, "{secs}");
        assert!((lo.secs_since(hi) + secs).abs() < 1e-9);
        assert_eq!(hi.offset(1).micros(), i64::MAX);
        assert_eq!(lo.offset(i64::MIN).micros(), i64::MIN);
        assert_eq!(hi.checked_offset(1), None);
        assert_eq!(
            hi.checked_offset(-1).map(|t| t.micros()),
            Some(i64::MAX - 1)
        );
    }

    #[test]
    fn range_ends_parse_and_overflow_is_named() {
        let min = Timestamp::parse("-9223372036854.775808").unwrap();
        assert_eq!(min.micros(), i64::MIN);
        assert_eq!(min.to_string(), "-9223372036854.775808");
        assert_eq!(
            Timestamp::from_micros(i64::MAX).to_string(),
            "9223372036854.775807"
        );
        for over in [
            "9223372036854.775808",
            "-9223372036854.775809",
            "9223372036855",
            "9223372036854775807",
            "-99999999999999999999.5",
        ] {
            assert_eq!(
                Timestamp::parse(over),
                Err(TimestampError::OutOfRange(over.to_string())),
                "{over}"
            );
        }
        let msg = Timestamp::parse("9223372036855").unwrap_err().to_string();
        assert!(
            msg.contains("9223372036855") && msg.contains("out of range"),
            "{msg}"
        );
    }
}
