//! Image frames: indexing `Image/` (PNG and JPEG, any case, one file per time), decoding to
//! the exact pixels written, crops and box-average downscales against hand-computed values,
//! each kind of bad frame as a named error or a counted skip, and the nearest-frame lookup.
//! Every image is small and written here with the `image` crate.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::fs;
use std::path::{Path, PathBuf};

mod common;

use common::{assert_names, mkfifo, write};
use image::{GrayImage, ImageFormat, Rgb, RgbImage, Rgba, RgbaImage};
use mmuav_core::{Modality, Timestamp};
use mmuav_io::image::{
    frame_size, load_frames, read_frame, Crop, DecodedFrame, Downscale, Pick, ReadOptions,
};
use mmuav_io::{IoError, Sequence};

const W: u32 = 64;
const H: u32 = 24;
const T0: i64 = 1_706_255_621_600_227;

fn opts() -> ReadOptions {
    ReadOptions::expecting(W, H)
}

/// A pattern where every pixel differs from its neighbours in each channel.
fn pattern(w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        Rgb([(x * 3 + y) as u8, (y * 10) as u8, (255 - x - 2 * y) as u8])
    })
}

/// A smooth image (JPEG keeps it within a few levels).
fn smooth(w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        Rgb([(60 + x) as u8, (100 + 2 * y) as u8, (200 - x / 2) as u8])
    })
}

/// A sequence folder with an `Image/` folder (and a lidar folder, like the real data).
fn sequence() -> (tempfile::TempDir, PathBuf) {
    let d = tempfile::tempdir().unwrap();
    let img = d.path().join("Image");
    fs::create_dir_all(&img).unwrap();
    fs::create_dir_all(d.path().join("lidar_360")).unwrap();
    (d, img)
}

fn save(img: &RgbImage, dir: &Path, name: &str) -> PathBuf {
    let p = dir.join(name);
    let format = ImageFormat::from_path(&p).unwrap();
    if format == ImageFormat::Jpeg {
        let mut f = fs::File::create(&p).unwrap();
        let mut enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut f, 95);
        enc.encode_image(img).unwrap();
    } else {
        img.save_with_format(&p, format).unwrap();
    }
    p
}

fn stem(us: i64) -> String {
    Timestamp::from_micros(us).to_string()
}

fn image_error(e: &IoError) -> &str {
    match e {
        IoError::Image { reason, .. } => reason,
        other => panic!("not an image error: {other}"),
    }
}

#[test]
fn a_png_frame_decodes_to_the_exact_pixels_written() {
    let (d, dir) = sequence();
    let img = pattern(W, H);
    save(&img, &dir, &format!("{}.png", stem(T0)));
    let seq = Sequence::open(d.path()).unwrap();
    let frames = seq.frames(Modality::Image);
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].t.micros(), T0);
    let got = read_frame(&frames[0].path, &opts()).unwrap();
    assert_eq!(got.dimensions(), (W, H));
    assert_eq!(got.as_raw(), img.as_raw());
    assert_eq!(frame_size(&frames[0].path).unwrap(), (W, H));
    // The default expects the challenge's 2560×960.
    let e = read_frame(&frames[0].path, &ReadOptions::default()).unwrap_err();
    assert_names(
        &e,
        &frames[0].path,
        "wrong image size 64×24, expected 2560×960",
    );
}

