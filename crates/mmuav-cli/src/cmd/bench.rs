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

use super::run::{load_models, MethodArg};

#[derive(clap::Args)]
pub struct Args {
    /// A sequence folder; default: ../shared/data/mmaud-val-seq1 (the real sample).
    #[arg(long)]
    pub data: Option<PathBuf>,
    #[arg(long)]
    pub models: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "full")]
    pub method: MethodArg,
    #[arg(long, default_value_t = 15)]
    pub repeat: usize,
}

fn peak_rss_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn median(mut v: Vec<u64>) -> f64 {
    v.sort_unstable();
    v.get(v.len() / 2).map_or(0.0, |x| *x as f64 / 1e3)
}

pub fn run(a: Args) -> Result<()> {
    let path = a
        .data
        .clone()
        .unwrap_or_else(|| PathBuf::from("../shared/data/mmaud-val-seq1"));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let models = load_models(a.models.as_deref())?;
    let cfg = PipelineConfig::method(a.method.into());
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
        "sequence     {} ({:.1} s of data, {} queries), method {:?}, {} runs, 1 thread",
        path.display(),
        span_s,
        queries.len(),
        cfg.stages,
        all.len()
    );
    println!("load         {:8.2} ms", m(|t| t.load_us));
    println!("detect       {:8.2} ms", m(|t| t.detect_us));
    println!(
        "score        {:8.2} ms  (classifier, centre, bias)",
        m(|t| t.score_us)
    );
    println!("track        {:8.2} ms", m(|t| t.track_us));
    println!(
        "finish       {:8.2} ms  (completion, smoothing, queries, type)",
        m(|t| t.finish_us)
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
    }
    if let Some(mb) = peak_rss_mb() {
        println!("peak memory  {mb:8.1} MB  (whole process, VmHWM)");
    }
    Ok(())
}
