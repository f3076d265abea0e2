//! Many worlds: the places and sensor set-ups the rig may meet, as named presets and as ranges
//! that each sequence draws its own world from (domain randomisation).
//!
//! A world is a set of values of the [`KNOBS`]: radar clutter (density, how far it reaches,
//! far ghosts, fixed reflectors, multipath ghosts), the radar's detection probability, noise,
//! empty and stale messages, the lidars' UAV return rate, static returns inside the Avia's
//! cone, the density of the surroundings, moving clutter, take-off near the rig, sequences
//! that start mid-flight, agile flights, sensor dropouts and the lidar bias. Each knob is one
//! field of [`SimConfig`]; the table names it once, with its unit.
//!
//! - [`Preset`]: named worlds (`mmuav simulate --world NAME`); [`Preset::Default`] is the
//!   simulator's own defaults, calibrated against the real sample.
//! - [`WorldRanges`]: a `[lo, hi]` per knob; with [`WorldSpec::ranges`] set, every sequence
//!   draws each knob uniformly from its range, from its own seed (`--world random` uses
//!   [`WorldRanges::training`]).
//! - [`WorldRanges::outside`] lists the knobs of a configuration that lie outside the ranges:
//!   the cross-world benchmark tests on worlds whose parameters its training never saw.

use std::collections::BTreeMap;

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::config::SimConfig;

/// One parameter of a world: a number in [`SimConfig`].
#[derive(Clone, Copy)]
pub struct Knob {
    /// Its name in presets, ranges and `world.json`.
    pub name: &'static str,
    /// What it is, with its unit.
    pub doc: &'static str,
    read: fn(&SimConfig) -> f64,
    field: fn(&mut SimConfig) -> &mut f64,
}

impl Knob {
    /// Its value in `cfg`.
    pub fn get(&self, cfg: &SimConfig) -> f64 {
        (self.read)(cfg)
    }

    /// Sets it in `cfg`.
    pub fn set(&self, cfg: &mut SimConfig, v: f64) {
        *(self.field)(cfg) = v;
    }
}

