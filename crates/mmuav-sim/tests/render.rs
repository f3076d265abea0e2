//! The camera's images: the UAV lands where the calibration projects it, at the size its
//! range gives, looking like its type; nothing shows outside the views; the writer's
//! `Image/` follows the settings, is deterministic and leaves every other file as it was.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

mod common;

use mmuav_camera::{Camera, Rig};
use mmuav_core::{Point, Timestamp, UavType};
use mmuav_sim::render::{site_seed, uav_model, CameraScene, Object, Pose, SequenceCamera, Site};
use mmuav_sim::{simulate_sequence, write_dataset, CameraSimConfig, SimConfig, Split};
use nalgebra::Vector3;
use std::path::Path;

const W: usize = 2560;

/// A scene without sensor noise (so a frame minus the empty frame is the UAV alone).
fn scene(rig: Rig, seed: u64) -> CameraScene {
    let cfg = CameraSimConfig {
        noise_sigma: 0.0,
        ..CameraSimConfig::default()
    };
    CameraScene::new(
        rig,
        &cfg,
        &Site::draw(0, site_seed(seed, Split::Train, 0)),
        seed,
    )
}

/// [`scene`] under a cloudless sky (the UAV seen against the sky alone).
fn clear_scene(seed: u64) -> CameraScene {
    let cfg = CameraSimConfig {
        noise_sigma: 0.0,
        ..CameraSimConfig::default()
    };
    let mut site = Site::draw(0, site_seed(seed, Split::Train, 0));
    site.sky.cover = -1.0;
    CameraScene::new(Rig::mmaud_default(), &cfg, &site, seed)
}

fn uav(kind: UavType, p: Point) -> Object {
    Object {
        model: uav_model(kind, kind.diagonal_m()),
        pose: Pose::level(p, 0.4),
        travel: Vector3::zeros(),
    }
}

/// Per pixel of the whole image, how much the frame with `obj` differs from the empty one
/// (sum of the channels' absolute differences).
fn difference(scene: &CameraScene, obj: &Object) -> Vec<f64> {
    let with = scene.render(2.0, std::slice::from_ref(obj), 1);
    let without = scene.render(2.0, &[], 1);
    with.chunks_exact(3)
        .zip(without.chunks_exact(3))
        .map(|(a, b)| {
            (0..3)
                .map(|c| (f64::from(a[c]) - f64::from(b[c])).abs())
                .sum()
        })
        .collect()
}

/// The difference's total and weighted centroid within one view's columns.
fn blob(diff: &[f64], cam: &Camera) -> (f64, f64, f64) {
    let (x0, x1) = (cam.offset_x as usize, (cam.offset_x + cam.width) as usize);
    let (mut s, mut su, mut sv) = (0.0, 0.0, 0.0);
    for (i, &d) in diff.iter().enumerate() {
        let (x, y) = (i % W, i / W);
        if (x0..x1).contains(&x) {
            s += d;
            su += d * x as f64;
            sv += d * y as f64;
        }
    }
    (s, su / s.max(1e-9), sv / s.max(1e-9))
}

#[test]
fn the_uav_is_where_the_calibration_projects_it_in_both_views() {
    let rig = Rig::mmaud_default();
    let scene = scene(rig.clone(), 3);
    for (kind, p) in [
        (UavType::Mavic3, Point::new(2.0, 1.0, 6.0)),
        (UavType::M300, Point::new(-3.0, 2.5, 7.0)),
        (UavType::Phantom4, Point::new(0.5, -4.0, 4.0)),
        (UavType::M30, Point::new(6.0, 0.0, 3.0)),
    ] {
        let diff = difference(&scene, &uav(kind, p));
        for cam in &rig.cameras {
            let want = cam.project(&p).unwrap();
            let (s, u, v) = blob(&diff, cam);
            assert!(s > 1000.0, "{kind:?} at {p:?} not drawn in {}", cam.name);
            let err = (u - want.u).hypot(v - want.v);
            assert!(
                err < 2.0,
                "{kind:?} at {p:?}, {}: ({u:.1}, {v:.1}) vs {want:?}",
                cam.name
            );
        }
    }
}

