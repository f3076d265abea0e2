//! Lens models: a direction in the camera frame to a pixel of the view, and back.
//!
//! - [`Lens::Equidistant`]: the image radius grows linearly with the angle from the optical
//!   axis, `r = f·θ`; what the simulator renders with (180° and more in one view).
//! - [`Lens::OmniRadtan`]: Mei's unified model (a unit sphere, then a pinhole shifted by `xi`
//!   along the axis) followed by radial-tangential distortion; Kalibr's `omni-radtan`, the
//!   model of the MMAUD fisheye intrinsics.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Pixel coordinates within one view (before the view's offset in the side-by-side image).
pub type ViewPixel = (f64, f64);

/// A lens model with its intrinsics, in pixels of its view.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum Lens {
    /// `r = f·θ` with `θ` the angle from the optical axis.
    Equidistant { fx: f64, fy: f64, cx: f64, cy: f64 },
    /// Unified omnidirectional model (mirror parameter `xi`) with radial (`k1`, `k2`) and
    /// tangential (`p1`, `p2`) distortion.
    OmniRadtan {
        xi: f64,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        k1: f64,
        k2: f64,
        p1: f64,
        p2: f64,
    },
}

/// Below this the direction is on the optical axis (or the model degenerates).
const EPS: f64 = 1e-12;

impl Lens {
    /// The parameters, for validity checks and tables.
    pub fn parameters(&self) -> Vec<(&'static str, f64)> {
        let mut copy = self.clone();
        copy.parameters_mut()
            .into_iter()
            .map(|(name, v)| (name, *v))
            .collect()
    }

    /// The parameters as mutable references, named and ordered as in [`Lens::parameters`]:
    /// the optimiser's view of a lens (calibration from data moves them one by one).
    pub fn parameters_mut(&mut self) -> Vec<(&'static str, &mut f64)> {
        match self {
            Lens::Equidistant { fx, fy, cx, cy } => {
                vec![("fx", fx), ("fy", fy), ("cx", cx), ("cy", cy)]
            }
            Lens::OmniRadtan {
                xi,
                fx,
                fy,
                cx,
                cy,
                k1,
                k2,
                p1,
                p2,
            } => vec![
                ("xi", xi),
                ("fx", fx),
                ("fy", fy),
                ("cx", cx),
                ("cy", cy),
                ("k1", k1),
                ("k2", k2),
                ("p1", p1),
                ("p2", p2),
            ],
        }
    }

