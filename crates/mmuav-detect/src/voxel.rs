//! Integer voxel keys and a fixed, deterministic hasher for the voxel and grid maps.
//!
//! A key packs three signed 21-bit cell indices into one `u64`. Points whose index does not fit
//! (more than about a million cells from the origin) or that are not finite have no key and are
//! skipped by every user of this module.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use mmuav_core::Point;

/// Largest absolute cell index that fits a key.
const LIMIT: i64 = (1 << 20) - 1;
const OFFSET: i64 = 1 << 20;
const MASK: u64 = (1 << 21) - 1;

/// Integer cell index of a point for a cubic cell of side `size` (`1 / size` given).
#[inline]
pub(crate) fn cell_of(p: &Point, inv_size: f64) -> Option<[i64; 3]> {
    Some([
        floor_index(p.x * inv_size)?,
        floor_index(p.y * inv_size)?,
        floor_index(p.z * inv_size)?,
    ])
}

/// `floor(v)` as an index within +-LIMIT, `None` outside (and for NaN). Hand-rolled: on the
/// baseline x86-64 target `f64::floor` is a libm call, which dominated the per-point cost.
#[inline]
pub(crate) fn floor_index(v: f64) -> Option<i64> {
    // NaN fails both comparisons.
    if v >= -(LIMIT as f64) && v <= LIMIT as f64 {
        let t = v as i64; // truncates toward zero
        Some(if (t as f64) > v { t - 1 } else { t })
    } else {
        None
    }
}

/// Packs a cell index (each component within +-LIMIT) into a key.
#[inline]
pub(crate) fn pack(c: [i64; 3]) -> u64 {
    let e = |v: i64| ((v + OFFSET) as u64) & MASK;
    (e(c[0]) << 42) | (e(c[1]) << 21) | e(c[2])
}

/// Inverse of [`pack`].
#[inline]
pub(crate) fn unpack(k: u64) -> [i64; 3] {
    let d = |v: u64| (v & MASK) as i64 - OFFSET;
    [d(k >> 42), d(k >> 21), d(k)]
}

/// The key of a cell shifted by `d`, `None` past the key range.
#[inline]
pub(crate) fn shifted(c: [i64; 3], d: [i64; 3]) -> Option<u64> {
    let n = [c[0] + d[0], c[1] + d[1], c[2] + d[2]];
    if n.iter().all(|v| v.abs() <= LIMIT) {
        Some(pack(n))
    } else {
        None
    }
}

/// The 26 neighbour offsets of a cell (the 3x3x3 block without the centre), in a fixed order.
pub(crate) const NEIGHBOURS_26: [[i64; 3]; 26] = {
    let mut out = [[0i64; 3]; 26];
    let mut n = 0;
    let mut i = 0;
    while i < 27 {
        let d = [
            (i / 9) as i64 - 1,
            ((i / 3) % 3) as i64 - 1,
            (i % 3) as i64 - 1,
        ];
        if !(d[0] == 0 && d[1] == 0 && d[2] == 0) {
            out[n] = d;
            n += 1;
        }
        i += 1;
    }
    out
};

/// A multiply-xorshift hasher for `u64` keys: fast, and the same on every run and machine.
#[derive(Default, Clone, Copy)]
pub(crate) struct KeyHasher(u64);

impl Hasher for KeyHasher {
    #[inline]
    fn finish(&self) -> u64 {
        let mut h = self.0;
        h ^= h >> 32;
        h = h.wrapping_mul(0xd6e8_feb8_6659_fd93);
        h ^= h >> 32;
        h
    }

    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = (self.0 ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3);
        }
    }

    #[inline]
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0 ^ v).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }
}

/// A hash map keyed by packed cell keys with the fixed hasher.
pub(crate) type KeyMap<V> = HashMap<u64, V, BuildHasherDefault<KeyHasher>>;

/// A new, empty [`KeyMap`] with room for `n` keys.
pub(crate) fn key_map<V>(n: usize) -> KeyMap<V> {
    HashMap::with_capacity_and_hasher(n, BuildHasherDefault::default())
}

/// A point that carries a measurement: finite and not the exact `(0,0,0)` padding row.
#[inline]
pub(crate) fn is_real(p: &Point) -> bool {
    p.x.is_finite()
        && p.y.is_finite()
        && p.z.is_finite()
        && !(p.x == 0.0 && p.y == 0.0 && p.z == 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pack_round_trip_and_limits() {
        for c in [
            [0, 0, 0],
            [-1, 2, -3],
            [LIMIT, -LIMIT, 17],
            [-LIMIT, LIMIT, -LIMIT],
        ] {
            assert_eq!(unpack(pack(c)), c);
        }
        assert_eq!(cell_of(&Point::new(0.5, -0.5, 1.99), 1.0), Some([0, -1, 1]));
        assert_eq!(cell_of(&Point::new(f64::NAN, 0.0, 0.0), 1.0), None);
        assert_eq!(cell_of(&Point::new(1e9, 0.0, 0.0), 1.0), None);
        assert_eq!(shifted([LIMIT, 0, 0], [1, 0, 0]), None);
        assert_eq!(NEIGHBOURS_26.len(), 26);
        assert!(NEIGHBOURS_26.iter().all(|d| d != &[0, 0, 0]));
    }
}
