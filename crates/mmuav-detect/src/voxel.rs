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

/// The occupied 26-neighbours of each of a set of distinct cell keys, as a flat list: those
/// of `keys[i]` are `ids[off[i]..off[i + 1]]` (indices into `keys`, in [`NEIGHBOURS_26`]
/// order), preceded by `i` itself when `self_first`.
///
/// No hashing: the keys are sorted once, and for each of the 9 `(dx, dy)` columns a cursor
/// walks the sorted keys (the shifted keys ascend with the keys), so each neighbour column
/// `z - 1..=z + 1` is a run of at most 3 consecutive keys.
pub(crate) fn neighbour_lists(keys: &[u64], self_first: bool) -> (Vec<u32>, Vec<u32>) {
    let n = keys.len();
    let mut pairs: Vec<(u64, u32)> = keys.iter().zip(0..n as u32).map(|(&k, i)| (k, i)).collect();
    pairs.sort_unstable();
    let order: Vec<u32> = pairs.iter().map(|&(_, i)| i).collect();
    let sorted: Vec<u64> = pairs.iter().map(|&(k, _)| k).collect();
    // Lists in sorted order first.
    let mut s_off: Vec<u32> = Vec::with_capacity(n + 1);
    let mut s_ids: Vec<u32> = Vec::with_capacity(n * 8);
    let mut cursor = [0usize; 9];
    for (pos, &key) in sorted.iter().enumerate() {
        s_off.push(s_ids.len() as u32);
        let c = unpack(key);
        let me = order.get(pos).copied().unwrap_or(0);
        if self_first {
            s_ids.push(me);
        }
        let z_lo = (c[2] - 1).max(-LIMIT);
        let z_hi = (c[2] + 1).min(LIMIT);
        for (col, cur) in cursor.iter_mut().enumerate() {
            let x = c[0] + col as i64 / 3 - 1;
            let y = c[1] + col as i64 % 3 - 1;
            if x.abs() > LIMIT || y.abs() > LIMIT {
                continue;
            }
            let lo = pack([x, y, z_lo]);
            let hi = pack([x, y, z_hi]);
            while sorted.get(*cur).is_some_and(|&k| k < lo) {
                *cur += 1;
            }
            let mut j = *cur;
            while let Some(&k) = sorted.get(j) {
                if k > hi {
                    break;
                }
                if k != key {
                    s_ids.push(order.get(j).copied().unwrap_or(0));
                }
                j += 1;
            }
        }
    }
    s_off.push(s_ids.len() as u32);
    // Re-index by key index.
    let mut pos_of = vec![0u32; n];
    for (pos, &i) in order.iter().enumerate() {
        if let Some(p) = pos_of.get_mut(i as usize) {
            *p = pos as u32;
        }
    }
    let mut off = Vec::with_capacity(n + 1);
    let mut ids = Vec::with_capacity(s_ids.len());
    for &pos in &pos_of {
        off.push(ids.len() as u32);
        let pos = pos as usize;
        if let (Some(&a), Some(&b)) = (s_off.get(pos), s_off.get(pos + 1)) {
            ids.extend_from_slice(s_ids.get(a as usize..b as usize).unwrap_or(&[]));
        }
    }
    off.push(ids.len() as u32);
    (off, ids)
}

/// An open-addressing (linear probing) table from packed cell keys to `u32` ids: one multiply
/// to hash, no tombstones (nothing is ever removed), and the same layout on every run. Faster
/// than the general [`KeyMap`] for the per-point and per-neighbour look-ups of the hot loops.
#[derive(Debug, Clone, Default)]
pub(crate) struct KeyTable {
    /// (key, id) per slot, key `EMPTY` where free (a key never equals it: keys use 63 bits);
    /// key and id side by side, so a probe touches one cache line.
    slots: Vec<(u64, u32)>,
    shift: u32,
    len: usize,
}

const EMPTY: u64 = u64::MAX;

impl KeyTable {
    /// An empty table with room for about `n` keys before it grows.
    pub(crate) fn with_capacity(n: usize) -> Self {
        let mut t = Self::default();
        t.reset(n);
        t
    }

