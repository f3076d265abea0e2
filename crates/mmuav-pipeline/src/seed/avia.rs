//! Step 1 of the public code: the Livox Avia frames thinned by farthest-point sampling.
//!
//! A frame of more than [`AVIA_MAX_POINTS`] points (padding already dropped by the loader) is
//! cut to that many by farthest-point sampling; nothing else is filtered, so far background
//! returns stay. The public code starts the sampling at a random point; here it starts at the
//! frame's first point, so the result is deterministic. Distances are squared Euclidean; a
//! point's distance to the sample is its smallest so far (strictly smaller replaces it), and
//! the next sample is the first point of largest distance (`np.argmax`).

use mmuav_core::{Point, Stamped};

/// Points an Avia frame keeps at most.
pub const AVIA_MAX_POINTS: usize = 100;

/// Farthest-point sampling of `points` down to `n`, starting at the first point; the points
/// in the order they were picked. Fewer than `n` points come back unchanged (in order).
pub fn farthest_point_sample(points: &[Point], n: usize) -> Vec<Point> {
    if points.len() <= n {
        return points.to_vec();
    }
    // The public code starts every distance at 1e10 (m²), not infinity.
    let mut distance = vec![1e10; points.len()];
    let mut out = Vec::with_capacity(n);
    let mut farthest = 0usize;
    for _ in 0..n {
        let c = points[farthest];
        out.push(c);
        let mut best = (0usize, f64::NEG_INFINITY);
        for (i, (p, d)) in points.iter().zip(distance.iter_mut()).enumerate() {
            let dist = (p - c).norm_squared();
            if dist < *d {
                *d = dist;
            }
            if *d > best.1 {
                best = (i, *d);
            }
        }
        farthest = best.0;
    }
    out
}

/// Every Avia frame thinned to at most [`AVIA_MAX_POINTS`] points.
pub fn thin(frames: &[Stamped<Vec<Point>>]) -> Vec<Stamped<Vec<Point>>> {
    frames
        .iter()
        .map(|f| Stamped::new(f.t, farthest_point_sample(&f.value, AVIA_MAX_POINTS)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_the_extremes_of_a_line_first() {
        let pts: Vec<Point> = (0..10).map(|i| Point::new(i as f64, 0.0, 0.0)).collect();
        let s = farthest_point_sample(&pts, 3);
        // From x = 0 the farthest is x = 9, then the point farthest from both: x = 4 (the
        // first of the two at distance 4.5² rounded down, 4 and 5 being 16 and 16 away).
        assert_eq!(s, vec![pts[0], pts[9], pts[4]]);
        assert_eq!(farthest_point_sample(&pts[..2], 3), pts[..2].to_vec());
    }
}
