//! Windowed clustering of one lidar's frames into candidate detections.
//!
//! Frames are first cleaned once each (NaN and padding rows dropped, range limits, background
//! suppressed) into one flat buffer of *dynamic* points, frame after frame. A window of
//! consecutive frames is then a contiguous slice of that buffer, and the DBSCAN grid is built
//! once over the whole buffer: each window clusters its index range of it
//! ([`Dbscan::run_range`], no re-sorting or re-hashing per window), and each cluster is split
//! back into its frames.
//!
//! Two ways to emit candidates ([`Emit`]):
//!
//! * [`Emit::PerFrame`] (the improved mode): for each frame `k`, a window of `frames` frames
//!   centred on it (offline; clipped at the ends of the sequence) is clustered, and every
//!   cluster with at least `min_frame_points` points in frame `k` becomes a candidate at frame
//!   `k`'s time, with the centroid of its frame-`k` points. With `stride > 1`, one window serves
//!   `stride` consecutive frames (it then spans `frames + stride - 1` frames), trading
//!   resolution of the window's centre for speed.
//! * [`Emit::WindowCentre`] (the original code's mode): windows of `frames` frames every
//!   `stride` frames (non-overlapping when `stride == frames`), one candidate per cluster at the
//!   midpoint of the window's first and last frame times, with the centroid of all its points.

use mmuav_core::{Point, Sensor, Stamped, Timestamp};
use serde::{Deserialize, Serialize};

use crate::background::{BackgroundConfig, BackgroundModel, GroundMap};
use crate::dbscan::{Clustering, Dbscan};
use crate::error::{non_negative, positive, DetectError};
use crate::features::{mean, ClusterSeq};
use crate::voxel::is_real;

/// One candidate detection: a cluster at one time, for the classifier and the tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// Time of the frame it stands for.
    pub t: Timestamp,
    pub sensor: Sensor,
    /// The cluster's points split by frame over the window it was found in.
    pub seq: ClusterSeq,
    /// Its points at `t` (the whole window's for [`Emit::WindowCentre`]).
    pub points: Vec<Point>,
    /// Mean of `points`.
    pub centroid: Point,
}

/// How windows turn into candidates. See the module doc.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Emit {
    PerFrame,
    WindowCentre,
}

/// Settings of the windowed clustering of one sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct WindowConfig {
    /// Frames per window.
    pub frames: usize,
    /// Frames between window starts (`WindowCentre`) or frames served per window
    /// (`PerFrame`); 0 means `frames` for `WindowCentre` and 1 for `PerFrame`.
    pub stride: usize,
    /// DBSCAN radius, metres.
    pub eps: f64,
    /// DBSCAN core threshold over the window's points (the point itself counts).
    pub min_points: usize,
    pub emit: Emit,
    /// Largest bounding-box side of a candidate's points, metres (cars, walls, crowds fail).
    pub max_extent: Option<f64>,
    /// Least points a cluster must have in frame `k` to be a candidate there (`PerFrame`).
    pub min_frame_points: usize,
    /// Points nearer than this to the sensor origin are dropped (rig self-returns), metres.
    pub min_range: f64,
    /// Points farther than this are dropped (spurious far returns), metres.
    pub max_range: f64,
    /// Background suppression; `None` clusters every point (the original code).
    pub background: Option<BackgroundConfig>,
}

impl Default for WindowConfig {
    fn default() -> Self {
        Self::mid360()
    }
}

impl WindowConfig {
    /// The original code's clustering: 20-frame non-overlapping windows, DBSCAN eps 2 m with 10
    /// points, no background suppression, one candidate per cluster at the window centre.
    pub fn original() -> Self {
        Self {
            frames: 20,
            stride: 20,
            eps: 2.0,
            min_points: 10,
            emit: Emit::WindowCentre,
            max_extent: None,
            min_frame_points: 1,
            min_range: 0.0,
            max_range: f64::MAX,
            background: None,
        }
    }

    /// Improved defaults for the Livox Mid-360: 2 s windows around each group of 4 frames
    /// (stride 4: a quarter of the clustering work; every emitted frame still has 10 frames
    /// of context either side),
    /// background suppressed, eps 1 m with 6 points (a UAV at 30-50 m leaves 1-3 points a
    /// frame, which chain over a window), candidates at most 2.5 m across.
    pub fn mid360() -> Self {
        Self {
            frames: 20,
            stride: 4,
            eps: 1.0,
            min_points: 6,
            emit: Emit::PerFrame,
            max_extent: Some(2.5),
            min_frame_points: 1,
            min_range: 0.3,
            max_range: 150.0,
            background: Some(BackgroundConfig::default()),
        }
    }

