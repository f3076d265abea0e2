//! Calibration from a labelled split without any trained part: the UAV's blobs against a
//! still background ([`crate::blobs`]) are paired with the 3-D ground truth at the frame's
//! time ([`correspondences`]), and `mmuav_camera::estimate` fits each view to them, robust to
//! the blobs that are clouds, birds or the sun.

use image::RgbImage;
use mmuav_camera::{estimate::Correspondence, Pixel, Rig};
use mmuav_core::{Point, Timestamp};

use crate::blobs::{blobs, median_background, BlobConfig};

/// Frames of one sequence, all downscaled by `scale` (1: full size), with their times.
#[derive(Debug, Clone)]
pub struct SampledFrames {
    pub scale: u32,
    pub frames: Vec<(Timestamp, RgbImage)>,
}

/// A downscaled pixel's centre in full-size pixels (box downscale: downscaled pixel `i`
/// covers full-size pixels `i·s ..= i·s + s − 1`).
pub fn full_size(u: f64, v: f64, scale: u32) -> Pixel {
    let s = f64::from(scale.max(1));
    Pixel {
        u: u * s + (s - 1.0) / 2.0,
        v: v * s + (s - 1.0) / 2.0,
    }
}

/// The view whose columns hold full-size column `u`.
pub fn view_of(rig: &Rig, u: f64) -> Option<usize> {
    rig.cameras
        .iter()
        .position(|c| u >= f64::from(c.offset_x) - 0.5 && u < f64::from(c.offset_x + c.width) - 0.5)
}

/// One correspondence per view and frame: the strongest blob in that view against the true
/// UAV position at the frame's time (`truth_at`; frames without truth give none). The blobs'
/// background is the median of the sequence's frames.
pub fn correspondences(
    rig: &Rig,
    seq: &SampledFrames,
    truth_at: impl Fn(Timestamp) -> Option<Point>,
    cfg: &BlobConfig,
) -> Vec<Correspondence> {
    let refs: Vec<&RgbImage> = seq.frames.iter().map(|(_, f)| f).collect();
    let Some(bg) = median_background(&refs) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (t, frame) in &seq.frames {
        let Some(point) = truth_at(*t) else {
            continue;
        };
        let mut taken = vec![false; rig.cameras.len()];
        for b in blobs(frame, &bg, cfg) {
            let pixel = full_size(b.u, b.v, seq.scale);
            let Some(view) = view_of(rig, pixel.u) else {
                continue;
            };
            if taken[view] {
                continue;
            }
            taken[view] = true;
            out.push(Correspondence {
                view,
                point,
                pixel,
                weight: None,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Rgb;

    #[test]
    fn downscaled_pixels_map_to_the_centre_of_their_block() {
        // Scale 4: downscaled pixel 0 covers 0..=3, centre 1.5.
        assert_eq!(full_size(0.0, 2.0, 4), Pixel { u: 1.5, v: 9.5 });
        assert_eq!(full_size(3.0, 1.0, 1), Pixel { u: 3.0, v: 1.0 });
        let rig = Rig::mmaud_default();
        assert_eq!(view_of(&rig, 10.0), Some(0));
        assert_eq!(view_of(&rig, 1300.0), Some(1));
        assert_eq!(view_of(&rig, 2600.0), None);
    }

    #[test]
    fn a_dark_spot_at_the_projection_pairs_with_the_truth() {
        let rig = Rig::mmaud_default();
        let scale = 4;
        let (w, h) = (rig.width / scale, rig.height / scale);
        // The UAV at five places; drawn where the rig projects it (both views).
        let points: Vec<Point> = (0..5)
            .map(|i| Point::new(-4.0 + 2.0 * f64::from(i), 1.0, 8.0))
            .collect();
        let frames: Vec<(Timestamp, RgbImage)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let mut img = RgbImage::from_pixel(w, h, Rgb([120, 170, 230]));
                for (_, px) in rig.project(p) {
                    let (cu, cv) = ((px.u / 4.0) as u32, (px.v / 4.0) as u32);
                    for y in cv - 1..=cv + 1 {
                        for x in cu - 1..=cu + 1 {
                            img.put_pixel(x, y, Rgb([10, 10, 10]));
                        }
                    }
                }
                (Timestamp::from_micros(i as i64 * 100_000), img)
            })
            .collect();
        let seq = SampledFrames { scale, frames };
        let truth = |t: Timestamp| points.get((t.micros() / 100_000) as usize).copied();
        let c = correspondences(&rig, &seq, truth, &BlobConfig::default());
        assert_eq!(c.len(), 10, "two views x five frames");
        for k in &c {
            let px = rig.cameras[k.view].project(&k.point).unwrap();
            // Within the 4-px block the spot was drawn in.
            assert!((px.u - k.pixel.u).abs() < 4.0 && (px.v - k.pixel.v).abs() < 4.0);
        }
    }
}
