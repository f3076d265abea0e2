//! A reader for PyTorch `.pth` state_dict files: [`read_state_dict`] gives every tensor of the
//! state_dict, in the file's key order, as a row-major f32 [`StateTensor`].
//!
//! Two containers are read:
//!
//! * the **legacy** serialization (`torch.save(..., _use_new_zipfile_serialization=False)`):
//!   a pickle of the magic number `0x1950a86a20f9469cfc6c`, a pickle of the protocol version
//!   (1001), a pickle of the system-info dict, the main pickle (the state_dict, whose tensors are
//!   `torch._utils._rebuild_tensor_v2(storage, offset, size, stride, ...)` calls over storages
//!   given as persistent ids `('storage', torch.FloatStorage, key, location, numel, view)`),
//!   a pickle of the list of storage keys, then for each key in that order an 8-byte
//!   little-endian element count and the raw little-endian data;
//! * the **zip** serialization of current PyTorch: `<archive>/data.pkl` (the same main pickle,
//!   with 5-tuple persistent ids) and one `<archive>/data/<key>` entry per storage.
//!
//! Storages of f32 are read as they are; f64, f16 and bf16 storages are converted to f32;
//! any other element type is [`PthErrorKind::UnsupportedStorage`].
//!
//! The pickle interpreter is written here by hand, for the opcode subset `torch.save` emits,
//! because candle's `candle_core::pickle` only reads the zip container: its readers open the
//! file as a zip archive and have no path for the legacy stream, which is what the project's
//! reference model is; they also keep the tensors in a hash map, losing the state_dict's order.
//! The interpreter never executes anything: globals are recorded as names, and only the torch
//! rebuild functions (`_rebuild_tensor_v2`, `_rebuild_tensor`, `_rebuild_parameter`) and
//! `collections.OrderedDict` are given meaning; any other call stays an opaque object (and is
//! refused if it is where a tensor must be).
//!
//! Every malformed input (truncation, an unknown opcode, a wrong magic number, a missing
//! storage, sizes that do not fit, a value that is not a tensor) is a [`PthError`] naming the
//! file; no size read from the file is allocated before it is checked against the bytes left.

use std::collections::HashMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::rc::Rc;

/// One tensor of a state_dict: its shape and its elements in row-major order.
#[derive(Debug, Clone, PartialEq)]
pub struct StateTensor {
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

/// A `.pth` file could not be read: the file, and what was wrong with it.
#[derive(Debug, thiserror::Error)]
#[error("{}: {kind}", path.display())]
pub struct PthError {
    pub path: PathBuf,
    pub kind: PthErrorKind,
}

/// What was wrong with a `.pth` file.
#[derive(Debug, thiserror::Error)]
pub enum PthErrorKind {
    /// The file could not be read.
    #[error("cannot read: {0}")]
    Io(#[source] std::io::Error),
    /// The file ends before the structure it started.
    #[error("truncated: {0} runs past the end of the file")]
    Truncated(String),
    /// The legacy stream does not start with PyTorch's magic number (nor is it a zip archive).
    #[error("not a PyTorch file: wrong magic number")]
    BadMagic,
    /// The legacy serialization version is not 1001.
    #[error("unsupported legacy serialization version {0} (expected 1001)")]
    UnsupportedVersion(i128),
    /// The file was written on a big-endian machine.
    #[error("big-endian file: only little-endian storages are supported")]
    BigEndian,
    /// A pickle uses an opcode outside the supported subset.
    #[error("unknown pickle opcode 0x{opcode:02x} at byte {offset}")]
    UnknownOpcode { opcode: u8, offset: usize },
    /// A pickle is ill-formed (stack underflow, wrong operand types, ...).
    #[error("malformed pickle at byte {offset}: {what}")]
    Malformed { offset: usize, what: String },
    /// The file's structure is not that of a saved state_dict.
    #[error("not a state_dict: {0}")]
    NotAStateDict(String),
    /// A state_dict entry is not a tensor.
    #[error("entry {0:?} is not a tensor")]
    NotATensor(String),
    /// A storage is of an element type this reader does not convert.
    #[error("storage {key:?} is a torch.{class}, not a float storage")]
    UnsupportedStorage { key: String, class: String },
    /// A tensor refers to a storage the file does not hold.
    #[error("storage {0:?} is missing")]
    MissingStorage(String),
    /// A storage holds fewer elements than its tensors need, or sizes overflow.
    #[error("bad sizes: {0}")]
    BadSize(String),
    /// The zip container is unreadable.
    #[error("bad zip archive: {0}")]
    Zip(#[source] zip::result::ZipError),
}

type KResult<T> = std::result::Result<T, PthErrorKind>;

/// Reads the state_dict of a `.pth` file (legacy or zip serialization) as `(name, tensor)`
/// pairs in the file's key order.
pub fn read_state_dict(path: &Path) -> Result<Vec<(String, StateTensor)>, PthError> {
    let wrap = |kind| PthError {
        path: path.to_path_buf(),
        kind,
    };
    let bytes = std::fs::read(path).map_err(|e| wrap(PthErrorKind::Io(e)))?;
    read_state_dict_bytes(&bytes).map_err(wrap)
}

/// [`read_state_dict`] on the bytes of a file; errors carry no path.
fn read_state_dict_bytes(bytes: &[u8]) -> KResult<Vec<(String, StateTensor)>> {
    if bytes.starts_with(b"PK\x03\x04") {
        read_zip(bytes)
    } else {
        read_legacy(bytes)
    }
}

// ---------------------------------------------------------------------------------------------
// Containers

/// The element types of the storages this reader converts.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Dtype {
    F32,
    F64,
    F16,
    Bf16,
}

impl Dtype {
    fn size(self) -> usize {
        match self {
            Dtype::F32 => 4,
            Dtype::F64 => 8,
            Dtype::F16 | Dtype::Bf16 => 2,
        }
    }