impl std::fmt::Debug for Knob {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

macro_rules! knob {
    ($name:literal, $doc:literal, |$c:ident| $place:expr) => {
        Knob {
            name: $name,
            doc: $doc,
            read: |$c: &SimConfig| $place,
            field: |$c: &mut SimConfig| &mut $place,
        }
    };
}

/// Every parameter a world sets.
pub const KNOBS: &[Knob] = &[
    knob!(
        "radar_clutter_per_frame",
        "false radar points per frame (Poisson mean)",
        |c| c.clutter.radar_false_per_frame
    ),
    knob!(
        "radar_clutter_max_m",
        "farthest false radar point, m",
        |c| c.clutter.radar_false_max_m
    ),
    knob!(
        "radar_far_ghosts_per_frame",
        "radar ghosts beyond 150 m per frame (Poisson mean)",
        |c| c.clutter.radar_far_ghosts_per_frame
    ),
    knob!(
        "radar_reflectors",
        "fixed radar reflectors in view per sequence (Poisson mean)",
        |c| c.clutter.radar_reflectors
    ),
    knob!(
        "radar_multipath_prob",
        "probability of a ground multipath ghost with a UAV detection",
        |c| c.clutter.radar_ghost_prob
    ),
    knob!(
        "radar_pd_scale",
        "scale of the radar's UAV detection probability",
        |c| c.radar.pd_scale
    ),
    knob!(
        "radar_empty_prob",
        "probability that a radar message is empty",
        |c| c.radar.empty_prob
    ),
    knob!(
        "radar_repeat_prob",
        "probability that a radar message repeats the previous one",
        |c| c.radar.repeat_prob
    ),
    knob!(
        "radar_range_sigma_m",
        "radar range noise, m (1 sigma)",
        |c| c.radar.range_sigma_m
    ),
    knob!(
        "radar_angle_sigma_deg",
        "radar angle noise, degrees (1 sigma)",
        |c| c.radar.angle_sigma_deg
    ),
    knob!(
        "lidar_uav_reflect",
        "probability that a lidar ray on the UAV returns",
        |c| c.lidar_uav_reflect
    ),
    knob!(
        "lidar_bias_scale",
        "scale of the lidar's systematic bias on the UAV",
        |c| c.lidar_bias_scale
    ),
    knob!(
        "avia_statics",
        "static objects inside the Avia's cone per sequence (Poisson mean)",
        |c| c.clutter.avia_statics
    ),
    knob!(
        "avia_spurious_prob",
        "probability of an Avia frame with spurious far returns",
        |c| c.clutter.avia_spurious_prob
    ),
    knob!(
        "scene_density",
        "scale of the buildings, low objects and trees around the rig",
        |c| c.scene_density
    ),
    knob!("walkers", "pedestrians per sequence (Poisson mean)", |c| c
        .clutter
        .walkers),
    knob!("cars", "cars per sequence (Poisson mean)", |c| c
        .clutter
        .cars),
    knob!("birds", "birds per sequence (Poisson mean)", |c| c
        .clutter
        .birds),
    knob!(
        "takeoff_near_rig_prob",
        "probability of a take-off 1.5-4 m from the rig",
        |c| c.flights.takeoff_near_rig_prob
    ),
    knob!(
        "mid_flight_prob",
        "probability that a sequence starts mid-flight",
        |c| c.flights.mid_flight_prob
    ),
    knob!(
        "agile_prob",
        "probability of an agile flight (stop-and-go, sharp turns, climbs)",
        |c| c.flights.agile_prob
    ),
    knob!(
        "dropout_prob",
        "probability of a dropout per sensor and sequence",
        |c| c.dropouts.prob
    ),
];

/// The knob called `name`.
pub fn knob(name: &str) -> Option<&'static Knob> {
    KNOBS.iter().find(|k| k.name == name)
}

