//! From candidates to detections: the classifier's probability (or 1 where the stage is off),
//! the centre (PointNet regression on lidar clusters, else the geometric mean), the bias
//! correction (lidar only), and the threshold. Radar candidates keep their centroid: their
//! error is the radar's noise, which the tracker models.

use mmuav_core::{Detection, Modality};
use mmuav_detect::window::Candidate;

use crate::{PipelineConfig, PipelineError, PipelineModels};

/// Every candidate's detection, in candidate order, with its probability; `keep` says whether
/// it passed the threshold.
#[derive(Debug, Clone, Default)]
pub struct Scored {
    pub detections: Vec<Detection>,
    pub keep: Vec<bool>,
}

fn is_lidar(m: Modality) -> bool {
    matches!(m, Modality::Lidar360 | Modality::Avia)
}

pub fn score(cands: &[Candidate], cfg: &PipelineConfig, models: &PipelineModels) -> Result<Scored, PipelineError> {
    let set = models.for_config(cfg);
    let probs: Vec<f32> = match (&set.classifier, cfg.stages.classifier) {
        (Some(c), true) if !cands.is_empty() => {
            let seqs: Vec<&mmuav_detect::ClusterSeq> = cands.iter().map(|c| &c.seq).collect();
            c.predict_refs(&seqs)?
        }
        _ => vec![1.0; cands.len()],
    };
    let lidar: Vec<usize> = (0..cands.len()).filter(|&i| is_lidar(cands[i].sensor)).collect();
    let mut positions: Vec<mmuav_core::Point> = cands.iter().map(|c| c.centroid).collect();
    if let (Some(reg), true) = (&set.centre, cfg.stages.centre) {
        // Only the candidates that pass the threshold need a centre.
        let todo: Vec<usize> = lidar.iter().copied().filter(|&i| probs.get(i).is_some_and(|p| *p >= cfg.threshold)).collect();
        let pts: Vec<&[mmuav_core::Point]> = todo.iter().map(|&i| cands[i].points.as_slice()).collect();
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
        out.detections.push(Detection { t: c.t, position: p, sensor: c.sensor, score: f64::from(*prob), n_points: c.points.len() });
        out.keep.push(*prob >= cfg.threshold);
    }
    Ok(out)
}
