//! The methods and the stages between them, and every value the pipeline was tuned with.
//!
//! Three methods, each a baseline for the next:
//!
//! * `seed` is the public code of the challenge winner, step by step ([`crate::seed`]): Avia
//!   thinning, Mid-360 windows with a plain LSTM, one fusion DBSCAN, per-frame centroids,
//!   Stone Soup's tracker, the union of the surviving tracks, linear interpolation.
//! * `report` (called `original` before the public code was reproduced; the name stays as an
//!   alias) is the winner's *report* where it says more than the code: both lidars clustered
//!   by DBSCAN eps 2 m / 10 points over non-overlapping 20-frame windows, one candidate per
//!   cluster and window, the attention-LSTM, PointNet centre and polynomial bias of the
//!   report, a CV Kalman filter with q = 0.15 and R = 0.001 I, a 3 m gate, deletion at
//!   covariance trace 30, lidar only, the best single track, AR(3) completion, a smoothing
//!   spline with s = 0.5 and linear extrapolation. Its departures from the public code: it
//!   clusters and classifies the Avia (the code only thins it), feeds the tracker one
//!   window centroid per cluster instead of per-frame centroids, has no fusion DBSCAN, picks
//!   one track instead of the union of the surviving ones, and adds the report's attention,
//!   PointNet centre, bias correction, AR(3) and spline.
//! * `full` is this project's method.
//!
//! The ablation ([`crate::ablation::ladder`]) starts at `seed`, then `report`, then adds one
//! improvement at a time up to `full`.
//!
//! Every threshold of the pipeline is a field of [`PipelineConfig`] (or of the detector's,
//! tracker's and smoother's configurations it holds); the values [`PipelineConfig::from_stages`]
//! sets in those are the constants below. Each says what it is, its unit, and where it was
//! tuned ("not tuned" where it was a choice).

use mmuav_core::Sensor;
use mmuav_detect::DetectConfig;
use mmuav_smooth::{Extrapolation, SmoothConfig, Smoothing, SmoothingFactor};
use mmuav_track::TrackerConfig;
use serde::{Deserialize, Serialize};

/// The named methods of `mmuav run --method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The public code's method ([`crate::seed`]).
    Seed,
    /// The report's method (formerly `original`).
    #[serde(alias = "original")]
    Report,
    /// This project's method (RTS-smoothed track, bounded-velocity extrapolation).
    Full,
    /// `full` with the paper's finish instead of the RTS smoother: AR(3) completion and a
    /// smoothing spline (sized to the noise) over the filtered track.
    FullSpline,
}

/// How the chosen track becomes positions at the query times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Finish {
    /// AR(3) completion, splrep s = 0.5, linear extrapolation (the report's; formerly
    /// `original`).
    #[serde(alias = "original")]
    Report,
    /// AR(3) completion, a smoothing spline sized to the noise, bounded-velocity extrapolation.
    Spline,
    /// Fixed-interval RTS smoothing of the track, then bounded-velocity extrapolation.
    Rts,
}

/// How the ends beyond the first and last detection are extrapolated (both non-original
/// finishes): the end velocity, bounded to a UAV's top speed, decaying with a time constant long
/// enough for a cruising UAV.
fn extrapolation() -> Extrapolation {
    Extrapolation::BoundedVelocity {
        max_speed: EXTRAPOLATION_MAX_SPEED_MPS,
        tau_s: EXTRAPOLATION_TAU_S,
        window_s: EXTRAPOLATION_WINDOW_S,
        ground_z: None,
    }
}

/// Top speed the extrapolated end velocity is bounded to, m/s. Not tuned: the fastest simulated
/// flight (4 to 12 m/s, `mmuav-sim`), chosen with the time constant in commit 83b9567.
pub const EXTRAPOLATION_MAX_SPEED_MPS: f64 = 12.0;

/// Time constant of the extrapolated velocity's decay, seconds. Tuned on the development splits
/// (seeds 99 and 4242, commit 83b9567): long enough for a cruising UAV.
pub const EXTRAPOLATION_TAU_S: f64 = 6.0;

/// Length of the track's end over which the end velocity is estimated, seconds. Not tuned:
/// chosen with the time constant (commit 83b9567).
pub const EXTRAPOLATION_WINDOW_S: f64 = 1.0;

/// The RTS finish's smoothing factor per track point, m² (the spline's `s` is this × points).
/// Not tuned: set with the first pipeline (commit 344daa9); no tuning is recorded.
pub const RTS_SMOOTHING_PER_POINT: f64 = 0.0025;

/// The fused tracker's smallest extent (metres) a track must move to win the selection. Not
/// tuned: switched off (commit b3306b1). The tracker's default takes tracks that never move
/// 2 m for static clutter; here the background model and the classifier have removed static
/// structure already, and a UAV hovering near the rig (the real sample) must win on its score.
pub const FUSED_MIN_EXTENT_M: f64 = 0.0;

