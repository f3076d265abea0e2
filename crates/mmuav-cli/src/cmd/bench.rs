//! `mmuav bench`: the whole pipeline on one sequence (default: the real sample), on one core,
//! excluding training: per-stage times (median of the repeats), the type stage's where the
//! models have a camera part, the real-time factor, and the process's peak memory.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use mmuav_io::Sequence;
use mmuav_pipeline::run::{run_loaded, Timings};
use mmuav_pipeline::sensors::SensorData;
use mmuav_pipeline::PipelineConfig;

use super::run::{check_models, load_models, with_seed_weights, MethodArg};

#[derive(clap::Args)]
pub struct Args {
    /// A sequence folder; default: ../shared/data/mmaud-val-seq1 (the real sample).
    #[arg(long)]
    pub data: Option<PathBuf>,
    #[arg(long)]
    pub models: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "full")]
    pub method: MethodArg,
    /// The seed method's LSTM weights (`.pth` or `.safetensors`), as `mmuav run --weights`.
    #[arg(long, value_name = "FILE")]
    pub weights: Option<PathBuf>,
    #[arg(long, default_value_t = 15)]
    pub repeat: usize,
    /// Instead of the pipeline: write, read and score a prediction and a truth CSV of N rows
    /// each (1,000 sequences), in a temporary folder (the 10⁶-row paths: `--csv-rows 1000000`).
    #[arg(long, value_name = "N")]
    pub csv_rows: Option<usize>,
}

/// The target for `--csv-rows 1000000` (read both files and score, one thread): the figure
/// `bench` prints beside the measured one.
const CSV_TARGET: &str = "read both + score <= 2.5 s, peak memory <= 240 MB";

/// `n` rows over 1,000 sequences, 10 Hz, positions and classes from a fixed generator;
/// `noisy` moves the positions a little and changes some classes (a prediction).
fn csv_rows(n: usize, noisy: bool) -> Vec<mmuav_io::csv::ResultRow> {
    let per = n.div_ceil(1000).max(1);
    // SplitMix64 of (row, draw): the same numbers for a row in both files.
    let unit = |i: usize, j: u64| {
        let mut z = (i as u64)
            .wrapping_mul(8)
            .wrapping_add(j)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|i| {
            let (s, k) = (i / per, i % per);
            let mut j = 0;
            let mut unit = || {
                j += 1;
                unit(i, j)
            };
            let mut p =
                mmuav_core::Point::new(unit() * 100.0 - 50.0, unit() * 100.0 - 50.0, unit() * 40.0);
            let mut class = (i % 4) as i64;
            if noisy {
                p.x += unit() - 0.5;
                p.y += unit() - 0.5;
                if unit() < 0.3 {
                    class = (class + 1) % 4;
                }
            }
            mmuav_io::csv::ResultRow {
                sequence: format!("seq{:04}", s + 1),
                t: mmuav_core::Timestamp::from_micros(
                    1_706_255_621_000_000 + (s as i64) * 1_000_000_000 + (k as i64) * 100_000,
                ),
                position: Some(p),
                class: mmuav_core::UavType::from_index(class).ok(),
            }
        })
        .collect()
}

