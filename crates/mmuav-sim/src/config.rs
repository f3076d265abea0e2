//! The simulator's settings: how many sequences per split, how long, which seed, which flights,
//! how much clutter and how the radar is mounted. `SimConfig::default()` is the default
//! simulator, calibrated against the real validation sample.

use mmuav_camera::Rig;
use serde::{Deserialize, Serialize};

/// Which kind of flight the sequences get.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlightProfile {
    /// Each sequence draws one of the kinds below (easy 20 %, local 35 %, far 30 %,
    /// overhead 15 %).
    Mixed,
    /// Hovers within ~3 m of the rig at z ≈ 1.5–2 m, like the real validation sample: first
    /// above the rig (inside the Avia cone), then towards −x (in the radar's view), then aside.
    Easy,
    /// Take-off near the rig, wandering within ~40 m at up to 40 m altitude, 1.5–6 m/s.
    Local,
    /// Long, fast flights out to 150 m and up to 100 m altitude, 4–10 m/s; often out of view.
    Far,
    /// Climbs through the Avia cone above the rig to 30–100 m and back.
    Overhead,
}

/// Amounts of clutter: moving objects and false returns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ClutterConfig {
    /// Mean number of pedestrians on the ground per sequence (Poisson).
    pub walkers: f64,
    /// Mean number of cars driving past per sequence (Poisson).
    pub cars: f64,
    /// Mean number of birds in the sky per sequence (Poisson).
    pub birds: f64,
    /// Probability that an Avia frame holds a burst of spurious far returns (30–450 m).
    pub avia_spurious_prob: f64,
    /// Mean number of points of such a burst (at most 8 are kept).
    pub avia_spurious_points: f64,
    /// Mean number of false radar points per frame (Poisson), uniform in the field of view.
    pub radar_false_per_frame: f64,
    /// Probability that a radar detection of the UAV comes with a ground multipath ghost.
    pub radar_ghost_prob: f64,
    /// Farthest range of the false radar points, metres (they lie uniformly from 3 m to the
    /// nearer of this and the radar's range; the default reaches the radar's range).
    pub radar_false_max_m: f64,
    /// Mean number of far ghost points per radar frame (Poisson), uniform in the view beyond
    /// 150 m (range-folded returns of distant reflectors).
    pub radar_far_ghosts_per_frame: f64,
    /// Mean number of fixed radar reflectors in the radar's view per sequence (Poisson): masts,
    /// fences, roof edges 8–80 m out that return in most frames, at the same place.
    pub radar_reflectors: f64,
    /// Mean number of static objects inside the Avia's cone per sequence (Poisson): tree
    /// tops, masts and roof edges that the real Avia sees in some places.
    pub avia_statics: f64,
    /// Nearest and farthest range of those objects, metres.
    pub avia_static_range_m: [f64; 2],
}

impl Default for ClutterConfig {
    fn default() -> Self {
        Self {
            walkers: 2.0,
            cars: 0.8,
            birds: 1.5,
            avia_spurious_prob: 0.26,
            avia_spurious_points: 2.5,
            radar_false_per_frame: 0.3,
            radar_ghost_prob: 0.15,
            radar_false_max_m: 350.0,
            radar_far_ghosts_per_frame: 0.0,
            radar_reflectors: 0.0,
            avia_statics: 0.0,
            avia_static_range_m: [18.0, 26.0],
        }
    }
}

/// The radar's mounting and error model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RadarConfig {
    /// Azimuth of the boresight, degrees (0 = +x, 90 = +y). Default 180: towards −x.
    pub boresight_az_deg: f64,
    /// Elevation of the boresight, degrees above the horizon.
    pub tilt_deg: f64,
    /// Full azimuth field of view, degrees.
    pub fov_az_deg: f64,
    /// Full elevation field of view, degrees.
    pub fov_el_deg: f64,
    /// Maximum range, metres.
    pub max_range_m: f64,
    /// Range noise, metres (1 sigma).
    pub range_sigma_m: f64,
    /// Angle noise (azimuth and elevation), degrees (1 sigma).
    pub angle_sigma_deg: f64,
    /// Most points in one message.
    pub max_points: usize,
    /// Probability that a message repeats the previous one exactly (the real driver
    /// republishes stale clouds; the sample shows long runs of identical messages).
    pub repeat_prob: f64,
    /// Scale of the UAV's detection probability (1 = the radar equation's; the result is kept
    /// at most 0.98).
    pub pd_scale: f64,
    /// Probability that a message is empty whatever is in view (driver drops, interference).
    pub empty_prob: f64,
}