/// The named worlds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// The simulator's defaults: the real sample's surroundings, sparse radar clutter, a UAV
    /// that is observed most of the time.
    Default,
    /// Dense radar clutter spread over 0–80 m (about five false points a frame, few empty or
    /// stale messages), static returns in the Avia's cone 18–26 m out, take-off near the rig:
    /// the shape of an independently written generator's data.
    DenseRadar,
    /// Built-up surroundings: more buildings and trees, walkers and cars, fixed radar
    /// reflectors, multipath ghosts.
    Urban,
    /// Poor sensors: a weak radar with more noise and empty messages, a dark UAV the lidars
    /// rarely see, dropouts.
    Degraded,
    /// Agile flights that start mid-flight or take off next to the rig.
    Agile,
    /// Far from every training range at once: dense, far-reaching radar clutter with
    /// reflectors, a weak radar, a dark UAV, static returns above the rig, agile flights,
    /// take-off next to the rig and dropouts. Used in development (its failures were
    /// studied); kept out of training.
    Unseen,
    /// A coast: open ground with few buildings, many birds, far-reaching radar clutter with
    /// strong multipath over water, stale radar messages, a stronger lidar bias and more
    /// spurious Avia returns; take-off next to the rig and mid-flight starts. Added for the
    /// acceptance of issue 9 and never used in development or training.
    Coast,
    /// An airfield: flat open ground, hangars and fences as strong radar reflectors, service
    /// vehicles, flocks of birds over the grass, a radar with coarse range and strong
    /// multipath off the tarmac, agile flights that often start mid-flight. Added for the
    /// acceptance of issue 9 in stop 19, after its development; never used in development or
    /// training.
    Airfield,
    /// A harbour: stacked containers and sheds, cranes as radar reflectors and as static
    /// returns above the rig, ship radar clutter far out over water with multipath, gulls,
    /// trucks, a UAV with a dark finish, more empty radar frames and sensor dropouts, flights
    /// that often start mid-flight. Added for the acceptance of issue 9 in stop 20, defined
    /// before anything ran on it; never used in development or training.
    Harbour,
    /// A forest clearing: dense trees all round, branches and tree tops inside the Avia's cone,
    /// foliage that gives the radar many false returns and dims its view of the UAV, birds in
    /// the canopy, few people and no cars, flights that often take off next to the rig and
    /// fly agile paths between the trees. Added for the acceptance of issue 9 in stop 21,
    /// defined before anything ran on it; never used in development or training.
    Forest,
    /// A motorway verge: open ground with few buildings, dense traffic, gantries and signs
    /// as radar reflectors, multipath off the road surface, a radar with coarse range, flights
    /// that often start mid-flight, and sensor dropouts from the traffic's vibration. Added
    /// for the acceptance of issue 9 in stop 21, after `forest`'s measurement, defined before
    /// anything ran on it; never used in development or training.
    Motorway,
    /// Farmland: open fields with a few barns, tractors and farm vehicles, flocks of birds
    /// over the crops, radar clutter from the moving crops out to 150 m and a radar that
    /// sees the UAV less often and with a wider angle error, a matte UAV the lidars see
    /// less, flights that often take off next to the rig. Added for the acceptance of issue 9
    /// in stop 22, after `motorway`'s measurement, defined before anything ran on it; never
    /// used in development or training.
    Farmland,
    /// A quarry: steep rock faces all round (dense structure, ledges inside the Avia's cone),
    /// dump trucks and a few workers, rock faces and machinery as radar reflectors with strong
    /// multipath, a radar with coarse range and more empty frames in the dust, sensor
    /// dropouts from blasting and heavy machinery, flights that often take off next to the
    /// rig. Added for the acceptance of issue 9 in stop 22, after `farmland`'s measurement
    /// and the changes it led to, defined before anything ran on it; never used in
    /// development or training.
    Quarry,
    /// A rooftop in a city centre: the rig on a roof among taller buildings, antennas, masts
    /// and roof structures inside the Avia's cone, glass facades that give the Avia spurious
    /// far returns, pigeons in numbers, busy streets below, towers as radar reflectors with
    /// strong multipath and far ghosts off the facades, a radar link under load that often
    /// repeats stale messages, flights that often start mid-flight. Added for the acceptance
    /// of issue 9 in stop 23, after the judge's refit, defined before anything ran on it;
    /// never used in development or training.
    Rooftop,
}

impl Preset {
    pub const ALL: [Preset; 14] = [
        Preset::Default,
        Preset::DenseRadar,
        Preset::Urban,
        Preset::Degraded,
        Preset::Agile,
        Preset::Unseen,
        Preset::Coast,
        Preset::Airfield,
        Preset::Harbour,
        Preset::Forest,
        Preset::Motorway,
        Preset::Farmland,
        Preset::Quarry,
        Preset::Rooftop,
    ];

