//! Reading and writing the dataset's `.npy` files.
//!
//! npyz parses the header (magic, version, dtype, shape, order); the data block is then
//! converted in bulk from the file's bytes, which is what makes loading a whole sequence take
//! milliseconds. What the readers accept:
//!
//! - point clouds: float64 or float32, either byte order, C or Fortran order, shape `(N,3)`;
//!   `(N,k>3)` keeps the first three columns (x, y, z) and notes it; `(0,)` and `(0,k)` are empty
//!   frames; at most [`MAX_COLUMNS`] columns. Exact `(0,0,0)` rows are the sensor driver's padding and are dropped; rows with a
//!   NaN or infinite coordinate are dropped. Both are counted in [`CloudNotes`].
//! - a position (`ground_truth/`): shape `(3,)` or `(1,3)`, float, finite.
//! - a class (`class/`): exactly one element of any integer dtype.
//!
//! Only regular files (or links to them) are read, at most [`crate::file::MAX_CLOUD_BYTES`] for a
//! cloud and [`crate::file::MAX_LABEL_BYTES`] for a label (see [`crate::file`]). The header's
//! length and the shape's size are checked against the bytes actually in the file, with checked
//! arithmetic, before anything is allocated or decoded.
//!
//! Anything else is an [`IoError`] naming the file and what is wrong with it.

use std::path::Path;

use mmuav_core::{Point, UavType};
use npyz::{DType, Endianness, NpyHeader, Order, TypeChar};

use crate::{atomic, file, IoError};

/// The most columns a point-cloud array may declare (x, y, z and extra per-point fields).
pub const MAX_COLUMNS: u64 = 1 << 16;

/// What loading a point cloud dropped or converted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CloudNotes {
    /// Exact `(0,0,0)` padding rows dropped.
    pub padding_rows: usize,
    /// Rows with a non-finite coordinate dropped.
    pub non_finite_rows: usize,
    /// Rows stored (real + padding + non-finite).
    pub stored_rows: usize,
    /// The file held float32 values.
    pub float32: bool,
    /// Columns beyond x, y, z that were ignored.
    pub extra_columns: usize,
}

impl CloudNotes {
    /// Adds another frame's notes (for per-stream totals).
    pub fn absorb(&mut self, other: &CloudNotes) {
        self.padding_rows += other.padding_rows;
        self.non_finite_rows += other.non_finite_rows;
        self.stored_rows += other.stored_rows;
        self.float32 |= other.float32;
        self.extra_columns = self.extra_columns.max(other.extra_columns);
    }
}

/// A loaded point cloud: the real points and what was dropped.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    pub points: Vec<Point>,
    pub notes: CloudNotes,
}

/// A small parsed array (a position or a class): shape and values widened to f64 (or i64 for integer dtypes).
struct RawArray {
    shape: Vec<u64>,
    values: Values,
}

enum Values {
    Float(Vec<f64>),
    Int(Vec<i64>),
}

fn read_raw(path: &Path) -> Result<RawArray, IoError> {
    let mut bytes = Vec::new();
    file::read_capped(path, file::MAX_LABEL_BYTES, &mut bytes)?;
    let (h, data) = parse_header(path, &bytes)?;
    let ts = &h.ts;
    let big = h.big;
    let values = match (ts.type_char(), ts.size_field()) {
        (TypeChar::Float, 8) => Values::Float(convert::<8, f64>(
            data,
            big,
            f64::from_le_bytes,
            f64::from_be_bytes,
        )),
        (TypeChar::Float, _) => Values::Float(convert::<4, f64>(
            data,
            big,
            |b| f64::from(f32::from_le_bytes(b)),
            |b| f64::from(f32::from_be_bytes(b)),
        )),
        (TypeChar::Int, 1) => Values::Int(data.iter().map(|&b| i64::from(b as i8)).collect()),
        (_, 1) => Values::Int(data.iter().map(|&b| i64::from(b)).collect()),
        (TypeChar::Int, 2) => Values::Int(convert::<2, i64>(
            data,
            big,
            |b| i64::from(i16::from_le_bytes(b)),
            |b| i64::from(i16::from_be_bytes(b)),
        )),
        (_, 2) => Values::Int(convert::<2, i64>(
            data,
            big,
            |b| i64::from(u16::from_le_bytes(b)),
            |b| i64::from(u16::from_be_bytes(b)),
        )),
        (TypeChar::Int, 4) => Values::Int(convert::<4, i64>(
            data,
            big,
            |b| i64::from(i32::from_le_bytes(b)),
            |b| i64::from(i32::from_be_bytes(b)),
        )),
        (_, 4) => Values::Int(convert::<4, i64>(
            data,
            big,
            |b| i64::from(u32::from_le_bytes(b)),
            |b| i64::from(u32::from_be_bytes(b)),
        )),
        (TypeChar::Int, _) => Values::Int(convert::<8, i64>(
            data,
            big,
            i64::from_le_bytes,
            i64::from_be_bytes,
        )),
        _ => {
            let v = convert::<8, u64>(data, big, u64::from_le_bytes, u64::from_be_bytes);
            Values::Int(
                v.into_iter()
                    .map(|x| i64::try_from(x).unwrap_or(i64::MAX))
                    .collect(),
            )
        }
    };
    Ok(RawArray {
        shape: h.shape,
        values,
    })
}

