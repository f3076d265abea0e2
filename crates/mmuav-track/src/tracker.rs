//! The `Tracker`: cuts time-sorted detections into scans and, scan by scan, runs its parts in
//! Stone Soup's order: predict and hypothesise, associate, update (or record a miss),
//! confirm and delete, merge duplicates, initiate. Deleted tracks are kept with their whole
//! history.
//!
//! Per scan the work is `O(T log D + T * candidates)`: detections are sorted by `x` once per
//! scan time and each hypothesiser only looks at those inside its gate's search radius, so
//! far clutter costs almost nothing. All buffers are reused between scans.

use std::sync::Arc;

use mmuav_core::{Detection, Sensor, Timestamp};
use serde::{Deserialize, Serialize};

use crate::associator::{DataAssociator, GnnAssociator};
use crate::clutter::{ClutterModel, SensorClutter};
use crate::config::{ScanPolicy, TrackerConfig};
use crate::deleter::Deleter;
use crate::error::TrackError;
use crate::hypothesiser::{
    Candidates, GatingHypothesiser, Hypothesis, Hypothesiser, HysteresisHypothesiser,
};
use crate::initiator::{Confirmation, Initiator};
use crate::merger::{CoalescenceMerger, Merge, TrackMerger};
use crate::models::{GaussianState, MeasMatrix, MeasurementModel, SensorSet};
use crate::predictor::{KalmanPredictor, Predictor};
use crate::selection::TrajectoryPicker;
use crate::smoother::RtsSmoother;
use crate::track::{DeleteReason, Hit, Track, TrackId};
use crate::updater::{KalmanUpdater, Updater};

/// Counters for diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrackerStats {
    pub scans: u64,
    /// Detections used (after the sensor filter).
    pub detections: u64,
    /// Detections dropped by the sensor filter.
    pub filtered_out: u64,
    /// Detections dropped for a non-finite position.
    pub non_finite: u64,
    /// Associated detections whose update failed numerically (treated as misses).
    pub numerical_failures: u64,
    pub tracks_started: u64,
    /// Deleted never-confirmed tracks that were not kept.
    pub unconfirmed_dropped: u64,
    /// Clusters the associator solved by its bounded fallback (see
    /// [`crate::DataAssociator::fallbacks`]).
    #[serde(default)]
    pub association_fallbacks: u64,
}

/// The detections of a scan that share one time: `start..end` in the scan.
#[derive(Debug, Clone, Copy)]
struct Group {
    t: Timestamp,
    start: usize,
    end: usize,
    max_trace: f64,
}

/// One scan as the parts see it: its measurement noises, its detections grouped by time and
/// sorted by `x` within each group, and the sensors it holds.
#[derive(Debug, Default)]
struct ScanFrame {
    noise: Vec<MeasMatrix>,
    clutter: Vec<f64>,
    groups: Vec<Group>,
    group_of: Vec<usize>,
    order: Vec<usize>,
    sorted_x: Vec<f64>,
    sensors: SensorSet,
}

impl ScanFrame {
    fn prepare(
        &mut self,
        scan: &[Detection],
        measurement: &dyn MeasurementModel,
        clutter: &dyn ClutterModel,
    ) {
        self.groups.clear();
        self.group_of.clear();
        self.noise.clear();
        self.clutter.clear();
        self.clutter.extend(scan.iter().map(|d| clutter.density(d)));
        self.sensors = SensorSet::EMPTY;
        for (i, d) in scan.iter().enumerate() {
            self.sensors.insert(d.sensor);
            let r = measurement.noise(d);
            let tr = r.trace();
            self.noise.push(r);
            match self.groups.last_mut() {
                Some(g) if g.t == d.t => {
                    g.end = i + 1;
                    // `max` ignores NaN: a NaN noise can never pass a gate anyway.
                    g.max_trace = g.max_trace.max(tr);
                }
                _ => self.groups.push(Group {
                    t: d.t,
                    start: i,
                    end: i + 1,
                    max_trace: if tr.is_nan() { 0.0 } else { tr },
                }),
            }
            self.group_of.push(self.groups.len() - 1);
        }
        self.order.clear();
        self.order.extend(0..scan.len());
        for g in &self.groups {
            self.order[g.start..g.end].sort_unstable_by(|&a, &b| {
                scan[a]
                    .position
                    .x
                    .total_cmp(&scan[b].position.x)
                    .then(a.cmp(&b))
            });
        }
        self.sorted_x.clear();
        self.sorted_x
            .extend(self.order.iter().map(|&i| scan[i].position.x));
    }

