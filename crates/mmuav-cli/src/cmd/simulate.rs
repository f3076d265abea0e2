//! `mmuav simulate`: a dataset with ground truth from the project's simulator, camera images
//! included (`--no-images` leaves them out).

use std::path::PathBuf;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use mmuav_sim::{FlightProfile, SimConfig};

#[derive(clap::Args)]
pub struct Args {
    /// Output folder: DIR/{train,val,test}/seqNNNN/ and DIR/{val,test}_{timestamps,truth}.csv.
    /// It is replaced whole (built beside it in .DIR.mmuav-tmp-PID-N, then swapped in: a
    /// stopped run leaves the previous dataset as it was); a folder holding anything else is
    /// refused.
    #[arg(long)]
    pub out: PathBuf,
    /// Sequences with ground truth and class.
    #[arg(long, default_value_t = 16)]
    pub train: usize,
    /// Sensor-only validation sequences (truth in val_truth.csv).
    #[arg(long, default_value_t = 4)]
    pub val: usize,
    /// Sensor-only test sequences (queries in test_timestamps.csv, truth in test_truth.csv).
    #[arg(long, default_value_t = 4)]
    pub test: usize,
    /// Length of each sequence, seconds.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    #[arg(long, default_value_t = 2024)]
    pub seed: u64,
    /// Kind of flights.
    #[arg(long, value_enum, default_value = "mixed")]
    pub flight: Flight,
    /// Omit the zero-padding rows the real sensor drivers write (smaller, faster files).
    #[arg(long)]
    pub no_pad: bool,
    /// Start from the settings in this JSON file (a SimConfig; flags given here override it).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The world to draw from: a preset (default, dense-radar, urban, degraded, agile,
    /// unseen, coast, airfield, harbour, forest, motorway, farmland, quarry, rooftop) or `random` (each sequence draws its own world from the training ranges).
    /// Applied on top of --config; recorded in each split's world.json.
    #[arg(long)]
    pub world: Option<String>,
    /// Write no camera images (Image/ and <split>/camera-truth.json); the other files are
    /// the same with or without them.
    #[arg(long)]
    pub no_images: bool,
    /// Camera frames per second [default: 10, to bound disk use, about 1.5 MB a frame; the
    /// real camera runs at ~30 Hz].
    #[arg(long, value_name = "HZ")]
    pub image_hz: Option<f64>,
    /// Render the images with this calibration file (mmuav-camera's JSON) instead of the
    /// default rig; recorded as the split's camera-truth.json.
    #[arg(long, value_name = "FILE")]
    pub camera: Option<PathBuf>,
    /// Sensor noise of the images, grey levels (1 sigma) [default: 0.35].
    #[arg(long, value_name = "SIGMA")]
    pub image_noise: Option<f64>,
    /// Exposure time of the images, milliseconds: the motion blur [default: 5].
    #[arg(long, value_name = "MS")]
    pub exposure_ms: Option<f64>,
    /// Mean number of birds per sequence that only the camera sees [default: 0.5].
    #[arg(long, value_name = "MEAN")]
    pub image_birds: Option<f64>,
    /// Consecutive sequences of a split cut from one recording: the same site (skyline and
    /// weather in the images) and the same UAV type, as the challenge's short sequences
    /// were cut from longer ones [default: 1].
    #[arg(long, value_name = "N")]
    pub sequences_per_site: Option<usize>,
    /// One body size (the Mavic 3's) for all four UAV types, so that the lidar and radar
    /// returns cannot tell the types apart and only the images can.
    #[arg(long)]
    pub same_size: bool,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Flight {
    Mixed,
    Easy,
    Local,
    Far,
    Overhead,
}

impl From<Flight> for FlightProfile {
    fn from(f: Flight) -> Self {
        match f {
            Flight::Mixed => FlightProfile::Mixed,
            Flight::Easy => FlightProfile::Easy,
            Flight::Local => FlightProfile::Local,
            Flight::Far => FlightProfile::Far,
            Flight::Overhead => FlightProfile::Overhead,
        }
    }
}

pub fn config_of(a: &Args) -> Result<SimConfig> {
    let mut cfg = match &a.config {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            serde_json::from_str(&text)
                .with_context(|| format!("{}: not a simulator config", p.display()))?
        }
        None => SimConfig::default(),
    };
    if let Some(w) = &a.world {
        cfg = mmuav_sim::worlds::named(&cfg, w).map_err(anyhow::Error::msg)?;
    }
    cfg.train = a.train;
    cfg.val = a.val;
    cfg.test = a.test;
    cfg.seconds = a.seconds;
    cfg.seed = a.seed;
    cfg.flight = a.flight.into();
    cfg.pad = !a.no_pad;
    camera_of(a, &mut cfg)?;
    Ok(cfg)
}

