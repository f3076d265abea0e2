//! Step 3 of the public code: the processed Avia and Mid-360 frames merged by time, and one
//! DBSCAN over all their points.
//!
//! Frames are merged by stem and sorted by time; a stem both sensors have gets both point sets
//! (the public code's dictionary merge would keep only the Mid-360's; real stems never
//! coincide to the microsecond, so the two readings agree on real data). Empty frames are
//! dropped. If the sequence then has fewer than [`FUSION_MAX_POINTS`] points, DBSCAN (eps 1 m,
//! 10 points) runs over all of them at once, positions only, whatever their frame, and each
//! frame keeps its non-noise points; otherwise the sequence is not processed ("Cannot
//! process" in the public code).

use mmuav_core::{Point, Sensor, Stamped};
use mmuav_detect::Dbscan;

use crate::PipelineError;

/// A sequence with this many processed points or more is not processed.
pub const FUSION_MAX_POINTS: usize = 50_000;
/// DBSCAN radius of the fusion, metres.
pub const FUSION_EPS_M: f64 = 1.0;
/// DBSCAN points of the fusion.
pub const FUSION_MIN_POINTS: usize = 10;

/// One fused frame: its time, the sensor whose frame it is (the Mid-360 where both have the
/// stem), and the points DBSCAN kept (possibly none).
#[derive(Debug, Clone, PartialEq)]
pub struct FusedFrame {
    pub frame: Stamped<Vec<Point>>,
    pub sensor: Sensor,
}

/// The fused frames, or why the sequence was not processed.
#[derive(Debug, Clone, PartialEq)]
pub enum Fused {
    Frames(Vec<FusedFrame>),
    /// The processed frames held this many points, at least [`FUSION_MAX_POINTS`].
    TooManyPoints(usize),
}

/// Merges the processed frames and runs the fusion DBSCAN.
pub fn fuse(
    avia: &[Stamped<Vec<Point>>],
    mid360: &[Stamped<Vec<Point>>],
) -> Result<Fused, PipelineError> {
    let mut frames: Vec<FusedFrame> = Vec::with_capacity(avia.len() + mid360.len());
    let tagged = avia
        .iter()
        .map(|f| (f, Sensor::Avia))
        .chain(mid360.iter().map(|f| (f, Sensor::Lidar360)));
    for (f, sensor) in tagged {
        frames.push(FusedFrame {
            frame: f.clone(),
            sensor,
        });
    }
    // Stable: at one stem the Avia's points come first, then the Mid-360's.
    frames.sort_by_key(|f| f.frame.t);
    let mut merged: Vec<FusedFrame> = Vec::with_capacity(frames.len());
    for f in frames {
        match merged.last_mut() {
            Some(last) if last.frame.t == f.frame.t => {
                last.frame.value.extend(f.frame.value);
                last.sensor = Sensor::Lidar360;
            }
            _ => merged.push(f),
        }
    }
    merged.retain(|f| !f.frame.value.is_empty());
    let total: usize = merged.iter().map(|f| f.frame.value.len()).sum();
    if total >= FUSION_MAX_POINTS {
        return Ok(Fused::TooManyPoints(total));
    }
    let all: Vec<Point> = merged
        .iter()
        .flat_map(|f| f.frame.value.iter().copied())
        .collect();
    let clustering = Dbscan::new(FUSION_EPS_M, FUSION_MIN_POINTS)?.run(&all);
    let mut labels = clustering.labels.iter();
    for f in &mut merged {
        f.frame
            .value
            .retain(|_| labels.next().is_some_and(|l| l.is_some()));
    }
    Ok(Fused::Frames(merged))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mmuav_core::Timestamp;

    fn frame(us: i64, pts: Vec<Point>) -> Stamped<Vec<Point>> {
        Stamped::new(Timestamp::from_micros(us), pts)
    }

    /// `n` points within a few centimetres of `c`.
    fn blob(c: Point, n: usize) -> Vec<Point> {
        (0..n)
            .map(|i| c + mmuav_core::Vec3::new(0.01 * i as f64, 0.0, 0.0))
            .collect()
    }

    #[test]
    fn frames_merge_by_time_and_noise_is_dropped_across_frames() {
        let uav = Point::new(5.0, 0.0, 10.0);
        // Six points a frame at the UAV over four frames (24 together: a cluster only across
        // frames), and one lone far point.
        let avia = vec![
            frame(100, blob(uav, 6)),
            frame(300, vec![Point::new(50.0, 50.0, 50.0)]),
            frame(500, vec![]),
        ];
        let mid = vec![
            frame(200, blob(uav, 6)),
            frame(300, blob(uav, 6)),
            frame(400, blob(uav, 6)),
        ];
        let Fused::Frames(f) = fuse(&avia, &mid).unwrap() else {
            panic!("not processed")
        };
        // The empty frame is dropped; the stem both have is one frame with both point sets.
        let times: Vec<i64> = f.iter().map(|x| x.frame.t.micros()).collect();
        assert_eq!(times, [100, 200, 300, 400]);
        assert_eq!(f[2].sensor, Sensor::Lidar360);
        assert_eq!(f[0].sensor, Sensor::Avia);
        // Every UAV point survives (24 within 1 m); the lone point is noise.
        assert!(f.iter().all(|x| x.frame.value.len() == 6));
        assert!(f[2].frame.value.iter().all(|p| (p - uav).norm() < 1.0));
    }

    #[test]
    fn too_many_points_is_not_processed() {
        let many: Vec<Point> = (0..FUSION_MAX_POINTS)
            .map(|i| Point::new(i as f64, 0.0, 0.0))
            .collect();
        assert_eq!(
            fuse(&[], &[frame(0, many)]).unwrap(),
            Fused::TooManyPoints(FUSION_MAX_POINTS)
        );
    }
}