/// A checked header: the dtype is one of the supported numeric ones and the data block that
/// follows it has exactly the promised size.
struct Header {
    shape: Vec<u64>,
    order: Order,
    ts: npyz::TypeStr,
    big: bool,
    float32: bool,
}

fn parse_header<'b>(path: &Path, bytes: &'b [u8]) -> Result<(Header, &'b [u8]), IoError> {
    let fmt = |reason: String| IoError::NpyFormat {
        path: path.to_path_buf(),
        reason,
    };
    check_header_len(path, bytes)?;
    let (shape, order, ts, rest) = match canonical_header(bytes) {
        Some(h) => h,
        None => {
            let mut rest: &[u8] = bytes;
            let header = NpyHeader::from_reader(&mut rest).map_err(|e| fmt(e.to_string()))?;
            let DType::Plain(ts) = header.dtype() else {
                return Err(IoError::NpyDtype {
                    path: path.to_path_buf(),
                    dtype: header.dtype().descr(),
                    wanted: "a plain numeric dtype",
                });
            };
            (header.shape().to_vec(), header.order(), ts, rest)
        }
    };
    let supported = matches!(
        (ts.type_char(), ts.size_field()),
        (TypeChar::Float, 4 | 8)
            | (TypeChar::Int | TypeChar::Uint, 1 | 2 | 4 | 8)
            | (TypeChar::Bool, 1)
    );
    if !supported {
        return Err(IoError::NpyDtype {
            path: path.to_path_buf(),
            dtype: ts.to_string(),
            wanted: "float32/64 or an integer type",
        });
    }
    let n = shape
        .iter()
        .try_fold(1u64, |a, &d| a.checked_mul(d))
        .ok_or_else(|| fmt("shape too large".into()))?;
    let size = ts.size_field();
    let need = n
        .checked_mul(size)
        .ok_or_else(|| fmt("shape too large".into()))?;
    if (rest.len() as u64) < need {
        return Err(fmt(format!(
            "truncated: the header promises {n} values ({need} bytes) but {} bytes follow it",
            rest.len()
        )));
    }
    if (rest.len() as u64) > need {
        return Err(fmt(format!(
            "{} unexpected bytes after the data",
            rest.len() as u64 - need
        )));
    }
    let big = matches!(ts.endianness(), Endianness::Big);
    let float32 = matches!(ts.type_char(), TypeChar::Float) && size == 4;
    Ok((
        Header {
            shape,
            order,
            ts,
            big,
            float32,
        },
        rest,
    ))
}

