//! Structure-aware mutations. Every mutation is drawn from a seeded `ChaCha8Rng`, so a run is
//! reproducible from its seed. Generic byte mutations (bit flips, interesting bytes, inserts,
//! deletes, duplicated ranges, truncation) serve every format; the `.npy` mutator also edits
//! the header's fields (magic, version, header length, `descr`, `fortran_order`, `shape`), the
//! CSV mutator edits lines and fields (huge, negative, non-finite, empty, quoted values), and
//! the image mutator edits a PNG's header fields (size, bit depth, colour type) and chunk
//! lengths, then often mends every chunk's CRC so the damage reaches past the checksums, or a
//! JPEG's frame header (size, component count) and segment lengths, or cuts a JPEG at a marker.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Byte values that often sit on a boundary.
const INTERESTING: [u8; 8] = [0x00, 0x01, 0x7f, 0x80, 0xff, b'(', b',', b'\n'];

/// Shapes that have broken readers: empty, zero-width, overflowing, wrong rank.
const SHAPES: [&str; 12] = [
    "(0, 0)",
    "(0, 2305843009213693952)",
    "(2305843009213693952, 3)",
    "(18446744073709551615,)",
    "(0,)",
    "(3,)",
    "(1, 3)",
    "(5, 2)",
    "(4, 3, 1)",
    "()",
    "(-1, 3)",
    "(99999999999999999999, 3)",
];

const DESCRS: [&str; 9] = [
    "'<f8'", "'>f8'", "'<f4'", "'<i8'", "'|u1'", "'<c16'", "'<U3'", "'O'", "'zz'",
];

const FIELDS: [&str; 12] = [
    "9223372036854.775807",
    "-9223372036854.775807",
    "1e308",
    "-1.8e308",
    "nan",
    "inf",
    "",
    "\"[1, 2, 3]\"",
    "[1, 2]",
    "[1, 2, 3, 4]",
    "[nan, 0, 0]",
    "\u{feff}x",
];

/// One generic byte-level mutation of `data` (which may grow or shrink).
pub fn bytes(rng: &mut ChaCha8Rng, data: &mut Vec<u8>) {
    let len = data.len();
    match rng.random_range(0..7) {
        0 if len > 0 => {
            let i = rng.random_range(0..len);
            data[i] ^= 1 << rng.random_range(0..8);
        }
        1 if len > 0 => {
            let i = rng.random_range(0..len);
            data[i] = INTERESTING[rng.random_range(0..INTERESTING.len())];
        }
        2 => {
            let i = rng.random_range(0..=len);
            let n = rng.random_range(1..=16);
            let ins: Vec<u8> = (0..n).map(|_| rng.random()).collect();
            data.splice(i..i, ins);
        }
        3 if len > 0 => {
            let a = rng.random_range(0..len);
            let b = (a + rng.random_range(1..=64)).min(len);
            data.drain(a..b);
        }
        4 if len > 0 => {
            let a = rng.random_range(0..len);
            let b = (a + rng.random_range(1..=64)).min(len);
            let copy = data[a..b].to_vec();
            let at = rng.random_range(0..=len);
            data.splice(at..at, copy);
        }
        5 => {
            let keep = rng.random_range(0..=len);
            data.truncate(keep);
        }
        _ => data.extend((0..rng.random_range(1..=32)).map(|_| rng.random::<u8>())),
    }
}

/// The header of an `.npy` file: where the dictionary text starts and ends.
fn npy_header(data: &[u8]) -> Option<(usize, usize)> {
    if data.len() < 10 || &data[..6] != b"\x93NUMPY" {
        return None;
    }
    let (start, len) = match data[6] {
        1 => (10usize, usize::from(u16::from_le_bytes([data[8], data[9]]))),
        _ if data.len() >= 12 => (
            12,
            usize::try_from(u32::from_le_bytes([data[8], data[9], data[10], data[11]])).ok()?,
        ),
        _ => return None,
    };
    let end = start.checked_add(len)?;
    (end <= data.len()).then_some((start, end))
}

/// Replaces the value of `key` in the header dictionary text by `value` (same header length
/// where the text allows, padded or cut; the data after the header stays).
fn set_header_field(data: &mut Vec<u8>, key: &str, value: &str) {
    let Some((start, end)) = npy_header(data) else {
        return;
    };
    let Ok(text) = String::from_utf8(data[start..end].to_vec()) else {
        return;
    };
    let Some(k) = text.find(&format!("'{key}':")) else {
        return;
    };
    let v0 = k + key.len() + 3;
    let rest = &text[v0..];
    let v1 = if key == "shape" {
        rest.find(')').map(|i| v0 + i + 1)
    } else {
        rest.find(',').map(|i| v0 + i)
    };
    let Some(v1) = v1 else { return };
    let mut new = format!("{} {}{}", &text[..v0], value, &text[v1..]).into_bytes();
    // Keep the header's length so the data stays where it was: pad with spaces before the
    // last byte or cut trailing bytes (a header that no longer fits is a mutation too).
    let want = end - start;
    while new.len() < want {
        let at = new.len().saturating_sub(1);
        new.insert(at, b' ');
    }
    let trimmed = new.iter().rposition(|b| *b != b' ').map_or(0, |i| i + 1);
    new.truncate(want.max(trimmed));
    data.splice(start..end, new);
}