impl Default for RadarConfig {
    fn default() -> Self {
        Self {
            boresight_az_deg: 180.0,
            tilt_deg: 15.0,
            fov_az_deg: 120.0,
            fov_el_deg: 30.0,
            max_range_m: 350.0,
            range_sigma_m: 0.3,
            angle_sigma_deg: 1.5,
            max_points: 20,
            repeat_prob: 0.45,
            pd_scale: 1.0,
            empty_prob: 0.0,
        }
    }
}

/// How flights may depart from their kind's plain shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FlightOptions {
    /// Probability that a roaming flight takes off from the ground 1.5–4 m from the rig.
    pub takeoff_near_rig_prob: f64,
    /// Probability that the sequence starts 3–30 s into the flight (the UAV already in the
    /// air, wherever the flight took it) instead of at its start.
    pub mid_flight_prob: f64,
    /// Probability that the flight is an agile one ([`crate::FlightKind::Agile`]: stop-and-go,
    /// sharp turns, climbs and drops) instead of the drawn kind.
    pub agile_prob: f64,
}

impl Default for FlightOptions {
    fn default() -> Self {
        Self {
            takeoff_near_rig_prob: 0.0,
            mid_flight_prob: 0.0,
            agile_prob: 0.0,
        }
    }
}

/// Sensor dropouts: stretches in which a sensor writes no frames at all.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DropoutConfig {
    /// Probability, per sensor and sequence, of one dropout.
    pub prob: f64,
    /// Shortest and longest dropout, seconds.
    pub seconds: [f64; 2],
}

impl Default for DropoutConfig {
    fn default() -> Self {
        Self {
            prob: 0.0,
            seconds: [0.5, 2.5],
        }
    }
}

/// The type whose body size every UAV gets with [`SimConfig::same_size`].
pub const SAME_SIZE_UAV: mmuav_core::UavType = mmuav_core::UavType::Mavic3;

/// The fisheye camera's frames (`Image/<stem>.png`, see [`crate::render`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CameraSimConfig {
    /// Render the frames (default on; `mmuav simulate --no-images` turns it off).
    pub enabled: bool,
    /// Frame rate, Hz. The real camera runs at ~30 Hz; the default 10 Hz bounds disk use
    /// (about 1.5 MB a frame: ~15 MB per second of sequence).
    pub hz: f64,
    /// The calibration the frames are rendered with (`None`: [`Rig::mmaud_default`]). It is
    /// the simulator's truth, recorded in `<split>/camera-truth.json`.
    pub rig: Option<Rig>,
    /// Sensor noise, grey levels (1 sigma, each channel, inside the image circle). It
    /// decides the PNG size with the fast encoder: 0.35 gives ~1.45 MB frames, 0 ~0.9 MB,
    /// 1 ~1.9 MB.
    pub noise_sigma: f64,
    /// Exposure time, milliseconds: the motion blur along the image-plane velocity.
    pub exposure_ms: f64,
    /// Mean number of birds per sequence that only the camera sees (Poisson), 8–50 m from
    /// the rig; the world's birds ([`ClutterConfig::birds`]) are drawn as well.
    pub birds: f64,
    /// Vignetting: the brightness lost at the image circle's edge (0 = none).
    pub vignetting: f64,
    /// Consecutive sequences of a split cut from one recording, as the challenge's short
    /// sequences were: they share the site (skyline, weather, sun) and the UAV's type, and
    /// follow each other with gaps (see `start_time`); sequence `i` is of recording
    /// `i / sequences_per_site`. Each piece's flight is drawn on its own. 1: every sequence
    /// its own recording.
    pub sequences_per_site: usize,
}