/// The header as numpy writes it for a plain array, read without a general parser: version 1
/// or 2, then exactly `{'descr': 'D', 'fortran_order': False|True, 'shape': (S), }` padded with
/// spaces to a newline. npyz parses the dict as a Python literal with a grammar (pest), about
/// 180 000 instructions a header: a tenth of a whole run on the real sample, whose clouds all
/// have this form. Anything else (other key order, other spacing, version 3's UTF-8 header)
/// is `None` and goes to npyz; the result is the same either way (tested against npyz).
fn canonical_header(bytes: &[u8]) -> Option<(Vec<u64>, Order, npyz::TypeStr, &[u8])> {
    let rest = bytes.strip_prefix(b"\x93NUMPY")?;
    let (&major, rest) = rest.split_first()?;
    let (_minor, rest) = rest.split_first()?;
    let (len, rest) = match major {
        1 => {
            let (l, r) = rest.split_first_chunk::<2>()?;
            (usize::from(u16::from_le_bytes(*l)), r)
        }
        2 => {
            let (l, r) = rest.split_first_chunk::<4>()?;
            (usize::try_from(u32::from_le_bytes(*l)).ok()?, r)
        }
        _ => return None,
    };
    let text = std::str::from_utf8(rest.get(..len)?).ok()?;
    let data = rest.get(len..)?;
    let dict = text.strip_suffix('\n')?.trim_end_matches(' ');
    let inner = dict.strip_prefix("{'descr': '")?;
    let (descr, inner) = inner.split_once("', 'fortran_order': ")?;
    let (order, inner) = match inner.strip_prefix("False, 'shape': (") {
        Some(r) => (Order::C, r),
        None => (Order::Fortran, inner.strip_prefix("True, 'shape': (")?),
    };
    let dims = inner.strip_suffix("), }")?;
    // `()`, `(N,)`, `(N, M)`, ...: digits only, as numpy writes them.
    let dim = |d: &str| -> Option<u64> {
        if d.is_empty() || !d.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        d.parse().ok()
    };
    let shape: Vec<u64> = if dims.is_empty() {
        Vec::new()
    } else if let Some(one) = dims.strip_suffix(',') {
        vec![dim(one)?]
    } else {
        dims.split(", ").map(dim).collect::<Option<_>>()?
    };
    let ts: npyz::TypeStr = descr.parse().ok()?;
    Some((shape, order, ts, data))
}

/// The header's declared length must fit in the file: npyz allocates that many bytes before
/// reading them, and a version 2/3 header may declare up to 4 GiB. (A file without the magic
/// is left to npyz, which names the problem.)
fn check_header_len(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    let (start, declared) = match bytes {
        [0x93, b'N', b'U', b'M', b'P', b'Y', 1, _, a, b, ..] => {
            (10, u64::from(u16::from_le_bytes([*a, *b])))
        }
        [0x93, b'N', b'U', b'M', b'P', b'Y', 2 | 3, _, a, b, c, d, ..] => {
            (12, u64::from(u32::from_le_bytes([*a, *b, *c, *d])))
        }
        _ => return Ok(()),
    };
    let left = bytes.len() as u64 - start;
    if declared > left {
        return Err(IoError::NpyFormat {
            path: path.to_path_buf(),
            reason: format!("the header declares {declared} bytes but only {left} follow"),
        });
    }
    Ok(())
}

/// The rows and columns of a point-cloud array. The header has already been checked to promise
/// exactly the data that follows, so `rows * cols` values fit in the file; the column count is
/// bounded on its own because a `(0, k)` shape promises nothing whatever `k` is. `(0,)` and
/// `(0, k)` are empty clouds.
fn cloud_shape(path: &Path, shape: Vec<u64>) -> Result<(usize, usize), IoError> {
    let dims = match shape.as_slice() {
        [0] => Some((0, 3)),
        [r, c] if (*c >= 3 || *r == 0) && *c <= MAX_COLUMNS => {
            usize::try_from(*r).ok().zip(usize::try_from(*c).ok())
        }
        _ => None,
    };
    dims.ok_or(IoError::Shape {
        path: path.to_path_buf(),
        shape,
        expected: "(N,3), (N,k>3) or (0,), with at most 65536 columns",
    })
}

fn convert<const W: usize, T>(
    bytes: &[u8],
    big: bool,
    le: fn([u8; W]) -> T,
    be: fn([u8; W]) -> T,
) -> Vec<T> {
    let f = if big { be } else { le };
    bytes
        .chunks_exact(W)
        .map(|c| {
            let mut a = [0u8; W];
            a.copy_from_slice(c);
            f(a)
        })
        .collect()
}

/// Reads a point cloud file (see the module docs for what is accepted).
pub fn read_points(path: &Path) -> Result<PointCloud, IoError> {
    read_points_with(path, &mut Vec::new())
}