/// The fused tracker's fixed-reflector rule: a track only the radar saw whose hit positions
/// spread (RMS) less than this fraction of their range gives way to a moving track a lidar saw
/// ([`mmuav_track::SelectionConfig::radar_still_per_m`]). Set from the radar's noise, not
/// tuned: its 1.5° angle noise is 0.026 per metre of range and filtering shrinks it, so a fixed
/// reflector stays well under 0.04 while a UAV that flies a few metres at 50 m exceeds it.
/// Checked on the development worlds (`mmuav worlds`, seeds 9002-9007 and 20261217-22) and
/// the development splits d5150 and d6160: no sequence got worse.
pub const FUSED_RADAR_STILL_PER_M: f64 = 0.04;

/// Hits a moving radar-only track needs to take the place of a still radar-only one where no
/// moving lidar track does ([`mmuav_track::SelectionConfig::radar_moving_rival_min_hits`]),
/// and the time from its start to its last hit, seconds. Tuned on the development worlds of
/// `mmuav worlds --models builtin --test 20 --seed 20261230` (and the failing sequences of seed
/// 20261224): 15 hits took a far UAV (130 m, 15-19 radar hits) from a reflector in `urban`,
/// 30 did not; 2 s keeps out the 1.4 s radar clutter track of `tests/selection.rs`.
pub const FUSED_RADAR_MOVING_RIVAL_MIN_HITS: u32 = 15;
pub const FUSED_RADAR_MOVING_RIVAL_MIN_S: f64 = 2.0;

/// The range-drift test of a radar-only track ([`mmuav_track::SelectionConfig::radar_trend_t`]):
/// the t-statistic of its range's slope and the least change, metres. On the development
/// worlds (seed 20261260, failing sequences of default, urban, unseen, random) the fixed
/// reflectors' tracks had |t| <= 1.8 and changes <= 0.35 m, the far hovering UAVs' |t| 13.7-15.8
/// and changes 1.7-5.0 m; 6 and 1 m sit between.
pub const FUSED_RADAR_TREND_T: f64 = 6.0;
pub const FUSED_RADAR_TREND_MIN_M: f64 = 1.0;

/// Below this height (rig frame, metres) a still radar-only pick gives way to a still
/// radar-only track higher up ([`mmuav_track::SelectionConfig::airborne_min_z_m`]). The
/// simulator puts its fixed reflectors at most 12 m above the ground (`mmuav_sim::fixtures::
/// REFLECTOR_MAX_HEIGHT_M`), so on simulated data this rule recovers a built-in parameter; 15 m
/// is a mast or a roof. Development (seed 20261260, unseen seq0014): reflectors at 2-3.4 m
/// against a UAV hovering at 26 m.
pub const FUSED_AIRBORNE_MIN_Z_M: f64 = 15.0;

/// The fused methods take no pick where the only candidate is a still radar-only track lower
/// than [`FUSED_AIRBORNE_MIN_Z_M`] with no rival
/// ([`mmuav_track::SelectionConfig::low_still_radar_is_no_pick`]); the last-resort pass and then
/// the rig's origin answer instead. On the development splits (33 splits of 20 sequences:
/// seeds 20261230+k, 20261260+k, 20261280+k over 8 worlds, 20261901 and 20262001+k over 9) the
/// rules ended on a still radar-only pick in 9 of 660 sequences and all 9 were wrong. The 7 low
/// ones the judge had not overruled went from 521-6004 m² to 0.1-696: two UAVs the classifier
/// doubted found by the last-resort pass (4828 -> 0.1, 6004 -> 2.1), five answered nearer by the
/// origin; the rest of the 660 kept their answers.
pub const FUSED_LOW_STILL_RADAR_IS_NO_PICK: bool = true;

/// The fused methods let a still pick lower than [`FUSED_AIRBORNE_MIN_Z_M`] give way to a
/// moving lidar track in the air with [`FUSED_RADAR_MOVING_RIVAL_MIN_HITS`] vouched lidar hits
/// over [`FUSED_RADAR_MOVING_RIVAL_MIN_S`]
/// ([`mmuav_track::SelectionConfig::low_still_gives_way_to_airborne_lidar`]): the radar rule's
/// reasoning for whatever saw the pick. No new threshold. Development: on the 40 development
/// splits (the 33 of [`FUSED_LOW_STILL_RADAR_IS_NO_PICK`], `harbour` seed 20262101 and the six
/// of seed 20262201+k) it changes one sequence of 790 (`harbour` seq0008: a post the Mid-360
/// saw 67 times, all vouched, at the rig's height, against the UAV the Avia followed 21 m
/// overhead, 714 -> 0.02 m²; the split 64.7 -> 40.9). Since stop 23 "still" is the radar
/// rule's own, spread and range drift both: a pick whose measured range drifts significantly
/// keeps its place. On the 44 development splits (920 sequences) that changed one sequence,
/// `default` 20261261 seq0020: the UAV the radar followed 130 m out for 9.9 s, 11 m up,
/// drifting 2.2 m in range (t 13.7) but spreading 1.3 % of its range, had given way to a bird
/// the Avia followed 40 m up (17655 -> 0.63 m²).
pub const FUSED_LOW_STILL_GIVES_WAY_TO_AIRBORNE_LIDAR: bool = true;

