//! The cameras of the rig and the calibration file that holds them.
//!
//! A calibration file is JSON:
//!
//! ```json
//! { "format": 1, "width": 2560, "height": 960,
//!   "cameras": [
//!     { "name": "left", "offset_x": 0, "width": 1280, "height": 960, "max_angle_deg": 95.0,
//!       "lens": { "model": "equidistant", "fx": 300.0, "fy": 300.0, "cx": 639.5, "cy": 479.5 },
//!       "extrinsics": { "position_m": [-0.05, 0.0, 0.3], "rotation_vector_rad": [0.0, 0.0, 0.0] } },
//!     ... ] }
//! ```
//!
//! `position_m` is the camera's centre in the rig frame and `rotation_vector_rad` the
//! rotation (axis times angle) from rig axes to camera axes: `p_cam = R · (p_rig − position)`.
//! The identity looks straight up, with the image's columns along the rig's x and its rows
//! along y. The simulator renders with such a file, `mmuav train` estimates one from the
//! training split, and `mmuav run` reads it.

use std::path::Path;

use mmuav_core::Point;
use nalgebra::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::CameraError;
use crate::lens::Lens;

/// Version of the calibration file.
pub const RIG_FORMAT: u32 = 1;

/// A pixel position in the whole side-by-side image (integer values at pixel centres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pixel {
    pub u: f64,
    pub v: f64,
}

/// A region of interest in the whole image, in whole pixels, inside one view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Roi {
    pub x: u32,
    pub y: u32,
    pub w: u32,
    pub h: u32,
}

/// Where a camera sits on the rig and how it is turned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Extrinsics {
    /// The camera's centre in the rig frame, metres.
    pub position_m: [f64; 3],
    /// Rotation from rig axes to camera axes, axis times angle, radians.
    pub rotation_vector_rad: [f64; 3],
}

impl Extrinsics {
    /// The rotation from rig axes to camera axes.
    pub fn rotation(&self) -> Rotation3<f64> {
        Rotation3::new(Vector3::from(self.rotation_vector_rad))
    }

    /// A point of the rig frame in the camera frame.
    pub fn to_camera(&self, p: &Point) -> Vector3<f64> {
        self.rotation() * (p.coords - Vector3::from(self.position_m))
    }
}

/// One fisheye view of the side-by-side image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    pub name: String,
    /// The view's first column in the side-by-side image.
    pub offset_x: u32,
    pub width: u32,
    pub height: u32,
    /// The largest angle from the optical axis the view images (its image circle), degrees.
    pub max_angle_deg: f64,
    pub lens: Lens,
    pub extrinsics: Extrinsics,
}

impl Camera {
    /// Where a rig-frame point lands in the whole image, if this view sees it.
    pub fn project(&self, p: &Point) -> Option<Pixel> {
        let d = self.extrinsics.to_camera(p);
        let n = d.norm();
        if !n.is_finite() || n <= 0.0 {
            return None;
        }
        let angle = (d.z / n).clamp(-1.0, 1.0).acos().to_degrees();
        if angle > self.max_angle_deg {
            return None;
        }
        let (u, v) = self.lens.project(&d)?;
        let inside = u >= -0.5
            && v >= -0.5
            && u < f64::from(self.width) - 0.5
            && v < f64::from(self.height) - 0.5;
        inside.then(|| Pixel {
            u: u + f64::from(self.offset_x),
            v,
        })
    }

    /// Distance from the camera to a rig-frame point, metres.
    pub fn range(&self, p: &Point) -> f64 {
        self.extrinsics.to_camera(p).norm()
    }

    /// Pixels that an object of `size_m` spans at `p` in this view (its angular size times the
    /// lens's local magnification), if the view sees `p`.
    pub fn pixels_across(&self, p: &Point, size_m: f64) -> Option<f64> {
        self.project(p)?;
        let d = self.extrinsics.to_camera(p);
        let angle = 2.0 * (0.5 * size_m / d.norm()).atan();
        Some(angle * self.lens.pixels_per_radian(&d)?)
    }