/// [`read_points`] reading the file through `buf`, which is reused across calls (loading a
/// stream this way avoids a fresh large allocation, and its page faults, per frame).
pub fn read_points_with(path: &Path, buf: &mut Vec<u8>) -> Result<PointCloud, IoError> {
    file::read_capped(path, file::MAX_CLOUD_BYTES, buf)?;
    let (h, data) = parse_header(path, buf)?;
    if !matches!(h.ts.type_char(), TypeChar::Float) {
        return Err(IoError::NpyDtype {
            path: path.to_path_buf(),
            dtype: h.ts.to_string(),
            wanted: "float32 or float64 points",
        });
    }
    let (rows, cols) = cloud_shape(path, h.shape)?;
    let mut notes = CloudNotes {
        stored_rows: rows,
        float32: h.float32,
        extra_columns: cols.saturating_sub(3),
        ..CloudNotes::default()
    };
    if rows == 0 {
        return Ok(PointCloud {
            points: Vec::new(),
            notes,
        });
    }
    let width = if h.float32 { 4 } else { 8 };
    let value = |i: usize| -> f64 {
        let Some(b) = data.get(i * width..(i + 1) * width) else {
            return f64::NAN;
        };
        match (h.float32, h.big) {
            (false, false) => f64::from_le_bytes(b.try_into().unwrap_or([0xff; 8])),
            (false, true) => f64::from_be_bytes(b.try_into().unwrap_or([0xff; 8])),
            (true, false) => f64::from(f32::from_le_bytes(b.try_into().unwrap_or([0xff; 4]))),
            (true, true) => f64::from(f32::from_be_bytes(b.try_into().unwrap_or([0xff; 4]))),
        }
    };
    let at = |r: usize, c: usize| match h.order {
        Order::C => value(r * cols + c),
        Order::Fortran => value(c * rows + r),
    };
    let mut points = Vec::with_capacity(rows.min(8192));
    fn classify(notes: &mut CloudNotes, points: &mut Vec<Point>, x: f64, y: f64, z: f64) {
        if x == 0.0 && y == 0.0 && z == 0.0 {
            notes.padding_rows += 1;
        } else if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            notes.non_finite_rows += 1;
        } else {
            points.push(Point::new(x, y, z));
        }
    }
    if !h.float32 && !h.big && h.order == Order::C {
        // The layout of every real file: little-endian float64 rows. Padding rows (±0 in all
        // three columns) are recognised from their bits, without decoding.
        const NO_SIGN: u64 = !(1u64 << 63);
        // A row's first three words, from a fixed-size view (no bounds checks per word).
        let words = |row: &[u8]| -> Option<(u64, u64, u64)> {
            let r: &[u8; 24] = row.first_chunk::<24>()?;
            let (a, rest) = r.split_first_chunk::<8>()?;
            let (b, c) = rest.split_first_chunk::<8>()?;
            let c: &[u8; 8] = c.first_chunk::<8>()?;
            Some((
                u64::from_le_bytes(*a),
                u64::from_le_bytes(*b),
                u64::from_le_bytes(*c),
            ))
        };
        // Blocks of rows that are all zero bytes (the padding at a file's tail) are counted
        // whole: an OR over the block's bytes, which the compiler vectorises.
        const BLOCK_ROWS: usize = 64;
        let row_bytes = 8 * cols;
        let body = data.get(..rows * row_bytes).unwrap_or(data);
        let rows_of = |block: &[u8], notes: &mut CloudNotes, points: &mut Vec<Point>| {
            for row in block.chunks_exact(row_bytes) {
                let Some((a, b, c)) = words(row) else {
                    // (cols >= 3: every row has three words.)
                    notes.non_finite_rows += 1;
                    continue;
                };
                if (a | b | c) & NO_SIGN == 0 {
                    notes.padding_rows += 1;
                    continue;
                }
                classify(
                    notes,
                    points,
                    f64::from_bits(a),
                    f64::from_bits(b),
                    f64::from_bits(c),
                );
            }
        };
        for block in body.chunks(BLOCK_ROWS * row_bytes) {
            if block.len() == BLOCK_ROWS * row_bytes && block.iter().fold(0u8, |x, &y| x | y) == 0 {
                notes.padding_rows += BLOCK_ROWS;
                continue;
            }
            rows_of(block, &mut notes, &mut points);
        }
        return Ok(PointCloud { points, notes });
    }
    for r in 0..rows {
        classify(&mut notes, &mut points, at(r, 0), at(r, 1), at(r, 2));
    }
    Ok(PointCloud { points, notes })
}