#[test]
fn the_uav_shrinks_as_one_over_range() {
    let rig = Rig::mmaud_default();
    let scene = scene(rig.clone(), 4);
    let dir = Vector3::new(0.3, 0.2, 1.0).normalize();
    let cam = &rig.cameras[0];
    for kind in [UavType::Mavic3, UavType::M300] {
        let area = |range: f64| {
            let p = Point::from(Vector3::from(cam.extrinsics.position_m) + dir * range);
            blob(&difference(&scene, &uav(kind, p)), cam).0
        };
        // The difference summed over the pixels grows with the area the UAV covers, which
        // falls as 1/range²: its linear size as 1/range.
        let ratio = (area(5.0) / area(10.0)).sqrt();
        assert!(
            (ratio - 2.0).abs() < 0.4,
            "{kind:?}: linear size ratio {ratio}"
        );
        // Far away it covers no more pixels than its size through the lens gives: a Mavic 3
        // at 40 m is ~5 px across (0.6 m with rotors at 300 px/rad), a few pixels.
        let p = Point::from(Vector3::from(cam.extrinsics.position_m) + dir * 40.0);
        let obj = uav(kind, p);
        let across = cam.pixels_across(&p, 2.0 * obj.model.radius).unwrap();
        let visible = difference(&scene, &obj)
            .iter()
            .filter(|&&v| v > 30.0)
            .count();
        // (Its square, with a pixel of soft edge all round.)
        let most = (across + 2.0) * (across + 2.0);
        assert!(
            (visible as f64) < most,
            "{kind:?} at 40 m: {visible} pixels, {across:.1} across"
        );
        if kind == UavType::Mavic3 {
            assert!(visible < 40, "{visible}");
        }
    }
}

/// Pixels of the UAV (clearly different from the empty frame) in view 0, and the
/// brightness of its body (the 3×3 pixels where its centre projects).
fn looks(scene: &CameraScene, kind: UavType, p: Point) -> (usize, f64) {
    let obj = uav(kind, p);
    let frame = scene.render(2.0, std::slice::from_ref(&obj), 1);
    let diff = difference(scene, &obj);
    let pixels = (0..diff.len())
        .filter(|&i| i % W < 1280 && diff[i] > 60.0)
        .count();
    let c = scene.rig.cameras[0].project(&p).unwrap();
    let (u, v) = (c.u.round() as usize, c.v.round() as usize);
    let mut luma = 0.0;
    for y in v - 1..=v + 1 {
        for x in u - 1..=u + 1 {
            luma += (0..3)
                .map(|k| f64::from(frame[3 * (y * W + x) + k]))
                .sum::<f64>()
                / 27.0;
        }
    }
    (pixels, luma)
}

#[test]
fn the_four_types_look_different() {
    let scene = clear_scene(5);
    let p = Point::new(1.0, 1.5, 6.3);
    let [mavic, m30, m300, phantom] = UavType::ALL.map(|k| looks(&scene, k, p));
    // White Phantom 4, grey Mavic 3, dark grey M30, black M300 (albedos 0.9, 0.42, 0.2,
    // 0.07 under the same light): each about twice as bright as the next.
    assert!(phantom.1 > 1.5 * mavic.1, "{phantom:?} {mavic:?}");
    assert!(mavic.1 > 1.5 * m30.1, "{mavic:?} {m30:?}");
    assert!(m30.1 > 1.5 * m300.1, "{m30:?} {m300:?}");
    // Sizes follow the diagonals (0.38, 0.67, 0.90 m): area roughly as the square.
    assert!(m300.0 as f64 > 2.5 * mavic.0 as f64, "{m300:?} {mavic:?}");
    assert!(
        m300.0 > m30.0 && m30.0 > mavic.0,
        "{m300:?} {m30:?} {mavic:?}"
    );
}

#[test]
fn nothing_shows_outside_both_views() {
    let rig = Rig::mmaud_default();
    let cfg = CameraSimConfig::default();
    let scene = CameraScene::new(
        rig.clone(),
        &cfg,
        &Site::draw(0, site_seed(6, Split::Train, 0)),
        6,
    );
    for p in [Point::new(10.0, 0.0, -1.0), Point::new(0.0, -30.0, -3.0)] {
        assert!(rig.project(&p).is_empty());
        let obj = uav(UavType::M300, p);
        // Sensor noise included: the same frame index draws the same noise.
        assert!(
            scene.render(1.0, &[obj], 2) == scene.render(1.0, &[], 2),
            "{p:?}"
        );
    }
}