    fn from_class(class: &str) -> Option<Self> {
        match class {
            "FloatStorage" => Some(Dtype::F32),
            "DoubleStorage" => Some(Dtype::F64),
            "HalfStorage" => Some(Dtype::F16),
            "BFloat16Storage" => Some(Dtype::Bf16),
            _ => None,
        }
    }

    /// Element `i` of a little-endian storage whose bytes hold at least `i + 1` elements.
    fn get(self, bytes: &[u8], i: usize) -> Option<f32> {
        let s = self.size();
        let b = bytes.get(i.checked_mul(s)?..i.checked_mul(s)?.checked_add(s)?)?;
        Some(match self {
            Dtype::F32 => f32::from_le_bytes(b.try_into().ok()?),
            Dtype::F64 => f64::from_le_bytes(b.try_into().ok()?) as f32,
            Dtype::F16 => f16_to_f32(u16::from_le_bytes(b.try_into().ok()?)),
            Dtype::Bf16 => f32::from_bits(u32::from(u16::from_le_bytes(b.try_into().ok()?)) << 16),
        })
    }
}

/// IEEE half to single precision (exact).
fn f16_to_f32(h: u16) -> f32 {
    let sign = u32::from(h >> 15) << 31;
    let exp = u32::from((h >> 10) & 0x1f);
    let man = u32::from(h & 0x3ff);
    let bits = match (exp, man) {
        (0, 0) => sign,
        (0, _) => {
            // Subnormal: normalise the mantissa.
            let mut e = 127 - 15 + 1;
            let mut m = man;
            while m & 0x400 == 0 {
                m <<= 1;
                e -= 1;
            }
            sign | (e << 23) | ((m & 0x3ff) << 13)
        }
        (0x1f, _) => sign | 0x7f80_0000 | (man << 13),
        _ => sign | ((exp + 127 - 15) << 23) | (man << 13),
    };
    f32::from_bits(bits)
}

/// The legacy stream: magic, version, sys info, main pickle, storage keys, storage data.
fn read_legacy(bytes: &[u8]) -> KResult<Vec<(String, StateTensor)>> {
    const MAGIC: i128 = 0x1950_a86a_20f9_469c_fc6c;
    let mut pos = 0;
    let magic = match unpickle(bytes, &mut pos) {
        Ok(v) => v,
        Err(e @ PthErrorKind::Truncated(_)) => return Err(e),
        // A first value that does not even unpickle is simply not PyTorch's magic number.
        Err(_) => return Err(PthErrorKind::BadMagic),
    };
    if !matches!(*magic, Value::Int(MAGIC)) {
        return Err(PthErrorKind::BadMagic);
    }
    let version = unpickle(bytes, &mut pos)?;
    match *version {
        Value::Int(1001) => {}
        Value::Int(v) => return Err(PthErrorKind::UnsupportedVersion(v)),
        _ => return Err(not_dict("the protocol version is not an integer")),
    }
    let sys_info = unpickle(bytes, &mut pos)?;
    if let Value::Dict(items) = &*sys_info {
        for (k, v) in items {
            if matches!(&**k, Value::Str(s) if s == "little_endian")
                && matches!(&**v, Value::Bool(false))
            {
                return Err(PthErrorKind::BigEndian);
            }
        }
    }
    let (main, dtypes) = unpickle_main(bytes, &mut pos)?;
    let keys = unpickle(bytes, &mut pos)?;
    let keys = match &*keys {
        Value::List(items) | Value::Tuple(items) => items
            .iter()
            .map(|k| match &**k {
                Value::Str(s) => Ok(s.clone()),
                _ => Err(not_dict("a storage key is not a string")),
            })
            .collect::<KResult<Vec<_>>>()?,
        _ => return Err(not_dict("the storage key list is not a list")),
    };
    let entries = state_dict_entries(&main)?;
    // The storage blocks, in key order; each is read with its own dtype.
    let mut data: HashMap<String, &[u8]> = HashMap::new();
    for key in &keys {
        let count = take(bytes, &mut pos, 8, || {
            format!("the size of storage {key:?}")
        })?;
        let count = u64::from_le_bytes(count.try_into().map_err(|_| trunc("a storage size"))?);
        // The element type, hence the block's length, comes from the storage's persistent id.
        let elem = dtypes
            .get(key.as_str())
            .ok_or_else(|| {
                not_dict(&format!(
                    "storage {key:?} is listed but no persistent id names it"
                ))
            })?
            .size();
        let len = usize::try_from(count)
            .ok()
            .and_then(|c| c.checked_mul(elem))
            .ok_or_else(|| {
                PthErrorKind::BadSize(format!("storage {key:?} claims {count} elements"))
            })?;
        let block = take(bytes, &mut pos, len, || {
            format!("storage {key:?} ({count} elements)")
        })?;
        data.insert(key.clone(), block);
    }
    build_tensors(&entries, |key| data.get(key).copied())
}

/// The zip archive: `<prefix>data.pkl` and `<prefix>data/<key>`.
fn read_zip(bytes: &[u8]) -> KResult<Vec<(String, StateTensor)>> {
    let mut archive =
        zip::ZipArchive::new(std::io::Cursor::new(bytes)).map_err(PthErrorKind::Zip)?;
    let names: Vec<String> = archive
        .file_names()
        .map(|n| n.map(|n| n.into_owned()))
        .collect::<Result<_, _>>()
        .map_err(PthErrorKind::Zip)?;
    let pkl = names
        .iter()
        .filter(|n| *n == "data.pkl" || n.ends_with("/data.pkl"))
        .min_by_key(|n| n.len())
        .ok_or_else(|| not_dict("the zip archive has no data.pkl"))?;
    let prefix = pkl[..pkl.len() - "data.pkl".len()].to_string();
    if let Some(order) = names.iter().find(|n| **n == format!("{prefix}byteorder")) {
        let order = zip_entry(&mut archive, order, bytes.len())?;
        if order.trim_ascii() != b"little" {
            return Err(PthErrorKind::BigEndian);
        }
    }
    let pickle = zip_entry(&mut archive, pkl, bytes.len())?;
    let mut pos = 0;
    let (main, _) = unpickle_main(&pickle, &mut pos)?;
    let entries = state_dict_entries(&main)?;
    let storages = storages_of(&entries);
    let names: std::collections::HashSet<&str> = names.iter().map(String::as_str).collect();
    let mut data: HashMap<String, Vec<u8>> = HashMap::new();
    for key in storages.keys() {
        let name = format!("{prefix}data/{key}");
        if !names.contains(name.as_str()) {
            return Err(PthErrorKind::MissingStorage((*key).to_string()));
        }
        data.insert(
            (*key).to_string(),
            zip_entry(&mut archive, &name, bytes.len())?,
        );
    }
    build_tensors(&entries, |key| data.get(key).map(Vec::as_slice))
}

/// The bytes of one zip entry, its declared size checked against the archive's size first.
fn zip_entry(
    archive: &mut zip::ZipArchive<std::io::Cursor<&[u8]>>,
    name: &str,
    archive_len: usize,
) -> KResult<Vec<u8>> {
    let entry = archive.by_name(name).map_err(PthErrorKind::Zip)?;
    let size = entry.size();
    // PyTorch stores its entries uncompressed, so an entry cannot be larger than the archive.
    if size > archive_len as u64 {
        return Err(PthErrorKind::BadSize(format!(
            "zip entry {name:?} claims {size} bytes in a {archive_len}-byte archive"
        )));
    }
    let mut out = Vec::with_capacity(size as usize);
    entry
        .take(size)
        .read_to_end(&mut out)
        .map_err(|e| PthErrorKind::Zip(zip::result::ZipError::Io(e)))?;
    if out.len() as u64 != size {
        return Err(trunc(&format!("zip entry {name:?}")));
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// From pickled values to tensors

/// A storage as a persistent id names it.
#[derive(Debug, Clone, PartialEq)]
struct StorageRef {
    dtype: Dtype,
    key: String,
    numel: usize,
}

/// A tensor as `_rebuild_tensor_v2` describes it.
#[derive(Debug, Clone, PartialEq)]
struct TensorRef {
    storage: StorageRef,
    offset: usize,
    shape: Vec<usize>,
    stride: Vec<usize>,
}

/// The `(name, tensor)` entries of the main pickle, which must be a dict of tensors.
fn state_dict_entries(main: &Value) -> KResult<Vec<(String, TensorRef)>> {
    let Value::Dict(items) = main else {
        return Err(not_dict(&format!(
            "the main pickle is {}, not a dict",
            main.kind()
        )));
    };
    let mut out: Vec<(String, TensorRef)> = Vec::with_capacity(items.len());
    let mut index: HashMap<&str, usize> = HashMap::new();
    for (k, v) in items {
        let Value::Str(name) = &**k else {
            return Err(not_dict(&format!("a key is {}, not a string", k.kind())));
        };
        let Value::Tensor(t) = &**v else {
            return Err(PthErrorKind::NotATensor(name.clone()));
        };
        // Python semantics: a repeated key keeps its first place and takes the last value.
        match index.get(name.as_str()) {
            Some(&i) => out[i].1 = t.clone(),
            None => {
                index.insert(name, out.len());
                out.push((name.clone(), t.clone()));
            }
        }
    }
    Ok(out)
}

/// Every storage the tensors use, by key (the pickle already checked that the persistent ids
/// of one key agree on its type).
fn storages_of(entries: &[(String, TensorRef)]) -> HashMap<&str, &StorageRef> {
    entries
        .iter()
        .map(|(_, t)| (t.storage.key.as_str(), &t.storage))
        .collect()
}

/// Gathers each tensor's elements from its storage bytes, following offset and strides.
fn build_tensors<'a>(
    entries: &[(String, TensorRef)],
    data: impl Fn(&str) -> Option<&'a [u8]>,
) -> KResult<Vec<(String, StateTensor)>> {
    let mut out = Vec::with_capacity(entries.len());
    for (name, t) in entries {
        let s = &t.storage;
        let bytes = data(&s.key).ok_or_else(|| PthErrorKind::MissingStorage(s.key.clone()))?;
        let have = bytes.len() / s.dtype.size();
        let bad = |what: String| PthErrorKind::BadSize(format!("tensor {name:?}: {what}"));
        if have < s.numel {
            return Err(bad(format!(
                "storage {:?} holds {have} elements, its id claims {}",
                s.key, s.numel
            )));
        }
        if t.shape.len() != t.stride.len() {
            return Err(bad(format!(
                "shape {:?} and stride {:?} differ in rank",
                t.shape, t.stride
            )));
        }
        let overflow = || bad("sizes overflow".to_string());
        let count = t
            .shape
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d))
            .ok_or_else(overflow)?;
        if count > 0 {
            // The last element the tensor touches must lie inside the storage.
            let last = t
                .shape
                .iter()
                .zip(&t.stride)
                .try_fold(t.offset, |a, (&d, &st)| {
                    (d - 1).checked_mul(st).and_then(|x| a.checked_add(x))
                })
                .ok_or_else(overflow)?;
            if last >= have {
                return Err(bad(format!(
                    "offset {} with shape {:?} and stride {:?} reaches element {last} of a \
                     {have}-element storage",
                    t.offset, t.shape, t.stride
                )));
            }
            // Every element is read from the file, so a tensor may not hold more elements
            // than its storage (this bounds the allocation by the file's size).
            if count > have {
                return Err(bad(format!(
                    "{count} elements from a {have}-element storage"
                )));
            }
        }
        let mut values = Vec::with_capacity(count);
        let mut index = vec![0usize; t.shape.len()];
        for _ in 0..count {
            let at = index
                .iter()
                .zip(&t.stride)
                .fold(t.offset, |a, (&i, &st)| a + i * st);
            values.push(s.dtype.get(bytes, at).ok_or_else(overflow)?);
            // Row-major odometer.
            for d in (0..index.len()).rev() {
                index[d] += 1;
                if index[d] < t.shape[d] {
                    break;
                }
                index[d] = 0;
            }
        }
        out.push((
            name.clone(),
            StateTensor {
                shape: t.shape.clone(),
                data: values,
            },
        ));
    }
    Ok(out)
}

fn not_dict(what: &str) -> PthErrorKind {
    PthErrorKind::NotAStateDict(what.to_string())
}

fn trunc(what: &str) -> PthErrorKind {
    PthErrorKind::Truncated(what.to_string())
}

/// `n` bytes at `*pos`, advancing it; a truncation error names `what` otherwise.
fn take<'a>(
    bytes: &'a [u8],
    pos: &mut usize,
    n: usize,
    what: impl FnOnce() -> String,
) -> KResult<&'a [u8]> {
    let end = pos
        .checked_add(n)
        .filter(|&e| e <= bytes.len())
        .ok_or_else(|| PthErrorKind::Truncated(what()))?;
    let out = &bytes[*pos..end];
    *pos = end;
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// The pickle interpreter

