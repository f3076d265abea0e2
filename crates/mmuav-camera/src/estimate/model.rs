//! What the optimiser moves: one view's rotation, position and lens ([`Model`]), which of their
//! parameters are free ([`Layout`]), and the reprojection error of one correspondence.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};

use super::Free;
use crate::lens::Lens;

/// One usable correspondence of a view: the rig-frame point, the observed pixel in the view's
/// own coordinates, its weight, and its index in the caller's list.
#[derive(Debug, Clone)]
pub(super) struct Obs {
    pub p: Vector3<f64>,
    pub px: (f64, f64),
    pub w: f64,
    pub index: usize,
}

/// A camera as the optimiser sees it: rotation from rig to camera axes, centre, lens.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Model {
    pub rot: Rotation3<f64>,
    pub pos: Vector3<f64>,
    pub lens: Lens,
}

impl Model {
    /// Where a rig-frame point lands in the view (no image-circle or edge test: the error
    /// stays defined, and smooth, just outside them).
    pub fn project(&self, p: &Vector3<f64>) -> Option<(f64, f64)> {
        self.lens.project(&(self.rot * (p - self.pos)))
    }

    /// Projected minus observed pixel.
    pub fn error(&self, o: &Obs) -> Option<(f64, f64)> {
        let (u, v) = self.project(&o.p)?;
        Some((u - o.px.0, v - o.px.1))
    }

    /// Length of the reprojection error; `None` where the point has no image.
    pub fn error_px(&self, o: &Obs) -> Option<f64> {
        self.error(o).map(|(du, dv)| du.hypot(dv))
    }
}

/// One free parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Param {
    /// A small turn of the camera axes about camera axis 0, 1 or 2 (radians), applied on the
    /// left of the current rotation: a local parameterisation, free of the rotation vector's
    /// singularity.
    Rot(usize),
    /// The centre's rig-frame coordinate 0, 1 or 2 (metres).
    Pos(usize),
    /// The lens parameter at this index of [`Lens::parameters`].
    Lens(usize),
}

/// The free parameters of a view, in a fixed order.
#[derive(Debug, Clone)]
pub(super) struct Layout {
    pub params: Vec<(Param, &'static str)>,
}

impl Layout {
    /// The parameters that `free` names, for this lens; an error names a parameter the lens
    /// does not have.
    pub fn new(free: &Free, lens: &Lens) -> Result<Layout, String> {
        let mut params = vec![
            (Param::Rot(0), "rotation_x"),
            (Param::Rot(1), "rotation_y"),
            (Param::Rot(2), "rotation_z"),
        ];
        if free.position {
            params.extend([
                (Param::Pos(0), "position_x"),
                (Param::Pos(1), "position_y"),
                (Param::Pos(2), "position_z"),
            ]);
        }
        let groups: [(bool, &[&'static str]); 4] = [
            (free.focal, &["fx", "fy"]),
            (free.centre, &["cx", "cy"]),
            (free.xi, &["xi"]),
            (free.distortion, &["k1", "k2", "p1", "p2"]),
        ];
        let names = lens.parameters();
        for (on, group) in groups {
            for &name in group.iter().filter(|_| on) {
                let i = names.iter().position(|(n, _)| *n == name).ok_or_else(|| {
                    format!(
                        "the {} lens has no parameter {name} to fit",
                        lens.model_name()
                    )
                })?;
                params.push((Param::Lens(i), name));
            }
        }
        Ok(Layout { params })
    }

    pub fn len(&self) -> usize {
        self.params.len()
    }

    /// The model moved by `delta` (one entry per free parameter).
    pub fn step(&self, m: &Model, delta: &[f64]) -> Model {
        let mut out = m.clone();
        let mut turn = Vector3::zeros();
        let mut lens = out.lens.parameters_mut();
        for ((param, _), &d) in self.params.iter().zip(delta) {
            match *param {
                Param::Rot(a) => turn[a] = d,
                Param::Pos(a) => out.pos[a] += d,
                Param::Lens(i) => {
                    if let Some((_, v)) = lens.get_mut(i) {
                        **v += d;
                    }
                }
            }
        }
        drop(lens);
        if turn != Vector3::zeros() {
            // Kept exactly orthonormal through a unit quaternion (products drift).
            let turned = Rotation3::new(turn) * out.rot;
            out.rot = UnitQuaternion::from_rotation_matrix(&turned).to_rotation_matrix();
        }
        out
    }

    /// The step for numeric differentiation of parameter `j`, in its own unit; also the scale
    /// below which a change of it counts as none.
    pub fn h(&self, m: &Model, j: usize) -> f64 {
        match self.params.get(j).map(|p| p.0) {
            Some(Param::Lens(i)) => {
                let v = m.lens.parameters().get(i).map_or(1.0, |p| p.1);
                1e-6 * v.abs().max(1.0)
            }
            _ => 1e-6,
        }
    }
}