#[test]
fn a_turned_calibration_moves_the_uav() {
    let mut turned = Rig::mmaud_default();
    turned.cameras[0].extrinsics.rotation_vector_rad = [0.3, 0.0, 0.0];
    let p = Point::new(1.0, 0.5, 8.0);
    let scene = scene(turned.clone(), 7);
    let (_, u, v) = blob(
        &difference(&scene, &uav(UavType::M30, p)),
        &turned.cameras[0],
    );
    let want = turned.cameras[0].project(&p).unwrap();
    let default = Rig::mmaud_default().cameras[0].project(&p).unwrap();
    assert!(
        (u - want.u).hypot(v - want.v) < 2.0,
        "({u}, {v}) vs {want:?}"
    );
    // 0.3 rad at 300 px/rad: the turn moves it by ~90 px.
    assert!((v - default.v).abs() > 60.0, "{v} vs {default:?}");
}

#[test]
fn sequences_of_one_site_look_alike() {
    let base = SimConfig {
        train: 3,
        val: 0,
        test: 0,
        seconds: 0.3,
        seed: 9,
        camera: CameraSimConfig {
            sequences_per_site: 2,
            noise_sigma: 0.0,
            hz: 5.0,
            ..CameraSimConfig::default()
        },
        ..SimConfig::default()
    };
    let rig = base.camera.rig();
    let seqs: Vec<_> = (0..3)
        .map(|i| simulate_sequence(&base, Split::Train, i))
        .collect();
    assert_eq!(seqs.iter().map(|s| s.site).collect::<Vec<_>>(), [0, 0, 1]);
    let frames: Vec<Vec<u8>> = seqs
        .iter()
        .map(|s| {
            SequenceCamera::new(s, &base, &rig)
                .scene
                .render(0.0, &[], 0)
        })
        .collect();
    let mad = |a: &[u8], b: &[u8]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| f64::from(x.abs_diff(*y)))
            .sum::<f64>()
            / a.len() as f64
    };
    let same = mad(&frames[0], &frames[1]);
    let other = mad(&frames[0], &frames[2]);
    assert!(same > 0.0, "two sequences, two cloud fields");
    assert!(same < 0.7 * other, "same site {same}, other site {other}");
}

fn small(seed: u64) -> SimConfig {
    SimConfig {
        train: 1,
        val: 0,
        test: 1,
        seconds: 0.4,
        seed,
        pad: false,
        camera: CameraSimConfig {
            hz: 5.0,
            ..CameraSimConfig::default()
        },
        ..SimConfig::default()
    }
}

/// The files under `root` outside `Image/`, without `camera-truth.json` and the settings
/// file (which records the camera settings).
fn sensor_files(root: &Path) -> std::collections::BTreeMap<std::path::PathBuf, Vec<u8>> {
    common::all_files(root)
        .into_iter()
        .filter(|(k, _)| {
            let s = k.to_string_lossy();
            !s.contains("/Image/")
                && !s.ends_with("camera-truth.json")
                && !s.ends_with("mmuav_sim_config.json")
        })
        .collect()
}

#[test]
fn images_are_deterministic_and_leave_the_other_files_alone() {
    let on = tempfile::tempdir().unwrap();
    let again = tempfile::tempdir().unwrap();
    let off = tempfile::tempdir().unwrap();
    let cfg = small(21);
    write_dataset(&cfg, on.path(), &|_| {}).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| write_dataset(&cfg, again.path(), &|_| {}))
        .unwrap();
    let mut no_images = cfg.clone();
    no_images.camera.enabled = false;
    write_dataset(&no_images, off.path(), &|_| {}).unwrap();

    let (a, b) = (
        common::all_files(on.path()),
        common::all_files(again.path()),
    );
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    assert!(a == b, "same seed, different bytes");
    let pngs: Vec<_> = a
        .keys()
        .filter(|k| k.to_string_lossy().ends_with(".png"))
        .collect();
    // 0.4 s at 5 Hz: two frames a sequence.
    assert_eq!(pngs.len(), 4, "{pngs:?}");
    assert_eq!(sensor_files(on.path()), sensor_files(off.path()));
    // Without images: no Image/ folder and no camera truth anywhere.
    let all = common::all_files(off.path());
    assert!(all.keys().all(|k| {
        let s = k.to_string_lossy();
        !s.contains("Image") && !s.contains("camera-truth")
    }));

    // With them: the frames are the sequence's camera clock, 2560x960 RGB, and the split
    // records the calibration they were rendered with.
    let seq = simulate_sequence(&cfg, Split::Test, 0);
    let dir = on.path().join("test/seq0001/Image");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let want: Vec<String> = seq.image_times.iter().map(|t| format!("{t}.png")).collect();
    assert_eq!(names, want);
    let img = image::open(dir.join(&names[0])).unwrap();
    assert_eq!((img.width(), img.height()), (2560, 960));
    assert_eq!(img.color(), image::ColorType::Rgb8);
    let truth = Rig::load(&on.path().join("test/camera-truth.json")).unwrap();
    assert_eq!(truth, Rig::mmaud_default());
}

