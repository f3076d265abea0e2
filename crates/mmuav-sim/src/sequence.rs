//! One simulated sequence in memory: the world is drawn from the sequence's seed, then every
//! sensor and the total station observe it. Nothing touches the disk.
//!
//! Flights are drawn to be observable: when [`SimConfig::min_observed_fraction`] is above 0,
//! a flight whose sequence would have a smaller observed fraction (see [`crate::observe`]) is
//! redrawn from the next sub-seed of the sequence's flight stream ([`seed::sub_seed`]), up to
//! [`SimConfig::flight_attempts`] flights; the first that qualifies is kept, else the best one.
//! Everything else (flight kind, UAV type, scene, clutter, sensor streams) stays, and the
//! check depends only on the sequence's own seed, so a sequence is still the same whatever
//! the thread count or the number of sequences generated. A sequence whose first flight
//! qualifies is byte-identical to what it was without the check.

use crate::actors::Actor;
use crate::clock::{self, TRUTH_CLOCK};
use crate::config::SimConfig;
use crate::flight::{FlightKind, Trajectory};
use crate::observe;
use crate::scene::Scene;
use crate::seed::{self, Split};
use crate::sensors::{self, avia::Avia, mid360::Mid360, radar::Radar, Frame, PointSensor};
use crate::world::World;
use mmuav_core::{Modality, Point, Stamped, Timestamp, UavType};
use rand::Rng;

/// A simulated sequence: frames per modality, the ground truth samples and the world behind
/// them.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSequence {
    pub split: Split,
    /// 0-based index within the split.
    pub index: usize,
    /// Folder name, `seq0001` for index 0.
    pub name: String,
    pub uav: UavType,
    pub flight: FlightKind,
    /// Sequence start and length.
    pub start: Timestamp,
    pub duration_us: i64,
    pub lidar_360: Vec<Frame>,
    pub avia: Vec<Frame>,
    pub radar: Vec<Frame>,
    /// Total-station samples of the UAV centre on their own ~10 Hz clock.
    pub truth: Vec<Stamped<Point>>,
    /// The world (scene, trajectory, actors) that produced the frames.
    pub world: World,
    /// Fraction of the ground-truth times at which some sensor has UAV returns nearby,
    /// measured on the frames above ([`crate::observe::observed_fraction`]).
    pub observed_fraction: f64,
    /// Flights drawn for this sequence (1: the first one was kept).
    pub flight_attempts: usize,
    /// Whether no drawn flight reached [`SimConfig::min_observed_fraction`] (the best was
    /// kept).
    pub observability_fallback: bool,
    /// The sequence's world: every knob's value ([`crate::worlds::values_of`] of
    /// [`sequence_config`]).
    pub world_values: std::collections::BTreeMap<String, f64>,
    /// Sensor frames removed by dropouts, per modality (Mid-360, Avia, radar).
    pub dropped_frames: [usize; 3],
    /// The sequence's own seed (from the master seed, split and index).
    pub seed: u64,
    /// The camera's frame times (its own clock, [`crate::clock::camera_clock`]); empty with
    /// the camera off.
    pub image_times: Vec<Timestamp>,
    /// The site the sequence was recorded at ([`crate::render::site_of`]): sequences of one
    /// site share their skyline and weather in the images.
    pub site: usize,
}

impl SimSequence {
    /// The exact true UAV centre at any time (from the continuous trajectory).
    pub fn truth_at(&self, t: Timestamp) -> Point {
        self.world.trajectory.position_at(t)
    }

    /// The frames of a point modality (empty for others).
    pub fn frames(&self, m: Modality) -> &[Frame] {
        match m {
            Modality::Lidar360 => &self.lidar_360,
            Modality::Avia => &self.avia,
            Modality::Radar => &self.radar,
            _ => &[],
        }
    }
}

/// Folder name of sequence `index` (0-based).
pub fn sequence_name(index: usize) -> String {
    format!("seq{:04}", index + 1)
}