    /// The square region, `side` pixels wide (at least 1), centred on `at` and clipped to this
    /// view; `None` where nothing of it lies inside the view.
    pub fn square(&self, at: Pixel, side: f64) -> Option<Roi> {
        let half = 0.5 * side.max(1.0);
        let (x0, x1) = (
            f64::from(self.offset_x),
            f64::from(self.offset_x + self.width),
        );
        let lo_u = (at.u + 0.5 - half).round().max(x0);
        let hi_u = (at.u + 0.5 + half).round().min(x1);
        let lo_v = (at.v + 0.5 - half).round().max(0.0);
        let hi_v = (at.v + 0.5 + half).round().min(f64::from(self.height));
        (hi_u > lo_u && hi_v > lo_v).then_some(Roi {
            x: lo_u as u32,
            y: lo_v as u32,
            w: (hi_u - lo_u) as u32,
            h: (hi_v - lo_v) as u32,
        })
    }

    /// The region of interest of an object of `size_m` at `p`, widened by `context` (2.0: a
    /// box twice the object's span), at least `min_side` pixels wide.
    pub fn roi(&self, p: &Point, size_m: f64, context: f64, min_side: f64) -> Option<Roi> {
        let at = self.project(p)?;
        let span = self.pixels_across(p, size_m)?;
        self.square(at, (span * context).max(min_side))
    }

    fn check(&self, rig_width: u32, rig_height: u32) -> Result<(), String> {
        let name = &self.name;
        self.lens
            .check()
            .map_err(|e| format!("camera {name}: {e}"))?;
        let fits = self.width > 0
            && self.height > 0
            && u64::from(self.offset_x) + u64::from(self.width) <= u64::from(rig_width)
            && self.height <= rig_height;
        if !fits {
            return Err(format!(
                "camera {name}: view {}x{} at column {} does not fit the {rig_width}x{rig_height} image",
                self.width, self.height, self.offset_x
            ));
        }
        if !(self.max_angle_deg > 0.0 && self.max_angle_deg <= 180.0) {
            return Err(format!(
                "camera {name}: max_angle_deg must lie in (0, 180], not {}",
                self.max_angle_deg
            ));
        }
        let e = &self.extrinsics;
        if e.position_m
            .iter()
            .chain(&e.rotation_vector_rad)
            .any(|v| !v.is_finite())
        {
            return Err(format!("camera {name}: extrinsics must be finite"));
        }
        Ok(())
    }
}

/// The rig's cameras: what a calibration file holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rig {
    pub format: u32,
    /// The whole (side-by-side) image.
    pub width: u32,
    pub height: u32,
    pub cameras: Vec<Camera>,
}

impl Rig {
    /// The simulator's default rig, the MMAUD layout: two equidistant fisheyes looking up,
    /// 1280×960 each side by side, 0.1 m apart along x, 0.3 m above the lidar frame's origin,
    /// 300 px per radian (the image circle's radius, 480 px, at 92°).
    pub fn mmaud_default() -> Rig {
        let view = |name: &str, offset_x: u32, x: f64| Camera {
            name: name.to_string(),
            offset_x,
            width: 1280,
            height: 960,
            max_angle_deg: 92.0,
            lens: Lens::Equidistant {
                fx: 300.0,
                fy: 300.0,
                cx: 639.5,
                cy: 479.5,
            },
            extrinsics: Extrinsics {
                position_m: [x, 0.0, 0.3],
                rotation_vector_rad: [0.0, 0.0, 0.0],
            },
        };
        Rig {
            format: RIG_FORMAT,
            width: 2560,
            height: 960,
            cameras: vec![view("left", 0, -0.05), view("right", 1280, 0.05)],
        }
    }

    /// What is wrong with the calibration, if anything.
    pub fn check(&self) -> Result<(), CameraError> {
        if self.format != RIG_FORMAT {
            return Err(CameraError::Invalid(format!(
                "format {} is not this build's {RIG_FORMAT}",
                self.format
            )));
        }
        if self.cameras.is_empty() {
            return Err(CameraError::Invalid("no cameras".into()));
        }
        for c in &self.cameras {
            c.check(self.width, self.height)
                .map_err(CameraError::Invalid)?;
        }
        Ok(())
    }

    /// Reads and checks a calibration file.
    pub fn load(path: &Path) -> Result<Rig, CameraError> {
        let text = std::fs::read_to_string(path).map_err(|source| CameraError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&text).map_err(|reason| CameraError::Format {
            path: path.to_path_buf(),
            reason,
        })
    }

    /// Parses and checks calibration JSON.
    pub fn from_json(text: &str) -> Result<Rig, String> {
        let rig: Rig = serde_json::from_str(text).map_err(|e| e.to_string())?;
        rig.check().map_err(|e| e.to_string())?;
        Ok(rig)
    }

