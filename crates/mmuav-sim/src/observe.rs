//! How well the sensors observe the UAV over a sequence, measured from the simulated returns
//! themselves (every frame knows how many of its points are UAV returns,
//! [`Frame::uav_points`]).
//!
//! A ground-truth time `t` is *observed* when at least one sensor has enough UAV returns in
//! its frames stamped within ±[`WINDOW_US`] of `t`: [`MIN_MID360`] points for the Mid-360,
//! [`MIN_AVIA`] for the Avia, [`MIN_RADAR`] detections for the radar. The *observed fraction*
//! of a sequence is the fraction of its ground-truth times that are observed.
//!
//! [`check`] decides whether a sequence reaches a minimum observed fraction (or computes the
//! fraction) without simulating the whole sequence, exactly: the radar is cheap and runs in
//! full; an Avia frame runs only where the UAV's bounding sphere reaches into its cone; a
//! Mid-360 frame runs only where some ray of its real pattern meets the UAV (found by casting
//! that pattern against the UAV alone) and a nearby ground-truth time is still undecided. A
//! frame that does not run has no UAV return (or cannot change the outcome), so the result
//! agrees with [`observed_fraction`] of the full simulation. It stops as soon as the outcome
//! is known.

use crate::sensors::{avia::Avia, mid360::Mid360, radar::Radar, Frame, Schedule};
use crate::world::World;
use mmuav_core::Timestamp;
use rayon::prelude::*;

/// Half-width of the window around a ground-truth time, microseconds.
pub const WINDOW_US: i64 = 150_000;
/// UAV points the Mid-360 needs within the window.
pub const MIN_MID360: usize = 2;
/// UAV points the Avia needs within the window.
pub const MIN_AVIA: usize = 1;
/// UAV detections the radar needs within the window.
pub const MIN_RADAR: usize = 1;

/// UAV returns of one sensor's frames: (stamp, count), sorted by stamp.
pub type UavCounts = Vec<(Timestamp, usize)>;

/// The (stamp, UAV points) of `frames`, sorted by stamp.
pub fn uav_counts(frames: &[Frame]) -> UavCounts {
    let mut v: UavCounts = frames.iter().map(|f| (f.t, f.uav_points)).collect();
    v.sort_by_key(|c| c.0);
    v
}

/// UAV returns in the frames stamped within ±[`WINDOW_US`] of `t` (`counts` sorted).
pub fn returns_near(counts: &[(Timestamp, usize)], t: Timestamp) -> usize {
    let lo = counts.partition_point(|c| c.0 < t.offset(-WINDOW_US));
    let hi = counts.partition_point(|c| c.0 <= t.offset(WINDOW_US));
    counts
        .get(lo..hi)
        .map_or(0, |w| w.iter().map(|c| c.1).sum())
}

/// Which of `truth` (ground-truth times) are observed, given each sensor's sorted counts and
/// the returns it needs.
pub fn observed_mask(truth: &[Timestamp], sensors: &[(&[(Timestamp, usize)], usize)]) -> Vec<bool> {
    truth
        .iter()
        .map(|&t| {
            sensors
                .iter()
                .any(|(c, k)| returns_near(c, t) >= (*k).max(1))
        })
        .collect()
}

/// Fraction of `true` in `mask` (1 for an empty one: nothing to observe).
pub fn fraction(mask: &[bool]) -> f64 {
    if mask.is_empty() {
        return 1.0;
    }
    mask.iter().filter(|&&b| b).count() as f64 / mask.len() as f64
}

/// The observed fraction of a sequence from its frames (see the module docs).
pub fn observed_fraction(
    truth: &[Timestamp],
    lidar_360: &[Frame],
    avia: &[Frame],
    radar: &[Frame],
) -> f64 {
    let (l, a, r) = (uav_counts(lidar_360), uav_counts(avia), uav_counts(radar));
    fraction(&observed_mask(
        truth,
        &[(&l, MIN_MID360), (&a, MIN_AVIA), (&r, MIN_RADAR)],
    ))
}

/// What [`check`] found out about one sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// Whether the observed fraction reaches the minimum asked for (always, without one).
    pub passes: bool,
    /// Bounds on the observed fraction (equal when it was computed exactly).
    pub lower: f64,
    pub upper: f64,
    /// The frames the check ran, exactly as [`crate::sensors::run`] makes them: the radar's
    /// (all, after [`crate::sensors::PointSensor::finish`]), and some of the Avia's and the
    /// Mid-360's (by frame index, `None` where it did not run).
    pub radar: Vec<Frame>,
    pub avia: Vec<Option<Frame>>,
    pub lidar_360: Vec<Option<Frame>>,
}

