//! Runs the detection stage on the real sample sequence and prints counts and timings.
//!
//! `cargo run --release -p mmuav-detect --example real_sample [SEQ_DIR]`
//!
//! Carries its own minimal reader for the sample's float64 `(N,3)` npy files so that it does not
//! depend on the io crate.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::path::{Path, PathBuf};
use std::time::Instant;

use mmuav_core::{Point, Stamped, Timestamp};
use mmuav_detect::{
    detect_candidates, BackgroundConfig, BackgroundModel, DetectConfig, WindowConfig,
};

fn read_npy(path: &Path) -> Result<Vec<Point>, String> {
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not npy".into());
    }
    let (hlen, start) = if bytes[6] == 1 {
        (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10)
    } else {
        (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        )
    };
    let header = String::from_utf8_lossy(&bytes[start..start + hlen]);
    if !header.contains("'<f8'") || header.contains("'fortran_order': True") {
        return Err(format!("unsupported header {header}"));
    }
    let data = &bytes[start + hlen..];
    let vals: Vec<f64> = data
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
        .collect();
    Ok(vals
        .chunks_exact(3)
        .map(|c| Point::new(c[0], c[1], c[2]))
        .filter(|p| !(p.x == 0.0 && p.y == 0.0 && p.z == 0.0))
        .collect())
}

fn read_dir(dir: &Path) -> Vec<Stamped<Vec<Point>>> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in rd.flatten() {
        let p = e.path();
        let Some(stem) = p.file_stem().and_then(|s| s.to_str()) else {
            continue;
        };
        let Ok(t) = Timestamp::parse(stem) else {
            continue;
        };
        if let Ok(pts) = read_npy(&p) {
            out.push(Stamped::new(t, pts));
        }
    }
    out.sort_by_key(|s| s.t);
    out
}

type Frames = Vec<Stamped<Vec<Point>>>;

fn main() {
    let dir: PathBuf = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/mmaud-val-seq1")
        });
    let mid = read_dir(&dir.join("lidar_360"));
    let avia = read_dir(&dir.join("livox_avia"));
    let radar = read_dir(&dir.join("radar_enhance_pcl"));
    println!(
        "frames: mid360 {}, avia {}, radar {}",
        mid.len(),
        avia.len(),
        radar.len()
    );

    // `ONLY=improved|original|load N`: run just that N times, print nothing (for perf stat).
    if let Ok(which) = std::env::var("ONLY") {
        let n: usize = std::env::args()
            .nth(2)
            .and_then(|a| a.parse().ok())
            .unwrap_or(20);
        repeat_only(&which, n, (&mid, &avia, &radar));
        return;
    }
    let bgc = WindowConfig::mid360().background.unwrap_or_default();
    report_background(&mid, &bgc);
    if std::env::var("BG_ONLY").is_ok() {
        repeat_background(&mid, &bgc);
        return;
    }
    for (name, dc) in [
        ("improved", DetectConfig::default()),
        ("original", DetectConfig::original()),
    ] {
        time_detection(name, &dc, (&mid, &avia, &radar));
    }
}

/// `ONLY=which`: the detection stage in that mode `n` times (none for `load`), silently.
fn repeat_only(which: &str, n: usize, (mid, avia, radar): (&Frames, &Frames, &Frames)) {
    let dc = if which == "original" {
        DetectConfig::original()
    } else {
        DetectConfig::default()
    };
    if which != "load" {
        for _ in 0..n {
            std::hint::black_box(detect_candidates(mid, avia, radar, &dc).ok());
        }
    }
}