/// The fused methods' [`mmuav_track::SelectionConfig::low_short_gives_way_ratio`]: a pick
/// lower than [`FUSED_AIRBORNE_MIN_Z_M`] gives way to the sustained moving lidar track in the
/// air of [`FUSED_LOW_STILL_GIVES_WAY_TO_AIRBORNE_LIDAR`] that spans twice as long. Found on
/// `farmland` after its measurement (seq0016: a bird 7 m from the rig, 6.6 m up, that the
/// Mid-360 saw for 3.3 s, scored above the UAV the Avia followed 25 m up for 8.3 s: 817 ->
/// 0.04 m²). On the 43 other development splits nothing changes, nor at 1.25 times.
pub const FUSED_LOW_SHORT_GIVES_WAY_RATIO: f64 = 2.0;

/// The fused methods' reach join ([`mmuav_track::StitchConfig::reach_mps`]): fragments the
/// constant-velocity gate keeps apart are joined where both boundary steps are lidar hits
/// within 8 m/s times the gap plus 1 m and each scores at least a fifth of the other. A UAV
/// that takes off next to the rig and climbs out of the Mid-360's view at several m/s, then
/// met by the Avia, leaves the gate of its slower climb. Tuned on the 40 development splits
/// of [`FUSED_LOW_STILL_GIVES_WAY_TO_AIRBORNE_LIDAR`] (after `forest`'s measurement, which
/// showed two such climbs): 5 sequences better (agile seed 20261284 seq0015 11.1 -> 0.06,
/// harbour seq0013 5.7 -> 0.02, unseen 20261285 seq0012 5.6 -> 0.02), none worse. 10 m/s
/// joined a bird to a take-off (degraded 20262005 seq0005, 0.08 -> 117); without the score
/// condition, 8 m/s joined walkers and birds in 5 sequences (up to 1.7 -> 108).
pub const FUSED_STITCH_REACH_MPS: f64 = 8.0;
pub const FUSED_STITCH_REACH_MARGIN_M: f64 = 1.0;
pub const FUSED_STITCH_REACH_MIN_SCORE_RATIO: f64 = 0.2;

/// The fused methods' speed cap on joins ([`mmuav_track::StitchConfig::max_speed_mps`]): no
/// join implies a flight faster than the extrapolation's top speed
/// ([`EXTRAPOLATION_MAX_SPEED_MPS`]) between the boundary steps, plus 3 m of their noise. Not
/// tuned: found on `motorway` (after its measurement), where three radar returns 57 m out,
/// confirmed as a track, were joined by their 2.5 s-wide gate to the UAV's track 44 m away
/// (17 m/s; seq0002 155 -> 0.06 m², the split 7.62 -> 2.45). On the other development splits
/// it changes nothing, nor does 8 m/s.
pub const FUSED_STITCH_MAX_SPEED_MPS: f64 = EXTRAPOLATION_MAX_SPEED_MPS;
pub const FUSED_STITCH_MAX_SPEED_MARGIN_M: f64 = 3.0;

/// The fused tracker scores radar hits against clutter uniform in range and angle, its rate
/// estimated per sequence from the radar's own detections (`mmuav_track::clutter`): near the
/// rig, in dense radar clutter, a radar return is worth less and a coasting track takes it less
/// readily. Never below the uniform density, so sparse clutter is scored as before.
pub const FUSED_RADAR_CLUTTER: bool = true;

/// The fused tracker knows the sensors' fields of view (`mmuav_track::fov`, the rig's as the
/// format page gives them): a track outside a sensor's view neither takes that sensor's
/// detections readily nor loses score for its misses.
pub const FUSED_FIELDS_OF_VIEW: bool = true;

/// Classifier probability a candidate needs to start a track ([`PipelineConfig::threshold`]).
/// Not tuned: the classifier's even odds (set with the first pipeline, commit 344daa9).
pub const THRESHOLD: f32 = 0.5;

/// The score every radar candidate without a lidar verdict gets ([`PipelineConfig::radar_prior`]).
/// Not tuned: neutral, at [`THRESHOLD`], so radar-only candidates reach the tracker and its
/// M-of-N birth, gate and track score decide (commit 67791e3).
pub const RADAR_PRIOR: f32 = 0.5;

/// The fused pipeline's lowest track score (a log-likelihood ratio) a track must exceed to stay
/// ([`PipelineConfig::min_track_score`]). Not tuned: zero is where target and clutter are
/// equally likely; it replaced a minimum of 8 hits that dropped a high UAV's sparse Avia
/// fragments (commit 3db6664).
pub const MIN_TRACK_SCORE: f64 = 0.0;

/// Height of a landed UAV's centre above the ground, metres ([`PipelineConfig::ground_clearance_m`]).
/// Not tuned: half a small UAV's height (commit 871e6e0).
pub const GROUND_CLEARANCE_M: f64 = 0.2;

/// Distance from the answer within which a kept detection counts as used, metres
/// ([`PipelineConfig::used_radius_m`]). Not tuned: set with the first pipeline (commit 344daa9).
pub const USED_RADIUS_M: f64 = 2.0;

