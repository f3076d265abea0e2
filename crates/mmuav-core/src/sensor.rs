//! The rig's sensors, apart from the folders a sequence stores them in ([`Modality`] also
//! names the label folders, which no detection can come from).

use std::fmt;

use crate::Modality;

/// One sensor of the MMAUD rig: what a [`crate::Detection`] can come from.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum Sensor {
    /// Livox Mid-360, peripheral lidar (360 deg x 59 deg), 10 Hz.
    Lidar360,
    /// Livox Avia, conic lidar facing the sky (~70 deg), 10 Hz.
    Avia,
    /// 77 GHz mmWave radar point cloud, ~15 Hz.
    Radar,
    /// The stereo fisheye camera, ~30 Hz.
    Camera,
}

impl Sensor {
    pub const ALL: [Sensor; 4] = [
        Sensor::Lidar360,
        Sensor::Avia,
        Sensor::Radar,
        Sensor::Camera,
    ];

    /// The point-cloud sensors.
    pub const POINT_CLOUDS: [Sensor; 3] = [Sensor::Lidar360, Sensor::Avia, Sensor::Radar];

    /// The two lidars.
    pub const LIDARS: [Sensor; 2] = [Sensor::Lidar360, Sensor::Avia];

    /// Whether it is one of the two lidars.
    pub fn is_lidar(self) -> bool {
        matches!(self, Sensor::Lidar360 | Sensor::Avia)
    }

    /// The folder its messages are stored in.
    pub fn modality(self) -> Modality {
        match self {
            Sensor::Lidar360 => Modality::Lidar360,
            Sensor::Avia => Modality::Avia,
            Sensor::Radar => Modality::Radar,
            Sensor::Camera => Modality::Image,
        }
    }

    /// The sensor whose messages `modality`'s folder stores; `None` for the label folders.
    pub fn of_modality(modality: Modality) -> Option<Sensor> {
        match modality {
            Modality::Lidar360 => Some(Sensor::Lidar360),
            Modality::Avia => Some(Sensor::Avia),
            Modality::Radar => Some(Sensor::Radar),
            Modality::Image => Some(Sensor::Camera),
            Modality::GroundTruth | Modality::Class => None,
        }
    }

    /// Short name for tables and flags.
    pub fn short(self) -> &'static str {
        match self {
            Sensor::Lidar360 => "mid360",
            Sensor::Avia => "avia",
            Sensor::Radar => "radar",
            Sensor::Camera => "camera",
        }
    }
}

impl fmt::Display for Sensor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.short())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensors_and_folders_correspond() {
        for s in Sensor::ALL {
            assert_eq!(Sensor::of_modality(s.modality()), Some(s));
        }
        assert_eq!(Sensor::of_modality(Modality::GroundTruth), None);
        assert_eq!(Sensor::of_modality(Modality::Class), None);
        let lidars: Vec<Sensor> = Sensor::ALL.into_iter().filter(|s| s.is_lidar()).collect();
        assert_eq!(lidars, Sensor::LIDARS.to_vec());
        // Detections serialise with the names the traces have always used.
        assert_eq!(
            serde_json::to_string(&Sensor::Lidar360).ok().as_deref(),
            Some("\"Lidar360\"")
        );
    }
}
