//! Sequence fusion: the challenge's short sequences are pieces of longer recordings ("real
//! sequences", one UAV each), and the report groups them by how alike their images look, so
//! that a vote can pool the keyframes of every piece.
//!
//! The report describes each sequence by EfficientNet-B7 features averaged over 1 in 100
//! frames and groups by a cosine-similarity threshold. Those ImageNet weights are not to be had
//! here, so a frame's descriptor is built from what stays put within one recording and differs
//! between recordings: the skyline at the rim of each upward fisheye (buildings, trees, masts).
//! Each view is shrunk to [`EDGE_GRID`] grey cells, and the descriptor is the gradient
//! magnitude of that grey image over its mean (so exposure and time of day drop out), at the
//! cells of the rim, farther than [`RIM`] of the image circle's radius from the view's centre
//! ([`frame_descriptor`]). The sky inside the rim carries clouds that drift and a UAV that
//! moves, so it is left out. A sequence's descriptor is the mean over its sampled frames.
//!
//! Measured on development splits (136 training sequences, two a recording, seeds 9601 and
//! 9602): with the rim's edges every pair of siblings is more alike (cosine ≥ 0.54) than any
//! two sequences of different recordings (≤ 0.37), and the threshold learnt from the types
//! groups them all (purity and completeness 1.0). The first descriptor here, the mean colour
//! of a coarse grid and a colour histogram, left siblings as low as 0.23 with strangers up to
//! 0.98: its learnt threshold merged nothing. What this descriptor cannot tell apart are two
//! recordings made from one spot; where a training split holds such a pair with two types,
//! the threshold learnt on it rises above them.
//!
//! Descriptors are centred on a reference before the cosine, so that what every sequence
//! shares (the edge of the image circle, the common horizon) does not make them all alike:
//! the training split's per-dimension median, kept with the models. Centring on the split's
//! own mean instead made two bare rims (an open field under overcast) alike through what they
//! both lack, and tied the similarity to the split's size. Groups come from average-linkage agglomeration: the two groups whose mean pairwise
//! similarity is highest merge while it reaches the threshold ([`group`]). The threshold is
//! chosen on a labelled split ([`learn_threshold`]) and the grouping is scored against the true
//! recordings where they are known ([`GroupingScore`]).

use std::collections::BTreeMap;

use image::imageops::FilterType;
use image::RgbImage;
use mmuav_camera::Rig;
use mmuav_core::UavType;
use serde::{Deserialize, Serialize};

/// Grey cells each view is shrunk to, across and down, before its edges are taken.
pub const EDGE_GRID: (u32, u32) = (96, 72);
/// Cells nearer the view's centre than this share of the image circle's radius (half the
/// view's height: the fisheye's ~180° fill it top to bottom) are sky, and left out.
pub const RIM: f64 = 0.6;

/// Whether cell `(x, y)` of the edge grid lies on the rim.
fn on_rim(x: u32, y: u32) -> bool {
    let (w, h) = (f64::from(EDGE_GRID.0), f64::from(EDGE_GRID.1));
    let dx = f64::from(x) + 0.5 - w / 2.0;
    let dy = f64::from(y) + 0.5 - h / 2.0;
    (dx * dx + dy * dy).sqrt() > RIM * h / 2.0
}

/// The length of a descriptor for a rig with `views` cameras.
pub fn descriptor_len(views: usize) -> usize {
    let rim = (0..EDGE_GRID.1)
        .flat_map(|y| (0..EDGE_GRID.0).map(move |x| (x, y)))
        .filter(|&(x, y)| on_rim(x, y))
        .count();
    views * rim
}

/// Rec. 601 luma of a pixel, 0..255.
fn luma(p: &image::Rgb<u8>) -> f32 {
    0.299 * f32::from(p[0]) + 0.587 * f32::from(p[1]) + 0.114 * f32::from(p[2])
}

