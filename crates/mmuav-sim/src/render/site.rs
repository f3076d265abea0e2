//! A site: where the rig stood. Its skyline (buildings, trees and distant hills at the rim of
//! the fisheye views, as silhouettes over azimuth and elevation) and its weather ([`Sky`])
//! are drawn from the site's own seed, so sequences recorded at one site look alike and
//! sequences from different sites differ. Rim objects are far (tens of metres) against the
//! views' 0.1 m baseline, so both views see the same skyline.

use rand::Rng;
use std::f64::consts::{PI, TAU};

use super::colour::{jitter, mix, scale, Rgb};
use super::noise::{Noise1, Noise2};
use super::sky::Sky;
use crate::seed::{self, Split};

/// Azimuth bins of the skyline tables.
const BINS: usize = 2048;

/// The silhouettes around the rig, per azimuth bin: elevations in radians.
#[derive(Debug, Clone, PartialEq)]
pub struct Skyline {
    /// Top of the distant hills or tree line.
    hills: Vec<f32>,
    /// Top of the buildings (0: none), and which building.
    building: Vec<f32>,
    building_id: Vec<u8>,
    /// Tree crowns: bottom and top (top 0: none; a trunk's bin has bottom 0).
    tree_lo: Vec<f32>,
    tree_hi: Vec<f32>,
    /// Per building: colour and floor height (elevation).
    facades: Vec<(Rgb, f32)>,
    tree: Rgb,
    hill: Rgb,
    ground: Rgb,
    leaves: Noise2,
}

/// One site: its skyline and weather.
#[derive(Debug, Clone, PartialEq)]
pub struct Site {
    pub index: usize,
    pub skyline: Skyline,
    pub sky: Sky,
}

/// The seed of site `site` of `split`.
pub fn site_seed(master: u64, split: Split, site: usize) -> u64 {
    seed::stream_seed(
        seed::sequence_seed(master ^ seed::fnv1a("camera-site"), split, site),
        "site",
    )
}

impl Site {
    /// Draws site `index` from its seed.
    pub fn draw(index: usize, site_seed: u64) -> Self {
        let mut rng = seed::rng(site_seed);
        let sky = Sky::draw(&mut rng);
        let skyline = Skyline::draw(&mut rng);
        Site {
            index,
            skyline,
            sky,
        }
    }
}

fn bin_of(az: f64) -> usize {
    ((az.rem_euclid(TAU) / TAU * BINS as f64) as usize).min(BINS - 1)
}

fn az_of(bin: usize) -> f64 {
    (bin as f64 + 0.5) / BINS as f64 * TAU
}

/// Smallest angle between two azimuths.
fn az_gap(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(TAU);
    d.min(TAU - d)
}

/// Building colours: concrete, beige, brick, glass, white, dark.
const FACADES: [Rgb; 6] = [
    [0.55, 0.55, 0.53],
    [0.62, 0.56, 0.45],
    [0.45, 0.28, 0.22],
    [0.35, 0.42, 0.5],
    [0.75, 0.75, 0.72],
    [0.3, 0.3, 0.32],
];

impl Skyline {
    /// Draws a skyline: open (few buildings), suburban or urban, with trees and hills.
    pub fn draw<R: Rng>(rng: &mut R) -> Self {
        let u: f64 = rng.random();
        let n_buildings = if u < 0.35 {
            rng.random_range(0..3)
        } else if u < 0.75 {
            rng.random_range(2..7)
        } else {
            rng.random_range(5..11)
        };
        let n_trees = rng.random_range(2..20);
        let mut s = Skyline {
            hills: Self::hills(rng),
            building: vec![0.0; BINS],
            building_id: vec![0; BINS],
            tree_lo: vec![0.0; BINS],
            tree_hi: vec![0.0; BINS],
            facades: Vec::new(),
            tree: jitter([0.16, 0.24, 0.13], 0.04, rng),
            hill: jitter([0.3, 0.36, 0.32], 0.04, rng),
            ground: jitter([0.28, 0.29, 0.24], 0.04, rng),
            leaves: Noise2::new(256, rng),
        };
        for _ in 0..n_buildings {
            s.add_building(rng);
        }
        for _ in 0..n_trees {
            s.add_tree(rng);
        }
        if rng.random_bool(0.25) {
            s.add_tree_line(rng);
        }
        s
    }