    /// Its name on the command line and in `world.json`.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Default => "default",
            Preset::DenseRadar => "dense-radar",
            Preset::Urban => "urban",
            Preset::Degraded => "degraded",
            Preset::Agile => "agile",
            Preset::Unseen => "unseen",
            Preset::Coast => "coast",
            Preset::Airfield => "airfield",
            Preset::Harbour => "harbour",
            Preset::Forest => "forest",
            Preset::Motorway => "motorway",
            Preset::Farmland => "farmland",
            Preset::Quarry => "quarry",
            Preset::Rooftop => "rooftop",
        }
    }

    /// The preset called `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The knobs it sets (the rest keep the defaults).
    pub fn values(self) -> &'static [(&'static str, f64)] {
        match self {
            Preset::Default => &[],
            Preset::DenseRadar => &[
                ("radar_clutter_per_frame", 5.0),
                ("radar_clutter_max_m", 80.0),
                ("radar_repeat_prob", 0.05),
                ("avia_statics", 2.0),
                ("takeoff_near_rig_prob", 0.8),
                ("mid_flight_prob", 0.2),
            ],
            Preset::Urban => &[
                ("scene_density", 1.6),
                ("walkers", 6.0),
                ("cars", 3.0),
                ("birds", 3.0),
                ("radar_reflectors", 4.0),
                ("radar_multipath_prob", 0.35),
                ("radar_far_ghosts_per_frame", 0.5),
                ("radar_clutter_per_frame", 1.5),
            ],
            Preset::Degraded => &[
                ("radar_pd_scale", 0.6),
                ("radar_range_sigma_m", 0.6),
                ("radar_angle_sigma_deg", 3.0),
                ("radar_empty_prob", 0.2),
                ("lidar_uav_reflect", 0.35),
                ("dropout_prob", 0.4),
            ],
            Preset::Agile => &[
                ("agile_prob", 0.7),
                ("mid_flight_prob", 0.5),
                ("takeoff_near_rig_prob", 0.5),
            ],
            Preset::Unseen => &[
                ("radar_clutter_per_frame", 7.0),
                ("radar_clutter_max_m", 120.0),
                ("radar_reflectors", 5.0),
                ("radar_far_ghosts_per_frame", 1.0),
                ("radar_pd_scale", 0.55),
                ("radar_repeat_prob", 0.1),
                ("lidar_uav_reflect", 0.38),
                ("avia_statics", 3.0),
                ("walkers", 5.0),
                ("agile_prob", 0.6),
                ("takeoff_near_rig_prob", 0.6),
                ("mid_flight_prob", 0.55),
                ("dropout_prob", 0.3),
            ],
            Preset::Airfield => &[
                ("scene_density", 0.5),
                ("walkers", 1.0),
                ("cars", 3.0),
                ("birds", 4.5),
                ("radar_reflectors", 4.0),
                ("radar_clutter_per_frame", 2.0),
                ("radar_clutter_max_m", 300.0),
                ("radar_multipath_prob", 0.4),
                ("radar_range_sigma_m", 0.7),
                ("radar_angle_sigma_deg", 2.0),
                ("radar_pd_scale", 0.9),
                ("lidar_uav_reflect", 0.6),
                ("avia_statics", 0.5),
                ("agile_prob", 0.5),
                ("mid_flight_prob", 0.5),
                ("takeoff_near_rig_prob", 0.2),
                ("dropout_prob", 0.1),
            ],
            Preset::Harbour => &[
                ("scene_density", 1.8),
                ("walkers", 2.0),
                ("cars", 2.5),
                ("birds", 5.0),
                ("radar_reflectors", 5.0),
                ("radar_clutter_per_frame", 2.5),
                ("radar_clutter_max_m", 400.0),
                ("radar_multipath_prob", 0.45),
                ("radar_empty_prob", 0.25),
                ("lidar_uav_reflect", 0.28),
                ("avia_statics", 2.5),
                ("mid_flight_prob", 0.45),
                ("takeoff_near_rig_prob", 0.1),
                ("agile_prob", 0.3),
                ("dropout_prob", 0.22),
            ],
            Preset::Motorway => &[
                ("scene_density", 0.6),
                ("walkers", 1.0),
                ("cars", 5.0),
                ("birds", 1.0),
                ("radar_reflectors", 3.5),
                ("radar_clutter_per_frame", 2.5),
                ("radar_clutter_max_m", 200.0),
                ("radar_multipath_prob", 0.35),
                ("radar_range_sigma_m", 0.6),
                ("radar_angle_sigma_deg", 1.8),
                ("radar_empty_prob", 0.05),
                ("radar_repeat_prob", 0.3),
                ("avia_statics", 1.0),
                ("lidar_uav_reflect", 0.6),
                ("takeoff_near_rig_prob", 0.2),
                ("mid_flight_prob", 0.5),
                ("agile_prob", 0.3),
                ("dropout_prob", 0.25),
            ],
            Preset::Farmland => &[
                ("scene_density", 0.5),
                ("walkers", 1.0),
                ("cars", 2.5),
                ("birds", 5.0),
                ("radar_reflectors", 1.0),
                ("radar_clutter_per_frame", 3.5),
                ("radar_clutter_max_m", 150.0),
                ("radar_multipath_prob", 0.1),
                ("radar_pd_scale", 0.7),
                ("radar_angle_sigma_deg", 2.8),
                ("radar_empty_prob", 0.1),
                ("lidar_uav_reflect", 0.25),
                ("avia_spurious_prob", 0.3),
                ("takeoff_near_rig_prob", 0.6),
                ("mid_flight_prob", 0.3),
                ("agile_prob", 0.3),
                ("dropout_prob", 0.15),
            ],
            Preset::Rooftop => &[
                ("scene_density", 1.7),
                ("avia_statics", 2.5),
                ("avia_spurious_prob", 0.5),
                ("walkers", 1.0),
                ("cars", 4.0),
                ("birds", 5.0),
                ("radar_reflectors", 5.0),
                ("radar_multipath_prob", 0.35),
                ("radar_far_ghosts_per_frame", 0.8),
                ("radar_clutter_per_frame", 2.5),
                ("radar_clutter_max_m", 300.0),
                ("radar_repeat_prob", 0.7),
                ("lidar_uav_reflect", 0.6),
                ("takeoff_near_rig_prob", 0.2),
                ("mid_flight_prob", 0.5),
                ("agile_prob", 0.3),
                ("dropout_prob", 0.1),
            ],
            Preset::Quarry => &[
                ("scene_density", 1.8),
                ("avia_statics", 2.0),
                ("walkers", 2.0),
                ("cars", 3.0),
                ("birds", 1.0),
                ("radar_reflectors", 4.0),
                ("radar_multipath_prob", 0.4),
                ("radar_clutter_per_frame", 2.0),
                ("radar_range_sigma_m", 0.7),
                ("radar_empty_prob", 0.2),
                ("lidar_uav_reflect", 0.45),
                ("takeoff_near_rig_prob", 0.5),
                ("mid_flight_prob", 0.3),
                ("agile_prob", 0.2),
                ("dropout_prob", 0.3),
            ],
            Preset::Forest => &[
                ("scene_density", 2.0),
                ("avia_statics", 2.5),
                ("birds", 4.0),
                ("walkers", 1.0),
                ("cars", 0.0),
                ("radar_reflectors", 2.0),
                ("radar_clutter_per_frame", 3.5),
                ("radar_clutter_max_m", 120.0),
                ("radar_multipath_prob", 0.15),
                ("radar_pd_scale", 0.7),
                ("radar_angle_sigma_deg", 2.2),
                ("lidar_uav_reflect", 0.5),
                ("takeoff_near_rig_prob", 0.5),
                ("mid_flight_prob", 0.3),
                ("agile_prob", 0.5),
                ("dropout_prob", 0.1),
            ],
            Preset::Coast => &[
                ("scene_density", 0.4),
                ("walkers", 0.5),
                ("cars", 0.0),
                ("birds", 7.0),
                ("radar_clutter_per_frame", 4.0),
                ("radar_clutter_max_m", 200.0),
                ("radar_multipath_prob", 0.5),
                ("radar_repeat_prob", 0.75),
                ("lidar_bias_scale", 2.0),
                ("avia_spurious_prob", 0.6),
                ("takeoff_near_rig_prob", 0.5),
                ("mid_flight_prob", 0.5),
            ],
        }
    }

    /// `base` with this world's values.
    pub fn apply(self, base: &SimConfig) -> SimConfig {
        let mut cfg = base.clone();
        for &(name, v) in self.values() {
            if let Some(k) = knob(name) {
                k.set(&mut cfg, v);
            }
        }
        cfg.world = WorldSpec {
            name: self.name().to_string(),
            ranges: None,
        };
        cfg
    }
}