/// Smallest number of observed times out of `total` that reaches `min` (`total + 1` when
/// none does).
fn needed(total: usize, min: f64) -> usize {
    (0..=total)
        .find(|&n| n as f64 / total.max(1) as f64 >= min)
        .unwrap_or(total + 1)
}

/// Checks whether the sequence `world` / `seed` / `duration_us` observed by these sensors has
/// an observed fraction of at least `min` (`None`: computes it exactly; the bounds are then
/// equal). Deterministic, and cheap where it can decide early (see the module docs); its
/// decision and exact fraction agree with [`observed_fraction`] of the full simulation.
pub fn check(
    world: &World,
    seed: u64,
    duration_us: i64,
    truth: &[Timestamp],
    sensors: (&Mid360, &Avia, &Radar),
    min: Option<f64>,
) -> Check {
    let (mid, avia, radar) = sensors;
    let tally = Tally::new(truth.len(), min);

    // The radar in full, the Avia where the UAV may be in view.
    let radar_frames = crate::sensors::run(radar, world, seed, duration_us);
    let r = uav_counts(&radar_frames);
    let (avia_frames, a) = avia_in_view(avia, world, seed, duration_us);
    let seen = observed_mask(truth, &[(&a, MIN_AVIA), (&r, MIN_RADAR)]);
    let mut observed = seen.iter().filter(|&&b| b).count();
    let open: Vec<Timestamp> = truth
        .iter()
        .zip(&seen)
        .filter(|(_, &s)| !s)
        .map(|(&t, _)| t)
        .collect();
    let mut lidar = Mid360Frames::new(mid, world, Schedule::of(mid, world, seed, duration_us));
    let finish = |lo: usize, hi: usize, lidar: Mid360Frames| {
        tally.check(lo, hi, radar_frames, avia_frames, lidar.frames)
    };
    let mut hi = observed + open.len();
    if open.is_empty() || tally.decided(observed, hi) {
        return finish(observed, hi, lidar);
    }

    // The open times the Mid-360 may still observe, by its ray bounds.
    let bound = lidar.ray_bounds(&open);
    let possible: Vec<Timestamp> = open
        .iter()
        .copied()
        .filter(|&t| returns_near(&bound, t) >= MIN_MID360)
        .collect();
    hi = observed + possible.len();
    if tally.decided(observed, hi) {
        return finish(observed, hi, lidar);
    }
    // Settle the possible times in order, running the frames each one needs.
    for &t in &possible {
        if lidar.returns_near(t, &bound) >= MIN_MID360 {
            observed += 1;
        } else {
            hi -= 1;
        }
        if tally.decided(observed, hi) {
            break;
        }
    }
    finish(observed, hi, lidar)
}

/// Observed times counted against a minimum: `total` times, `need` of them to pass.
struct Tally {
    total: usize,
    need: Option<usize>,
}

impl Tally {
    fn new(total: usize, min: Option<f64>) -> Self {
        Self {
            total,
            need: min.map(|m| needed(total, m)),
        }
    }

    /// Whether `lo..=hi` observed times settle the outcome (always undecided without a minimum).
    fn decided(&self, lo: usize, hi: usize) -> bool {
        self.need.is_some_and(|n| lo >= n || hi < n)
    }

    fn fraction(&self, n: usize) -> f64 {
        if self.total == 0 {
            1.0
        } else {
            n as f64 / self.total as f64
        }
    }

    /// The [`Check`] of `lo..=hi` observed times and the frames run.
    fn check(
        &self,
        lo: usize,
        hi: usize,
        radar: Vec<Frame>,
        avia: Vec<Option<Frame>>,
        lidar_360: Vec<Option<Frame>>,
    ) -> Check {
        Check {
            passes: self.need.is_none_or(|n| lo >= n),
            lower: self.fraction(lo),
            upper: self.fraction(hi),
            radar,
            avia,
            lidar_360,
        }
    }
}

