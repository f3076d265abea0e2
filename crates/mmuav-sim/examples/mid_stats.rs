//! Mid-360 statistics over many short simulated sequences, for calibration:
//! `mid_stats [N] [SECONDS]` prints per-sequence median points and pooled percentiles.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_sim::{plan_sequence, sensor_models, FlightProfile, SimConfig, Split};

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((p / 100.0) * (v.len() - 1) as f64).round() as usize]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(40);
    let secs: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let cfg = SimConfig {
        seconds: secs,
        flight: FlightProfile::Easy,
        ..SimConfig::default()
    };
    let (mid, _, _) = sensor_models(&cfg);
    let mut meds = Vec::new();
    let (mut h, mut z) = (Vec::new(), Vec::new());
    let mut ground = 0usize;
    for i in 0..n {
        let plan = plan_sequence(&cfg, Split::Train, i);
        let frames = plan.observe(&mid);
        let mut c: Vec<f64> = frames.iter().map(|f| f.points.len() as f64).collect();
        meds.push(pct(&mut c, 50.0));
        for f in &frames {
            for p in &f.points {
                h.push(p.x.hypot(p.y));
                z.push(p.z);
                ground += usize::from(p.z < -0.6);
            }
        }
    }
    let mean = meds.iter().sum::<f64>() / n as f64;
    let sd = (meds.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
    let inside = meds
        .iter()
        .filter(|m| (**m - 4188.0).abs() <= 0.15 * 4188.0)
        .count();
    println!("median points: mean {mean:.0} sd {sd:.0}; within 15% of 4188: {inside}/{n}");
    let gf = ground as f64 / z.len() as f64;
    println!(
        "h 5/50/95 {:.1} {:.1} {:.1}  z 1/50/95/99 {:.2} {:.2} {:.2} {:.2} ground {gf:.2}",
        pct(&mut h, 5.0),
        pct(&mut h, 50.0),
        pct(&mut h, 95.0),
        pct(&mut z, 1.0),
        pct(&mut z, 50.0),
        pct(&mut z, 95.0),
        pct(&mut z, 99.0)
    );
    println!("real: h 8.5 17.5 48.5  z -1.50 -0.11 12.76 20.56 ground 0.38");
}