/// Classifier probability a candidate needs to extend a confirmed track, when the hysteresis is
/// on ([`PipelineConfig::continuation_threshold`]). Near zero: whatever
/// the classifier thinks of one window, a detection that the kinematics put on a confirmed
/// UAV track is most likely that UAV (the classifier's verdicts on one object over time are
/// not independent: a sparse UAV far overhead stays "bird-like" for seconds, and one that flies
/// fast often "bird-like" until it hovers). Not tuned beyond on/off: off from commit 81d8bc1 (100
/// development sequences: a bird the classifier once accepted outscored a sparse UAV), on with
/// the fused methods since the moving lidar rival is judged on vouched hits
/// ([`mmuav_track::SelectionConfig::lidar_rival_min_score`]) and doubted detections reach the
/// tracker only in the air ([`CONTINUATION_MIN_HEIGHT_M`]). On the 33 development splits of
/// [`FUSED_LOW_STILL_RADAR_IS_NO_PICK`] it took `default` seed 20261260 from 11.1 to 0.105 m² (a
/// UAV scored 0.998 while it hovered and 0.000 once it flew, seq0020: 221 -> 0.64).
pub const CONTINUATION_THRESHOLD: f32 = 0.0;

/// The least height above the Mid-360's ground of a doubted lidar detection that goes to the
/// tracker ([`PipelineConfig::continuation_min_height_m`]), metres: the last-resort pass's
/// "in the air" ([`LAST_RESORT`]), not tuned apart. Development (33 splits of 20 sequences,
/// seeds as at [`FUSED_LOW_STILL_RADAR_IS_NO_PICK`]): without it the hysteresis carried a
/// walker the classifier once accepted over a landed UAV (urban seed 20261232 seq0010, 299 ->
/// 1123 m²).
pub const CONTINUATION_MIN_HEIGHT_M: f64 = 5.0;

/// Which improvements are switched on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Stages {
    /// Run the public code's method ([`crate::seed`]) instead of the stages below, which are
    /// then unused.
    #[serde(default)]
    pub seed: bool,
    /// Per-frame windows with background suppression instead of the report's window clustering.
    pub detection: bool,
    /// The attention-LSTM on the full features (else, with `detection`, every cluster passes).
    pub classifier: bool,
    /// PointNet centre regression (else the geometric mean).
    pub centre: bool,
    /// Polynomial bias correction.
    pub bias: bool,
    /// Radar detections and the improved tracker (chi-square gate, Hungarian GNN, M-of-N,
    /// per-sensor noise, track score and stitching).
    pub fusion: bool,
    pub finish: Finish,
}

impl Stages {
    /// The public code's method.
    pub const SEED: Stages = Stages {
        seed: true,
        ..Stages::REPORT
    };
    /// The report's method.
    pub const REPORT: Stages = Stages {
        seed: false,
        detection: false,
        classifier: true,
        centre: true,
        bias: true,
        fusion: false,
        finish: Finish::Report,
    };
    /// The full method. Its finish is the RTS smoother: on the development splits (seeds 5150
    /// and 6160, 70 test sequences) it halved the spline's error where far radar-only
    /// stretches dominate (its gain is the radar's noise model applied backwards in time).
    pub const FULL: Stages = Stages {
        seed: false,
        detection: true,
        classifier: true,
        centre: true,
        bias: true,
        fusion: true,
        finish: Finish::Rts,
    };
}

/// How a radar candidate finds the lidar candidates of the same object, whose verdict it takes
/// ([`PipelineConfig::radar_prior`]): within `window_us` in time and within
/// `base_m + per_m × range` in space (the radar's angle noise grows with range).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RadarMatch {
    /// Largest time difference, microseconds. Not tuned: 150 ms, chosen with the cross-check
    /// (commit 7cdc7fd).
    pub window_us: i64,
    /// Distance allowed at the rig, metres. Not tuned: the training labels' 1.5 m (commit
    /// 7cdc7fd).
    pub base_m: f64,
    /// Distance allowed per metre of range (metres per metre). Not tuned: 0.05, about twice
    /// the radar's 1.5° angle noise (commit 7cdc7fd).
    pub per_m: f64,
}

impl Default for RadarMatch {
    fn default() -> Self {
        Self {
            window_us: 150_000,
            base_m: 1.5,
            per_m: 0.05,
        }
    }
}