/// The Avia frames where the UAV may be in view (by frame index, `None` elsewhere) and the
/// UAV returns of every frame (none where it did not run).
fn avia_in_view(
    avia: &Avia,
    world: &World,
    seed: u64,
    duration_us: i64,
) -> (Vec<Option<Frame>>, UavCounts) {
    let sched = Schedule::of(avia, world, seed, duration_us);
    let frames: Vec<Option<Frame>> = sched
        .ticks
        .par_iter()
        .enumerate()
        .map(|(k, &t)| {
            avia.uav_may_be_in_view(world, t)
                .then(|| sched.frame(avia, world, k))
                .flatten()
        })
        .collect();
    let counts: UavCounts = sched
        .ticks
        .iter()
        .zip(&frames)
        .map(|(&t, f)| (t, f.as_ref().map_or(0, |f| f.uav_points)))
        .collect();
    (frames, counts)
}

/// The Mid-360 frames of one check, run on demand.
struct Mid360Frames<'a> {
    mid: &'a Mid360,
    world: &'a World,
    sched: Schedule,
    /// By frame index: the frames run (`None` where not).
    frames: Vec<Option<Frame>>,
    /// By frame index: the UAV returns of the frames run.
    counts: Vec<Option<usize>>,
}

impl<'a> Mid360Frames<'a> {
    fn new(mid: &'a Mid360, world: &'a World, sched: Schedule) -> Self {
        let n = sched.ticks.len();
        Self {
            mid,
            world,
            sched,
            frames: vec![None; n],
            counts: vec![None; n],
        }
    }

    /// Upper bounds of each frame's UAV returns (rays of the real pattern that meet the UAV),
    /// only for frames near an `open` time (sorted); 0 elsewhere.
    fn ray_bounds(&self, open: &[Timestamp]) -> UavCounts {
        let near_open = |t: Timestamp| {
            let lo = open.partition_point(|&o| o < t.offset(-WINDOW_US));
            open.get(lo).is_some_and(|&o| o <= t.offset(WINDOW_US))
        };
        self.sched
            .ticks
            .par_iter()
            .enumerate()
            .map(|(k, &t)| {
                let n = if near_open(t) {
                    self.mid
                        .uav_ray_bound(self.world, t, &mut self.sched.frame_rng(k))
                } else {
                    0
                };
                (t, n)
            })
            .collect()
    }

    /// The UAV returns in the frames within ±[`WINDOW_US`] of `t`, running those not run yet
    /// that `bound` does not rule out.
    fn returns_near(&mut self, t: Timestamp, bound: &UavCounts) -> usize {
        let ticks = &self.sched.ticks;
        let k0 = ticks.partition_point(|&f| f < t.offset(-WINDOW_US));
        let k1 = ticks.partition_point(|&f| f <= t.offset(WINDOW_US));
        let todo: Vec<usize> = (k0..k1)
            .filter(|&k| {
                self.counts.get(k).is_some_and(Option::is_none)
                    && bound.get(k).is_some_and(|b| b.1 > 0)
            })
            .collect();
        let fresh: Vec<(usize, Option<Frame>)> = todo
            .into_par_iter()
            .map(|k| (k, self.sched.frame(self.mid, self.world, k)))
            .collect();
        for (k, f) in fresh {
            if let (Some(c), Some(slot)) = (self.counts.get_mut(k), self.frames.get_mut(k)) {
                *c = Some(f.as_ref().map_or(0, |f| f.uav_points));
                *slot = f;
            } else {
                debug_assert!(false, "frame {k} of {}", self.frames.len());
            }
        }
        (k0..k1)
            .map(|k| self.counts.get(k).copied().flatten().unwrap_or(0))
            .sum()
    }
}

/// The observed fraction the sequence would have, computed exactly by [`check`].
pub fn check_world(
    world: &World,
    seed: u64,
    duration_us: i64,
    truth: &[Timestamp],
    sensors: (&Mid360, &Avia, &Radar),
) -> f64 {
    check(world, seed, duration_us, truth, sensors, None).lower
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_sums_and_thresholds() {
        let t0 = Timestamp::from_micros(1_000_000);
        let c: UavCounts = (0..10)
            .map(|k| (t0.offset(k * 100_000), k as usize % 2))
            .collect();
        // Frames at 0.4 (0), 0.5 (1), 0.6 (0) s around t = 0.5 s.
        assert_eq!(returns_near(&c, t0.offset(500_000)), 1);
        // 0.25 .. 0.55 s: frames 0.3 (1), 0.4 (0), 0.5 (1).
        assert_eq!(returns_near(&c, t0.offset(400_000)), 2);
        let truth = [t0.offset(400_000), t0.offset(-1_000_000)];
        assert_eq!(observed_mask(&truth, &[(&c, 2)]), [true, false]);
        assert_eq!(fraction(&[true, false]), 0.5);
        assert_eq!(fraction(&[]), 1.0);
    }
}