/// Start of a sequence's clocks: near `start_time_s`, each split and sequence in its own
/// window, plus a random sub-second part.
fn start_time(cfg: &SimConfig, split: Split, index: usize, frac_us: i64) -> Timestamp {
    let window_s = (cfg.seconds.clamp(0.0, crate::config::MAX_SECONDS).ceil() as i64) + 60;
    let split_s = match split {
        Split::Train => 0,
        Split::Val => 1_000_000,
        Split::Test => 2_000_000,
    };
    let idx = i64::try_from(index).unwrap_or(i64::MAX / 4).min(1 << 30);
    let secs = cfg
        .start_time_s
        .saturating_add(split_s)
        .saturating_add(idx.saturating_mul(window_s));
    Timestamp::from_micros(
        secs.saturating_mul(Timestamp::PER_SEC)
            .saturating_add(frac_us),
    )
}

/// A sequence before any sensor ran: the world, the ground truth samples and the seeds.
/// Cheap to build (at most a few frames that may see the UAV, for the observability check);
/// [`SequencePlan::observe`] runs one sensor over it.
#[derive(Debug, Clone, PartialEq)]
pub struct SequencePlan {
    pub split: Split,
    pub index: usize,
    pub name: String,
    pub uav: UavType,
    pub flight: FlightKind,
    pub start: Timestamp,
    pub duration_us: i64,
    /// The sequence's own seed (from the master seed, split and index).
    pub seed: u64,
    pub truth: Vec<Stamped<Point>>,
    pub world: World,
    /// Flights drawn (1: the first one was kept).
    pub flight_attempts: usize,
    /// Whether no drawn flight reached `min_observed_fraction` (the best was kept).
    pub observability_fallback: bool,
    /// The sequence's own configuration: the dataset's, with its world's ranges drawn
    /// ([`sequence_config`]).
    pub config: SimConfig,
}

impl SequencePlan {
    /// The observed fraction the sequence will have with its sensors, computed
    /// cheaply and exactly without simulating it ([`crate::observe::check_world`]): equal to
    /// [`SimSequence::observed_fraction`] of the simulated sequence.
    pub fn observability(&self) -> f64 {
        let (mid, avia, radar) = sensor_models(&self.config);
        let times: Vec<Timestamp> = self.truth.iter().map(|s| s.t).collect();
        crate::observe::check_world(
            &self.world,
            self.seed,
            self.duration_us,
            &times,
            (&mid, &avia, &radar),
        )
    }

    /// Runs one sensor over the sequence (deterministic; the sensor's stream is keyed by its
    /// modality, so sensors are independent of each other).
    pub fn observe<S: PointSensor>(&self, sensor: &S) -> Vec<Frame> {
        sensors::run(sensor, &self.world, self.seed, self.duration_us)
    }

    /// The exact true UAV centre at any time.
    pub fn truth_at(&self, t: Timestamp) -> Point {
        self.world.trajectory.position_at(t)
    }
}

/// `v` clamped to `[lo, hi]`, or `lo` where it is not a number.
fn sane(v: f64, lo: f64, hi: f64) -> f64 {
    if v.is_nan() {
        lo
    } else {
        v.clamp(lo, hi)
    }
}

/// The three point sensors as configured (out-of-range settings clamped).
pub fn sensor_models(cfg: &SimConfig) -> (Mid360, Avia, Radar) {
    let mid = Mid360::default();
    let c = &cfg.clutter;
    let avia = Avia {
        max_range_m: 450.0,
        range_sigma_m: 0.02,
        spurious_prob: sane(c.avia_spurious_prob, 0.0, 1.0),
        spurious_points: sane(c.avia_spurious_points, 0.0, 8.0),
    };
    let r = &cfg.radar;
    let radar = Radar {
        cfg: crate::config::RadarConfig {
            boresight_az_deg: sane(r.boresight_az_deg, -360.0, 360.0),
            tilt_deg: sane(r.tilt_deg, -90.0, 90.0),
            fov_az_deg: sane(r.fov_az_deg, 0.0, 360.0),
            fov_el_deg: sane(r.fov_el_deg, 0.0, 180.0),
            max_range_m: sane(r.max_range_m, 0.0, 10_000.0),
            range_sigma_m: sane(r.range_sigma_m, 0.0, 100.0),
            angle_sigma_deg: sane(r.angle_sigma_deg, 0.0, 90.0),
            max_points: r.max_points,
            repeat_prob: sane(r.repeat_prob, 0.0, 1.0),
            pd_scale: sane(r.pd_scale, 0.0, 100.0),
            empty_prob: sane(r.empty_prob, 0.0, 1.0),
        },
        false_max_m: sane(c.radar_false_max_m, 0.0, 10_000.0),
        far_ghosts_per_frame: sane(c.radar_far_ghosts_per_frame, 0.0, 100.0),
        false_per_frame: sane(c.radar_false_per_frame, 0.0, 100.0),
        ghost_prob: sane(c.radar_ghost_prob, 0.0, 1.0),
    };
    (mid, avia, radar)
}

