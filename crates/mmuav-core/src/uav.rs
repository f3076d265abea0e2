//! The four UAV types of the challenge, with the one integer mapping used everywhere.
//!
//! The mapping is not officially documented; the dataset's own baseline code implies
//! 0 = Mavic 3, 1 = M30(T), 2 = M300, 3 = Phantom 4, and that is what is used here.

use std::fmt;

#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum UavType {
    Mavic3,
    M30,
    M300,
    Phantom4,
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("UAV class {0} is not one of 0..=3 (Mavic 3, M30, M300, Phantom 4)")]
pub struct UavTypeError(pub i64);

impl UavType {
    pub const ALL: [UavType; 4] = [
        UavType::Mavic3,
        UavType::M30,
        UavType::M300,
        UavType::Phantom4,
    ];

    /// The challenge's integer label.
    pub fn index(self) -> u8 {
        match self {
            UavType::Mavic3 => 0,
            UavType::M30 => 1,
            UavType::M300 => 2,
            UavType::Phantom4 => 3,
        }
    }

    pub fn from_index(i: i64) -> Result<Self, UavTypeError> {
        match i {
            0 => Ok(UavType::Mavic3),
            1 => Ok(UavType::M30),
            2 => Ok(UavType::M300),
            3 => Ok(UavType::Phantom4),
            other => Err(UavTypeError(other)),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            UavType::Mavic3 => "Mavic 3",
            UavType::M30 => "M30T",
            UavType::M300 => "M300",
            UavType::Phantom4 => "Phantom 4",
        }
    }

    /// Diagonal size without propellers, metres.
    pub fn diagonal_m(self) -> f64 {
        match self {
            UavType::Mavic3 => 0.38,
            UavType::M30 => 0.67,
            UavType::M300 => 0.90,
            UavType::Phantom4 => 0.35,
        }
    }
}

impl fmt::Display for UavType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_round_trip() {
        for t in UavType::ALL {
            assert_eq!(UavType::from_index(i64::from(t.index())).unwrap(), t);
        }
        assert!(UavType::from_index(4).is_err());
        assert!(UavType::from_index(-1).is_err());
    }
}