    fn candidates<'a>(&'a self, scan: &'a [Detection], g: &Group) -> Candidates<'a> {
        Candidates {
            detections: scan,
            noises: &self.noise,
            clutter: &self.clutter,
            by_x: &self.order[g.start..g.end],
            xs: &self.sorted_x[g.start..g.end],
            max_noise_trace: g.max_trace,
        }
    }
}

/// Per-scan association buffers.
#[derive(Default)]
struct Scratch {
    batch: Vec<Detection>,
    /// Every live track predicted to every group time, `track * groups + group`.
    preds: Vec<GaussianState>,
    hyps: Vec<Hypothesis>,
    assignment: Vec<Option<usize>>,
    merges: Vec<Merge>,
    used: Vec<bool>,
    gated: Vec<bool>,
    /// Per live track: past its coast time without a hit ([`crate::Deleter::stale`]).
    stale: Vec<bool>,
}

impl Scratch {
    /// Which detections an assignment took, and which lay in the gate of some track that is
    /// not [`Scratch::stale`].
    fn mark_detections(&mut self, n_detections: usize) {
        self.used.clear();
        self.used.resize(n_detections, false);
        self.gated.clear();
        self.gated.resize(n_detections, false);
        for h in &self.hyps {
            if !self.stale.get(h.track).copied().unwrap_or(false) {
                self.gated[h.detection] = true;
            }
        }
        for a in self.assignment.iter().flatten() {
            if let Some(h) = self.hyps.get(*a) {
                self.used[h.detection] = true;
            }
        }
    }
}

/// The multi-object tracker.
pub struct Tracker {
    config: TrackerConfig,
    predictor: Arc<dyn Predictor>,
    updater: KalmanUpdater,
    measurement: Box<dyn MeasurementModel>,
    clutter: SensorClutter,
    hypothesiser: Box<dyn Hypothesiser>,
    associator: Box<dyn DataAssociator>,
    initiator: Box<dyn Initiator>,
    deleter: Box<dyn Deleter>,
    merger: Box<dyn TrackMerger>,
    live: Vec<Track>,
    finished: Vec<Track>,
    next_id: u64,
    last_time: Option<Timestamp>,
    stats: TrackerStats,
    frame: ScanFrame,
    s: Scratch,
}

impl std::fmt::Debug for Tracker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tracker")
            .field("config", &self.config)
            .field("live", &self.live.len())
            .field("finished", &self.finished.len())
            .field("last_time", &self.last_time)
            .field("stats", &self.stats)
            .finish()
    }
}

impl Tracker {
    /// A tracker with the parts of `config`: the Kalman predictor of `config.motion` and the
    /// Kalman updater, the per-sensor noise, a gating hypothesiser (wrapped in the score
    /// hysteresis when `continuation_min_score` is set), the GNN associator, the M-of-N
    /// initiator, the composite deleter and the coalescence merger.
    pub fn new(config: TrackerConfig) -> Result<Self, TrackError> {
        config.validate()?;
        let gating = GatingHypothesiser::new(config.gate, config.score)
            .with_fields_of_view(config.fields_of_view);
        let hypothesiser: Box<dyn Hypothesiser> = match config.continuation_min_score {
            None => Box::new(gating),
            Some(c) => Box::new(HysteresisHypothesiser {
                inner: gating,
                birth_score: config.initiation.min_detection_score,
                continuation_score: c,
            }),
        };
        Ok(Self {
            predictor: Arc::new(KalmanPredictor {
                model: config.motion,
            }),
            updater: KalmanUpdater,
            measurement: Box::new(config.sensors.clone()),
            clutter: SensorClutter {
                uniform: config.score.clutter_density,
                radar: None,
            },
            hypothesiser,
            associator: Box::new(GnnAssociator::new()),
            initiator: Box::new(config.initiation),
            deleter: Box::new(config.deletion),
            merger: Box::new(CoalescenceMerger::new(config.merging)),
            config,
            live: Vec::new(),
            finished: Vec::new(),
            next_id: 0,
            last_time: None,
            stats: TrackerStats::default(),
            frame: ScanFrame::default(),
            s: Scratch::default(),
        })
    }

    /// Replaces the hypothesiser (the gate, the association cost and the track score).
    pub fn with_hypothesiser(mut self, h: Box<dyn Hypothesiser>) -> Self {
        self.hypothesiser = h;
        self
    }