/// One `.npy`-aware mutation: a header field or a length/version byte, else a byte mutation.
pub fn npy(rng: &mut ChaCha8Rng, data: &mut Vec<u8>) {
    match rng.random_range(0..10) {
        0..=2 => set_header_field(data, "shape", SHAPES[rng.random_range(0..SHAPES.len())]),
        3 => set_header_field(data, "descr", DESCRS[rng.random_range(0..DESCRS.len())]),
        4 => {
            let v = if rng.random_bool(0.5) {
                "True"
            } else {
                "Flase"
            };
            set_header_field(data, "fortran_order", v);
        }
        5 if data.len() > 11 => {
            // Header length or version.
            let i = rng.random_range(6..12);
            data[i] = INTERESTING[rng.random_range(0..INTERESTING.len())];
        }
        _ => bytes(rng, data),
    }
}

/// One CSV-aware mutation: a field replaced, a line duplicated, dropped or cut, else a byte
/// mutation.
pub fn csv(rng: &mut ChaCha8Rng, data: &mut Vec<u8>) {
    let text = String::from_utf8_lossy(data).into_owned();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    if lines.is_empty() {
        return bytes(rng, data);
    }
    let li = rng.random_range(0..lines.len());
    match rng.random_range(0..6) {
        0 | 1 => {
            let fields: Vec<&str> = lines[li].split(',').collect();
            let fi = rng.random_range(0..fields.len());
            let mut f: Vec<String> = fields.iter().map(|s| (*s).to_owned()).collect();
            f[fi] = FIELDS[rng.random_range(0..FIELDS.len())].to_owned();
            lines[li] = f.join(",");
        }
        2 => {
            let l = lines[li].clone();
            lines.insert(li, l);
        }
        3 => {
            lines.remove(li);
        }
        4 => {
            let cut = rng.random_range(0..=lines[li].len());
            let cut = (0..=cut)
                .rev()
                .find(|&c| lines[li].is_char_boundary(c))
                .unwrap_or(0);
            lines[li].truncate(cut);
        }
        _ => {
            *data = lines.join("\n").into_bytes();
            return bytes(rng, data);
        }
    }
    *data = lines.join("\n").into_bytes();
    if rng.random_bool(0.8) {
        data.push(b'\n');
    }
}

/// Sizes that have broken image readers: zero, one, the expected 64×24 and its neighbours,
/// the largest side accepted, and huge.
const IMAGE_SIDES: [u32; 9] = [0, 1, 23, 24, 64, 65, 16384, 60000, u32::MAX];

/// The chunks of a PNG: (offset of the length field, data length), as far as they parse.
fn png_chunks(data: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    if !data.starts_with(b"\x89PNG\r\n\x1a\n") {
        return out;
    }
    let mut at = 8usize;
    while let Some(len) = data.get(at..at + 4) {
        let len = u32::from_be_bytes([len[0], len[1], len[2], len[3]]) as usize;
        let end = at.saturating_add(12).saturating_add(len);
        if end > data.len() {
            break;
        }
        out.push((at, len));
        at = end;
    }
    out
}

/// Recomputes the CRC of every whole chunk of a PNG.
fn png_fix_crcs(data: &mut [u8]) {
    for (at, len) in png_chunks(data) {
        let body = at + 4..at + 8 + len;
        let crc = crc32fast::hash(&data[body.clone()]).to_be_bytes();
        data[body.end..body.end + 4].copy_from_slice(&crc);
    }
}

/// One PNG-aware mutation: a header field (width, height, bit depth, colour type, interlace) or
/// a chunk's length, else a byte mutation; CRCs mended after most of them.
fn png(rng: &mut ChaCha8Rng, data: &mut Vec<u8>) {
    // IHDR's data starts at byte 16: width, height (4 bytes each), depth, colour, compression,
    // filter, interlace.
    match rng.random_range(0..8) {
        0 | 1 if data.len() >= 33 => {
            let side = IMAGE_SIDES[rng.random_range(0..IMAGE_SIDES.len())].to_be_bytes();
            let at = 16 + 4 * rng.random_range(0..2);
            data[at..at + 4].copy_from_slice(&side);
        }
        2 if data.len() >= 33 => {
            let at = 24 + rng.random_range(0..5);
            data[at] = [0u8, 1, 2, 3, 4, 6, 8, 16, 255][rng.random_range(0..9)];
        }
        3 => {
            let chunks = png_chunks(data);
            if !chunks.is_empty() {
                let (at, _) = chunks[rng.random_range(0..chunks.len())];
                let len = [0u32, 1, 13, 0x7fff_ffff, u32::MAX][rng.random_range(0..5)];
                data[at..at + 4].copy_from_slice(&len.to_be_bytes());
            }
        }
        _ => bytes(rng, data),
    }
    if rng.random_bool(0.8) {
        png_fix_crcs(data);
    }
}

