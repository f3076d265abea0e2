//! Worlds change what the sensors see the way their knobs say, and nothing else: radar clutter
//! density and reach, static returns above the rig, dropouts, flights that start mid-air or
//! next to the rig, and per-sequence draws from ranges recorded in `world.json`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use mmuav_sim::worlds::{self, Preset, WorldRanges, WorldSpec};
use mmuav_sim::{simulate_sequence, FlightKind, SimConfig, Split};

fn base(seconds: f64) -> SimConfig {
    SimConfig {
        train: 0,
        val: 0,
        test: 4,
        seconds,
        seed: 99,
        pad: false,
        min_observed_fraction: 0.0,
        ..SimConfig::default()
    }
}

/// Mean non-UAV radar points per frame and the farthest of them, over `n` sequences.
fn radar_clutter(cfg: &SimConfig, n: usize) -> (f64, f64) {
    let (mut pts, mut frames, mut far) = (0usize, 0usize, 0f64);
    for i in 0..n {
        let s = simulate_sequence(cfg, Split::Test, i);
        for f in &s.radar {
            frames += 1;
            pts += f.points.len() - f.uav_points;
            for p in &f.points {
                far = far.max(p.coords.norm());
            }
        }
    }
    (pts as f64 / frames as f64, far)
}

#[test]
fn dense_radar_clutter_is_dense_and_near() {
    let default = base(3.0);
    let dense = Preset::DenseRadar.apply(&default);
    let (d_mean, _) = radar_clutter(&default, 3);
    let (n_mean, n_far) = radar_clutter(&dense, 3);
    // Five false points a frame (Poisson), less ghosts of the UAV and walkers; the default
    // world has 0.3 plus a few ghosts.
    assert!(
        d_mean < 1.5,
        "default world: {d_mean} clutter points a frame"
    );
    assert!((4.0..7.0).contains(&n_mean), "dense world: {n_mean}");
    // The false points reach 80 m; only a UAV or actor return (or its noise) may lie beyond.
    let far_ok = n_far < 80.5 || {
        let s = simulate_sequence(&dense, Split::Test, 0);
        s.world.trajectory.position_at(s.start).coords.norm() > 60.0
    };
    assert!(far_ok, "dense world: a point {n_far} m out");
}

#[test]
fn avia_statics_return_in_most_frames_at_their_range() {
    let mut cfg = base(2.0);
    cfg.clutter.avia_statics = 3.0;
    cfg.clutter.avia_spurious_prob = 0.0;
    cfg.clutter.birds = 0.0;
    let mut with_static = 0;
    let mut frames = 0;
    for i in 0..4 {
        let s = simulate_sequence(&cfg, Split::Test, i);
        if s.world.avia_statics.is_empty() {
            continue;
        }
        for f in &s.avia {
            frames += 1;
            let statics = f
                .points
                .iter()
                .filter(|p| (16.5..27.5).contains(&p.coords.norm()))
                .count();
            with_static += usize::from(statics > f.uav_points);
        }
    }
    assert!(frames > 0, "no sequence drew a static object");
    assert!(
        with_static * 10 >= frames * 9,
        "{with_static} of {frames} Avia frames see a static object 18-26 m out"
    );
    // The default world has none.
    let s = simulate_sequence(&base(1.0), Split::Test, 0);
    assert!(s.world.avia_statics.is_empty() && s.world.radar_reflectors.is_empty());
}

#[test]
fn a_dropout_removes_one_stretch_of_frames_per_sensor() {
    let mut cfg = base(6.0);
    cfg.dropouts.prob = 1.0;
    cfg.dropouts.seconds = [1.0, 1.5];
    let plain = simulate_sequence(&base(6.0), Split::Test, 1);
    let s = simulate_sequence(&cfg, Split::Test, 1);
    for (k, (a, b)) in [
        (&plain.lidar_360, &s.lidar_360),
        (&plain.avia, &s.avia),
        (&plain.radar, &s.radar),
    ]
    .into_iter()
    .enumerate()
    {
        assert_eq!(a.len() - b.len(), s.dropped_frames[k], "sensor {k}");
        assert!(s.dropped_frames[k] > 0, "sensor {k} lost nothing");
        // The largest gap between kept frames is the dropout: 1-1.5 s plus a frame.
        let gap = b.windows(2).map(|w| w[1].t.since(w[0].t)).max().unwrap();
        assert!(
            (900_000..1_700_000).contains(&gap),
            "sensor {k}: gap {gap} µs"
        );
    }
}

#[test]
fn flights_take_off_next_to_the_rig_or_start_mid_air() {
    let mut near = base(2.0);
    near.flight = mmuav_sim::FlightProfile::Local;
    near.flights.takeoff_near_rig_prob = 1.0;
    let mut mid = base(2.0);
    mid.flight = mmuav_sim::FlightProfile::Local;
    mid.flights.mid_flight_prob = 1.0;
    for i in 0..4 {
        let s = simulate_sequence(&near, Split::Test, i);
        let p = s.truth[0].value;
        let h = p.x.hypot(p.y);
        assert!((1.4..4.1).contains(&h), "seq {i}: take-off {h} m out");
        let g = s.world.scene.ground.height(p.x, p.y);
        assert!(
            p.z - g < 0.5,
            "seq {i}: the UAV starts {} m above the ground",
            p.z - g
        );
        let m = simulate_sequence(&mid, Split::Test, i);
        let lead = m.start.since(m.world.trajectory.start());
        assert!(
            (3_000_000..30_000_000).contains(&lead),
            "seq {i}: lead {lead} µs"
        );
    }
    let mut agile = base(1.0);
    agile.flights.agile_prob = 1.0;
    assert_eq!(
        simulate_sequence(&agile, Split::Test, 0).flight,
        FlightKind::Agile
    );
}

#[test]
fn a_random_world_draws_each_sequence_from_its_ranges_and_records_it() {
    let cfg = SimConfig {
        world: WorldSpec::random(),
        seconds: 1.0,
        ..base(1.0)
    };
    let ranges = WorldRanges::training();
    let a = simulate_sequence(&cfg, Split::Test, 0);
    let b = simulate_sequence(&cfg, Split::Test, 1);
    assert_ne!(a.world_values, b.world_values);
    for s in [&a, &b] {
        for (name, v) in &s.world_values {
            if let Some([lo, hi]) = ranges.0.get(name) {
                assert!(lo <= v && v <= hi, "{name} {v}");
            }
        }
    }
    let dir = tempfile::tempdir().unwrap();
    mmuav_sim::write_dataset(&cfg, dir.path(), &|_| {}).unwrap();
    let text = std::fs::read_to_string(dir.path().join("test").join("world.json")).unwrap();
    let rec: mmuav_sim::writer::WorldRecord = serde_json::from_str(&text).unwrap();
    assert_eq!(rec.world.name, "random");
    assert_eq!(rec.sequences.len(), 4);
    // JSON keeps the values to within an ulp or two.
    for (name, v) in &a.world_values {
        let w = rec.sequences["seq0001"][name];
        assert!(
            (w - v).abs() <= 1e-12 * v.abs().max(1.0),
            "{name}: {w} vs {v}"
        );
    }
    // A preset writes its own values for every sequence.
    let urban = worlds::named(&base(1.0), "urban").unwrap();
    let s = simulate_sequence(&urban, Split::Test, 0);
    assert_eq!(s.world_values["walkers"], 6.0);
    assert_eq!(s.world_values, worlds::values_of(&urban));
}
