//! Tightening a candidate's box on the object the image shows.
//!
//! A track candidate's box is sized for the largest airframe plus the track's position error,
//! so a small UAV fills a fraction of it, off centre, and shrinks to a few pixels in the
//! classifier's crop. Against the sky, the UAV is the region that differs most from the box's
//! typical colour: the box's per-channel median is its background, pixels that differ from it
//! by more than `k` times the box's robust spread of differences (and at least `min_diff`) are
//! the object's, and the 8-connected region with the most difference, weighted by closeness to
//! the box's centre (where the track says the UAV is), is kept. The new box is that region's
//! bounding square widened by `margin`, inside the old box. Written here because it is a few
//! dozen lines over `image`'s pixels; no crate offers this one step.

use image::RgbImage;
use mmuav_camera::Roi;
use serde::{Deserialize, Serialize};

/// How boxes are tightened.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Refine {
    /// Object pixels differ from the box's median by more than `k` × the median difference.
    pub k: f64,
    /// ... and by at least this much (sum over the three channels, 0..765).
    pub min_diff: f64,
    /// The new box's side over the region's larger extent.
    pub margin: f64,
    /// Smallest side of the new box, pixels.
    pub min_side: u32,
    /// Regions smaller than this many pixels are noise.
    pub min_area: usize,
}

impl Default for Refine {
    fn default() -> Self {
        Refine {
            k: 6.0,
            min_diff: 45.0,
            margin: 1.5,
            min_side: 12,
            min_area: 3,
        }
    }
}

/// Per-channel median of a box of `img`, via 256-bin histograms.
fn median_colour(img: &RgbImage, roi: &Roi) -> [f64; 3] {
    let mut hist = [[0u32; 256]; 3];
    for y in roi.y..roi.y + roi.h {
        for x in roi.x..roi.x + roi.w {
            let p = img.get_pixel(x, y).0;
            for c in 0..3 {
                hist[c][usize::from(p[c])] += 1;
            }
        }
    }
    let half = u64::from(roi.w) * u64::from(roi.h) / 2;
    hist.map(|h| {
        let mut acc = 0u64;
        for (v, n) in h.iter().enumerate() {
            acc += u64::from(*n);
            if acc > half {
                return v as f64;
            }
        }
        255.0
    })
}

/// Grey level the sky is mapped to by [`against_sky`]: below white, so that an object
/// brighter than its sky (a white airframe in sunlight) keeps some range.
pub const SKY_GREY: f64 = 160.0;

/// Rec. 601 luma of an RGB value (0..255).
fn luma(p: [f64; 3]) -> f64 {
    0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2]
}

/// The crop against its own sky: every pixel's luma over the luma of the crop's median
/// colour, as a grey level with the sky at [`SKY_GREY`]. Seen from below, a UAV is lit by the
/// ground and the sky behind it is what sets the camera's exposure, so what the airframe
/// shows is how much darker (or lighter) than its sky it is, and its shape. A ratio keeps
/// that and drops what changes from one recording to another: the sky's colour, the time of
/// day, the exposure. (An earlier version moved each channel's median to mid-grey by
/// subtraction; that turned a black airframe against a blue sky brown, a colour that
/// depended on the sky, and crop classifiers trained on it did not carry to recordings they
/// had not seen.)
pub fn against_sky(crop: &RgbImage) -> RgbImage {
    let all = Roi {
        x: 0,
        y: 0,
        w: crop.width(),
        h: crop.height(),
    };
    if all.w == 0 || all.h == 0 {
        return crop.clone();
    }
    let sky = luma(median_colour(crop, &all)).max(1.0);
    let mut out = crop.clone();
    for p in out.pixels_mut() {
        let l = luma(p.0.map(f64::from));
        let v = (l / sky * SKY_GREY).round().clamp(0.0, 255.0) as u8;
        p.0 = [v; 3];
    }
    out
}

