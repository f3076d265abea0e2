//! The soft vote: a group of sequences (one recording) gets the type whose summed keyframe
//! softmax is highest, and every member gets the group's answer, as in the report. The lidar's
//! size cue joins as a second voter worth `lidar_weight` keyframes ([`Vote`]), set on held-out
//! training data ([`learn_lidar_weight`]), so that a sequence the camera never resolves still
//! gets its best answer.

use mmuav_core::UavType;
use serde::{Deserialize, Serialize};

/// Class probabilities in [`UavType::index`] order.
pub type Probs = [f64; 4];

/// What decided a sequence's type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Evidence {
    /// Keyframes of the group (and the lidar cue, where present).
    Images,
    /// The lidar cue alone: no keyframe in the group.
    Lidar,
    /// Neither: the prior.
    Prior,
}

/// One sequence's ballots.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Ballots {
    /// Softmax of each keyframe.
    pub keyframes: Vec<Probs>,
    /// The lidar cue's probabilities, where it has any evidence.
    pub lidar: Option<Probs>,
}

/// A sequence's decision.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    pub uav: UavType,
    /// The group's summed score per type, normalised to sum 1.
    pub scores: Probs,
    pub evidence: Evidence,
    /// Keyframes that voted in the group.
    pub keyframes: usize,
}

/// The vote's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Vote {
    /// The lidar cue's weight, in keyframes.
    pub lidar_weight: f64,
    /// The answer without evidence.
    pub prior: UavType,
}

fn argmax(s: &Probs) -> UavType {
    let mut best = 0;
    for i in 1..4 {
        if s[i] > s[best] {
            best = i;
        }
    }
    UavType::ALL[best]
}

impl Vote {
    /// Decides every sequence: `groups[i]` is sequence i's group, `ballots[i]` its ballots.
    pub fn decide(&self, groups: &[usize], ballots: &[Ballots]) -> Vec<Decision> {
        let n = groups.len().min(ballots.len());
        let mut per_group: std::collections::BTreeMap<usize, (Probs, usize, bool)> =
            Default::default();
        for i in 0..n {
            let e = per_group.entry(groups[i]).or_insert(([0.0; 4], 0, false));
            for kf in &ballots[i].keyframes {
                for (s, p) in e.0.iter_mut().zip(kf) {
                    *s += p;
                }
                e.1 += 1;
            }
            if let Some(l) = &ballots[i].lidar {
                for (s, p) in e.0.iter_mut().zip(l) {
                    *s += self.lidar_weight * p;
                }
                e.2 = true;
            }
        }
        (0..n)
            .map(|i| {
                let (s, kfs, lidar) = per_group.get(&groups[i]).copied().unwrap_or_default();
                let total: f64 = s.iter().sum();
                let evidence = if kfs > 0 {
                    Evidence::Images
                } else if lidar && self.lidar_weight > 0.0 {
                    Evidence::Lidar
                } else {
                    Evidence::Prior
                };
                let (uav, scores) = if total > 0.0 && evidence != Evidence::Prior {
                    (argmax(&s), s.map(|v| v / total))
                } else {
                    let mut p = [0.0; 4];
                    p[usize::from(self.prior.index())] = 1.0;
                    (self.prior, p)
                };
                Decision {
                    uav,
                    scores,
                    evidence,
                    keyframes: kfs,
                }
            })
            .collect()
    }
}

/// The lidar weight that decides a labelled held-out set best: the highest accuracy over a
/// grid of weights (0 to 64 keyframes), ties broken by the higher mean log-score of the true
/// type, then by the smaller weight.
pub fn learn_lidar_weight(
    groups: &[usize],
    ballots: &[Ballots],
    truth: &[UavType],
    prior: UavType,
) -> f64 {
    let grid = [0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0];
    let mut best = (f64::NEG_INFINITY, f64::NEG_INFINITY, 0.0);
    for w in grid {
        let d = Vote {
            lidar_weight: w,
            prior,
        }
        .decide(groups, ballots);
        let n = d.len().min(truth.len()).max(1) as f64;
        let acc = d.iter().zip(truth).filter(|(d, t)| d.uav == **t).count() as f64 / n;
        let ll = d
            .iter()
            .zip(truth)
            .map(|(d, t)| d.scores[usize::from(t.index())].max(1e-6).ln())
            .sum::<f64>()
            / n;
        if acc > best.0 + 1e-12 || ((acc - best.0).abs() <= 1e-12 && ll > best.1 + 1e-12) {
            best = (acc, ll, w);
        }
    }
    best.2
}

#[cfg(test)]
mod tests {
    use super::*;

    const M: usize = 0; // Mavic 3
    const P: usize = 3; // Phantom 4

    fn one(c: usize, p: f64) -> Probs {
        let mut v = [(1.0 - p) / 3.0; 4];
        v[c] = p;
        v
    }

    #[test]
    fn the_group_sum_decides_every_member() {
        let ballots = vec![
            Ballots {
                keyframes: vec![one(M, 0.6), one(M, 0.7)],
                lidar: None,
            },
            Ballots {
                keyframes: vec![one(P, 0.9)],
                lidar: None,
            },
            Ballots::default(),
        ];
        let vote = Vote {
            lidar_weight: 1.0,
            prior: UavType::M300,
        };
        // All in one group: Mavic sums 1.3 + 0.033, Phantom 0.9 + 0.2: Mavic for all three.
        let d = vote.decide(&[0, 0, 0], &ballots);
        assert!(d
            .iter()
            .all(|d| d.uav == UavType::Mavic3 && d.keyframes == 3));
        assert!((d[0].scores.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // Apart: each its own; the empty one falls back to the prior.
        let d = vote.decide(&[0, 1, 2], &ballots);
        assert_eq!(d[0].uav, UavType::Mavic3);
        assert_eq!(d[1].uav, UavType::Phantom4);
        assert_eq!((d[2].uav, d[2].evidence), (UavType::M300, Evidence::Prior));
    }

    #[test]
    fn the_lidar_voter_fills_in_and_its_weight_is_learned() {
        // Sequence 0: images weakly say Mavic, lidar strongly (and rightly) Phantom.
        // Sequence 1: images rightly say Mavic, lidar wrongly Phantom but weakly.
        // Sequence 2: no images, lidar rightly M30.
        let ballots = vec![
            Ballots {
                keyframes: vec![one(M, 0.4)],
                lidar: Some(one(P, 0.95)),
            },
            Ballots {
                keyframes: vec![one(M, 0.9), one(M, 0.9)],
                lidar: Some(one(P, 0.5)),
            },
            Ballots {
                keyframes: vec![],
                lidar: Some(one(1, 0.6)),
            },
        ];
        let truth = [UavType::Phantom4, UavType::Mavic3, UavType::M30];
        let groups = [0, 1, 2];
        let w = learn_lidar_weight(&groups, &ballots, &truth, UavType::Mavic3);
        let d = Vote {
            lidar_weight: w,
            prior: UavType::Mavic3,
        }
        .decide(&groups, &ballots);
        // Needed: w * 0.95 > 0.4 + w * 0.0167 (w > 0.43) and 1.8 > w * 0.5 + 0.067 (w < 3.5).
        assert!(w > 0.43 && w < 3.5, "{w}");
        assert_eq!(d.iter().map(|d| d.uav).collect::<Vec<_>>(), truth.to_vec());
        assert_eq!(d[2].evidence, Evidence::Lidar);
    }
}
