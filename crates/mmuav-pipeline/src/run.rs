//! One sequence from sensor frames to positions at the query times.
//!
//! detect → score and correct (classifier, centre, bias) → track (the configured tracker, the
//! best track by score, stitched with its compatible fragments; RTS-smoothed for
//! [`Finish::Rts`]) → complete, smooth and extrapolate → evaluate at the queries. When no track
//! is found, the answer falls back to the rig's origin; [`SequenceResult::fallback`] says so.
//!
//! With [`crate::config::Stages::seed`] the sequence runs the public code's method instead
//! ([`crate::seed`], with the models' seed LSTM).
//!
//! The run is two halves, [`detect_and_score`] and [`finish_scored`], so that the same scored
//! detections can be finished again with another keep mask (the ablation's oracle,
//! [`crate::oracle`]); [`run_loaded`] is the one after the other.

use std::cmp::Reverse;
use std::time::Instant;

use mmuav_core::{Detection, Point, Stamped, Timestamp, UavType};
use mmuav_detect::{detect_candidates, GroundMap};
use mmuav_io::Sequence;
use mmuav_smooth::SmoothedTrajectory;
use mmuav_track::{Stitched, Track, Tracker};
use serde::Serialize;

use crate::config::LastResort;
use crate::sensors::SensorData;
use crate::{stage, Finish, PipelineConfig, PipelineError, PipelineModels};

/// Wall time of each stage, microseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Timings {
    pub load_us: u64,
    pub detect_us: u64,
    pub score_us: u64,
    pub track_us: u64,
    pub finish_us: u64,
}

impl Timings {
    pub fn total_us(&self) -> u64 {
        self.load_us + self.detect_us + self.score_us + self.track_us + self.finish_us
    }
}

/// What a sequence's run produced.
#[derive(Debug, Clone, Serialize)]
pub struct SequenceResult {
    pub name: String,
    pub queries: Vec<Timestamp>,
    pub positions: Vec<Point>,
    pub class: Option<UavType>,
    /// Every candidate's detection (scored and corrected), time-sorted.
    pub detections: Vec<Detection>,
    /// Whether each detection passed the classifier and lies on the answer (within
    /// [`PipelineConfig::used_radius_m`]).
    pub used: Vec<bool>,
    /// The tracked trajectory the answer was made from.
    pub track: Vec<Stamped<Point>>,
    pub fallback: Option<String>,
    pub timings: Timings,
    /// The lidar cue's probability per type (the size signature, [`crate::uavtype`]).
    pub lidar_type: Option<[f64; 4]>,
    /// What the type stage saw and decided ([`crate::vision`]); `None` when it did not run.
    pub type_stage: Option<crate::vision::TypeOutcome>,
    /// Where frames had more candidates than [`MAX_CANDIDATES_PER_FRAME`] (absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub candidate_cap: Option<CandidateCap>,
}

/// The most candidates one sensor's frame hands to scoring and tracking. Scoring costs about
/// 20 µs a candidate and tracking grows with them, so a frame of coincident dense points
/// (thousands of clusters) would cost without bound; real and simulated scenes have at most
/// a few dozen (16 in the real sample). Past it, the frame's first candidates in detection
/// order are kept, and the sequence's [`SequenceResult::candidate_cap`] says so.
pub const MAX_CANDIDATES_PER_FRAME: usize = 256;

/// A sequence whose frames hit the candidate cap: how many frames, and how many candidates
/// were left out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct CandidateCap {
    pub max_per_frame: usize,
    pub frames: u64,
    pub dropped: u64,
}

impl std::fmt::Display for CandidateCap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} frame(s) had more than {} candidates; {} candidates left out",
            self.frames, self.max_per_frame, self.dropped
        )
    }
}

/// Keeps at most `max` candidates of each sensor's frame (candidates are time-sorted, a
/// frame's contiguous), the first in detection order; `None` where no frame had more.
pub fn cap_candidates(
    candidates: &mut Vec<mmuav_detect::Candidate>,
    max: usize,
) -> Option<CandidateCap> {
    let mut cap = CandidateCap {
        max_per_frame: max,
        frames: 0,
        dropped: 0,
    };
    let mut run: Option<(Timestamp, mmuav_core::Sensor, usize)> = None;
    let mut counted_frame = false;
    candidates.retain(|c| {
        let n = match run {
            Some((t, s, n)) if t == c.t && s == c.sensor => n + 1,
            _ => {
                counted_frame = false;
                1
            }
        };
        run = Some((c.t, c.sensor, n));
        if n <= max {
            return true;
        }
        if !counted_frame {
            cap.frames += 1;
            counted_frame = true;
        }
        cap.dropped += 1;
        false
    });
    (cap.frames > 0).then_some(cap)
}

