//! 3-D models as compositions of primitives in the body frame (x forward, y left, z up,
//! metres, origin at the centre the trajectory gives): ellipsoids, boxes and cylinders, each
//! with an albedo and an opacity (spinning rotors are translucent discs). The four UAV types
//! at their real sizes ([`uav_model`]) and a flapping bird ([`bird_model`]). Rays meet the
//! parts analytically ([`Part::hit`]).

use mmuav_core::UavType;
use nalgebra::{Rotation3, Vector3};
use std::f64::consts::{FRAC_PI_4, PI};

use super::colour::Rgb;

type V3 = Vector3<f64>;

/// A primitive in its own frame, centred on the origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Semi-axes.
    Ellipsoid(V3),
    /// Half extents.
    Cuboid(V3),
    /// Along z: radius and half length.
    Cylinder { radius: f64, half: f64 },
}

/// A primitive placed in the body frame, with its surface.
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    pub shape: Shape,
    pub centre: V3,
    /// Part axes to body axes.
    pub rot: Rotation3<f64>,
    pub albedo: Rgb,
    /// 1 opaque; below 1 translucent (rotor discs).
    pub alpha: f32,
    /// Radius of the part's bounding sphere about `centre`.
    pub bound: f64,
}

impl Part {
    pub fn new(shape: Shape, centre: V3, rot: Rotation3<f64>, albedo: Rgb, alpha: f32) -> Self {
        let bound = match shape {
            Shape::Ellipsoid(r) | Shape::Cuboid(r) => r.norm(),
            Shape::Cylinder { radius, half } => radius.hypot(half),
        };
        Part {
            shape,
            centre,
            rot,
            albedo,
            alpha,
            bound,
        }
    }

    /// Where the ray `o + t·d` (body frame, `d` unit) first meets the part, `t > 0`, with the
    /// outward unit normal there (body frame).
    pub fn hit(&self, o: &V3, d: &V3) -> Option<(f64, V3)> {
        let oc = o - self.centre;
        let b = oc.dot(d);
        let c = oc.norm_squared() - self.bound * self.bound;
        if (c > 0.0 && b > 0.0) || b * b < c {
            return None;
        }
        let inv = self.rot.inverse();
        let (lo, ld) = (inv * oc, inv * d);
        let (t, n) = match self.shape {
            Shape::Ellipsoid(r) => hit_ellipsoid(&lo, &ld, &r)?,
            Shape::Cuboid(h) => hit_cuboid(&lo, &ld, &h)?,
            Shape::Cylinder { radius, half } => hit_cylinder(&lo, &ld, radius, half)?,
        };
        Some((t, self.rot * n))
    }

    /// The part moved and resized by `k` about the body origin.
    fn scaled(&self, k: f64) -> Part {
        let shape = match self.shape {
            Shape::Ellipsoid(r) => Shape::Ellipsoid(r * k),
            Shape::Cuboid(h) => Shape::Cuboid(h * k),
            Shape::Cylinder { radius, half } => Shape::Cylinder {
                radius: radius * k,
                half: half * k,
            },
        };
        Part::new(shape, self.centre * k, self.rot, self.albedo, self.alpha)
    }
}

fn hit_ellipsoid(o: &V3, d: &V3, r: &V3) -> Option<(f64, V3)> {
    let (so, sd) = (o.component_div(r), d.component_div(r));
    let a = sd.norm_squared();
    let b = so.dot(&sd);
    let c = so.norm_squared() - 1.0;
    let disc = b * b - a * c;
    if disc < 0.0 || a <= 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    if t <= 0.0 {
        return None;
    }
    let p = o + d * t;
    let n = p.component_div(&r.component_mul(r));
    Some((t, n.normalize()))
}

fn hit_cuboid(o: &V3, d: &V3, h: &V3) -> Option<(f64, V3)> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut axis = 0;
    for k in 0..3 {
        if d[k].abs() < 1e-12 {
            if o[k].abs() > h[k] {
                return None;
            }
            continue;
        }
        let (a, b) = ((-h[k] - o[k]) / d[k], (h[k] - o[k]) / d[k]);
        let (near, far) = if a < b { (a, b) } else { (b, a) };
        if near > t0 {
            t0 = near;
            axis = k;
        }
        t1 = t1.min(far);
    }
    if t0 > t1 || t0 <= 0.0 {
        return None;
    }
    let mut n = V3::zeros();
    n[axis] = -d[axis].signum();
    Some((t0, n))
}

