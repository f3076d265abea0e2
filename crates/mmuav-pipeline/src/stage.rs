//! From candidates to detections: the classifier's probability (or 1 where the stage is off),
//! the centre (PointNet regression on lidar clusters, else the geometric mean), the bias
//! correction (lidar only), and the threshold. Radar candidates keep their centroid: their
//! error is the radar's noise, which the tracker models.

use mmuav_core::{Detection, Sensor};
use std::collections::BTreeMap;

use mmuav_detect::window::Candidate;
use mmuav_detect::ClusterSeq;

use crate::{PipelineConfig, PipelineError, PipelineModels};

/// Every candidate's detection, in candidate order, with its probability; `keep` says whether
/// it passed the threshold.
#[derive(Debug, Clone, Default)]
pub struct Scored {
    pub detections: Vec<Detection>,
    pub keep: Vec<bool>,
}

impl Scored {
    /// The detections `keep` marks, in order: what the tracker gets.
    pub fn kept(&self) -> Vec<Detection> {
        self.detections
            .iter()
            .zip(&self.keep)
            .filter(|(_, k)| **k)
            .map(|(d, _)| d.clone())
            .collect()
    }
}

pub fn score(
    cands: &[Candidate],
    cfg: &PipelineConfig,
    models: &PipelineModels,
) -> Result<Scored, PipelineError> {
    let set = models.for_config(cfg);
    let probs: Vec<f32> = match (&set.classifier, cfg.stages.classifier) {
        (Some(c), true) if !cands.is_empty() => {
            // A window serves several frames: its clusters' sequences repeat, one per frame.
            // Each distinct sequence is classified once.
            let (unique, of) = distinct_seqs(cands);
            let seqs: Vec<&ClusterSeq> = unique.iter().map(|&i| &cands[i].seq).collect();
            let p = c.predict_refs(&seqs)?;
            of.iter()
                .map(|&u| p.get(u).copied().unwrap_or(0.0))
                .collect()
        }
        _ => vec![1.0; cands.len()],
    };
    let lidar: Vec<usize> = (0..cands.len())
        .filter(|&i| cands[i].sensor.is_lidar())
        .collect();
    let mut probs = probs;
    if let Some(p) = cfg.radar_prior {
        // Radar clusters are one to a few returns: the lidar-trained classifier has little to
        // judge them by. Where the lidars saw something at the same place and time, the radar
        // return takes the lidar's verdict (a walker the Mid-360 saw and rejected is no UAV
        // for the radar either); elsewhere (beyond the lidars' reach) it goes to the tracker
        // with a neutral score, and M-of-N birth, gating and the track score sort it out.
        // Matching (`cfg.radar_match`): a lidar candidate within its time window and within
        // `base_m + per_m × range` of the radar candidate is the same object.
        let m = cfg.radar_match;
        let lidar_probs = probs.clone();
        let mut by_time = lidar.clone();
        by_time.sort_by_key(|&i| cands[i].t);
        for (c, q) in cands.iter().zip(probs.iter_mut()) {
            if c.sensor != Sensor::Radar {
                continue;
            }
            let reach = m.base_m + m.per_m * c.centroid.coords.norm();
            let from = by_time.partition_point(|&i| cands[i].t.since(c.t) < -m.window_us);
            let verdict = by_time[from..]
                .iter()
                .take_while(|&&i| cands[i].t.since(c.t) <= m.window_us)
                .filter(|&&i| (cands[i].centroid - c.centroid).norm() <= reach)
                .filter_map(|&i| lidar_probs.get(i).copied())
                .fold(None, |m: Option<f32>, v| Some(m.map_or(v, |m| m.max(v))));
            *q = verdict.unwrap_or(p);
        }
    }
    let mut positions: Vec<mmuav_core::Point> = cands.iter().map(|c| c.centroid).collect();
    if let (Some(reg), true) = (&set.centre, cfg.stages.centre) {
        // Only the candidates that pass the threshold need a centre.
        let todo: Vec<usize> = lidar
            .iter()
            .copied()
            .filter(|&i| probs.get(i).is_some_and(|p| *p >= cfg.threshold))
            .collect();
        let pts: Vec<&[mmuav_core::Point]> =
            todo.iter().map(|&i| cands[i].points.as_slice()).collect();
        for (i, c) in todo.iter().zip(reg.predict_centres(&pts)?) {
            if let (Some(c), Some(p)) = (c, positions.get_mut(*i)) {
                *p = c;
            }
        }
    }
    if let (Some(bias), true) = (&set.bias, cfg.stages.bias) {
        for &i in &lidar {
            if let Some(p) = positions.get_mut(i) {
                *p = bias.correct(*p);
            }
        }
    }
    let mut out = Scored::default();
    for ((c, p), prob) in cands.iter().zip(positions).zip(&probs) {
        out.detections.push(Detection {
            t: c.t,
            position: p,
            sensor: c.sensor,
            score: f64::from(*prob),
            n_points: c.points.len(),
        });
        out.keep.push(*prob >= cfg.keep_threshold(c.sensor));
    }
    Ok(out)
}

/// The distinct cluster sequences among the candidates: the indices of one representative each,
/// and for every candidate the position of its representative in that list.
fn distinct_seqs(cands: &[Candidate]) -> (Vec<usize>, Vec<usize>) {
    type Key = (u8, i64, usize, usize, u64);
    let key = |c: &Candidate| -> Key {
        let first = c.seq.all_points().next().map_or(0, |p| {
            p.x.to_bits() ^ p.y.to_bits().rotate_left(21) ^ p.z.to_bits().rotate_left(42)
        });
        let n: usize = c.seq.frames.iter().map(Vec::len).sum();
        (
            c.sensor as u8,
            c.seq.times.first().map_or(0, |t| t.micros()),
            c.seq.len(),
            n,
            first,
        )
    };
    let mut by_key: BTreeMap<Key, Vec<usize>> = BTreeMap::new();
    let mut unique = Vec::new();
    let mut of = Vec::with_capacity(cands.len());
    for (i, c) in cands.iter().enumerate() {
        let reps = by_key.entry(key(c)).or_default();
        let found = reps.iter().copied().find(|&u| {
            unique
                .get(u)
                .is_some_and(|&r: &usize| cands[r].seq == c.seq)
        });
        match found {
            Some(u) => of.push(u),
            None => {
                reps.push(unique.len());
                of.push(unique.len());
                unique.push(i);
            }
        }
    }
    (unique, of)
}
