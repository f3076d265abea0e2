//! Sequence fusion: the challenge's short sequences are pieces of longer recordings ("real
//! sequences", one UAV each), and the report groups them by how alike their images look, so
//! that a vote can pool the keyframes of every piece.
//!
//! The report describes each sequence by EfficientNet-B7 features averaged over 1 in 100
//! frames and groups by a cosine-similarity threshold. Those ImageNet weights are not to be had
//! here, so a frame's descriptor is built from what distinguishes one recording from another
//! (the sky's colours, the clouds' layout, the sun, the buildings and trees at the rim): the
//! mean colour of a coarse grid of cells in each view, and a coarse colour histogram
//! ([`frame_descriptor`]). A sequence's descriptor is the mean over its sampled frames.
//!
//! Descriptors are centred on the split's mean before the cosine, so that what every sequence
//! shares (the black rim outside the image circle, the common sky blue) does not make them all
//! alike. Groups come from average-linkage agglomeration: the two groups whose mean pairwise
//! similarity is highest merge while it reaches the threshold ([`group`]). The threshold is
//! chosen on a labelled split ([`learn_threshold`]) and the grouping is scored against the true
//! recordings where they are known ([`GroupingScore`]).

use std::collections::BTreeMap;

use image::RgbImage;
use mmuav_camera::Rig;
use mmuav_core::UavType;
use serde::{Deserialize, Serialize};

/// Cells per view, across and down.
pub const GRID: (u32, u32) = (8, 6);
/// Levels per colour channel of the histogram.
pub const HIST_LEVELS: usize = 4;
/// Every `STRIDE`-th pixel in each direction is read (the descriptor is coarse by design).
const STRIDE: u32 = 4;

/// The length of a descriptor for a rig with `views` cameras.
pub fn descriptor_len(views: usize) -> usize {
    views * (GRID.0 * GRID.1) as usize * 3 + HIST_LEVELS.pow(3)
}

/// The descriptor of one frame, whole or downscaled (the views are found by scaling the
/// rig's layout to the image's size). Colours are in [0, 1].
pub fn frame_descriptor(img: &RgbImage, rig: &Rig) -> Vec<f32> {
    let sx = f64::from(img.width()) / f64::from(rig.width.max(1));
    let sy = f64::from(img.height()) / f64::from(rig.height.max(1));
    let mut out = Vec::with_capacity(descriptor_len(rig.cameras.len()));
    let mut hist = vec![0f64; HIST_LEVELS.pow(3)];
    let mut hist_n = 0f64;
    for cam in &rig.cameras {
        let x0 = (f64::from(cam.offset_x) * sx) as u32;
        let w = ((f64::from(cam.width) * sx) as u32).max(1);
        let h = ((f64::from(cam.height) * sy) as u32).max(1);
        let mut sums = vec![[0f64; 4]; (GRID.0 * GRID.1) as usize];
        for y in (0..h.min(img.height())).step_by(STRIDE as usize) {
            let cy = (y * GRID.1 / h).min(GRID.1 - 1);
            for x in (0..w).step_by(STRIDE as usize) {
                let Some(p) = img.get_pixel_checked(x0 + x, y) else {
                    continue;
                };
                let cx = (x * GRID.0 / w).min(GRID.0 - 1);
                let cell = &mut sums[(cy * GRID.0 + cx) as usize];
                for c in 0..3 {
                    cell[c] += f64::from(p[c]) / 255.0;
                }
                cell[3] += 1.0;
                let bin = |v: u8| usize::from(v) * HIST_LEVELS / 256;
                hist[(bin(p[0]) * HIST_LEVELS + bin(p[1])) * HIST_LEVELS + bin(p[2])] += 1.0;
                hist_n += 1.0;
            }
        }
        for cell in sums {
            let n = cell[3].max(1.0);
            out.extend((0..3).map(|c| (cell[c] / n) as f32));
        }
    }
    out.extend(hist.iter().map(|v| (v / hist_n.max(1.0)) as f32));
    out
}

/// The mean of frame descriptors (a sequence's descriptor); `None` without frames or when
/// they differ in length.
pub fn mean_descriptor(frames: &[Vec<f32>]) -> Option<Vec<f32>> {
    let first = frames.first()?;
    if frames.iter().any(|f| f.len() != first.len()) {
        return None;
    }
    let n = frames.len() as f64;
    Some(
        (0..first.len())
            .map(|i| (frames.iter().map(|f| f64::from(f[i])).sum::<f64>() / n) as f32)
            .collect(),
    )
}

