//! The hostile "identical dense frames" input (one frame of 20,064 uniform random points,
//! repeated, as static scenery repeats): thousands of candidates a frame. The pipeline keeps
//! at most `MAX_CANDIDATES_PER_FRAME` of each sensor's frame for scoring and tracking, so
//! that the cost is bounded by the number of frames, and says so in the result.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use std::collections::BTreeMap;

use mmuav_core::{Point, Stamped, Timestamp};
use mmuav_detect::detect_candidates;
use mmuav_pipeline::run::{detect_and_score, run_loaded, MAX_CANDIDATES_PER_FRAME};
use mmuav_pipeline::sensors::SensorData;
use mmuav_pipeline::{PipelineConfig, PipelineModels};

/// `copies` Mid-360 frames, 10 Hz, each the same 20,064 points uniform in x, y in ±50 m and
/// z in 0..50 m (a fixed generator).
fn repeated_dense_frames(copies: usize) -> Vec<Stamped<Vec<Point>>> {
    let mut state: u64 = 12;
    let mut unit = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let frame: Vec<Point> = (0..20_064)
        .map(|_| Point::new(unit() * 100.0 - 50.0, unit() * 100.0 - 50.0, unit() * 50.0))
        .collect();
    (0..copies)
        .map(|i| {
            Stamped::new(
                Timestamp::from_micros(1_706_255_621_600_227 + i as i64 * 100_000),
                frame.clone(),
            )
        })
        .collect()
}

fn data(copies: usize) -> SensorData {
    SensorData {
        mid360: repeated_dense_frames(copies),
        avia: Vec::new(),
        radar: Vec::new(),
        notes: Default::default(),
    }
}

fn per_frame<'a>(ts: impl Iterator<Item = &'a Timestamp>) -> BTreeMap<Timestamp, usize> {
    let mut m = BTreeMap::new();
    for t in ts {
        *m.entry(*t).or_default() += 1;
    }
    m
}

#[test]
fn dense_repeated_frames_are_capped_and_the_cap_is_reported() {
    let cfg = PipelineConfig::method(mmuav_pipeline::Method::Full);
    let models = PipelineModels::embedded().unwrap();
    for copies in [8, 12] {
        let d = data(copies);
        // Uncapped, the detector finds far more than the cap in a frame.
        let raw = detect_candidates(&d.mid360, &d.avia, &d.radar, &cfg.detect).unwrap();
        let raw_frames = per_frame(raw.candidates.iter().map(|c| &c.t));
        let over: Vec<usize> = raw_frames
            .values()
            .filter(|n| **n > MAX_CANDIDATES_PER_FRAME)
            .map(|n| n - MAX_CANDIDATES_PER_FRAME)
            .collect();
        assert!(
            !over.is_empty(),
            "the fixture must exceed the cap: {raw_frames:?}"
        );

        let s = detect_and_score(&d, &cfg, &models).unwrap();
        let kept = per_frame(s.scored.detections.iter().map(|d| &d.t));
        assert!(
            kept.values().all(|n| *n <= MAX_CANDIDATES_PER_FRAME),
            "{kept:?}"
        );
        // Every frame the detector had keeps min(found, cap): cost bounded by frames × cap.
        for (t, n) in &raw_frames {
            assert_eq!(
                kept.get(t).copied().unwrap_or(0),
                (*n).min(MAX_CANDIDATES_PER_FRAME)
            );
        }
        let cap = s.cap.expect("the cap is reported");
        assert_eq!(cap.frames, over.len() as u64);
        assert_eq!(cap.dropped, over.iter().sum::<usize>() as u64);
        assert_eq!(cap.max_per_frame, MAX_CANDIDATES_PER_FRAME);
        assert!(s.scored.detections.len() <= copies * MAX_CANDIDATES_PER_FRAME);

        // The whole run finishes and carries the report.
        let queries: Vec<Timestamp> = d.mid360.iter().map(|f| f.t).collect();
        let r = run_loaded("dense", &d, &queries, &cfg, &models).unwrap();
        assert_eq!(r.candidate_cap, Some(cap));
        assert_eq!(r.positions.len(), copies);
        assert!(r
            .positions
            .iter()
            .all(|p| p.coords.iter().all(|v| v.is_finite())));
    }
}

#[test]
fn the_cap_is_not_reported_in_the_trace_where_it_was_not_hit() {
    let r = mmuav_pipeline::run::SequenceResult {
        name: "a".into(),
        queries: Vec::new(),
        positions: Vec::new(),
        class: None,
        detections: Vec::new(),
        used: Vec::new(),
        track: Vec::new(),
        fallback: None,
        timings: Default::default(),
        lidar_type: None,
        type_stage: None,
        candidate_cap: None,
    };
    let json = serde_json::to_string(&r).unwrap();
    assert!(!json.contains("candidate_cap"), "{json}");
}
