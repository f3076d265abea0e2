//! The sky: a zenith-to-horizon gradient whose colours depend on the weather (clear, hazy,
//! overcast, evening), the sun (a saturated disc with bloom and an aureole, hidden when
//! overcast), the colour of clouds in each direction, and the light the sky and the ground
//! cast on an object (for the UAV's and the birds' shading). Directions are unit vectors in
//! the rig frame (z up).

use nalgebra::Vector3;
use rand::Rng;
use std::f64::consts::TAU;

use super::colour::{add, jitter, mix, scale, Rgb};

/// The weather of a site.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SkyKind {
    Clear,
    Hazy,
    Overcast,
    Evening,
}

impl SkyKind {
    /// Draws a kind: clear 40 %, hazy 25 %, overcast 20 %, evening 15 %.
    pub fn draw<R: Rng>(rng: &mut R) -> Self {
        let u: f64 = rng.random();
        if u < 0.40 {
            SkyKind::Clear
        } else if u < 0.65 {
            SkyKind::Hazy
        } else if u < 0.85 {
            SkyKind::Overcast
        } else {
            SkyKind::Evening
        }
    }
}

/// Fraction of the light from above that the ground sends back up.
const GROUND_REFLECTANCE: f32 = 0.4;

/// Angular radius of the sun's saturated core (the disc with the lens's glare), radians.
const SUN_CORE_RAD: f64 = 0.012;

/// A sky: colours, the sun and the cloud cover.
#[derive(Debug, Clone, PartialEq)]
pub struct Sky {
    pub kind: SkyKind,
    pub zenith: Rgb,
    /// The horizon away from the sun, and towards it.
    pub horizon: Rgb,
    pub horizon_sun: Rgb,
    /// Clouds away from the sun.
    pub cloud: Rgb,
    pub sun_colour: Rgb,
    /// Towards the sun (unit, rig frame).
    pub sun: Vector3<f64>,
    /// Fraction of the sky under cloud.
    pub cover: f32,
    /// Whether the sun's disc shows (not through an overcast).
    pub disc: bool,
    /// Strength of the glow around the sun.
    pub glow: f32,
    /// How strongly clouds show over the sky (haze washes them out).
    pub cloud_opacity: f32,
    /// Overall light on objects (1: a clear noon).
    pub brightness: f32,
}

/// A unit direction from elevation and azimuth (radians).
pub fn direction(el: f64, az: f64) -> Vector3<f64> {
    Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
}

impl Sky {
    /// Draws a site's sky: its kind, colours (jittered) and the sun.
    pub fn draw<R: Rng>(rng: &mut R) -> Self {
        let kind = SkyKind::draw(rng);
        let (zenith, horizon, horizon_sun, cloud, sun_colour) = palette(kind);
        let (el_deg, cover, glow, opacity, brightness) = match kind {
            SkyKind::Clear => (
                rng.random_range(20.0..70.0),
                rng.random_range(0.02..0.35),
                1.0,
                0.95,
                1.0,
            ),
            SkyKind::Hazy => (
                rng.random_range(15.0..65.0),
                rng.random_range(0.1..0.45),
                1.4,
                0.6,
                0.9,
            ),
            SkyKind::Overcast => (
                rng.random_range(20.0..60.0),
                rng.random_range(0.75..0.97),
                0.35,
                1.0,
                0.7,
            ),
            SkyKind::Evening => (
                rng.random_range(2.0..12.0),
                rng.random_range(0.05..0.4),
                1.2,
                0.9,
                0.55,
            ),
        };
        let az = rng.random_range(0.0..TAU);
        let j = 0.04;
        Sky {
            kind,
            zenith: jitter(zenith, j, rng),
            horizon: jitter(horizon, j, rng),
            horizon_sun: jitter(horizon_sun, j, rng),
            cloud: jitter(cloud, j, rng),
            sun_colour,
            sun: direction(f64::to_radians(el_deg), az),
            cover,
            disc: kind != SkyKind::Overcast,
            glow,
            cloud_opacity: opacity,
            brightness,
        }
    }

    /// The same site's sky on another recording: the sun moved by up to ~1°, the cover by up
    /// to ±0.08, the exposure by ±4 %.
    pub fn varied<R: Rng>(&self, rng: &mut R) -> Self {
        let el = self.sun.z.clamp(-1.0, 1.0).asin() + rng.random_range(-0.01..0.01);
        let az = self.sun.y.atan2(self.sun.x) + rng.random_range(-0.02..0.02);
        let k = rng.random_range(0.96f32..1.04);
        Sky {
            sun: direction(el.max(0.02), az),
            cover: (self.cover + rng.random_range(-0.08f32..0.08)).clamp(0.0, 0.98),
            zenith: scale(self.zenith, k),
            horizon: scale(self.horizon, k),
            horizon_sun: scale(self.horizon_sun, k),
            ..self.clone()
        }
    }

    /// Weight of the horizon colour at a direction: 0 at the zenith, 1 at the horizon.
    fn horizon_weight(d: &Vector3<f64>) -> f32 {
        (1.0 - d.z.max(0.0) as f32).powi(4)
    }

    /// Angle between `d` and the sun, radians.
    pub fn sun_angle(&self, d: &Vector3<f64>) -> f64 {
        d.dot(&self.sun).clamp(-1.0, 1.0).acos()
    }