/// The Mid-360 background model alone: its build time and stats, and what it keeps.
fn report_background(mid: &Frames, bgc: &BackgroundConfig) {
    let clock = Instant::now();
    let model = BackgroundModel::build(mid.iter().map(|f| f.value.as_slice()), bgc, None);
    let build_us = clock.elapsed().as_micros();
    let Ok(model) = &model else {
        return;
    };
    println!("mid360 background build {build_us} us: {:?}", model.stats());
    if let Some(g) = model.ground() {
        println!(
            "ground: global z {:.2}, cells {}",
            g.global_z(),
            g.n_cells()
        );
    }
    let clock = Instant::now();
    let (mut total, mut kept) = (0usize, 0usize);
    let (mut near, mut near_kept) = (0usize, 0usize);
    for f in mid {
        for p in &f.value {
            total += 1;
            let fg = !model.is_background(p);
            kept += usize::from(fg);
            // the UAV's region in this sample: within 3 m horizontally, 0.5..3 m high
            if p.x.hypot(p.y) < 3.0 && p.z > 0.5 && p.z < 3.0 {
                near += 1;
                near_kept += usize::from(fg);
            }
        }
    }
    let hist = kept_by_range(mid, model);
    if let Ok(path) = std::env::var("DUMP_KEPT") {
        dump_kept(mid, model, &path);
    }
    println!("by range (10 m bins) [total, kept]: {hist:?}");
    println!(
        "classify {} us: kept {kept}/{total} ({:.2}%), UAV-region kept {near_kept}/{near}",
        clock.elapsed().as_micros(),
        100.0 * kept as f64 / total.max(1) as f64
    );
}

/// [total, kept] points per 10 m range bin (the last one open-ended).
fn kept_by_range(mid: &Frames, model: &BackgroundModel) -> [[usize; 2]; 8] {
    let mut hist = [[0usize; 2]; 8];
    for f in mid {
        for p in &f.value {
            let r = p.coords.norm();
            let b = ((r / 10.0) as usize).min(7);
            hist[b][0] += 1;
            hist[b][1] += usize::from(!model.is_background(p));
        }
    }
    hist
}

/// Writes the kept points to `path`, one `frame x y z ground_z` line each.
fn dump_kept(mid: &Frames, model: &BackgroundModel, path: &str) {
    let mut txt = String::new();
    for (i, f) in mid.iter().enumerate() {
        for p in &f.value {
            if !model.is_background(p) {
                let gz = model.ground().map_or(f64::NAN, |g| g.height_at(p.x, p.y));
                txt.push_str(&format!("{i} {} {} {} {gz}\n", p.x, p.y, p.z));
            }
        }
    }
    let _ = std::fs::write(path, txt);
}

/// `BG_ONLY`: builds the background model and classifies every point, 20 times, silently.
fn repeat_background(mid: &Frames, bgc: &BackgroundConfig) {
    for _ in 0..20 {
        if let Ok(m) = BackgroundModel::build(mid.iter().map(|f| f.value.as_slice()), bgc, None) {
            let n: usize = mid
                .iter()
                .map(|f| f.value.iter().filter(|p| m.is_background(p)).count())
                .sum();
            std::hint::black_box(n);
        }
    }
}

/// The best of 25 runs of the detection stage with `dc`, and what the last one found.
fn time_detection(name: &str, dc: &DetectConfig, (mid, avia, radar): (&Frames, &Frames, &Frames)) {
    let mut best = u128::MAX;
    let mut last = None;
    for _ in 0..25 {
        let clock = Instant::now();
        let d = detect_candidates(mid, avia, radar, dc);
        best = best.min(clock.elapsed().as_micros());
        last = d.ok();
    }
    let Some(d) = last else {
        println!("{name}: error");
        return;
    };
    println!("{name}: best of 25 {best} us; stats {:?}", d.stats);
    let near = d
        .candidates
        .iter()
        .filter(|c| c.centroid.x.hypot(c.centroid.y) < 4.0 && c.centroid.z > 0.5)
        .count();
    println!(
        "  candidates {} (near the UAV region {near})",
        d.candidates.len()
    );
    let mut by_sensor = std::collections::BTreeMap::new();
    for c in &d.candidates {
        *by_sensor.entry(c.sensor).or_insert(0usize) += 1;
    }
    println!("  by sensor {by_sensor:?}");
}