    fn hills<R: Rng>(rng: &mut R) -> Vec<f32> {
        let base = rng.random_range(0.3f64..2.5).to_radians();
        let amp = rng.random_range(0.5f64..2.5).to_radians();
        let cells = rng.random_range(8..24);
        let noise = Noise1::new(cells, rng);
        (0..BINS)
            .map(|b| {
                (base + amp * f64::from(noise.at(b as f64 / BINS as f64 * cells as f64))) as f32
            })
            .collect()
    }

    /// A flat-roofed block: its roof line at constant height bends down away from the facade's
    /// nearest point; some have a higher, narrower top and an antenna.
    fn add_building<R: Rng>(&mut self, rng: &mut R) {
        let id = self.facades.len().min(255) as u8;
        let floors = rng.random_range(2..12);
        let top = rng.random_range(3.0f64..22.0).to_radians();
        let colour = jitter(FACADES[rng.random_range(0..FACADES.len())], 0.05, rng);
        self.facades.push((colour, (top / floors as f64) as f32));
        let centre = rng.random_range(0.0..TAU);
        let half = rng.random_range(2.0f64..18.0).to_radians();
        let upper = rng.random_bool(0.3).then(|| {
            (
                half * rng.random_range(0.3..0.7),
                top + rng.random_range(2.0f64..6.0).to_radians(),
            )
        });
        let antenna = rng.random_bool(0.2).then(|| {
            (
                centre + rng.random_range(-0.5..0.5) * half,
                top + rng.random_range(2.0f64..5.0).to_radians(),
            )
        });
        for b in 0..BINS {
            let gap = az_gap(az_of(b), centre);
            let mut e = 0.0;
            if gap <= half {
                e = (top.tan() * gap.cos()).atan();
            }
            if let Some((w, t)) = upper {
                if gap <= w {
                    e = (t.tan() * gap.cos()).atan();
                }
            }
            if let Some((a, t)) = antenna {
                if az_gap(az_of(b), a) < 0.2f64.to_radians() {
                    e = e.max(t);
                }
            }
            if e > f64::from(self.building[b]) {
                self.building[b] = e as f32;
                self.building_id[b] = id;
            }
        }
    }

    /// A tree: a round crown with a ragged edge over a trunk.
    fn add_tree<R: Rng>(&mut self, rng: &mut R) {
        let centre = rng.random_range(0.0..TAU);
        let r = rng.random_range(1.5f64..8.0).to_radians();
        let mid = r + rng.random_range(0.5f64..10.0).to_radians();
        let trunk = rng.random_range(0.25f64..0.8).to_radians();
        let rag = Noise1::new(12, rng);
        for b in 0..BINS {
            let gap = az_gap(az_of(b), centre);
            let edge = r * (0.85 + 0.3 * f64::from(rag.at(gap / r * 6.0)));
            if gap < edge {
                let h = (edge * edge - gap * gap).sqrt();
                self.crown(b, mid - 0.8 * h, mid + h);
            }
            if gap < trunk {
                self.crown(b, 0.0, mid);
            }
        }
    }

    /// A belt of trees over an azimuth range.
    fn add_tree_line<R: Rng>(&mut self, rng: &mut R) {
        let start = rng.random_range(0.0..TAU);
        let width = rng.random_range(0.5..PI);
        let height = rng.random_range(3.0f64..9.0).to_radians();
        let rag = Noise1::new(64, rng);
        for b in 0..BINS {
            if (az_of(b) - start).rem_euclid(TAU) < width {
                let top = height * (0.7 + 0.6 * f64::from(rag.at(b as f64 / BINS as f64 * 64.0)));
                self.crown(b, 0.0, top);
            }
        }
    }