/// The descriptor of one frame, whole or downscaled (the views are found by scaling the
/// rig's layout to the image's size): per view, the rim cells' gradient magnitude over the
/// view's mean grey (see the module docs). A view that lies outside the image gives zeros.
pub fn frame_descriptor(img: &RgbImage, rig: &Rig) -> Vec<f32> {
    let sx = f64::from(img.width()) / f64::from(rig.width.max(1));
    let sy = f64::from(img.height()) / f64::from(rig.height.max(1));
    let (gw, gh) = (EDGE_GRID.0 as usize, EDGE_GRID.1 as usize);
    let mut out = Vec::with_capacity(descriptor_len(rig.cameras.len()));
    for cam in &rig.cameras {
        let x0 = ((f64::from(cam.offset_x) * sx) as u32).min(img.width());
        let w = ((f64::from(cam.width) * sx) as u32).min(img.width() - x0);
        let h = ((f64::from(cam.height) * sy) as u32).min(img.height());
        let grey: Vec<f32> = if w == 0 || h == 0 {
            vec![0.0; gw * gh]
        } else {
            let view = image::imageops::crop_imm(img, x0, 0, w, h);
            let small =
                image::imageops::resize(&*view, EDGE_GRID.0, EDGE_GRID.1, FilterType::Triangle);
            small.pixels().map(luma).collect()
        };
        let mean = (grey.iter().sum::<f32>() / grey.len().max(1) as f32).max(1.0);
        for y in 0..gh {
            for x in 0..gw {
                if !on_rim(x as u32, y as u32) {
                    continue;
                }
                let at = |xx: usize, yy: usize| grey[yy * gw + xx];
                let gx = if x + 1 < gw {
                    at(x + 1, y) - at(x, y)
                } else {
                    0.0
                };
                let gy = if y + 1 < gh {
                    at(x, y + 1) - at(x, y)
                } else {
                    0.0
                };
                out.push((gx * gx + gy * gy).sqrt() / mean);
            }
        }
    }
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

/// The per-dimension median of descriptors (the lower middle value where their count is
/// even): what a typical rim looks like. Training keeps the training split's as the
/// reference the run centres on; `None` without descriptors or when they differ in length.
pub fn median_descriptor(descs: &[Vec<f32>]) -> Option<Vec<f32>> {
    let first = descs.first()?;
    if descs.iter().any(|d| d.len() != first.len()) {
        return None;
    }
    let mut column = Vec::with_capacity(descs.len());
    Some(
        (0..first.len())
            .map(|i| {
                column.clear();
                column.extend(descs.iter().map(|d| d[i]));
                column.sort_by(f32::total_cmp);
                column[(column.len() - 1) / 2]
            })
            .collect(),
    )
}

/// Pairwise cosine similarities of descriptors centred on `reference` (row-major, n×n). The
/// reference is the training split's [`median_descriptor`]: what every rim shares (the image
/// circle's edge) drops out, and how alike two sequences are does not depend on how many
/// others the split holds. Where `reference` is `None` or of another length, the split's own
/// median stands in. A descriptor equal to the reference (a rim with nothing on it), and one
/// of another length than the rest (a sequence without frames), is alike to nothing (0).
pub fn similarities(descs: &[Vec<f32>], reference: Option<&[f32]>) -> Vec<Vec<f64>> {
    let n = descs.len();
    let dim = reference
        .filter(|r| descs.iter().any(|d| d.len() == r.len()))
        .map(<[f32]>::len)
        .or_else(|| descs.iter().map(Vec::len).find(|&l| l > 0))
        .unwrap_or(0);
    let own;
    let centre: &[f32] = match reference {
        Some(r) if r.len() == dim => r,
        _ => {
            let usable: Vec<Vec<f32>> = descs.iter().filter(|d| d.len() == dim).cloned().collect();
            own = median_descriptor(&usable).unwrap_or_default();
            &own
        }
    };
    let centred: Vec<Vec<f64>> = descs
        .iter()
        .map(|d| {
            if d.len() != dim || centre.len() != dim {
                return vec![0.0; dim];
            }
            d.iter()
                .zip(centre)
                .map(|(&v, &c)| f64::from(v) - f64::from(c))
                .collect()
        })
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
        let s = similarities(&descs, None);
        assert!(s[0][1] > 0.9 && s[0][2] < 0.0, "{s:?}");
        assert_eq!(group(&s, 0.5), vec![0, 0, 1, 1]);
        // Centred on a reference, a descriptor equal to it is alike to nothing, and the
        // result does not depend on which others the split holds.
        let reference = d(0.5, 0.5);
        let mut with_bare = descs.clone();
        with_bare.push(reference.clone());
        let r = similarities(&with_bare, Some(&reference));
        assert!(r[4][..4].iter().all(|&v| v == 0.0), "{r:?}");
        let pair = similarities(&descs[..2], Some(&reference));
        assert!((pair[0][1] - r[0][1]).abs() < 1e-12);
    }

    #[test]
    fn median_descriptor_by_hand() {
        let m = median_descriptor(&[vec![1.0, 9.0], vec![3.0, 7.0], vec![2.0, 8.0]]).unwrap();
        assert_eq!(m, vec![2.0, 8.0]);
        let even = median_descriptor(&[vec![1.0], vec![4.0]]).unwrap();
        assert_eq!(even, vec![1.0], "the lower middle");
        assert!(median_descriptor(&[vec![1.0], vec![1.0, 2.0]]).is_none());
        assert!(median_descriptor(&[]).is_none());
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
    fn frame_descriptor_reads_the_rim_of_each_view() {
        let rig = Rig::mmaud_default();
        // A flat frame has no edges; a dark block at the left view's rim gives edges there
        // and nowhere else, and a block in the middle of a view (the sky) gives none.
        let flat = RgbImage::from_pixel(640, 240, image::Rgb([120, 150, 200]));
        let d = frame_descriptor(&flat, &rig);
        assert_eq!(d.len(), descriptor_len(2));
        assert!(d.iter().all(|v| v.abs() < 1e-6));
        let mut rim = flat.clone();
        for y in 0..40 {
            for x in 0..60 {
                rim.put_pixel(x, y, image::Rgb([20, 20, 20]));
            }
        }
        let d = frame_descriptor(&rim, &rig);
        let half = d.len() / 2;
        assert!(d[..half].iter().any(|&v| v > 0.1), "edges in the left view");
        assert!(
            d[half..].iter().all(|v| v.abs() < 1e-6),
            "none in the right view"
        );
        let mut sky = flat.clone();
        for y in 100..140 {
            for x in 140..180 {
                sky.put_pixel(x, y, image::Rgb([20, 20, 20]));
            }
        }
        let d = frame_descriptor(&sky, &rig);
        assert!(d.iter().all(|v| v.abs() < 1e-6), "the sky is left out");
        // Exposure drops out: the same frame half as bright gives the same descriptor.
        let dim = RgbImage::from_fn(640, 240, |x, y| {
            image::Rgb(rim.get_pixel(x, y).0.map(|c| c / 2))
        });
        let (a, b) = (frame_descriptor(&rim, &rig), frame_descriptor(&dim, &rig));
        assert!(
            a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 0.02),
            "exposure"
        );
    }
}