/// A `[lo, hi]` range per knob; knobs without one keep the configuration's value.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WorldRanges(pub BTreeMap<String, [f64; 2]>);

impl WorldRanges {
    /// The ranges `--world random` draws from, and the cross-world benchmark trains on. They
    /// span the default world and a margin around it, and leave out the extremes that the
    /// [`Preset::Unseen`] world has.
    pub fn training() -> Self {
        let r: &[(&str, f64, f64)] = &[
            ("radar_clutter_per_frame", 0.0, 3.0),
            ("radar_clutter_max_m", 60.0, 350.0),
            ("radar_far_ghosts_per_frame", 0.0, 0.5),
            ("radar_reflectors", 0.0, 3.0),
            ("radar_multipath_prob", 0.05, 0.3),
            ("radar_pd_scale", 0.75, 1.05),
            ("radar_empty_prob", 0.0, 0.15),
            ("radar_repeat_prob", 0.2, 0.6),
            ("radar_range_sigma_m", 0.15, 0.5),
            ("radar_angle_sigma_deg", 1.0, 2.5),
            ("lidar_uav_reflect", 0.3, 0.8),
            ("lidar_bias_scale", 0.5, 1.5),
            ("avia_statics", 0.0, 1.5),
            ("avia_spurious_prob", 0.1, 0.4),
            ("scene_density", 0.7, 1.4),
            ("walkers", 0.0, 4.0),
            ("cars", 0.0, 2.0),
            ("birds", 0.0, 3.0),
            ("takeoff_near_rig_prob", 0.0, 0.4),
            ("mid_flight_prob", 0.0, 0.4),
            ("agile_prob", 0.0, 0.4),
            ("dropout_prob", 0.0, 0.2),
        ];
        Self(
            r.iter()
                .map(|&(n, lo, hi)| (n.to_string(), [lo, hi]))
                .collect(),
        )
    }

