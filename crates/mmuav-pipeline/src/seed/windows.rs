//! Step 2 of the public code: Mid-360 windows, DBSCAN, the 9 raw features per frame, the LSTM.
//!
//! The frames are cut into non-overlapping windows of [`WINDOW_FRAMES`]; one more window of the
//! last [`WINDOW_FRAMES`] frames follows, and its output replaces that of the earlier windows on
//! the frames they share. A sequence of fewer frames has no window. Each window's points are
//! clustered with DBSCAN (eps 2 m, 10 points, scikit-learn's definition of a core point; border
//! points go to their lowest-index core neighbour's cluster, where scikit-learn gives them to
//! the cluster that reached them first: the two differ only for a point on the edge of two
//! clusters); per cluster and per frame of the window that has any point, 9 features: mean,
//! population standard deviation and range of x, y, z of the cluster's points in that frame,
//! zeros where it has none. The LSTM decides per cluster; the points of UAV clusters are the
//! frame's output.
//!
//! The public code stops with an error on a window where DBSCAN finds no cluster
//! (`np.stack` of nothing); here such a window simply has no UAV points.

use std::ops::Range;

use mmuav_core::{Point, Stamped, Vec3};
use mmuav_detect::{Clustering, Dbscan};
use mmuav_learn::seed::{SeedLstm, SEED_INPUT};

use crate::PipelineError;

/// Frames per window.
pub const WINDOW_FRAMES: usize = 20;
/// DBSCAN radius of the windows at run time, metres.
pub const WINDOW_EPS_M: f64 = 2.0;
/// DBSCAN points of the windows (the point itself included).
pub const WINDOW_MIN_POINTS: usize = 10;

/// The windows of `n` frames: non-overlapping runs of [`WINDOW_FRAMES`], then the last
/// [`WINDOW_FRAMES`] (empty below that many frames).
pub fn windows(n: usize) -> Vec<Range<usize>> {
    let mut out: Vec<Range<usize>> = (0..n / WINDOW_FRAMES)
        .map(|k| k * WINDOW_FRAMES..(k + 1) * WINDOW_FRAMES)
        .collect();
    if n >= WINDOW_FRAMES {
        out.push(n - WINDOW_FRAMES..n);
    }
    out
}

/// The points of one window, stacked frame after frame, with each point's frame.
#[derive(Debug, Clone, Default)]
pub struct WindowPoints {
    pub points: Vec<Point>,
    /// Frame of each point, relative to the window's first (0-based).
    pub frame: Vec<usize>,
    /// The window's frames that have any point, ascending (the time steps of the features).
    pub present: Vec<usize>,
}

impl WindowPoints {
    /// Stacks `frames` (a window's).
    pub fn stack(frames: &[Stamped<Vec<Point>>]) -> Self {
        let mut w = WindowPoints::default();
        for (i, f) in frames.iter().enumerate() {
            if !f.value.is_empty() {
                w.present.push(i);
            }
            w.points.extend_from_slice(&f.value);
            w.frame.extend(std::iter::repeat_n(i, f.value.len()));
        }
        w
    }
}

/// One cluster of a window: its member points (indices into [`WindowPoints::points`]) and its
/// feature sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowCluster {
    pub members: Vec<usize>,
    /// One row per present frame: mean, std, range of x, y, z.
    pub features: Vec<[f32; SEED_INPUT]>,
    /// The cluster's mean in each present frame where it has points.
    pub means: Vec<Option<Point>>,
}