    /// Improved defaults for the sky-facing Livox Avia: nearly empty frames, so sparse clusters
    /// (3 points over 2 s, eps 2 m: one point a frame chains at up to ~20 m/s); returns past
    /// 350 m are spurious; no ground estimate of its own (it sees none; the Mid-360's is used).
    pub fn avia() -> Self {
        Self {
            frames: 20,
            stride: 1,
            eps: 2.0,
            min_points: 3,
            emit: Emit::PerFrame,
            max_extent: Some(2.5),
            min_frame_points: 1,
            min_range: 0.3,
            max_range: 350.0,
            background: Some(BackgroundConfig {
                estimate_ground: false,
                ..BackgroundConfig::default()
            }),
        }
    }

    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), DetectError> {
        if self.frames == 0 {
            return Err(DetectError::config("frames", 0, "must be >= 1"));
        }
        positive("eps", self.eps)?;
        if self.min_points == 0 {
            return Err(DetectError::config("min_points", 0, "must be >= 1"));
        }
        if let Some(e) = self.max_extent {
            non_negative("max_extent", e)?;
        }
        non_negative("min_range", self.min_range)?;
        if self.max_range.is_nan() || self.max_range < self.min_range {
            return Err(DetectError::config(
                "max_range",
                self.max_range,
                "must be >= min_range",
            ));
        }
        if let Some(b) = &self.background {
            b.validate()?;
        }
        Ok(())
    }

    fn stride(&self) -> usize {
        match (self.stride, self.emit) {
            (0, Emit::PerFrame) => 1,
            (0, Emit::WindowCentre) => self.frames,
            (s, _) => s,
        }
    }
}

/// Counts of one sensor's clustering.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct WindowStats {
    pub frames: usize,
    /// Real points in (finite, not padding).
    pub points_in: usize,
    /// Points left after range limits and background suppression.
    pub points_dynamic: usize,
    pub windows: usize,
    /// Clusters over all windows.
    pub clusters: usize,
    pub candidates: usize,
}

/// Windowed clustering of one sensor, with reusable buffers.
#[derive(Debug, Clone)]
pub struct WindowClusterer {
    cfg: WindowConfig,
    dbscan: Dbscan,
    clustering: Clustering,
    points: Vec<Point>,
    offsets: Vec<usize>,
    members: Vec<Vec<usize>>,
    /// Per input point: its background voxel (from building the model on these frames).
    point_voxel: Vec<u32>,
}

impl WindowClusterer {
    pub fn new(cfg: WindowConfig) -> Result<Self, DetectError> {
        cfg.validate()?;
        let dbscan = Dbscan::new(cfg.eps, cfg.min_points)?;
        Ok(Self {
            cfg,
            dbscan,
            clustering: Clustering::default(),
            points: Vec::new(),
            offsets: Vec::new(),
            members: Vec::new(),
            point_voxel: Vec::new(),
        })
    }

    pub fn config(&self) -> &WindowConfig {
        &self.cfg
    }

    /// Builds this sensor's background model from `frames` as configured (`None` when
    /// suppression is off), with `ground` from another sensor if given.
    pub fn background_for(
        &self,
        frames: &[Stamped<Vec<Point>>],
        ground: Option<&GroundMap>,
    ) -> Result<Option<BackgroundModel>, DetectError> {
        match &self.cfg.background {
            Some(b) => Ok(Some(BackgroundModel::build(
                frames.iter().map(|f| f.value.as_slice()),
                b,
                ground,
            )?)),
            None => Ok(None),
        }
    }

    /// [`WindowClusterer::background_for`] then [`WindowClusterer::run`] with that model, in
    /// one go: the model's voxel of each point is kept from building, so classifying the
    /// points needs no second look-up. Returns the model too.
    pub fn background_and_run(
        &mut self,
        frames: &[Stamped<Vec<Point>>],
        sensor: Sensor,
        ground: Option<&GroundMap>,
    ) -> Result<(Vec<Candidate>, WindowStats, Option<BackgroundModel>), DetectError> {
        let model = match &self.cfg.background {
            Some(b) => {
                let mut pv = std::mem::take(&mut self.point_voxel);
                let m = BackgroundModel::build_tracked(
                    frames.iter().map(|f| f.value.as_slice()),
                    b,
                    ground,
                    &mut pv,
                );
                self.point_voxel = pv;
                Some(m?)
            }
            None => None,
        };
        let (c, s) = self.run_inner(frames, sensor, model.as_ref(), true);
        Ok((c, s, model))
    }

