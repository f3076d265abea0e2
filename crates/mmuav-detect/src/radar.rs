//! Radar point clouds to candidate detections.
//!
//! A radar frame holds at most ~20 points, noisy (~0.3 m in range, ~1.5 deg in angle), with
//! clutter and ground multipath ghosts (mirror images of a target below the ground plane).
//! Per frame:
//!
//! 1. **Repeats** are dropped: the radar driver re-publishes its last cloud, unchanged, until a
//!    new one comes (in the real sample 132 messages hold ~20 distinct clouds). A repeat is not
//!    a new measurement: it would fake persistence in the static map and give the tracker
//!    stale positions at new times. A cloud bit-for-bit equal to the previous one is skipped;
//!    the candidate keeps the time the cloud first came.
//! 2. **Ghosts** below the ground (`ghost_margin_m` under the ground height) are dropped.
//! 3. Points in the radar's **static background** are dropped (optional): a
//!    [`BackgroundModel`] over the distinct clouds, with each cloud its own time block, no
//!    free-floating exemption (radar clutter is point-like too) and a high presence threshold.
//! 4. The rest are **merged**: points closer than `merge_radius_m + merge_per_m × range` to each
//!    other (transitively) form one candidate at their mean. The range term follows the
//!    radar's angular noise: far away one target's scatter points lie metres apart across the
//!    line of sight, and their mean is a better measurement than any one of them (the tracker
//!    divides the radar's noise by the candidate's point count). A cloud holds at most ~20
//!    points, so the merge is a plain pairwise union-find rather than an index.
//!
//! Each candidate's [`ClusterSeq`] spans `seq_half_frames` distinct clouds either side, holding
//! the surviving points within `seq_radius_m` of the candidate's centroid in each.

use mmuav_core::{disjoint, Point, Sensor, Stamped, Timestamp};
use serde::{Deserialize, Serialize};

use crate::background::{BackgroundConfig, BackgroundModel, GroundMap};
use crate::error::{non_negative, positive, DetectError};
use crate::features::{mean, ClusterSeq};
use crate::voxel::is_real;
use crate::window::Candidate;

/// Settings of the radar stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RadarConfig {
    /// Points within this distance (transitively) merge into one candidate, metres...
    pub merge_radius_m: f64,
    /// ...plus this much per metre of range (the cross-range spread of the radar's angular
    /// noise: 1.5 deg is 0.026 m per metre, and two returns of one target differ by about
    /// twice that).
    pub merge_per_m: f64,
    /// Points more than this below the ground are multipath ghosts, metres.
    pub ghost_margin_m: f64,
    /// Ground height when no ground map is given, metres.
    pub ground_z: f64,
    /// Skip clouds equal to the previous one.
    pub drop_repeats: bool,
    pub min_range: f64,
    pub max_range: f64,
    /// Static-clutter suppression; `None` keeps everything.
    pub static_map: Option<BackgroundConfig>,
    /// Distinct clouds either side in a candidate's sequence.
    pub seq_half_frames: usize,
    /// Radius around the centroid gathered into the sequence, metres.
    pub seq_radius_m: f64,
}

impl Default for RadarConfig {
    fn default() -> Self {
        Self {
            merge_radius_m: 0.8,
            merge_per_m: 0.1,
            ghost_margin_m: 0.3,
            ground_z: -1.6,
            drop_repeats: true,
            min_range: 0.3,
            max_range: 350.0,
            static_map: Some(Self::default_static_map()),
            seq_half_frames: 3,
            seq_radius_m: 2.0,
        }
    }
}

impl RadarConfig {
    /// The static map's settings: 1 m voxels with their neighbours, present in 80% of clouds.
    pub fn default_static_map() -> BackgroundConfig {
        BackgroundConfig {
            voxel_m: 1.0,
            block_frames: 1,
            min_presence: 0.8,
            dilate: true,
            keep_free_objects: false,
            estimate_ground: false,
            ..BackgroundConfig::default()
        }
    }

    pub fn validate(&self) -> Result<(), DetectError> {
        positive("merge_radius_m", self.merge_radius_m)?;
        non_negative("merge_per_m", self.merge_per_m)?;
        non_negative("ghost_margin_m", self.ghost_margin_m)?;
        if !self.ground_z.is_finite() {
            return Err(DetectError::config(
                "ground_z",
                self.ground_z,
                "must be finite",
            ));
        }
        non_negative("min_range", self.min_range)?;
        if self.max_range.is_nan() || self.max_range < self.min_range {
            return Err(DetectError::config(
                "max_range",
                self.max_range,
                "must be >= min_range",
            ));
        }
        positive("seq_radius_m", self.seq_radius_m)?;
        if let Some(s) = &self.static_map {
            s.validate()?;
        }
        Ok(())
    }
}

/// Counts of the radar stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RadarStats {
    pub frames: usize,
    /// Clouds left after dropping repeats.
    pub distinct_frames: usize,
    pub points_in: usize,
    pub ghosts: usize,
    pub static_points: usize,
    pub candidates: usize,
}

