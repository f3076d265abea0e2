//! Candidates and keyframes: where the UAV may be in which frame, and the few frames a
//! sequence's vote reads.
//!
//! The report ran a zero-shot detector on every image and kept the k most confident
//! "airplane" boxes. Here the main source is the pose pipeline's own 3-D track: projected into
//! the fisheye at the frame's time ([`track_candidates`]), it says where the UAV is and how far,
//! so a frame is worth reading when the UAV spans many pixels there. Image detectors (the
//! built-in spotter, a user's ONNX model) add candidates for frames without a track.
//! [`select`] keeps the top k by confidence, spread in time so that one close pass does not
//! fill every slot.

use mmuav_camera::{Rig, Roi};
use mmuav_core::{Point, Timestamp};
use serde::{Deserialize, Serialize};

/// Where a candidate came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Source {
    /// The 3-D track projected into the view.
    Track,
    /// The built-in image spotter.
    Spotter,
    /// A user-supplied ONNX detector.
    Onnx,
}

/// A region of one frame that may show the UAV.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Index of the frame in the sequence's image stream.
    pub frame: usize,
    pub t: Timestamp,
    /// Index of the view (camera) in the rig.
    pub view: usize,
    pub roi: Roi,
    /// Higher is better; comparable within one source.
    pub confidence: f64,
    /// Distance from the camera, where known (track candidates).
    pub range_m: Option<f64>,
    /// The object's expected span in pixels, where known (track candidates).
    pub span_px: Option<f64>,
    pub source: Source,
}

/// How track candidates are framed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Framing {
    /// The object's size to frame, metres: the largest airframe with its rotors plus the
    /// track's position error.
    pub size_m: f64,
    /// The box's side over the object's span.
    pub context: f64,
    /// Smallest box side, pixels.
    pub min_side: f64,
    /// Candidates whose object (of `size_m`) spans fewer pixels are not worth reading: 36 px,
    /// i.e. a UAV within ~10 m at 300 px/rad, as the report found only UAVs that close
    /// classifiable (on a development split it lifted the vote from 5 to 7 of 12 sequences,
    /// crops of far UAVs being a few pixels of noise).
    pub min_span_px: f64,
    /// Candidates farther off the view's axis than this, degrees, are left out: low over the
    /// horizon the UAV is squeezed against the rim and hidden behind the skyline (trees,
    /// roofs), and the report found only UAVs near the image centre.
    #[serde(default = "default_off_axis")]
    pub max_off_axis_deg: f64,
    /// Where no frame of a sequence reaches `min_span_px`, frames down to this span are read
    /// instead (a UAV within ~17 m): a few blurred pixels of airframe still tell more than
    /// the prior's guess, which is all such a sequence would otherwise get.
    #[serde(default = "default_far_span")]
    pub far_min_span_px: f64,
    /// ... and frames up to this far off the axis, degrees: a UAV that stays low over the
    /// rim is squeezed and often behind the skyline, but where it is all a sequence shows,
    /// a few crops of it tell more than the prior.
    #[serde(default = "default_far_off_axis")]
    pub far_max_off_axis_deg: f64,
}

fn default_far_off_axis() -> f64 {
    80.0
}

fn default_off_axis() -> f64 {
    65.0
}

fn default_far_span() -> f64 {
    20.0
}

impl Framing {
    /// The same framing, reading frames down to `far_min_span_px` and out to
    /// `far_max_off_axis_deg`.
    pub fn far(&self) -> Framing {
        Framing {
            min_span_px: self.far_min_span_px.min(self.min_span_px),
            max_off_axis_deg: self.far_max_off_axis_deg.max(self.max_off_axis_deg),
            ..*self
        }
    }
}

impl Default for Framing {
    fn default() -> Self {
        Framing {
            size_m: 1.2,
            context: 1.5,
            min_side: 16.0,
            min_span_px: 36.0,
            max_off_axis_deg: default_off_axis(),
            far_min_span_px: default_far_span(),
            far_max_off_axis_deg: default_far_off_axis(),
        }
    }
}

/// One candidate per frame from a 3-D track: the view that sees the track's position nearest
/// its axis, the box of [`Framing`] around it, and as the confidence the object's span in
/// pixels times the cosine of its angle off the axis (overhead, the UAV is seen against open
/// sky and undistorted). `position_at` gives the track's position at a time (`None` where there is no
/// track).
pub fn track_candidates(
    rig: &Rig,
    frame_times: &[Timestamp],
    position_at: impl Fn(Timestamp) -> Option<Point>,
    framing: &Framing,
) -> Vec<Candidate> {
    let mut out = Vec::new();
    for (frame, &t) in frame_times.iter().enumerate() {
        let Some(p) = position_at(t) else {
            continue;
        };
        let Some((view, _)) = rig.best_view(&p) else {
            continue;
        };
        let cam = &rig.cameras[view];
        let v = cam.extrinsics.to_camera(&p);
        let off_axis = v.x.hypot(v.y).atan2(v.z);
        if off_axis.to_degrees() > framing.max_off_axis_deg {
            continue;
        }
        let Some(span) = cam.pixels_across(&p, framing.size_m) else {
            continue;
        };
        if span < framing.min_span_px {
            continue;
        }
        let Some(roi) = cam.roi(&p, framing.size_m, framing.context, framing.min_side) else {
            continue;
        };
        out.push(Candidate {
            frame,
            t,
            view,
            roi,
            confidence: span * off_axis.cos(),
            range_m: Some(cam.range(&p)),
            span_px: Some(span),
            source: Source::Track,
        });
    }
    out
}