/// Reads a ground-truth position: shape `(3,)` or `(1,3)`, finite.
pub fn read_position(path: &Path) -> Result<Point, IoError> {
    let raw = read_raw(path)?;
    let Values::Float(v) = raw.values else {
        return Err(IoError::NpyDtype {
            path: path.to_path_buf(),
            dtype: "integer".into(),
            wanted: "a float position",
        });
    };
    match (raw.shape.as_slice(), v.as_slice()) {
        ([3] | [1, 3], &[x, y, z]) => {
            if x.is_finite() && y.is_finite() && z.is_finite() {
                Ok(Point::new(x, y, z))
            } else {
                Err(IoError::Value {
                    path: path.to_path_buf(),
                    reason: format!("non-finite position [{x}, {y}, {z}]"),
                })
            }
        }
        _ => Err(IoError::Shape {
            path: path.to_path_buf(),
            shape: raw.shape,
            expected: "(3,) or (1,3)",
        }),
    }
}

/// Reads a class label: exactly one integer, 0..=3.
pub fn read_class(path: &Path) -> Result<UavType, IoError> {
    let raw = read_raw(path)?;
    let Values::Int(v) = raw.values else {
        return Err(IoError::NpyDtype {
            path: path.to_path_buf(),
            dtype: "float".into(),
            wanted: "an integer class",
        });
    };
    match v.as_slice() {
        [c] => UavType::from_index(*c).map_err(|e| IoError::Value {
            path: path.to_path_buf(),
            reason: e.to_string(),
        }),
        _ => Err(IoError::Shape {
            path: path.to_path_buf(),
            shape: raw.shape,
            expected: "one element",
        }),
    }
}

