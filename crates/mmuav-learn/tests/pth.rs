//! The `.pth` reader: the shipped legacy LSTM model against its safetensors twin, hostile
//! input (truncations, random bytes, broken pickles), and hand-built legacy and zip files.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use std::io::Write;
use std::path::{Path, PathBuf};

use mmuav_learn::pth::{read_state_dict, PthError, PthErrorKind, StateTensor};

const SEED_DIR: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../shared/data/seed-reference"
);

fn seed_file(name: &str) -> PathBuf {
    let p = Path::new(SEED_DIR).join(name);
    // The shared data is present on every CI machine: its absence is a failure, not a skip.
    assert!(
        p.is_file(),
        "{} is missing: the shared seed-reference data must be present",
        p.display()
    );
    p
}

fn write_temp(bytes: &[u8]) -> tempfile::NamedTempFile {
    let mut f = tempfile::NamedTempFile::new().unwrap();
    f.write_all(bytes).unwrap();
    f.flush().unwrap();
    f
}

fn read_bytes(bytes: &[u8]) -> Result<Vec<(String, StateTensor)>, PthError> {
    let f = write_temp(bytes);
    let r = read_state_dict(f.path());
    if let Err(e) = &r {
        // Every error names the file.
        assert_eq!(e.path, f.path());
        assert!(e.to_string().contains(&f.path().display().to_string()));
    }
    r
}

#[test]
fn legacy_lstm_matches_safetensors() {
    let pth = read_state_dict(&seed_file("lstm_model.pth")).unwrap();
    let st = candle_core::safetensors::load(
        seed_file("lstm_model.safetensors"),
        &candle_core::Device::Cpu,
    )
    .unwrap();
    let names: Vec<&str> = pth.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "lstm.weight_ih_l0",
            "lstm.weight_hh_l0",
            "lstm.bias_ih_l0",
            "lstm.bias_hh_l0",
            "fc.weight",
            "fc.bias"
        ]
    );
    assert_eq!(pth.len(), st.len(), "same tensor set");
    for (name, t) in &pth {
        let want = st
            .get(name)
            .unwrap_or_else(|| panic!("{name} not in safetensors"));
        assert_eq!(want.dtype(), candle_core::DType::F32);
        assert_eq!(&t.shape, want.dims(), "{name}");
        let want: Vec<f32> = want.flatten_all().unwrap().to_vec1().unwrap();
        assert_eq!(t.data.len(), want.len(), "{name}");
        for (i, (a, b)) in t.data.iter().zip(&want).enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "{name}[{i}]");
        }
    }
    let shape = |n: &str| &pth.iter().find(|(k, _)| k == n).unwrap().1.shape;
    assert_eq!(shape("lstm.weight_ih_l0"), &[256, 9]);
    assert_eq!(shape("lstm.weight_hh_l0"), &[256, 64]);
    assert_eq!(shape("fc.weight"), &[2, 64]);
    assert_eq!(shape("fc.bias"), &[2]);
}

#[test]
fn truncated_legacy_files_are_named_errors() {
    let bytes = std::fs::read(seed_file("lstm_model.pth")).unwrap();
    let mut cuts: Vec<usize> = vec![
        0, 1, 2, 5, 14, 15, 20, 40, 136, 137, 300, 857, 858, 991, 992,
    ];
    cuts.extend([996, 1000, 2000, 10_000, bytes.len() / 2, bytes.len() - 1]);
    for cut in cuts {
        let err = read_bytes(&bytes[..cut]).expect_err(&format!("cut at {cut}"));
        assert!(
            matches!(err.kind, PthErrorKind::Truncated(_)),
            "cut at {cut}: {err}"
        );
    }
    // Every single cut is an error, never a panic.
    for cut in (0..bytes.len()).step_by(97) {
        assert!(read_bytes(&bytes[..cut]).is_err(), "cut at {cut}");
    }
}