fn csv_bench(n: usize) -> Result<()> {
    use mmuav_io::csv::{read_results, read_truth, write_results};
    let dir = std::env::temp_dir().join(format!("mmuav-bench-csv-{}", std::process::id()));
    let (pred_path, truth_path) = (dir.join("pred.csv"), dir.join("truth.csv"));
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;
    let result = (|| -> Result<()> {
        let t = Instant::now();
        write_results(&truth_path, &csv_rows(n, false))?;
        write_results(&pred_path, &csv_rows(n, true))?;
        let write_ms = ms(t);
        let before = peak_rss_mb();
        let t = Instant::now();
        let pred = read_results(&pred_path)?;
        let read_pred_ms = ms(t);
        let t = Instant::now();
        let truth = read_truth(&truth_path)?.rows;
        let read_truth_ms = ms(t);
        let t = Instant::now();
        let report = mmuav_eval::evaluate(&pred, &truth, mmuav_eval::EvalConfig::default())?;
        let eval_ms = ms(t);
        let bytes = std::fs::metadata(&pred_path)?.len();
        println!(
            "csv          {n} rows a file ({:.1} MB), 1,000 sequences, 1 thread; MSE {:.3}",
            bytes as f64 / 1e6,
            report.mse
        );
        println!("write both   {write_ms:8.1} ms  (generate + format + atomic write)");
        println!("read pred    {read_pred_ms:8.1} ms");
        println!("read truth   {read_truth_ms:8.1} ms");
        println!("score        {eval_ms:8.1} ms");
        println!(
            "read + score {:8.1} ms",
            read_pred_ms + read_truth_ms + eval_ms
        );
        if let (Some(b), Some(mb)) = (before, peak_rss_mb()) {
            println!("peak memory  {mb:8.1} MB  (whole process, VmHWM; {b:.1} MB before reading)");
        }
        println!("target       {CSV_TARGET} (for 1000000 rows)");
        Ok(())
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}

fn peak_rss_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// The public code's time for the real sample on one core of this machine, seconds (the
/// project brief's measurement, lowest and highest).
const PUBLIC_CODE_S: (f64, f64) = (19.0, 25.0);

fn median(mut v: Vec<u64>) -> f64 {
    v.sort_unstable();
    v.get(v.len() / 2).map_or(0.0, |x| *x as f64 / 1e3)
}

pub fn run(a: Args) -> Result<()> {
    if let Some(n) = a.csv_rows {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
        return pool.install(|| csv_bench(n));
    }
    let path = a
        .data
        .clone()
        .unwrap_or_else(|| PathBuf::from("../shared/data/mmaud-val-seq1"));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let models = with_seed_weights(load_models(a.models.as_deref())?, a.weights.as_deref())?;
    let cfg = PipelineConfig::method(a.method.into());
    check_models(&cfg, &models)?;
    let seq = Sequence::open(&path).with_context(|| format!("opening {}", path.display()))?;
    let queries: Vec<_> = mmuav_pipeline::query::query_times(&seq, None).0;
    if queries.is_empty() {
        bail!(
            "{}: no query times (no ground_truth/ or lidar_360/ stems)",
            path.display()
        );
    }
    let mut all: Vec<Timings> = Vec::new();
    let mut type_us = Vec::new();
    let mut keyframes = (0usize, 0usize);
    let mut totals = Vec::new();
    let mut span_s = 0.0;
    pool.install(|| -> Result<()> {
        for _ in 0..a.repeat.max(1) {
            let clock = Instant::now();
            let seq = Sequence::open(&path)?;
            let data = SensorData::load(&seq)?;
            let load_us = u64::try_from(clock.elapsed().as_micros()).unwrap_or(u64::MAX);
            let mut r = run_loaded(&seq.name, &data, &queries, &cfg, &models)?;
            r.timings.load_us = load_us;
            if models.vision.is_some() {
                let t = Instant::now();
                mmuav_pipeline::vision::apply(std::slice::from_ref(&seq), vec![&mut r], &models)?;
                type_us.push(u64::try_from(t.elapsed().as_micros()).unwrap_or(u64::MAX));
                if let Some(o) = &r.type_stage {
                    keyframes = (o.evidence.keyframes.len(), o.evidence.frames);
                }
            }
            totals.push(u64::try_from(clock.elapsed().as_micros()).unwrap_or(u64::MAX));
            all.push(r.timings);
            if let Some((a, b)) = data.span() {
                span_s = b.secs_since(a);
            }
        }
        Ok(())
    })?;
    let m = |f: fn(&Timings) -> u64| median(all.iter().map(f).collect());
    let total = median(totals);
    println!(
        "sequence     {} ({:.1} s of data, {} queries), method {:?} {:?}, {} runs, 1 thread",
        path.display(),
        span_s,
        queries.len(),
        a.method,
        cfg.stages,
        all.len()
    );
    let seed = cfg.stages.seed;
    println!("load         {:8.2} ms", m(|t| t.load_us));
    println!(
        "detect       {:8.2} ms{}",
        m(|t| t.detect_us),
        if seed {
            "  (Avia thinning, Mid-360 windows and LSTM, fusion DBSCAN)"
        } else {
            ""
        }
    );
    if !seed {
        println!(
            "score        {:8.2} ms  (classifier, centre, bias)",
            m(|t| t.score_us)
        );
    }
    println!(
        "track        {:8.2} ms{}",
        m(|t| t.track_us),
        if seed {
            "  (per-frame DBSCAN centroids, Stone Soup loop)"
        } else {
            ""
        }
    );
    println!(
        "finish       {:8.2} ms  {}",
        m(|t| t.finish_us),
        if seed {
            "(linear interpolation at the queries)"
        } else {
            "(completion, smoothing, queries, type)"
        }
    );
    if type_us.is_empty() {
        println!("type stage       -     (no camera models: the lidar cue, inside finish)");
    } else {
        println!(
            "type stage   {:8.2} ms  (keyframes, decoding, crops, classifier, vote; {} keyframes of {} frames)",
            median(type_us),
            keyframes.0,
            keyframes.1
        );
    }
    println!("total        {total:8.2} ms  (median)");
    if total > 0.0 {
        println!("real time    {:8.0}x", span_s * 1e3 / total);
        // The public code's own run of the real sample on one core of this machine (the
        // project brief): 19-25 s.
        println!(
            "vs public    {:8.0}x to {:.0}x  (the public code's Python: 19-25 s for the real sample on one core)",
            PUBLIC_CODE_S.0 * 1e3 / total,
            PUBLIC_CODE_S.1 * 1e3 / total
        );
    }
    if let Some(mb) = peak_rss_mb() {
        println!("peak memory  {mb:8.1} MB  (whole process, VmHWM)");
    }
    Ok(())
}