    fn crown(&mut self, b: usize, lo: f64, hi: f64) {
        if self.tree_hi[b] <= 0.0 {
            self.tree_lo[b] = lo as f32;
            self.tree_hi[b] = hi as f32;
        } else {
            self.tree_lo[b] = self.tree_lo[b].min(lo as f32);
            self.tree_hi[b] = self.tree_hi[b].max(hi as f32);
        }
    }

    /// The direction (elevation `el`, azimuth `az`, radians; `px` the angle one pixel spans)
    /// composited over the sky colour `behind`: the colour and how much of the pixel the rim
    /// objects cover (0: open sky; clouds show only there).
    pub fn composite(&self, el: f64, az: f64, px: f64, behind: Rgb, sky: &Sky) -> (Rgb, f32) {
        let light = 0.25 + 0.65 * sky.brightness;
        if el < 0.0 {
            return (scale(self.ground, light), 1.0);
        }
        let b = bin_of(az);
        let el32 = el as f32;
        let cover = |top: f32| ((f64::from(top) - el) / px + 0.5).clamp(0.0, 1.0) as f32;
        let mut c = behind;
        let mut opacity = 0.0f32;
        let mut layer = |colour: Rgb, a: f32, c: &mut Rgb| {
            *c = mix(*c, colour, a);
            opacity = opacity + a - opacity * a;
        };
        let hill = mix(scale(self.hill, light), sky.horizon, 0.55);
        layer(hill, cover(self.hills[b]), &mut c);
        let top = self.building[b];
        let facade = self.facades.get(usize::from(self.building_id[b]));
        if let (true, Some(&(colour, floor))) = (top > 0.0, facade) {
            let lit =
                light * (0.7 + 0.3 * (-(az - sky.sun.y.atan2(sky.sun.x)).cos()).max(0.0) as f32);
            let window = if floor > 0.0 && (el32 / floor).fract() < 0.35 {
                0.8
            } else {
                1.0
            };
            let facade = mix(scale(colour, lit * window), sky.horizon, 0.2);
            layer(facade, cover(top), &mut c);
        }
        let hi = self.tree_hi[b];
        if hi > 0.0 && el32 >= self.tree_lo[b] {
            let leaf = 0.75 + 0.5 * self.leaves.at(az.rem_euclid(TAU) / TAU * 256.0, el * 90.0);
            layer(scale(self.tree, light * leaf), cover(hi), &mut c);
        }
        (c, opacity)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_site_is_its_seed() {
        let a = Site::draw(0, site_seed(1, Split::Train, 0));
        let b = Site::draw(0, site_seed(1, Split::Train, 0));
        let c = Site::draw(1, site_seed(1, Split::Train, 1));
        assert_eq!(a, b);
        assert_ne!(a.skyline, c.skyline);
        assert_ne!(site_seed(1, Split::Train, 0), site_seed(1, Split::Test, 0));
    }

    #[test]
    fn below_the_horizon_is_ground_and_the_zenith_is_open() {
        let site = Site::draw(0, site_seed(3, Split::Train, 0));
        let blue = [0.0, 0.0, 1.0];
        let (_, ground) = site.skyline.composite(-0.01, 1.0, 0.003, blue, &site.sky);
        assert_eq!(ground, 1.0);
        let (c, open) = site.skyline.composite(1.5, 1.0, 0.003, blue, &site.sky);
        assert_eq!((c, open), (blue, 0.0));
        // Near the horizon the hills cover every azimuth.
        for b in (0..BINS).step_by(97) {
            let (_, o) = site
                .skyline
                .composite(0.001, az_of(b), 0.003, blue, &site.sky);
            assert_eq!(o, 1.0, "bin {b}");
        }
    }
}
