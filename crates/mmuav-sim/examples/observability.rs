//! Prints, for the first N default (mixed) train sequences, the flight kind, the observed
//! fraction (ground-truth times at which some sensor has UAV returns nearby), the flights
//! drawn, and the time to plan and to simulate each.
//! `cargo run -p mmuav-sim --release --example observability -- [N] [min_observed_fraction]`
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_sim::{plan_sequence, simulate_sequence, SimConfig, Split};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(30);
    let mut cfg = SimConfig::default();
    if let Some(p) = std::env::var("FLIGHT")
        .ok()
        .and_then(|f| serde_json::from_str(&format!("\"{f}\"")).ok())
    {
        cfg.flight = p;
    }
    if let Some(m) = args.next().and_then(|a| a.parse().ok()) {
        cfg.min_observed_fraction = m;
    }
    let (mut plan_t, mut sim_t, mut fr) = (Vec::new(), Vec::new(), Vec::new());
    let mut mismatches = 0;
    for i in 0..n {
        let t0 = Instant::now();
        let plan = plan_sequence(&cfg, Split::Train, i);
        let tp = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let seq = simulate_sequence(&cfg, Split::Train, i);
        let ts = t1.elapsed().as_secs_f64();
        let exact = plan.observability();
        if exact != seq.observed_fraction {
            mismatches += 1;
        }
        println!(
            "{:>3} {:<9} {:<9} observed {:.2} (check {:.2}) flights {:>2}{} plan {:.3}s simulate {:.3}s",
            i,
            format!("{:?}", seq.flight),
            format!("{:?}", seq.uav),
            seq.observed_fraction,
            exact,
            seq.flight_attempts,
            if seq.observability_fallback { " FALLBACK" } else { "" },
            tp,
            ts
        );
        plan_t.push(tp);
        sim_t.push(ts);
        fr.push(seq.observed_fraction);
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2], v[v.len() - 1])
    };
    let (pm, px) = med(&mut plan_t);
    let (sm, sx) = med(&mut sim_t);
    println!("plan: median {pm:.3}s max {px:.3}s; simulate: median {sm:.3}s max {sx:.3}s");
    let buckets = [0.0, 0.2, 0.4, 0.6, 0.8, 0.95, 1.0001];
    let hist: Vec<String> = buckets
        .windows(2)
        .map(|w| {
            let c = fr.iter().filter(|&&f| f >= w[0] && f < w[1]).count();
            format!("[{:.2},{:.2}): {c}", w[0], w[1].min(1.0))
        })
        .collect();
    let mut s = fr.clone();
    s.sort_by(f64::total_cmp);
    println!(
        "observed fraction: {} | min {:.2} median {:.2} mean {:.2} | check mismatches {mismatches}",
        hist.join(", "),
        s[0],
        s[s.len() / 2],
        s.iter().sum::<f64>() / s.len() as f64
    );
}
