//! The `Tracker`: cuts time-sorted detections into scans and, scan by scan, predicts every
//! live track, builds gated hypotheses, associates, updates (or records a miss), confirms
//! (M-of-N), deletes, merges duplicates and initiates. Deleted tracks are kept with their whole history.
//!
//! Per scan the work is `O(T log D + T * candidates)`: detections are sorted by `x` once per
//! scan time and each track only looks at those inside its gate's search radius, so
//! far clutter costs almost nothing. All buffers are reused between scans.

use mmuav_core::{Detection, Modality, Timestamp};
use serde::{Deserialize, Serialize};

use crate::associator::{DataAssociator, GnnAssociator};
use crate::config::{ScanPolicy, TrackerConfig};
use crate::deleter::Deleter;
use crate::error::TrackError;
use crate::hypothesiser::{GatingHypothesiser, Hypothesis, Hypothesiser};
use crate::initiator::{Confirmation, Initiator};
use crate::merger::{CoalescenceMerger, Merge, TrackMerger};
use crate::models::{GaussianState, MeasMatrix, MeasurementModel, SensorSet, StateMatrix};
use crate::predictor::{KalmanPredictor, Predictor};
use crate::smoother::RtsSmoother;
use crate::track::{DeleteReason, Deletion, StepKind, Track, TrackId, TrackStep};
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
}

#[derive(Debug, Clone, Copy)]
struct Group {
    t: Timestamp,
    start: usize,
    end: usize,
    max_trace: f64,
}

#[derive(Default)]
struct Scratch {
    batch: Vec<Detection>,
    noise: Vec<MeasMatrix>,
    groups: Vec<Group>,
    group_of: Vec<usize>,
    order: Vec<usize>,
    sorted_x: Vec<f64>,
    preds: Vec<GaussianState>,
    hyps: Vec<Hypothesis>,
    assignment: Vec<Option<usize>>,
    merges: Vec<Merge>,
    used: Vec<bool>,
    gated: Vec<bool>,
}

/// The multi-object tracker.
pub struct Tracker {
    config: TrackerConfig,
    predictor: Box<dyn Predictor>,
    updater: Box<dyn Updater>,
    measurement: Box<dyn MeasurementModel>,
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
    /// A tracker with the default components built from `config` (Kalman predictor and
    /// updater, per-sensor noise, gating hypothesiser, GNN associator, M-of-N initiator,
    /// composite deleter).
    pub fn new(config: TrackerConfig) -> Result<Self, TrackError> {
        config.validate()?;
        Ok(Self {
            predictor: Box::new(KalmanPredictor::new(config.process_noise_q)),
            updater: Box::new(KalmanUpdater),
            measurement: Box::new(config.sensors.clone()),
            hypothesiser: Box::new(GatingHypothesiser::new(
                config.gate,
                config.score.detection_probability,
                config.score.clutter_density,
            )),
            associator: Box::new(GnnAssociator::new()),
            initiator: Box::new(config.initiation.initiator()),
            deleter: Box::new(config.deletion.deleter()),
            merger: Box::new(CoalescenceMerger::new(config.merging)),
            config,
            live: Vec::new(),
            finished: Vec::new(),
            next_id: 0,
            last_time: None,
            stats: TrackerStats::default(),
            s: Scratch::default(),
        })
    }

    pub fn with_predictor(mut self, p: Box<dyn Predictor>) -> Self {
        self.predictor = p;
        self
    }
    pub fn with_updater(mut self, u: Box<dyn Updater>) -> Self {
        self.updater = u;
        self
    }
    pub fn with_measurement_model(mut self, m: Box<dyn MeasurementModel>) -> Self {
        self.measurement = m;
        self
    }
    pub fn with_hypothesiser(mut self, h: Box<dyn Hypothesiser>) -> Self {
        self.hypothesiser = h;
        self
    }
    pub fn with_associator(mut self, a: Box<dyn DataAssociator>) -> Self {
        self.associator = a;
        self
    }
    pub fn with_initiator(mut self, i: Box<dyn Initiator>) -> Self {
        self.initiator = i;
        self
    }
    pub fn with_deleter(mut self, d: Box<dyn Deleter>) -> Self {
        self.deleter = d;
        self
    }
    pub fn with_merger(mut self, m: Box<dyn TrackMerger>) -> Self {
        self.merger = m;
        self
    }

    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    pub fn stats(&self) -> &TrackerStats {
        &self.stats
    }

    /// Time of the last processed scan.
    pub fn last_time(&self) -> Option<Timestamp> {
        self.last_time
    }

    /// The RTS smoother matching this tracker's motion model.
    pub fn smoother(&self) -> RtsSmoother {
        RtsSmoother::new(self.config.process_noise_q)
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
        v.sort_by_key(|t| t.id);
        v
    }