/// The top `k` candidates by confidence with at least `min_gap_us` between any two chosen
/// ones (ties: the earlier frame), in time order.
pub fn select(cands: &[Candidate], k: usize, min_gap_us: i64) -> Vec<Candidate> {
    let mut order: Vec<&Candidate> = cands.iter().collect();
    order.sort_by(|a, b| {
        b.confidence
            .total_cmp(&a.confidence)
            .then(a.t.cmp(&b.t))
            .then(a.view.cmp(&b.view))
    });
    let mut chosen: Vec<Candidate> = Vec::new();
    for c in order {
        if chosen.len() >= k {
            break;
        }
        let apart = chosen
            .iter()
            .all(|s| s.t.abs_diff(c.t) >= min_gap_us.unsigned_abs());
        if apart {
            chosen.push(c.clone());
        }
    }
    chosen.sort_by(|a, b| a.t.cmp(&b.t).then(a.view.cmp(&b.view)));
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ts(ms: i64) -> Timestamp {
        Timestamp::from_micros(ms * 1000)
    }

    #[test]
    fn nearer_passes_are_more_confident_and_unseen_ones_are_left_out() {
        let rig = Rig::mmaud_default();
        let times: Vec<Timestamp> = (0..4).map(|i| ts(i * 100)).collect();
        // Above the rig at 5, 10 and 40 m, then below the horizon.
        let at = |t: Timestamp| {
            let z = [5.3, 10.3, 40.3, -2.0][(t.micros() / 100_000) as usize];
            Some(Point::new(0.0, 0.0, z))
        };
        // By default a UAV is worth a crop nearer than 10 m (where the 1.2 m frame spans
        // 2·atan(0.06)·300 = 35.96 px, just under 36): 10 and 40 m are left out.
        let near = track_candidates(&rig, &times, at, &Framing::default());
        assert_eq!(near.iter().map(|c| c.frame).collect::<Vec<_>>(), vec![0]);
        // The far framing (20 px) reads 10 m too (35 px) but not 40 m (9 px).
        let far = track_candidates(&rig, &times, at, &Framing::default().far());
        assert_eq!(far.iter().map(|c| c.frame).collect::<Vec<_>>(), vec![0, 1]);
        let wide = Framing {
            min_span_px: 6.0,
            ..Framing::default()
        };
        let c = track_candidates(&rig, &times, at, &wide);
        // 40 m: 1.2 m spans 9 px (> 6): kept; below the horizon: none.
        assert_eq!(c.iter().map(|c| c.frame).collect::<Vec<_>>(), vec![0, 1, 2]);
        assert!(c[0].confidence > c[1].confidence && c[1].confidence > c[2].confidence);
        // 1.2 m at 5 m: 0.24 rad, 72 px at 300 px/rad; box 1.5x.
        assert!((c[0].confidence - 72.0).abs() < 1.0, "{}", c[0].confidence);
        assert!(
            (f64::from(c[0].roi.w) - 108.0).abs() <= 1.0,
            "{:?}",
            c[0].roi
        );
        assert!((c[0].range_m.unwrap() - 5.0).abs() < 0.01);
    }

    #[test]
    fn low_over_the_horizon_is_left_out() {
        let rig = Rig::mmaud_default();
        let times = [ts(0), ts(100)];
        // 5 m out: 60 degrees up (30 off axis), then 15 degrees up (75 off axis).
        let at = |t: Timestamp| {
            let up = if t.micros() == 0 { 60f64 } else { 15.0 }.to_radians();
            Some(Point::new(5.0 * up.cos(), 0.0, 0.3 + 5.0 * up.sin()))
        };
        let c = track_candidates(&rig, &times, at, &Framing::default());
        assert_eq!(c.iter().map(|c| c.frame).collect::<Vec<_>>(), vec![0]);
        let wide = Framing {
            max_off_axis_deg: 80.0,
            ..Framing::default()
        };
        assert_eq!(track_candidates(&rig, &times, at, &wide).len(), 2);
    }

    #[test]
    fn selection_spreads_in_time() {
        let cand = |ms: i64, conf: f64| Candidate {
            frame: ms as usize,
            t: ts(ms),
            view: 0,
            roi: Roi {
                x: 0,
                y: 0,
                w: 8,
                h: 8,
            },
            confidence: conf,
            range_m: None,
            span_px: None,
            source: Source::Spotter,
        };
        let all = vec![
            cand(0, 0.5),
            cand(100, 0.9),
            cand(130, 0.95),
            cand(160, 0.8),
            cand(900, 0.6),
        ];
        let ms =
            |k: Vec<Candidate>| -> Vec<i64> { k.iter().map(|c| c.t.micros() / 1000).collect() };
        // 130 first; 100 and 160 are within 100 ms of it; then 900, then 0 (130 ms away).
        assert_eq!(ms(select(&all, 3, 100_000)), vec![0, 130, 900]);
        // With 200 ms apart, 0 is too near 130 as well.
        assert_eq!(ms(select(&all, 3, 200_000)), vec![130, 900]);
        assert_eq!(select(&all, 10, 0).len(), 5);
        assert!(select(&[], 3, 0).is_empty());
    }
}