fn us(since: Instant) -> u64 {
    u64::try_from(since.elapsed().as_micros()).unwrap_or(u64::MAX)
}

/// Loads and runs one sequence.
pub fn run_sequence(
    seq: &Sequence,
    queries: &[Timestamp],
    cfg: &PipelineConfig,
    models: &PipelineModels,
) -> Result<SequenceResult, PipelineError> {
    run_sequence_with_ground(seq, queries, cfg, models).map(|(r, _)| r)
}

/// [`run_sequence`], also handing back the ground its detection stage estimated: with the
/// result's detections, what [`finish_scored`] needs to finish the same sequence again (the
/// ablation's oracle, [`crate::oracle`]).
pub fn run_sequence_with_ground(
    seq: &Sequence,
    queries: &[Timestamp],
    cfg: &PipelineConfig,
    models: &PipelineModels,
) -> Result<(SequenceResult, Option<GroundMap>), PipelineError> {
    let clock = Instant::now();
    let data = SensorData::load(seq).map_err(|e| e.in_sequence(&seq.name))?;
    let load_us = us(clock);
    let (mut r, ground) = run_loaded_with_ground(&seq.name, &data, queries, cfg, models)
        .map_err(|e| e.in_sequence(&seq.name))?;
    r.timings.load_us = load_us;
    Ok((r, ground))
}

/// Runs one sequence already in memory.
pub fn run_loaded(
    name: &str,
    data: &SensorData,
    queries: &[Timestamp],
    cfg: &PipelineConfig,
    models: &PipelineModels,
) -> Result<SequenceResult, PipelineError> {
    run_loaded_with_ground(name, data, queries, cfg, models).map(|(r, _)| r)
}

fn run_loaded_with_ground(
    name: &str,
    data: &SensorData,
    queries: &[Timestamp],
    cfg: &PipelineConfig,
    models: &PipelineModels,
) -> Result<(SequenceResult, Option<GroundMap>), PipelineError> {
    if cfg.stages.seed {
        let model = models.seed.as_ref().ok_or_else(|| {
            PipelineError::Data(
                "the seed method needs its LSTM weights: --weights FILE (the public code's \
                 lstm_model.pth, or a .safetensors of the same tensors) or a models folder \
                 with seed/lstm.safetensors (from `mmuav train`)"
                    .to_string(),
            )
        })?;
        let mut r = crate::seed::run_seed_loaded(name, data, queries, model)?.result;
        // The seed method is the public code's pose method; its type comes from the same
        // type stage as every method's: the lidar cue of the detections on its answer here,
        // the cameras' where the models have them ([`crate::vision::apply`]).
        (r.class, r.lidar_type) = lidar_cue(&r.detections, &r.used, models);
        return Ok((r, None));
    }
    let s = detect_and_score(data, cfg, models)?;
    let mut r = finish_scored(name, s.scored, s.ground.as_ref(), queries, cfg, models)?;
    r.candidate_cap = s.cap;
    r.timings.detect_us = s.timings.detect_us;
    r.timings.score_us = s.timings.score_us;
    Ok((r, s.ground))
}

/// A sequence detected and scored: the part of a run before tracking.
#[derive(Debug, Clone)]
pub struct ScoredSequence {
    /// Every candidate's detection, scored and corrected, with the classifier's verdict.
    pub scored: stage::Scored,
    /// The ground the Mid-360's background model estimated, if any.
    pub ground: Option<GroundMap>,
    /// `detect_us` and `score_us` filled, the rest zero.
    pub timings: Timings,
    /// Where frames hit [`MAX_CANDIDATES_PER_FRAME`].
    pub cap: Option<CandidateCap>,
}

/// The first half of a run: detect → score and correct.
pub fn detect_and_score(
    data: &SensorData,
    cfg: &PipelineConfig,
    models: &PipelineModels,
) -> Result<ScoredSequence, PipelineError> {
    let mut timings = Timings::default();
    let clock = Instant::now();
    let detected = detect_candidates(&data.mid360, &data.avia, &data.radar, &cfg.detect)?;
    let (mut cands, ground) = (detected.candidates, detected.ground);
    let cap = cap_candidates(&mut cands, MAX_CANDIDATES_PER_FRAME);
    timings.detect_us = us(clock);

    let clock = Instant::now();
    let scored = stage::score(&cands, cfg, models)?;
    drop(cands);
    timings.score_us = us(clock);
    Ok(ScoredSequence {
        scored,
        ground,
        timings,
        cap,
    })
}

