//! Seed inputs: small valid files of every format, written with the project's own writers (the
//! images with the `image` crate's encoders), plus (when given) frames of a real sequence such
//! as the shipped validation sample.

use std::path::Path;

use mmuav_core::{Modality, Point, Timestamp, UavType};
use mmuav_io::csv::{write_results, ResultRow};
use mmuav_io::npy::{write_f64, write_i64, write_points};

use crate::{FuzzError, Target};

fn written(write: impl FnOnce(&Path) -> Result<(), mmuav_io::IoError>) -> Option<Vec<u8>> {
    let dir = tempfile::tempdir().ok()?;
    let p = dir.path().join("seed");
    write(&p).ok()?;
    std::fs::read(&p).ok()
}

/// A valid three-point cloud with one padding row (the content of every index input).
pub fn tiny_cloud() -> Vec<u8> {
    let pts = [
        Point::new(1.0, 2.0, 3.0),
        Point::new(-4.0, 5.5, 0.25),
        Point::new(10.0, -1.0, 2.0),
    ];
    written(|p| write_points(p, &pts, 4)).unwrap_or_default()
}

/// The size of the image seeds, and the size the image target expects: small, so that the
/// decoder's limits (which follow the expected size) make every input cheap.
pub const IMAGE_SIZE: (u32, u32) = (64, 24);

/// An image encoded as `format`; `None` where the encoder refuses it.
fn encoded(img: &image::DynamicImage, format: image::ImageFormat) -> Option<Vec<u8>> {
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, format).ok()?;
    Some(out.into_inner())
}

/// Image seeds: PNGs in RGB8, RGBA8, RGB16 and grey, and JPEGs in colour and grey, all
/// [`IMAGE_SIZE`], with a sky-like gradient and a dark blob (a target) in it.
fn image_seeds() -> Vec<Option<Vec<u8>>> {
    use image::{DynamicImage, ImageFormat, Rgb, RgbImage};
    let (w, h) = IMAGE_SIZE;
    let rgb = RgbImage::from_fn(w, h, |x, y| {
        let blob = x.abs_diff(40) < 4 && y.abs_diff(10) < 3;
        let sky = [(90 + y * 3) as u8, (140 + y * 2) as u8, (230 - x / 4) as u8];
        Rgb(if blob { [30, 30, 35] } else { sky })
    });
    let img = DynamicImage::ImageRgb8(rgb);
    vec![
        encoded(&img, ImageFormat::Png),
        encoded(&DynamicImage::ImageRgba8(img.to_rgba8()), ImageFormat::Png),
        encoded(&DynamicImage::ImageRgb16(img.to_rgb16()), ImageFormat::Png),
        encoded(&DynamicImage::ImageLuma8(img.to_luma8()), ImageFormat::Png),
        encoded(&img, ImageFormat::Jpeg),
        encoded(&DynamicImage::ImageLuma8(img.to_luma8()), ImageFormat::Jpeg),
    ]
}

/// The built-in seeds of `target`.
pub fn builtin(target: Target) -> Vec<Vec<u8>> {
    let out: Vec<Option<Vec<u8>>> = match target {
        Target::Points => vec![
            Some(tiny_cloud()),
            written(|p| write_f64(p, &[], &[0, 3])),
            written(|p| write_f64(p, &[], &[0])),
            written(|p| write_f64(p, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0], &[2, 4])),
        ],
        Target::Position => vec![
            written(|p| write_f64(p, &[1.0, 2.0, 3.0], &[3])),
            written(|p| write_f64(p, &[1.0, 2.0, 3.0], &[1, 3])),
        ],
        Target::Class => vec![
            written(|p| write_i64(p, &[2], &[])),
            written(|p| write_i64(p, &[1], &[1])),
        ],
        Target::Results => {
            let rows: Vec<ResultRow> = (0..4)
                .map(|k| ResultRow {
                    sequence: format!("seq{}", k % 2),
                    t: Timestamp::from_micros(1_706_255_621_600_227 + 100_000 * k),
                    position: (k != 2).then(|| Point::new(1.5 * k as f64, -2.0, 3.25)),
                    class: Some(UavType::M30),
                })
                .collect();
            vec![written(|p| write_results(p, &rows))]
        }
        Target::Index => vec![Some(b"1706255621.600227.npy".to_vec())],
        Target::Models => model_set()
            .iter()
            .enumerate()
            .map(|(i, (_, bytes))| {
                let mut v = vec![u8::try_from(i).unwrap_or(0)];
                v.extend_from_slice(bytes);
                Some(v)
            })
            .collect(),
        Target::Image => image_seeds(),
    };
    out.into_iter().flatten().collect()
}

/// Up to `per_folder` frames of each point-cloud folder of the sequence at `seq`, as seeds of
/// [`Target::Points`]; an absent folder gives none.
pub fn from_sequence(seq: &Path, per_folder: usize) -> Result<Vec<Vec<u8>>, FuzzError> {
    let mut out = Vec::new();
    for m in Modality::POINT_SENSORS {
        let folder = seq.join(m.folder());
        let Ok(entries) = std::fs::read_dir(&folder) else {
            continue;
        };
        let mut files: Vec<_> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
        files.sort();
        for p in files.into_iter().take(per_folder) {
            out.push(std::fs::read(&p).map_err(|source| FuzzError::Io { path: p, source })?);
        }
    }
    Ok(out)
}

/// The shipped full-method model set (`models/default/full`), compiled in: the files and
/// their names.
pub fn model_set() -> &'static [(&'static str, Vec<u8>)] {
    static SET: std::sync::OnceLock<Vec<(&'static str, Vec<u8>)>> = std::sync::OnceLock::new();
    SET.get_or_init(|| {
        macro_rules! file {
            ($name:literal) => {
                (
                    $name,
                    include_bytes!(concat!(
                        env!("CARGO_MANIFEST_DIR"),
                        "/../../models/default/full/",
                        $name
                    ))
                    .to_vec(),
                )
            };
        }
        vec![
            file!("classifier.json"),
            file!("classifier.safetensors"),
            file!("centre.json"),
            file!("centre.safetensors"),
            file!("bias.json"),
        ]
    })
}