/// Turns radar clouds (times ascending) into candidates, in time order. `ground` is the ground
/// map of a lidar if there is one (else a flat ground at `cfg.ground_z`).
pub fn radar_candidates(
    frames: &[Stamped<Vec<Point>>],
    cfg: &RadarConfig,
    ground: Option<&GroundMap>,
) -> Result<(Vec<Candidate>, RadarStats), DetectError> {
    cfg.validate()?;
    let flat = GroundMap::flat(cfg.ground_z);
    let ground = ground.unwrap_or(&flat);
    let mut stats = RadarStats {
        frames: frames.len(),
        ..Default::default()
    };
    let (times, mut clouds) = distinct_clouds(frames, cfg, ground, &mut stats);
    stats.distinct_frames = clouds.len();
    if let Some(sc) = &cfg.static_map {
        stats.static_points = drop_static(&mut clouds, sc)?;
    }
    // Merge and emit.
    let mut out = Vec::new();
    for (i, (t, cloud)) in times.iter().zip(&clouds).enumerate() {
        if cloud.is_empty() {
            continue;
        }
        for members in merge_groups(cloud, cfg.merge_radius_m, cfg.merge_per_m) {
            let points: Vec<Point> = members
                .iter()
                .filter_map(|&j| cloud.get(j))
                .copied()
                .collect();
            let Some(centroid) = mean(points.iter()) else {
                debug_assert!(false, "an empty merge group");
                continue;
            };
            let seq = sequence_around(i, (&times, &clouds), &points, centroid, cfg);
            out.push(Candidate {
                t: *t,
                sensor: Sensor::Radar,
                seq,
                points,
                centroid,
            });
        }
    }
    stats.candidates = out.len();
    Ok((out, stats))
}

/// The distinct clouds of `frames` (repeats dropped, with `drop_repeats`) and their times,
/// cleaned of invalid points, out-of-range points and ghosts below `ground`.
fn distinct_clouds(
    frames: &[Stamped<Vec<Point>>],
    cfg: &RadarConfig,
    ground: &GroundMap,
    stats: &mut RadarStats,
) -> (Vec<Timestamp>, Vec<Vec<Point>>) {
    let (r0sq, r1sq) = (cfg.min_range.powi(2), cfg.max_range.powi(2));
    let mut times: Vec<Timestamp> = Vec::new();
    let mut clouds: Vec<Vec<Point>> = Vec::new();
    let mut prev: Option<&Vec<Point>> = None;
    for fr in frames {
        if cfg.drop_repeats && prev.is_some_and(|p| same_cloud(p, &fr.value)) {
            continue;
        }
        prev = Some(&fr.value);
        let mut pts = Vec::with_capacity(fr.value.len());
        for p in &fr.value {
            if !is_real(p) {
                continue;
            }
            stats.points_in += 1;
            let r2 = p.coords.norm_squared();
            if r2 < r0sq || r2 > r1sq {
                continue;
            }
            if p.z < ground.height_at(p.x, p.y) - cfg.ghost_margin_m {
                stats.ghosts += 1;
                continue;
            }
            pts.push(*p);
        }
        times.push(fr.t);
        clouds.push(pts);
    }
    (times, clouds)
}

/// Drops the points of the static background (a model over the clouds with `sc`); returns
/// how many.
fn drop_static(clouds: &mut [Vec<Point>], sc: &BackgroundConfig) -> Result<usize, DetectError> {
    let model = BackgroundModel::build(clouds.iter().map(Vec::as_slice), sc, None)?;
    let mut dropped = 0;
    for c in clouds.iter_mut() {
        let before = c.len();
        c.retain(|p| !model.is_background(p));
        dropped += before - c.len();
    }
    Ok(dropped)
}

/// The [`ClusterSeq`] of a candidate of cloud `i` with `points` at `centroid`: the clouds
/// `seq_half_frames` either side, each with its points within `seq_radius_m` of the centroid
/// (cloud `i` with `points`).
fn sequence_around(
    i: usize,
    (times, clouds): (&[Timestamp], &[Vec<Point>]),
    points: &[Point],
    centroid: Point,
    cfg: &RadarConfig,
) -> ClusterSeq {
    let r2 = cfg.seq_radius_m * cfg.seq_radius_m;
    let h = cfg.seq_half_frames;
    let lo = i.saturating_sub(h);
    let hi = (i + h + 1).min(clouds.len());
    let mut seq = ClusterSeq::default();
    for (k, (tk, ck)) in times.iter().zip(clouds).enumerate().take(hi).skip(lo) {
        seq.times.push(*tk);
        seq.frames.push(if k == i {
            points.to_vec()
        } else {
            ck.iter()
                .filter(|p| (*p - centroid).norm_squared() <= r2)
                .copied()
                .collect()
        });
    }
    seq
}

/// Groups of `cloud` (indices, each ascending; groups in order of their first index) whose
/// points are transitively closer than `radius + per_m × range` (the pair's mean range).
fn merge_groups(cloud: &[Point], radius: f64, per_m: f64) -> Vec<Vec<usize>> {
    let n = cloud.len();
    let mut parent: Vec<usize> = (0..n).collect();
    let range: Vec<f64> = cloud.iter().map(|p| p.coords.norm()).collect();
    for i in 0..n {
        for j in i + 1..n {
            let reach = radius + per_m * 0.5 * (range[i] + range[j]);
            if (cloud[i] - cloud[j]).norm_squared() <= reach * reach {
                disjoint::union(&mut parent, i, j);
            }
        }
    }
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut slot: Vec<Option<usize>> = vec![None; n];
    for i in 0..n {
        let r = disjoint::find(&mut parent, i);
        match slot[r] {
            Some(g) => groups[g].push(i),
            None => {
                slot[r] = Some(groups.len());
                groups.push(vec![i]);
            }
        }
    }
    groups
}

/// Bit-for-bit equal clouds (NaN-safe: compares bits, not values).
fn same_cloud(a: &[Point], b: &[Point]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(p, q)| {
            p.x.to_bits() == q.x.to_bits()
                && p.y.to_bits() == q.y.to_bits()
                && p.z.to_bits() == q.z.to_bits()
        })
}
