//! The sensor modalities of the MMAUD rig and the folder each one lives in.

use std::fmt;

/// One folder of a sequence: a sensor stream or a label stream.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum Modality {
    /// Livox Mid-360, peripheral lidar (360 deg x 59 deg), 10 Hz.
    Lidar360,
    /// Livox Avia, conic lidar facing the sky (~70 deg), 10 Hz.
    Avia,
    /// 77 GHz mmWave radar point cloud, ~15 Hz.
    Radar,
    /// Stereo fisheye images, ~30 Hz.
    Image,
    /// UAV position from a total station (train only).
    GroundTruth,
    /// UAV type label (train only).
    Class,
}

impl Modality {
    pub const ALL: [Modality; 6] = [
        Modality::Lidar360,
        Modality::Avia,
        Modality::Radar,
        Modality::Image,
        Modality::GroundTruth,
        Modality::Class,
    ];

    /// The point-cloud sensors.
    pub const POINT_SENSORS: [Modality; 3] = [Modality::Lidar360, Modality::Avia, Modality::Radar];

    /// The folder name the challenge data uses.
    pub fn folder(self) -> &'static str {
        match self {
            Modality::Lidar360 => "lidar_360",
            Modality::Avia => "livox_avia",
            Modality::Radar => "radar_enhance_pcl",
            Modality::Image => "Image",
            Modality::GroundTruth => "ground_truth",
            Modality::Class => "class",
        }
    }

    /// Other folder names accepted when reading: `gt/` for `ground_truth/`, which some
    /// tools produced when they renamed folders locally.
    pub fn aliases(self) -> &'static [&'static str] {
        match self {
            Modality::GroundTruth => &["gt"],
            _ => &[],
        }
    }

    /// File extension of one message, the one the simulator writes (the first of
    /// [`Modality::extensions`]).
    pub fn extension(self) -> &'static str {
        match self {
            Modality::Image => "png",
            _ => "npy",
        }
    }

    /// Every file extension accepted when reading, most preferred first: where two files of one
    /// folder share a time (`t.png` and `t.jpg`), the index keeps the one whose extension comes
    /// first here. Images may be JPEG (`jpg`, `jpeg`): users convert the challenge's PNGs to save
    /// space; the lossless PNG is preferred.
    pub fn extensions(self) -> &'static [&'static str] {
        match self {
            Modality::Image => &["png", "jpg", "jpeg"],
            _ => &["npy"],
        }
    }

    /// Whether the extensions are matched ignoring ASCII case when reading: true for images
    /// (cameras and converters write `.PNG`, `.JPG`), false for the `.npy` folders, which are
    /// read exactly as named.
    pub fn extensions_any_case(self) -> bool {
        self == Modality::Image
    }

    /// Short name for tables and flags.
    pub fn short(self) -> &'static str {
        match self {
            Modality::Lidar360 => "mid360",
            Modality::Avia => "avia",
            Modality::Radar => "radar",
            Modality::Image => "image",
            Modality::GroundTruth => "truth",
            Modality::Class => "class",
        }
    }
}

impl fmt::Display for Modality {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.short())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_written_extension_is_the_preferred_one_read() {
        for m in Modality::ALL {
            assert_eq!(m.extensions().first(), Some(&m.extension()), "{m}");
        }
        assert_eq!(Modality::Image.extensions(), ["png", "jpg", "jpeg"]);
        assert!(Modality::Image.extensions_any_case());
        assert!(!Modality::Lidar360.extensions_any_case());
    }
}
