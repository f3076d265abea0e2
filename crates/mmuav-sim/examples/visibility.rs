//! How often the UAV is seen in mixed flights: `visibility [N]`. For every ground-truth time
//! it looks for a lidar point within 1.5 m or a radar point within 3 m of the truth in the
//! nearest frame of each sensor.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_core::{Point, Timestamp};
use mmuav_sim::{simulate_sequence, Frame, SimConfig, Split};

fn near(frames: &[Frame], t: Timestamp, p: &Point, r: f64) -> bool {
    frames
        .iter()
        .min_by_key(|f| f.t.since(t).abs())
        .is_some_and(|f| f.points.iter().any(|q| (q - p).norm() < r))
}

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let cfg = SimConfig::default();
    let (mut seen, mut total, mut start_hidden, mut end_hidden) = (0, 0, 0, 0);
    for i in 0..n {
        let s = simulate_sequence(&cfg, Split::Train, i);
        let vis: Vec<bool> = s
            .truth
            .iter()
            .map(|g| {
                near(&s.lidar_360, g.t, &g.value, 1.5)
                    || near(&s.avia, g.t, &g.value, 1.5)
                    || near(&s.radar, g.t, &g.value, 3.0)
            })
            .collect();
        let k = vis.iter().filter(|v| **v).count();
        seen += k;
        total += vis.len();
        start_hidden += usize::from(!vis[..5].iter().any(|v| *v));
        end_hidden += usize::from(!vis[vis.len() - 5..].iter().any(|v| *v));
        let far = s
            .truth
            .iter()
            .map(|g| g.value.coords.norm())
            .fold(0.0, f64::max);
        println!(
            "{} {:?} {:?}: seen {k}/{} max range {far:.0} m",
            s.name,
            s.flight,
            s.uav,
            vis.len()
        );
    }
    println!(
        "seen {:.2}; hidden for the first 0.5 s: {start_hidden}/{n}; last 0.5 s: {end_hidden}/{n}",
        seen as f64 / total as f64
    );
}
