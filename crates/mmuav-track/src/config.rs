//! `TrackerConfig`: every knob of the tracker, serde-(de)serialisable, with a `Default` tuned
//! for cluttered multi-sensor data and `TrackerConfig::original()` reproducing the settings of
//! the UG2+ 2024 winner's tracker. Each part's settings are the part itself (the motion model,
//! the measurement model, the initiator, the deleter, the merger's config, the score): the
//! tracker is built from them, and nothing holds a second copy.

use mmuav_core::Sensor;
use serde::{Deserialize, Serialize};

use crate::deleter::{CompositeDeleter, TracePart};
use crate::error::TrackError;
use crate::hypothesiser::{Gate, ScoreConfig};
use crate::initiator::MOfNInitiator;
use crate::merger::MergeConfig;
use crate::models::{ConstantVelocity, SensorNoise, SensorNoiseConfig, SensorSet};

/// How time-sorted detections are cut into scans.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ScanPolicy {
    /// One scan per sensor message: a run of consecutive detections with the same time and
    /// the same sensor. Detections of different sensors at the same time are separate scans
    /// (processed one after the other), so every sensor can update a track.
    PerMessage,
    /// All detections within `micros` of the scan's first detection, whatever the sensor.
    /// Each detection is compared with the track predicted to its own time; a track takes at
    /// most one detection per scan.
    Window { micros: i64 },
}

/// How the output track (the UAV) is picked among all tracks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SelectionConfig {
    /// Fewer hits than this disqualify a track.
    pub min_hits: u32,
    /// Tracks whose hit positions span less than this (bounding-box diagonal, metres) are
    /// taken as static clutter and only chosen when no other track qualifies.
    pub min_extent_m: f64,
    /// A track that only the radar ever hit and whose hit positions spread (RMS about their
    /// mean) less than this fraction of their mean range may be a fixed reflector (a mast, a
    /// fence, a roof edge: seen through the radar's angle noise it wanders by a few per cent
    /// of its range, less once filtered); it does not win over a track that a lidar saw and
    /// that moved by that share of its own range. A far UAV that hovers, seen by the radar
    /// alone, looks the same, so the rule never prefers a radar-only track to it. 0 disables
    /// the rule.
    #[serde(default)]
    pub radar_still_per_m: f64,
    /// Where no moving lidar track stands against a still radar-only track, a radar-only track
    /// with at least this many hits, from its start to its last hit over at least
    /// [`SelectionConfig::radar_moving_rival_min_s`], that moved by
    /// [`SelectionConfig::radar_still_per_m`] of its range takes its place: a UAV that only the
    /// radar sees and that flies, against a fixed reflector (a burst of radar clutter strung
    /// into a track is short). 0 disables it.
    #[serde(default)]
    pub radar_moving_rival_min_hits: u32,
    /// The shortest span of such a rival, seconds.
    #[serde(default)]
    pub radar_moving_rival_min_s: f64,
    /// A radar-only track whose measured range drifts ([`crate::Track::range_trend`]) with a
    /// t-statistic of at least this (in size), by at least
    /// [`SelectionConfig::radar_trend_min_m`] over its hits, moves even when its positions
    /// spread less than [`SelectionConfig::radar_still_per_m`] of its range: a far UAV that
    /// hovers and drifts, whose angle noise hides the drift across the line of sight but not
    /// along it. 0 disables the test.
    #[serde(default)]
    pub radar_trend_t: f64,
    /// The least range change of such a drift, metres.
    #[serde(default)]
    pub radar_trend_min_m: f64,
    /// Where the pick is a still radar-only track whose hits lie on average lower than this
    /// (height in the rig's frame, metres) and no moving rival stands against it, a still
    /// radar-only track higher up, with the rival's hits and span, takes its place: fixed
    /// reflectors are structures on the ground, a UAV that hovers far out is in the air.
    /// 0 disables it.
    #[serde(default)]
    pub airborne_min_z_m: f64,
    /// Where the pick would be a still radar-only track lower than
    /// [`SelectionConfig::airborne_min_z_m`] with no rival of the rules above against it, there
    /// is no pick: such a track is a fixed reflector, and answering its place costs its whole
    /// distance from the UAV, where the caller's fallback (the last-resort pass, the rig's
    /// origin) costs less. Off by default.
    #[serde(default)]
    pub low_still_radar_is_no_pick: bool,
    /// The moving lidar track that a still radar-only pick gives way to is judged on its lidar
    /// hits whose detection scored at least this (at least three of them, moving by
    /// [`SelectionConfig::radar_still_per_m`] of their range): with the score hysteresis on,
    /// a bird or a walker that the classifier accepted once and doubted since is carried on
    /// by doubted hits, and those are no lidar's word that it flies. 0: every hit, as
    /// without the hysteresis.
    #[serde(default)]
    pub lidar_rival_min_score: f64,
    /// Where the pick is a still track (neither spread by
    /// [`SelectionConfig::radar_still_per_m`] nor drifting in range by
    /// [`SelectionConfig::radar_trend_t`], whatever saw it) lower than
    /// [`SelectionConfig::airborne_min_z_m`], a moving lidar track in the air (its hits on
    /// average at least that high) with at least
    /// [`SelectionConfig::radar_moving_rival_min_hits`] vouched lidar hits
    /// ([`SelectionConfig::lidar_rival_min_score`]) over at least
    /// [`SelectionConfig::radar_moving_rival_min_s`] takes its place: a post or a crate that the
    /// classifier took for a UAV all sequence long against the UAV the other lidar followed
    /// overhead. Off by default.
    #[serde(default)]
    pub low_still_gives_way_to_airborne_lidar: bool,
    /// Where the pick, moving or not, lies lower than [`SelectionConfig::airborne_min_z_m`]
    /// and the moving lidar track in the air of
    /// [`SelectionConfig::low_still_gives_way_to_airborne_lidar`] spans (first to last hit) at
    /// least this many times the pick's span, that track takes its place: a bird the Mid-360
    /// saw up close for a few seconds against the UAV the Avia followed overhead all along.
    /// 0: off (the default).
    #[serde(default)]
    pub low_short_gives_way_ratio: f64,
}

