//! The feature contract between detection and the learned models: a cluster followed through a
//! window of frames ([`ClusterSeq`]), its per-frame feature rows ([`FeatureRow`]) with named
//! columns ([`Feature`]), and the [`FeatureSchema`] (ordered column names plus
//! [`FEATURES_VERSION`]) that a saved model records and checks on load.
//!
//! Columns are addressed by name (`row[Feature::Range]`), never by position: the order of
//! [`Feature::ALL`] is the layout of a row, and a model trained on another layout fails to load
//! instead of mispredicting.

use std::fmt;
use std::ops::{Index, IndexMut};

use serde::{Deserialize, Serialize};

use crate::{Point, Timestamp, Vec3};

/// Version of the feature definitions. Bump it when a column keeps its name but changes its
/// meaning (units, smoothing, normalisation), so that models trained before fail to load.
pub const FEATURES_VERSION: u32 = 1;

/// Number of columns of a [`FeatureRow`].
pub const N_FEATURES: usize = Feature::ALL.len();

/// One column of a per-frame feature row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Feature {
    /// Mean of the frame's points, metres.
    MeanX,
    MeanY,
    MeanZ,
    /// Standard deviation of the frame's points per axis, metres.
    StdX,
    StdY,
    StdZ,
    /// Extent (max − min) of the frame's points per axis, metres.
    ExtentX,
    ExtentY,
    ExtentZ,
    /// `ln(1 + number of points)`; 0 marks a frame without points.
    LnCount,
    /// Distance of the mean from the rig, metres.
    Range,
    /// Elevation of the mean above the horizontal plane, radians.
    Elevation,
    /// Velocity of the mean since the last frame with points, m/s (0 at the first).
    VelocityX,
    VelocityY,
    VelocityZ,
}

impl Feature {
    /// Every column, in the order of a row.
    pub const ALL: [Feature; 15] = [
        Feature::MeanX,
        Feature::MeanY,
        Feature::MeanZ,
        Feature::StdX,
        Feature::StdY,
        Feature::StdZ,
        Feature::ExtentX,
        Feature::ExtentY,
        Feature::ExtentZ,
        Feature::LnCount,
        Feature::Range,
        Feature::Elevation,
        Feature::VelocityX,
        Feature::VelocityY,
        Feature::VelocityZ,
    ];

    /// The column's name, as model files record it.
    pub const fn name(self) -> &'static str {
        match self {
            Feature::MeanX => "mean_x",
            Feature::MeanY => "mean_y",
            Feature::MeanZ => "mean_z",
            Feature::StdX => "std_x",
            Feature::StdY => "std_y",
            Feature::StdZ => "std_z",
            Feature::ExtentX => "extent_x",
            Feature::ExtentY => "extent_y",
            Feature::ExtentZ => "extent_z",
            Feature::LnCount => "ln1p_count",
            Feature::Range => "range",
            Feature::Elevation => "elevation",
            Feature::VelocityX => "velocity_x",
            Feature::VelocityY => "velocity_y",
            Feature::VelocityZ => "velocity_z",
        }
    }

    /// The column called `name`, if any.
    pub fn from_name(name: &str) -> Option<Feature> {
        Feature::ALL.into_iter().find(|f| f.name() == name)
    }

    /// Where the column sits in a row.
    fn slot(self) -> usize {
        self as usize
    }
}

impl fmt::Display for Feature {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One frame's features, indexed by [`Feature`]. A frame without points is all zeros.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FeatureRow([f32; N_FEATURES]);

impl FeatureRow {
    /// Whether the frame had no points (its [`Feature::LnCount`] is 0).
    pub fn is_empty_frame(&self) -> bool {
        self[Feature::LnCount] <= 0.0
    }

    /// The features of one frame's points, and their mean; `None` without points. The
    /// velocity columns stay 0 (they need the previous frame: [`FeatureRow::set_velocity`]).
    pub fn of_points(pts: &[Point]) -> Option<(Self, Point)> {
        let m = mean(pts.iter())?;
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
        let mut row = FeatureRow::default();
        let mut set = |f: Feature, v: f64| row[f] = v as f32;
        set(Feature::MeanX, m.x);
        set(Feature::MeanY, m.y);
        set(Feature::MeanZ, m.z);
        set(Feature::StdX, sd.x);
        set(Feature::StdY, sd.y);
        set(Feature::StdZ, sd.z);
        set(Feature::ExtentX, ext.x);
        set(Feature::ExtentY, ext.y);
        set(Feature::ExtentZ, ext.z);
        set(Feature::LnCount, n.ln_1p());
        set(Feature::Range, m.coords.norm());
        set(Feature::Elevation, m.z.atan2(horiz));
        Some((row, m))
    }

    /// Sets the velocity columns.
    pub fn set_velocity(&mut self, v: Vec3) {
        self[Feature::VelocityX] = v.x as f32;
        self[Feature::VelocityY] = v.y as f32;
        self[Feature::VelocityZ] = v.z as f32;
    }
}

impl Index<Feature> for FeatureRow {
    type Output = f32;
    fn index(&self, f: Feature) -> &f32 {
        &self.0[f.slot()]
    }
}

impl IndexMut<Feature> for FeatureRow {
    fn index_mut(&mut self, f: Feature) -> &mut f32 {
        &mut self.0[f.slot()]
    }
}

/// The ordered feature columns a model reads, and the version of their definitions.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FeatureSchema {
    pub version: u32,
    pub columns: Vec<String>,
}