    /// Clusters `frames` (times ascending) of `sensor` into candidates, in frame order (and in
    /// cluster-id order within a frame). Background points are dropped with `background`.
    pub fn run(
        &mut self,
        frames: &[Stamped<Vec<Point>>],
        sensor: Sensor,
        background: Option<&BackgroundModel>,
    ) -> (Vec<Candidate>, WindowStats) {
        self.run_inner(frames, sensor, background, false)
    }

    /// `tracked`: `self.point_voxel` holds `background`'s voxel of every point of `frames`.
    fn run_inner(
        &mut self,
        frames: &[Stamped<Vec<Point>>],
        sensor: Sensor,
        background: Option<&BackgroundModel>,
        tracked: bool,
    ) -> (Vec<Candidate>, WindowStats) {
        let mut stats = WindowStats {
            frames: frames.len(),
            ..Default::default()
        };
        self.clean(frames, background, tracked, &mut stats);
        // One grid for all windows: each window clusters a sub-range of it.
        self.dbscan.prepare(&self.points);
        let n = frames.len();
        let mut out = Vec::new();
        let stride = self.cfg.stride().max(1);
        let f = self.cfg.frames;
        let mut start = 0usize;
        while start < n {
            let (w0, w1, e0, e1) = match self.cfg.emit {
                Emit::PerFrame => {
                    let e1 = (start + stride).min(n);
                    let before = f / 2;
                    let after = f - before; // frames from the centre on, centre included
                    let w0 = start.saturating_sub(before);
                    let w1 = (e1 - 1 + after).min(n);
                    (w0, w1, start, e1)
                }
                Emit::WindowCentre => {
                    let w1 = (start + f).min(n);
                    (start, w1, start, w1)
                }
            };
            self.window(frames, sensor, (w0, w1), (e0, e1), &mut out, &mut stats);
            if self.cfg.emit == Emit::WindowCentre && start + f >= n {
                break;
            }
            start += stride;
        }
        stats.candidates = out.len();
        (out, stats)
    }

    /// Fills the flat dynamic-point buffer and the frame offsets.
    fn clean(
        &mut self,
        frames: &[Stamped<Vec<Point>>],
        background: Option<&BackgroundModel>,
        tracked: bool,
        stats: &mut WindowStats,
    ) {
        self.points.clear();
        self.offsets.clear();
        self.offsets.push(0);
        let (r0, r1) = (self.cfg.min_range, self.cfg.max_range);
        let (r0sq, r1sq) = (r0 * r0, if r1 < 1e150 { r1 * r1 } else { f64::MAX });
        let n_in: usize = frames.iter().map(|f| f.value.len()).sum();
        let voxels = self
            .point_voxel
            .get(..n_in)
            .filter(|v| tracked && v.len() == n_in);
        let mut k = 0usize;
        for fr in frames {
            for p in &fr.value {
                let voxel = voxels.and_then(|v| v.get(k)).copied();
                k += 1;
                if !is_real(p) {
                    continue;
                }
                stats.points_in += 1;
                let r2 = p.coords.norm_squared();
                if r2 < r0sq || r2 > r1sq {
                    continue;
                }
                if let Some(b) = background {
                    let bg = match voxel {
                        Some(v) => b.is_background_in(v, p),
                        None => b.is_background(p),
                    };
                    if bg {
                        continue;
                    }
                }
                self.points.push(*p);
            }
            self.offsets.push(self.points.len());
        }
        stats.points_dynamic = self.points.len();
    }

    /// Clusters frames `w0..w1` and emits candidates for frames `e0..e1`.
    fn window(
        &mut self,
        frames: &[Stamped<Vec<Point>>],
        sensor: Sensor,
        (w0, w1): (usize, usize),
        (e0, e1): (usize, usize),
        out: &mut Vec<Candidate>,
        stats: &mut WindowStats,
    ) {
        stats.windows += 1;
        let (Some(&p0), Some(&p1)) = (self.offsets.get(w0), self.offsets.get(w1)) else {
            debug_assert!(false, "window {w0}..{w1} of {} frames", frames.len());
            return;
        };
        let Some(pts) = self.points.get(p0..p1) else {
            debug_assert!(false, "points {p0}..{p1} of {}", self.points.len());
            return;
        };
        if pts.is_empty() {
            return;
        }
        self.dbscan.run_range(p0, p1, &mut self.clustering);
        let n_clusters = self.clustering.n_clusters;
        stats.clusters += n_clusters;
        if n_clusters == 0 {
            return;
        }
        members_by_cluster(&self.clustering, &mut self.members);
        let times: Vec<Timestamp> = frames
            .get(w0..w1)
            .map(|s| s.iter().map(|f| f.t).collect())
            .unwrap_or_default();
        // Frame of a window-local point index.
        let local_offsets: Vec<usize> = self
            .offsets
            .get(w0..=w1)
            .map(|o| o.iter().map(|v| v - p0).collect())
            .unwrap_or_default();
        let emit = Emitter {
            cfg: &self.cfg,
            frames,
            sensor,
            w0,
        };
        for members in self.members.iter().take(n_clusters) {
            let seq = ClusterSeq {
                times: times.clone(),
                frames: split_by_frame(members, pts, &local_offsets, w1 - w0),
            };
            match self.cfg.emit {
                Emit::PerFrame => emit.per_frame(&seq, (e0, e1), out),
                Emit::WindowCentre => emit.window_centre(seq, out),
            }
        }
    }
}

