//! Reading the camera frames of `Image/`: one PNG or JPEG file is decoded to an 8-bit RGB
//! image, optionally cut to a crop rectangle and shrunk by an integer box average, and a
//! sequence's chosen frames are loaded with counted skips.
//!
//! A challenge frame is 2560×960 RGB: the left and right fisheye views side by side, 1280×960
//! each ([`FRAME_SIZE`]). Frames are big (7.4 MB decoded), so nothing is decoded until asked for.
//!
//! Limits, by construction:
//! - only regular files (or links to them) are read, at most [`file::MAX_IMAGE_BYTES`];
//! - the format comes from the content, not the name: PNG or JPEG, whatever the extension says
//!   (a JPEG named `.png` decodes; a text file named `.png` is "not a PNG or JPEG image");
//! - the header is read first, with [`::image::Limits`] on the decoder: at most [`MAX_SIDE`]
//!   pixels a side and an allocation bounded by the expected size (8 bytes a pixel plus 16 MiB;
//!   [`MAX_DECODE_BYTES`] without one), so a tiny file that claims 60000×60000 pixels is refused
//!   before any pixel buffer exists; a size other than the expected one is an error saying the
//!   size found and the one expected, before the pixels are decoded;
//! - a JPEG must end with its end-of-image marker (trailing zero bytes allowed): the decoder
//!   would otherwise fill a cut-off file's missing rows with grey and report success. (Damage
//!   inside a JPEG's compressed data cannot always be told: the format has no checksum, so such
//!   a frame may decode to wrong pixels. A PNG's chunks are checksummed.)
//!
//! Colour: RGB8 is read as is. RGBA is converted to RGB by dropping alpha (not composited: the
//! camera has no transparency) and 16-bit channels are scaled to 8 bits (`v * 255 / 65535`,
//! rounded, as the `image` crate converts). A grey image (one channel, with or without alpha)
//! is an error, "grey image, expected RGB": the challenge's frames are colour.
//!
//! Crops are in whole pixels of the full frame and must lie inside it. A downscale by 2, 4 or 8
//! averages each `f`×`f` block (rounded half up); a crop whose side is not a multiple of `f`
//! loses its last `side % f` columns or rows, and one shorter than `f` is an error.

use std::collections::BTreeSet;
use std::io::{Cursor, ErrorKind};
use std::path::{Path, PathBuf};

use ::image::error::LimitErrorKind;
use ::image::{ColorType, DynamicImage, ImageDecoder, ImageError, ImageFormat, RgbImage};
use mmuav_core::{Modality, Timestamp};

use crate::dataset::Skip;
use crate::{file, IoError, Sequence};

/// Width and height of a challenge frame: two 1280×960 fisheye views side by side.
pub const FRAME_SIZE: (u32, u32) = (2560, 960);

/// The largest side accepted where no size is expected.
pub const MAX_SIDE: u32 = 16384;

/// The most the decoder may allocate where no size is expected: 512 MiB.
pub const MAX_DECODE_BYTES: u64 = 512 << 20;

/// Allocation allowed beyond the decoded pixels (at 8 bytes a pixel, RGBA16) for the
/// decoder's own buffers (chunks, tables): 16 MiB.
const DECODE_HEADROOM: u64 = 16 << 20;

/// A rectangle of whole pixels: `w`×`h` from column `x`, row `y`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Crop {
    pub x: u32,
    pub y: u32,
    pub w: u32,
    pub h: u32,
}

/// An integer downscale by box average.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Downscale {
    /// Full resolution.
    #[default]
    X1,
    X2,
    X4,
    X8,
}

impl Downscale {
    /// The factor: 1, 2, 4 or 8.
    pub fn factor(self) -> u32 {
        match self {
            Downscale::X1 => 1,
            Downscale::X2 => 2,
            Downscale::X4 => 4,
            Downscale::X8 => 8,
        }
    }

