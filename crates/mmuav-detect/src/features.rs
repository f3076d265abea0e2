//! Per-frame feature sequences of a cluster followed through a window of frames.
//!
//! A [`ClusterSeq`] holds, for each frame of a window, the cluster's points in that frame
//! (possibly none). [`ClusterSeq::features`] turns it into one fixed-length feature row per
//! frame. The first nine columns are the original code's (mean, standard deviation and extent
//! of x, y, z); the rest are the report's motion and geometry cues: point count, range and
//! elevation of the centre, and the centre's velocity.

use mmuav_core::{Point, Timestamp, Vec3};

/// Length of one feature row.
pub const N_FEATURES: usize = 15;
/// The original code's features: the first nine columns.
pub const N_ORIGINAL_FEATURES: usize = 9;

/// One feature row: `[mean x,y,z, std x,y,z, extent x,y,z, ln(1+count), range, elevation,
/// velocity x,y,z]`. Frames without points are all zeros (count 0 marks them).
pub type FrameFeatures = [f32; N_FEATURES];

/// A cluster's points, frame by frame, over a window.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ClusterSeq {
    /// Frame times, ascending.
    pub times: Vec<Timestamp>,
    /// Points of the cluster in each frame (same length as `times`).
    pub frames: Vec<Vec<Point>>,
}

impl ClusterSeq {
    pub fn len(&self) -> usize {
        self.times.len().min(self.frames.len())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// All points of all frames.
    pub fn all_points(&self) -> impl Iterator<Item = &Point> {
        self.frames.iter().flatten()
    }

    /// Mean of all points, if any.
    pub fn centroid(&self) -> Option<Point> {
        mean(self.all_points())
    }

    /// The frames in reverse order, with times mirrored about the window so that they stay
    /// ascending (time-reversal augmentation: the motion runs backwards).
    pub fn reversed(&self) -> ClusterSeq {
        let n = self.len();
        let (Some(first), Some(last)) = (self.times.first(), self.times.get(n.wrapping_sub(1)))
        else {
            return self.clone();
        };
        let span = last.since(*first);
        let times = self.times[..n]
            .iter()
            .rev()
            .map(|t| first.offset(span - t.since(*first)))
            .collect();
        let frames = self.frames[..n].iter().rev().cloned().collect();
        ClusterSeq { times, frames }
    }

    /// Rotated by `angle` radians about the vertical axis through the rig.
    pub fn rotated_z(&self, angle: f64) -> ClusterSeq {
        let (s, c) = angle.sin_cos();
        let frames = self
            .frames
            .iter()
            .map(|f| {
                f.iter()
                    .map(|p| Point::new(c * p.x - s * p.y, s * p.x + c * p.y, p.z))
                    .collect()
            })
            .collect();
        ClusterSeq {
            times: self.times.clone(),
            frames,
        }
    }

    /// With the points of frames whose `keep` flag is false removed (frame dropout). The
    /// frames themselves stay, empty, so the sequence keeps its length and timing.
    pub fn with_dropped(&self, keep: &[bool]) -> ClusterSeq {
        let frames = self
            .frames
            .iter()
            .enumerate()
            .map(|(i, f)| {
                if keep.get(i).copied().unwrap_or(true) {
                    f.clone()
                } else {
                    Vec::new()
                }
            })
            .collect();
        ClusterSeq {
            times: self.times.clone(),
            frames,
        }
    }

    /// One feature row per frame.
    pub fn features(&self) -> Vec<FrameFeatures> {
        let mut rows = Vec::with_capacity(self.len());
        let mut last: Option<(Timestamp, Point)> = None;
        for (t, pts) in self.times.iter().zip(&self.frames) {
            let mut row = [0f32; N_FEATURES];
            if let Some(m) = mean(pts.iter()) {
                let n = pts.len() as f64;
                let mut var = Vec3::zeros();
                let mut lo = m.coords;
                let mut hi = m.coords;
                for p in pts {
                    let d = p.coords - m.coords;
                    var += d.component_mul(&d);
                    lo = lo.inf(&p.coords);
                    hi = hi.sup(&p.coords);
                }
                let sd = (var / n).map(f64::sqrt);
                let ext = hi - lo;
                let horiz = m.x.hypot(m.y);
                let range = m.coords.norm();
                let vel = match last {
                    Some((t0, p0)) if *t > t0 => (m - p0) / t.secs_since(t0),
                    _ => Vec3::zeros(),
                };
                let vals = [
                    m.x,
                    m.y,
                    m.z,
                    sd.x,
                    sd.y,
                    sd.z,
                    ext.x,
                    ext.y,
                    ext.z,
                    n.ln_1p(),
                    range,
                    m.z.atan2(horiz),
                    vel.x,
                    vel.y,
                    vel.z,
                ];
                for (r, v) in row.iter_mut().zip(vals) {
                    *r = v as f32;
                }
                last = Some((*t, m));
            }
            rows.push(row);
        }
        rows
    }
}

/// Mean of a set of points, `None` when empty.
pub fn mean<'a>(points: impl Iterator<Item = &'a Point>) -> Option<Point> {
    let mut sum = Vec3::zeros();
    let mut n = 0usize;
    for p in points {
        sum += p.coords;
        n += 1;
    }
    (n > 0).then(|| Point::from(sum / n as f64))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seq() -> ClusterSeq {
        ClusterSeq {
            times: vec![
                Timestamp::from_micros(0),
                Timestamp::from_micros(100_000),
                Timestamp::from_micros(300_000),
            ],
            frames: vec![
                vec![Point::new(1.0, 0.0, 2.0), Point::new(3.0, 0.0, 2.0)],
                vec![],
                vec![Point::new(2.0, 2.0, 2.0)],
            ],
        }
    }

    #[test]
    fn features_by_hand() {
        let f = seq().features();
        assert_eq!(f.len(), 3);
        // frame 0: mean (2,0,2), std x = 1, extent x = 2, count 2
        assert_eq!(&f[0][..9], &[2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0]);
        assert!((f[0][9] - 3f32.ln()).abs() < 1e-6);
        assert!((f[0][10] - 8f32.sqrt()).abs() < 1e-6);
        assert!((f[0][11] - std::f32::consts::FRAC_PI_4).abs() < 1e-6);
        assert_eq!(&f[0][12..], &[0.0, 0.0, 0.0]);
        assert!(f[1].iter().all(|v| *v == 0.0));
        // frame 2: moved (0,2,0) over 0.3 s since the last non-empty frame
        assert!((f[2][13] - 2.0 / 0.3).abs() < 1e-4);
        assert_eq!(f[2][12], 0.0);
    }

    #[test]
    fn reversal_keeps_times_ascending() {
        let r = seq().reversed();
        assert_eq!(
            r.times.iter().map(|t| t.micros()).collect::<Vec<_>>(),
            vec![0, 200_000, 300_000]
        );
        assert_eq!(r.frames[0], vec![Point::new(2.0, 2.0, 2.0)]);
        assert_eq!(r.reversed(), seq());
    }

    #[test]
    fn rotation_and_dropout() {
        let r = seq().rotated_z(std::f64::consts::FRAC_PI_2);
        let p = r.frames[0][0];
        assert!((p.x - 0.0).abs() < 1e-12 && (p.y - 1.0).abs() < 1e-12 && p.z == 2.0);
        let d = seq().with_dropped(&[true, true, false]);
        assert!(d.frames[2].is_empty());
        assert_eq!(d.len(), 3);
    }
}
