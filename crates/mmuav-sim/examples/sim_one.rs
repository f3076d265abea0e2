//! Writes a small simulated dataset for inspection: `sim_one OUT [PROFILE] [SEED] [SECONDS]`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_sim::{write_dataset, FlightProfile, SimConfig};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let out = PathBuf::from(args.get(1).map_or("sim_out", String::as_str));
    let profile: FlightProfile = match args.get(2) {
        Some(p) => serde_json::from_str(&format!("\"{p}\""))?,
        None => FlightProfile::Easy,
    };
    let cfg = SimConfig {
        train: 1,
        val: 0,
        test: 0,
        seed: args.get(3).map_or(Ok(1), |s| s.parse())?,
        seconds: args.get(4).map_or(Ok(8.7), |s| s.parse())?,
        flight: profile,
        ..SimConfig::default()
    };
    let t = std::time::Instant::now();
    let q = mmuav_sim::simulate_sequence(&cfg, mmuav_sim::Split::Train, 0);
    eprintln!(
        "simulate: {:.2?} ({} mid frames)",
        t.elapsed(),
        q.lidar_360.len()
    );
    let t = std::time::Instant::now();
    let s = write_dataset(&cfg, &out, &|name| eprintln!("done {name}"))?;
    eprintln!("{} files in {:.2?}", s.files, t.elapsed());
    Ok(())
}