#[test]
fn crops_and_downscales_give_hand_computed_pixels() {
    let d = tempfile::tempdir().unwrap();
    // r = x + 10 y, g = 100, b = 255 - x: 8×5.
    let img = RgbImage::from_fn(8, 5, |x, y| Rgb([(x + 10 * y) as u8, 100, (255 - x) as u8]));
    let p = save(&img, d.path(), "1.0.png");
    let frame = DecodedFrame::open(&p, Some((8, 5))).unwrap();
    // A plain crop: columns 5..7, rows 3..4.
    let c = frame
        .cut(
            Some(Crop {
                x: 5,
                y: 3,
                w: 2,
                h: 2,
            }),
            Downscale::X1,
        )
        .unwrap();
    let px: Vec<[u8; 3]> = c.pixels().map(|p| p.0).collect();
    assert_eq!(
        px,
        [
            [35, 100, 250],
            [36, 100, 249],
            [45, 100, 250],
            [46, 100, 249]
        ]
    );
    // 2×2 blocks of columns 2..5, rows 0..1: r = (2+3+12+13)/4 = 7.5 -> 8, b = 252.5 -> 253;
    // (4+5+14+15)/4 = 9.5 -> 10, b = (251+250)/2 = 250.5 -> 251.
    let c = frame
        .cut(
            Some(Crop {
                x: 2,
                y: 0,
                w: 4,
                h: 2,
            }),
            Downscale::X2,
        )
        .unwrap();
    assert_eq!(c.dimensions(), (2, 1));
    assert_eq!(c.get_pixel(0, 0).0, [8, 100, 253]);
    assert_eq!(c.get_pixel(1, 0).0, [10, 100, 251]);
    // Downscale 4 of the whole 8×5 frame: 2×1 (the last row is dropped). Block x 0..3, y 0..3:
    // mean r = mean x (1.5) + 10 mean y (15) = 16.5 -> 17; b = 255 - 1.5 = 253.5 -> 254.
    let c = frame.cut(None, Downscale::X4).unwrap();
    assert_eq!(c.dimensions(), (2, 1));
    assert_eq!(c.get_pixel(0, 0).0, [17, 100, 254]);
    assert_eq!(c.get_pixel(1, 0).0, [21, 100, 250]);
}

#[test]
fn read_frame_cuts_as_the_decoded_frame_does() {
    let d = tempfile::tempdir().unwrap();
    let img = RgbImage::from_fn(8, 5, |x, y| Rgb([(x + 10 * y) as u8, 100, (255 - x) as u8]));
    let p = save(&img, d.path(), "1.0.png");
    // The 2×2 blocks of columns 2..5, rows 0..1, as in the test above.
    let o = ReadOptions {
        expected: Some((8, 5)),
        crop: Some(Crop {
            x: 2,
            y: 0,
            w: 4,
            h: 2,
        }),
        downscale: Downscale::X2,
    };
    assert_eq!(
        read_frame(&p, &o).unwrap().as_raw(),
        &vec![8, 100, 253, 10, 100, 251]
    );
    assert_eq!(Downscale::from_factor(8), Some(Downscale::X8));
    assert_eq!(Downscale::from_factor(3), None);
}

#[test]
fn a_crop_outside_the_frame_or_below_the_factor_is_a_named_error() {
    let d = tempfile::tempdir().unwrap();
    let p = save(&pattern(8, 5), d.path(), "1.0.png");
    let frame = DecodedFrame::open(&p, None).unwrap();
    for (crop, needle) in [
        (
            Crop {
                x: 6,
                y: 0,
                w: 3,
                h: 2,
            },
            "does not lie inside the 8×5 image",
        ),
        (
            Crop {
                x: 0,
                y: 4,
                w: 2,
                h: 2,
            },
            "does not lie inside",
        ),
        (
            Crop {
                x: u32::MAX,
                y: 0,
                w: 2,
                h: 2,
            },
            "does not lie inside",
        ),
        (
            Crop {
                x: 0,
                y: 0,
                w: 0,
                h: 2,
            },
            "does not lie inside",
        ),
    ] {
        let e = frame.cut(Some(crop), Downscale::X1).unwrap_err();
        assert_names(&e, &p, needle);
    }
    let e = frame
        .cut(
            Some(Crop {
                x: 0,
                y: 0,
                w: 3,
                h: 5,
            }),
            Downscale::X4,
        )
        .unwrap_err();
    assert_names(&e, &p, "smaller than the downscale factor 4");
}