    /// The downscale of factor `f`; `None` unless `f` is 1, 2, 4 or 8.
    pub fn from_factor(f: u32) -> Option<Self> {
        [Downscale::X1, Downscale::X2, Downscale::X4, Downscale::X8]
            .into_iter()
            .find(|d| d.factor() == f)
    }
}

/// How a frame is read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadOptions {
    /// The size the file must have, width and height; `None` accepts any up to [`MAX_SIDE`].
    /// The default is [`FRAME_SIZE`].
    pub expected: Option<(u32, u32)>,
    /// The part of the frame kept; `None` keeps it all.
    pub crop: Option<Crop>,
    /// Applied after the crop.
    pub downscale: Downscale,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            expected: Some(FRAME_SIZE),
            crop: None,
            downscale: Downscale::X1,
        }
    }
}

impl ReadOptions {
    /// Whole frames of `width`×`height`, at full resolution.
    pub fn expecting(width: u32, height: u32) -> Self {
        Self {
            expected: Some((width, height)),
            ..Self::default()
        }
    }
}

/// One decoded frame, whole, and the file it came from: cut several crops from it with
/// [`DecodedFrame::cut`] without decoding it again.
#[derive(Debug, Clone)]
pub struct DecodedFrame {
    pub path: PathBuf,
    pub image: RgbImage,
}

impl DecodedFrame {
    /// Reads and decodes the frame at `path`, which must be `expected` in size (where given).
    pub fn open(path: &Path, expected: Option<(u32, u32)>) -> Result<Self, IoError> {
        Self::open_with(path, expected, &mut Vec::new())
    }

    /// [`DecodedFrame::open`] reading the file through `buf`, reused between frames.
    pub fn open_with(
        path: &Path,
        expected: Option<(u32, u32)>,
        buf: &mut Vec<u8>,
    ) -> Result<Self, IoError> {
        file::read_capped(path, file::MAX_IMAGE_BYTES, buf)?;
        let image = decode(path, buf, expected)?;
        Ok(Self {
            path: path.to_path_buf(),
            image,
        })
    }

    /// The part `crop` of the frame (all of it for `None`), shrunk by `downscale`. An error,
    /// naming the file, where the crop does not lie inside the frame or is smaller than the
    /// downscale factor.
    pub fn cut(&self, crop: Option<Crop>, downscale: Downscale) -> Result<RgbImage, IoError> {
        let whole = Crop {
            x: 0,
            y: 0,
            w: self.image.width(),
            h: self.image.height(),
        };
        let crop = crop.unwrap_or(whole);
        check_crop(&self.image, crop, downscale).map_err(|reason| self.error(reason))?;
        box_average(&self.image, crop, downscale.factor()).ok_or_else(|| {
            self.error(format!(
                "crop {crop:?} does not fit the image (internal check)"
            ))
        })
    }

    /// Like [`DecodedFrame::cut`], consuming the frame: no copy for the whole frame at full
    /// resolution.
    pub fn into_cut(self, crop: Option<Crop>, downscale: Downscale) -> Result<RgbImage, IoError> {
        if crop.is_none() && downscale == Downscale::X1 {
            return Ok(self.image);
        }
        self.cut(crop, downscale)
    }

    fn error(&self, reason: String) -> IoError {
        IoError::Image {
            path: self.path.clone(),
            reason,
        }
    }
}

/// Reads one frame as `opts` says: decoded, checked against the expected size, cut and shrunk.
pub fn read_frame(path: &Path, opts: &ReadOptions) -> Result<RgbImage, IoError> {
    DecodedFrame::open(path, opts.expected)?.into_cut(opts.crop, opts.downscale)
}

/// The width and height of the frame at `path`, from its header; no pixel is decoded.
pub fn frame_size(path: &Path) -> Result<(u32, u32), IoError> {
    let mut buf = Vec::new();
    file::read_capped(path, file::MAX_IMAGE_BYTES, &mut buf)?;
    let format = sniff(path, &buf)?;
    let decoder = header(path, &buf, format, None)?;
    Ok(decoder.dimensions())
}