impl SelectionConfig {
    /// Whether `track` may be picked at all: confirmed, with [`SelectionConfig::min_hits`], a
    /// score, and not merged into another (its survivor stands for it).
    pub fn eligible(&self, track: &crate::Track) -> bool {
        track.is_confirmed()
            && track.hits() >= self.min_hits
            && !track.score().is_nan()
            && !track.is_merged()
    }

    /// Whether `track` is a sustained rival: at least
    /// [`SelectionConfig::radar_moving_rival_min_hits`] hits from its start to its last hit over
    /// at least [`SelectionConfig::radar_moving_rival_min_s`].
    pub fn sustained(&self, track: &crate::Track) -> bool {
        track.hits() >= self.radar_moving_rival_min_hits
            && track.hit_span_s() >= self.radar_moving_rival_min_s
    }

    /// Whether `track`'s hits lie on average lower than [`SelectionConfig::airborne_min_z_m`]
    /// (never when the rule is off).
    pub fn low(&self, track: &crate::Track) -> bool {
        self.airborne_min_z_m > 0.0
            && track
                .mean_hit_position()
                .is_some_and(|p| p.z < self.airborne_min_z_m)
    }

    /// Whether `track`'s hits lie on average at least [`SelectionConfig::airborne_min_z_m`]
    /// high (never when the rule is off).
    pub fn airborne(&self, track: &crate::Track) -> bool {
        self.airborne_min_z_m > 0.0
            && track
                .mean_hit_position()
                .is_some_and(|p| p.z >= self.airborne_min_z_m)
    }

    /// Whether `track` spans less than [`SelectionConfig::min_extent_m`].
    pub fn is_static(&self, track: &crate::Track) -> bool {
        track.extent() < self.min_extent_m
    }

    /// Whether `track` is a still radar-only track by [`SelectionConfig::radar_still_per_m`]
    /// and [`SelectionConfig::radar_trend_t`] (never when the rule is off or a lidar hit it).
    pub fn is_still_radar(&self, track: &crate::Track) -> bool {
        self.radar_still_per_m > 0.0
            && !has_lidar_hits(track)
            && track.sensors().contains(mmuav_core::Sensor::Radar)
            && !self.radar_moves(track)
    }