impl FeatureSchema {
    /// This build's schema of the columns `features`, in that order.
    pub fn of(features: &[Feature]) -> Self {
        Self {
            version: FEATURES_VERSION,
            columns: features.iter().map(|f| f.name().to_string()).collect(),
        }
    }

    /// `Ok` when `self` (read from a file) equals `expected` (this build's); else where they
    /// first differ.
    pub fn check(&self, expected: &FeatureSchema) -> Result<(), SchemaMismatch> {
        if self.version != expected.version {
            return Err(SchemaMismatch::Version {
                found: self.version,
                expected: expected.version,
            });
        }
        let n = self.columns.len().max(expected.columns.len());
        for index in 0..n {
            let (found, want) = (self.columns.get(index), expected.columns.get(index));
            if found != want {
                return Err(SchemaMismatch::Column {
                    index,
                    found: found.cloned(),
                    expected: want.cloned(),
                });
            }
        }
        Ok(())
    }
}

/// How a recorded [`FeatureSchema`] differs from this build's.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SchemaMismatch {
    /// The feature definitions' version differs.
    Version { found: u32, expected: u32 },
    /// The first column (0-based `index`) that differs; `None` past the end of a list.
    Column {
        index: usize,
        found: Option<String>,
        expected: Option<String>,
    },
}

impl fmt::Display for SchemaMismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = |c: &Option<String>| {
            c.as_ref()
                .map_or("nothing".to_string(), |c| format!("{c:?}"))
        };
        match self {
            SchemaMismatch::Version { found, expected } => write!(
                f,
                "feature schema version {found}, this build reads version {expected}"
            ),
            SchemaMismatch::Column {
                index,
                found,
                expected,
            } => write!(
                f,
                "feature column {} is {} in the file but {} in this build",
                index + 1,
                name(found),
                name(expected)
            ),
        }
    }
}

impl std::error::Error for SchemaMismatch {}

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
    pub fn features(&self) -> Vec<FeatureRow> {
        let mut rows = Vec::with_capacity(self.len());
        let mut last: Option<(Timestamp, Point)> = None;
        for (t, pts) in self.times.iter().zip(&self.frames) {
            let Some((mut row, m)) = FeatureRow::of_points(pts) else {
                rows.push(FeatureRow::default());
                continue;
            };
            if let Some((t0, p0)) = last {
                if *t > t0 {
                    row.set_velocity((m - p0) / t.secs_since(t0));
                }
            }
            rows.push(row);
            last = Some((*t, m));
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
    use super::Feature::*;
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
        let r = &f[0];
        let by_name = [
            MeanX, MeanY, MeanZ, StdX, StdY, StdZ, ExtentX, ExtentY, ExtentZ,
        ]
        .map(|c| r[c]);
        assert_eq!(by_name, [2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0]);
        assert!((r[LnCount] - 3f32.ln()).abs() < 1e-6);
        assert!((r[Range] - 8f32.sqrt()).abs() < 1e-6);
        assert!((r[Elevation] - std::f32::consts::FRAC_PI_4).abs() < 1e-6);
        assert_eq!([r[VelocityX], r[VelocityY], r[VelocityZ]], [0.0; 3]);
        assert!(!r.is_empty_frame());
        assert!(f[1].is_empty_frame());
        assert!(Feature::ALL.iter().all(|&c| f[1][c] == 0.0));
        // frame 2: moved (0,2,0) over 0.3 s since the last non-empty frame
        assert!((f[2][VelocityY] - 2.0 / 0.3).abs() < 1e-4);
        assert_eq!(f[2][VelocityX], 0.0);
    }

    #[test]
    fn names_are_distinct_and_round_trip() {
        for (i, f) in Feature::ALL.iter().enumerate() {
            assert_eq!(f.slot(), i, "{f} is out of place in Feature::ALL");
            assert_eq!(Feature::from_name(f.name()), Some(*f));
        }
        let mut names: Vec<&str> = Feature::ALL.iter().map(|f| f.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), N_FEATURES);
        assert_eq!(Feature::from_name("mean"), None);
    }

    #[test]
    fn schema_check_names_the_first_difference() {
        let code = FeatureSchema::of(&[MeanX, MeanY, Range]);
        assert_eq!(code.check(&code), Ok(()));
        let swapped = FeatureSchema::of(&[MeanX, Range, MeanY]);
        let e = swapped.check(&code).unwrap_err();
        assert_eq!(
            e.to_string(),
            "feature column 2 is \"range\" in the file but \"mean_y\" in this build"
        );
        let short = FeatureSchema::of(&[MeanX, MeanY]);
        assert_eq!(
            short.check(&code).unwrap_err(),
            SchemaMismatch::Column {
                index: 2,
                found: None,
                expected: Some("range".into())
            }
        );
        let old = FeatureSchema {
            version: FEATURES_VERSION + 1,
            ..code.clone()
        };
        assert!(matches!(
            old.check(&code),
            Err(SchemaMismatch::Version { .. })
        ));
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
