//! The lidar cue to the UAV's type (the type stage's second voter, [`crate::vision`]): a
//! bigger airframe returns more lidar points at the same range (the cross-section drives the
//! returns), so `ln(points · range²)` of the confident UAV detections, per sensor, is a size
//! signature. Training stores each type's mean signature per sensor; a sequence gets the type
//! whose means are nearest (in units of the spread seen in training). Without evidence the
//! most common training type is the answer.

use std::collections::BTreeMap;

use mmuav_core::{Detection, Sensor, UavType};
use serde::{Deserialize, Serialize};

/// Mean and spread of the size signature of each type, per lidar.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TypeModel {
    /// The most common type in training (the answer without evidence).
    pub prior: Option<UavType>,
    /// (sensor short name, type index) -> (mean, std, samples).
    pub signatures: BTreeMap<String, BTreeMap<u8, (f64, f64, usize)>>,
}

/// One detection's size signature, if it is a lidar detection with points.
fn signature(d: &Detection) -> Option<f64> {
    let r2 = d.position.coords.norm_squared().max(1.0);
    (d.sensor.is_lidar() && d.n_points > 0).then(|| ((d.n_points as f64) * r2).ln())
}

/// Median signature per lidar of a set of detections (the UAV's).
fn medians(dets: &[Detection]) -> BTreeMap<&'static str, f64> {
    let mut out = BTreeMap::new();
    for m in Sensor::LIDARS {
        let mut v: Vec<f64> = dets
            .iter()
            .filter(|d| d.sensor == m)
            .filter_map(signature)
            .collect();
        if v.len() >= 3 {
            v.sort_by(f64::total_cmp);
            out.insert(m.short(), v[v.len() / 2]);
        }
    }
    out
}

impl TypeModel {
    /// From each training sequence's type and its UAV detections.
    pub fn fit(samples: &[(UavType, Vec<Detection>)]) -> Self {
        let mut counts: BTreeMap<u8, usize> = BTreeMap::new();
        let mut sig: BTreeMap<String, BTreeMap<u8, Vec<f64>>> = BTreeMap::new();
        for (t, dets) in samples {
            *counts.entry(t.index()).or_default() += 1;
            for (s, v) in medians(dets) {
                sig.entry(s.to_string())
                    .or_default()
                    .entry(t.index())
                    .or_default()
                    .push(v);
            }
        }
        let prior = counts
            .iter()
            .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
            .and_then(|(i, _)| UavType::from_index(i64::from(*i)).ok());
        let signatures = sig
            .into_iter()
            .map(|(s, per)| {
                let per = per
                    .into_iter()
                    .map(|(t, v)| {
                        let n = v.len() as f64;
                        let mean = v.iter().sum::<f64>() / n;
                        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
                        (t, (mean, var.sqrt(), v.len()))
                    })
                    .collect();
                (s, per)
            })
            .collect();
        Self { prior, signatures }
    }

    /// Each type's probability from the UAV detections (a softmax of minus half the
    /// signature cost, i.e. Gaussian likelihoods with one spread per sensor and a flat prior);
    /// `None` without evidence. This is the lidar cue's ballot in the type stage's vote.
    pub fn probabilities(&self, dets: &[Detection]) -> Option<[f64; 4]> {
        let costs = self.costs(dets);
        if costs.is_empty() {
            return None;
        }
        let best = costs.values().copied().fold(f64::INFINITY, f64::min);
        let mut p = [0.0; 4];
        for (t, c) in &costs {
            if let Some(slot) = p.get_mut(usize::from(*t)) {
                *slot = (-(c - best) / 2.0).exp();
            }
        }
        let sum: f64 = p.iter().sum();
        (sum > 0.0).then(|| p.map(|x| x / sum))
    }

    /// The signature cost of each type that every sensor with evidence has seen.
    fn costs(&self, dets: &[Detection]) -> BTreeMap<u8, f64> {
        let med = medians(dets);
        let mut cost: BTreeMap<u8, (f64, usize)> = BTreeMap::new();
        for (s, v) in &med {
            let Some(per) = self.signatures.get(*s) else {
                continue;
            };
            // One common spread per sensor keeps the comparison fair between types.
            let spread = per
                .values()
                .map(|(_, sd, _)| *sd)
                .fold(0.0, f64::max)
                .max(0.1);
            for (t, (mean, _, _)) in per {
                let e = cost.entry(*t).or_default();
                e.0 += ((v - mean) / spread).powi(2);
                e.1 += 1;
            }
        }
        let need = med.len().min(self.signatures.len()).max(1);
        cost.into_iter()
            .filter(|(_, (_, n))| *n == need)
            .map(|(t, (c, _))| (t, c))
            .collect()
    }

    /// The type of a sequence from its UAV detections.
    pub fn predict(&self, dets: &[Detection]) -> Option<UavType> {
        let best = self
            .costs(dets)
            .into_iter()
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
            .and_then(|(t, _)| UavType::from_index(i64::from(t)).ok());
        best.or(self.prior)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmuav_core::{Point, Timestamp};

    fn det(n: usize, r: f64) -> Detection {
        Detection {
            t: Timestamp::from_micros(0),
            position: Point::new(0.0, 0.0, r),
            sensor: Sensor::Avia,
            score: 1.0,
            n_points: n,
        }
    }

    #[test]
    fn bigger_returns_mean_bigger_type() {
        // Points scale with size / range²: M300 gives 4x the points of a Mavic at the same range.
        let small: Vec<Detection> = (0..10).map(|i| det(100, 2.0 + i as f64 * 0.1)).collect();
        let big: Vec<Detection> = (0..10).map(|i| det(400, 2.0 + i as f64 * 0.1)).collect();
        let far_big: Vec<Detection> = (0..10).map(|_| det(16, 20.0)).collect();
        let m = TypeModel::fit(&[
            (UavType::Mavic3, small.clone()),
            (UavType::M300, big.clone()),
            (UavType::M300, big.clone()),
        ]);
        assert_eq!(m.prior, Some(UavType::M300));
        assert_eq!(m.predict(&small), Some(UavType::Mavic3));
        assert_eq!(
            m.predict(&far_big),
            Some(UavType::M300),
            "16 points at 20 m is 1600/r²: big"
        );
        assert_eq!(
            m.predict(&[]),
            Some(UavType::M300),
            "no evidence: the prior"
        );
        let p = m.probabilities(&small).unwrap();
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(p[usize::from(UavType::Mavic3.index())] > p[usize::from(UavType::M300.index())]);
        assert_eq!(
            p[usize::from(UavType::M30.index())],
            0.0,
            "a type never seen has no say"
        );
        assert!(m.probabilities(&[]).is_none());
    }
}
