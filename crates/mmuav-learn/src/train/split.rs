//! Train/validation splits of sample indices, drawn from the training run's RNG.

use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

/// Sample indices split into training and validation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Split {
    pub train: Vec<usize>,
    pub val: Vec<usize>,
}

/// Stratified split: each class (by `labels`) shuffled, `val_fraction` of it (rounded, at
/// least one left for training) held out; both parts sorted.
pub(crate) fn stratified(
    labels: &[bool],
    idx: Vec<usize>,
    val_fraction: f64,
    rng: &mut ChaCha8Rng,
) -> Split {
    let (mut pos, mut neg): (Vec<usize>, Vec<usize>) = idx.into_iter().partition(|&i| labels[i]);
    pos.shuffle(rng);
    neg.shuffle(rng);
    let mut train = Vec::new();
    let mut val = Vec::new();
    for class in [pos, neg] {
        let mut n_val = (class.len() as f64 * val_fraction).round() as usize;
        if n_val >= class.len() {
            n_val = class.len().saturating_sub(1);
        }
        val.extend_from_slice(&class[..n_val]);
        train.extend_from_slice(&class[n_val..]);
    }
    train.sort_unstable();
    val.sort_unstable();
    Split { train, val }
}

/// Plain split: `idx` shuffled, the first `val_fraction` of it (rounded, at least one left for
/// training) held out; both parts stay in shuffled order.
pub(crate) fn shuffled(mut idx: Vec<usize>, val_fraction: f64, rng: &mut ChaCha8Rng) -> Split {
    idx.shuffle(rng);
    let n_val =
        ((idx.len() as f64 * val_fraction).round() as usize).min(idx.len().saturating_sub(1));
    let train = idx.split_off(n_val);
    Split { train, val: idx }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn stratified_keeps_the_class_ratio_and_covers_everything() {
        let labels: Vec<bool> = (0..50).map(|i| i % 5 == 0).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let s = stratified(&labels, (0..50).collect(), 0.2, &mut rng);
        assert_eq!(s.val.iter().filter(|&&i| labels[i]).count(), 2);
        assert_eq!(s.val.len(), 10);
        let mut all = [s.train.clone(), s.val.clone()].concat();
        all.sort_unstable();
        assert_eq!(all, (0..50).collect::<Vec<_>>());
        assert!(s.train.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn shuffled_leaves_one_for_training() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let s = shuffled(vec![4, 5], 0.9, &mut rng);
        assert_eq!((s.train.len(), s.val.len()), (1, 1));
        let s = shuffled((0..10).collect(), 0.0, &mut rng);
        assert!(s.val.is_empty() && s.train.len() == 10);
    }
}