/// What the tracker gets of `scored`: the detections `scored.keep` marks, where a doubted lidar
/// detection (kept for the hysteresis, under `cfg.threshold`) lies at least
/// [`PipelineConfig::continuation_min_height_m`] above `ground` (the rig's frame without one).
pub fn tracker_input(
    scored: &stage::Scored,
    ground: Option<&GroundMap>,
    cfg: &PipelineConfig,
) -> Vec<Detection> {
    let mut kept = scored.kept();
    if cfg.continuation_threshold.is_some() {
        let threshold = f64::from(cfg.threshold);
        kept.retain(|d| {
            // NaN scores are doubted too (they pass the hysteresis as doubted hits).
            !d.sensor.is_lidar()
                || d.score >= threshold
                || height_above(ground, &d.position) >= cfg.continuation_min_height_m
        });
    }
    kept
}

/// `p`'s height above the Mid-360's ground under it (above the rig's frame without one).
fn height_above(ground: Option<&GroundMap>, p: &Point) -> f64 {
    p.z - ground.map_or(0.0, |g| g.height_at(p.x, p.y))
}

/// `line`'s positions at its inliers' times (indices into `detections`) that pass `keep`.
fn line_points(
    line: &mmuav_track::RadarLine,
    detections: &[Detection],
    keep: impl Fn(Timestamp) -> bool,
) -> Vec<Stamped<Point>> {
    line.inliers
        .iter()
        .filter_map(|&i| detections.get(i))
        .filter(|d| keep(d.t))
        .map(|d| Stamped::new(d.t, line.position(d.t)))
        .collect()
}

/// How a radar line took a short pick's place: the pick's span, the line's, and whether it is
/// the same object (the line then answers around the pick).
#[derive(Debug, Clone, Copy)]
struct LineOverPick {
    span_s: f64,
    line_span_s: f64,
    same: bool,
}

/// Where `track` (the pick) spans less than [`PipelineConfig::radar_line_short_pick_s`] and a
/// radar line in `detections` spans at least twice as long: the answer's points (the pick where
/// it is and the line around it when the line passes the pick's middle within its gate, else
/// the line alone) and how. `None` leaves the pick.
fn line_over_short_pick(
    track: &[Stamped<Point>],
    detections: &[Detection],
    cfg: &PipelineConfig,
) -> Option<(Vec<Stamped<Point>>, LineOverPick)> {
    let (lc, short_s) = (cfg.radar_line.as_ref()?, cfg.radar_line_short_pick_s?);
    let (a, b) = (track.first()?, track.last()?);
    let span_s = b.t.secs_since(a.t);
    if span_s >= short_s {
        return None;
    }
    let line = mmuav_track::find_radar_line(detections, lc)?;
    let all = line_points(&line, detections, |_| true);
    let line_span_s = match (all.first(), all.last()) {
        (Some(x), Some(y)) => y.t.secs_since(x.t),
        _ => 0.0,
    };
    if line_span_s < 2.0 * span_s.max(lc.pair_min_s) {
        return None;
    }
    let mid = track.get(track.len() / 2)?;
    let q = line.position(mid.t);
    let same = (q - mid.value).norm() <= lc.gate_m.max(lc.gate_per_m * q.coords.norm());
    let points = if same {
        let mut around = line_points(&line, detections, |t| t < a.t || t > b.t);
        around.extend_from_slice(track);
        around.sort_by_key(|p| p.t);
        around
    } else {
        all
    };
    Some((
        points,
        LineOverPick {
            span_s,
            line_span_s,
            same,
        },
    ))
}