fn image_error(path: &Path, reason: String) -> IoError {
    IoError::Image {
        path: path.to_path_buf(),
        reason,
    }
}

/// The frame's format, from its first bytes: PNG or JPEG only.
fn sniff(path: &Path, bytes: &[u8]) -> Result<ImageFormat, IoError> {
    match ::image::guess_format(bytes) {
        Ok(f @ (ImageFormat::Png | ImageFormat::Jpeg)) => Ok(f),
        Ok(other) => Err(image_error(
            path,
            format!("not a PNG or JPEG image (the content is {other:?})"),
        )),
        Err(_) if bytes.is_empty() => Err(image_error(
            path,
            "not a PNG or JPEG image (the file is empty)".into(),
        )),
        Err(_) => Err(image_error(
            path,
            "not a PNG or JPEG image (the content starts with neither signature)".into(),
        )),
    }
}

fn format_name(format: ImageFormat) -> &'static str {
    match format {
        ImageFormat::Png => "PNG",
        ImageFormat::Jpeg => "JPEG",
        _ => "image",
    }
}

/// The decoder's limits: [`MAX_SIDE`] a side (the header is read, so a wrong size can be
/// reported as found and expected), and an allocation bounded by the expected size.
fn limits(expected: Option<(u32, u32)>) -> ::image::Limits {
    let alloc = match expected {
        Some((w, h)) => (u64::from(w) * u64::from(h))
            .saturating_mul(8)
            .saturating_add(DECODE_HEADROOM)
            .min(MAX_DECODE_BYTES),
        None => MAX_DECODE_BYTES,
    };
    let mut l = ::image::Limits::default();
    l.max_image_width = Some(MAX_SIDE);
    l.max_image_height = Some(MAX_SIDE);
    l.max_alloc = Some(alloc);
    l
}

/// A decoder over `bytes` with its header read and checked: the size (against `expected`,
/// where given, else against [`MAX_SIDE`]), the decoded bytes against the allocation limit,
/// and the colour type. No pixel is decoded yet.
fn header<'a>(
    path: &Path,
    bytes: &'a [u8],
    format: ImageFormat,
    expected: Option<(u32, u32)>,
) -> Result<impl ImageDecoder + 'a, IoError> {
    let mut reader = ::image::ImageReader::with_format(Cursor::new(bytes), format);
    let lim = limits(expected);
    reader.limits(lim.clone());
    let decoder = reader.into_decoder().map_err(|e| match &e {
        ImageError::Limits(l) if l.kind() == LimitErrorKind::DimensionError => image_error(
            path,
            format!(
                "wrong image size: the {} header claims more than {MAX_SIDE} pixels a side{}",
                format_name(format),
                expected.map_or(String::new(), |(w, h)| format!(", expected {w}×{h}"))
            ),
        ),
        _ => decode_error(path, format, &e),
    })?;
    let (w, h) = decoder.dimensions();
    if let Some((ew, eh)) = expected {
        if (w, h) != (ew, eh) {
            return Err(image_error(
                path,
                format!("wrong image size {w}×{h}, expected {ew}×{eh}"),
            ));
        }
    }
    let cap = lim.max_alloc.unwrap_or(MAX_DECODE_BYTES);
    if decoder.total_bytes() > cap {
        return Err(image_error(
            path,
            format!(
                "{w}×{h} {:?} needs {} bytes decoded, over the limit of {cap}",
                decoder.color_type(),
                decoder.total_bytes()
            ),
        ));
    }
    check_colour(path, decoder.color_type())?;
    Ok(decoder)
}

/// RGB and RGBA, 8 or 16 bits, are read (converted to RGB8); grey is an error.
fn check_colour(path: &Path, c: ColorType) -> Result<(), IoError> {
    match c {
        ColorType::Rgb8 | ColorType::Rgba8 | ColorType::Rgb16 | ColorType::Rgba16 => Ok(()),
        ColorType::L8 | ColorType::La8 | ColorType::L16 | ColorType::La16 => Err(image_error(
            path,
            format!("grey image ({c:?}), expected RGB"),
        )),
        other => Err(image_error(
            path,
            format!("unsupported colour type {other:?}, expected RGB"),
        )),
    }
}

