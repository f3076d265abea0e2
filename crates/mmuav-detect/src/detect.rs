//! The detection stage for one sequence: both lidars and the radar to time-sorted candidates.
//!
//! The Mid-360 is processed first: its background model also estimates the ground, which the
//! Avia (it sees only sky) and the radar (ghost removal) then share, as all sensors share one
//! metric frame.

use std::time::Instant;

use mmuav_core::{Point, Sensor, Stamped};
use serde::{Deserialize, Serialize};

use crate::background::GroundMap;
use crate::error::DetectError;
use crate::radar::{radar_candidates, RadarConfig, RadarStats};
use crate::window::{Candidate, WindowClusterer, WindowConfig, WindowStats};

/// Settings of the whole detection stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DetectConfig {
    pub mid360: WindowConfig,
    pub avia: WindowConfig,
    /// `None` ignores the radar.
    pub radar: Option<RadarConfig>,
    /// Give the Mid-360's ground to the Avia and the radar.
    pub share_ground: bool,
}

impl Default for DetectConfig {
    fn default() -> Self {
        Self {
            mid360: WindowConfig::mid360(),
            avia: WindowConfig::avia(),
            radar: Some(RadarConfig::default()),
            share_ground: true,
        }
    }
}

impl DetectConfig {
    /// The original code: both lidars with [`WindowConfig::original`], no radar.
    pub fn original() -> Self {
        Self {
            mid360: WindowConfig::original(),
            avia: WindowConfig::original(),
            radar: None,
            share_ground: false,
        }
    }
}

/// Counts and timings of one run.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DetectStats {
    pub mid360: WindowStats,
    pub avia: WindowStats,
    pub radar: RadarStats,
    /// Wall time of each sensor's part (background model included), microseconds.
    pub mid360_us: u64,
    pub avia_us: u64,
    pub radar_us: u64,
}

/// All candidates of a sequence, time-sorted (ties: Mid-360, Avia, radar; then as produced).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Detections {
    pub candidates: Vec<Candidate>,
    pub stats: DetectStats,
    /// The ground the Mid-360's background model estimated (`None` without Mid-360 frames or
    /// with the estimate off).
    pub ground: Option<GroundMap>,
}

/// Runs the detection stage on one sequence's three point sensors (each's frames ascending in
/// time; any may be empty).
pub fn detect_candidates(
    mid360: &[Stamped<Vec<Point>>],
    avia: &[Stamped<Vec<Point>>],
    radar: &[Stamped<Vec<Point>>],
    cfg: &DetectConfig,
) -> Result<Detections, DetectError> {
    let mut stats = DetectStats::default();
    let mut candidates = Vec::new();

    let clock = Instant::now();
    let mut wc = WindowClusterer::new(cfg.mid360.clone())?;
    let (c, s, bg) = wc.background_and_run(mid360, Sensor::Lidar360, None)?;
    candidates.extend(c);
    stats.mid360 = s;
    stats.mid360_us = elapsed_us(clock);
    let estimated: Option<GroundMap> = bg.as_ref().and_then(|b| b.ground().cloned());
    let ground = estimated.as_ref().filter(|_| cfg.share_ground);

    let clock = Instant::now();
    let mut wc = WindowClusterer::new(cfg.avia.clone())?;
    let (c, s, _) = wc.background_and_run(avia, Sensor::Avia, ground)?;
    candidates.extend(c);
    stats.avia = s;
    stats.avia_us = elapsed_us(clock);

    if let Some(rc) = &cfg.radar {
        let clock = Instant::now();
        let (c, s) = radar_candidates(radar, rc, ground)?;
        candidates.extend(c);
        stats.radar = s;
        stats.radar_us = elapsed_us(clock);
    }

    // Stable: ties keep sensor order, then production order.
    candidates.sort_by_key(|c| c.t);
    Ok(Detections {
        candidates,
        stats,
        ground: estimated,
    })
}

fn elapsed_us(since: Instant) -> u64 {
    u64::try_from(since.elapsed().as_micros()).unwrap_or(u64::MAX)
}