    /// The model's name as the calibration file spells it.
    pub fn model_name(&self) -> &'static str {
        match self {
            Lens::Equidistant { .. } => "equidistant",
            Lens::OmniRadtan { .. } => "omni-radtan",
        }
    }

    /// What is wrong with the parameters, if anything.
    pub fn check(&self) -> Result<(), String> {
        for (name, v) in self.parameters() {
            if !v.is_finite() {
                return Err(format!("lens parameter {name} is {v}"));
            }
        }
        let (fx, fy) = self.focal();
        if fx <= 0.0 || fy <= 0.0 {
            return Err(format!("focal lengths must be positive, not {fx}, {fy}"));
        }
        if let Lens::OmniRadtan { xi, .. } = *self {
            if xi < 0.0 {
                return Err(format!("xi must not be negative, not {xi}"));
            }
        }
        Ok(())
    }

    /// Focal lengths (pixels per unit of the model's normalised plane).
    pub fn focal(&self) -> (f64, f64) {
        match *self {
            Lens::Equidistant { fx, fy, .. } | Lens::OmniRadtan { fx, fy, .. } => (fx, fy),
        }
    }

    /// Principal point.
    pub fn centre(&self) -> (f64, f64) {
        match *self {
            Lens::Equidistant { cx, cy, .. } | Lens::OmniRadtan { cx, cy, .. } => (cx, cy),
        }
    }

    /// Where a direction in the camera frame lands in the view; `None` where the model has
    /// no image of it (a zero direction; for the omni model, behind its sphere's horizon).
    pub fn project(&self, d: &Vector3<f64>) -> Option<ViewPixel> {
        let n = d.norm();
        if !n.is_finite() || n <= EPS {
            return None;
        }
        match *self {
            Lens::Equidistant { fx, fy, cx, cy } => {
                let rho = d.x.hypot(d.y);
                if rho < EPS * n {
                    return Some((cx, cy));
                }
                let theta = rho.atan2(d.z);
                Some((cx + fx * theta * d.x / rho, cy + fy * theta * d.y / rho))
            }
            Lens::OmniRadtan {
                xi,
                fx,
                fy,
                cx,
                cy,
                k1,
                k2,
                p1,
                p2,
            } => {
                let s = d / n;
                let denom = s.z + xi;
                if denom <= EPS {
                    return None;
                }
                let (mx, my) = (s.x / denom, s.y / denom);
                let (dx, dy) = radtan(mx, my, k1, k2, p1, p2);
                Some((cx + fx * dx, cy + fy * dy))
            }
        }
    }

    /// The direction (unit, camera frame) that lands on a view pixel; `None` where no
    /// direction does (outside the omni model's image, or an undistortion that does not
    /// converge).
    pub fn unproject(&self, (u, v): ViewPixel) -> Option<Vector3<f64>> {
        if !u.is_finite() || !v.is_finite() {
            return None;
        }
        match *self {
            Lens::Equidistant { fx, fy, cx, cy } => {
                let (a, b) = ((u - cx) / fx, (v - cy) / fy);
                let theta = a.hypot(b);
                if theta < EPS {
                    return Some(Vector3::z());
                }
                let s = theta.sin() / theta;
                Some(Vector3::new(a * s, b * s, theta.cos()))
            }
            Lens::OmniRadtan {
                xi,
                fx,
                fy,
                cx,
                cy,
                k1,
                k2,
                p1,
                p2,
            } => {
                let (mx, my) = undistort((u - cx) / fx, (v - cy) / fy, k1, k2, p1, p2)?;
                let r2 = mx * mx + my * my;
                let disc = 1.0 + (1.0 - xi * xi) * r2;
                if disc < 0.0 {
                    return None;
                }
                let f = (xi + disc.sqrt()) / (r2 + 1.0);
                let d = Vector3::new(f * mx, f * my, f - xi);
                let n = d.norm();
                (n > EPS).then(|| d / n)
            }
        }
    }

    /// Local magnification at a direction: pixels per radian of a small turn away from it
    /// (the mean of the two principal stretches, measured numerically), for sizing regions of
    /// interest.
    pub fn pixels_per_radian(&self, d: &Vector3<f64>) -> Option<f64> {
        let n = d.norm();
        if !n.is_finite() || n <= EPS {
            return None;
        }
        let s = d / n;
        // Two directions perpendicular to s.
        let helper = if s.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let a = s.cross(&helper).normalize();
        let b = s.cross(&a);
        let h = 1e-4;
        let p0 = self.project(&s)?;
        let pa = self.project(&(s + a * h))?;
        let pb = self.project(&(s + b * h))?;
        let la = (pa.0 - p0.0).hypot(pa.1 - p0.1) / h;
        let lb = (pb.0 - p0.0).hypot(pb.1 - p0.1) / h;
        Some(0.5 * (la + lb))
    }
}

/// Radial-tangential distortion of a point on the normalised plane.
fn radtan(mx: f64, my: f64, k1: f64, k2: f64, p1: f64, p2: f64) -> (f64, f64) {
    let r2 = mx * mx + my * my;
    let radial = 1.0 + k1 * r2 + k2 * r2 * r2;
    let dx = 2.0 * p1 * mx * my + p2 * (r2 + 2.0 * mx * mx);
    let dy = p1 * (r2 + 2.0 * my * my) + 2.0 * p2 * mx * my;
    (mx * radial + dx, my * radial + dy)
}

