//! One sequence's point clouds, loaded from its folder.

use mmuav_core::{Modality, Point, Stamped};
use mmuav_io::{CloudNotes, Sequence};

use crate::PipelineError;

/// Frames of the three point sensors, each ascending in time.
#[derive(Debug, Clone, Default)]
pub struct SensorData {
    pub mid360: Vec<Stamped<Vec<Point>>>,
    pub avia: Vec<Stamped<Vec<Point>>>,
    pub radar: Vec<Stamped<Vec<Point>>>,
    /// What loading dropped (padding, non-finite rows), over all three.
    pub notes: CloudNotes,
}

impl SensorData {
    pub fn load(seq: &Sequence) -> Result<Self, PipelineError> {
        let mut notes = CloudNotes::default();
        let mut get = |m: Modality| -> Result<Vec<Stamped<Vec<Point>>>, PipelineError> {
            let (frames, n) = seq.load_points(m)?;
            notes.absorb(&n);
            Ok(frames)
        };
        let mid360 = get(Modality::Lidar360)?;
        let avia = get(Modality::Avia)?;
        let radar = get(Modality::Radar)?;
        Ok(Self {
            mid360,
            avia,
            radar,
            notes,
        })
    }

    /// First and last time of any frame.
    pub fn span(&self) -> Option<(mmuav_core::Timestamp, mmuav_core::Timestamp)> {
        let times = || {
            self.mid360
                .iter()
                .chain(&self.avia)
                .chain(&self.radar)
                .map(|f| f.t)
        };
        Some((times().min()?, times().max()?))
    }
}
