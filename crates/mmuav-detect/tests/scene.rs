//! Background suppression, windowed clustering and the whole stage on synthetic scenes (and on
//! the real sample where it is present).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

mod common;

use common::{scene, Scene, SceneSpec, Src, GROUND_Z};
use mmuav_core::{Point, Sensor, Stamped, Vec3};
use mmuav_detect::{
    detect_candidates, BackgroundConfig, BackgroundModel, DetectConfig, Emit, WindowClusterer,
    WindowConfig,
};

/// Share of each source's points classified as background.
fn suppression(
    model: &BackgroundModel,
    frames: &[Stamped<Vec<Point>>],
    labels: &[Vec<Src>],
    src: Src,
    keep: impl Fn(&Point) -> bool,
) -> f64 {
    let (mut n, mut bg) = (0usize, 0usize);
    for (f, l) in frames.iter().zip(labels) {
        for (p, s) in f.value.iter().zip(l) {
            if *s == src && keep(p) {
                n += 1;
                bg += usize::from(model.is_background(p));
            }
        }
    }
    assert!(n > 0, "no points of {src:?}");
    bg as f64 / n as f64
}

fn model_of(frames: &[Stamped<Vec<Point>>], cfg: &BackgroundConfig) -> BackgroundModel {
    BackgroundModel::build(frames.iter().map(|f| f.value.as_slice()), cfg, None).unwrap()
}

#[test]
fn background_suppresses_structure_and_keeps_uavs() {
    let s = scene(&SceneSpec::default());
    let m = model_of(&s.frames, &BackgroundConfig::default());
    let all = |_: &Point| true;
    for src in [Src::Ground, Src::Wall, Src::Tree] {
        let r = suppression(&m, &s.frames, &s.labels, src, all);
        assert!(r >= 0.95, "{src:?}: only {:.1}% suppressed", 100.0 * r);
    }
    for src in [Src::MovingUav, Src::HoverUav, Src::Bird] {
        let r = suppression(&m, &s.frames, &s.labels, src, all);
        assert!(r <= 0.10, "{src:?}: {:.1}% suppressed", 100.0 * r);
    }
    // Walkers move: only their feet (in the ground band) go; the body stays for the classifier.
    let body = |p: &Point| p.z > GROUND_Z + 0.45;
    let r = suppression(&m, &s.frames, &s.labels, Src::Walker, body);
    assert!(r <= 0.10, "walkers: {:.1}% suppressed", 100.0 * r);
    // The ground is found where there is ground, and near the rig (no ground returns) the
    // hovering UAV does not become ground.
    let g = m.ground().unwrap();
    assert!((g.global_z() - GROUND_Z).abs() < 0.1, "{}", g.global_z());
    for (x, y) in [(20.0, 5.0), (-30.0, -10.0), (0.0, 0.0), (-4.0, -7.0)] {
        assert!((g.height_at(x, y) - GROUND_Z).abs() < 0.15, "({x},{y})");
    }
}

/// The share of `s`'s hovering UAV that a background model with `cfg` suppresses.
fn hover_suppressed(s: &Scene, cfg: &BackgroundConfig) -> f64 {
    let m = model_of(&s.frames, cfg);
    suppression(&m, &s.frames, &s.labels, Src::HoverUav, |_| true)
}

/// The default model keeps `s`'s hovering UAV (at most 10 % suppressed) as a free object and
/// suppresses the ground, the wall and the tree; `off` (a rule switched off) takes the UAV for
/// structure: at least `off_least` of it suppressed.
fn kept_by_the_rule(s: &Scene, what: &str, off: &BackgroundConfig, off_least: f64) {
    let cfg = BackgroundConfig::default();
    let m = model_of(&s.frames, &cfg);
    let all = |_: &Point| true;
    let r = suppression(&m, &s.frames, &s.labels, Src::HoverUav, all);
    assert!(r <= 0.10, "{what}: {:.1}% suppressed", 100.0 * r);
    assert!(m.stats().free_objects >= 1, "{what}");
    for src in [Src::Ground, Src::Wall, Src::Tree] {
        assert!(
            suppression(&m, &s.frames, &s.labels, src, all) >= 0.95,
            "{what}: {src:?}"
        );
    }
    let r = hover_suppressed(s, off);
    assert!(r >= off_least, "{what}, rule off: {:.1}%", 100.0 * r);
}

