//! The track judge's veto: a judge that values coverage puts a long, steady radar-only track
//! in the place of a short lidar track that the picker's rules prefer by score, where it is
//! sure of the one and doubts the other; a judge that is not sure leaves the rules' pick.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use mmuav_core::{Detection, Point, Sensor, Timestamp};
use mmuav_learn::TrackJudge;
use mmuav_pipeline::run::{detection_span, track_stage_judged, Judging};
use mmuav_pipeline::{Method, PipelineConfig};

mod common;

fn at(k: i64) -> Timestamp {
    Timestamp::from_micros(1_000_000_000 + k * 100_000)
}

fn det(t: Timestamp, position: Point, sensor: Sensor, score: f64, n_points: usize) -> Detection {
    Detection {
        t,
        position,
        sensor,
        score,
        n_points,
    }
}

/// A UAV 60 m out flying 3 m/s, seen by the radar every third scan for 10 s, and a bird the
/// Avia sees in every frame for 3 s overhead (its precise returns score far more per hit).
fn detections() -> Vec<Detection> {
    let mut d = Vec::new();
    for k in (0..100).step_by(3) {
        let s = k as f64 * 0.1;
        d.push(det(
            at(k),
            Point::new(-60.0 + 3.0 * s, 10.0, 20.0),
            Sensor::Radar,
            0.5,
            1,
        ));
    }
    for k in 30..60 {
        let s = k as f64 * 0.1;
        d.push(det(
            Timestamp::from_micros(at(k).micros() + 30_000),
            Point::new(-3.0 + 1.5 * s, 2.0, 40.0),
            Sensor::Avia,
            0.95,
            5,
        ));
    }
    d.sort_by_key(|x| x.t);
    d
}

/// A judge that only weighs coverage (column 0), by hand, by `w` per unit.
fn coverage_judge(w: f64) -> TrackJudge {
    common::one_column_judge(0, w, 0.5)
}

#[test]
fn the_judge_picks_the_track_it_finds_likeliest_the_uav() {
    let cfg = PipelineConfig::method(Method::Full);
    let dets = detections();
    let radar_only = |ids: &[mmuav_track::TrackId], tracks: &[mmuav_track::Track]| {
        ids.iter().all(|id| {
            tracks
                .iter()
                .find(|t| t.id() == *id)
                .is_some_and(|t| !mmuav_track::config::has_lidar_hits(t))
        })
    };
    // The rules: the bird, by its score.
    let (tracks, by_rules) = track_stage_judged(&dets, &cfg, |_| true, None).unwrap();
    let by_rules = by_rules.unwrap();
    assert!(
        !radar_only(&by_rules.track_ids, &tracks),
        "{:?}",
        by_rules.track_ids
    );
    // The judge: the UAV, which covers the sequence.
    let veto = mmuav_pipeline::config::JUDGE_VETO;
    let judge = coverage_judge(10.0);
    let judging = Judging {
        judge: &judge,
        span: detection_span(&dets).unwrap(),
        veto,
    };
    let (tracks, by_judge) = track_stage_judged(&dets, &cfg, |_| true, Some(judging)).unwrap();
    let by_judge = by_judge.unwrap();
    assert!(
        radar_only(&by_judge.track_ids, &tracks),
        "{:?}",
        by_judge.track_ids
    );
    let p: Vec<f64> = tracks.iter().map(|t| judging.probability(t)).collect();
    assert!(p.iter().all(|v| (0.0..=1.0).contains(v)), "{p:?}");
    // A judge of the same leaning that is not sure (at most 0.81) leaves the rules' pick.
    let unsure = coverage_judge(3.0);
    let judging = Judging {
        judge: &unsure,
        ..judging
    };
    let (tracks, kept) = track_stage_judged(&dets, &cfg, |_| true, Some(judging)).unwrap();
    assert!(tracks.iter().all(|t| judging.probability(t) < veto.sure));
    assert_eq!(kept.unwrap().track_ids, by_rules.track_ids);
}