    /// The calibration as pretty JSON.
    pub fn to_json(&self) -> String {
        // Serialising plain structs of numbers and strings cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Writes the calibration atomically.
    pub fn save(&self, path: &Path) -> Result<(), CameraError> {
        mmuav_core::atomic::write_bytes(path, self.to_json().as_bytes()).map_err(|source| {
            CameraError::Io {
                path: path.to_path_buf(),
                source,
            }
        })
    }

    /// Every view that sees `p`, with where it lands.
    pub fn project(&self, p: &Point) -> Vec<(usize, Pixel)> {
        self.cameras
            .iter()
            .enumerate()
            .filter_map(|(i, c)| c.project(p).map(|px| (i, px)))
            .collect()
    }

    /// The view that sees `p` nearest its optical axis (the least distorted image of it).
    pub fn best_view(&self, p: &Point) -> Option<(usize, Pixel)> {
        self.project(p).into_iter().min_by(|a, b| {
            let off = |(i, _): &(usize, Pixel)| {
                let d = self.cameras[*i].extrinsics.to_camera(p);
                -(d.z / d.norm())
            };
            off(a).total_cmp(&off(b))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_rig_sees_the_sky_and_not_below() {
        let rig = Rig::mmaud_default();
        rig.check().unwrap();
        // Straight above the left camera: its image centre.
        let (i, px) = rig.best_view(&Point::new(-0.05, 0.0, 10.3)).unwrap();
        assert_eq!(i, 0);
        assert!((px.u - 639.5).abs() < 1e-9 && (px.v - 479.5).abs() < 1e-9);
        // The same point in the right view lands left of its centre (it lies towards -x).
        let right = rig.cameras[1]
            .project(&Point::new(-0.05, 0.0, 10.3))
            .unwrap();
        assert!(right.u < 1280.0 + 639.5 && right.u > 1280.0);
        // Below the horizon (beyond 92 degrees) nothing sees it.
        assert!(rig.project(&Point::new(10.0, 0.0, -1.0)).is_empty());
    }

    #[test]
    fn roi_shrinks_with_range() {
        let cam = &Rig::mmaud_default().cameras[0];
        let near = cam.roi(&Point::new(0.0, 0.0, 5.3), 0.4, 1.0, 1.0).unwrap();
        let far = cam.roi(&Point::new(0.0, 0.0, 20.3), 0.4, 1.0, 1.0).unwrap();
        // 0.4 m at 5 m is 0.08 rad, 24 px at 300 px/rad; at 20 m a quarter of that.
        assert!((i64::from(near.w) - 24).abs() <= 1, "{near:?}");
        assert!((i64::from(far.w) - 6).abs() <= 1, "{far:?}");
        // Clipped at the view's edge, never into the other view.
        let edge = cam.square(Pixel { u: 1279.0, v: 5.0 }, 40.0).unwrap();
        assert_eq!(edge.x + edge.w, 1280);
        assert_eq!(edge.y, 0);
    }

    #[test]
    fn file_round_trips_and_bad_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cameras.json");
        let rig = Rig::mmaud_default();
        rig.save(&path).unwrap();
        assert_eq!(Rig::load(&path).unwrap(), rig);

        let mut bad = rig.clone();
        bad.cameras[1].offset_x = 2000;
        std::fs::write(&path, bad.to_json()).unwrap();
        let e = Rig::load(&path).unwrap_err().to_string();
        assert!(
            e.contains("cameras.json") && e.contains("right") && e.contains("fit"),
            "{e}"
        );

        std::fs::write(&path, "{\"format\": 1}").unwrap();
        let e = Rig::load(&path).unwrap_err().to_string();
        assert!(
            e.contains("cameras.json") && e.contains("missing field"),
            "{e}"
        );

        let mut newer = rig;
        newer.format = 7;
        std::fs::write(&path, newer.to_json()).unwrap();
        let e = Rig::load(&path).unwrap_err().to_string();
        assert!(e.contains("format 7"), "{e}");
    }

    #[test]
    fn extrinsics_turn_the_view() {
        // A camera turned about x: a point straight up no longer lands on the centre.
        let mut cam = Rig::mmaud_default().cameras[0].clone();
        cam.extrinsics.rotation_vector_rad = [0.3, 0.0, 0.0];
        let px = cam.project(&Point::new(-0.05, 0.0, 10.3)).unwrap();
        // Rotating axes by +0.3 rad about x moves the zenith by 0.3 rad: 90 px along the rows.
        assert!(((px.v - 479.5).abs() - 90.0).abs() < 1e-6, "{px:?}");
    }
}
