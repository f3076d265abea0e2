//! Per second of one simulated sequence: where the UAV is (range, elevation, azimuth) and how
//! many returns each sensor got from it. For finding out why a sequence was hard.
//! `cargo run -p mmuav-sim --release --example uav_returns -- CONFIG.json test|train INDEX`
//! (`CONFIG.json` is the `mmuav_sim_config.json` that `mmuav simulate` writes; INDEX is 0-based).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_sim::{simulate_sequence, SimConfig, Split};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let cfg: SimConfig =
        serde_json::from_str(&std::fs::read_to_string(args.get(1).ok_or("CONFIG.json")?)?)?;
    let split = match args.get(2).map(String::as_str) {
        Some("train") => Split::Train,
        Some("val") => Split::Val,
        _ => Split::Test,
    };
    let index: usize = args.get(3).map_or(Ok(0), |s| s.parse())?;
    let s = simulate_sequence(&cfg, split, index);
    println!(
        "{} {:?} {:?} observed {:.2}",
        s.name, s.uav, s.flight, s.observed_fraction
    );
    let per_sec = |frames: &[mmuav_sim::Frame], k: i64| {
        frames
            .iter()
            .filter(|f| f.t.since(s.start).div_euclid(1_000_000) == k)
            .map(|f| f.uav_points)
            .sum::<usize>()
    };
    let secs = s.duration_us.div_euclid(1_000_000);
    for k in 0..secs {
        let Some(p) = s
            .truth
            .iter()
            .find(|p| p.t.since(s.start).div_euclid(1_000_000) == k)
        else {
            continue;
        };
        let q = p.value;
        let h = (q.x * q.x + q.y * q.y).sqrt();
        let r = (h * h + q.z * q.z).sqrt();
        println!(
            "{k:>2}s  pos [{:7.1} {:7.1} {:6.1}] range {r:6.1} el {:5.1} az {:6.1}  mid {:>4} avia {:>4} radar {:>3}",
            q.x,
            q.y,
            q.z,
            q.z.atan2(h).to_degrees(),
            q.y.atan2(q.x).to_degrees(),
            per_sec(&s.lidar_360, k),
            per_sec(&s.avia, k),
            per_sec(&s.radar, k),
        );
    }
    Ok(())
}