    /// Whether a radar-only `track` moved: by the share of its range, or by a significant
    /// drift of its measured range ([`SelectionConfig::radar_trend_t`]).
    pub fn radar_moves(&self, track: &crate::Track) -> bool {
        self.moves_by_share(track) || self.drifts_in_range(track)
    }

    /// Whether `track`'s measured range drifts by [`SelectionConfig::radar_trend_t`] and
    /// [`SelectionConfig::radar_trend_min_m`] (never when the test is off).
    pub fn drifts_in_range(&self, track: &crate::Track) -> bool {
        self.radar_trend_t > 0.0
            && track.range_trend().is_some_and(|r| {
                r.t_stat.abs() >= self.radar_trend_t && r.change_m >= self.radar_trend_min_m
            })
    }

    /// Whether `track` is a moving lidar track: a lidar hit it and it moved by
    /// [`SelectionConfig::moves_by_share`]; with [`SelectionConfig::lidar_rival_min_score`]
    /// above 0, by its lidar hits that scored at least that alone (at least three of them).
    pub fn lidar_moves(&self, track: &crate::Track) -> bool {
        if self.lidar_rival_min_score <= 0.0 {
            return has_lidar_hits(track) && self.moves_by_share(track);
        }
        self.vouched_lidar_hits(track) >= 3
            && track
                .range_and_spread_of(|s| self.vouched(s))
                .is_some_and(|(range, spread)| spread >= self.radar_still_per_m * range)
    }

    /// How many of `track`'s hits a lidar gave whose detection scored at least
    /// [`SelectionConfig::lidar_rival_min_score`].
    pub fn vouched_lidar_hits(&self, track: &crate::Track) -> usize {
        track.steps().iter().filter(|s| self.vouched(s)).count()
    }

    fn vouched(&self, step: &crate::TrackStep) -> bool {
        match &step.kind {
            crate::StepKind::Hit {
                sensor,
                detection_score,
                ..
            } => sensor.is_lidar() && *detection_score >= self.lidar_rival_min_score,
            crate::StepKind::Miss => false,
        }
    }

    /// Whether the RMS spread of `track`'s hit positions is at least
    /// [`SelectionConfig::radar_still_per_m`] of their mean range.
    pub fn moves_by_share(&self, track: &crate::Track) -> bool {
        track
            .range_and_spread()
            .is_some_and(|(range, spread)| spread >= self.radar_still_per_m * range)
    }
}

/// Whether a lidar ever hit `track`.
pub fn has_lidar_hits(track: &crate::Track) -> bool {
    track
        .sensors()
        .intersects(crate::SensorSet::of(&mmuav_core::Sensor::LIDARS))
}

impl Default for SelectionConfig {
    fn default() -> Self {
        Self {
            min_hits: 3,
            min_extent_m: 2.0,
            radar_still_per_m: 0.0,
            radar_moving_rival_min_hits: 0,
            radar_moving_rival_min_s: 0.0,
            radar_trend_t: 0.0,
            radar_trend_min_m: 0.0,
            airborne_min_z_m: 0.0,
            low_still_radar_is_no_pick: false,
            lidar_rival_min_score: 0.0,
            low_still_gives_way_to_airborne_lidar: false,
            low_short_gives_way_ratio: 0.0,
        }
    }
}

