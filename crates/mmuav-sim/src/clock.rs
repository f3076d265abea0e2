//! Sensor clocks: every stream ticks at its own nominal period from its own offset, with a
//! small per-tick jitter, like the ROS stamps of the real rig (lidar .600227, .700287, ...).
//! All times are integer microseconds.

use mmuav_core::Timestamp;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// How one stream ticks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockSpec {
    /// Nominal period, microseconds.
    pub period_us: i64,
    /// Range of the stream's offset from the sequence start, microseconds (drawn uniformly).
    pub offset_us: (i64, i64),
    /// Per-tick jitter, microseconds (1 sigma, Gaussian, clamped to a quarter period).
    pub jitter_us: f64,
}

/// Mid-360: 10 Hz, stamps jitter by ~0.1 ms.
pub const MID360_CLOCK: ClockSpec = ClockSpec {
    period_us: 100_000,
    offset_us: (2_000, 40_000),
    jitter_us: 80.0,
};
/// Avia: 10 Hz, stamps jitter by ~0.5 ms.
pub const AVIA_CLOCK: ClockSpec = ClockSpec {
    period_us: 100_000,
    offset_us: (2_000, 40_000),
    jitter_us: 450.0,
};
/// Radar: ~15 Hz.
pub const RADAR_CLOCK: ClockSpec = ClockSpec {
    period_us: 66_667,
    offset_us: (2_000, 40_000),
    jitter_us: 330.0,
};
/// Total station ground truth: ~10 Hz, ~1 ms jitter.
pub const TRUTH_CLOCK: ClockSpec = ClockSpec {
    period_us: 100_000,
    offset_us: (0, 20_000),
    jitter_us: 1_000.0,
};

/// The fisheye camera at `hz` frames per second (the real one runs at ~30 Hz; the simulator
/// defaults to 10 Hz, [`crate::config::CameraSimConfig::hz`]): its own offset, stamps
/// jittering by ~0.5 ms. `hz` is clamped to (0, 60].
pub fn camera_clock(hz: f64) -> ClockSpec {
    let hz = if hz.is_finite() {
        hz.clamp(0.1, crate::config::MAX_IMAGE_HZ)
    } else {
        10.0
    };
    ClockSpec {
        period_us: (1e6 / hz).round() as i64,
        offset_us: (2_000, 40_000),
        jitter_us: 500.0,
    }
}

/// The ticks of one stream within `[start, start + duration_us)` (strictly increasing).
pub fn ticks<R: Rng>(
    start: Timestamp,
    duration_us: i64,
    spec: &ClockSpec,
    rng: &mut R,
) -> Vec<Timestamp> {
    if duration_us <= 0 {
        return Vec::new();
    }
    let period = spec.period_us.max(1);
    let (lo, hi) = spec.offset_us;
    let offset = if hi > lo {
        rng.random_range(lo..hi)
    } else {
        lo
    };
    let max_jitter = (period / 4) as f64;
    let sigma = if spec.jitter_us.is_finite() {
        spec.jitter_us
    } else {
        0.0
    };
    let mut out = Vec::new();
    let mut k: i64 = 0;
    loop {
        let nominal = offset + k * period;
        if nominal >= duration_us {
            break;
        }
        let z: f64 = StandardNormal.sample(rng);
        let jitter = (z * sigma).clamp(-max_jitter, max_jitter).round() as i64;
        let rel = (nominal + jitter).clamp(0, duration_us - 1);
        let t = start.offset(rel);
        if out.last().is_none_or(|&last: &Timestamp| t > last) {
            out.push(t);
        }
        k += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_increasing_with_nominal_rate() {
        let mut r = crate::seed::rng(3);
        let t0 = Timestamp::from_micros(1_706_255_621_000_000);
        let ts = ticks(t0, 10_000_000, &RADAR_CLOCK, &mut r);
        assert!((148..=151).contains(&ts.len()), "{}", ts.len());
        for w in ts.windows(2) {
            let d = w[1].since(w[0]);
            assert!((60_000..73_000).contains(&d), "{d}");
        }
        assert!(ts[0] >= t0 && *ts.last().unwrap() < t0.offset(10_000_000));
    }

    #[test]
    fn camera_clock_follows_its_rate() {
        assert_eq!(camera_clock(10.0).period_us, 100_000);
        assert_eq!(camera_clock(30.0).period_us, 33_333);
        assert_eq!(camera_clock(f64::NAN).period_us, 100_000);
        let mut r = crate::seed::rng(4);
        let t0 = Timestamp::from_micros(1_706_255_621_000_000);
        let ts = ticks(t0, 2_000_000, &camera_clock(5.0), &mut r);
        assert!((9..=10).contains(&ts.len()), "{}", ts.len());
    }
}