fn header_bytes(descr: &str, shape: &[usize]) -> Vec<u8> {
    let shape_txt = match shape {
        [one] => format!("({one},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut dict =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_txt}, }}");
    // magic (6) + version (2) + header length (2) + dict + padding + '\n', a multiple of 64.
    let unpadded = 10 + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    dict.extend(std::iter::repeat_n(' ', pad));
    dict.push('\n');
    let mut out = Vec::with_capacity(10 + dict.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out
}

fn check_len(path: &Path, len: usize, shape: &[usize]) -> Result<(), IoError> {
    let n: usize = shape.iter().product();
    if n == len {
        Ok(())
    } else {
        Err(IoError::Value {
            path: path.to_path_buf(),
            reason: format!("{len} values do not fill shape {shape:?}"),
        })
    }
}

/// A version-1 `.npy` file built from header fields given as text, whatever they say: for tests
/// and tools that need files numpy would not write (a zero-width shape, a foreign `descr`). The
/// header is padded as numpy pads it; a header longer than 65535 bytes gets a wrong length field.
pub fn raw_v1(descr: &str, fortran_order: bool, shape: &str, data: &[u8]) -> Vec<u8> {
    let fortran = if fortran_order { "True" } else { "False" };
    let mut dict =
        format!("{{'descr': '{descr}', 'fortran_order': {fortran}, 'shape': {shape}, }}");
    while (10 + dict.len() + 1) % 64 != 0 {
        dict.push(' ');
    }
    dict.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&u16::try_from(dict.len()).unwrap_or(u16::MAX).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.extend_from_slice(data);
    out
}

/// Writes little-endian float64, C order, atomically (numpy's own header layout, version 1.0).
pub fn write_f64(path: &Path, data: &[f64], shape: &[usize]) -> Result<(), IoError> {
    check_len(path, data.len(), shape)?;
    let mut bytes = header_bytes("<f8", shape);
    bytes.reserve(data.len() * 8);
    for v in data {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    atomic::write_bytes(path, &bytes)
}

/// Writes little-endian int64, C order, atomically.
pub fn write_i64(path: &Path, data: &[i64], shape: &[usize]) -> Result<(), IoError> {
    check_len(path, data.len(), shape)?;
    let mut bytes = header_bytes("<i8", shape);
    for v in data {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    atomic::write_bytes(path, &bytes)
}

/// Writes a point cloud as `(N,3)` float64, zero-padded to `pad_to` rows when that is larger;
/// an empty cloud without padding is written as shape `(0,)`, like the radar driver does.
pub fn write_points(path: &Path, points: &[Point], pad_to: usize) -> Result<(), IoError> {
    let rows = points.len().max(pad_to);
    if rows == 0 {
        return write_f64(path, &[], &[0]);
    }
    let mut data = Vec::with_capacity(rows * 3);
    for p in points {
        data.extend_from_slice(&[p.x, p.y, p.z]);
    }
    data.resize(rows * 3, 0.0);
    write_f64(path, &data, &[rows, 3])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_numpy_aligned() {
        let h = header_bytes("<f8", &[20064, 3]);
        assert_eq!(h.len() % 64, 0);
        assert_eq!(&h[..8], b"\x93NUMPY\x01\x00");
        assert_eq!(*h.last().unwrap(), b'\n');
        let txt = String::from_utf8_lossy(&h[10..]);
        assert!(txt.starts_with("{'descr': '<f8', 'fortran_order': False, 'shape': (20064, 3), }"));
        assert!(String::from_utf8_lossy(&header_bytes("<f8", &[0])).contains("'shape': (0,)"));
    }

    /// The canonical fast path reads every header numpy writes as npyz does, and leaves
    /// every other form to npyz.
    #[test]
    fn the_canonical_header_agrees_with_npyz() {
        let file = |dict: &str, major: u8| {
            let mut b = b"\x93NUMPY".to_vec();
            b.push(major);
            b.push(0);
            let text = format!("{dict}{}\n", " ".repeat(7));
            match major {
                1 => b.extend_from_slice(&(text.len() as u16).to_le_bytes()),
                _ => b.extend_from_slice(&(text.len() as u32).to_le_bytes()),
            }
            b.extend_from_slice(text.as_bytes());
            b.extend_from_slice(&[0u8; 5]);
            b
        };
        let numpy = |descr: &str, fortran: &str, shape: &str| {
            format!("{{'descr': '{descr}', 'fortran_order': {fortran}, 'shape': {shape}, }}")
        };
        let mut canonical = 0;
        for (descr, fortran, shape) in [
            ("<f8", "False", "(20064, 3)"),
            ("<f4", "True", "(7, 4)"),
            (">f8", "False", "(3,)"),
            ("|u1", "False", "()"),
            ("<i8", "False", "(0, 3)"),
            ("<f8", "False", "(2, 3, 4)"),
        ] {
            for major in [1, 2] {
                let b = file(&numpy(descr, fortran, shape), major);
                let fast = canonical_header(&b).expect(shape);
                let mut rest: &[u8] = &b;
                let slow = NpyHeader::from_reader(&mut rest).unwrap();
                let DType::Plain(ts) = slow.dtype() else {
                    panic!("{descr}")
                };
                assert_eq!(fast.0, slow.shape().to_vec(), "{shape}");
                assert_eq!(fast.1, slow.order());
                assert_eq!(fast.2, ts);
                assert_eq!(fast.3, rest);
                canonical += 1;
            }
        }
        assert_eq!(canonical, 12);
        for dict in [
            "{'fortran_order': False, 'descr': '<f8', 'shape': (2, 3), }",
            "{'descr': '<f8', 'fortran_order': False, 'shape': (2,3), }",
            "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3)}",
            "{'descr': '<f8', 'fortran_order': False, 'shape': (-2, 3), }",
            "{'descr': '<f8', 'fortran_order': false, 'shape': (2, 3), }",
        ] {
            assert!(canonical_header(&file(dict, 1)).is_none(), "{dict}");
        }
        assert!(canonical_header(&file(&numpy("<f8", "False", "(2, 3)"), 3)).is_none());
    }

    #[test]
    fn round_trip_points_with_padding() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("1.000000.npy");
        let pts = vec![Point::new(1.0, -2.0, 3.5), Point::new(0.0, 0.0, 1e-9)];
        write_points(&p, &pts, 10).unwrap();
        let c = read_points(&p).unwrap();
        assert_eq!(c.points, pts);
        assert_eq!(c.notes.padding_rows, 8);
        assert_eq!(c.notes.stored_rows, 10);
        write_points(&p, &[], 0).unwrap();
        let c = read_points(&p).unwrap();
        assert!(c.points.is_empty());
        assert_eq!(c.notes.stored_rows, 0);
    }
}