/// When two track fragments are joined into one trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StitchConfig {
    /// Chi-square gate (3 dof) on the position difference between the earlier fragment's
    /// last hit predicted to the later fragment's first step and that step.
    pub gate: f64,
    /// Largest time gap between fragments, seconds.
    pub max_gap_s: f64,
    /// Sensors whose hits *support* a fragment: its supported span runs from its first to
    /// its last hit by one of them (the whole fragment if it has none). Fragments that
    /// overlap in time may still be joined when only their unsupported parts overlap (a
    /// radar-only head of the later one, a radar-only tail of the earlier one); the
    /// overlapping unsupported parts are then dropped. Empty: fragments never overlap.
    #[serde(default = "default_anchor_sensors")]
    pub anchor_sensors: SensorSet,
    /// Where the gate refuses a join, the fragments are still joined when both boundary steps
    /// are lidar hits no farther apart than this speed times the gap plus
    /// [`StitchConfig::reach_margin_m`] (metres per second), and each fragment scores at least
    /// [`StitchConfig::reach_min_score_ratio`] of the other: a UAV that climbs or turns
    /// sharply leaves its constant-velocity gate, but not the reach of a UAV's speed. 0: off.
    #[serde(default)]
    pub reach_mps: f64,
    /// The distance a reach join allows on top of the speed's, metres.
    #[serde(default)]
    pub reach_margin_m: f64,
    /// The least share of the other fragment's score each fragment of a reach join has.
    #[serde(default)]
    pub reach_min_score_ratio: f64,
    /// No join, by the gate or by reach, implies a faster flight than this between the
    /// boundary steps: their distance stays within this speed times the gap plus
    /// [`StitchConfig::max_speed_margin_m`] (metres per second). A short fragment far out has
    /// a covariance so wide after a gap of seconds that its gate holds anything. 0: off.
    #[serde(default)]
    pub max_speed_mps: f64,
    /// The distance the speed cap allows on top of its speed's, metres (the boundary steps'
    /// noise).
    #[serde(default)]
    pub max_speed_margin_m: f64,
}

fn default_anchor_sensors() -> SensorSet {
    SensorSet::of(&Sensor::LIDARS)
}

impl Default for StitchConfig {
    fn default() -> Self {
        Self {
            gate: 16.27,
            max_gap_s: 5.0,
            anchor_sensors: default_anchor_sensors(),
            reach_mps: 0.0,
            reach_margin_m: 0.0,
            reach_min_score_ratio: 0.0,
            max_speed_mps: 0.0,
            max_speed_margin_m: 0.0,
        }
    }
}

/// Everything the tracker needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrackerConfig {
    /// The motion model of the Kalman predictor (and so of the RTS smoother, the merger and
    /// the stitching): constant velocity with white-noise acceleration of density `q`.
    pub motion: ConstantVelocity,
    /// Measurement noise per sensor.
    pub sensors: SensorNoiseConfig,
    /// Only detections of these sensors are used (the sensor filter).
    pub use_sensors: Vec<Sensor>,
    pub scans: ScanPolicy,
    /// The gate of the hypothesiser.
    pub gate: Gate,
    /// Track birth and M-of-N confirmation.
    pub initiation: MOfNInitiator,
    /// Track deletion.
    pub deletion: CompositeDeleter,
    /// The track score (and, with the chi-square gate, the association cost).
    pub score: ScoreConfig,
    /// A scan counts for a track's M-of-N, miss count and score only if one of its sensors has
    /// already hit the track: a sensor that never saw a track is presumably blind to it (out
    /// of its field of view) and its scans say nothing about it.
    pub count_only_seeing_sensors: bool,
    /// Keep deleted tracks that were never confirmed (off: they are mostly clutter, and there
    /// can be very many of them).
    pub keep_unconfirmed: bool,
    pub selection: SelectionConfig,
    pub stitching: StitchConfig,
    /// Track coalescence: duplicate tracks on one object are merged.
    pub merging: MergeConfig,
    /// Hysteresis on the detection score. `None`: every detection may update every track.
    /// `Some(s)`: the hypothesiser is wrapped in a [`crate::HysteresisHypothesiser`]: a
    /// tentative track takes only detections that could start a track (score at least
    /// `initiation.min_detection_score`), a confirmed one any detection scoring at least `s`
    /// from a sensor that vouched for it. A confirmed UAV track then lives through a stretch
    /// the classifier doubts (a sparse UAV far overhead that starts to move looks like a bird
    /// for a while), while doubtful detections alone never make a track. A doubted hit never
    /// raises the track score (it adds `min(0, increment)`).
    #[serde(default)]
    pub continuation_min_score: Option<f64>,
    /// Radar clutter uniform in range and angle, its rate estimated from the detections
    /// [`crate::Tracker::process`] is given ([`crate::clutter`]); `None`: the uniform
    /// `score.clutter_density` for every sensor.
    #[serde(default)]
    pub radar_clutter: Option<crate::clutter::RadarClutterConfig>,
    /// The sensors' fields of view ([`crate::fov`]): a detection's association with a track
    /// outside its sensor's view is worth the small outside detection probability, and a scan
    /// counts against a track (its miss lowers the score) only where one of its sensors sees
    /// it. `None`: every sensor sees everywhere.
    #[serde(default)]
    pub fields_of_view: Option<crate::fov::FieldsOfView>,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            motion: ConstantVelocity::new(2.0),
            sensors: SensorNoiseConfig::default(),
            use_sensors: Sensor::POINT_CLOUDS.to_vec(),
            scans: ScanPolicy::PerMessage,
            gate: Gate::ChiSquare { threshold: 16.27 },
            initiation: MOfNInitiator::default(),
            deletion: CompositeDeleter::default(),
            score: ScoreConfig::default(),
            count_only_seeing_sensors: true,
            keep_unconfirmed: false,
            selection: SelectionConfig::default(),
            stitching: StitchConfig::default(),
            merging: MergeConfig::default(),
            continuation_min_score: None,
            radar_clutter: None,
            fields_of_view: None,
        }
    }
}