#[test]
fn jpeg_frames_are_indexed_in_any_case_and_decode_within_jpeg_error() {
    let (d, dir) = sequence();
    let img = smooth(W, H);
    save(&img, &dir, &format!("{}.jpg", stem(T0)));
    save(&img, &dir, &format!("{}.JPEG", stem(T0 + 33_333)));
    save(&img, &dir, &format!("{}.PNG", stem(T0 + 66_667)));
    let seq = Sequence::open(d.path()).unwrap();
    let frames = seq.frames(Modality::Image);
    assert_eq!(frames.len(), 3, "{:?}", seq.skipped().collect::<Vec<_>>());
    for f in &frames[..2] {
        let got = read_frame(&f.path, &opts()).unwrap();
        let diffs: Vec<i32> = got
            .as_raw()
            .iter()
            .zip(img.as_raw())
            .map(|(a, b)| (i32::from(*a) - i32::from(*b)).abs())
            .collect();
        let mean = diffs.iter().sum::<i32>() as f64 / diffs.len() as f64;
        assert!(mean < 2.0, "{}: mean error {mean}", f.path.display());
        assert!(diffs.iter().all(|&e| e <= 12), "{}", f.path.display());
    }
    assert_eq!(read_frame(&frames[2].path, &opts()).unwrap(), img);
    // The point-cloud folders still match `.npy` exactly.
    let lidar = d.path().join("lidar_360");
    write(&lidar, "1706255621.600227.NPY", b"");
    let seq = Sequence::open(d.path()).unwrap();
    let s = &seq.stream(Modality::Lidar360).unwrap().skipped;
    assert_eq!((s.len(), s[0].reason.as_str()), (1, "not a .npy file"));
}

#[test]
fn a_png_and_a_jpg_of_one_time_keep_the_png_and_count_the_jpg() {
    let (d, dir) = sequence();
    let jpg = save(&smooth(W, H), &dir, &format!("{}.jpg", stem(T0)));
    let png = save(&smooth(W, H), &dir, &format!("{}.png", stem(T0)));
    write(&dir, "notes.txt", b"a note");
    let seq = Sequence::open(d.path()).unwrap();
    let frames = seq.frames(Modality::Image);
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].path, png);
    let skips: Vec<_> = seq.stream(Modality::Image).unwrap().skipped.clone();
    assert_eq!(skips.len(), 2, "{skips:?}");
    let dup = skips.iter().find(|s| s.path == jpg).unwrap();
    assert!(dup.reason.contains("same time as"), "{}", dup.reason);
    let txt = skips.iter().find(|s| s.path != jpg).unwrap();
    assert_eq!(txt.reason, "not a .png, .jpg or .jpeg file");
}

#[test]
fn a_truncated_png_is_a_named_error_and_a_counted_skip() {
    let (d, dir) = sequence();
    let good = save(&pattern(W, H), &dir, &format!("{}.png", stem(T0)));
    let bytes = fs::read(&good).unwrap();
    let cut = write(
        &dir,
        &format!("{}.png", stem(T0 + 33_333)),
        &bytes[..bytes.len() / 2],
    );
    save(&pattern(W, H), &dir, &format!("{}.png", stem(T0 + 66_667)));
    let e = read_frame(&cut, &opts()).unwrap_err();
    assert_names(&e, &cut, "truncated png");
    // One bad frame among three: two decode, one is a skip naming it.
    let seq = Sequence::open(d.path()).unwrap();
    let picks = [
        Pick::Index(2),
        Pick::Index(0),
        Pick::Index(1),
        Pick::Index(0),
    ];
    let (loaded, notes) = load_frames(&seq, &picks, &opts());
    assert_eq!(loaded.iter().map(|f| f.index).collect::<Vec<_>>(), [0, 2]);
    assert_eq!(loaded[1].t.micros(), T0 + 66_667);
    assert_eq!(notes.decoded, 2);
    assert_eq!(notes.skipped.len(), 1);
    assert_eq!(notes.skipped[0].path, cut);
    assert!(notes.skipped[0].reason.contains(&cut.display().to_string()));
}

#[test]
fn a_truncated_or_corrupt_jpeg_is_a_named_error() {
    let d = tempfile::tempdir().unwrap();
    let good = save(&smooth(W, H), d.path(), "1.0.jpg");
    let bytes = fs::read(&good).unwrap();
    let cut = write(d.path(), "2.0.jpg", &bytes[..bytes.len() * 2 / 3]);
    assert_names(
        &read_frame(&cut, &opts()).unwrap_err(),
        &cut,
        "truncated jpeg",
    );
    // The start-of-frame marker (FF C0) replaced by an undefined one.
    let sof = bytes.windows(2).position(|w| w == [0xff, 0xc0]).unwrap();
    let mut bad = bytes.clone();
    bad[sof + 1] = 0x01;
    let bad = write(d.path(), "3.0.jpg", &bad);
    let e = read_frame(&bad, &opts()).unwrap_err();
    assert_names(&e, &bad, "jpeg");
}