impl Refine {
    /// The tightened box of `roi` in `img`; `None` where the box lies outside the image or no
    /// region stands out. `span_px` is the object's expected span (the track's range says it):
    /// regions are weighted by closeness to the box's centre on that scale (at least a sixth
    /// of the box), and a region far larger than it (a tree, a roof edge) counts for less.
    pub fn apply(&self, img: &RgbImage, roi: &Roi, span_px: f64) -> Option<Roi> {
        let inside = roi.w > 0
            && roi.h > 0
            && u64::from(roi.x) + u64::from(roi.w) <= u64::from(img.width())
            && u64::from(roi.y) + u64::from(roi.h) <= u64::from(img.height());
        if !inside {
            return None;
        }
        let med = median_colour(img, roi);
        let (w, h) = (roi.w as usize, roi.h as usize);
        let diff: Vec<f64> = (0..w * h)
            .map(|i| {
                let p = img
                    .get_pixel(roi.x + (i % w) as u32, roi.y + (i / w) as u32)
                    .0;
                (0..3).map(|c| (f64::from(p[c]) - med[c]).abs()).sum()
            })
            .collect();
        let mut sorted = diff.clone();
        sorted.sort_by(f64::total_cmp);
        let spread = sorted[sorted.len() / 2];
        let thr = (self.k * spread).max(self.min_diff);
        let mut label = vec![0u32; w * h];
        let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
        let span = if span_px.is_finite() && span_px > 0.0 {
            span_px
        } else {
            w.max(h) as f64
        };
        let sigma2 = (0.35 * span).max(w.max(h) as f64 / 8.0).powi(2);
        let mut best: Option<(f64, [usize; 4])> = None;
        let mut next = 0u32;
        let mut stack = Vec::new();
        for start in 0..w * h {
            if label[start] != 0 || diff[start] <= thr {
                continue;
            }
            next += 1;
            label[start] = next;
            stack.push(start);
            let (mut area, mut strength, mut sx, mut sy) = (0usize, 0.0, 0.0, 0.0);
            let mut bb = [usize::MAX, usize::MAX, 0, 0];
            while let Some(i) = stack.pop() {
                let (x, y) = (i % w, i / w);
                area += 1;
                strength += diff[i];
                sx += diff[i] * x as f64;
                sy += diff[i] * y as f64;
                bb = [bb[0].min(x), bb[1].min(y), bb[2].max(x), bb[3].max(y)];
                for (dx, dy) in [
                    (-1i64, -1i64),
                    (0, -1),
                    (1, -1),
                    (-1, 0),
                    (1, 0),
                    (-1, 1),
                    (0, 1),
                    (1, 1),
                ] {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let j = ny as usize * w + nx as usize;
                    if label[j] == 0 && diff[j] > thr {
                        label[j] = next;
                        stack.push(j);
                    }
                }
            }
            if area < self.min_area {
                continue;
            }
            let (mx, my) = (sx / strength, sy / strength);
            let d2 = (mx - cx).powi(2) + (my - cy).powi(2);
            let extent = (bb[2] - bb[0] + 1).max(bb[3] - bb[1] + 1) as f64;
            let oversize = (extent / (0.75 * span)).max(1.0);
            let score = strength * (-d2 / (2.0 * sigma2)).exp() / oversize.powi(6);
            if best.as_ref().is_none_or(|(s, _)| score > *s) {
                best = Some((score, bb));
            }
        }
        let (_, bb) = best?;
        let extent = (bb[2] - bb[0] + 1).max(bb[3] - bb[1] + 1) as f64;
        let side = (extent * self.margin)
            .max(f64::from(self.min_side))
            .min(f64::from(roi.w.min(roi.h)));
        let mid_x = f64::from(roi.x) + (bb[0] + bb[2] + 1) as f64 / 2.0;
        let mid_y = f64::from(roi.y) + (bb[1] + bb[3] + 1) as f64 / 2.0;
        let clamp = |lo: f64, start: u32, len: u32| {
            lo.round()
                .max(f64::from(start))
                .min(f64::from(start + len) - side.round())
        };
        let s = side.round() as u32;
        Some(Roi {
            x: clamp(mid_x - side / 2.0, roi.x, roi.w) as u32,
            y: clamp(mid_y - side / 2.0, roi.y, roi.h) as u32,
            w: s,
            h: s,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;

    /// A sky gradient with a dark 10×6 body at (70, 40) and a faint bird-sized speck far off.
    fn scene() -> RgbImage {
        RgbImage::from_fn(120, 100, |x, y| {
            if (70..80).contains(&x) && (40..46).contains(&y) {
                Rgb([40, 40, 45])
            } else if (5..7).contains(&x) && (90..92).contains(&y) {
                Rgb([90, 90, 90])
            } else {
                Rgb([120 + (y / 10) as u8, 150 + (x / 20) as u8, 220])
            }
        })
    }

    #[test]
    fn the_box_closes_on_the_body() {
        let img = scene();
        let roi = Roi {
            x: 10,
            y: 5,
            w: 100,
            h: 90,
        };
        let r = Refine::default().apply(&img, &roi, 12.0).unwrap();
        // The body is 10 px wide: the box is 15 px, centred on (75, 43).
        assert_eq!((r.w, r.h), (15, 15));
        let (mx, my) = (r.x + r.w / 2, r.y + r.h / 2);
        assert!(mx.abs_diff(75) <= 1 && my.abs_diff(43) <= 1, "{r:?}");
        assert!(r.x >= roi.x && r.y >= roi.y);
    }

    #[test]
    fn against_sky_is_the_ratio_to_the_sky_whatever_its_colour() {
        // One dark object (a fifth of the sky's light in every channel) before a blue and
        // before an orange sky: the same grey, the sky at SKY_GREY.
        for sky in [[100u8, 160, 230], [230, 150, 60]] {
            let crop = RgbImage::from_fn(10, 10, |x, _| {
                if x < 2 {
                    Rgb(sky.map(|v| v / 5))
                } else {
                    Rgb(sky)
                }
            });
            let n = against_sky(&crop);
            assert_eq!(n.get_pixel(5, 5).0, [SKY_GREY as u8; 3]);
            let dark = n.get_pixel(0, 0).0;
            assert!(dark[0] == dark[1] && dark[1] == dark[2]);
            assert!(
                (f64::from(dark[0]) - SKY_GREY / 5.0).abs() <= 1.5,
                "{dark:?}"
            );
        }
    }

    #[test]
    fn plain_sky_or_a_box_outside_the_image_gives_nothing() {
        let sky = RgbImage::from_fn(60, 60, |x, y| {
            Rgb([120 + (y / 10) as u8, 150 + (x / 20) as u8, 220])
        });
        let roi = Roi {
            x: 0,
            y: 0,
            w: 60,
            h: 60,
        };
        assert!(Refine::default().apply(&sky, &roi, 12.0).is_none());
        let near = Roi {
            x: 60,
            y: 30,
            w: 30,
            h: 30,
        };
        assert!(Refine::default().apply(&scene(), &near, 12.0).is_some());
        let far = Roi {
            x: 115,
            y: 0,
            w: 20,
            h: 20,
        };
        assert!(Refine::default().apply(&scene(), &far, 12.0).is_none());
    }
}