/// The second half of a run: track the detections `scored.keep` marks → complete, smooth and
/// extrapolate → evaluate at `queries` → the type. `ground` bounds the extrapolation (see
/// [`detect_and_score`]). The result's timings have `track_us` and `finish_us` filled.
pub fn finish_scored(
    name: &str,
    scored: stage::Scored,
    ground: Option<&GroundMap>,
    queries: &[Timestamp],
    cfg: &PipelineConfig,
    models: &PipelineModels,
) -> Result<SequenceResult, PipelineError> {
    let mut timings = Timings::default();
    let clock = Instant::now();
    let kept = tracker_input(&scored, ground, cfg);
    let judging = match (cfg.track_judge, &models.for_config(cfg).judge) {
        (Some(veto), Some(judge)) => {
            detection_span(&scored.detections).map(|span| Judging { judge, span, veto })
        }
        _ => None,
    };
    let Chosen {
        points: mut track,
        probability: pick_probability,
    } = chosen_track(&kept, cfg, |_| true, judging)?;
    drop(kept);
    // A pick that spans only a moment against a radar target on a line over far longer.
    let line_over_pick = match line_over_short_pick(&track, &scored.detections, cfg) {
        Some((points, how)) => {
            track = points;
            Some(how)
        }
        None => None,
    };
    // No pick (nothing confirmed, or only a fixed reflector): the last resort, over what the
    // classifier doubted (see `LastResort`), before the rig's origin. Also against a pick no
    // lidar saw, where the last resort's track has lidar hits over far longer.
    let mut relaxed = false;
    let mut over_radar_pick = None;
    if let Some(lr) = cfg.last_resort {
        let radar_pick = match (track.is_empty(), cfg.last_resort_over_radar_pick) {
            (false, Some(ratio)) if line_over_pick.is_none() => {
                let kept_lidar = scored
                    .detections
                    .iter()
                    .zip(&scored.keep)
                    .filter(|(d, k)| **k && d.sensor.is_lidar())
                    .map(|(d, _)| d);
                (!on_points(&track, kept_lidar, cfg.used_radius_m)).then_some(ratio)
            }
            _ => None,
        };
        if track.is_empty() || radar_pick.is_some() {
            let Chosen {
                points: alt,
                probability: alt_probability,
            } = last_resort_track(&scored, ground, cfg, &lr, judging)?;
            match radar_pick {
                None => {
                    track = alt;
                    relaxed = !track.is_empty();
                }
                Some(ratio) => {
                    let lidar = scored.detections.iter().filter(|d| d.sensor.is_lidar());
                    let (pick_s, alt_s) = (points_span_s(&track), points_span_s(&alt));
                    // Where the judge weighed both, it must find the last resort's likelier.
                    let judged_likelier = match (alt_probability, pick_probability) {
                        (Some(a), Some(p)) => a > p,
                        _ => true,
                    };
                    if alt_s >= ratio * pick_s
                        && judged_likelier
                        && on_points(&alt, lidar, cfg.used_radius_m)
                    {
                        track = alt;
                        relaxed = true;
                        over_radar_pick = Some((pick_s, alt_s));
                    }
                }
            }
        }
    }
    // Still nothing: a sparse radar target on a line over the whole sequence (see
    // `mmuav_track::radar_line`), before the rig's origin.
    let mut on_line = None;
    if let (true, Some(lc)) = (track.is_empty(), &cfg.radar_line) {
        if let Some(line) = mmuav_track::find_radar_line(&scored.detections, lc) {
            track = line_points(&line, &scored.detections, |_| true);
            on_line = Some(line.inliers.len());
        }
    }
    timings.track_us = us(clock);

    let clock = Instant::now();
    let (fitted, hold, mut fallback) = fit(&track, ground, cfg);
    if relaxed && fallback.is_none() {
        fallback = Some(match over_radar_pick {
            Some((pick_s, alt_s)) => format!(
                "the pick, no lidar's, spans {pick_s:.1} s: the last-resort pass's lidar track over {alt_s:.1} s answers"
            ),
            None => "no track picked: the last-resort pass's track in the air".to_string(),
        });
    }
    if let (Some(how), None) = (line_over_pick, &fallback) {
        fallback = Some(format!(
            "the pick spans {:.1} s: a radar target on a line over {:.1} s answers{}",
            how.span_s,
            how.line_span_s,
            if how.same { " around it" } else { " instead" }
        ));
    }
    if let (Some(n), None) = (on_line, &fallback) {
        fallback = Some(format!(
            "no track picked: {n} radar returns on one constant-velocity line"
        ));
    }
    let answer = |t: Timestamp| fitted.as_ref().map_or(hold, |f| f.position(t));
    let positions: Vec<Point> = queries.iter().map(|&q| answer(q)).collect();
    let on_answer = |d: &Detection| (answer(d.t) - d.position).norm() < cfg.used_radius_m;
    let used: Vec<bool> = scored
        .detections
        .iter()
        .zip(&scored.keep)
        .map(|(d, k)| (*k || relaxed) && on_answer(d))
        .collect();
    let (class, lidar_type) = lidar_cue(&scored.detections, &used, models);
    timings.finish_us = us(clock);
    Ok(SequenceResult {
        name: name.to_string(),
        queries: queries.to_vec(),
        positions,
        class,
        detections: scored.detections,
        used,
        track,
        fallback,
        timings,
        lidar_type,
        type_stage: None,
        candidate_cap: None,
    })
}