/// The 9 features of some points: mean, population standard deviation, range per axis
/// (computed in f64, as numpy, then rounded to f32 as `torch.tensor(..., float32)`).
fn features_of(points: &[Point]) -> ([f32; SEED_INPUT], Point) {
    let n = points.len() as f64;
    let mean = points.iter().fold(Vec3::zeros(), |a, p| a + p.coords) / n;
    let mut var = Vec3::zeros();
    let mut lo = Vec3::repeat(f64::INFINITY);
    let mut hi = Vec3::repeat(f64::NEG_INFINITY);
    for p in points {
        let d = p.coords - mean;
        var += d.component_mul(&d);
        lo = lo.inf(&p.coords);
        hi = hi.sup(&p.coords);
    }
    let sd = (var / n).map(f64::sqrt);
    let range = hi - lo;
    let mut f = [0f32; SEED_INPUT];
    for a in 0..3 {
        f[a] = mean[a] as f32;
        f[3 + a] = sd[a] as f32;
        f[6 + a] = range[a] as f32;
    }
    (f, Point::from(mean))
}

/// The clusters of a window's points under `clustering`, with their feature sequences.
pub fn clusters(w: &WindowPoints, clustering: &Clustering) -> Vec<WindowCluster> {
    let mut out = Vec::with_capacity(clustering.n_clusters);
    let mut buf: Vec<Point> = Vec::new();
    for members in clustering.members() {
        let mut features = Vec::with_capacity(w.present.len());
        let mut means = Vec::with_capacity(w.present.len());
        for &fr in &w.present {
            buf.clear();
            buf.extend(members.iter().filter(|&&i| w.frame[i] == fr).map(|&i| w.points[i]));
            if buf.is_empty() {
                features.push([0f32; SEED_INPUT]);
                means.push(None);
            } else {
                let (f, m) = features_of(&buf);
                features.push(f);
                means.push(Some(m));
            }
        }
        out.push(WindowCluster {
            members,
            features,
            means,
        });
    }
    out
}

/// What the Mid-360 step kept and how much it worked.
#[derive(Debug, Clone, Default)]
pub struct Mid360Output {
    /// Per input frame: the UAV clusters' points, `None` for a frame no window covered.
    pub frames: Vec<Option<Vec<Point>>>,
    pub windows: usize,
    pub clusters: usize,
    pub uav_clusters: usize,
}

/// The Mid-360 step over a sequence's frames.
pub fn uav_points(
    frames: &[Stamped<Vec<Point>>],
    model: &SeedLstm,
) -> Result<Mid360Output, PipelineError> {
    let mut out = Mid360Output {
        frames: vec![None; frames.len()],
        ..Default::default()
    };
    let mut dbscan = Dbscan::new(WINDOW_EPS_M, WINDOW_MIN_POINTS)?;
    let mut clustering = Clustering::default();
    for range in windows(frames.len()) {
        let Some(win) = frames.get(range.clone()) else {
            continue;
        };
        let w = WindowPoints::stack(win);
        if w.points.is_empty() {
            continue;
        }
        out.windows += 1;
        dbscan.run_into(&w.points, &mut clustering);
        let mut kept: Vec<Vec<Point>> = vec![Vec::new(); win.len()];
        for c in clusters(&w, &clustering) {
            out.clusters += 1;
            if model.is_uav(&c.features) {
                out.uav_clusters += 1;
                for &i in &c.members {
                    kept[w.frame[i]].push(w.points[i]);
                }
            }
        }
        for (slot, pts) in out.frames[range].iter_mut().zip(kept) {
            *slot = Some(pts);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_tile_then_take_the_tail() {
        assert!(windows(19).is_empty());
        assert_eq!(windows(20), vec![0..20, 0..20]);
        assert_eq!(windows(45), vec![0..20, 20..40, 25..45]);
    }

    #[test]
    fn features_are_mean_population_std_and_range() {
        let pts = [Point::new(0.0, 1.0, 2.0), Point::new(2.0, 1.0, 6.0)];
        let (f, m) = features_of(&pts);
        assert_eq!(m, Point::new(1.0, 1.0, 4.0));
        assert_eq!(f, [1.0, 1.0, 4.0, 1.0, 0.0, 2.0, 2.0, 0.0, 4.0]);
    }
}
