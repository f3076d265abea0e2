//! Same settings and seed give byte-identical datasets (whatever the thread count); another
//! seed gives a different one. (For the camera's images: render.rs.)
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

mod common;

use mmuav_sim::{write_dataset, SimConfig};

fn small(seed: u64) -> SimConfig {
    SimConfig {
        train: 2,
        val: 1,
        test: 1,
        seconds: 1.0,
        seed,
        // The images' determinism is tested in render.rs.
        camera: common::no_images(),
        ..SimConfig::default()
    }
}

#[test]
fn same_seed_same_bytes_other_seed_differs() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let c = tempfile::tempdir().unwrap();
    write_dataset(&small(7), a.path(), &|_| {}).unwrap();
    // The second copy on a single thread: output must not depend on parallelism.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| write_dataset(&small(7), b.path(), &|_| {}))
        .unwrap();
    write_dataset(&small(8), c.path(), &|_| {}).unwrap();

    let fa = common::all_files(a.path());
    let fb = common::all_files(b.path());
    let fc = common::all_files(c.path());
    assert!(fa.len() > 50, "only {} files", fa.len());
    assert_eq!(
        fa.keys().collect::<Vec<_>>(),
        fb.keys().collect::<Vec<_>>(),
        "same seed, different file names"
    );
    for (k, v) in &fa {
        assert!(fb[k] == *v, "{k:?} differs between two runs with one seed");
    }
    let same = fa.iter().filter(|(k, v)| fc.get(*k) == Some(*v)).count();
    // Only the settings file could coincide... and it records the seed, so nothing should.
    assert!(
        same < fa.len() / 10,
        "{same} of {} files identical with another seed",
        fa.len()
    );
}

#[test]
fn a_sequence_does_not_depend_on_how_many_are_generated() {
    let one = SimConfig {
        train: 1,
        ..small(11)
    };
    let three = SimConfig {
        train: 3,
        ..small(11)
    };
    let a = mmuav_sim::simulate_sequence(&one, mmuav_sim::Split::Train, 0);
    let b = mmuav_sim::simulate_sequence(&three, mmuav_sim::Split::Train, 0);
    assert_eq!(a, b);
    let other = mmuav_sim::simulate_sequence(&three, mmuav_sim::Split::Train, 1);
    assert_ne!(a.truth, other.truth);
}

#[test]
fn nonsense_settings_do_not_panic_in_memory() {
    let mut cfg = small(1);
    cfg.seconds = f64::NAN;
    cfg.clutter.walkers = f64::INFINITY;
    cfg.clutter.birds = f64::NAN;
    cfg.clutter.avia_spurious_prob = f64::NAN;
    cfg.clutter.radar_false_per_frame = f64::NAN;
    cfg.radar.max_range_m = f64::NAN;
    cfg.radar.repeat_prob = -3.0;
    cfg.lidar_bias_scale = f64::NAN;
    let plan = mmuav_sim::plan_sequence(&cfg, mmuav_sim::Split::Val, 0);
    assert!(!plan.truth.is_empty());
    let (_, avia, radar) = mmuav_sim::sensor_models(&cfg);
    assert!(!plan.observe(&avia).is_empty());
    assert!(plan.observe(&radar).iter().all(|f| f.points.len() <= 20));
    let tiny = mmuav_sim::clock::ticks(
        mmuav_core::Timestamp::from_micros(0),
        0,
        &mmuav_sim::clock::RADAR_CLOCK,
        &mut mmuav_sim::seed::rng(0),
    );
    assert!(tiny.is_empty());
}