    /// Empties the table, keeping room for about `n` keys.
    pub(crate) fn reset(&mut self, n: usize) {
        let cap = (n.max(8) * 4 / 3 + 1).next_power_of_two();
        self.slots.clear();
        self.slots.resize(cap, (EMPTY, 0));
        self.shift = 64 - cap.trailing_zeros();
        self.len = 0;
    }

    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    #[inline]
    fn slot(&self, key: u64) -> usize {
        let h = (key ^ (key >> 31)).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        (h >> self.shift) as usize
    }

    /// The id of `key`, if present.
    #[inline]
    pub(crate) fn get(&self, key: u64) -> Option<u32> {
        if self.slots.is_empty() {
            return None;
        }
        let mask = self.slots.len() - 1;
        let mut i = self.slot(key);
        loop {
            match self.slots.get(i) {
                Some(&(k, v)) if k == key => return Some(v),
                Some(&(k, _)) if k == EMPTY => return None,
                Some(_) => i = (i + 1) & mask,
                None => return None,
            }
        }
    }

    /// The id of `key`; inserts `val` for it first when absent.
    #[inline]
    pub(crate) fn get_or_insert(&mut self, key: u64, val: u32) -> u32 {
        // Load factor at most 3/4: small tables stay in cache; probes stay short.
        if (self.len + 1) * 4 > self.slots.len() * 3 {
            self.grow();
        }
        let mask = self.slots.len() - 1;
        let mut i = self.slot(key);
        loop {
            match self.slots.get_mut(i) {
                Some(&mut (k, v)) if k == key => return v,
                Some(s) if s.0 == EMPTY => {
                    *s = (key, val);
                    self.len += 1;
                    return val;
                }
                Some(_) => i = (i + 1) & mask,
                None => return val,
            }
        }
    }

    fn grow(&mut self) {
        let old = std::mem::take(&mut self.slots);
        self.reset(old.len().max(8));
        for (k, v) in old {
            if k != EMPTY {
                self.get_or_insert(k, v);
            }
        }
    }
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
        let mut t = KeyTable::with_capacity(2);
        for i in 0..1000u64 {
            let k = pack([i as i64 - 500, (i % 7) as i64, -(i as i64)]);
            assert_eq!(t.get(k), None);
            assert_eq!(t.get_or_insert(k, i as u32), i as u32);
            assert_eq!(t.get_or_insert(k, 0), i as u32);
        }
        assert_eq!(t.len(), 1000);
        // Neighbour lists equal the look-up of every offset.
        let cells: Vec<[i64; 3]> = (0..400)
            .map(|i: i64| [(i * 7) % 9 - 4, (i * 13) % 7 - 3, (i * 5) % 11 - 5])
            .chain([
                [LIMIT, LIMIT, LIMIT],
                [-LIMIT, -LIMIT, -LIMIT],
                [LIMIT, 0, -LIMIT],
            ])
            .collect();
        let mut keys: Vec<u64> = cells.iter().map(|&c| pack(c)).collect();
        keys.sort_unstable();
        keys.dedup();
        keys.reverse();
        for self_first in [false, true] {
            let (off, ids) = neighbour_lists(&keys, self_first);
            for (i, &k) in keys.iter().enumerate() {
                let mut want: Vec<u32> = Vec::new();
                if self_first {
                    want.push(i as u32);
                }
                for d in NEIGHBOURS_26.iter() {
                    if let Some(nk) = shifted(unpack(k), *d) {
                        if let Some(j) = keys.iter().position(|&x| x == nk) {
                            want.push(j as u32);
                        }
                    }
                }
                assert_eq!(&ids[off[i] as usize..off[i + 1] as usize], &want[..]);
            }
        }
        assert_eq!(t.get(pack([-500, 0, 0])), Some(0));
        assert_eq!(t.get(pack([9999, 0, 0])), None);
        assert!(NEIGHBOURS_26.iter().all(|d| d != &[0, 0, 0]));
    }
}