/// The last-resort pass: the UAV's track among what the classifier doubted too (every
/// detection from `lr.threshold`), kept to tracks in the air (see [`LastResort`]); empty
/// without one.
fn last_resort_track(
    scored: &stage::Scored,
    ground: Option<&GroundMap>,
    cfg: &PipelineConfig,
    lr: &LastResort,
    judging: Option<Judging<'_>>,
) -> Result<Chosen, PipelineError> {
    let (all, relaxed_cfg) = last_resort_input(scored, cfg, lr);
    chosen_track(
        &all,
        &relaxed_cfg,
        last_resort_airborne(ground, lr),
        judging,
    )
}

/// What the last-resort pass tracks: every detection from `lr.threshold`, under `cfg` with
/// that threshold and no hysteresis.
pub fn last_resort_input(
    scored: &stage::Scored,
    cfg: &PipelineConfig,
    lr: &LastResort,
) -> (Vec<Detection>, PipelineConfig) {
    let all: Vec<Detection> = scored
        .detections
        .iter()
        .filter(|d| d.score >= f64::from(lr.threshold))
        .cloned()
        .collect();
    let relaxed_cfg = PipelineConfig {
        threshold: lr.threshold,
        continuation_threshold: None,
        ..cfg.clone()
    };
    (all, relaxed_cfg)
}

/// The tracks the last-resort pass may pick: in the air above `ground`, seen solidly over long
/// enough (see [`LastResort`]).
pub fn last_resort_airborne<'a>(
    ground: Option<&'a GroundMap>,
    lr: &'a LastResort,
) -> impl Fn(&Track) -> bool + 'a {
    move |t: &Track| {
        let span = t.hit_span_s();
        span >= lr.min_span_s
            && f64::from(t.hits()) >= lr.min_hit_rate_hz * span
            && t.mean_hit_position()
                .is_some_and(|p| height_above(ground, &p) >= lr.min_height_m)
    }
}

/// Seconds from the first to the last of `points` (0 for fewer than two).
fn points_span_s(points: &[Stamped<Point>]) -> f64 {
    match (points.first(), points.last()) {
        (Some(a), Some(b)) => b.t.secs_since(a.t),
        _ => 0.0,
    }
}

/// Whether one of `detections` lies on `points`: within `radius_m` of the point at its own
/// time (`points` sorted by time, as a track's are).
fn on_points<'a>(
    points: &[Stamped<Point>],
    detections: impl IntoIterator<Item = &'a Detection>,
    radius_m: f64,
) -> bool {
    detections.into_iter().any(|d| {
        let i = points.partition_point(|p| p.t < d.t);
        points
            .get(i)
            .is_some_and(|p| p.t == d.t && (p.value - d.position).norm() < radius_m)
    })
}

/// The lidar size cue's type and probabilities over the lidar detections `used` marks (those
/// on the answer).
fn lidar_cue(
    detections: &[Detection],
    used: &[bool],
    models: &PipelineModels,
) -> (Option<UavType>, Option<[f64; 4]>) {
    let uav_lidar: Vec<Detection> = detections
        .iter()
        .zip(used)
        .filter(|(d, u)| **u && d.sensor.is_lidar())
        .map(|(d, _)| d.clone())
        .collect();
    (
        models.uav_type.predict(&uav_lidar),
        models.uav_type.probabilities(&uav_lidar),
    )
}

/// The UAV's stitched trajectory from the kept detections ([`track_stage_among`]) among the
/// tracks `eligible` admits, as points; empty without one.
fn chosen_track(
    kept: &[Detection],
    cfg: &PipelineConfig,
    eligible: impl Fn(&Track) -> bool,
    judging: Option<Judging<'_>>,
) -> Result<Chosen, PipelineError> {
    let (_, picked) = track_stage_picked(kept, cfg, eligible, judging)?;
    Ok(picked
        .map(|p| Chosen {
            points: p
                .stitched
                .points
                .into_iter()
                .map(|q| Stamped::new(q.t, q.position))
                .collect(),
            probability: p.probability,
        })
        .unwrap_or_default())
}