#[test]
fn a_uav_hovering_the_whole_sequence_is_kept_as_a_free_object() {
    let s = scene(&SceneSpec {
        hover_until: usize::MAX,
        seed: 2,
        ..SceneSpec::default()
    });
    // Without the free-object rule the same UAV is taken for structure: the rule is what keeps it.
    let off = BackgroundConfig {
        keep_free_objects: false,
        ..BackgroundConfig::default()
    };
    kept_by_the_rule(&s, "hovering UAV", &off, 0.9);
}

#[test]
fn a_uav_hovering_low_over_open_ground_is_kept_as_a_free_object() {
    // 1.5 m over ground the Mid-360 sees, all sequence long: the ground lies within the
    // clearance the free-object rule asks for. Counting the ground against the clearance
    // takes the UAV for structure.
    let s = scene(&SceneSpec {
        hover_until: usize::MAX,
        hover_base: Point::new(-14.0, -7.0, GROUND_Z + 1.5),
        seed: 3,
        ..SceneSpec::default()
    });
    let counted = BackgroundConfig {
        free_clearance_ignores_ground: false,
        ..BackgroundConfig::default()
    };
    kept_by_the_rule(&s, "low hovering UAV", &counted, 0.9);
}

#[test]
fn a_uav_that_hovers_at_two_nearby_spots_is_kept_at_both() {
    // 3 s at one spot, then 5 s at another 1.6 m away: the first spot lies within the second
    // one's clearance, but it was occupied before, not while the UAV hovered at the second.
    // Counting the first spot against the second's clearance whenever it was hit takes the
    // UAV at the second spot for structure.
    let s = scene(&SceneSpec {
        hover_until: usize::MAX,
        hover_shift: Some((30, Vec3::new(-1.6, 0.3, 0.1))),
        seed: 4,
        ..SceneSpec::default()
    });
    let any_time = BackgroundConfig {
        free_clearance_same_time: false,
        ..BackgroundConfig::default()
    };
    kept_by_the_rule(&s, "two-spot hover", &any_time, 0.5);
}

#[test]
fn nan_and_padding_points_are_skipped() {
    let mut s = scene(&SceneSpec {
        n_frames: 30,
        ..SceneSpec::default()
    });
    for f in s.frames.iter_mut() {
        f.value.push(Point::new(f64::NAN, 1.0, 2.0));
        f.value.push(Point::new(0.0, 0.0, 0.0));
        f.value.push(Point::new(1.0, f64::INFINITY, 2.0));
    }
    let m = model_of(&s.frames, &BackgroundConfig::default());
    assert!(m.is_background(&Point::new(f64::NAN, 0.0, 0.0)));
    let d = detect_candidates(&s.frames, &s.frames, &s.frames, &DetectConfig::default()).unwrap();
    assert!(d
        .candidates
        .iter()
        .all(|c| c.centroid.coords.iter().all(|v| v.is_finite())));
}