/// A pickled value. Children are shared (`Rc`), so memo gets copy nothing.
#[derive(Clone)]
enum Value {
    None,
    Bool(bool),
    Int(i128),
    /// A float or a bytes object: a state_dict has no use for their values.
    Float,
    Str(String),
    Bytes,
    Tuple(Vec<V>),
    List(Vec<V>),
    Dict(Vec<(V, V)>),
    /// A `GLOBAL`: module and name, never resolved.
    Global(String, String),
    /// A storage named by a persistent id.
    Storage(StorageRef),
    /// A tensor rebuilt from a storage.
    Tensor(TensorRef),
    /// Any other call (`REDUCE`, `NEWOBJ`): kept as an opaque object.
    Object(V, V),
}

type V = Rc<Value>;

/// Dropping is iterative: a hostile pickle may nest containers far deeper than the call
/// stack could unwind recursively.
impl Drop for Value {
    fn drop(&mut self) {
        let mut pending: Vec<V> = Vec::new();
        self.take_children(&mut pending);
        while let Some(child) = pending.pop() {
            if let Ok(mut value) = Rc::try_unwrap(child) {
                value.take_children(&mut pending);
                // `value` drops here with no children left.
            }
        }
    }
}

impl Value {
    /// Moves this value's children into `out`, leaving it childless.
    fn take_children(&mut self, out: &mut Vec<V>) {
        match self {
            Value::Tuple(items) | Value::List(items) => out.append(items),
            Value::Dict(items) => {
                for (k, v) in std::mem::take(items) {
                    out.push(k);
                    out.push(v);
                }
            }
            Value::Object(a, b) => {
                let none = Rc::new(Value::None);
                out.push(std::mem::replace(a, none.clone()));
                out.push(std::mem::replace(b, none));
            }
            _ => {}
        }
    }