/// A chosen trajectory as points (empty without one), and the judge's probability that its
/// seed track is the UAV, where a judge weighed it.
#[derive(Debug, Clone, Default)]
struct Chosen {
    points: Vec<Stamped<Point>>,
    probability: Option<f64>,
}

/// The track completed and smoothed: the fitted trajectory, or (without one) the point to hold
/// at every time, and why the answer fell back, if it did.
fn fit(
    track: &[Stamped<Point>],
    ground: Option<&GroundMap>,
    cfg: &PipelineConfig,
) -> (Option<SmoothedTrajectory>, Point, Option<String>) {
    let mut fallback = None;
    // The UAV cannot be extrapolated into the ground: where the Mid-360 found it, the lower of
    // its heights under the track's two ends (plus a landed UAV's clearance) bounds the ends.
    let mut smooth = cfg.smooth;
    if let (Some(g), Some(first), Some(last)) = (ground, track.first(), track.last()) {
        let floor = g
            .height_at(first.value.x, first.value.y)
            .min(g.height_at(last.value.x, last.value.y))
            + cfg.ground_clearance_m;
        smooth.extrapolation = smooth.extrapolation.with_ground(floor);
    }
    let fitted = if track.len() >= 2 {
        match SmoothedTrajectory::fit(track, &smooth) {
            Ok(f) => Some(f),
            Err(e) => {
                fallback = Some(format!(
                    "smoothing failed ({e}); holding the track's median"
                ));
                None
            }
        }
    } else {
        None
    };
    let hold = if fitted.is_some() {
        Point::origin()
    } else {
        // Without a track, the scattered kept detections are no better a guess than the rig.
        let src: Vec<Point> = track.iter().map(|s| s.value).collect();
        let p = median(&src);
        if fallback.is_none() {
            fallback = Some(match (&p, track.is_empty()) {
                (Some(_), _) => "track too short: its median".to_string(),
                (None, _) => "no track: the rig's origin".to_string(),
            });
        }
        p.unwrap_or_else(Point::origin)
    };
    (fitted, hold, fallback)
}

/// The tracking stage: every track the configured tracker builds from `kept` (less those whose
/// score is not above [`PipelineConfig::min_track_score`]) and the UAV's stitched trajectory.
pub fn track_stage(
    kept: &[Detection],
    cfg: &PipelineConfig,
) -> Result<(Vec<Track>, Option<Stitched>), PipelineError> {
    track_stage_among(kept, cfg, |_| true)
}

/// [`track_stage`] with only the tracks `eligible` admits kept for the selection.
pub fn track_stage_among(
    kept: &[Detection],
    cfg: &PipelineConfig,
    eligible: impl Fn(&Track) -> bool,
) -> Result<(Vec<Track>, Option<Stitched>), PipelineError> {
    track_stage_judged(kept, cfg, eligible, None)
}

/// A track judge at work on one sequence: the judge, the sequence's span (its first and last
/// detection time), which the evidence rows measure coverage against, and when it overrules
/// the picker's rules.
#[derive(Debug, Clone, Copy)]
pub struct Judging<'a> {
    pub judge: &'a mmuav_learn::TrackJudge,
    pub span: (Timestamp, Timestamp),
    pub veto: crate::config::JudgeVeto,
}

impl Judging<'_> {
    /// The judge's probability that `track` is the UAV.
    pub fn probability(&self, track: &Track) -> f64 {
        self.judge
            .probability(&mmuav_track::evidence::track_features(track, self.span))
    }
}

/// [`track_stage_among`], with `judging`'s veto where given: the picker's rules choose the best
/// track, and the eligible track the judge finds likeliest the UAV (ties go to the higher
/// score, then the lower id) takes its place where the judge gives it at least
/// [`crate::config::JudgeVeto::sure`] and the rules' pick less than
/// [`crate::config::JudgeVeto::doubt`] (where the rules pick nothing, a sure judge still
/// picks). With [`PipelineConfig::backward`] the trajectory's points start with the backward
/// pass's head ([`mmuav_track::extend_back`]), which no track id names.
pub fn track_stage_judged(
    kept: &[Detection],
    cfg: &PipelineConfig,
    eligible: impl Fn(&Track) -> bool,
    judging: Option<Judging<'_>>,
) -> Result<(Vec<Track>, Option<Stitched>), PipelineError> {
    let (tracks, picked) = track_stage_picked(kept, cfg, eligible, judging)?;
    Ok((tracks, picked.map(|p| p.stitched)))
}