impl Default for CameraSimConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            hz: 10.0,
            rig: None,
            noise_sigma: 0.35,
            exposure_ms: 5.0,
            birds: 0.5,
            vignetting: 0.25,
            sequences_per_site: 1,
        }
    }
}

/// Highest accepted [`CameraSimConfig::hz`].
pub const MAX_IMAGE_HZ: f64 = 60.0;

impl CameraSimConfig {
    /// Whether every setting is the default's.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// The calibration to render with.
    pub fn rig(&self) -> Rig {
        self.rig.clone().unwrap_or_else(Rig::mmaud_default)
    }

    /// Checks the settings; the message names the bad one.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.hz.is_finite() && self.hz > 0.0 && self.hz <= MAX_IMAGE_HZ) {
            return Err(format!(
                "camera.hz must be in (0, {MAX_IMAGE_HZ}], got {}",
                self.hz
            ));
        }
        for (name, v, hi) in [
            ("camera.noise_sigma", self.noise_sigma, 30.0),
            ("camera.exposure_ms", self.exposure_ms, 100.0),
            ("camera.birds", self.birds, 20.0),
            ("camera.vignetting", self.vignetting, 1.0),
        ] {
            finite_nonneg(name, v)?;
            if v > hi {
                return Err(format!("{name} must be at most {hi}, got {v}"));
            }
        }
        if self.sequences_per_site == 0 {
            return Err("camera.sequences_per_site must be at least 1".into());
        }
        if let Some(rig) = &self.rig {
            rig.check().map_err(|e| format!("camera.rig: {e}"))?;
        }
        Ok(())
    }
}

/// Everything the simulator needs. Serialisable so a dataset can record how it was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SimConfig {
    /// Sequences in `train/` (with ground truth and class).
    pub train: usize,
    /// Sequences in `val/` (sensors only; truth in `val_truth.csv`).
    pub val: usize,
    /// Sequences in `test/` (sensors only; truth in `test_truth.csv`).
    pub test: usize,
    /// Length of each sequence, seconds.
    pub seconds: f64,
    /// Master seed; every sequence derives its own from (seed, split, index).
    pub seed: u64,
    /// Write zero padding exactly like the real data (19968/20064 rows for the Mid-360,
    /// 24000 for the Avia). `false` writes only the real points (faster, for tests).
    pub pad: bool,
    /// Kind of flights.
    pub flight: FlightProfile,
    /// Force one UAV type for every sequence (`None`: drawn uniformly per sequence).
    pub uav: Option<mmuav_core::UavType>,
    /// Moving clutter and false returns.
    pub clutter: ClutterConfig,
    /// Radar mounting and noise.
    pub radar: RadarConfig,
    /// Scale of the smooth systematic bias of lidar returns on the UAV (1 = default, up to
    /// ~1 m at high altitude and range; 0 = none).
    pub lidar_bias_scale: f64,
    /// Whole seconds of the first sequence's start clock (ROS time).
    pub start_time_s: i64,
    /// Smallest acceptable observed fraction of a sequence (the fraction of its ground-truth
    /// times at which some sensor has UAV returns, see [`crate::observe`]). A drawn flight
    /// that gives less is redrawn from the sequence's next flight sub-seed, up to
    /// `flight_attempts` flights; if none qualifies the best is kept (and reported). The
    /// flight kind, UAV type, scene and clutter stay. 0 disables the check (every sequence
    /// keeps its first flight, as before the check existed).
    pub min_observed_fraction: f64,
    /// Most flights drawn per sequence when `min_observed_fraction` > 0 (the first included).
    pub flight_attempts: usize,
    /// Probability that a lidar ray hitting the UAV gives a return (its dark, small parts
    /// absorb; 0.6 by default).
    pub lidar_uav_reflect: f64,
    /// Scale of the number of buildings, low objects and trees around the rig (1 = the real
    /// sample's surroundings).
    pub scene_density: f64,
    /// Take-off near the rig, sequences that start mid-flight, agile flights.
    pub flights: FlightOptions,
    /// Sensor dropouts.
    pub dropouts: DropoutConfig,
    /// The world this configuration was made from, and the ranges each sequence draws its
    /// world from (see [`crate::worlds`]).
    pub world: crate::worlds::WorldSpec,
    /// The fisheye camera (`Image/`); written to the settings file only where it differs
    /// from the default, so a dataset made with the default camera records the same settings
    /// as before the camera existed.
    #[serde(skip_serializing_if = "CameraSimConfig::is_default")]
    pub camera: CameraSimConfig,
    /// One body size for all four UAV types (the Mavic 3's, [`SAME_SIZE_UAV`]): the lidar
    /// and radar returns cannot tell the types apart, only the images' shapes and colours
    /// can. Off by default (each type its real size); written to the settings file only when
    /// on.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub same_size: bool,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            train: 100,
            val: 16,
            test: 16,
            seconds: 10.0,
            seed: 2024,
            pad: true,
            flight: FlightProfile::Mixed,
            uav: None,
            clutter: ClutterConfig::default(),
            radar: RadarConfig::default(),
            lidar_bias_scale: 1.0,
            start_time_s: 1_706_255_621,
            min_observed_fraction: DEFAULT_MIN_OBSERVED_FRACTION,
            flight_attempts: DEFAULT_FLIGHT_ATTEMPTS,
            lidar_uav_reflect: crate::world::UAV_LIDAR_REFLECT,
            scene_density: 1.0,
            flights: FlightOptions::default(),
            dropouts: DropoutConfig::default(),
            world: crate::worlds::WorldSpec::default(),
            camera: CameraSimConfig::default(),
            same_size: false,
        }
    }
}