/// The UAV type of a recording cut into several sequences: drawn once for the recording,
/// from a stream of its first sequence, so every piece carries it; `None` where each sequence
/// is its own recording (its own draw stands, as before recordings existed).
fn recording_type(dataset: &SimConfig, split: Split, index: usize) -> Option<UavType> {
    let per = dataset.camera.sequences_per_site;
    if per <= 1 {
        return None;
    }
    let first = crate::render::site_of(&dataset.camera, index) * per;
    let mut rng = seed::rng(seed::stream_seed(
        seed::sequence_seed(dataset.seed, split, first),
        "recording",
    ));
    Some(UavType::ALL[rng.random_range(0..UavType::ALL.len())])
}

/// Draws the world and ground truth of sequence `index` (0-based) of `split`, without
/// running the sensors over the whole sequence (the observability check, when enabled, casts
/// rays at the UAV and runs the frames that may see it). Deterministic in (config, split,
/// index).
pub fn plan_sequence(cfg: &SimConfig, split: Split, index: usize) -> SequencePlan {
    plan_and_check(cfg, split, index).0
}

/// [`plan_sequence`] and, where the observability check kept the first flight that
/// qualified, what the check found (its frames are the sequence's own, for reuse).
fn plan_and_check(
    dataset: &SimConfig,
    split: Split,
    index: usize,
) -> (SequencePlan, Option<observe::Check>) {
    let sseed = seed::sequence_seed(dataset.seed, split, index);
    let cfg = &sequence_config(dataset, split, index);
    let mut meta = seed::rng(seed::stream_seed(sseed, "meta"));
    let seconds = if cfg.seconds.is_finite() {
        cfg.seconds.clamp(0.1, crate::config::MAX_SECONDS)
    } else {
        10.0
    };
    let duration_us = (seconds * 1e6).round() as i64;
    let start = start_time(cfg, split, index, meta.random_range(0..1_000_000));
    let drawn = UavType::ALL[meta.random_range(0..UavType::ALL.len())];
    let uav = cfg
        .uav
        .unwrap_or_else(|| recording_type(dataset, split, index).unwrap_or(drawn));
    let departures = Departures::draw(cfg, sseed);
    let flight = if departures.agile {
        FlightKind::Agile
    } else {
        FlightKind::draw(cfg.flight, &mut meta)
    };

    let scene = Scene::generate_dense(
        cfg.scene_density,
        &mut seed::rng(seed::stream_seed(sseed, "scene")),
    );
    let flight_stream = seed::stream_seed(sseed, "flight");
    let draw_flight = |attempt: usize, ground: &crate::scene::Ground| {
        Trajectory::generate_from(
            flight,
            start.offset(-departures.lead_us),
            seconds + departures.lead_us as f64 * 1e-6,
            ground,
            departures.takeoff_h,
            &mut seed::rng(seed::sub_seed(flight_stream, attempt as u64)),
        )
    };
    let trajectory = draw_flight(0, &scene.ground);
    let clutter = crate::config::ClutterConfig {
        walkers: sane(cfg.clutter.walkers, 0.0, 100.0),
        cars: sane(cfg.clutter.cars, 0.0, 100.0),
        birds: sane(cfg.clutter.birds, 0.0, 100.0),
        ..cfg.clutter.clone()
    };
    let actors = Actor::generate(&clutter, &mut seed::rng(seed::stream_seed(sseed, "actors")));
    let mut world = World {
        scene,
        uav,
        uav_diagonal_m: if cfg.same_size {
            crate::config::SAME_SIZE_UAV.diagonal_m()
        } else {
            uav.diagonal_m()
        },
        flight,
        trajectory,
        actors,
        start,
        lidar_bias_scale: sane(cfg.lidar_bias_scale, -10.0, 10.0),
        uav_reflect: sane(cfg.lidar_uav_reflect, 0.0, 1.0),
        avia_statics: Vec::new(),
        radar_reflectors: Vec::new(),
    };
    crate::fixtures::place(&mut world, cfg, sseed);
    let mut clock_rng = seed::rng(seed::stream_seed(sseed, "truth-clock"));
    let times = clock::ticks(start, duration_us, &TRUTH_CLOCK, &mut clock_rng);

    let (reusable, flight_attempts, observability_fallback) =
        observable_flight(cfg, sseed, duration_us, &times, &mut world, draw_flight);
    let truth = times
        .into_iter()
        .map(|t| Stamped::new(t, world.trajectory.position_at(t)))
        .collect();
    let plan = SequencePlan {
        split,
        index,
        name: sequence_name(index),
        uav,
        flight,
        start,
        duration_us,
        seed: sseed,
        truth,
        world,
        flight_attempts,
        observability_fallback,
        config: cfg.clone(),
    };
    (plan, reusable)
}