#[test]
fn per_frame_windows_find_the_uav_in_its_frames() {
    let s = scene(&SceneSpec::default());
    let cfg = WindowConfig::mid360();
    let mut wc = WindowClusterer::new(cfg).unwrap();
    let bg = wc.background_for(&s.frames, None).unwrap();
    let (cands, stats) = wc.run(&s.frames, Sensor::Lidar360, bg.as_ref());
    assert_eq!(stats.frames, s.frames.len());
    assert!(stats.points_dynamic < stats.points_in / 5);
    let mut found = 0;
    for (k, f) in s.frames.iter().enumerate() {
        let truth = s.moving_uav[k];
        let near: Vec<_> = cands
            .iter()
            .filter(|c| c.t == f.t && (c.centroid - truth).norm() < 0.5)
            .collect();
        assert!(near.len() <= 1, "frame {k}: the UAV split");
        if let Some(c) = near.first() {
            found += 1;
            // blob noise: 12 points uniform in +-0.25 m: the mean is within ~0.15 m
            assert!((c.centroid - truth).norm() < 0.2);
            assert_eq!(c.sensor, Sensor::Lidar360);
            // the sequence lines up with the frame times, and holds frame k's points at t
            let i = c.seq.times.iter().position(|t| *t == f.t).unwrap();
            assert_eq!(c.seq.frames[i], c.points);
            let w0 = s.frames.iter().position(|g| g.t == c.seq.times[0]).unwrap();
            for (j, t) in c.seq.times.iter().enumerate() {
                assert_eq!(*t, s.frames[w0 + j].t);
            }
            // a window spans `frames + stride - 1` frames, fewer where clipped at the ends
            assert!(c.seq.len() >= 10 && c.seq.len() < 20 + WindowConfig::mid360().stride);
            assert!(c.seq.frames.iter().filter(|f| !f.is_empty()).count() >= 8);
        }
    }
    assert!(
        found >= s.frames.len() * 95 / 100,
        "found in {found} frames"
    );
    // The car (4.5 m long) never passes the extent limit.
    assert!(!cands
        .iter()
        .any(|c| c.centroid.y > 23.0 && c.centroid.y < 27.0));
    // Nothing on the static structure: no candidate near the wall or the tree crown.
    assert!(!cands
        .iter()
        .any(|c| (c.centroid.x - 18.0).abs() < 1.0 && c.centroid.y.abs() < 10.5));
    assert!(!cands
        .iter()
        .any(|c| (c.centroid - Point::new(-10.0, 9.0, 3.5)).norm() < 2.5));
    // The hovering UAV too, in every frame.
    for (k, f) in s.frames.iter().enumerate() {
        assert!(
            cands
                .iter()
                .any(|c| c.t == f.t && (c.centroid - s.hover_uav[k]).norm() < 0.3),
            "hovering UAV missing at frame {k}"
        );
    }
}

#[test]
fn window_centre_mode_is_the_original() {
    let s = scene(&SceneSpec {
        n_frames: 60,
        ..SceneSpec::default()
    });
    let cfg = WindowConfig::original();
    assert_eq!(cfg.emit, Emit::WindowCentre);
    assert!(cfg.background.is_none());
    let mut wc = WindowClusterer::new(cfg).unwrap();
    let (cands, stats) = wc.run(&s.frames, Sensor::Lidar360, None);
    assert_eq!(stats.windows, 3);
    assert_eq!(stats.points_dynamic, stats.points_in);
    for w in 0..3 {
        let (a, b) = (s.frames[w * 20].t, s.frames[w * 20 + 19].t);
        let mid = a.offset(b.since(a) / 2);
        let here: Vec<_> = cands.iter().filter(|c| c.t == mid).collect();
        assert!(!here.is_empty());
        // the moving UAV's cluster: centroid = mean of its window's points
        let truth = mmuav_detect::features::mean(s.moving_uav[w * 20..w * 20 + 20].iter()).unwrap();
        let uav = here
            .iter()
            .min_by(|x, y| {
                (x.centroid - truth)
                    .norm()
                    .total_cmp(&(y.centroid - truth).norm())
            })
            .unwrap();
        assert!((uav.centroid - truth).norm() < 0.3);
        assert_eq!(uav.seq.len(), 20);
        assert_eq!(uav.points.len(), uav.seq.all_points().count());
    }
    // Without suppression, static structure is clustered into candidates (the wall, merged
    // with the ground it stands on): what the original suffered.
    assert!(cands.iter().any(|c| c
        .points
        .iter()
        .filter(|p| (p.x - 18.0).abs() < 0.1 && p.y.abs() < 10.0 && p.z > 0.0)
        .count()
        > 1000));
}

#[test]
fn sparse_avia_clusters_survive_and_isolated_far_returns_do_not() {
    // One point a frame from a UAV at ~120 m moving 4 m/s, plus random far spurious returns.
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let frames: Vec<Stamped<Vec<Point>>> = (0..60)
        .map(|k| {
            let mut v = Vec::new();
            if k % 4 != 3 {
                v.push(Point::new(20.0 + 0.4 * k as f64, 30.0, 110.0));
            }
            for _ in 0..2 {
                let r = rng.random_range(150.0..450.0);
                v.push(Point::new(
                    rng.random_range(-0.5..0.5) * r,
                    rng.random_range(-0.5..0.5) * r,
                    r,
                ));
            }
            Stamped::new(
                mmuav_core::Timestamp::from_micros(common::T0 + k * common::DT),
                v,
            )
        })
        .collect();
    let mut wc = WindowClusterer::new(WindowConfig::avia()).unwrap();
    let bg = wc
        .background_for(&frames, Some(&mmuav_detect::GroundMap::flat(GROUND_Z)))
        .unwrap();
    let (cands, _) = wc.run(&frames, Sensor::Avia, bg.as_ref());
    let uav = cands
        .iter()
        .filter(|c| (c.centroid.z - 110.0).abs() < 1.0)
        .count();
    assert!(uav >= 40, "UAV candidates {uav}");
    assert!(cands.iter().all(|c| (c.centroid.z - 110.0).abs() < 1.0));
}