#[test]
fn a_wrong_size_says_the_size_found_and_expected() {
    let d = tempfile::tempdir().unwrap();
    let p = save(&pattern(32, 24), d.path(), "1.0.png");
    let e = read_frame(&p, &opts()).unwrap_err();
    assert_names(&e, &p, "wrong image size 32×24, expected 64×24");
    let j = save(&smooth(32, 24), d.path(), "1.0.jpeg");
    assert_names(
        &read_frame(&j, &opts()).unwrap_err(),
        &j,
        "32×24, expected 64×24",
    );
    // Without an expected size, any size is read.
    let any = ReadOptions {
        expected: None,
        ..ReadOptions::default()
    };
    assert_eq!(read_frame(&p, &any).unwrap().dimensions(), (32, 24));
}

#[test]
fn a_grey_png_is_an_error_and_rgba_and_16_bit_become_rgb8() {
    let d = tempfile::tempdir().unwrap();
    let grey = d.path().join("1.0.png");
    GrayImage::from_pixel(W, H, image::Luma([7]))
        .save(&grey)
        .unwrap();
    let e = read_frame(&grey, &opts()).unwrap_err();
    assert_names(&e, &grey, "grey image (l8), expected rgb");
    // RGBA: alpha is dropped, colour kept.
    let rgba = d.path().join("2.0.png");
    RgbaImage::from_fn(W, H, |x, y| Rgba([x as u8, y as u8, 9, (x * 4) as u8]))
        .save(&rgba)
        .unwrap();
    let got = read_frame(&rgba, &opts()).unwrap();
    assert_eq!(got.get_pixel(5, 3).0, [5, 3, 9]);
    assert_eq!(got.get_pixel(0, 0).0, [0, 0, 9]);
    // 16 bits: 257 k is k in 8 bits; 65535 is 255.
    let deep = d.path().join("3.0.png");
    let img16: image::ImageBuffer<Rgb<u16>, Vec<u16>> =
        image::ImageBuffer::from_fn(W, H, |x, _| Rgb([257 * x as u16, 65535, 0]));
    img16.save(&deep).unwrap();
    let got = read_frame(&deep, &opts()).unwrap();
    assert_eq!(got.get_pixel(10, 1).0, [10, 255, 0]);
}

#[test]
fn a_non_image_named_png_is_a_named_error() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "1.0.png", b"sequence,timestamp\nseq1,1.0\n");
    assert_names(
        &read_frame(&p, &opts()).unwrap_err(),
        &p,
        "not a png or jpeg image",
    );
    let empty = write(d.path(), "2.0.png", b"");
    assert_names(&read_frame(&empty, &opts()).unwrap_err(), &empty, "empty");
    // A JPEG named .png decodes: the content decides.
    let j = save(&smooth(W, H), d.path(), "3.0.jpg");
    let renamed = d.path().join("3.0.png");
    fs::rename(&j, &renamed).unwrap();
    assert_eq!(read_frame(&renamed, &opts()).unwrap().dimensions(), (W, H));
}

fn chunk(kind: &[u8; 4], data: &[u8]) -> Vec<u8> {
    let mut v = (data.len() as u32).to_be_bytes().to_vec();
    let mut body = kind.to_vec();
    body.extend_from_slice(data);
    v.extend_from_slice(&body);
    v.extend_from_slice(&crc32fast::hash(&body).to_be_bytes());
    v
}

/// A 60-byte PNG whose header claims `w`×`h` pixels of colour type `colour`, 8 or 16 bits.
fn claimed_png(w: u32, h: u32, depth: u8, colour: u8) -> Vec<u8> {
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[depth, colour, 0, 0, 0]);
    let mut v = b"\x89PNG\r\n\x1a\n".to_vec();
    v.extend(chunk(b"IHDR", &ihdr));
    v.extend(chunk(
        b"IDAT",
        &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01],
    ));
    v.extend(chunk(b"IEND", &[]));
    v
}

