//! The sensors of the rig. Each one is a module implementing [`PointSensor`]: its clock and
//! how it turns the world at one tick into a frame. [`run`] drives any of them over a
//! sequence (frames in parallel, each with its own random stream). A new modality (images)
//! is one more module and one more field of [`crate::SimSequence`].

pub mod avia;
pub mod lidar;
pub mod mid360;
pub mod radar;

use crate::clock::{self, ClockSpec};
use crate::seed;
use crate::world::World;
use mmuav_core::{Modality, Point, Timestamp};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// One message of a point sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub t: Timestamp,
    /// The real points (never exactly (0,0,0)).
    pub points: Vec<Point>,
    /// Row of each point in the zero-padded array (strictly increasing, < `rows`).
    pub slots: Vec<u32>,
    /// Rows of the padded array the real driver writes (points.len() where there is none).
    pub rows: usize,
    /// How many of `points` are returns from the UAV (the sensor knows what each ray or
    /// detection hit; ghosts, clutter and spurious returns are not counted). Not written to
    /// disk: the simulator uses it to measure how well the UAV is observed.
    pub uav_points: usize,
}

impl Frame {
    /// The array as written: row-major xyz and its shape. With `pad`, points sit at their
    /// slots among exact zero rows; without, only the points. An empty frame without rows is
    /// `(0,)` when `empty_flat` (the radar's convention), `(0, 3)` otherwise.
    pub fn to_array(&self, pad: bool, empty_flat: bool) -> (Vec<f64>, Vec<usize>) {
        if pad && self.rows > self.points.len() {
            let mut data = vec![0.0; self.rows * 3];
            for (p, &s) in self.points.iter().zip(&self.slots) {
                let i = s as usize * 3;
                if let Some(row) = data.get_mut(i..i + 3) {
                    row.copy_from_slice(&[p.x, p.y, p.z]);
                }
            }
            return (data, vec![self.rows, 3]);
        }
        if self.points.is_empty() {
            return (Vec::new(), if empty_flat { vec![0] } else { vec![0, 3] });
        }
        let data = self.points.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
        (data, vec![self.points.len(), 3])
    }
}

/// A point-cloud sensor.
pub trait PointSensor: Sync {
    /// The folder it writes.
    fn modality(&self) -> Modality;
    /// Its clock.
    fn clock(&self) -> ClockSpec;
    /// One frame at tick `t` (the `rng` is this frame's own stream).
    fn frame(&self, world: &World, t: Timestamp, rng: &mut ChaCha8Rng) -> Frame;
    /// Sequential post-processing over all frames (e.g. stale repeats), with its own stream.
    fn finish(&self, frames: Vec<Frame>, _rng: &mut ChaCha8Rng) -> Vec<Frame> {
        frames
    }
}

/// When one sensor ticks over a sequence, and the random stream of its frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// The sensor's stream seed within the sequence (keyed by its modality).
    pub stream: u64,
    /// The frame stamps.
    pub ticks: Vec<Timestamp>,
}

impl Schedule {
    /// The schedule of `sensor` in the sequence with seed `sequence_seed`.
    pub fn of<S: PointSensor>(
        sensor: &S,
        world: &World,
        sequence_seed: u64,
        duration_us: i64,
    ) -> Self {
        let stream = seed::stream_seed(sequence_seed, sensor.modality().short());
        let mut clock_rng = seed::rng(seed::stream_seed(stream, "clock"));
        let ticks = clock::ticks(world.start, duration_us, &sensor.clock(), &mut clock_rng);
        Self { stream, ticks }
    }

    /// The random stream of frame `k`.
    pub fn frame_rng(&self, k: usize) -> ChaCha8Rng {
        seed::frame_rng(self.stream, k)
    }

    /// Frame `k` exactly as [`run`] simulates it before [`PointSensor::finish`] (`None` past
    /// the last tick).
    pub fn frame<S: PointSensor>(&self, sensor: &S, world: &World, k: usize) -> Option<Frame> {
        let t = *self.ticks.get(k)?;
        Some(sensor.frame(world, t, &mut self.frame_rng(k)))
    }
}

/// [`run`], taking the frames in `known` (by index) as already simulated: they must be
/// exactly the frames `run` would make before [`PointSensor::finish`] (same sensor, world and
/// seed), e.g. those of the observability check.
pub(crate) fn run_reusing<S: PointSensor>(
    sensor: &S,
    world: &World,
    sequence_seed: u64,
    duration_us: i64,
    mut known: Vec<Option<Frame>>,
) -> Vec<Frame> {
    let sched = Schedule::of(sensor, world, sequence_seed, duration_us);
    known.resize(sched.ticks.len(), None);
    let frames: Vec<Frame> = sched
        .ticks
        .par_iter()
        .zip(known.into_par_iter())
        .enumerate()
        .map(|(k, (&t, f))| {
            f.filter(|f| f.t == t)
                .unwrap_or_else(|| sensor.frame(world, t, &mut sched.frame_rng(k)))
        })
        .collect();
    sensor.finish(
        frames,
        &mut seed::rng(seed::stream_seed(sched.stream, "finish")),
    )
}

/// Runs `sensor` over the sequence: ticks its clock and simulates every frame.
pub fn run<S: PointSensor>(
    sensor: &S,
    world: &World,
    sequence_seed: u64,
    duration_us: i64,
) -> Vec<Frame> {
    let sched = Schedule::of(sensor, world, sequence_seed, duration_us);
    let frames: Vec<Frame> = sched
        .ticks
        .par_iter()
        .enumerate()
        .map(|(k, &t)| sensor.frame(world, t, &mut sched.frame_rng(k)))
        .collect();
    sensor.finish(
        frames,
        &mut seed::rng(seed::stream_seed(sched.stream, "finish")),
    )
}