    fn kind(&self) -> &'static str {
        match self {
            Value::None => "None",
            Value::Bool(_) => "a bool",
            Value::Int(_) => "an int",
            Value::Float => "a float",
            Value::Str(_) => "a string",
            Value::Bytes => "bytes",
            Value::Tuple(_) => "a tuple",
            Value::List(_) => "a list",
            Value::Dict(_) => "a dict",
            Value::Global(..) => "a global",
            Value::Storage(_) => "a storage",
            Value::Tensor(_) => "a tensor",
            Value::Object(..) => "an object",
        }
    }
}

/// The most elements copied by copy-on-write of shared containers in one pickle; a pickle
/// that mutates memoised containers over and over is refused rather than growing memory.
const COPY_BUDGET: usize = 1 << 24;

struct Machine<'a> {
    bytes: &'a [u8],
    pos: usize,
    /// Offset of the opcode being run, for error messages.
    at: usize,
    stack: Vec<V>,
    marks: Vec<usize>,
    memo: HashMap<u32, V>,
    copied: usize,
    /// The element type of every storage a persistent id named.
    dtypes: HashMap<String, Dtype>,
}

/// Runs one pickle from `*pos` to its `STOP`, leaving `*pos` after it.
fn unpickle(bytes: &[u8], pos: &mut usize) -> KResult<V> {
    Ok(unpickle_main(bytes, pos)?.0)
}