#[test]
fn random_and_corrupt_bytes_are_named_errors() {
    // A fixed xorshift stream: the bytes are random but the test is repeatable.
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for len in [0usize, 1, 3, 16, 1000, 78_360] {
        let bytes: Vec<u8> = (0..len).map(|_| next() as u8).collect();
        assert!(read_bytes(&bytes).is_err(), "{len} random bytes");
    }
    let err = read_bytes(b"hello, this is not a model").unwrap_err();
    assert!(matches!(err.kind, PthErrorKind::BadMagic), "{err}");
    // A wrong magic number in an otherwise valid first pickle.
    let mut bytes = std::fs::read(seed_file("lstm_model.pth")).unwrap();
    bytes[4] ^= 0xff;
    let err = read_bytes(&bytes).unwrap_err();
    assert!(matches!(err.kind, PthErrorKind::BadMagic), "{err}");
    // A wrong version.
    let mut bytes = std::fs::read(seed_file("lstm_model.pth")).unwrap();
    bytes[18] = 0x04;
    let err = read_bytes(&bytes).unwrap_err();
    assert!(
        matches!(err.kind, PthErrorKind::UnsupportedVersion(_)),
        "{err}"
    );
    // An unknown opcode inside the main pickle (byte 137 is its PROTO; 139 its GLOBAL).
    let mut bytes = std::fs::read(seed_file("lstm_model.pth")).unwrap();
    bytes[139] = 0xff;
    let err = read_bytes(&bytes).unwrap_err();
    assert!(
        matches!(
            err.kind,
            PthErrorKind::UnknownOpcode {
                opcode: 0xff,
                offset: 139
            }
        ),
        "{err}"
    );
    // Every single-byte corruption of the pickles is an error or a (different) success.
    let clean = std::fs::read(seed_file("lstm_model.pth")).unwrap();
    for i in 0..992 {
        for v in [0x00, 0x28, 0x4b, 0x71, 0xff] {
            let mut b = clean.clone();
            b[i] = v;
            let _ = read_bytes(&b);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Hand-built pickles

/// A protocol-2 pickle writer for the opcodes `torch.save` uses.
#[derive(Default)]
struct Pickle(Vec<u8>);

impl Pickle {
    fn op(&mut self, b: &[u8]) -> &mut Self {
        self.0.extend_from_slice(b);
        self
    }
    fn proto(&mut self) -> &mut Self {
        self.op(&[0x80, 2])
    }
    fn str(&mut self, s: &str) -> &mut Self {
        self.op(b"X")
            .op(&(s.len() as u32).to_le_bytes())
            .op(s.as_bytes())
    }
    fn int(&mut self, i: u32) -> &mut Self {
        self.op(b"J").op(&i.to_le_bytes())
    }
    fn global(&mut self, module: &str, name: &str) -> &mut Self {
        self.op(format!("c{module}\n{name}\n").as_bytes())
    }
    fn ints(&mut self, v: &[u32]) -> &mut Self {
        self.op(b"(");
        for &i in v {
            self.int(i);
        }
        self.op(b"t")
    }
    /// `name: _rebuild_tensor_v2(storage(key), offset, shape, stride, False, OrderedDict())`
    #[allow(clippy::too_many_arguments)] // the fields of one tensor, spelled out at each call
    fn tensor(
        &mut self,
        class: &str,
        key: &str,
        numel: u32,
        offset: u32,
        shape: &[u32],
        stride: &[u32],
        legacy: bool,
    ) -> &mut Self {
        self.global("torch._utils", "_rebuild_tensor_v2").op(b"((");
        self.str("storage")
            .global("torch", class)
            .str(key)
            .str("cpu");
        self.int(numel);
        if legacy {
            self.op(b"N");
        }
        self.op(b"tQ").int(offset).ints(shape).ints(stride);
        self.op(&[0x89])
            .global("collections", "OrderedDict")
            .op(b")R")
            .op(b"tR")
    }
    fn stop(&mut self) -> Vec<u8> {
        self.op(b".");
        std::mem::take(&mut self.0)
    }
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// A legacy file whose main pickle is `main` and whose storages are `(key, element count, bytes)`.
fn legacy_file(main: &[u8], storages: &[(&str, u64, &[u8])]) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(&[0x80, 2, 0x8a, 10]);
    out.extend_from_slice(&0x1950_a86a_20f9_469c_fc6cu128.to_le_bytes()[..10]);
    out.push(b'.');
    out.extend_from_slice(&[0x80, 2, b'M', 0xe9, 0x03, b'.']);
    let mut p = Pickle::default();
    p.proto()
        .op(b"}(")
        .str("little_endian")
        .op(&[0x88])
        .op(b"u");
    out.extend(p.stop());
    out.extend_from_slice(main);
    p.proto().op(b"](");
    for (k, _, _) in storages {
        p.str(k);
    }
    p.op(b"e");
    out.extend(p.stop());
    for (_, n, data) in storages {
        out.extend_from_slice(&n.to_le_bytes());
        out.extend_from_slice(data);
    }
    out
}

#[test]
fn legacy_strides_offsets_and_dtypes() {
    // Storage "a": 0..12 as f32. "t" is its 3x4 view transposed (shape [4,3], stride [1,4]);
    // "s" is the 2-element slice at offset 5; "d" is an f64 storage.
    let a: Vec<f32> = (0..12).map(|i| i as f32).collect();
    let d: Vec<u8> = [1.5f64, -2.25]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let mut p = Pickle::default();
    p.proto().global("collections", "OrderedDict").op(b")R(");
    p.str("t")
        .tensor("FloatStorage", "a", 12, 0, &[4, 3], &[1, 4], true);
    p.str("s")
        .tensor("FloatStorage", "a", 12, 5, &[2], &[1], true);
    p.str("d")
        .tensor("DoubleStorage", "k", 2, 0, &[2], &[1], true);
    p.str("e")
        .tensor("FloatStorage", "a", 12, 0, &[0, 3], &[3, 1], true);
    let main = p.op(b"u").stop();
    let file = legacy_file(&main, &[("a", 12, &f32_bytes(&a)), ("k", 2, &d)]);
    let sd = read_bytes(&file).unwrap();
    let names: Vec<&str> = sd.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["t", "s", "d", "e"]);
    assert_eq!(sd[0].1.shape, [4, 3]);
    assert_eq!(
        sd[0].1.data,
        [0., 4., 8., 1., 5., 9., 2., 6., 10., 3., 7., 11.]
    );
    assert_eq!(sd[1].1.data, [5., 6.]);
    assert_eq!(sd[2].1.data, [1.5, -2.25]);
    assert_eq!(sd[3].1.shape, [0, 3]);
    assert!(sd[3].1.data.is_empty());

    // A view past the storage's end.
    let mut p = Pickle::default();
    p.proto().op(b"}(");
    p.str("x")
        .tensor("FloatStorage", "a", 12, 11, &[2], &[1], true);
    let main = p.op(b"u").stop();
    let err = read_bytes(&legacy_file(&main, &[("a", 12, &f32_bytes(&a))])).unwrap_err();
    assert!(matches!(err.kind, PthErrorKind::BadSize(_)), "{err}");

    // A storage the key list does not hold.
    let mut p = Pickle::default();
    p.proto().op(b"}(");
    p.str("x")
        .tensor("FloatStorage", "zz", 12, 0, &[2], &[1], true);
    let main = p.op(b"u").stop();
    let err = read_bytes(&legacy_file(&main, &[])).unwrap_err();
    assert!(
        matches!(err.kind, PthErrorKind::MissingStorage(ref k) if k == "zz"),
        "{err}"
    );
    // A listed storage no persistent id names: its element type, so its length, is unknown.
    let err = read_bytes(&legacy_file(&main, &[("a", 12, &f32_bytes(&a))])).unwrap_err();
    assert!(matches!(err.kind, PthErrorKind::NotAStateDict(_)), "{err}");

    // A huge claimed element count.
    let err = read_bytes(&legacy_file(&main, &[("zz", u64::MAX / 2, &f32_bytes(&a))])).unwrap_err();
    assert!(
        matches!(
            err.kind,
            PthErrorKind::BadSize(_) | PthErrorKind::Truncated(_)
        ),
        "{err}"
    );

    // An integer storage.
    let mut p = Pickle::default();
    p.proto().op(b"}(");
    p.str("n").tensor("LongStorage", "a", 1, 0, &[], &[], true);
    let main = p.op(b"u").stop();
    let err = read_bytes(&legacy_file(&main, &[("a", 1, &[0; 8])])).unwrap_err();
    assert!(
        matches!(err.kind, PthErrorKind::UnsupportedStorage { ref class, .. } if class == "LongStorage"),
        "{err}"
    );

    // A non-tensor value.
    let mut p = Pickle::default();
    p.proto().op(b"}(").str("lr").int(3).op(b"u");
    let main = p.stop();
    let err = read_bytes(&legacy_file(&main, &[])).unwrap_err();
    assert!(
        matches!(err.kind, PthErrorKind::NotATensor(ref k) if k == "lr"),
        "{err}"
    );

    // A main pickle that is not a dict.
    let mut p = Pickle::default();
    let main = p.proto().op(b"]").stop();
    let err = read_bytes(&legacy_file(&main, &[])).unwrap_err();
    assert!(matches!(err.kind, PthErrorKind::NotAStateDict(_)), "{err}");

    // A string length that runs past the end is a truncation, not an allocation.
    let mut p = Pickle::default();
    let main = p.proto().op(b"X").op(&u32::MAX.to_le_bytes()).stop();
    let err = read_bytes(&legacy_file(&main, &[])).unwrap_err();
    assert!(matches!(err.kind, PthErrorKind::Truncated(_)), "{err}");

    // Stack underflow.
    let mut p = Pickle::default();
    let main = p.proto().op(b"s").stop();
    let err = read_bytes(&legacy_file(&main, &[])).unwrap_err();
    assert!(matches!(err.kind, PthErrorKind::Malformed { .. }), "{err}");
}

// ---------------------------------------------------------------------------------------------
// Zip format

fn zip_file(entries: &[(&str, &[u8])]) -> Vec<u8> {
    let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (name, data) in entries {
        w.start_file(*name, opts).unwrap();
        w.write_all(data).unwrap();
    }
    w.finish().unwrap().into_inner()
}

#[test]
fn zip_format() {
    let w: Vec<f32> = (0..6).map(|i| i as f32 * 0.5 - 1.0).collect();
    let b = [0.25f32, -0.75];
    let mut p = Pickle::default();
    p.proto().global("collections", "OrderedDict").op(b")R(");
    p.str("fc.weight")
        .tensor("FloatStorage", "0", 6, 0, &[2, 3], &[3, 1], false);
    p.str("fc.bias")
        .tensor("FloatStorage", "1", 2, 0, &[2], &[1], false);
    let pkl = p.op(b"u").stop();
    let (wb, bb) = (f32_bytes(&w), f32_bytes(&b));
    let file = zip_file(&[
        ("model/data.pkl", &pkl),
        ("model/byteorder", b"little"),
        ("model/data/0", &wb),
        ("model/data/1", &bb),
        ("model/version", b"3\n"),
    ]);
    let sd = read_bytes(&file).unwrap();
    assert_eq!(sd.len(), 2);
    assert_eq!(sd[0].0, "fc.weight");
    assert_eq!(
        sd[0].1,
        StateTensor {
            shape: vec![2, 3],
            data: w.clone()
        }
    );
    assert_eq!(sd[1].0, "fc.bias");
    assert_eq!(sd[1].1.data, b);

    // A storage entry missing.
    let missing = zip_file(&[("model/data.pkl", &pkl), ("model/data/0", &wb)]);
    let err = read_bytes(&missing).unwrap_err();
    assert!(
        matches!(err.kind, PthErrorKind::MissingStorage(ref k) if k == "1"),
        "{err}"
    );

    // A storage entry shorter than its id claims.
    let short = zip_file(&[
        ("model/data.pkl", &pkl),
        ("model/data/0", &wb[..8]),
        ("model/data/1", &bb),
    ]);
    let err = read_bytes(&short).unwrap_err();
    assert!(matches!(err.kind, PthErrorKind::BadSize(_)), "{err}");

    // No data.pkl.
    let err = read_bytes(&zip_file(&[("x/data/0", &wb)])).unwrap_err();
    assert!(matches!(err.kind, PthErrorKind::NotAStateDict(_)), "{err}");

    // Truncated archives.
    for cut in [4, 30, file.len() / 2, file.len() - 1] {
        assert!(read_bytes(&file[..cut]).is_err(), "zip cut at {cut}");
    }
}

#[test]
fn half_precision_storages_and_repeated_keys() {
    // f16: 1, -2, the smallest subnormal (2^-24), +inf; bf16: 1.5, -0.
    let h: Vec<u8> = [0x3c00u16, 0xc000, 0x0001, 0x7c00]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let bf: Vec<u8> = [0x3fc0u16, 0x8000]
        .iter()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let one = f32_bytes(&[7.0]);
    let mut p = Pickle::default();
    p.proto().op(b"}(");
    p.str("h")
        .tensor("HalfStorage", "h", 4, 0, &[4], &[1], true);
    p.str("b")
        .tensor("BFloat16Storage", "b", 2, 0, &[2], &[1], true);
    // A repeated key keeps its first place and takes the last value.
    p.str("h").tensor("FloatStorage", "f", 1, 0, &[], &[], true);
    let main = p.op(b"u").stop();
    let file = legacy_file(&main, &[("h", 4, &h), ("b", 2, &bf), ("f", 1, &one)]);
    let sd = read_bytes(&file).unwrap();
    assert_eq!(sd.len(), 2);
    assert_eq!(
        sd[0],
        (
            "h".to_string(),
            StateTensor {
                shape: vec![],
                data: vec![7.0]
            }
        )
    );
    assert_eq!(sd[1].1.data[0], 1.5);
    assert_eq!(sd[1].1.data[1].to_bits(), (-0.0f32).to_bits());

    // The f16 values on their own.
    let mut p = Pickle::default();
    p.proto().op(b"}(");
    p.str("h")
        .tensor("HalfStorage", "h", 4, 0, &[4], &[1], true);
    let main = p.op(b"u").stop();
    let sd = read_bytes(&legacy_file(&main, &[("h", 4, &h)])).unwrap();
    assert_eq!(sd[0].1.data, [1.0, -2.0, 2f32.powi(-24), f32::INFINITY]);
}

#[test]
fn deeply_nested_pickles_do_not_overflow_the_stack() {
    let depth = 300_000;
    let mut main = vec![0x80, 2];
    main.extend(std::iter::repeat_n(b'(', depth));
    main.push(b')');
    main.extend(std::iter::repeat_n(b't', depth));
    main.push(b'.');
    let err = read_bytes(&legacy_file(&main, &[])).unwrap_err();
    assert!(matches!(err.kind, PthErrorKind::NotAStateDict(_)), "{err}");
    // The same through the memo: each list holds the previous one.
    let mut main = vec![0x80, 2, b']', b'q', 0];
    for _ in 0..depth {
        main.extend_from_slice(&[b'0', b']', b'h', 0, b'a', b'q', 0]);
    }
    main.push(b'.');
    let err = read_bytes(&legacy_file(&main, &[])).unwrap_err();
    assert!(matches!(err.kind, PthErrorKind::NotAStateDict(_)), "{err}");
}