/// With the observability check on ([`SimConfig::min_observed_fraction`] > 0), the first
/// flight (of `draw_flight`'s) that passes it at the truth `times`, else the most promising;
/// returns what [`choose_flight`] does. With it off: the world's flight, one attempt.
fn observable_flight(
    cfg: &SimConfig,
    sseed: u64,
    duration_us: i64,
    times: &[Timestamp],
    world: &mut World,
    draw_flight: impl Fn(usize, &crate::scene::Ground) -> Trajectory,
) -> (Option<observe::Check>, usize, bool) {
    let min_fraction = sane(cfg.min_observed_fraction, 0.0, 1.0);
    if min_fraction <= 0.0 {
        return (None, 1, false);
    }
    let (mid, avia, radar) = sensor_models(cfg);
    let check = |w: &World| {
        observe::check(
            w,
            sseed,
            duration_us,
            times,
            (&mid, &avia, &radar),
            Some(min_fraction),
        )
    };
    let most = cfg
        .flight_attempts
        .clamp(1, crate::config::MAX_FLIGHT_ATTEMPTS);
    choose_flight(world, most, draw_flight, check)
}

/// Draws flights for `world` (attempt 0's is in it already) until one passes the
/// observability `check`, at most `most` attempts; returns the passing check, the attempts
/// made and whether none passed. Without a pass, `world` keeps the most promising flight:
/// highest upper bound, then lower bound.
fn choose_flight(
    world: &mut World,
    most: usize,
    draw_flight: impl Fn(usize, &crate::scene::Ground) -> Trajectory,
    check: impl Fn(&World) -> observe::Check,
) -> (Option<observe::Check>, usize, bool) {
    let mut best: Option<((f64, f64), Trajectory)> = None;
    let mut kept = None;
    for attempt in 0..most {
        if attempt > 0 {
            world.trajectory = draw_flight(attempt, &world.scene.ground);
        }
        let c = check(world);
        if c.passes {
            kept = Some((c, attempt + 1));
            break;
        }
        let score = (c.upper, c.lower);
        if best.as_ref().is_none_or(|b| score > b.0) {
            best = Some((score, world.trajectory.clone()));
        }
    }
    match (kept, best) {
        (Some((c, n)), _) => (Some(c), n, false),
        (None, Some((_, tr))) => {
            world.trajectory = tr;
            (None, most, true)
        }
        (None, None) => (None, most, true),
    }
}