/// What a decoder's error means, for the message.
fn decode_error(path: &Path, format: ImageFormat, e: &ImageError) -> IoError {
    let name = format_name(format);
    let reason = match e {
        ImageError::IoError(io) if io.kind() == ErrorKind::UnexpectedEof => {
            format!("truncated {name}: the file ends before the image does")
        }
        ImageError::Decoding(d) => format!("corrupt {name}: {d}"),
        ImageError::Limits(l) => format!("{name} over the decoder's limits: {l}"),
        ImageError::Unsupported(u) => format!("unsupported {name}: {u}"),
        other => format!("cannot decode the {name}: {other}"),
    };
    image_error(path, reason.trim_end().to_string())
}

/// A JPEG ends with its end-of-image marker `FF D9`, perhaps followed by zero padding.
fn check_jpeg_end(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    let end = bytes.iter().rposition(|&b| b != 0).map_or(0, |i| i + 1);
    match bytes.get(..end) {
        Some([.., 0xff, 0xd9]) => Ok(()),
        _ => Err(image_error(
            path,
            "truncated JPEG: no end-of-image marker at the end of the file".into(),
        )),
    }
}

/// Decodes `bytes` (the file at `path`) to RGB8.
fn decode(path: &Path, bytes: &[u8], expected: Option<(u32, u32)>) -> Result<RgbImage, IoError> {
    let format = sniff(path, bytes)?;
    if format == ImageFormat::Jpeg {
        check_jpeg_end(path, bytes)?;
    }
    let decoder = header(path, bytes, format, expected)?;
    let image = DynamicImage::from_decoder(decoder).map_err(|e| decode_error(path, format, &e))?;
    Ok(match image {
        DynamicImage::ImageRgb8(rgb) => rgb,
        other => other.to_rgb8(),
    })
}

/// Why `crop` and `downscale` cannot be cut from `image`, if they cannot.
fn check_crop(image: &RgbImage, crop: Crop, downscale: Downscale) -> Result<(), String> {
    let (w, h) = image.dimensions();
    let right = u64::from(crop.x) + u64::from(crop.w);
    let bottom = u64::from(crop.y) + u64::from(crop.h);
    if crop.w == 0 || crop.h == 0 || right > u64::from(w) || bottom > u64::from(h) {
        return Err(format!(
            "crop {}×{} at ({}, {}) does not lie inside the {w}×{h} image",
            crop.w, crop.h, crop.x, crop.y
        ));
    }
    let f = downscale.factor();
    if crop.w < f || crop.h < f {
        return Err(format!(
            "crop {}×{} is smaller than the downscale factor {f}",
            crop.w, crop.h
        ));
    }
    Ok(())
}

/// The mean of each `f`×`f` block of `crop` (rounded half up); `None` where the crop does not
/// lie inside `image` (checked before by [`check_crop`]).
fn box_average(image: &RgbImage, crop: Crop, f: u32) -> Option<RgbImage> {
    let (ow, oh) = (crop.w / f, crop.h / f);
    let f = f as usize;
    let stride = image.width() as usize * 3;
    let x0 = crop.x as usize * 3;
    let x1 = x0 + ow as usize * f * 3;
    let n = (f * f) as u32;
    let mut out = Vec::with_capacity(ow as usize * oh as usize * 3);
    if f == 1 {
        for row in image
            .as_raw()
            .chunks_exact(stride)
            .skip(crop.y as usize)
            .take(oh as usize)
        {
            out.extend_from_slice(row.get(x0..x1)?);
        }
        return RgbImage::from_raw(ow, oh, out);
    }
    let mut acc = vec![0u32; ow as usize * 3];
    let rows = image.as_raw().chunks_exact(stride).skip(crop.y as usize);
    for block_rows in rows
        .take(oh as usize * f)
        .collect::<Vec<_>>()
        .chunks_exact(f)
    {
        acc.fill(0);
        for row in block_rows {
            let seg = row.get(x0..x1)?;
            for (a, block) in acc.chunks_exact_mut(3).zip(seg.chunks_exact(3 * f)) {
                let mut sum = [0u32; 3];
                for px in block.chunks_exact(3) {
                    if let ([s0, s1, s2], [r, g, b]) = (&mut sum, px) {
                        *s0 += u32::from(*r);
                        *s1 += u32::from(*g);
                        *s2 += u32::from(*b);
                    }
                }
                for (s, v) in a.iter_mut().zip(sum) {
                    *s += v;
                }
            }
        }
        out.extend(acc.iter().map(|&s| ((s + n / 2) / n) as u8));
    }
    RgbImage::from_raw(ow, oh, out)
}

