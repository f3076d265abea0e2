//! Prints the tracks the `full` method's tracker builds from a `mmuav run --trace` file's
//! detections (kept as the method keeps them), the best one and the stitched chain.
//! `cargo run --release -p mmuav-pipeline --example tracks -- TRACE.json [SEQUENCE]`
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_core::Detection;
use mmuav_pipeline::run::track_stage;
use mmuav_pipeline::{Method, PipelineConfig};
use mmuav_track::best_track;

#[derive(serde::Deserialize)]
struct Seq {
    name: String,
    detections: Vec<Detection>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).ok_or("usage: tracks TRACE.json [SEQUENCE]")?;
    let seqs: Vec<Seq> = serde_json::from_str(&std::fs::read_to_string(path)?)?;
    let full = PipelineConfig::method(Method::Full);
    let cfg = full.tracker_config();
    for s in seqs
        .iter()
        .filter(|s| args.get(2).is_none_or(|n| *n == s.name))
    {
        let kept: Vec<Detection> = s
            .detections
            .iter()
            .filter(|d| d.score >= f64::from(full.keep_threshold(d.sensor)))
            .cloned()
            .collect();
        let (tracks, stitched) = track_stage(&kept, &full)?;
        let best = best_track(&tracks, &cfg.selection).map(|t| t.id());
        let chain = stitched.map(|s| s.track_ids);
        println!(
            "{}: {} kept detections, {} tracks, best {:?}, stitched {:?}",
            s.name,
            kept.len(),
            tracks.len(),
            best,
            chain
        );
        for t in tracks.iter().filter(|t| t.is_confirmed()) {
            let pts = t.points();
            let (Some(a), Some(b)) = (pts.first(), pts.last()) else {
                continue;
            };
            println!(
                "  {:?} hits {:3} misses {:3} confirmed {} score {:8.1} extent {:5.2} sensors {:?} {:.2}s..{:.2}s  {:?} -> {:?}",
                t.id(), t.hits(), t.misses(), t.is_confirmed(), t.score(), t.extent(), t.sensors(),
                a.t.secs_since(kept[0].t), b.t.secs_since(kept[0].t),
                a.position.coords.as_slice().iter().map(|v| (v * 10.0).round() / 10.0).collect::<Vec<_>>(),
                b.position.coords.as_slice().iter().map(|v| (v * 10.0).round() / 10.0).collect::<Vec<_>>()
            );
        }
    }
    Ok(())
}