fn hit_cylinder(o: &V3, d: &V3, r: f64, half: f64) -> Option<(f64, V3)> {
    let mut best: Option<(f64, V3)> = None;
    let mut keep = |t: f64, n: V3| {
        if t > 0.0 && best.is_none_or(|(b, _)| t < b) {
            best = Some((t, n));
        }
    };
    let a = d.x * d.x + d.y * d.y;
    if a > 1e-12 {
        let b = o.x * d.x + o.y * d.y;
        let disc = b * b - a * (o.x * o.x + o.y * o.y - r * r);
        if disc >= 0.0 {
            let t = (-b - disc.sqrt()) / a;
            let p = o + d * t;
            if p.z.abs() <= half {
                keep(t, V3::new(p.x, p.y, 0.0) / r);
            }
        }
    }
    if d.z.abs() > 1e-12 {
        for cap in [-half, half] {
            let t = (cap - o.z) / d.z;
            let p = o + d * t;
            if p.x * p.x + p.y * p.y <= r * r {
                keep(t, V3::new(0.0, 0.0, cap.signum()));
            }
        }
    }
    best
}

/// A model: its parts and the radius of a sphere about the origin holding them all.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    pub parts: Vec<Part>,
    pub radius: f64,
}

impl Model {
    pub fn new(parts: Vec<Part>) -> Self {
        let radius = parts
            .iter()
            .map(|p| p.centre.norm() + p.bound)
            .fold(0.0, f64::max);
        Model { parts, radius }
    }

    /// The model resized by `k` about its origin.
    pub fn scaled(&self, k: f64) -> Model {
        Model::new(self.parts.iter().map(|p| p.scaled(k)).collect())
    }
}

fn ident() -> Rotation3<f64> {
    Rotation3::identity()
}

fn yaw(a: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), a)
}

fn ellipsoid(c: [f64; 3], r: [f64; 3], rot: Rotation3<f64>, albedo: Rgb) -> Part {
    Part::new(Shape::Ellipsoid(V3::from(r)), V3::from(c), rot, albedo, 1.0)
}

fn cuboid(c: [f64; 3], h: [f64; 3], rot: Rotation3<f64>, albedo: Rgb) -> Part {
    Part::new(Shape::Cuboid(V3::from(h)), V3::from(c), rot, albedo, 1.0)
}

/// A round bar from `a` to `b`.
fn rod(a: [f64; 3], b: [f64; 3], radius: f64, albedo: Rgb) -> Part {
    let (a, b) = (V3::from(a), V3::from(b));
    let axis = b - a;
    let rot = Rotation3::rotation_between(&V3::z(), &axis)
        .unwrap_or_else(|| Rotation3::from_axis_angle(&Vector3::x_axis(), PI));
    let shape = Shape::Cylinder {
        radius,
        half: 0.5 * axis.norm(),
    };
    Part::new(shape, (a + b) * 0.5, rot, albedo, 1.0)
}

/// A flat box from `a` to `b` (an arm), `w` wide and `t` thick.
fn beam(a: [f64; 3], b: [f64; 3], w: f64, t: f64, albedo: Rgb) -> Part {
    let (a, b) = (V3::from(a), V3::from(b));
    let axis = b - a;
    let half = [0.5 * axis.norm(), 0.5 * w, 0.5 * t];
    let c = (a + b) * 0.5;
    cuboid([c.x, c.y, c.z], half, yaw(axis.y.atan2(axis.x)), albedo)
}

/// A motor and its spinning rotor (a translucent disc) above `at`.
fn rotor(
    at: [f64; 2],
    z: f64,
    motor_r: f64,
    prop_r: f64,
    motor: Rgb,
    prop: Rgb,
    alpha: f32,
) -> [Part; 2] {
    let m = Part::new(
        Shape::Cylinder {
            radius: motor_r,
            half: motor_r * 0.8,
        },
        V3::new(at[0], at[1], z),
        ident(),
        motor,
        1.0,
    );
    let disc = Part::new(
        Shape::Cylinder {
            radius: prop_r,
            half: 0.002,
        },
        V3::new(at[0], at[1], z + motor_r * 0.8 + 0.004),
        ident(),
        prop,
        alpha,
    );
    [m, disc]
}

/// Motor positions at `reach` from the centre, at ±`a` and π ± `b` from the nose.
fn motors(reach: f64, a: f64, b: f64) -> [[f64; 2]; 4] {
    [a, -a, PI - b, PI + b].map(|t| [reach * t.cos(), reach * t.sin()])
}

/// The UAV of type `uav` with body diagonal `diagonal_m` (motor to motor; its real one is
/// [`UavType::diagonal_m`]): everything scales with it, rotors included.
pub fn uav_model(uav: UavType, diagonal_m: f64) -> Model {
    let real = match uav {
        UavType::Phantom4 => phantom4(),
        UavType::Mavic3 => mavic3(),
        UavType::M30 => m30(),
        UavType::M300 => m300(),
    };
    let k = if diagonal_m.is_finite() && diagonal_m > 0.0 {
        diagonal_m / uav.diagonal_m()
    } else {
        1.0
    };
    real.scaled(k)
}