/// Longest sequence accepted, seconds.
pub const MAX_SECONDS: f64 = 3600.0;
/// Default [`SimConfig::min_observed_fraction`].
pub const DEFAULT_MIN_OBSERVED_FRACTION: f64 = 0.6;
/// Default [`SimConfig::flight_attempts`].
pub const DEFAULT_FLIGHT_ATTEMPTS: usize = 12;
/// Largest [`SimConfig::flight_attempts`] accepted.
pub const MAX_FLIGHT_ATTEMPTS: usize = 1000;

impl SimConfig {
    /// Checks the settings; the message says which one is wrong.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.seconds.is_finite() && self.seconds > 0.0 && self.seconds <= MAX_SECONDS) {
            return Err(format!(
                "seconds must be in (0, {MAX_SECONDS}], got {}",
                self.seconds
            ));
        }
        let c = &self.clutter;
        finite_nonneg("clutter.walkers", c.walkers)?;
        finite_nonneg("clutter.cars", c.cars)?;
        finite_nonneg("clutter.birds", c.birds)?;
        finite_nonneg("clutter.avia_spurious_points", c.avia_spurious_points)?;
        finite_nonneg("clutter.radar_false_per_frame", c.radar_false_per_frame)?;
        prob("clutter.avia_spurious_prob", c.avia_spurious_prob)?;
        prob("clutter.radar_ghost_prob", c.radar_ghost_prob)?;
        if c.walkers > 100.0 || c.cars > 100.0 || c.birds > 100.0 {
            return Err("clutter counts above 100 per sequence are not supported".into());
        }
        let r = &self.radar;
        for (name, v) in [
            ("radar.boresight_az_deg", r.boresight_az_deg),
            ("radar.tilt_deg", r.tilt_deg),
        ] {
            if !v.is_finite() {
                return Err(format!("{name} must be finite, got {v}"));
            }
        }
        for (name, v) in [
            ("radar.fov_az_deg", r.fov_az_deg),
            ("radar.fov_el_deg", r.fov_el_deg),
            ("radar.max_range_m", r.max_range_m),
            ("radar.range_sigma_m", r.range_sigma_m),
            ("radar.angle_sigma_deg", r.angle_sigma_deg),
        ] {
            finite_nonneg(name, v)?;
        }
        if r.fov_az_deg > 360.0 || r.fov_el_deg > 180.0 {
            return Err("radar field of view too wide".into());
        }
        prob("radar.repeat_prob", r.repeat_prob)?;
        if !(self.lidar_bias_scale.is_finite() && self.lidar_bias_scale.abs() <= 10.0) {
            return Err(format!(
                "lidar_bias_scale must be finite and at most 10, got {}",
                self.lidar_bias_scale
            ));
        }
        self.validate_world_parts()?;
        self.camera.validate()?;
        self.world.validate()?;
        prob("min_observed_fraction", self.min_observed_fraction)?;
        if !(1..=MAX_FLIGHT_ATTEMPTS).contains(&self.flight_attempts) {
            return Err(format!(
                "flight_attempts must be in 1..={MAX_FLIGHT_ATTEMPTS}, got {}",
                self.flight_attempts
            ));
        }
        if !(0..=4_000_000_000).contains(&self.start_time_s) {
            return Err(format!(
                "start_time_s must be in 0..=4e9, got {}",
                self.start_time_s
            ));
        }
        Ok(())
    }
}

