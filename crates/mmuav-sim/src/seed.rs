//! Seeding: every sequence, every component of a sequence (scene, flight, clutter, each sensor)
//! and every frame gets its own `ChaCha8Rng`, derived from the master seed by a fixed mixing
//! function. A sequence therefore does not depend on how many others are generated, on their
//! order or on the number of threads.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The dataset splits.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    Train,
    Val,
    Test,
}

impl Split {
    pub const ALL: [Split; 3] = [Split::Train, Split::Val, Split::Test];

    /// Folder name.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }

    /// Whether the sequence folders carry `ground_truth/` and `class/`.
    pub fn has_labels(self) -> bool {
        matches!(self, Split::Train)
    }
}

impl std::fmt::Display for Split {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// SplitMix64 finaliser: a fixed, well-mixing bijection of u64.
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// FNV-1a of a tag (stable across platforms and Rust versions, unlike `Hash`).
pub fn fnv1a(s: &str) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    for b in s.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    h
}

/// The seed of sequence `index` (0-based) of `split`.
pub fn sequence_seed(seed: u64, split: Split, index: usize) -> u64 {
    let a = splitmix64(seed ^ fnv1a(split.name()));
    splitmix64(a ^ splitmix64((index as u64).wrapping_add(0x5EED_0000_0001)))
}

/// The seed of one component (`tag`) of a sequence.
pub fn stream_seed(sequence_seed: u64, tag: &str) -> u64 {
    splitmix64(sequence_seed ^ fnv1a(tag))
}

/// Sub-seed `k` of a stream (`k` = 0 is the stream itself), e.g. the k-th redraw of a
/// sequence's flight.
pub fn sub_seed(stream_seed: u64, k: u64) -> u64 {
    if k == 0 {
        stream_seed
    } else {
        splitmix64(stream_seed ^ splitmix64(k.wrapping_add(0x5EED_0000_F00D)))
    }
}

/// A generator for one component.
pub fn rng(stream_seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(stream_seed)
}

/// A generator for frame `k` of one component: an independent ChaCha stream.
pub fn frame_rng(stream_seed: u64, k: usize) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(stream_seed);
    r.set_stream(k as u64);
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn seeds_differ_by_split_index_and_master() {
        let a = sequence_seed(1, Split::Train, 0);
        assert_ne!(a, sequence_seed(1, Split::Train, 1));
        assert_ne!(a, sequence_seed(1, Split::Val, 0));
        assert_ne!(a, sequence_seed(2, Split::Train, 0));
        assert_eq!(a, sequence_seed(1, Split::Train, 0));
    }

    #[test]
    fn frame_streams_are_independent() {
        let s = stream_seed(7, "mid360");
        let x: u64 = frame_rng(s, 0).random();
        let y: u64 = frame_rng(s, 1).random();
        assert_ne!(x, y);
        assert_eq!(x, frame_rng(s, 0).random::<u64>());
    }
}
