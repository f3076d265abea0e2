//! The oracle: what a step's answer would score if the association were perfect.
//!
//! The same sequence's scored detections (centre and bias correction included) go through the
//! same step's tracker, picker, finish, extrapolation and query times
//! ([`crate::run::finish_scored`]), but which of them are kept is no longer the classifier's
//! verdict: a detection is kept iff it lies within a radius of the truth at its time
//! ([`keep_mask`]). So the oracle's MSE bounds what a better classifier could bring; what is
//! left between it and zero is lost in detection (no detection near the UAV) or in the finish
//! (tracker, completion, extrapolation). Detection and scoring run once: the oracle re-finishes
//! the detections of the step's own [`SequenceResult`]. The kept detections alone go on, each
//! with the score 1: a detection of the UAV that the classifier doubted would otherwise start
//! no track (the birth threshold reads the score), and the last-resort pass would track the
//! rest (until stop 20 both held, so a UAV the classifier doubted throughout failed the oracle
//! too).
//!
//! The corrected position is what is compared: candidates the classifier rejected carry no
//! PointNet centre (only those that pass the threshold get one, [`crate::stage::score`]), so
//! they are judged at their centroid, as the tracker would see them.

use mmuav_core::Detection;
use mmuav_detect::GroundMap;

use crate::label::{LabelRadius, Truth};
use crate::run::finish_scored;
use crate::stage::Scored;
use crate::{PipelineConfig, PipelineError, PipelineModels, SequenceResult};

/// For each detection, whether it lies within `radius` of the truth at its time (never where
/// the truth has no position: outside its span or inside a gap).
pub fn keep_mask(detections: &[Detection], truth: &Truth, radius: &LabelRadius) -> Vec<bool> {
    detections
        .iter()
        .map(|d| {
            truth
                .at(d.t)
                .is_some_and(|tp| radius.contains(d.sensor, &tp, &d.position))
        })
        .collect()
}

/// The oracle's answer for `result`, the step's own answer for a sequence (`cfg` and `models`
/// are the step's, `ground` the one its detection estimated): its detections, kept by
/// [`keep_mask`], finished again.
pub fn answer(
    result: &SequenceResult,
    ground: Option<&GroundMap>,
    truth: &Truth,
    radius: &LabelRadius,
    cfg: &PipelineConfig,
    models: &PipelineModels,
) -> Result<SequenceResult, PipelineError> {
    // The true association: the UAV's detections alone, each vouched for (a detection the
    // classifier doubted would start no track, and the last-resort pass would see the rest).
    let keep = keep_mask(&result.detections, truth, radius);
    let detections: Vec<Detection> = result
        .detections
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(d, _)| Detection {
            score: 1.0,
            ..d.clone()
        })
        .collect();
    let scored = Scored {
        keep: vec![true; detections.len()],
        detections,
    };
    finish_scored(&result.name, scored, ground, &result.queries, cfg, models)
        .map_err(|e| e.in_sequence(&result.name))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmuav_core::{Point, Sensor, Stamped, Timestamp};

    fn det(us: i64, x: f64, y: f64, sensor: Sensor) -> Detection {
        Detection {
            t: Timestamp::from_micros(us),
            position: Point::new(x, y, 0.0),
            sensor,
            score: 0.0,
            n_points: 3,
        }
    }

    #[test]
    fn keeps_exactly_the_detections_near_the_truth_at_their_time() {
        // The UAV at (t / 100 ms) m along x, sampled at 0, 100, 200 ms, then after a 1 s gap.
        let s = |us: i64, x: f64| Stamped::new(Timestamp::from_micros(us), Point::new(x, 0.0, 0.0));
        let truth = Truth::new(
            vec![
                s(0, 0.0),
                s(100_000, 1.0),
                s(200_000, 2.0),
                s(1_200_000, 12.0),
            ],
            500_000,
        );
        let dets = [
            det(50_000, 0.5, 1.5, Sensor::Lidar360), // 1.5 m off the interpolated truth: kept
            det(50_000, 0.5, 1.6, Sensor::Avia),     // 1.6 m: not
            det(100_000, 1.0, 0.0, Sensor::Radar),   // on it, score 0 and all: kept
            det(150_000, -0.5, 0.0, Sensor::Lidar360), // 2 m behind
            det(700_000, 7.0, 0.0, Sensor::Lidar360), // inside the gap: no truth, not kept
            det(1_200_000, 12.0, 1.0, Sensor::Avia), // the last sample: kept
            det(1_300_000, 12.0, 0.0, Sensor::Avia), // after the truth
        ];
        let r = |metres: f64| LabelRadius {
            metres,
            radar_fraction: 0.08,
        };
        assert_eq!(
            keep_mask(&dets, &truth, &r(1.5)),
            [true, false, true, false, false, true, false]
        );
        // The radius is the oracle's: a wider one takes the 1.6 m one too.
        assert_eq!(
            keep_mask(&dets, &truth, &r(1.7)),
            [true, true, true, false, false, true, false]
        );
        assert!(keep_mask(&dets, &Truth::default(), &r(1.5))
            .iter()
            .all(|k| !k));
    }

    #[test]
    fn a_far_radar_return_is_kept_within_its_share_of_the_range() {
        // The UAV 100 m out: the radar's radius is 8 m there, a lidar's stays 1.5 m.
        let truth = Truth::new(
            vec![Stamped::new(
                Timestamp::from_micros(0),
                Point::new(100.0, 0.0, 0.0),
            )],
            500_000,
        );
        let r = LabelRadius {
            metres: 1.5,
            radar_fraction: 0.08,
        };
        let dets = [
            det(0, 100.0, 7.9, Sensor::Radar),
            det(0, 100.0, 8.1, Sensor::Radar),
            det(0, 100.0, 1.6, Sensor::Avia),
        ];
        assert_eq!(keep_mask(&dets, &truth, &r), [true, false, false]);
    }
}