#[test]
fn a_claimed_huge_header_is_refused_before_decoding() {
    let d = tempfile::tempdir().unwrap();
    // The chunk writer is right: a claimed 64×24 gets past the header to the pixels.
    let small = write(d.path(), "0.0.png", &claimed_png(W, H, 8, 2));
    assert!(!image_error(&read_frame(&small, &opts()).unwrap_err()).contains("size"));
    let huge = write(d.path(), "1.0.png", &claimed_png(60_000, 60_000, 8, 2));
    for o in [
        opts(),
        ReadOptions {
            expected: None,
            ..opts()
        },
    ] {
        let e = read_frame(&huge, &o).unwrap_err();
        assert_names(&e, &huge, "claims more than 16384 pixels a side");
    }
    let big = write(d.path(), "2.0.png", &claimed_png(10_000, 10_000, 8, 2));
    let e = read_frame(&big, &opts()).unwrap_err();
    assert_names(&e, &big, "wrong image size 10000×10000, expected 64×24");
    // Within the sides but 16000² RGBA16 is 2 GB decoded: over the allocation limit.
    let deep = write(d.path(), "3.0.png", &claimed_png(16_000, 16_000, 16, 6));
    let e = read_frame(
        &deep,
        &ReadOptions {
            expected: None,
            ..opts()
        },
    )
    .unwrap_err();
    assert_names(&e, &deep, "over the limit");
}

#[test]
fn a_fifo_or_folder_named_png_is_a_counted_skip_and_a_named_error() {
    let (d, dir) = sequence();
    save(&pattern(W, H), &dir, &format!("{}.png", stem(T0)));
    let folder = dir.join(format!("{}.png", stem(T0 + 33_333)));
    fs::create_dir(&folder).unwrap();
    let fifo = dir.join(format!("{}.png", stem(T0 + 66_667)));
    let has_fifo = mkfifo(&fifo).is_some();
    let seq = Sequence::open(d.path()).unwrap();
    assert_eq!(seq.frames(Modality::Image).len(), 1);
    let skipped = &seq.stream(Modality::Image).unwrap().skipped;
    assert_eq!(skipped.len(), 1 + usize::from(has_fifo));
    let s = skipped.iter().find(|s| s.path == folder).unwrap();
    assert!(s.reason.contains("a folder"), "{}", s.reason);
    assert_names(
        &read_frame(&folder, &opts()).unwrap_err(),
        &folder,
        "not a regular file",
    );
    if has_fifo {
        let s = skipped.iter().find(|s| s.path == fifo).unwrap();
        assert!(s.reason.contains("FIFO"), "{}", s.reason);
        assert_names(&read_frame(&fifo, &opts()).unwrap_err(), &fifo, "fifo");
    }
}

#[test]
fn odd_stems_parse_as_in_the_other_folders() {
    let (d, dir) = sequence();
    for name in [
        "1706255621.71419.png",
        "1706255622.5.jpg",
        "1706255623.png",
        "x.png",
    ] {
        save(&pattern(W, H), &dir, name);
    }
    let seq = Sequence::open(d.path()).unwrap();
    let t: Vec<i64> = seq
        .frames(Modality::Image)
        .iter()
        .map(|f| f.t.micros())
        .collect();
    assert_eq!(
        t,
        [
            1_706_255_621_714_190,
            1_706_255_622_500_000,
            1_706_255_623_000_000
        ]
    );
    let skipped = &seq.stream(Modality::Image).unwrap().skipped;
    assert_eq!(skipped.len(), 1);
    assert!(
        skipped[0].reason.contains("not a timestamp"),
        "{}",
        skipped[0].reason
    );
}