impl SimConfig {
    /// The checks of the parts that worlds vary (`crate::worlds`): the added clutter, the
    /// radar's detection probability and empty messages, the lidar's UAV reflectance, the
    /// scene density, the flight options and the dropouts.
    fn validate_world_parts(&self) -> Result<(), String> {
        finite_nonneg("clutter.radar_false_max_m", self.clutter.radar_false_max_m)?;
        finite_nonneg(
            "clutter.radar_far_ghosts_per_frame",
            self.clutter.radar_far_ghosts_per_frame,
        )?;
        finite_nonneg("clutter.radar_reflectors", self.clutter.radar_reflectors)?;
        finite_nonneg("clutter.avia_statics", self.clutter.avia_statics)?;
        if self.clutter.radar_far_ghosts_per_frame > 100.0 || self.clutter.radar_reflectors > 100.0
        {
            return Err("radar ghosts or reflectors above 100 are not supported".into());
        }
        if self.clutter.avia_statics > 100.0 {
            return Err("clutter.avia_statics above 100 is not supported".into());
        }
        let [near, far] = self.clutter.avia_static_range_m;
        if !(near.is_finite() && far.is_finite() && 1.0 <= near && near <= far && far <= 450.0) {
            return Err(format!(
                "clutter.avia_static_range_m must be [near, far] with 1 <= near <= far <= 450, got [{near}, {far}]"
            ));
        }
        finite_nonneg("radaself.radar.pd_scale", self.radar.pd_scale)?;
        prob("radaself.radar.empty_prob", self.radar.empty_prob)?;
        prob("lidar_uav_reflect", self.lidar_uav_reflect)?;
        if !(self.scene_density.is_finite() && (0.0..=5.0).contains(&self.scene_density)) {
            return Err(format!(
                "scene_density must be in [0, 5], got {}",
                self.scene_density
            ));
        }
        let f = &self.flights;
        prob("flights.takeoff_near_rig_prob", f.takeoff_near_rig_prob)?;
        prob("flights.mid_flight_prob", f.mid_flight_prob)?;
        prob("flights.agile_prob", f.agile_prob)?;
        prob("dropouts.prob", self.dropouts.prob)?;
        let [lo, hi] = self.dropouts.seconds;
        if !(lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= hi && hi <= MAX_SECONDS) {
            return Err(format!(
                "dropouts.seconds must be [shortest, longest] with 0 < shortest <= longest, got [{lo}, {hi}]"
            ));
        }
        Ok(())
    }
}

/// `Ok` when `v` is finite and not negative; the message names the setting.
fn finite_nonneg(name: &str, v: f64) -> Result<(), String> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(format!("{name} must be a finite number >= 0, got {v}"))
    }
}

/// `Ok` when `v` is a probability; the message names the setting.
fn prob(name: &str, v: f64) -> Result<(), String> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(format!("{name} must be a probability in [0, 1], got {v}"))
    }
}