impl TrackerConfig {
    /// The original code's tracker: CV Kalman with q = 0.15, R = 0.001 I for every sensor,
    /// a 3 m Euclidean gate, deletion when the (full 6x6) covariance trace exceeds 30, a track
    /// from every unassociated detection, confirmed at once (no M-of-N), lidar only, no track
    /// merging.
    ///
    /// The original's prior velocity uncertainty is not documented; 1 m/s per axis is
    /// assumed here.
    pub fn original() -> Self {
        Self {
            motion: ConstantVelocity::new(0.15),
            sensors: SensorNoiseConfig::uniform(SensorNoise::isotropic_variance(0.001)),
            use_sensors: vec![Sensor::Lidar360, Sensor::Avia],
            scans: ScanPolicy::PerMessage,
            gate: Gate::Euclidean { radius: 3.0 },
            initiation: MOfNInitiator {
                confirm_hits: 1,
                confirm_window: 1,
                initial_velocity_sigma: 1.0,
                min_detection_score: 0.0,
                suppress_in_gates: false,
            },
            deletion: CompositeDeleter {
                max_covariance_trace: Some(30.0),
                trace_part: TracePart::Full,
                max_consecutive_misses: None,
                max_coast_s: None,
            },
            score: ScoreConfig::default(),
            count_only_seeing_sensors: false,
            keep_unconfirmed: true,
            selection: SelectionConfig {
                min_hits: 1,
                min_extent_m: 0.0,
                ..SelectionConfig::default()
            },
            stitching: StitchConfig::default(),
            merging: MergeConfig::disabled(),
            continuation_min_score: None,
            radar_clutter: None,
            fields_of_view: None,
        }
    }

    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), TrackError> {
        let bad = |m: &str| Err(TrackError::InvalidConfig(m.to_string()));
        let q = self.motion.q;
        if !(q.is_finite() && q >= 0.0) {
            return bad("motion.q must be finite and >= 0");
        }
        let parts = [
            self.sensors.validate(),
            self.gate.validate(),
            self.initiation.validate(),
            self.deletion.validate(),
            self.score.validate(),
            self.merging.validate(),
        ];
        for p in parts {
            p.map_err(TrackError::InvalidConfig)?;
        }
        if let ScanPolicy::Window { micros } = self.scans {
            if micros < 0 {
                return bad("scan window must be >= 0 microseconds");
            }
        }
        if let Some(Err(m)) = self.radar_clutter.as_ref().map(|c| c.validate()) {
            return bad(&m);
        }
        if let Some(Err(m)) = self.fields_of_view.as_ref().map(|f| f.validate()) {
            return bad(&m);
        }
        if self.continuation_min_score.is_some_and(f64::is_nan) {
            return bad("continuation_min_score is NaN");
        }
        if !self.selection.min_extent_m.is_finite() {
            return bad("selection.min_extent_m must be finite");
        }
        if !(self.stitching.gate > 0.0 && self.stitching.max_gap_s >= 0.0) {
            return bad("stitching gate must be > 0 and max_gap_s >= 0");
        }
        Ok(())
    }
}