/// Inverts [`radtan`] by fixed-point iteration; `None` if it does not converge.
fn undistort(x: f64, y: f64, k1: f64, k2: f64, p1: f64, p2: f64) -> Option<(f64, f64)> {
    let (mut mx, mut my) = (x, y);
    for _ in 0..100 {
        let (dx, dy) = radtan(mx, my, k1, k2, p1, p2);
        let (ex, ey) = (x - dx, y - dy);
        if ex.hypot(ey) < 1e-12 {
            return Some((mx, my));
        }
        mx += ex;
        my += ey;
        if !mx.is_finite() || !my.is_finite() {
            return None;
        }
    }
    let (dx, dy) = radtan(mx, my, k1, k2, p1, p2);
    ((x - dx).hypot(y - dy) < 1e-9).then_some((mx, my))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn omni() -> Lens {
        Lens::OmniRadtan {
            xi: 1.7,
            fx: 1200.0,
            fy: 1195.0,
            cx: 640.0,
            cy: 480.0,
            k1: -0.2,
            k2: 0.05,
            p1: 1e-4,
            p2: -2e-4,
        }
    }

    #[test]
    fn equidistant_radius_is_focal_times_angle() {
        let l = Lens::Equidistant {
            fx: 300.0,
            fy: 300.0,
            cx: 640.0,
            cy: 480.0,
        };
        assert_eq!(l.project(&Vector3::z()), Some((640.0, 480.0)));
        // 45 degrees towards +x: r = 300 * pi/4 to the right of the centre.
        let (u, v) = l.project(&Vector3::new(1.0, 0.0, 1.0)).unwrap();
        assert!((u - (640.0 + 300.0 * std::f64::consts::FRAC_PI_4)).abs() < 1e-9);
        assert!((v - 480.0).abs() < 1e-9);
        // 90 degrees (the horizon) towards +y: r = 300 * pi/2 below the centre.
        let (_, v) = l.project(&Vector3::new(0.0, 2.0, 0.0)).unwrap();
        assert!((v - (480.0 + 300.0 * std::f64::consts::FRAC_PI_2)).abs() < 1e-9);
        // Magnification on the axis is f pixels per radian.
        assert!((l.pixels_per_radian(&Vector3::z()).unwrap() - 300.0).abs() < 0.1);
        assert_eq!(l.project(&Vector3::zeros()), None);
    }

    #[test]
    fn both_models_round_trip() {
        let eq = Lens::Equidistant {
            fx: 310.0,
            fy: 305.0,
            cx: 641.0,
            cy: 479.0,
        };
        for lens in [eq, omni()] {
            for d in [
                Vector3::new(0.1, -0.2, 1.0),
                Vector3::new(-0.8, 0.5, 0.4),
                Vector3::new(0.0, 0.3, 1.0),
            ] {
                let px = lens.project(&d).unwrap();
                let back = lens.unproject(px).unwrap();
                let err = (back - d.normalize()).norm();
                assert!(err < 1e-8, "{lens:?} {d:?}: {err}");
            }
        }
    }

    #[test]
    fn omni_without_distortion_matches_its_formula() {
        let l = Lens::OmniRadtan {
            xi: 1.0,
            fx: 500.0,
            fy: 500.0,
            cx: 0.0,
            cy: 0.0,
            k1: 0.0,
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
        };
        // xi = 1: stereographic, u = f * tan(theta / 2) towards x.
        let theta: f64 = 1.2;
        let (u, v) = l
            .project(&Vector3::new(theta.sin(), 0.0, theta.cos()))
            .unwrap();
        assert!((u - 500.0 * (theta / 2.0).tan()).abs() < 1e-9);
        assert!(v.abs() < 1e-12);
        // Straight behind the sphere there is no image.
        assert_eq!(l.project(&Vector3::new(0.0, 0.0, -1.0)), None);
    }

    #[test]
    fn mutable_view_matches_the_named_parameters() {
        for mut lens in [
            omni(),
            Lens::Equidistant {
                fx: 1.0,
                fy: 2.0,
                cx: 3.0,
                cy: 4.0,
            },
        ] {
            let before = lens.parameters();
            for (i, (_, v)) in lens.parameters_mut().into_iter().enumerate() {
                *v += i as f64 + 1.0;
            }
            let after = lens.parameters();
            assert_eq!(before.len(), after.len());
            for (i, ((n0, v0), (n1, v1))) in before.iter().zip(&after).enumerate() {
                assert_eq!(n0, n1);
                assert_eq!(*v1, v0 + i as f64 + 1.0, "{n0}");
            }
        }
        assert_eq!(omni().model_name(), "omni-radtan");
    }

    #[test]
    fn checks_name_the_bad_parameter() {
        let l = Lens::Equidistant {
            fx: f64::NAN,
            fy: 1.0,
            cx: 0.0,
            cy: 0.0,
        };
        assert!(l.check().unwrap_err().contains("fx"));
        let l = Lens::Equidistant {
            fx: -1.0,
            fy: 1.0,
            cx: 0.0,
            cy: 0.0,
        };
        assert!(l.check().unwrap_err().contains("positive"));
        assert!(omni().check().is_ok());
    }
}