/// Everything one run needs besides the models.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PipelineConfig {
    pub stages: Stages,
    pub detect: DetectConfig,
    /// Candidates whose classifier probability is below this start no track (and, without
    /// `continuation_threshold`, are dropped). Probability, 0..=1; default [`THRESHOLD`].
    pub threshold: f32,
    /// Hysteresis: candidates scoring at least this (but under `threshold`) still go to the
    /// tracker, where only an already confirmed track may take them (see
    /// `TrackerConfig::continuation_min_score`); they keep their centroid (no centre
    /// regression). `None`: everything under `threshold` is dropped. Probability; default
    /// `None` (on: [`CONTINUATION_THRESHOLD`]).
    #[serde(default)]
    pub continuation_threshold: Option<f32>,
    /// With the hysteresis on, a doubted lidar detection (under `threshold`) reaches the
    /// tracker only this high above the Mid-360's ground under it, metres: walkers and cars
    /// that the classifier once accepted are not carried on by its doubted verdicts on them.
    /// Default [`CONTINUATION_MIN_HEIGHT_M`].
    #[serde(default)]
    pub continuation_min_height_m: f64,
    /// The score given to every radar candidate instead of the classifier's (`None`: classify
    /// them like the lidar's). A radar candidate with lidar candidates near it
    /// ([`PipelineConfig::radar_match`]) takes their best score instead. Probability; default
    /// [`RADAR_PRIOR`] with fusion.
    pub radar_prior: Option<f32>,
    /// Which lidar candidates lend their verdict to a radar candidate.
    pub radar_match: RadarMatch,
    pub tracker: TrackerConfig,
    /// Tracks whose score (a log-likelihood ratio) is not above this are dropped before the
    /// selection: radar clutter can string a few returns into a confirmed track. `None`: all
    /// kept. Default [`MIN_TRACK_SCORE`] with fusion, `None` without.
    pub min_track_score: Option<f64>,
    pub smooth: SmoothConfig,
    /// The ends are not extrapolated below the Mid-360's ground under them plus this, metres
    /// (a landed UAV's centre). Default [`GROUND_CLEARANCE_M`].
    pub ground_clearance_m: f64,
    /// A kept detection within this distance of the answer at its time is "used": the trace
    /// and the report mark it, and the used lidar detections are what the UAV-type model
    /// judges. Metres; default [`USED_RADIUS_M`].
    pub used_radius_m: f64,
    /// Where the picker finds no track (none confirmed, or only a low still radar-only one:
    /// [`FUSED_LOW_STILL_RADAR_IS_NO_PICK`]), a second pass over every candidate the
    /// classifier scored at least [`LastResort::threshold`], keeping only tracks in the air.
    /// `None`: no second pass (the answer falls back to the rig). Default
    /// [`LAST_RESORT`] with fusion.
    #[serde(default)]
    pub last_resort: Option<LastResort>,
    /// The backward pass ([`mmuav_track::backward`]): the picked trajectory extended into the
    /// past by the tracker run in reversed time. `None`: off.
    #[serde(default)]
    pub backward: Option<mmuav_track::BackwardConfig>,
    /// Where neither the picker nor the last-resort pass finds a track, the radar's returns of
    /// the whole sequence that lie on one moving line in the air
    /// ([`mmuav_track::radar_line`]) answer before the rig's origin. `None`: off.
    #[serde(default)]
    pub radar_line: Option<mmuav_track::RadarLineConfig>,
    /// Where the pick spans less than this (seconds) and a radar line
    /// ([`PipelineConfig::radar_line`]) spans at least twice as long, the line answers: around
    /// the pick where it passes the pick's middle within its gate (one object), instead of it
    /// where not (a bird glimpsed near the rig against a UAV the radar followed far out).
    /// `None`: the line only where nothing was picked. Default
    /// [`RADAR_LINE_SHORT_PICK_S`] with fusion.
    #[serde(default)]
    pub radar_line_short_pick_s: Option<f64>,
    /// Where the pick has no lidar hit and the last-resort pass ([`PipelineConfig::last_resort`])
    /// finds a track with lidar hits over at least this many times the pick's span, that track
    /// answers: a radar track of a bird or of clutter against a UAV whose lidar returns the
    /// classifier doubted all along. `None`: the last resort only where nothing was picked.
    #[serde(default)]
    pub last_resort_over_radar_pick: Option<f64>,
    /// When the models' track judge (`mmuav_learn::judge`), where they have one, overrules
    /// the picker's rules. `None`: never. Default [`JUDGE_VETO`] with fusion.
    #[serde(default)]
    pub track_judge: Option<JudgeVeto>,
}

/// The track judge's veto over the picker's rules ([`PipelineConfig::track_judge`]): its
/// likeliest track takes the place of the rules' pick where the judge gives it at least `sure`
/// and the rules' pick less than `doubt`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JudgeVeto {
    pub sure: f64,
    pub doubt: f64,
}

/// The fused methods' veto: the judge's likeliest track takes the rules' place where the
/// judge is sure of it (0.9) and not of the rules' pick (under 0.9).
///
/// The shipped judge is refitted alone (`mmuav train --method judge`, stop 23) on 2413
/// tracks over 800 sequences of the `random` world (1229 of them the UAV's, 829 from the
/// last-resort pass); the first judge had 185, of 96 sequences. On the 44 development splits
/// (920 sequences), with the doubt at 0.5 as before, the new judge changed 2 sequences for
/// the better and none for the worse; with the doubt at 0.9, 3: `urban` seed 20261263 seq0002
/// (a bird the Avia followed 19 m up for 7 s, judged 0.71, against the UAV the radar followed
/// 106 m out, judged 0.98: 10270 -> 0.56 m²), `farmland` 20262501 seq0013 (a bird near the
/// rig, 1017 -> 28) and `unseen` 20261236 seq0004 (53 -> 5.8); none worse, and any doubt
/// from 0.9 to 0.99 gives the same. At 0.8/0.8 and 0.7/0.7 one or two more got better, but
/// a judge fitted on another 400 sequences then lost `degraded` 20262202 seq0020 (0.06 ->
/// 826: the UAV seen by the Avia alone, which a judge of fused worlds doubts), so the sure
/// verdict stays at 0.9.
pub const JUDGE_VETO: JudgeVeto = JudgeVeto {
    sure: 0.9,
    doubt: 0.9,
};