    /// Replaces the data associator (e.g. [`crate::GreedyAssociator`] for GNN).
    pub fn with_associator(mut self, a: Box<dyn DataAssociator>) -> Self {
        self.associator = a;
        self
    }

    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    pub fn stats(&self) -> &TrackerStats {
        &self.stats
    }

    /// The radar's clutter rate [`Tracker::process`] estimated (false detections per scan,
    /// metre of range and steradian), when the config asks for it.
    pub fn radar_clutter_rate(&self) -> Option<f64> {
        self.clutter.radar.map(|(rate, _)| rate)
    }

    /// Time of the last processed scan.
    pub fn last_time(&self) -> Option<Timestamp> {
        self.last_time
    }

    /// The predictor the tracks were filtered with.
    pub fn predictor(&self) -> Arc<dyn Predictor> {
        Arc::clone(&self.predictor)
    }

    /// The RTS smoother of this tracker's tracks (its own predictor).
    pub fn smoother(&self) -> RtsSmoother {
        RtsSmoother::new(self.predictor())
    }

    /// What picks the UAV's trajectory from this tracker's tracks (its own predictor, the
    /// configured selection and stitching).
    pub fn picker(&self) -> TrajectoryPicker {
        TrajectoryPicker::new(
            self.predictor(),
            self.config.selection,
            self.config.stitching,
        )
    }

    /// Tracks still alive, in order of id.
    pub fn live_tracks(&self) -> &[Track] {
        &self.live
    }

    /// Deleted tracks kept, in order of deletion.
    pub fn deleted_tracks(&self) -> &[Track] {
        &self.finished
    }

    /// All kept tracks, live and deleted, in order of id.
    pub fn tracks(&self) -> Vec<&Track> {
        let mut v: Vec<&Track> = self.finished.iter().chain(self.live.iter()).collect();
        v.sort_by_key(|t| t.id());
        v
    }

    /// All kept tracks, in order of id.
    pub fn into_tracks(self) -> Vec<Track> {
        let mut v = self.finished;
        v.extend(self.live);
        v.sort_by_key(|t| t.id());
        v
    }

    /// Keeps detections of the configured sensors with finite positions, appended to the
    /// batch buffer.
    fn admit(&mut self, detections: &[Detection]) {
        for d in detections {
            if !self.config.use_sensors.contains(&d.sensor) {
                self.stats.filtered_out += 1;
            } else if !(d.position.x.is_finite()
                && d.position.y.is_finite()
                && d.position.z.is_finite())
            {
                self.stats.non_finite += 1;
            } else {
                self.s.batch.push(d.clone());
            }
        }
    }

    /// Processes a batch of detections: filters them by sensor, sorts them by (time, sensor)
    /// (stable, so input order breaks remaining ties), cuts them into scans by the
    /// configured [`ScanPolicy`] and runs every scan. Detections older than the last
    /// processed scan are an error (nothing is processed then).
    pub fn process(&mut self, detections: &[Detection]) -> Result<(), TrackError> {
        self.s.batch.clear();
        self.admit(detections);
        if let (Some(geo), None) = (self.config.radar_clutter, self.clutter.radar) {
            // The radar's clutter rate from the whole batch (set once, by the first batch).
            if let Some(rate) = geo.estimate(&self.s.batch) {
                self.clutter.radar = Some((rate, geo));
            }
        }
        let mut batch = std::mem::take(&mut self.s.batch);
        batch.sort_by_key(|d| (d.t, d.sensor));
        let res = self.process_batch(&batch);
        batch.clear();
        self.s.batch = batch;
        res
    }

    fn check_order(&self, first: Timestamp) -> Result<(), TrackError> {
        match self.last_time {
            Some(last) if first < last => Err(TrackError::OutOfOrder { t: first, last }),
            _ => Ok(()),
        }
    }

    fn process_batch(&mut self, batch: &[Detection]) -> Result<(), TrackError> {
        let Some(first) = batch.first() else {
            return Ok(());
        };
        self.check_order(first.t)?;
        let mut i = 0;
        while i < batch.len() {
            let a = &batch[i];
            let mut j = i + 1;
            match self.config.scans {
                ScanPolicy::PerMessage => {
                    while j < batch.len() && batch[j].t == a.t && batch[j].sensor == a.sensor {
                        j += 1;
                    }
                }
                ScanPolicy::Window { micros } => {
                    while j < batch.len() && batch[j].t.since(a.t) <= micros {
                        j += 1;
                    }
                }
            }
            self.step(&batch[i..j])?;
            i = j;
        }
        Ok(())
    }