/// The trajectory [`track_stage_judged`] picks, and the judge's probability that its seed
/// track is the UAV (`None` without a judge).
#[derive(Debug, Clone)]
pub struct Picked {
    pub stitched: Stitched,
    pub probability: Option<f64>,
}

/// [`track_stage_judged`], with the judge's verdict on the pick.
pub fn track_stage_picked(
    kept: &[Detection],
    cfg: &PipelineConfig,
    eligible: impl Fn(&Track) -> bool,
    judging: Option<Judging<'_>>,
) -> Result<(Vec<Track>, Option<Picked>), PipelineError> {
    let mut tracker = Tracker::new(cfg.tracker_config())?;
    tracker.process(kept)?;
    let picker = tracker.picker();
    let mut tracks = tracker.into_tracks();
    // A track whose score (a log-likelihood ratio) is not above `min_track_score` is likelier
    // clutter than a target: radar clutter can string a few returns into a confirmed track.
    tracks.retain(|t| cfg.min_track_score.is_none_or(|min| t.score() > min) && eligible(t));
    let smooth = cfg.stages.finish == Finish::Rts;
    let rules = picker.best_track(&tracks);
    // The judge's veto: its likeliest track takes the rules' place where it is sure of that
    // one and doubts the rules' pick; where the rules pick nothing, they doubt every track.
    let mut pick = rules;
    if let Some(j) = judging {
        let mut best: Option<(f64, &Track)> = None;
        // The rules pick an eligible track, so the loop meets it.
        let mut p_rules = rules.is_none().then_some(0.0);
        for t in tracks.iter().filter(|t| picker.eligible(t)) {
            let p = j.probability(t);
            if rules.is_some_and(|r| r.id() == t.id()) {
                p_rules = Some(p);
            }
            let better = best.is_none_or(|(bp, b)| {
                p > bp || (p == bp && (t.score(), Reverse(t.id())) > (b.score(), Reverse(b.id())))
            });
            if better {
                best = Some((p, t));
            }
        }
        if let Some((p, t)) = best {
            let p_rules = p_rules
                .or_else(|| rules.map(|r| j.probability(r)))
                .unwrap_or(0.0);
            if p >= j.veto.sure && p_rules < j.veto.doubt {
                pick = Some(t);
            }
        }
    }
    let Some(pick) = pick else {
        return Ok((tracks, None));
    };
    let mut stitched = picker.trajectory_from(&tracks, pick.id(), smooth)?;
    if let Some(backward) = &cfg.backward {
        let first = stitched
            .track_ids
            .first()
            .and_then(|id| tracks.iter().find(|t| t.id() == *id));
        if let Some(first) = first {
            let mut head = mmuav_track::extend_back(
                kept,
                &stitched,
                first,
                &cfg.tracker_config(),
                backward,
                smooth,
            )?;
            head.append(&mut stitched.points);
            stitched.points = head;
        }
    }
    let probability = judging.map(|j| j.probability(pick));
    Ok((
        tracks,
        Some(Picked {
            stitched,
            probability,
        }),
    ))
}

/// The first and last time of `detections` (`None` without any).
pub fn detection_span(detections: &[Detection]) -> Option<(Timestamp, Timestamp)> {
    let lo = detections.iter().map(|d| d.t).min()?;
    let hi = detections.iter().map(|d| d.t).max()?;
    Some((lo, hi))
}