/// Pairwise cosine similarities of descriptors centred on their mean (row-major, n×n).
pub fn similarities(descs: &[Vec<f32>]) -> Vec<Vec<f64>> {
    let n = descs.len();
    let dim = descs.iter().map(Vec::len).min().unwrap_or(0);
    let mean: Vec<f64> = (0..dim)
        .map(|i| descs.iter().map(|d| f64::from(d[i])).sum::<f64>() / n.max(1) as f64)
        .collect();
    let centred: Vec<Vec<f64>> = descs
        .iter()
        .map(|d| (0..dim).map(|i| f64::from(d[i]) - mean[i]).collect())
        .collect();
    let norms: Vec<f64> = centred
        .iter()
        .map(|c| c.iter().map(|v| v * v).sum::<f64>().sqrt())
        .collect();
    (0..n)
        .map(|a| {
            (0..n)
                .map(|b| {
                    if a == b {
                        return 1.0;
                    }
                    let dot: f64 = centred[a].iter().zip(&centred[b]).map(|(x, y)| x * y).sum();
                    let den = norms[a] * norms[b];
                    if den > 0.0 {
                        dot / den
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect()
}

/// Groups by average linkage at `threshold` (cosine similarity): the group index of each
/// sequence, numbered in order of first member.
pub fn group(sim: &[Vec<f64>], threshold: f64) -> Vec<usize> {
    let n = sim.len();
    let mut groups: Vec<Vec<usize>> = (0..n).map(|i| vec![i]).collect();
    loop {
        let mut best: Option<(f64, usize, usize)> = None;
        for a in 0..groups.len() {
            for b in (a + 1)..groups.len() {
                let s = linkage(sim, &groups[a], &groups[b]);
                if s >= threshold && best.is_none_or(|(bs, _, _)| s > bs) {
                    best = Some((s, a, b));
                }
            }
        }
        let Some((_, a, b)) = best else {
            break;
        };
        let moved = groups.remove(b);
        groups[a].extend(moved);
    }
    let mut label = vec![0usize; n];
    let mut order: Vec<&Vec<usize>> = groups.iter().collect();
    order.sort_by_key(|g| g.iter().min().copied().unwrap_or(usize::MAX));
    for (k, g) in order.into_iter().enumerate() {
        for &i in g {
            label[i] = k;
        }
    }
    label
}

/// Mean similarity between the members of two groups.
fn linkage(sim: &[Vec<f64>], a: &[usize], b: &[usize]) -> f64 {
    let mut s = 0.0;
    for &i in a {
        for &j in b {
            s += sim[i][j];
        }
    }
    s / (a.len() * b.len()).max(1) as f64
}

/// How a grouping compares with the truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GroupingScore {
    /// Share of sequences whose group's most common true label is theirs.
    pub purity: f64,
    /// Share of sequences whose true group's most common found group is theirs.
    pub completeness: f64,
    /// Found groups.
    pub groups: usize,
}

/// Scores `found` against `truth` (any labels; equal labels are one true group).
pub fn score<T: Ord + Clone>(found: &[usize], truth: &[T]) -> GroupingScore {
    let n = found.len().min(truth.len());
    let purity = majority_share(&found[..n], &truth[..n]);
    let completeness = majority_share(&truth[..n], &found[..n]);
    let groups = found[..n]
        .iter()
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    GroupingScore {
        purity,
        completeness,
        groups,
    }
}

/// Σ over groups of `by` of the count of its most common `of` label, over n.
fn majority_share<A: Ord + Clone, B: Ord + Clone>(by: &[A], of: &[B]) -> f64 {
    let mut counts: BTreeMap<A, BTreeMap<B, usize>> = BTreeMap::new();
    for (a, b) in by.iter().zip(of) {
        *counts
            .entry(a.clone())
            .or_default()
            .entry(b.clone())
            .or_default() += 1;
    }
    let hit: usize = counts
        .values()
        .map(|m| m.values().copied().max().unwrap_or(0))
        .sum();
    hit as f64 / by.len().max(1) as f64
}

/// The threshold chosen on a labelled split, and what it gave there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Threshold {
    pub threshold: f64,
    /// The grouping's score against the true recordings (or the types, without them).
    pub score: GroupingScore,
    /// Whether true recordings were known (else the types were the truth).
    pub by_recordings: bool,
}

/// Candidate thresholds, from 1.0 down: a finer grid near the top, where groups form.
fn candidates() -> Vec<f64> {
    (0..=100).map(|k| 1.0 - f64::from(k) * 0.01).collect()
}

/// Chooses the threshold on a labelled split. With the true recordings, the one whose
/// grouping has the highest purity + completeness (ties: the higher threshold). Without
/// them, the lowest threshold at which no group mixes two types, raised by `margin` (a wrong
/// merge is the costly error).
pub fn learn_threshold(
    sim: &[Vec<f64>],
    types: &[UavType],
    recordings: Option<&[u64]>,
    margin: f64,
) -> Threshold {
    let mut best: Option<Threshold> = None;
    for t in candidates() {
        let found = group(sim, t);
        let th = match recordings {
            Some(rec) => {
                let s = score(&found, rec);
                let better = best.is_none_or(|b| {
                    s.purity + s.completeness > b.score.purity + b.score.completeness + 1e-12
                });
                if !better {
                    continue;
                }
                Threshold {
                    threshold: t,
                    score: s,
                    by_recordings: true,
                }
            }
            None => {
                let s = score(&found, types);
                if s.purity < 1.0 {
                    break;
                }
                Threshold {
                    threshold: t,
                    score: s,
                    by_recordings: false,
                }
            }
        };
        best = Some(th);
    }
    let mut out = best.unwrap_or(Threshold {
        threshold: 1.0,
        score: score(&(0..sim.len()).collect::<Vec<_>>(), types),
        by_recordings: recordings.is_some(),
    });
    if recordings.is_none() {
        out.threshold = (out.threshold + margin).min(1.0);
        out.score = score(&group(sim, out.threshold), types);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sim_of(rows: &[&[f64]]) -> Vec<Vec<f64>> {
        rows.iter().map(|r| r.to_vec()).collect()
    }

    #[test]
    fn average_linkage_merges_the_close_and_stops_at_the_threshold() {
        // 0-1 alike, 2-3 alike, the pairs apart.
        let s = sim_of(&[
            &[1.0, 0.9, 0.1, 0.0],
            &[0.9, 1.0, 0.0, 0.1],
            &[0.1, 0.0, 1.0, 0.8],
            &[0.0, 0.1, 0.8, 1.0],
        ]);
        assert_eq!(group(&s, 0.5), vec![0, 0, 1, 1]);
        assert_eq!(group(&s, 0.85), vec![0, 0, 1, 2]);
        assert_eq!(group(&s, 0.0), vec![0, 0, 0, 0], "mean link 0.05 >= 0");
        assert_eq!(group(&s, 0.95), vec![0, 1, 2, 3]);
    }

    #[test]
    fn purity_and_completeness_by_hand() {
        // Found {0,1,2} {3}; truth {0,1} {2,3}.
        let sc = score(&[0, 0, 0, 1], &['a', 'a', 'b', 'b']);
        // Purity: group 0 majority a (2), group 1 b (1): 3/4.
        assert!((sc.purity - 0.75).abs() < 1e-12);
        // Completeness: truth a all in group 0 (2), truth b split 1/1 (1): 3/4.
        assert!((sc.completeness - 0.75).abs() < 1e-12);
        assert_eq!(sc.groups, 2);
    }

    #[test]
    fn centred_cosine_separates_what_a_raw_cosine_would_not() {
        // All share a large constant part; the small parts tell two groups apart.
        let d = |a: f32, b: f32| vec![10.0, 10.0, a, b];
        let descs = vec![d(1.0, 0.0), d(0.9, 0.1), d(0.0, 1.0), d(0.1, 0.9)];
        let s = similarities(&descs);
        assert!(s[0][1] > 0.9 && s[0][2] < -0.5, "{s:?}");
        assert_eq!(group(&s, 0.5), vec![0, 0, 1, 1]);
    }

    #[test]
    fn threshold_from_types_never_mixes_them() {
        let s = sim_of(&[
            &[1.0, 0.9, 0.6, 0.0],
            &[0.9, 1.0, 0.6, 0.1],
            &[0.6, 0.6, 1.0, 0.2],
            &[0.0, 0.1, 0.2, 1.0],
        ]);
        let types = [
            UavType::Mavic3,
            UavType::Mavic3,
            UavType::M300,
            UavType::M300,
        ];
        let th = learn_threshold(&s, &types, None, 0.0);
        // 0.9 merges the Mavics; at 0.6 the M300 joins them: the lowest pure one is above 0.6.
        assert!(th.threshold > 0.6 && th.threshold <= 0.9, "{th:?}");
        assert_eq!(group(&s, th.threshold), vec![0, 0, 1, 2]);
        // With the true recordings {0,1,2} {3}, the best is the one that merges 2 as well.
        let th = learn_threshold(&s, &types, Some(&[7, 7, 7, 9]), 0.0);
        assert_eq!(group(&s, th.threshold), vec![0, 0, 0, 1], "{th:?}");
        assert!((th.score.purity - 1.0).abs() < 1e-12);
    }

    #[test]
    fn frame_descriptor_reads_each_view() {
        let rig = Rig::mmaud_default();
        // Left view red, right view blue, at a quarter size.
        let img = RgbImage::from_fn(640, 240, |x, _| {
            if x < 320 {
                image::Rgb([255, 0, 0])
            } else {
                image::Rgb([0, 0, 255])
            }
        });
        let d = frame_descriptor(&img, &rig);
        assert_eq!(d.len(), descriptor_len(2));
        let cells = (GRID.0 * GRID.1) as usize;
        assert_eq!(&d[0..3], &[1.0, 0.0, 0.0]);
        assert_eq!(&d[cells * 3..cells * 3 + 3], &[0.0, 0.0, 1.0]);
        // Histogram: half the samples in the top red bin, half in the top blue bin.
        let hist = &d[2 * cells * 3..];
        let top = HIST_LEVELS - 1;
        assert!((hist[top * HIST_LEVELS * HIST_LEVELS] - 0.5).abs() < 1e-6);
        assert!((hist[top] - 0.5).abs() < 1e-6);
    }
}