    /// The clear sky (no clouds) in direction `d`, the sun included.
    pub fn radiance(&self, d: &Vector3<f64>) -> Rgb {
        let h = Self::horizon_weight(d);
        let flat = (d.x.hypot(d.y), self.sun.x.hypot(self.sun.y));
        let cos_az = if flat.0 > 1e-9 && flat.1 > 1e-9 {
            ((d.x * self.sun.x + d.y * self.sun.y) / (flat.0 * flat.1)) as f32
        } else {
            0.0
        };
        let towards = (0.5 + 0.5 * cos_az).powi(2);
        let base = mix(self.zenith, mix(self.horizon, self.horizon_sun, towards), h);
        let g = self.sun_angle(d);
        let mut glow = self.glow * (0.25 * (-g / 0.6).exp() + 0.5 * (-g / 0.1).exp()) as f32;
        if self.disc {
            glow += if g < SUN_CORE_RAD {
                3.0
            } else {
                3.0 * (-(g - SUN_CORE_RAD) / 0.02).exp() as f32
            };
        }
        add(base, scale(self.sun_colour, glow))
    }

    /// The colour of a cloud in direction `d`: lit edges towards the sun.
    pub fn cloud_colour(&self, d: &Vector3<f64>) -> Rgb {
        let g = self.sun_angle(d);
        let lit = if self.disc {
            0.7 * (-g / 0.25).exp() as f32
        } else {
            0.15 * (-g / 0.5).exp() as f32
        };
        let horizon = Self::horizon_weight(d);
        add(
            mix(self.cloud, self.horizon, 0.5 * horizon),
            scale(self.sun_colour, lit),
        )
    }

    /// How much a cloud shows over the sky in direction `d` (0..1): it fades into the haze
    /// towards the horizon.
    pub fn cloud_weight(&self, d: &Vector3<f64>) -> f32 {
        if d.z <= 0.0 {
            return 0.0;
        }
        self.cloud_opacity * (1.0 - 0.8 * Self::horizon_weight(d))
    }

    /// The light falling on a surface with unit normal `n` (rig frame): skylight from above,
    /// light bounced off the ground from below (a bright ground, so an underside keeps some
    /// colour), the sun where the surface faces it. An albedo times this is the surface's
    /// colour in the image.
    pub fn light_on(&self, n: &Vector3<f64>) -> Rgb {
        let up = n.z as f32;
        let sun_strength = if self.disc { 1.0 } else { 0.3 };
        let skylight = scale(mix(self.zenith, self.horizon, 0.5), 0.8);
        let sun_down = scale(self.sun_colour, sun_strength * self.sun.z.max(0.0) as f32);
        let ground = scale(add(skylight, sun_down), GROUND_REFLECTANCE);
        let facing = n.dot(&self.sun).max(0.0) as f32;
        let light = add(
            add(
                scale(skylight, 0.5 + 0.5 * up),
                scale(ground, 0.5 - 0.5 * up),
            ),
            scale(self.sun_colour, sun_strength * facing),
        );
        scale(light, 0.75 * self.brightness)
    }

    /// The exposure factor of an object seen in direction `view`: darker against the sun's
    /// glare (backlit), 1 elsewhere.
    pub fn backlight(&self, view: &Vector3<f64>) -> f32 {
        if !self.disc {
            return 1.0;
        }
        let g = self.sun_angle(&view.normalize()) / 0.3;
        1.0 - 0.55 * (-g * g).exp() as f32
    }
}

/// Zenith, horizon (away from the sun, towards it), clouds and sunlight of a kind.
fn palette(kind: SkyKind) -> (Rgb, Rgb, Rgb, Rgb, Rgb) {
    match kind {
        SkyKind::Clear => (
            [0.18, 0.38, 0.78],
            [0.64, 0.77, 0.92],
            [0.78, 0.84, 0.92],
            [0.94, 0.95, 0.97],
            [1.0, 0.97, 0.9],
        ),
        SkyKind::Hazy => (
            [0.46, 0.6, 0.8],
            [0.82, 0.85, 0.88],
            [0.9, 0.9, 0.88],
            [0.92, 0.92, 0.93],
            [1.0, 0.96, 0.88],
        ),
        SkyKind::Overcast => (
            [0.74, 0.75, 0.77],
            [0.82, 0.83, 0.84],
            [0.86, 0.86, 0.86],
            [0.55, 0.56, 0.58],
            [1.0, 1.0, 0.98],
        ),
        SkyKind::Evening => (
            [0.13, 0.2, 0.45],
            [0.52, 0.48, 0.62],
            [0.98, 0.62, 0.36],
            [0.62, 0.5, 0.55],
            [1.0, 0.78, 0.5],
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn luma(c: Rgb) -> f32 {
        0.3 * c[0] + 0.59 * c[1] + 0.11 * c[2]
    }

    #[test]
    fn the_sun_is_brightest_and_clear_zeniths_are_blue() {
        let mut r = crate::seed::rng(5);
        for _ in 0..20 {
            let sky = Sky::draw(&mut r);
            let at_sun = sky.radiance(&sky.sun);
            let away = sky.radiance(&-Vector3::new(sky.sun.x, sky.sun.y, -sky.sun.z));
            assert!(luma(at_sun) > luma(away), "{sky:?}");
            if sky.kind == SkyKind::Clear {
                let z = sky.radiance(&Vector3::z());
                assert!(z[2] > z[0], "{z:?}");
            }
            // Lit from above more than from below, and an object is darker against the sun.
            assert!(luma(sky.light_on(&Vector3::z())) > luma(sky.light_on(&-Vector3::z())));
            if sky.disc {
                assert!(sky.backlight(&sky.sun) < 0.5 && sky.backlight(&-sky.sun) > 0.99);
            }
        }
    }

    #[test]
    fn directions_are_unit_and_point_where_asked() {
        let d = direction(0.5, 1.0);
        assert!((d.norm() - 1.0).abs() < 1e-12);
        assert!((d.z.asin() - 0.5).abs() < 1e-12 && (d.y.atan2(d.x) - 1.0).abs() < 1e-12);
    }
}