/// Per-axis median.
fn median(points: &[Point]) -> Option<Point> {
    if points.is_empty() {
        return None;
    }
    let axis = |f: fn(&Point) -> f64| {
        let mut v: Vec<f64> = points.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    Some(Point::new(axis(|p| p.x), axis(|p| p.y), axis(|p| p.z)))
}

/// Runs every sequence (in parallel; results in the sequences' order). `queries` maps sequence
/// names to query times (a query CSV); without it each sequence answers its own ground-truth
/// or Mid-360 stems (see [`crate::query`]). Sequences without query times are skipped.
pub fn run_dataset(
    seqs: &[Sequence],
    queries: Option<&std::collections::BTreeMap<String, Vec<Timestamp>>>,
    cfg: &PipelineConfig,
    models: &PipelineModels,
    on_done: &(dyn Fn(&str) + Sync),
) -> Result<Vec<SequenceResult>, PipelineError> {
    let mut out = each_sequence(seqs, queries, on_done, &|s, q| {
        run_sequence(s, q, cfg, models)
    })?;
    crate::vision::apply(seqs, out.iter_mut().collect(), models)?;
    Ok(out)
}

/// [`run_dataset`] over sequence folders, for the answers alone: each worker indexes its
/// sequence when it gets to it, and each result is cut to its answer (name, queries,
/// positions, type, fallback, timings, lidar cue) as soon as its sequence is done, so that
/// memory does not grow with the index and the detections of every sequence. Where the
/// models have a type stage, which decides over all sequences at once, this is
/// [`run_dataset`] itself. The submission rows are the same as [`run_dataset`]'s.
pub fn run_folders_answers(
    folders: &[mmuav_io::SequenceFolder],
    queries: Option<&std::collections::BTreeMap<String, Vec<Timestamp>>>,
    cfg: &PipelineConfig,
    models: &PipelineModels,
    on_done: &(dyn Fn(&str) + Sync),
) -> Result<Vec<SequenceResult>, PipelineError> {
    use rayon::prelude::*;
    if models.vision.is_some() {
        let seqs = folders
            .iter()
            .map(mmuav_io::SequenceFolder::open)
            .collect::<Result<Vec<_>, _>>()?;
        return run_dataset(&seqs, queries, cfg, models, on_done);
    }
    let out: Vec<Option<SequenceResult>> = folders
        .par_iter()
        .map(|f| {
            let s = f.open()?;
            let (q, _) = crate::query::query_times(&s, queries);
            let r = if q.is_empty() {
                Ok(None)
            } else {
                run_sequence(&s, &q, cfg, models).map(|r| Some(r.answer_only()))
            };
            on_done(&s.name);
            r
        })
        .collect::<Result<_, _>>()?;
    Ok(out.into_iter().flatten().collect())
}

impl SequenceResult {
    /// The result less its detections, their use and the track (what a trace shows).
    pub fn answer_only(mut self) -> Self {
        self.detections = Vec::new();
        self.used = Vec::new();
        self.track = Vec::new();
        self
    }
}

/// [`run_dataset`] with each sequence's ground ([`run_sequence_with_ground`]).
pub fn run_dataset_with_ground(
    seqs: &[Sequence],
    queries: Option<&std::collections::BTreeMap<String, Vec<Timestamp>>>,
    cfg: &PipelineConfig,
    models: &PipelineModels,
    on_done: &(dyn Fn(&str) + Sync),
) -> Result<Vec<(SequenceResult, Option<GroundMap>)>, PipelineError> {
    let mut out = each_sequence(seqs, queries, on_done, &|s, q| {
        run_sequence_with_ground(s, q, cfg, models)
    })?;
    crate::vision::apply(seqs, out.iter_mut().map(|(r, _)| r).collect(), models)?;
    Ok(out)
}

type RunOne<'a, T> = dyn Fn(&Sequence, &[Timestamp]) -> Result<T, PipelineError> + Sync + 'a;

/// `run` on every sequence with query times, in parallel, in the sequences' order.
fn each_sequence<T: Send>(
    seqs: &[Sequence],
    queries: Option<&std::collections::BTreeMap<String, Vec<Timestamp>>>,
    on_done: &(dyn Fn(&str) + Sync),
    run: &RunOne<'_, T>,
) -> Result<Vec<T>, PipelineError> {
    use rayon::prelude::*;
    let out: Vec<Option<T>> = seqs
        .par_iter()
        .map(|s| {
            let (q, _) = crate::query::query_times(s, queries);
            let r = if q.is_empty() {
                Ok(None)
            } else {
                run(s, &q).map(Some)
            };
            on_done(&s.name);
            r
        })
        .collect::<Result<_, _>>()?;
    Ok(out.into_iter().flatten().collect())
}

/// The submission rows of a run, sequence by sequence, in query order.
pub fn submission_rows(results: &[SequenceResult]) -> Vec<mmuav_io::csv::ResultRow> {
    results
        .iter()
        .flat_map(|r| {
            r.queries
                .iter()
                .zip(&r.positions)
                .map(move |(t, p)| mmuav_io::csv::ResultRow {
                    sequence: r.name.clone(),
                    t: *t,
                    position: Some(*p),
                    class: r.class,
                })
        })
        .collect()
}