    /// Checks that every range names a knob and is ordered and finite.
    pub fn validate(&self) -> Result<(), String> {
        for (name, [lo, hi]) in &self.0 {
            if knob(name).is_none() {
                let names: Vec<&str> = KNOBS.iter().map(|k| k.name).collect();
                return Err(format!(
                    "world range {name:?} is not a world parameter (known: {})",
                    names.join(", ")
                ));
            }
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(format!(
                    "world range {name:?} must be [lo, hi] with lo <= hi, got [{lo}, {hi}]"
                ));
            }
        }
        Ok(())
    }

    /// `base` with each ranged knob drawn uniformly from its range (in name order).
    pub fn draw<R: Rng>(&self, base: &SimConfig, rng: &mut R) -> SimConfig {
        let mut cfg = base.clone();
        for (name, &[lo, hi]) in &self.0 {
            let u: f64 = rng.random();
            if let Some(k) = knob(name) {
                k.set(&mut cfg, lo + u * (hi - lo));
            }
        }
        cfg
    }

    /// The knobs of `cfg` outside their range, with the value and the range.
    pub fn outside(&self, cfg: &SimConfig) -> Vec<(&'static str, f64, [f64; 2])> {
        KNOBS
            .iter()
            .filter_map(|k| {
                let r = *self.0.get(k.name)?;
                let v = k.get(cfg);
                (v < r[0] || v > r[1]).then_some((k.name, v, r))
            })
            .collect()
    }
}

/// The world a configuration stands for: its name and, for a randomised world, the ranges
/// each sequence draws from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct WorldSpec {
    /// A preset's name, `random`, or what the user called it.
    pub name: String,
    /// Ranges each sequence draws its knobs from (`None`: every sequence has the
    /// configuration's own values).
    pub ranges: Option<WorldRanges>,
}

impl Default for WorldSpec {
    fn default() -> Self {
        Self {
            name: Preset::Default.name().to_string(),
            ranges: None,
        }
    }
}

impl WorldSpec {
    /// The randomised world over [`WorldRanges::training`].
    pub fn random() -> Self {
        Self {
            name: "random".to_string(),
            ranges: Some(WorldRanges::training()),
        }
    }