    /// Processes `scan` as one scan, whatever the scan policy: the caller formed it. It must
    /// be sorted by time and not older than the last scan; detections of other sensors than
    /// the configured ones are dropped.
    pub fn process_scan(&mut self, scan: &[Detection]) -> Result<(), TrackError> {
        if scan.windows(2).any(|w| w[1].t < w[0].t) {
            return Err(TrackError::UnsortedScan);
        }
        self.s.batch.clear();
        self.admit(scan);
        let batch = std::mem::take(&mut self.s.batch);
        let res = match batch.first() {
            Some(first) => self.check_order(first.t).and_then(|_| self.step(&batch)),
            None => Ok(()),
        };
        self.s.batch = batch;
        self.s.batch.clear();
        res
    }

    /// One scan (non-empty, time-sorted, filtered).
    fn step(&mut self, scan: &[Detection]) -> Result<(), TrackError> {
        let (Some(first), Some(last)) = (scan.first(), scan.last()) else {
            return Ok(());
        };
        let (start, now) = (first.t, last.t);
        self.frame
            .prepare(scan, self.measurement.as_ref(), &self.clutter);
        self.hypothesise(scan)?;
        let miss_cost = self.hypothesiser.miss_cost();
        let (n_t, n_d) = (self.live.len(), scan.len());
        let s = &mut self.s;
        self.associator
            .associate(n_t, n_d, &s.hyps, miss_cost, &mut s.assignment)?;
        // A stale track (its sensors silent past the coast time) gates no birth.
        s.stale.clear();
        for t in &self.live {
            s.stale.push(self.deleter.stale(t, now));
        }
        s.mark_detections(n_d);
        self.stats.association_fallbacks = self.associator.fallbacks();
        for ti in 0..n_t {
            let counts = self.counts(&self.live[ti]);
            self.update(ti, scan, counts);
            self.review(ti, now, counts);
        }
        self.merge(start, now)?;
        self.retire();
        self.initiate(scan);
        self.stats.scans += 1;
        self.stats.detections += n_d as u64;
        self.last_time = Some(now);
        Ok(())
    }

    /// Predicts every live track to every time of the scan and collects the gated
    /// hypotheses, per track in order of detection.
    fn hypothesise(&mut self, scan: &[Detection]) -> Result<(), TrackError> {
        let s = &mut self.s;
        s.preds.clear();
        s.hyps.clear();
        for (ti, track) in self.live.iter().enumerate() {
            let state = track
                .state()
                .ok_or(TrackError::BadHistory("live track without steps"))?;
            let first = s.hyps.len();
            for g in &self.frame.groups {
                let pred = self.predictor.predict(state, g.t);
                let candidates = self.frame.candidates(scan, g);
                self.hypothesiser.hypothesise(
                    &self.updater,
                    ti,
                    track,
                    &pred,
                    &candidates,
                    &mut s.hyps,
                );
                s.preds.push(pred);
            }
            s.hyps[first..].sort_unstable_by_key(|h| h.detection);
        }
        Ok(())
    }

    /// Whether this scan counts for `track` (a sensor blind to it says nothing about it).
    fn counts(&self, track: &Track) -> bool {
        !self.config.count_only_seeing_sensors || track.sensors().intersects(self.frame.sensors)
    }

    /// Track `ti`'s prediction to the time of the scan's detection `d` (or, without one, to
    /// the scan's last time).
    fn prediction(&self, ti: usize, d: Option<usize>) -> Option<&GaussianState> {
        let n_g = self.frame.groups.len();
        let g = match d {
            Some(d) => *self.frame.group_of.get(d)?,
            None => n_g.checked_sub(1)?,
        };
        self.s.preds.get(ti * n_g + g)
    }