/// White shell with the arms moulded in, grey 9.4" rotors, skids and a gimbal camera.
fn phantom4() -> Model {
    let white = [0.9, 0.9, 0.9];
    let grey = [0.55, 0.55, 0.56];
    let reach = UavType::Phantom4.diagonal_m() / 2.0;
    let mut parts = vec![ellipsoid(
        [0.0, 0.0, 0.01],
        [0.105, 0.085, 0.05],
        ident(),
        white,
    )];
    for m in motors(reach, FRAC_PI_4, FRAC_PI_4) {
        let a = m[1].atan2(m[0]);
        let c = [0.55 * m[0], 0.55 * m[1], 0.01];
        parts.push(ellipsoid(c, [0.55 * reach, 0.024, 0.018], yaw(a), white));
        parts.extend(rotor(m, 0.025, 0.017, 0.12, grey, grey, 0.3));
    }
    for side in [-1.0, 1.0] {
        for end in [-1.0, 1.0] {
            parts.push(rod(
                [0.03 * end, 0.06 * side, -0.03],
                [0.05 * end, 0.095 * side, -0.11],
                0.006,
                white,
            ));
        }
        parts.push(rod(
            [-0.085, 0.095 * side, -0.11],
            [0.085, 0.095 * side, -0.11],
            0.006,
            white,
        ));
    }
    parts.push(ellipsoid(
        [0.06, 0.0, -0.055],
        [0.03, 0.03, 0.03],
        ident(),
        [0.12, 0.12, 0.13],
    ));
    Model::new(parts)
}

/// Grey compact body, folding arms in an X (the front pair wider), dark 9.4" rotors.
fn mavic3() -> Model {
    let grey = [0.42, 0.43, 0.45];
    let dark = [0.28, 0.28, 0.3];
    let reach = UavType::Mavic3.diagonal_m() / 2.0;
    let mut parts = vec![
        ellipsoid([0.0, 0.0, 0.0], [0.11, 0.05, 0.045], ident(), grey),
        ellipsoid([-0.02, 0.0, 0.02], [0.09, 0.045, 0.03], ident(), grey),
        ellipsoid(
            [0.115, 0.0, -0.01],
            [0.025, 0.03, 0.025],
            ident(),
            [0.12, 0.12, 0.13],
        ),
    ];
    let (a, b) = (0.73, 0.87);
    for (i, m) in motors(reach, a, b).into_iter().enumerate() {
        let front = i < 2;
        let root = [if front { 0.06 } else { -0.06 }, 0.04 * m[1].signum(), 0.0];
        parts.push(beam(root, [m[0], m[1], 0.0], 0.022, 0.016, dark));
        let z = if front { 0.012 } else { -0.004 };
        parts.extend(rotor(m, z, 0.016, 0.12, dark, [0.3, 0.3, 0.32], 0.28));
    }
    Model::new(parts)
}

/// Dark grey body, paired arms (the two arms of a side leave it close together), 17"
/// rotors, skids and a gimbal.
fn m30() -> Model {
    let dark = [0.2, 0.21, 0.22];
    let reach = UavType::M30.diagonal_m() / 2.0;
    let mut parts = vec![
        ellipsoid([0.0, 0.0, 0.0], [0.17, 0.085, 0.065], ident(), dark),
        ellipsoid(
            [0.15, 0.0, -0.08],
            [0.045, 0.045, 0.045],
            ident(),
            [0.1, 0.1, 0.11],
        ),
    ];
    for side in [-1.0, 1.0] {
        parts.push(cuboid(
            [0.0, 0.09 * side, 0.0],
            [0.05, 0.02, 0.025],
            ident(),
            dark,
        ));
        for end in [-1.0, 1.0] {
            parts.push(rod(
                [0.06 * end, 0.07 * side, -0.04],
                [0.08 * end, 0.14 * side, -0.2],
                0.01,
                [0.18, 0.18, 0.19],
            ));
        }
        parts.push(rod(
            [-0.13, 0.14 * side, -0.2],
            [0.13, 0.14 * side, -0.2],
            0.01,
            [0.18, 0.18, 0.19],
        ));
    }
    for m in motors(reach, 0.87, 0.87) {
        parts.push(rod(
            [0.03 * m[0].signum(), 0.09 * m[1].signum(), 0.0],
            [m[0], m[1], 0.0],
            0.017,
            dark,
        ));
        parts.extend(rotor(m, 0.02, 0.028, 0.216, dark, [0.16, 0.16, 0.17], 0.28));
    }
    Model::new(parts)
}