/// The members of each cluster of `clustering` (ascending, so in frame order) into the first
/// `n_clusters` lists of `members` (more made where needed).
fn members_by_cluster(clustering: &Clustering, members: &mut Vec<Vec<usize>>) {
    for m in members.iter_mut() {
        m.clear();
    }
    if members.len() < clustering.n_clusters {
        members.resize_with(clustering.n_clusters, Vec::new);
    }
    for (i, l) in clustering.labels.iter().enumerate() {
        if let Some(m) = l.and_then(|l| members.get_mut(l as usize)) {
            m.push(i);
        }
    }
}

/// The points `pts[i]` of a cluster's `members` (window-local indices, ascending) split into
/// the window's `n_frames` frames (frame `f` ends at `local_offsets[f + 1]`).
fn split_by_frame(
    members: &[usize],
    pts: &[Point],
    local_offsets: &[usize],
    n_frames: usize,
) -> Vec<Vec<Point>> {
    // Members ascend, so each frame's are one run of them (each run sized exactly).
    let mut seq_frames: Vec<Vec<Point>> = Vec::with_capacity(n_frames);
    let mut rest: &[usize] = members;
    for fi in 0..n_frames {
        let end = local_offsets.get(fi + 1).copied().unwrap_or(usize::MAX);
        let k = rest.partition_point(|&i| i < end);
        let (here, later) = rest.split_at(k);
        rest = later;
        let mut fr = Vec::with_capacity(here.len());
        fr.extend(here.iter().filter_map(|&i| pts.get(i)).copied());
        seq_frames.push(fr);
    }
    seq_frames
}

/// Turns a window's clusters into candidates: the window starts at frame `w0` of `frames`.
struct Emitter<'a> {
    cfg: &'a WindowConfig,
    frames: &'a [Stamped<Vec<Point>>],
    sensor: Sensor,
    w0: usize,
}

impl Emitter<'_> {
    /// [`Emit::PerFrame`]: a candidate at each frame of `e0..e1` where the cluster `seq` has
    /// enough points, within the largest extent.
    fn per_frame(&self, seq: &ClusterSeq, (e0, e1): (usize, usize), out: &mut Vec<Candidate>) {
        for k in e0..e1 {
            let Some(fp) = seq.frames.get(k - self.w0) else {
                debug_assert!(false, "frame {k} outside the window");
                continue;
            };
            if fp.len() < self.cfg.min_frame_points.max(1) {
                continue;
            }
            if !within_extent(fp, self.cfg.max_extent) {
                continue;
            }
            let (Some(t), Some(centroid)) = (self.frames.get(k).map(|f| f.t), mean(fp.iter()))
            else {
                debug_assert!(false, "frame {k}: no time, or no points");
                continue;
            };
            out.push(Candidate {
                t,
                sensor: self.sensor,
                points: fp.clone(),
                centroid,
                seq: seq.clone(),
            });
        }
    }

    /// [`Emit::WindowCentre`]: one candidate for the cluster `seq`, at the midpoint of the
    /// window's first and last frame times, within the largest extent.
    fn window_centre(&self, seq: ClusterSeq, out: &mut Vec<Candidate>) {
        let points: Vec<Point> = seq.all_points().copied().collect();
        if !within_extent(&points, self.cfg.max_extent) {
            return;
        }
        let (Some(first), Some(last), Some(centroid)) =
            (seq.times.first(), seq.times.last(), mean(points.iter()))
        else {
            debug_assert!(false, "a cluster without frames or points");
            return;
        };
        let t = first.offset(last.since(*first) / 2);
        out.push(Candidate {
            t,
            sensor: self.sensor,
            seq,
            points,
            centroid,
        });
    }
}

/// Whether the bounding box of `pts` has no side longer than `max`.
fn within_extent(pts: &[Point], max: Option<f64>) -> bool {
    let Some(max) = max else { return true };
    let Some(first) = pts.first() else {
        return true;
    };
    let (mut lo, mut hi) = (first.coords, first.coords);
    for p in pts {
        lo = lo.inf(&p.coords);
        hi = hi.sup(&p.coords);
    }
    (hi - lo).max() <= max
}