/// The fused methods' backward pass ([`PipelineConfig::backward`]): 1 s into the trajectory
/// (the M-of-N confirmation's 5 scans twice over), at least 3 shared hits (the confirmation's
/// M), a silence over 1 s ends the head. Not tuned beyond the gap rule: on the development
/// splits it took `agile` seed 20261284 from 11.0 to 1.32 m² (a UAV the classifier accepted
/// only once it hovered, from 7.3 s; seq0003 195 -> 2.9) and `airfield` 20261901 seq0017 from 108
/// to 1.1; without the gap rule a head crossed a landed UAV's 4 s silence onto clutter
/// (`dense-radar` 20261281 seq0012, 0.02 -> 10.9 m²), and carried by radar returns it wandered
/// in their clutter (`dense-radar` 20261231, 0.04 -> 2.5 m² for the split).
pub const BACKWARD: mmuav_track::BackwardConfig = mmuav_track::BackwardConfig {
    overlap_s: 1.0,
    min_shared_hits: 3,
    max_gap_s: 1.0,
};

/// The fused methods' search for a sparse radar target on a line
/// ([`PipelineConfig::radar_line`]). The gate is 6 % of the range (about 2σ of the radar's
/// 1.5-2° angle noise across the line of sight), at least 2 m; 10 000 pairs 1-4 s apart;
/// 0.5-20 m/s (a reflector's line has no speed, no UAV here flies faster); at least 8 returns
/// over at least 4 s, at most 1e-7 likely by chance, at the height rule's 15 m or higher from
/// end to end ([`FUSED_AIRBORNE_MIN_Z_M`], which recovers the simulator's reflector height: a
/// low line is a reflector's). Development: of the 8 sequences of the development splits (those of
/// [`FUSED_LOW_STILL_RADAR_IS_NO_PICK`] and seeds 20262201+k) that answered the rig's origin,
/// it found the UAV in 2 (`airfield` 20262201 seq0020, 100 m out: 11312 -> 19.9 m²; `random`
/// 20262209 seq0004, 110 m out: 11736 -> 18.7) and no line in the other 6 (landed or undetected
/// UAVs, one 2.5 m up); where something was picked it stands only against a short pick
/// ([`RADAR_LINE_SHORT_PICK_S`]). In a prototype without the height rule it found reflectors in all 8; with 6
/// returns and no chance test, a false line in one.
pub const RADAR_LINE: mmuav_track::RadarLineConfig = mmuav_track::RadarLineConfig {
    samples: 10000,
    pair_min_s: 1.0,
    pair_max_s: 4.0,
    min_speed_mps: 0.5,
    max_speed_mps: 20.0,
    gate_m: 2.0,
    gate_per_m: 0.06,
    min_z_m: FUSED_AIRBORNE_MIN_Z_M,
    min_inliers: 8,
    max_chance_log10: -7.0,
    min_span_s: 4.0,
    seed: 2026,
};

/// The pick's span under which a radar line may answer ([`PipelineConfig::radar_line_short_pick_s`]),
/// seconds. Development (the splits of [`RADAR_LINE`]): it changed two sequences, `airfield`
/// 20261901 seq0007 (a bird the Avia saw for 1.2 s against a UAV hovering 100 m out: 12327 ->
/// 2.3 m²) and `degraded` 20262205 seq0008 (a bird for 2.3 s against a UAV 125 m out: 15398 ->
/// 12.4); every other sequence kept its answer. Before the line had to lie in the air from end
/// to end, a chance line that climbed from 6 m took the place of a right 2 s pick (`urban`
/// 20261232 seq0016, 0.9 -> 5327), and one that climbed from 2.5 m was joined around a right
/// pick (`airfield` 20261901 seq0018, 77 -> 168).
pub const RADAR_LINE_SHORT_PICK_S: f64 = 3.0;

/// The last-resort pass ([`PipelineConfig::last_resort`]): before answering the rig's origin
/// for a whole sequence, track what the classifier doubted. A UAV whose returns look unlike the
/// classifier's training world is still an object that flies smoothly for seconds, high above
/// the ground, where walkers and cars are not.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LastResort {
    /// The classifier probability a candidate needs in this pass (to start a track too).
    pub threshold: f32,
    /// The least mean height of a track's hits above the ground under them (the Mid-360's
    /// ground map; the rig's frame without one), metres.
    pub min_height_m: f64,
    /// The least hits per second from a track's start to its last hit, and the least such
    /// span, seconds: a solid return the sensor gave in most of its frames, not a bird it
    /// glimpsed now and then.
    pub min_hit_rate_hz: f64,
    pub min_span_s: f64,
}

/// The fused methods' [`PipelineConfig::last_resort_over_radar_pick`]: twice the pick's span.
/// Development (the 43 development splits, stop 22): one sequence changes, `agile` 20262203
/// seq0009 (a radar track of 2.9 s against the UAV the Avia and the Mid-360 followed for
/// 9.9 s, every return scored under 0.51: 1237 -> 0.10 m²). At 1.25 and 1.0 times, radar
/// picks of 7.8-9.7 s gave way to lidar tracks of 9.9 s of something else (`harbour` seq0029
/// 2.4 -> 14105, seq0025, `random` 20261260 seq0014).
pub const FUSED_LAST_RESORT_OVER_RADAR_PICK: f64 = 2.0;