/// Large black frame with long round arms, 21" rotors, tall landing gear and a gimbal pod.
fn m300() -> Model {
    let black = [0.07, 0.07, 0.08];
    let reach = UavType::M300.diagonal_m() / 2.0;
    let mut parts = vec![
        cuboid([0.0, 0.0, 0.0], [0.15, 0.12, 0.05], ident(), black),
        ellipsoid([0.0, 0.0, -0.04], [0.13, 0.1, 0.03], ident(), black),
        ellipsoid(
            [0.12, 0.0, -0.12],
            [0.06, 0.05, 0.06],
            ident(),
            [0.2, 0.2, 0.21],
        ),
    ];
    for m in motors(reach, FRAC_PI_4, FRAC_PI_4) {
        parts.push(rod(
            [0.09 * m[0].signum(), 0.09 * m[1].signum(), 0.0],
            [m[0], m[1], 0.0],
            0.02,
            black,
        ));
        parts.extend(rotor(m, 0.03, 0.04, 0.267, black, [0.08, 0.08, 0.09], 0.3));
    }
    for side in [-1.0, 1.0] {
        for end in [-1.0, 1.0] {
            parts.push(rod(
                [0.05 * end, 0.1 * side, -0.05],
                [0.07 * end, 0.22 * side, -0.33],
                0.013,
                black,
            ));
        }
        parts.push(rod(
            [-0.18, 0.22 * side, -0.33],
            [0.18, 0.22 * side, -0.33],
            0.013,
            black,
        ));
    }
    Model::new(parts)
}

/// A bird `span` metres across the wings, the wings raised by `flap` radians (negative:
/// lowered), dark `albedo`.
pub fn bird_model(span: f64, flap: f64, albedo: Rgb) -> Model {
    let s = span;
    let mut parts = vec![
        ellipsoid(
            [0.0, 0.0, 0.0],
            [0.22 * s, 0.06 * s, 0.05 * s],
            ident(),
            albedo,
        ),
        ellipsoid(
            [0.2 * s, 0.0, 0.01 * s],
            [0.05 * s, 0.045 * s, 0.045 * s],
            ident(),
            albedo,
        ),
        cuboid(
            [-0.25 * s, 0.0, 0.0],
            [0.06 * s, 0.05 * s, 0.005 * s],
            ident(),
            albedo,
        ),
    ];
    for side in [-1.0, 1.0] {
        let rot = Rotation3::from_axis_angle(&Vector3::x_axis(), side * flap);
        let reach = rot * V3::new(0.0, side * 0.23 * s, 0.0);
        let c = V3::new(0.02 * s, side * 0.04 * s, 0.0) + reach;
        parts.push(Part::new(
            Shape::Cuboid(V3::new(0.08 * s, 0.23 * s, 0.006 * s)),
            c,
            rot,
            albedo,
            1.0,
        ));
    }
    Model::new(parts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_meet_primitives_where_geometry_says() {
        let down = V3::new(0.0, 0.0, -1.0);
        let from = V3::new(0.0, 0.0, 10.0);
        let e = ellipsoid([0.0, 0.0, 0.0], [1.0, 2.0, 0.5], ident(), [1.0; 3]);
        let (t, n) = e.hit(&from, &down).unwrap();
        assert!((t - 9.5).abs() < 1e-9 && (n - V3::z()).norm() < 1e-9);
        let b = cuboid([0.0, 0.0, 1.0], [1.0, 1.0, 1.0], yaw(0.3), [1.0; 3]);
        let (t, n) = b.hit(&from, &down).unwrap();
        assert!((t - 8.0).abs() < 1e-9 && (n - V3::z()).norm() < 1e-9);
        // A bar along x, hit from above at its middle and missed beyond its end.
        let r = rod([-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.1, [1.0; 3]);
        let (t, _) = r.hit(&from, &down).unwrap();
        assert!((t - 9.9).abs() < 1e-9);
        assert!(r.hit(&V3::new(1.2, 0.0, 10.0), &down).is_none());
        // Behind the ray's origin is no hit.
        assert!(e.hit(&V3::new(0.0, 0.0, -10.0), &down).is_none());
    }

    #[test]
    fn models_have_their_real_sizes() {
        for uav in UavType::ALL {
            let m = uav_model(uav, uav.diagonal_m());
            // Motor to motor is the type's diagonal; with the rotors the model is wider.
            assert!(
                m.radius > uav.diagonal_m() / 2.0 && m.radius < uav.diagonal_m(),
                "{uav:?} {}",
                m.radius
            );
        }
        let big = uav_model(UavType::M300, UavType::M300.diagonal_m());
        let small = uav_model(UavType::M300, UavType::Mavic3.diagonal_m());
        let k = UavType::Mavic3.diagonal_m() / UavType::M300.diagonal_m();
        assert!((small.radius / big.radius - k).abs() < 1e-9);
        assert!(bird_model(0.6, 0.3, [0.1; 3]).radius < 0.6);
    }
}