    /// Updates track `ti` with its assigned detection, or records a miss if the scan
    /// `counts` for it.
    fn update(&mut self, ti: usize, scan: &[Detection], counts: bool) {
        let assigned = self.s.assignment.get(ti).copied().flatten();
        if let Some(h) = assigned.and_then(|a| self.s.hyps.get(a)) {
            let (d, pred) = (&scan[h.detection], self.prediction(ti, Some(h.detection)));
            let updated = pred.map(|p| {
                let r = &self.frame.noise[h.detection];
                (p, self.updater.update(p, &d.position.coords, r))
            });
            if let Some((p, Ok((post, innov)))) = updated {
                let hit = Hit {
                    sensor: d.sensor,
                    measurement: d.position,
                    detection_score: d.score,
                    mahalanobis_sq: innov.mahalanobis_sq,
                    predicted: p.clone(),
                    filtered: post,
                    trusted: self.initiator.vouches(d),
                };
                let lambda = self.frame.clutter[h.detection];
                let inc = self
                    .hypothesiser
                    .hit_score(innov.log_likelihood(), d.score, lambda);
                self.live[ti].record_hit(hit, inc);
                return;
            }
            debug_assert!(
                updated.is_some(),
                "an assigned hypothesis without prediction"
            );
            self.stats.numerical_failures += 1;
        }
        if counts {
            if let Some(pred) = self.prediction(ti, None).cloned() {
                // Negative information only where a sensor of the scan could see the track.
                let seen = self.config.fields_of_view.is_none_or(|f| {
                    Sensor::POINT_CLOUDS
                        .iter()
                        .any(|&s| self.frame.sensors.contains(s) && f.sees(s, &pred))
                });
                let inc = if seen {
                    self.hypothesiser.miss_score()
                } else {
                    0.0
                };
                self.live[ti].record_miss(&pred, inc);
            }
        }
    }

    /// Confirms or rejects track `ti` if tentative, and deletes it when the deleter says so.
    /// Deletion is judged on scans that count for the track: a scan of a sensor blind to it
    /// must not decide its fate (else a radar-only track would be judged at every lidar
    /// frame, mid-way between radar messages, and die of a covariance that the next radar
    /// message would have found normal).
    fn review(&mut self, ti: usize, now: Timestamp, counts: bool) {
        let track = &mut self.live[ti];
        if !track.is_confirmed() {
            match self.initiator.confirmation(track.hits(), track.scans()) {
                Confirmation::Confirmed => track.confirm(now),
                Confirmation::Rejected => track.delete(now, DeleteReason::NotConfirmed),
                Confirmation::Pending => {}
            }
        }
        if track.is_alive() && counts {
            // The covariance at the scan time: the posterior after a hit this scan, else the
            // last step's (the prediction to the scan's last time).
            let cov = track.state().map(|s| s.covariance);
            if let Some(reason) = cov.and_then(|c| self.deleter.check(track, &c, now)) {
                track.delete(now, reason);
            }
        }
    }

    /// Track coalescence: duplicates are deleted in favour of their survivor.
    fn merge(&mut self, start: Timestamp, now: Timestamp) -> Result<(), TrackError> {
        self.merger.merge(
            &self.live,
            self.predictor.as_ref(),
            start,
            now,
            &mut self.s.merges,
        );
        for m in &self.s.merges {
            let into = self.live.get(m.survivor).map(Track::id);
            match (into, self.live.get_mut(m.absorbed)) {
                (Some(into), Some(t)) => t.delete(now, DeleteReason::Merged { into }),
                _ => return Err(TrackError::BadHistory("merge of a track that is not live")),
            }
        }
        Ok(())
    }

    /// Moves deleted tracks out (order kept); never-confirmed ones are kept only on request.
    fn retire(&mut self) {
        for t in self.live.extract_if(.., |t| !t.is_alive()) {
            if t.is_confirmed() || self.config.keep_unconfirmed {
                self.finished.push(t);
            } else {
                self.stats.unconfirmed_dropped += 1;
            }
        }
    }

    /// Starts a track from every unassociated detection the initiator accepts.
    fn initiate(&mut self, scan: &[Detection]) {
        for (d, det) in scan.iter().enumerate() {
            if self.s.used[d] || !self.initiator.accepts(det, self.s.gated[d]) {
                continue;
            }
            let state = self.initiator.initial_state(det, &self.frame.noise[d]);
            let mut track = Track::born(
                TrackId(self.next_id),
                state,
                det.sensor,
                det.position,
                det.score,
                self.hypothesiser.birth_score(det.score),
            );
            self.next_id += 1;
            self.stats.tracks_started += 1;
            if self.initiator.confirmation(1, 1) == Confirmation::Confirmed {
                track.confirm(det.t);
            }
            self.live.push(track);
        }
    }
}

/// Runs a fresh tracker over `detections` and returns every kept track, in order of id.
pub fn track_detections(
    config: TrackerConfig,
    detections: &[Detection],
) -> Result<Vec<Track>, TrackError> {
    let mut t = Tracker::new(config)?;
    t.process(detections)?;
    Ok(t.into_tracks())
}