    /// All kept tracks, in order of id.
    pub fn into_tracks(self) -> Vec<Track> {
        let mut v = self.finished;
        v.extend(self.live);
        v.sort_by_key(|t| t.id);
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

    /// Empty the per-scan buffers and group the scan by distinct time.
    fn prepare(&mut self, scan: &[Detection]) -> SensorSet {
        let s = &mut self.s;
        s.groups.clear();
        s.group_of.clear();
        s.noise.clear();
        let mut mask = SensorSet::EMPTY;
        for (i, d) in scan.iter().enumerate() {
            mask.insert(d.sensor);
            let r = self.measurement.noise(d);
            let tr = r.trace();
            s.noise.push(r);
            match s.groups.last_mut() {
                Some(g) if g.t == d.t => {
                    g.end = i + 1;
                    // `max` ignores NaN: a NaN noise can never pass a gate anyway.
                    g.max_trace = g.max_trace.max(tr);
                }
                _ => s.groups.push(Group {
                    t: d.t,
                    start: i,
                    end: i + 1,
                    max_trace: if tr.is_nan() { 0.0 } else { tr },
                }),
            }
            s.group_of.push(s.groups.len() - 1);
        }
        s.order.clear();
        s.order.extend(0..scan.len());
        for g in &s.groups {
            s.order[g.start..g.end].sort_unstable_by(|&a, &b| {
                scan[a]
                    .position
                    .x
                    .total_cmp(&scan[b].position.x)
                    .then(a.cmp(&b))
            });
        }
        s.sorted_x.clear();
        s.sorted_x
            .extend(s.order.iter().map(|&i| scan[i].position.x));
        mask
    }

    /// One scan (non-empty, time-sorted, filtered).
    fn step(&mut self, scan: &[Detection]) -> Result<(), TrackError> {
        let Some(last) = scan.last() else {
            return Ok(());
        };
        let scan_end = last.t;
        let n_d = scan.len();
        let mask = self.prepare(scan);
        let n_g = self.s.groups.len();

        // Predict every live track to every scan time, and gate.
        let s = &mut self.s;
        s.preds.clear();
        s.hyps.clear();
        let min_birth = self.config.initiation.min_detection_score;
        for (ti, track) in self.live.iter().enumerate() {
            let state = track
                .state()
                .ok_or(TrackError::BadHistory("live track without steps"))?;
            // Hysteresis: the score a detection of `sensor` needs to update this track.
            let cont = self.config.continuation_min_score;
            let min_score = |sensor: Modality| match cont {
                None => f64::NEG_INFINITY,
                Some(c) if track.confirmed && track.trusted.contains(sensor) => c,
                Some(_) => min_birth,
            };
            let first_hyp = s.hyps.len();
            for g in &s.groups {
                let pred = self.predictor.predict(state, g.t);
                let radius = self.hypothesiser.search_radius(&pred, g.max_trace);
                let (px, py, pz) = (pred.mean[0], pred.mean[1], pred.mean[2]);
                let xs = &s.sorted_x[g.start..g.end];
                let lo = xs.partition_point(|&x| x < px - radius);
                let hi = xs.partition_point(|&x| x <= px + radius);
                for &d in &s.order[g.start + lo..g.start + hi] {
                    let p = &scan[d].position;
                    if (p.y - py).abs() > radius
                        || (p.z - pz).abs() > radius
                        || scan[d].score < min_score(scan[d].sensor)
                    {
                        continue;
                    }
                    if let Some(ps) =
                        self.hypothesiser
                            .test(self.updater.as_ref(), &pred, &p.coords, &s.noise[d])
                    {
                        s.hyps.push(Hypothesis {
                            track: ti,
                            detection: d,
                            cost: ps.cost,
                            mahalanobis_sq: ps.mahalanobis_sq,
                            distance: ps.distance,
                        });
                    }
                }
                s.preds.push(pred);
            }
            s.hyps[first_hyp..].sort_unstable_by_key(|h| h.detection);
        }

        let n_t = self.live.len();
        self.associator.associate(
            n_t,
            n_d,
            &s.hyps,
            self.hypothesiser.miss_cost(),
            &mut s.assignment,
        )?;
        s.used.clear();
        s.used.resize(n_d, false);
        s.gated.clear();
        s.gated.resize(n_d, false);
        for h in &s.hyps {
            s.gated[h.detection] = true;
        }
        for a in s.assignment.iter().flatten() {
            if let Some(h) = s.hyps.get(*a) {
                s.used[h.detection] = true;
            }
        }

        // Update, confirm, delete.
        let cfg = &self.config;
        for (ti, track) in self.live.iter_mut().enumerate() {
            let counts = !cfg.count_only_seeing_sensors || track.sensors.intersects(mask);
            let mut cov_now: Option<StateMatrix> = None;
            if let Some(h) = s
                .assignment
                .get(ti)
                .copied()
                .flatten()
                .and_then(|a| s.hyps.get(a))
            {
                let d = &scan[h.detection];
                let pred = &s.preds[ti * n_g + s.group_of[h.detection]];
                match self
                    .updater
                    .update(pred, &d.position.coords, &s.noise[h.detection])
                {
                    Ok((post, innov)) => {
                        cov_now = Some(post.covariance);
                        track.steps.push(TrackStep {
                            t: d.t,
                            kind: StepKind::Hit {
                                sensor: d.sensor,
                                measurement: d.position,
                                detection_score: d.score,
                                mahalanobis_sq: innov.mahalanobis_sq,
                            },
                            predicted: Some(pred.clone()),
                            filtered: post,
                        });
                        track.hits += 1;
                        track.scans += 1;
                        track.consecutive_misses = 0;
                        track.last_hit = d.t;
                        track.sensors.insert(d.sensor);
                        if d.score >= cfg.initiation.min_detection_score {
                            track.trusted.insert(d.sensor);
                        }
                        let inc = cfg.score.hit(innov.log_likelihood(), d.score);
                        // A detection taken only through the hysteresis keeps the track alive
                        // but adds no evidence for it (it may lower the score): else a bird
                        // the classifier let through once would outscore the UAV on the
                        // kinematics of its doubted detections.
                        let doubted = cfg.continuation_min_score.is_some()
                            && (d.score.is_nan() || d.score < cfg.initiation.min_detection_score);
                        track.score += if doubted { inc.min(0.0) } else { inc };
                    }
                    Err(_) => self.stats.numerical_failures += 1,
                }
            }
            let cov_now = match cov_now {
                Some(c) => c,
                None => {
                    let pred = &s.preds[ti * n_g + n_g - 1];
                    if counts {
                        track.steps.push(TrackStep {
                            t: pred.t,
                            kind: StepKind::Miss,
                            predicted: Some(pred.clone()),
                            filtered: pred.clone(),
                        });
                        track.misses += 1;
                        track.scans += 1;
                        track.consecutive_misses += 1;
                        track.score += cfg.score.miss();
                    }
                    pred.covariance
                }
            };
            if !track.confirmed {
                match self.initiator.confirmation(track.hits, track.scans) {
                    Confirmation::Confirmed => {
                        track.confirmed = true;
                        track.confirmed_at = Some(scan_end);
                    }
                    Confirmation::Rejected => {
                        track.deleted = Some(Deletion {
                            t: scan_end,
                            reason: DeleteReason::NotConfirmed,
                        });
                    }
                    Confirmation::Pending => {}
                }
            }
            // Deletion is judged on scans that count for the track: a scan of a sensor blind
            // to it must not decide its fate (else a radar-only track would be judged at every
            // lidar frame, mid-way between radar messages, and die of a covariance that the
            // next radar message would have found normal).
            if track.deleted.is_none() && counts {
                if let Some(reason) = self.deleter.check(track, &cov_now, scan_end) {
                    track.deleted = Some(Deletion {
                        t: scan_end,
                        reason,
                    });
                }
            }
        }

        // Track coalescence: duplicates are deleted in favour of their survivor.
        self.merger.merge(
            &self.live,
            self.predictor.as_ref(),
            scan[0].t,
            scan_end,
            &mut s.merges,
        );
        for m in &s.merges {
            let Some(into) = self.live.get(m.survivor).map(|t| t.id) else {
                continue;
            };
            if let Some(t) = self.live.get_mut(m.absorbed) {
                t.deleted = Some(Deletion {
                    t: scan_end,
                    reason: DeleteReason::Merged { into },
                });
            }
        }

        // Move deleted tracks out (order kept).
        for t in self.live.extract_if(.., |t| t.deleted.is_some()) {
            if t.confirmed || cfg.keep_unconfirmed {
                self.finished.push(t);
            } else {
                self.stats.unconfirmed_dropped += 1;
            }
        }

        // Initiate from unassociated detections.
        for (d, det) in scan.iter().enumerate() {
            if s.used[d] || (cfg.initiation.suppress_in_gates && s.gated[d]) {
                continue;
            }
            if !self.initiator.accepts(det) {
                continue;
            }
            let state = self.initiator.initial_state(det, &s.noise[d]);
            let mut track = Track::born(
                TrackId(self.next_id),
                state,
                det.sensor,
                det.position,
                det.score,
                cfg.score.birth(det.score),
            );
            self.next_id += 1;
            self.stats.tracks_started += 1;
            if self.initiator.confirmation(1, 1) == Confirmation::Confirmed {
                track.confirmed = true;
                track.confirmed_at = Some(det.t);
            }
            self.live.push(track);
        }

        self.stats.scans += 1;
        self.stats.detections += n_d as u64;
        self.last_time = Some(scan_end);
        Ok(())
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