/// [`unpickle`], also giving the element type of every storage its persistent ids named.
fn unpickle_main(bytes: &[u8], pos: &mut usize) -> KResult<(V, HashMap<String, Dtype>)> {
    let mut m = Machine {
        bytes,
        pos: *pos,
        at: *pos,
        stack: Vec::new(),
        marks: Vec::new(),
        memo: HashMap::new(),
        copied: 0,
        dtypes: HashMap::new(),
    };
    let out = m.run()?;
    *pos = m.pos;
    Ok((out, std::mem::take(&mut m.dtypes)))
}

impl<'a> Machine<'a> {
    fn malformed(&self, what: impl Into<String>) -> PthErrorKind {
        PthErrorKind::Malformed {
            offset: self.at,
            what: what.into(),
        }
    }

    fn take(&mut self, n: usize) -> KResult<&'a [u8]> {
        let at = self.at;
        take(self.bytes, &mut self.pos, n, || {
            format!("the pickle operand at byte {at}")
        })
    }

    fn u8(&mut self) -> KResult<u8> {
        Ok(self.take(1)?[0])
    }

    fn array<const N: usize>(&mut self) -> KResult<[u8; N]> {
        let b = self.take(N)?;
        b.try_into().map_err(|_| trunc("a pickle operand"))
    }

    fn u16(&mut self) -> KResult<u16> {
        Ok(u16::from_le_bytes(self.array()?))
    }

    fn u32(&mut self) -> KResult<u32> {
        Ok(u32::from_le_bytes(self.array()?))
    }

    fn u64(&mut self) -> KResult<u64> {
        Ok(u64::from_le_bytes(self.array()?))
    }

    /// A length-prefixed operand, checked against the bytes left before it is taken.
    fn sized(&mut self, len: u64) -> KResult<&'a [u8]> {
        let left = (self.bytes.len() - self.pos) as u64;
        if len > left {
            return Err(PthErrorKind::Truncated(format!(
                "a {len}-byte pickle operand at byte {} ({left} bytes left)",
                self.at
            )));
        }
        self.take(len as usize)
    }

    fn string(&mut self, len: u64) -> KResult<String> {
        let b = self.sized(len)?;
        String::from_utf8(b.to_vec()).map_err(|_| self.malformed("a string is not UTF-8"))
    }

    /// A newline-terminated line (the operands of `GLOBAL`).
    fn line(&mut self) -> KResult<String> {
        let rest = &self.bytes[self.pos..];
        let n = rest
            .iter()
            .position(|&b| b == b'\n')
            .ok_or_else(|| trunc("a GLOBAL name"))?;
        let s = std::str::from_utf8(&rest[..n])
            .map_err(|_| self.malformed("a GLOBAL name is not UTF-8"))?
            .to_string();
        self.pos += n + 1;
        Ok(s)
    }

    /// A little-endian two's complement integer of `n` bytes (`LONG1`, `LONG4`).
    fn long(&mut self, n: u64) -> KResult<i128> {
        if n > 16 {
            return Err(self.malformed(format!("a {n}-byte integer is too wide")));
        }
        let b = self.sized(n)?;
        let mut buf = [0u8; 16];
        if b.last().is_some_and(|&x| x & 0x80 != 0) {
            buf = [0xff; 16];
        }
        buf[..b.len()].copy_from_slice(b);
        Ok(i128::from_le_bytes(buf))
    }

    fn push(&mut self, v: Value) {
        self.stack.push(Rc::new(v));
    }

    fn pop(&mut self) -> KResult<V> {
        // A mark above the top means the stack is empty as far as this opcode may see.
        let floor = self.marks.last().copied().unwrap_or(0);
        if self.stack.len() <= floor {
            return Err(self.malformed("stack underflow"));
        }
        self.stack
            .pop()
            .ok_or_else(|| self.malformed("stack underflow"))
    }

    fn top(&mut self) -> KResult<&mut V> {
        let floor = self.marks.last().copied().unwrap_or(0);
        if self.stack.len() <= floor {
            return Err(self.malformed("stack underflow"));
        }
        let at = self.at;
        self.stack.last_mut().ok_or(PthErrorKind::Malformed {
            offset: at,
            what: "stack underflow".into(),
        })
    }

    /// The items above the last mark, removing the mark.
    fn pop_mark(&mut self) -> KResult<Vec<V>> {
        let mark = self.marks.pop().ok_or_else(|| self.malformed("no MARK"))?;
        if mark > self.stack.len() {
            return Err(self.malformed("MARK above the stack"));
        }
        Ok(self.stack.split_off(mark))
    }

    /// Mutable access to the container on top of the stack, copying it if it is shared.
    fn top_mut(&mut self) -> KResult<&mut Value> {
        let budget_left = COPY_BUDGET.saturating_sub(self.copied);
        let at = self.at;
        let top = self.top()?;
        if Rc::strong_count(top) > 1 {
            let len = match &**top {
                Value::List(v) | Value::Tuple(v) => v.len(),
                Value::Dict(v) => v.len(),
                _ => 0,
            };
            if len > budget_left {
                return Err(PthErrorKind::Malformed {
                    offset: at,
                    what: "too many copies of shared containers".into(),
                });
            }
            self.copied += len;
        }
        Ok(Rc::make_mut(self.top()?))
    }

    fn set_items(&mut self, items: Vec<V>) -> KResult<()> {
        if !items.len().is_multiple_of(2) {
            return Err(self.malformed("SETITEMS with an odd number of items"));
        }
        let at = self.at;
        match self.top_mut()? {
            Value::Dict(d) => {
                // Repeated keys are resolved where the state_dict is read (see
                // `state_dict_entries`), so that filling a dict stays linear.
                let mut it = items.into_iter();
                while let (Some(k), Some(v)) = (it.next(), it.next()) {
                    d.push((k, v));
                }
                Ok(())
            }
            other => Err(PthErrorKind::Malformed {
                offset: at,
                what: format!("SETITEM on {}", other.kind()),
            }),
        }
    }

    fn append(&mut self, items: Vec<V>) -> KResult<()> {
        let at = self.at;
        match self.top_mut()? {
            Value::List(l) => {
                l.extend(items);
                Ok(())
            }
            other => Err(PthErrorKind::Malformed {
                offset: at,
                what: format!("APPEND on {}", other.kind()),
            }),
        }
    }

    fn memo_get(&self, i: u32) -> KResult<V> {
        self.memo
            .get(&i)
            .cloned()
            .ok_or_else(|| self.malformed(format!("memo {i} is unset")))
    }

    fn memo_put(&mut self, i: u32) -> KResult<()> {
        let v = self.top()?.clone();
        self.memo.insert(i, v);
        Ok(())
    }

    fn run(&mut self) -> KResult<V> {
        loop {
            self.at = self.pos;
            let op = match self.bytes.get(self.pos) {
                Some(&op) => op,
                None => return Err(trunc("a pickle (no STOP)")),
            };
            self.pos += 1;
            match op {
                // PROTO
                0x80 => {
                    let p = self.u8()?;
                    if p > 5 {
                        return Err(self.malformed(format!("pickle protocol {p}")));
                    }
                }
                // FRAME: the frame length only helps buffered readers.
                0x95 => {
                    self.u64()?;
                }
                b'.' => {
                    let v = self.pop()?;
                    return Ok(v);
                }
                b'(' => self.marks.push(self.stack.len()),
                b'0' => {
                    self.pop()?;
                }
                b'1' => {
                    self.pop_mark()?;
                }
                b'2' => {
                    let v = self.top()?.clone();
                    self.stack.push(v);
                }
                b'N' => self.push(Value::None),
                0x88 => self.push(Value::Bool(true)),
                0x89 => self.push(Value::Bool(false)),
                b'J' => {
                    let v = i32::from_le_bytes(self.array()?);
                    self.push(Value::Int(i128::from(v)));
                }
                b'K' => {
                    let v = self.u8()?;
                    self.push(Value::Int(i128::from(v)));
                }
                b'M' => {
                    let v = self.u16()?;
                    self.push(Value::Int(i128::from(v)));
                }
                0x8a => {
                    let n = self.u8()?;
                    let v = self.long(u64::from(n))?;
                    self.push(Value::Int(v));
                }
                0x8b => {
                    let n = self.u32()?;
                    let v = self.long(u64::from(n))?;
                    self.push(Value::Int(v));
                }
                b'G' => {
                    self.array::<8>()?;
                    self.push(Value::Float);
                }
                b'X' => {
                    let n = self.u32()?;
                    let s = self.string(u64::from(n))?;
                    self.push(Value::Str(s));
                }
                0x8c => {
                    let n = self.u8()?;
                    let s = self.string(u64::from(n))?;
                    self.push(Value::Str(s));
                }
                0x8d => {
                    let n = self.u64()?;
                    let s = self.string(n)?;
                    self.push(Value::Str(s));
                }
                // BINSTRING, SHORT_BINSTRING: Python 2 strings, read as text like torch does.
                b'T' => {
                    let n = i32::from_le_bytes(self.array()?);
                    let n = u64::try_from(n).map_err(|_| self.malformed("negative length"))?;
                    let s = self.string(n)?;
                    self.push(Value::Str(s));
                }
                b'U' => {
                    let n = self.u8()?;
                    let s = self.string(u64::from(n))?;
                    self.push(Value::Str(s));
                }
                // BINBYTES, SHORT_BINBYTES
                b'B' => {
                    let n = self.u32()?;
                    self.sized(u64::from(n))?;
                    self.push(Value::Bytes);
                }
                b'C' => {
                    let n = self.u8()?;
                    self.sized(u64::from(n))?;
                    self.push(Value::Bytes);
                }
                b'}' => self.push(Value::Dict(Vec::new())),
                b']' => self.push(Value::List(Vec::new())),
                b')' => self.push(Value::Tuple(Vec::new())),
                b'd' => {
                    let items = self.pop_mark()?;
                    self.push(Value::Dict(Vec::new()));
                    self.set_items(items)?;
                }
                b'l' => {
                    let items = self.pop_mark()?;
                    self.push(Value::List(items));
                }
                b't' => {
                    let items = self.pop_mark()?;
                    self.push(Value::Tuple(items));
                }
                0x85..=0x87 => {
                    let n = usize::from(op - 0x84);
                    let mut items = Vec::with_capacity(n);
                    for _ in 0..n {
                        items.push(self.pop()?);
                    }
                    items.reverse();
                    self.push(Value::Tuple(items));
                }
                b's' => {
                    let v = self.pop()?;
                    let k = self.pop()?;
                    self.set_items(vec![k, v])?;
                }
                b'u' => {
                    let items = self.pop_mark()?;
                    self.set_items(items)?;
                }
                b'a' => {
                    let v = self.pop()?;
                    self.append(vec![v])?;
                }
                b'e' => {
                    let items = self.pop_mark()?;
                    self.append(items)?;
                }
                b'q' => {
                    let i = self.u8()?;
                    self.memo_put(u32::from(i))?;
                }
                b'r' => {
                    let i = self.u32()?;
                    self.memo_put(i)?;
                }
                0x94 => {
                    let i = u32::try_from(self.memo.len())
                        .map_err(|_| self.malformed("memo overflow"))?;
                    self.memo_put(i)?;
                }
                b'h' => {
                    let i = self.u8()?;
                    let v = self.memo_get(u32::from(i))?;
                    self.stack.push(v);
                }
                b'j' => {
                    let i = self.u32()?;
                    let v = self.memo_get(i)?;
                    self.stack.push(v);
                }
                b'c' => {
                    let module = self.line()?;
                    let name = self.line()?;
                    self.push(Value::Global(module, name));
                }
                0x93 => {
                    let name = self.pop()?;
                    let module = self.pop()?;
                    match (&*module, &*name) {
                        (Value::Str(m), Value::Str(n)) => {
                            let g = Value::Global(m.clone(), n.clone());
                            self.push(g);
                        }
                        _ => return Err(self.malformed("STACK_GLOBAL of non-strings")),
                    }
                }
                b'R' => {
                    let args = self.pop()?;
                    let func = self.pop()?;
                    let v = self.reduce(func, args)?;
                    self.stack.push(v);
                }
                0x81 => {
                    let args = self.pop()?;
                    let cls = self.pop()?;
                    self.push(Value::Object(cls, args));
                }
                // BUILD: object state (an OrderedDict's `_metadata`) is dropped.
                b'b' => {
                    self.pop()?;
                    self.top()?;
                }
                b'Q' => {
                    let pid = self.pop()?;
                    let s = self.persistent(&pid)?;
                    match self.dtypes.get(&s.key) {
                        Some(&d) if d != s.dtype => {
                            return Err(self.malformed(format!(
                                "storage {:?} is given two element types",
                                s.key
                            )))
                        }
                        Some(_) => {}
                        None => {
                            self.dtypes.insert(s.key.clone(), s.dtype);
                        }
                    }
                    self.push(Value::Storage(s));
                }
                _ => {
                    return Err(PthErrorKind::UnknownOpcode {
                        opcode: op,
                        offset: self.at,
                    })
                }
            }
        }
    }

    /// A `REDUCE`: the torch rebuild functions and `OrderedDict()` are understood, anything
    /// else becomes an opaque object.
    fn reduce(&self, func: V, args: V) -> KResult<V> {
        let Value::Global(module, name) = &*func else {
            return Ok(Rc::new(Value::Object(func, args)));
        };
        let Value::Tuple(a) = &*args else {
            return Err(self.malformed("REDUCE arguments are not a tuple"));
        };
        match (module.as_str(), name.as_str()) {
            ("collections", "OrderedDict") if a.is_empty() => Ok(Rc::new(Value::Dict(Vec::new()))),
            ("torch._utils", "_rebuild_tensor_v2" | "_rebuild_tensor") => {
                if a.len() < 4 {
                    return Err(self.malformed(format!("{name} with {} arguments", a.len())));
                }
                let Value::Storage(storage) = &*a[0] else {
                    return Err(self.malformed(format!("{name} of {}", a[0].kind())));
                };
                let offset = self.usize_of(&a[1], "a storage offset")?;
                let shape = self.usizes_of(&a[2], "a size")?;
                let stride = self.usizes_of(&a[3], "a stride")?;
                Ok(Rc::new(Value::Tensor(TensorRef {
                    storage: storage.clone(),
                    offset,
                    shape,
                    stride,
                })))
            }
            ("torch._utils", "_rebuild_parameter" | "_rebuild_parameter_with_state") => {
                match a.first() {
                    Some(t) if matches!(**t, Value::Tensor(_)) => Ok(t.clone()),
                    _ => Err(self.malformed(format!("{name} of a non-tensor"))),
                }
            }
            _ => Ok(Rc::new(Value::Object(func, args))),
        }
    }

    /// A persistent id `('storage', torch.XStorage, key, location, numel[, view])`.
    fn persistent(&self, pid: &Value) -> KResult<StorageRef> {
        let Value::Tuple(t) = pid else {
            return Err(self.malformed(format!("persistent id is {}", pid.kind())));
        };
        if t.len() < 5 || !matches!(&*t[0], Value::Str(s) if s == "storage") {
            return Err(self.malformed("persistent id is not a ('storage', ...) tuple"));
        }
        let Value::Str(key) = &*t[2] else {
            return Err(self.malformed("storage key is not a string"));
        };
        let class = match &*t[1] {
            Value::Global(m, n) if m == "torch" => n.clone(),
            Value::Global(m, n) => format!("{m}.{n}"),
            other => return Err(self.malformed(format!("storage type is {}", other.kind()))),
        };
        let dtype = Dtype::from_class(&class).ok_or_else(|| PthErrorKind::UnsupportedStorage {
            key: key.clone(),
            class: class.clone(),
        })?;
        let numel = self.usize_of(&t[4], "a storage size")?;
        // Old PyTorch wrote views of storages as a sixth element; only plain storages are read.
        if let Some(view) = t.get(5) {
            if !matches!(**view, Value::None) {
                return Err(self.malformed(format!("storage {key:?} is a view")));
            }
        }
        Ok(StorageRef {
            dtype,
            key: key.clone(),
            numel,
        })
    }

    fn usize_of(&self, v: &Value, what: &str) -> KResult<usize> {
        match v {
            Value::Int(i) => usize::try_from(*i)
                .map_err(|_| PthErrorKind::BadSize(format!("{what} of {i} at byte {}", self.at))),
            other => Err(self.malformed(format!("{what} is {}", other.kind()))),
        }
    }

    fn usizes_of(&self, v: &Value, what: &str) -> KResult<Vec<usize>> {
        match v {
            Value::Tuple(items) | Value::List(items) => {
                items.iter().map(|i| self.usize_of(i, what)).collect()
            }
            other => Err(self.malformed(format!("{what} is {}", other.kind()))),
        }
    }
}