/// Simulates sequence `index` (0-based) of `split`: the plan and every sensor.
/// Deterministic in (config, split, index). Out-of-range settings are clamped here;
/// [`crate::write_dataset`] rejects them instead.
pub fn simulate_sequence(cfg: &SimConfig, split: Split, index: usize) -> SimSequence {
    let (plan, checked) = plan_and_check(cfg, split, index);
    let (mid, avia, radar) = sensor_models(&plan.config);
    // The frames the observability check already ran are reused (they are the same frames).
    let (lidar_360, avia, radar) = match checked {
        Some(c) => (
            sensors::run_reusing(&mid, &plan.world, plan.seed, plan.duration_us, c.lidar_360),
            sensors::run_reusing(&avia, &plan.world, plan.seed, plan.duration_us, c.avia),
            c.radar,
        ),
        None => (
            plan.observe(&mid),
            plan.observe(&avia),
            plan.observe(&radar),
        ),
    };
    let (mut lidar_360, mut avia, mut radar) = (lidar_360, avia, radar);
    let dropped_frames = crate::fixtures::drop_out(
        &plan.config,
        plan.seed,
        plan.start,
        plan.duration_us,
        [&mut lidar_360, &mut avia, &mut radar],
    );
    let times: Vec<Timestamp> = plan.truth.iter().map(|s| s.t).collect();
    let observed_fraction = observe::observed_fraction(&times, &lidar_360, &avia, &radar);
    let camera = &plan.config.camera;
    let image_times = if camera.enabled {
        let mut rng = seed::rng(seed::stream_seed(plan.seed, "camera-clock"));
        let spec = clock::camera_clock(camera.hz);
        clock::ticks(plan.start, plan.duration_us, &spec, &mut rng)
    } else {
        Vec::new()
    };
    SimSequence {
        split: plan.split,
        index: plan.index,
        name: plan.name,
        uav: plan.uav,
        flight: plan.flight,
        start: plan.start,
        duration_us: plan.duration_us,
        lidar_360,
        avia,
        radar,
        truth: plan.truth,
        world: plan.world,
        observed_fraction,
        flight_attempts: plan.flight_attempts,
        observability_fallback: plan.observability_fallback,
        world_values: crate::worlds::values_of(&plan.config),
        dropped_frames,
        seed: plan.seed,
        image_times,
        site: crate::render::site_of(camera, plan.index),
    }
}

/// The configuration sequence `index` of `split` is simulated with: `cfg` itself, or, where
/// its world has ranges ([`crate::worlds::WorldSpec::ranges`]), `cfg` with every ranged knob
/// drawn from the sequence's own `world` stream.
pub fn sequence_config(cfg: &SimConfig, split: Split, index: usize) -> SimConfig {
    match &cfg.world.ranges {
        None => cfg.clone(),
        Some(r) => {
            let sseed = seed::sequence_seed(cfg.seed, split, index);
            r.draw(cfg, &mut seed::rng(seed::stream_seed(sseed, "world")))
        }
    }
}

/// How a sequence's flight departs from its kind's plain shape
/// ([`crate::config::FlightOptions`]), drawn from the sequence's `departures` stream (which
/// nothing else uses, so a world without departures draws exactly what it did before they
/// existed).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Departures {
    agile: bool,
    /// The flight started this long before the sequence, µs (0: with it).
    lead_us: i64,
    /// A take-off on the ground this far from the rig, m.
    takeoff_h: Option<f64>,
}

impl Departures {
    fn draw(cfg: &SimConfig, sseed: u64) -> Self {
        let f = &cfg.flights;
        let mut rng = seed::rng(seed::stream_seed(sseed, "departures"));
        let mut coin = |p: f64| -> bool { p > 0.0 && rng.random::<f64>() < p };
        let agile = coin(f.agile_prob);
        let mid = coin(f.mid_flight_prob);
        let near = coin(f.takeoff_near_rig_prob);
        Self {
            agile,
            lead_us: if mid {
                rng.random_range(3_000_000..30_000_000)
            } else {
                0
            },
            takeoff_h: near.then(|| rng.random_range(1.5..4.0)),
        }
    }
}