/// The fused methods' last-resort pass. The threshold is not tuned: every candidate. The
/// height is a person's or a car's roof with room to spare (5 m). Development (seed 20261235,
/// `agile` seq0002 and seq0019, no track in the first pass): the UAV's Avia returns scored
/// 0.00-0.08; the second pass without the height picked a walker, with it the UAV (71 hits
/// over 7.2 s, 47 over 6.1 s). On seed 20261288 (`random` seq0014, the UAV landed and unseen)
/// it picked a bird 57 m up (14 hits over 6.9 s: 4380 against the origin's 270 m²); half the
/// lidars' 10 Hz keeps such a glimpsed bird out. The 2 s is the radar rival's
/// ([`FUSED_RADAR_MOVING_RIVAL_MIN_S`]).
pub const LAST_RESORT: LastResort = LastResort {
    threshold: 0.0,
    min_height_m: 5.0,
    min_hit_rate_hz: 5.0,
    min_span_s: FUSED_RADAR_MOVING_RIVAL_MIN_S,
};

impl PipelineConfig {
    pub fn method(m: Method) -> Self {
        match m {
            Method::Seed => Self::from_stages(Stages::SEED),
            Method::Report => Self::from_stages(Stages::REPORT),
            Method::Full => Self::from_stages(Stages::FULL),
            Method::FullSpline => Self::from_stages(Stages {
                finish: Finish::Spline,
                ..Stages::FULL
            }),
        }
    }

    pub fn from_stages(stages: Stages) -> Self {
        let mut detect = if stages.detection {
            DetectConfig::default()
        } else {
            DetectConfig::original()
        };
        if !stages.fusion {
            detect.radar = None;
        }
        let mut tracker = if stages.fusion {
            TrackerConfig::default()
        } else {
            TrackerConfig::original()
        };
        if stages.fusion {
            tracker.selection.min_extent_m = FUSED_MIN_EXTENT_M;
            tracker.selection.radar_still_per_m = FUSED_RADAR_STILL_PER_M;
            tracker.selection.radar_moving_rival_min_hits = FUSED_RADAR_MOVING_RIVAL_MIN_HITS;
            tracker.selection.radar_moving_rival_min_s = FUSED_RADAR_MOVING_RIVAL_MIN_S;
            tracker.selection.radar_trend_t = FUSED_RADAR_TREND_T;
            tracker.selection.radar_trend_min_m = FUSED_RADAR_TREND_MIN_M;
            tracker.selection.airborne_min_z_m = FUSED_AIRBORNE_MIN_Z_M;
            tracker.selection.low_still_radar_is_no_pick = FUSED_LOW_STILL_RADAR_IS_NO_PICK;
            tracker.stitching.reach_mps = FUSED_STITCH_REACH_MPS;
            tracker.stitching.reach_margin_m = FUSED_STITCH_REACH_MARGIN_M;
            tracker.stitching.reach_min_score_ratio = FUSED_STITCH_REACH_MIN_SCORE_RATIO;
            tracker.stitching.max_speed_mps = FUSED_STITCH_MAX_SPEED_MPS;
            tracker.stitching.max_speed_margin_m = FUSED_STITCH_MAX_SPEED_MARGIN_M;
            tracker.selection.low_still_gives_way_to_airborne_lidar =
                FUSED_LOW_STILL_GIVES_WAY_TO_AIRBORNE_LIDAR;
            tracker.selection.low_short_gives_way_ratio = FUSED_LOW_SHORT_GIVES_WAY_RATIO;
            if FUSED_RADAR_CLUTTER {
                tracker.radar_clutter = Some(mmuav_track::clutter::RadarClutterConfig::default());
            }
            if FUSED_FIELDS_OF_VIEW {
                tracker.fields_of_view = Some(mmuav_track::fov::FieldsOfView::mmaud());
            }
        }
        let smooth = match stages.finish {
            Finish::Report => SmoothConfig::original(),
            Finish::Spline => SmoothConfig {
                extrapolation: extrapolation(),
                ..SmoothConfig::default()
            },
            Finish::Rts => SmoothConfig {
                smoothing: Smoothing {
                    factor: SmoothingFactor::PerPoint(RTS_SMOOTHING_PER_POINT),
                    ..Smoothing::default()
                },
                extrapolation: extrapolation(),
                ..SmoothConfig::default()
            },
        };
        Self {
            stages,
            detect,
            threshold: THRESHOLD,
            // Hysteresis with fusion (see `CONTINUATION_THRESHOLD`): it was off from commit
            // 81d8bc1 (a bird the classifier once accepted outscored a sparse UAV) until the
            // moving lidar rival was judged on vouched hits alone and the doubted detections
            // kept only in the air (`CONTINUATION_MIN_HEIGHT_M`).
            continuation_threshold: stages.fusion.then_some(CONTINUATION_THRESHOLD),
            continuation_min_height_m: CONTINUATION_MIN_HEIGHT_M,
            radar_prior: stages.fusion.then_some(RADAR_PRIOR),
            radar_match: RadarMatch::default(),
            tracker,
            min_track_score: stages.fusion.then_some(MIN_TRACK_SCORE),
            smooth,
            ground_clearance_m: GROUND_CLEARANCE_M,
            used_radius_m: USED_RADIUS_M,
            last_resort: stages.fusion.then_some(LAST_RESORT),
            last_resort_over_radar_pick: stages.fusion.then_some(FUSED_LAST_RESORT_OVER_RADAR_PICK),
            backward: stages.fusion.then_some(BACKWARD),
            radar_line: stages.fusion.then_some(RADAR_LINE),
            radar_line_short_pick_s: stages.fusion.then_some(RADAR_LINE_SHORT_PICK_S),
            track_judge: stages.fusion.then_some(JUDGE_VETO),
        }
    }