#[test]
fn the_camera_clock_is_its_own() {
    let cfg = small(22);
    let seq = simulate_sequence(&cfg, Split::Train, 0);
    assert_eq!(seq.image_times.len(), 2);
    let start = seq.start;
    for w in seq.image_times.windows(2) {
        assert!((w[1].since(w[0]) - 200_000).abs() < 5_000);
    }
    assert!(seq.image_times[0] > start && seq.image_times[0] < start.offset(60_000));
    let lidar: Vec<Timestamp> = seq.lidar_360.iter().map(|f| f.t).collect();
    assert!(seq.image_times.iter().all(|t| !lidar.contains(t)));
    let mut off = cfg.clone();
    off.camera.enabled = false;
    let quiet = simulate_sequence(&off, Split::Train, 0);
    assert!(quiet.image_times.is_empty());
    assert_eq!((quiet.lidar_360, quiet.truth), (seq.lidar_360, seq.truth));
}

#[test]
fn one_size_for_all_types_hides_the_type_from_the_lidar() {
    let mut cfg = small(23);
    cfg.same_size = true;
    cfg.uav = Some(UavType::M300);
    let seq = simulate_sequence(&cfg, Split::Train, 0);
    assert_eq!(seq.world.uav_diagonal_m, UavType::Mavic3.diagonal_m());
    let t = seq.truth[0].t;
    let mut mavic = cfg.clone();
    mavic.uav = Some(UavType::Mavic3);
    let other = simulate_sequence(&mavic, Split::Train, 0);
    assert_eq!(
        seq.world.uav_object(t).shape,
        other.world.uav_object(t).shape
    );
    // The images still show an M300, drawn at the Mavic's size.
    let rig = cfg.camera.rig();
    let camera = SequenceCamera::new(&seq, &cfg, &rig);
    let r = camera.objects_at(t)[0].model.radius;
    let real = uav_model(UavType::M300, UavType::M300.diagonal_m()).radius;
    let k = UavType::Mavic3.diagonal_m() / UavType::M300.diagonal_m();
    assert!((r / real - k).abs() < 1e-9, "{r} {real}");
    // Off (the default), each type has its own size.
    cfg.same_size = false;
    let own = simulate_sequence(&cfg, Split::Train, 0)
        .world
        .uav_diagonal_m;
    assert_eq!(own, UavType::M300.diagonal_m());
}

#[test]
fn pieces_of_one_recording_carry_one_type() {
    let mut cfg = SimConfig {
        seed: 77,
        ..SimConfig::default()
    };
    let types = |cfg: &SimConfig| -> Vec<UavType> {
        (0..12)
            .map(|i| mmuav_sim::plan_sequence(cfg, Split::Train, i).uav)
            .collect()
    };
    let alone = types(&cfg);
    cfg.camera.sequences_per_site = 3;
    let cut = types(&cfg);
    for piece in cut.chunks(3) {
        assert!(piece.iter().all(|t| *t == piece[0]), "{cut:?}");
    }
    // Four recordings, drawn independently: not all one type.
    let distinct: std::collections::BTreeSet<_> = cut.iter().collect();
    assert!(distinct.len() >= 2, "{cut:?}");
    // Each sequence alone keeps its own draw, which varies within any three.
    assert!(
        alone.chunks(3).any(|p| p.iter().any(|t| *t != p[0])),
        "{alone:?}"
    );
}
