//! Writes and times the "identical dense frames" hostile input: `COPIES` consecutive Mid-360
//! frames that are one and the same frame of 20,064 uniform random points (x, y in ±`HALF` m,
//! z in 0..`HEIGHT` m; defaults 50 and 50), the way static scenery repeats frame after frame.
//!
//! `HALF=50 HEIGHT=50 cargo run --release -p mmuav-detect --example hostile -- COPIES [OUT_DIR]`
//!
//! With `OUT_DIR`, writes it as a sequence folder (`lidar_360/`, empty `livox_avia/` and
//! `radar_enhance_pcl/`) for `mmuav run` / `mmuav bench`; always runs the detection stage on it
//! in memory and prints its counts and time.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tool code: a panic is the report

#[path = "../tests/common/mod.rs"]
mod common;

use std::path::Path;
use std::time::Instant;

use mmuav_detect::{detect_candidates, DetectConfig};

fn env_or(name: &str, default: f64) -> f64 {
    std::env::var(name).map_or(default, |v| v.parse().unwrap())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let copies: usize = args.get(1).map_or(8, |a| a.parse().unwrap());
    let frames =
        common::repeated_uniform_frames(copies, env_or("HALF", 50.0), env_or("HEIGHT", 50.0));
    if let Some(dir) = args.get(2) {
        let dir = Path::new(dir);
        for sub in ["lidar_360", "livox_avia", "radar_enhance_pcl"] {
            std::fs::create_dir_all(dir.join(sub)).unwrap();
        }
        for f in &frames {
            let p = dir.join("lidar_360").join(format!("{}.npy", f.t));
            mmuav_io::npy::write_points(&p, &f.value, 0).unwrap();
        }
    }
    let clock = Instant::now();
    let d = detect_candidates(&frames, &[], &[], &DetectConfig::default()).unwrap();
    let seq_points: usize = d
        .candidates
        .iter()
        .map(|c| c.seq.all_points().count())
        .sum();
    println!(
        "copies {copies}: detect {:.3} s, {} candidates ({seq_points} points in their sequences), {:?}",
        clock.elapsed().as_secs_f64(),
        d.candidates.len(),
        d.stats.mid360
    );
}