    /// The tracker as this configuration runs it: `tracker`, with the fused tracker's birth
    /// and hysteresis thresholds taken from `threshold` and `continuation_threshold` (they are
    /// set there only, so the two cannot disagree).
    pub fn tracker_config(&self) -> TrackerConfig {
        let mut t = self.tracker.clone();
        if self.stages.fusion {
            t.initiation.min_detection_score = f64::from(self.threshold);
            t.continuation_min_score = self.continuation_threshold.map(f64::from);
            if self.continuation_threshold.is_some() {
                t.selection.lidar_rival_min_score = f64::from(self.threshold);
            }
        }
        t
    }

    /// The classifier probability a candidate of `sensor` needs to reach the tracker. With
    /// the hysteresis on, a lidar candidate needs only `continuation_threshold`; a radar
    /// return's score is only a prior or a lidar verdict at its place, and one the lidars
    /// rejected extends nothing, so it always needs `threshold`.
    pub fn keep_threshold(&self, sensor: Sensor) -> f32 {
        match self.continuation_threshold {
            Some(k) if sensor.is_lidar() => k.min(self.threshold),
            _ => self.threshold,
        }
    }

    /// The model set this configuration's learned stages use: the report's models (`DIR/original/`)
    /// go with the report's window clustering (they were trained on its clusters).
    pub fn uses_original_models(&self) -> bool {
        !self.stages.detection
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The values the methods ran with before the thresholds became fields, written out.
    #[test]
    fn the_methods_keep_their_tuned_values() {
        let full = PipelineConfig::method(Method::Full);
        assert_eq!(full.threshold, 0.5);
        assert_eq!(full.radar_prior, Some(0.5));
        assert_eq!(full.continuation_threshold, Some(0.0));
        assert_eq!(full.continuation_min_height_m, 5.0);
        assert_eq!(full.backward.map(|b| b.overlap_s), Some(1.0));
        assert_eq!(full.min_track_score, Some(0.0));
        assert_eq!(full.ground_clearance_m, 0.2);
        assert_eq!(full.used_radius_m, 2.0);
        let m = full.radar_match;
        assert_eq!((m.window_us, m.base_m, m.per_m), (150_000, 1.5, 0.05));
        assert_eq!(full.tracker.selection.min_extent_m, 0.0);
        assert_eq!(
            full.smooth.smoothing.factor,
            SmoothingFactor::PerPoint(0.0025)
        );
        let bounded = Extrapolation::BoundedVelocity {
            max_speed: 12.0,
            tau_s: 6.0,
            window_s: 1.0,
            ground_z: None,
        };
        assert_eq!(full.smooth.extrapolation, bounded);
        let spline = PipelineConfig::method(Method::FullSpline);
        assert_eq!(spline.smooth.extrapolation, bounded);
        assert_eq!(spline.smooth.smoothing, SmoothConfig::default().smoothing);

        // Without fusion: no radar, no track-score cut, the original tracker and finish.
        let orig = PipelineConfig::method(Method::Report);
        assert_eq!(orig.radar_prior, None);
        assert_eq!(orig.min_track_score, None);
        assert_eq!(orig.detect.radar, None);
        assert_eq!(orig.tracker, TrackerConfig::original());
        assert_eq!(orig.smooth, SmoothConfig::original());
        assert_eq!((orig.threshold, orig.used_radius_m), (0.5, 2.0));
    }

    /// The hysteresis is switched in one place: the tracker and the keep rule follow it.
    #[test]
    fn hysteresis_follows_the_pipeline_thresholds() {
        let mut cfg = PipelineConfig::method(Method::Full);
        cfg.continuation_threshold = None;
        let t = cfg.tracker_config();
        assert_eq!(t.continuation_min_score, None);
        assert_eq!(t.initiation.min_detection_score, 0.5);
        assert_eq!(t.selection.lidar_rival_min_score, 0.0);
        assert_eq!(cfg.keep_threshold(Sensor::Avia), 0.5);

        cfg.continuation_threshold = Some(CONTINUATION_THRESHOLD);
        let t = cfg.tracker_config();
        assert_eq!(t.continuation_min_score, Some(0.0));
        assert_eq!(t.initiation.min_detection_score, 0.5);
        // The moving lidar rival is judged on the hits that could start a track.
        assert_eq!(t.selection.lidar_rival_min_score, 0.5);
        assert_eq!(cfg.keep_threshold(Sensor::Avia), 0.0);
        assert_eq!(cfg.keep_threshold(Sensor::Lidar360), 0.0);
        assert_eq!(cfg.keep_threshold(Sensor::Radar), 0.5);

        // The original tracker is left as the original code had it.
        let orig = PipelineConfig::method(Method::Report);
        assert_eq!(orig.tracker_config(), orig.tracker);
    }
}