/// The camera flags over `cfg`'s camera settings (each only where given).
fn camera_of(a: &Args, cfg: &mut SimConfig) -> Result<()> {
    let cam = &mut cfg.camera;
    if a.no_images {
        cam.enabled = false;
    }
    if let Some(p) = &a.camera {
        let rig =
            mmuav_sim::render::Rig::load(p).with_context(|| format!("--camera {}", p.display()))?;
        cam.rig = Some(rig);
    }
    cam.hz = a.image_hz.unwrap_or(cam.hz);
    cam.noise_sigma = a.image_noise.unwrap_or(cam.noise_sigma);
    cam.exposure_ms = a.exposure_ms.unwrap_or(cam.exposure_ms);
    cam.birds = a.image_birds.unwrap_or(cam.birds);
    cam.sequences_per_site = a.sequences_per_site.unwrap_or(cam.sequences_per_site);
    if a.same_size {
        cfg.same_size = true;
    }
    Ok(())
}

pub fn run(a: Args) -> Result<()> {
    let cfg = config_of(&a)?;
    simulate(&cfg, &a.out)?;
    Ok(())
}

/// What a simulated dataset's folder holds at its top level.
pub const DATASET: super::output::Folder = super::output::Folder {
    what: "dataset folder",
    owns: &[
        "train",
        "val",
        "test",
        "val_timestamps.csv",
        "val_truth.csv",
        "test_timestamps.csv",
        "test_truth.csv",
        mmuav_sim::writer::CONFIG_FILE,
    ],
};

/// Simulates with a progress bar and prints what was written. The dataset folder `out` is
/// replaced whole (`super::output::whole_folder`).
pub fn simulate(cfg: &SimConfig, out: &std::path::Path) -> Result<mmuav_sim::DatasetSummary> {
    super::output::prepare(out, &DATASET)?;
    eprintln!("{}", describe_world(cfg));
    let total = (cfg.train + cfg.val + cfg.test) as u64;
    let bar = ProgressBar::new(total).with_style(
        ProgressStyle::with_template("simulate {bar:30} {pos}/{len} sequences {elapsed} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let summary = super::output::whole_folder(out, |tmp| {
        mmuav_sim::write_dataset(cfg, tmp, &|name: &str| {
            bar.set_message(name.to_string());
            bar.inc(1);
        })
        .with_context(|| format!("simulating into {}", out.display()))
    })?;
    bar.finish_and_clear();
    eprintln!(
        "simulated {} sequences ({} train, {} val, {} test, {} s each, seed {}) into {}: {} files",
        summary.sequences.len(),
        cfg.train,
        cfg.val,
        cfg.test,
        cfg.seconds,
        cfg.seed,
        out.display(),
        summary.files
    );
    let frames: usize = summary.sequences.iter().map(|s| s.image_frames).sum();
    if cfg.camera.enabled {
        eprintln!(
            "{frames} camera frames (Image/, {} Hz); the calibration they were rendered with is each split's camera-truth.json (the simulator's truth: train and run must not read it)",
            cfg.camera.hz
        );
    }
    let fr: Vec<f64> = summary
        .sequences
        .iter()
        .map(|s| s.observed_fraction)
        .collect();
    if !fr.is_empty() {
        let min = fr.iter().copied().fold(f64::INFINITY, f64::min);
        let mean = fr.iter().sum::<f64>() / fr.len() as f64;
        let fallbacks = summary
            .sequences
            .iter()
            .filter(|s| s.observability_fallback)
            .count();
        eprintln!("UAV in some sensor's view at {:.0} % of the truth times on average (lowest sequence {:.0} %, {fallbacks} below the minimum)", 100.0 * mean, 100.0 * min);
    }
    Ok(summary)
}

/// One paragraph on the world `cfg` draws from: its name, the knobs that differ from the
/// default world, and its ranges.
pub fn describe_world(cfg: &SimConfig) -> String {
    use mmuav_sim::worlds::KNOBS;
    let base = SimConfig::default();
    let changed: Vec<String> = KNOBS
        .iter()
        .filter(|k| k.get(cfg) != k.get(&base))
        .map(|k| format!("{} {}", k.name, k.get(cfg)))
        .collect();
    let mut s = format!("world {:?}", cfg.world.name);
    if changed.is_empty() {
        s.push_str(": the default world");
    } else {
        s.push_str(&format!(": {}", changed.join(", ")));
    }
    if let Some(r) = &cfg.world.ranges {
        let ranges: Vec<String> =
            r.0.iter()
                .map(|(n, [lo, hi])| format!("{n} {lo}..{hi}"))
                .collect();
        s.push_str(&format!(
            "; each sequence draws {} from {}",
            if ranges.len() == 1 {
                "its value"
            } else {
                "its values"
            },
            ranges.join(", ")
        ));
    }
    s
}