/// A fixed reflector 60 m out and 3 m up that the radar sees every scan for 10 s (through a
/// deterministic wobble of its angle noise), and a UAV 12 m up, 46 m out, that it sees in 18
/// scans in a row (1.7 s): too short to stand against the reflector by the rules.
fn reflector_and_glimpse() -> Vec<Detection> {
    let mut d = Vec::new();
    for k in 0..100 {
        let kf = k as f64;
        let (r, a) = (
            60.0 + 0.3 * (kf * 2.3).sin(),
            std::f64::consts::PI + 0.1 + 0.026 * (kf * 1.7).sin(),
        );
        d.push(det(
            at(k),
            Point::new(r * a.cos(), r * a.sin(), 3.0 + 1.5 * (kf * 0.9).cos()),
            Sensor::Radar,
            0.5,
            1,
        ));
    }
    for k in 40..58 {
        let s = (k - 40) as f64 * 0.1;
        d.push(det(
            Timestamp::from_micros(at(k).micros() + 20_000),
            Point::new(-45.0 + 4.0 * s, 20.0, 12.0),
            Sensor::Radar,
            0.5,
            1,
        ));
    }
    d.sort_by_key(|x| x.t);
    d
}

/// A judge that only weighs the mean height (column 8), by `w` per metre above 9 m.
fn height_judge(w: f64) -> TrackJudge {
    common::one_column_judge(8, w, 9.0)
}

#[test]
fn where_the_rules_pick_nothing_only_a_sure_judge_picks() {
    let cfg = PipelineConfig::method(Method::Full);
    let dets = reflector_and_glimpse();
    // The rules: the reflector is the only candidate, and it is no pick.
    let (tracks, by_rules) = track_stage_judged(&dets, &cfg, |_| true, None).unwrap();
    assert!(by_rules.is_none(), "{:?}", by_rules.map(|s| s.track_ids));
    let high = |id: &mmuav_track::TrackId| {
        tracks
            .iter()
            .find(|t| t.id() == *id)
            .and_then(|t| t.mean_hit_position())
            .is_some_and(|p| p.z > 8.0)
    };
    // A judge sure of the glimpse, in the air, picks it.
    let judge = height_judge(1.0);
    let judging = Judging {
        judge: &judge,
        span: detection_span(&dets).unwrap(),
        veto: mmuav_pipeline::config::JUDGE_VETO,
    };
    let (_, by_judge) = track_stage_judged(&dets, &cfg, |_| true, Some(judging)).unwrap();
    let by_judge = by_judge.expect("a sure judge picks");
    assert!(
        by_judge.track_ids.iter().all(high),
        "{:?}",
        by_judge.track_ids
    );
    // One that is not sure (0.57 at 12 m) leaves no pick.
    let unsure = height_judge(0.1);
    let judging = Judging {
        judge: &unsure,
        ..judging
    };
    let (_, none) = track_stage_judged(&dets, &cfg, |_| true, Some(judging)).unwrap();
    assert!(none.is_none());
}

/// `mmuav train --method judge`: the judge alone, refitted on a new split's tracks as the
/// built-in models make them, from both passes (the classifier's and the last resort's),
/// deterministically; it finds the UAV's tracks likelier than the others on its own split.
#[test]
fn a_judge_refitted_alone_learns_from_both_passes_of_the_models_it_joins() {
    use mmuav_pipeline::train::{train_judge_only, TrainOptions};
    let dir = tempfile::tempdir().unwrap();
    let cfg = mmuav_sim::SimConfig {
        train: 8,
        val: 0,
        test: 0,
        seconds: 6.0,
        pad: false,
        seed: 21,
        camera: mmuav_sim::config::CameraSimConfig {
            enabled: false,
            ..Default::default()
        },
        ..mmuav_sim::SimConfig::default()
    };
    mmuav_sim::write_dataset(&cfg, dir.path(), &|_| {}).unwrap();
    let seqs = mmuav_io::Dataset::open(&dir.path().join("train"))
        .unwrap()
        .sequences;
    let models = mmuav_pipeline::PipelineModels::embedded().unwrap();
    let opts = TrainOptions::default();
    let (judge, rep) = train_judge_only(&seqs, &models, &opts, &|_| {}).unwrap();
    assert_eq!(judge.samples, rep.tracks);
    assert_eq!(judge.positives, rep.uav_tracks);
    assert!(rep.uav_tracks > 0 && rep.uav_tracks < rep.tracks, "{rep:?}");
    assert!(
        rep.last_resort_tracks > 0 && rep.last_resort_tracks < rep.tracks,
        "{rep:?}"
    );
    assert!(rep.sequences_with_uav >= 6, "{rep:?}");
    assert!(
        rep.sequences_picked_right * 10 >= rep.sequences_with_uav * 8,
        "{rep:?}"
    );
    assert!(judge.train_accuracy > 0.8, "{rep:?}");
    let (again, _) = train_judge_only(&seqs, &models, &opts, &|_| {}).unwrap();
    assert_eq!(judge, again);
}