#[test]
fn a_sequence_without_image_opens_and_loads_nothing() {
    let d = tempfile::tempdir().unwrap();
    fs::create_dir_all(d.path().join("lidar_360")).unwrap();
    let seq = Sequence::open(d.path()).unwrap();
    assert!(!seq.has(Modality::Image));
    assert!(seq.frames(Modality::Image).is_empty());
    let t = Timestamp::from_micros(T0);
    assert_eq!(seq.nearest_frame(Modality::Image, t, u64::MAX), None);
    let (loaded, notes) = load_frames(&seq, &[Pick::Index(0)], &opts());
    assert!(loaded.is_empty());
    assert_eq!(notes.decoded, 0);
    assert_eq!(notes.skipped.len(), 1);
    assert_eq!(notes.skipped[0].path, d.path());
    assert!(notes.skipped[0].reason.contains("there are 0"));
}

#[test]
fn the_nearest_frame_is_found_within_the_tolerance() {
    let (d, dir) = sequence();
    let times = [T0, T0 + 33_333, T0 + 66_667];
    for t in times {
        save(&pattern(W, H), &dir, &format!("{}.png", stem(t)));
    }
    let seq = Sequence::open(d.path()).unwrap();
    let near = |dt: i64, tol: u64| {
        seq.nearest_frame(Modality::Image, Timestamp::from_micros(T0 + dt), tol)
    };
    assert_eq!(near(0, 0), Some(0));
    assert_eq!(near(1, 0), None);
    assert_eq!(near(1, 1), Some(0));
    assert_eq!(near(20_000, 16_667), Some(1)); // 13 333 from frame 1, 20 000 from frame 0
    assert_eq!(near(50_000, 16_667), Some(1)); // equally near 1 and 2: the earlier
    assert_eq!(near(50_001, 16_667), Some(2));
    assert_eq!(near(-16_667, 16_667), Some(0)); // before the first
    assert_eq!(near(-16_668, 16_667), None);
    assert_eq!(near(66_667 + 16_667, 16_667), Some(2)); // after the last
    assert_eq!(near(66_667 + 16_668, 16_667), None);
    // Picks by time go through the same lookup; one that finds nothing is a counted skip.
    let picks = [
        Pick::Near {
            t: Timestamp::from_micros(T0 + 30_000),
            tolerance_us: 5_000,
        },
        Pick::Near {
            t: Timestamp::from_micros(T0 + 1_000_000),
            tolerance_us: 5_000,
        },
    ];
    let (loaded, notes) = load_frames(&seq, &picks, &opts());
    assert_eq!(loaded.len(), 1);
    assert_eq!(loaded[0].index, 1);
    assert_eq!(notes.skipped.len(), 1);
    assert!(notes.skipped[0]
        .reason
        .contains("no image frame within 5000 µs"));
}

#[test]
fn stats_count_the_frames_and_read_one_header() {
    let (d, dir) = sequence();
    for t in [T0, T0 + 33_333, T0 + 66_667] {
        save(&pattern(W, H), &dir, &format!("{}.png", stem(t)));
    }
    // A broken later frame is not decoded by stats: only the first frame's header is read.
    write(
        &dir,
        &format!("{}.png", stem(T0 + 100_000)),
        b"not an image",
    );
    let st = mmuav_io::stats::sequence_stats(d.path()).unwrap();
    let img = st.image.clone().unwrap();
    assert_eq!((img.sequences, img.frames, img.size), (1, 4, Some((W, H))));
    assert!((img.rate_hz - 30.0).abs() < 1e-9, "{}", img.rate_hz);
    let table = mmuav_io::stats::format_table(std::slice::from_ref(&st));
    assert!(table.contains("[Image]"), "{table}");
    assert!(
        table.contains("4 (30.00)") && table.contains("64x24"),
        "{table}"
    );
    // Without Image/, no image section and no `image` in the JSON.
    let plain = tempfile::tempdir().unwrap();
    fs::create_dir_all(plain.path().join("lidar_360")).unwrap();
    let st2 = mmuav_io::stats::sequence_stats(plain.path()).unwrap();
    assert_eq!(st2.image, None);
    assert!(!mmuav_io::stats::format_table(&[st2]).contains("Image"));
    // Side by side, the column without images shows "-".
    let both = mmuav_io::stats::format_table(&[
        st,
        mmuav_io::stats::sequence_stats(plain.path()).unwrap(),
    ]);
    let row = both.lines().find(|l| l.contains("frame size")).unwrap();
    assert!(row.trim_end().ends_with('-'), "{row}");
}