/// A frame asked for: by its index in the time-sorted stream, or the one nearest a time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pick {
    Index(usize),
    /// The nearest frame within `tolerance_us` (see [`Sequence::nearest_frame`]).
    Near {
        t: Timestamp,
        tolerance_us: u64,
    },
}

/// One frame loaded by [`load_frames`].
#[derive(Debug, Clone)]
pub struct LoadedFrame {
    /// Its index in [`Sequence::frames`] of [`Modality::Image`].
    pub index: usize,
    pub t: Timestamp,
    pub path: PathBuf,
    pub image: RgbImage,
}

/// What [`load_frames`] did: the frames decoded and those skipped, with why.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ImageNotes {
    pub decoded: usize,
    /// Frames that would not decode (the file named), and picks that named no frame (the
    /// `Image/` folder, or the sequence where it is missing, named).
    pub skipped: Vec<Skip>,
}

/// Decodes the frames of `seq`'s `Image/` that `picks` name, each once and in time order
/// however many picks name it, as `opts` says. A frame that will not decode, or a pick that
/// names no frame, is a counted skip in the notes, not an error: one bad frame among hundreds
/// does not stop a run, and the caller decides what a skip means.
pub fn load_frames(
    seq: &Sequence,
    picks: &[Pick],
    opts: &ReadOptions,
) -> (Vec<LoadedFrame>, ImageNotes) {
    let mut notes = ImageNotes::default();
    let frames = seq.frames(Modality::Image);
    let folder = seq
        .stream(Modality::Image)
        .map_or_else(|| seq.path.clone(), |s| s.folder.clone());
    let mut wanted = BTreeSet::new();
    for pick in picks {
        match resolve(seq, frames.len(), *pick) {
            Ok(i) => {
                wanted.insert(i);
            }
            Err(reason) => notes.skipped.push(Skip {
                path: folder.clone(),
                reason,
            }),
        }
    }
    let mut out = Vec::with_capacity(wanted.len());
    let mut buf = Vec::new();
    for (index, f) in wanted.into_iter().filter_map(|i| Some((i, frames.get(i)?))) {
        let read = DecodedFrame::open_with(&f.path, opts.expected, &mut buf)
            .and_then(|d| d.into_cut(opts.crop, opts.downscale));
        match read {
            Ok(image) => {
                notes.decoded += 1;
                out.push(LoadedFrame {
                    index,
                    t: f.t,
                    path: f.path.clone(),
                    image,
                });
            }
            Err(e) => notes.skipped.push(Skip {
                path: f.path.clone(),
                reason: e.to_string(),
            }),
        }
    }
    (out, notes)
}

/// The frame index `pick` names, or why it names none.
fn resolve(seq: &Sequence, n: usize, pick: Pick) -> Result<usize, String> {
    match pick {
        Pick::Index(i) if i < n => Ok(i),
        Pick::Index(i) => Err(format!("image frame {i} asked for; there are {n}")),
        Pick::Near { t, tolerance_us } => seq
            .nearest_frame(Modality::Image, t, tolerance_us)
            .ok_or_else(|| format!("no image frame within {tolerance_us} µs of {t}")),
    }
}