#[test]
fn whole_stage_is_deterministic_and_time_sorted() {
    let s = scene(&SceneSpec {
        n_frames: 40,
        ..SceneSpec::default()
    });
    let cfg = DetectConfig::default();
    let a = detect_candidates(&s.frames, &[], &[], &cfg).unwrap();
    let b = detect_candidates(&s.frames, &[], &[], &cfg).unwrap();
    assert_eq!(a.candidates, b.candidates);
    assert!(!a.candidates.is_empty());
    assert!(a.candidates.windows(2).all(|w| w[0].t <= w[1].t));
    assert_eq!(a.stats.mid360, b.stats.mid360);
    assert_eq!(
        a.stats.mid360.points_in,
        s.frames.iter().map(|f| f.value.len()).sum()
    );
    // Config round trip through serde-compatible defaults.
    assert_eq!(DetectConfig::original().mid360, WindowConfig::original());
}

#[test]
fn real_sample_uav_is_kept_and_found() {
    let Some(mid) = common::real_sensor("lidar_360") else {
        eprintln!("real sample not present; skipped");
        return;
    };
    let avia = common::real_sensor("livox_avia").unwrap_or_default();
    let radar = common::real_sensor("radar_enhance_pcl").unwrap_or_default();
    let m = model_of(&mid, &BackgroundConfig::default());
    // The UAV stays within ~3 m of the rig at z ~1.5-1.7 m; nothing else is there.
    let (mut n, mut kept, mut total, mut fg) = (0, 0, 0, 0);
    for f in &mid {
        for p in &f.value {
            total += 1;
            let b = m.is_background(p);
            fg += usize::from(!b);
            if p.x.hypot(p.y) < 3.0 && p.z > 1.0 && p.z < 2.5 {
                n += 1;
                kept += usize::from(!b);
            }
        }
    }
    assert!(n > 1000);
    assert!(kept as f64 >= 0.95 * n as f64, "UAV kept {kept}/{n}");
    assert!((fg as f64) < 0.15 * total as f64, "foreground {fg}/{total}");
    let d = detect_candidates(&mid, &avia, &radar, &DetectConfig::default()).unwrap();
    // The UAV is found by the Mid-360 in nearly every frame.
    let frames_with_uav = mid
        .iter()
        .filter(|f| {
            d.candidates.iter().any(|c| {
                c.t == f.t
                    && c.sensor == Sensor::Lidar360
                    && c.centroid.x.hypot(c.centroid.y) < 3.0
                    && (1.0..2.5).contains(&c.centroid.z)
            })
        })
        .count();
    assert!(frames_with_uav >= mid.len() * 9 / 10, "{frames_with_uav}");
}

#[test]
fn building_and_running_in_one_go_matches_the_two_steps() {
    let mut s = scene(&SceneSpec::default());
    s.frames[3].value.push(Point::new(f64::NAN, 1.0, 2.0));
    s.frames[4].value.push(Point::new(0.0, 0.0, 0.0));
    for cfg in [
        WindowConfig::mid360(),
        WindowConfig::avia(),
        WindowConfig::original(),
    ] {
        let mut two = WindowClusterer::new(cfg.clone()).unwrap();
        let bg = two.background_for(&s.frames, None).unwrap();
        let (want, want_stats) = two.run(&s.frames, Sensor::Lidar360, bg.as_ref());
        let mut one = WindowClusterer::new(cfg).unwrap();
        let (got, got_stats, model) = one
            .background_and_run(&s.frames, Sensor::Lidar360, None)
            .unwrap();
        assert_eq!(got, want);
        assert_eq!(got_stats, want_stats);
        assert_eq!(model.map(|m| m.stats()), bg.map(|m| m.stats()));
        assert!(!want.is_empty());
    }
}