/// The offsets of a JPEG's markers (`FF xx`, `xx` not 00 or FF).
fn jpeg_markers(data: &[u8]) -> Vec<usize> {
    data.windows(2)
        .enumerate()
        .filter(|(_, w)| w[0] == 0xff && w[1] != 0 && w[1] != 0xff)
        .map(|(i, _)| i)
        .collect()
}

/// One JPEG-aware mutation: the frame header's size or component count, a segment length, a
/// cut at a marker, else a byte mutation.
fn jpeg(rng: &mut ChaCha8Rng, data: &mut Vec<u8>) {
    let markers = jpeg_markers(data);
    let sof = markers
        .iter()
        .copied()
        .find(|&i| matches!(data[i + 1], 0xc0..=0xc3))
        .filter(|&i| i + 10 <= data.len());
    match (rng.random_range(0..8), sof) {
        (0 | 1, Some(i)) => {
            // Height at i + 5, width at i + 7, 16 bits each.
            let side = IMAGE_SIDES[rng.random_range(0..IMAGE_SIDES.len())].min(0xffff) as u16;
            let at = i + 5 + 2 * rng.random_range(0..2);
            data[at..at + 2].copy_from_slice(&side.to_be_bytes());
        }
        (2, Some(i)) => data[i + 9] = [0u8, 1, 2, 3, 4, 255][rng.random_range(0..6)],
        (3, _) if !markers.is_empty() => {
            let i = markers[rng.random_range(0..markers.len())];
            if i + 4 <= data.len() {
                let len = [0u16, 1, 2, 0x7fff, 0xffff][rng.random_range(0..5)];
                data[i + 2..i + 4].copy_from_slice(&len.to_be_bytes());
            }
        }
        (4, _) if !markers.is_empty() => {
            let i = markers[rng.random_range(0..markers.len())];
            data.truncate(i);
            if rng.random_bool(0.5) {
                // A cut-off file that still ends with an end-of-image marker.
                data.extend_from_slice(&[0xff, 0xd9]);
            }
        }
        _ => bytes(rng, data),
    }
}

/// One image-aware mutation: PNG- or JPEG-aware by the input's signature, else bytes.
pub fn image(rng: &mut ChaCha8Rng, data: &mut Vec<u8>) {
    if data.starts_with(b"\x89PNG") {
        png(rng, data);
    } else if data.starts_with(&[0xff, 0xd8]) {
        jpeg(rng, data);
    } else {
        bytes(rng, data);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn npy_header_fields_are_replaced_in_place() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        mmuav_io::npy::write_f64(&p, &[1.0, 2.0, 3.0], &[1, 3]).unwrap();
        let orig = std::fs::read(&p).unwrap();
        let mut d = orig.clone();
        set_header_field(&mut d, "shape", "(0, 0)");
        let (s, e) = npy_header(&d).unwrap();
        let text = String::from_utf8_lossy(&d[s..e]);
        assert!(text.contains("'shape': (0, 0)"), "{text}");
        // The data after the header is untouched.
        assert_eq!(&d[e..], &orig[npy_header(&orig).unwrap().1..]);
    }

    #[test]
    fn png_crcs_are_mended_after_a_header_edit() {
        let png = crate::seeds::builtin(crate::Target::Image).remove(0);
        assert!(png.starts_with(b"\x89PNG"));
        let chunks = png_chunks(&png);
        assert_eq!(&png[chunks[0].0 + 4..chunks[0].0 + 8], b"IHDR");
        // The CRC function agrees with the encoder's CRCs.
        let mut same = png.clone();
        png_fix_crcs(&mut same);
        assert_eq!(same, png);
        // A size edit with the CRC mended reaches the size check, not the checksum.
        let mut d = png.clone();
        d[16..20].copy_from_slice(&32u32.to_be_bytes());
        png_fix_crcs(&mut d);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.png");
        std::fs::write(&p, &d).unwrap();
        let e = mmuav_io::image::read_frame(&p, &mmuav_io::image::ReadOptions::expecting(64, 24))
            .unwrap_err()
            .to_string();
        assert!(e.contains("wrong image size 32×24"), "{e}");
    }

    #[test]
    fn mutations_are_reproducible() {
        let base = b"sequence,timestamp,position,class\ns,1.000000,\"[1, 2, 3]\",0\n".to_vec();
        let run = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut d = base.clone();
            for _ in 0..50 {
                csv(&mut rng, &mut d);
            }
            d
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }
}
