//! `mmuav worlds`: the cross-world benchmark. Trains on one world (by default `random`: every
//! training sequence draws its own world from the training ranges) and tests on others, each
//! simulated from a seed of its own, so the figures say how the pipeline does in places it was
//! not trained or tuned in. Per test world and ablation step: the pose MSE, the oracle MSE
//! (the same step given the true association, `mmuav_pipeline::oracle`), the share of
//! near-truth detections the answer used and the share of the flight a track covered; and
//! which of the world's parameters lie outside the training ranges.

use std::path::PathBuf;

use anyhow::{Context, Result};
use mmuav_pipeline::ablation::{ladder, Ablation, AblationConfig, Row};
use mmuav_pipeline::train::TrainOptions;
use mmuav_sim::worlds::{self, WorldRanges};
use mmuav_sim::SimConfig;
use serde::Serialize;

use super::run::load_models;

#[derive(clap::Args)]
pub struct Args {
    /// Working folder (created): train/, models/, one folder per test world.
    #[arg(long)]
    pub out: PathBuf,
    /// The world the models are trained on (a preset or `random`).
    #[arg(long, default_value = "random")]
    pub train_world: String,
    /// Training sequences (ignored with --models).
    #[arg(long, default_value_t = 48)]
    pub train: usize,
    /// Test sequences per world.
    #[arg(long, default_value_t = 10)]
    pub test: usize,
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Seed of the training split; test world k uses seed + 1 + k.
    #[arg(long, default_value_t = 9001)]
    pub seed: u64,
    /// Test worlds, comma-separated presets (or `random`).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "default,dense-radar,urban,degraded,agile,unseen"
    )]
    pub worlds: Vec<String>,
    /// Use these models instead of training (the built-in ones with `--models builtin`).
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Run every step of the ablation ladder, not only the full method.
    #[arg(long)]
    pub all_steps: bool,
    /// Training epochs of each network.
    #[arg(long, default_value_t = 25)]
    pub epochs: usize,
    /// Also write the rows as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// One test world's figures for one ablation step.
#[derive(Debug, Clone, Serialize)]
pub struct WorldRow {
    pub world: String,
    pub seed: u64,
    /// The world's parameters outside the training ranges: name, value, range.
    pub outside: Vec<(String, f64, [f64; 2])>,
    pub row: Row,
}

pub fn run(a: Args) -> Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let base = SimConfig {
        val: 0,
        seconds: a.seconds,
        camera: mmuav_sim::config::CameraSimConfig {
            enabled: false,
            ..Default::default()
        },
        ..SimConfig::default()
    };
    let train_cfg = worlds::named(&base, &a.train_world).map_err(anyhow::Error::msg)?;
    let ranges = train_cfg
        .world
        .ranges
        .clone()
        .unwrap_or_else(|| point_ranges(&train_cfg));
    let models = models_for(&a, &train_cfg)?;
    let steps: Vec<_> = if a.all_steps {
        ladder()
    } else {
        ladder().into_iter().last().into_iter().collect()
    };
    let mut rows = Vec::new();
    for (k, name) in a.worlds.iter().enumerate() {
        let seed = a.seed + 1 + k as u64;
        let cfg = SimConfig {
            train: 0,
            test: a.test,
            seed,
            ..worlds::named(&base, name).map_err(anyhow::Error::msg)?
        };
        let dir = a.out.join(format!("world-{name}"));
        eprintln!("[test] world {name:?}, {} sequences, seed {seed}", a.test);
        super::simulate::simulate(&cfg, &dir)?;
        let outside: Vec<(String, f64, [f64; 2])> = ranges
            .outside(&cfg)
            .into_iter()
            .map(|(n, v, r)| (n.to_string(), v, r))
            .collect();
        let ab = Ablation::open(&dir, "test", AblationConfig::default())?;
        let progress = super::ablation::progress();
        for step in &steps {
            let row = ab.run_step(step, &models, &progress)?;
            rows.push(WorldRow {
                world: name.clone(),
                seed,
                outside: outside.clone(),
                row,
            });
        }
    }
    print!("{}", table(&rows));
    if let Some(p) = &a.json {
        mmuav_io::atomic::write_bytes(p, serde_json::to_string_pretty(&rows)?.as_bytes())?;
    }
    Ok(())
}

/// The models to test: `--models` (or the built-in ones), else trained on `train_cfg`'s world.
fn models_for(a: &Args, train_cfg: &SimConfig) -> Result<mmuav_pipeline::PipelineModels> {
    Ok(match &a.models {
        Some(dir) if dir.as_os_str() == "builtin" => load_models(None)?,
        Some(dir) => load_models(Some(dir))?,
        None => {
            let cfg = SimConfig {
                train: a.train,
                test: 0,
                seed: a.seed,
                ..train_cfg.clone()
            };
            let dir = a.out.join("train");
            eprintln!(
                "[train] world {:?}, {} sequences, seed {}",
                a.train_world, a.train, a.seed
            );
            super::simulate::simulate(&cfg, &dir)?;
            let opts = TrainOptions {
                seed: 7,
                classifier_epochs: a.epochs,
                centre_epochs: a.epochs,
                original: a.all_steps,
                ..TrainOptions::default()
            };
            let models_dir = a.out.join("models");
            super::train::train_into(&dir.join("train"), &models_dir, &opts)?;
            load_models(Some(&models_dir))?
        }
    })
}

/// Ranges of one point: a fixed training world's own values.
fn point_ranges(cfg: &SimConfig) -> WorldRanges {
    WorldRanges(
        worlds::values_of(cfg)
            .into_iter()
            .map(|(n, v)| (n, [v, v]))
            .collect(),
    )
}

fn pct(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{:.0} %", 100.0 * v))
}

/// The benchmark's table: one line per world and step.
pub fn table(rows: &[WorldRow]) -> String {
    let mut s = format!(
        "{:<12} {:>8} {:<48} {:>10} {:>10} {:>8} {:>8} {:>9}\n",
        "world", "outside", "step", "MSE m²", "oracle m²", "used", "covered", "ms/seq"
    );
    for r in rows {
        s.push_str(&format!(
            "{:<12} {:>8} {:<48} {:>10.3} {:>10} {:>8} {:>8} {:>9.1}\n",
            r.world,
            r.outside.len(),
            r.row.name,
            r.row.mse,
            super::ablation::fixed(r.row.oracle_mse),
            pct(r.row.near_truth_used),
            pct(r.row.covered),
            r.row.ms_per_seq,
        ));
    }
    s
}
