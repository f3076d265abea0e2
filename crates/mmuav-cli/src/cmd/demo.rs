//! `mmuav demo`: the main job on built-in data. Simulates a small dataset (with camera images
//! at `--image-hz`), trains every learned part (the type stage too), runs the seed (the public
//! code), report and full methods on the test split, scores them (pose and type), prints the table and the
//! ablation, and writes the HTML report.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use mmuav_eval::{evaluate, EvalConfig};
use mmuav_io::csv::read_results;
use mmuav_pipeline::ablation::{Ablation, AblationConfig};
use mmuav_pipeline::run::submission_rows;
use mmuav_pipeline::train::TrainOptions;
use mmuav_pipeline::{Method, PipelineConfig, PipelineModels};
use mmuav_report::AblationRow;
use mmuav_sim::SimConfig;

use super::run::{queries, run_split, write_outputs};

#[derive(clap::Args)]
pub struct Args {
    /// Working folder (created): data/, models/, results, report/.
    #[arg(long, default_value = "mmuav-demo")]
    pub dir: PathBuf,
    #[arg(long, default_value_t = 24)]
    pub train: usize,
    #[arg(long, default_value_t = 8)]
    pub test: usize,
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    #[arg(long, default_value_t = 2026)]
    pub seed: u64,
    /// Training epochs of each network.
    #[arg(long, default_value_t = 20)]
    pub epochs: usize,
    /// Camera frames per second for the type stage (0: no images; then the type comes from
    /// the lidar cue alone). A few frames a second keep the demo's data under ~1 GB.
    #[arg(long, default_value_t = 2.0)]
    pub image_hz: f64,
}

pub fn run(a: Args) -> Result<()> {
    let start = Instant::now();
    let data = a.dir.join("data");
    let models_dir = a.dir.join("models");
    eprintln!(
        "[1/5] simulating {} train + {} test sequences of {} s into {}",
        a.train,
        a.test,
        a.seconds,
        data.display()
    );
    let sim = SimConfig {
        train: a.train,
        val: 0,
        test: a.test,
        seconds: a.seconds,
        seed: a.seed,
        camera: mmuav_sim::config::CameraSimConfig {
            enabled: a.image_hz > 0.0,
            hz: if a.image_hz > 0.0 { a.image_hz } else { 10.0 },
            ..Default::default()
        },
        ..SimConfig::default()
    };
    super::simulate::simulate(&sim, &data)?;

    eprintln!("[2/5] training into {}", models_dir.display());
    let opts = TrainOptions {
        classifier_epochs: a.epochs,
        centre_epochs: a.epochs,
        ..TrainOptions::default()
    };
    super::train::train_into(&data.join("train"), &models_dir, &opts)?;
    let models = PipelineModels::load(&models_dir)?;

    eprintln!("[3/5] running the three methods on the test split");
    let test = data.join("test");
    let q = queries(Some(&data.join("test_timestamps.csv")))?;
    let truth = read_results(&data.join("test_truth.csv"))?;
    let mut table = String::new();
    for (m, file) in [
        (Method::Seed, "results_seed.csv"),
        (Method::Report, "results_report.csv"),
        (Method::Full, "results.csv"),
    ] {
        let cfg = PipelineConfig::method(m);
        let clock = Instant::now();
        let res = run_split(&test, q.as_ref(), &cfg, &models)?;
        let secs = clock.elapsed().as_secs_f64();
        let trace = (m == Method::Full).then(|| a.dir.join("trace.json"));
        write_outputs(&res, &a.dir.join(file), trace.as_deref())?;
        let rep = evaluate(&submission_rows(&res), &truth, EvalConfig::default())?;
        table += &format!("{:<10} pose MSE {:>9.3} m²  RMSE {:>7.3} m  type accuracy {:.3}  ({:.0} ms per sequence)\n", format!("{m:?}"), rep.mse, rep.rmse, rep.accuracy, 1e3 * secs / res.len().max(1) as f64);
        if m == Method::Full {
            table += &rep.to_table();
        }
    }

    eprintln!("[4/5] ablation");
    let rows = Ablation::open(&data, "test", AblationConfig::default())?
        .run(&models, &super::ablation::progress())?;
    let ablation_text = super::ablation::table(&rows);

    eprintln!("[5/5] report");
    let ablation: Vec<AblationRow> = rows.into_iter().map(super::ablation::report_row).collect();
    let notes = vec![format!(
        "simulated with seed {}: {} train, {} test sequences of {} s; method: full",
        a.seed, a.train, a.test, a.seconds
    )];
    let index = super::report::report(
        &test,
        &a.dir.join("results.csv"),
        Some(&data.join("test_truth.csv")),
        Some(&a.dir.join("trace.json")),
        ablation,
        notes,
        &a.dir.join("report"),
    )?;

    println!("\n{table}\nablation on the test split:\n{ablation_text}");
    println!("report: {}", index.display());
    println!("demo done in {:.0} s", start.elapsed().as_secs_f64());
    Ok(())
}