    pub fn validate(&self) -> Result<(), String> {
        self.ranges.as_ref().map_or(Ok(()), WorldRanges::validate)
    }
}

/// `base` as the world called `name`: a [`Preset`] or `random`.
pub fn named(base: &SimConfig, name: &str) -> Result<SimConfig, String> {
    if name == "random" {
        let mut cfg = base.clone();
        cfg.world = WorldSpec::random();
        return Ok(cfg);
    }
    Preset::from_name(name)
        .map(|p| p.apply(base))
        .ok_or_else(|| {
            let names: Vec<&str> = Preset::ALL.iter().map(|p| p.name()).collect();
            format!(
                "unknown world {name:?} (known: {}, random)",
                names.join(", ")
            )
        })
}

/// The knob values of `cfg`, by name (what `world.json` records per sequence).
pub fn values_of(cfg: &SimConfig) -> BTreeMap<String, f64> {
    KNOBS
        .iter()
        .map(|k| (k.name.to_string(), k.get(cfg)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_knob_reads_back_what_it_sets_and_names_are_unique() {
        let mut cfg = SimConfig::default();
        for (i, k) in KNOBS.iter().enumerate() {
            k.set(&mut cfg, 0.125 + i as f64);
        }
        for (i, k) in KNOBS.iter().enumerate() {
            assert_eq!(k.get(&cfg), 0.125 + i as f64, "{}", k.name);
        }
        let mut names: Vec<&str> = KNOBS.iter().map(|k| k.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), KNOBS.len());
    }

    #[test]
    fn presets_name_only_knobs_and_validate() {
        for p in Preset::ALL {
            for (name, _) in p.values() {
                assert!(knob(name).is_some(), "{}: {name}", p.name());
            }
            let cfg = p.apply(&SimConfig::default());
            cfg.validate().unwrap();
            assert_eq!(cfg.world.name, p.name());
            assert_eq!(Preset::from_name(p.name()), Some(p));
        }
        assert_eq!(
            Preset::Default.apply(&SimConfig::default()),
            SimConfig::default()
        );
    }

    #[test]
    fn the_default_world_lies_inside_the_training_ranges_and_unseen_outside() {
        let r = WorldRanges::training();
        r.validate().unwrap();
        assert!(r.outside(&SimConfig::default()).is_empty());
        for (p, least) in [
            (Preset::Unseen, 8),
            (Preset::Coast, 8),
            (Preset::Airfield, 8),
            (Preset::Harbour, 10),
            (Preset::Forest, 7),
            (Preset::Motorway, 7),
            (Preset::Farmland, 8),
            (Preset::Quarry, 9),
            (Preset::Rooftop, 10),
        ] {
            let cfg = p.apply(&SimConfig::default());
            let out = r.outside(&cfg);
            assert!(out.len() >= least, "{}: {out:?}", p.name());
            for (name, v, [lo, hi]) in out {
                assert!(v < lo || v > hi, "{name}");
            }
        }
    }

    #[test]
    fn drawn_worlds_lie_in_their_ranges() {
        let r = WorldRanges::training();
        let mut rng = crate::seed::rng(5);
        for _ in 0..50 {
            let cfg = r.draw(&SimConfig::default(), &mut rng);
            assert!(r.outside(&cfg).is_empty());
            cfg.validate().unwrap();
        }
    }

    #[test]
    fn unknown_names_are_refused() {
        assert!(named(&SimConfig::default(), "mars")
            .unwrap_err()
            .contains("dense-radar"));
        let mut bad = WorldRanges::default();
        bad.0.insert("gravity".into(), [0.0, 1.0]);
        assert!(bad.validate().unwrap_err().contains("gravity"));
        let mut rev = WorldRanges::default();
        rev.0.insert("walkers".into(), [2.0, 1.0]);
        assert!(rev.validate().is_err());
    }
}
