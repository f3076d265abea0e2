//! ONNX export of the trained image networks, so that another runtime (e.g. `tract-onnx` in a
//! test of another crate) can run them and be compared with candle's output.
//!
//! The protobuf is written by hand ([`Msg`], a few dozen lines): the graphs need only a handful
//! of message types (model, graph, node, attribute, tensor, value info), and a protobuf or ONNX
//! crate would pull code generation or a large dependency into mmuav-learn for that.
//! Field numbers are those of `onnx.proto` (proto2; repeated scalars are written unpacked, as
//! proto2 writers do); IR version 7, opset 13.
//!
//! Both graphs take `input`, `[N, 3, H, W]` float RGB in [0, 1] (channels first, as ONNX's
//! `Conv` wants; the networks' channels-last weights `[k, k, C_in, C_out]` are permuted to
//! `[C_out, C_in, k, k]`), standardise it (`Sub`, `Div` by the model's channel norm) and run the
//! same layers as candle:
//!
//! * the crop classifier ([`crop_classifier_onnx`]): `input` is a crop already resized to
//!   [`CROP_SIZE`]² (the resize is not part of the graph); outputs `logits` `[N, 4]` and
//!   `probs` (their softmax), in [`mmuav_core::UavType`] index order;
//! * the spotter ([`spotter_onnx`]): `H`, `W` multiples of
//!   [`SPOTTER_STRIDE`](crate::vision::SPOTTER_STRIDE) (pad first, as
//!   [`crate::vision::Spotter::heat_map`] does); outputs `prob` `[N, 1, H/8, W/8]` (the
//!   sigmoid of the heat logits) and `offset` `[N, 2, H/8, W/8]` (in-cell x, y offsets).

use std::path::Path;

use crate::error::Result;
use crate::nn::{Conv2d, Linear};
use crate::store::write_atomic;
use crate::vision::{ChannelNorm, CropClassifier, Spotter, CROP_SIZE};

/// ONNX IR version written.
pub const ONNX_IR_VERSION: i64 = 7;
/// Default-domain opset imported.
pub const ONNX_OPSET: i64 = 13;

/// `TensorProto.DataType.FLOAT`.
const FLOAT: i64 = 1;
/// `AttributeProto.AttributeType` values used.
const ATTR_INT: i64 = 2;
const ATTR_INTS: i64 = 7;

/// A protobuf message being written: fields appended in order.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Msg(pub Vec<u8>);

impl Msg {
    fn varint(&mut self, mut v: u64) {
        while v >= 0x80 {
            self.0.push((v as u8 & 0x7f) | 0x80);
            v >>= 7;
        }
        self.0.push(v as u8);
    }

    fn key(&mut self, field: u32, wire: u8) {
        self.varint(u64::from(field) << 3 | u64::from(wire));
    }

    /// A varint field (`int64`, `int32`, enum; negatives as 64-bit two's complement).
    pub fn int(&mut self, field: u32, v: i64) -> &mut Self {
        self.key(field, 0);
        self.varint(v as u64);
        self
    }

    /// A length-delimited field.
    pub fn bytes(&mut self, field: u32, b: &[u8]) -> &mut Self {
        self.key(field, 2);
        self.varint(b.len() as u64);
        self.0.extend_from_slice(b);
        self
    }

    pub fn string(&mut self, field: u32, s: &str) -> &mut Self {
        self.bytes(field, s.as_bytes())
    }

    /// An embedded message.
    pub fn msg(&mut self, field: u32, m: &Msg) -> &mut Self {
        self.bytes(field, &m.0)
    }
}

/// An `AttributeProto` holding a list of ints.
fn attr_ints(name: &str, v: &[i64]) -> Msg {
    let mut m = Msg::default();
    m.string(1, name).int(20, ATTR_INTS);
    for &x in v {
        m.int(8, x);
    }
    m
}

/// An `AttributeProto` holding one int.
fn attr_int(name: &str, v: i64) -> Msg {
    let mut m = Msg::default();
    m.string(1, name).int(20, ATTR_INT).int(3, v);
    m
}

/// A float `ValueInfoProto`; `dims` as `Ok(value)` or `Err(symbol)`, none for no shape.
fn value_info(name: &str, dims: &[std::result::Result<i64, &str>]) -> Msg {
    let mut tensor = Msg::default();
    tensor.int(1, FLOAT);
    if !dims.is_empty() {
        let mut shape = Msg::default();
        for d in dims {
            let mut dim = Msg::default();
            match d {
                Ok(v) => dim.int(1, *v),
                Err(s) => dim.string(2, s),
            };
            shape.msg(1, &dim);
        }
        tensor.msg(2, &shape);
    }
    let mut ty = Msg::default();
    ty.msg(1, &tensor);
    let mut m = Msg::default();
    m.string(1, name).msg(2, &ty);
    m
}

/// A graph under construction: nodes in topological order and their initializers.
struct Graph {
    nodes: Vec<Msg>,
    inits: Vec<Msg>,
    count: usize,
}

impl Graph {
    fn new() -> Self {
        Self {
            nodes: Vec::new(),
            inits: Vec::new(),
            count: 0,
        }
    }

    /// A float initializer `name` of shape `dims` (raw little-endian data).
    fn init(&mut self, name: &str, dims: &[usize], data: &[f32]) -> String {
        let mut t = Msg::default();
        for &d in dims {
            t.int(1, d as i64);
        }
        t.int(2, FLOAT).string(8, name);
        let raw: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        t.bytes(9, &raw);
        self.inits.push(t);
        name.to_string()
    }

    /// A node `op` of `inputs` with `attrs`; its output is `output`, or a fresh name.
    fn node(&mut self, op: &str, inputs: &[&str], attrs: &[Msg], output: Option<&str>) -> String {
        self.count += 1;
        let out = output.map_or_else(
            || format!("{}_{}", op.to_lowercase(), self.count),
            str::to_string,
        );
        let mut n = Msg::default();
        for i in inputs {
            n.string(1, i);
        }
        n.string(2, &out)
            .string(3, &format!("{op}_{}", self.count))
            .string(4, op);
        for a in attrs {
            n.msg(5, a);
        }
        self.nodes.push(n);
        out
    }

    /// `Sub` the channel means and `Div` by the stds, on `[N, 3, H, W]`.
    fn standardise(&mut self, x: &str, norm: &ChannelNorm) -> String {
        let mean = self.init("norm.mean", &[1, 3, 1, 1], &norm.mean);
        let std = self.init("norm.std", &[1, 3, 1, 1], &norm.std);
        let centred = self.node("Sub", &[x, &mean], &[], None);
        self.node("Div", &[&centred, &std], &[], None)
    }

    /// A `Conv` node with the layer's weights (permuted to `[C_out, C_in, k, k]`).
    fn conv(
        &mut self,
        x: &str,
        name: &str,
        layer: &Conv2d,
        output: Option<&str>,
    ) -> Result<String> {
        let s = layer.spec();
        let w = layer.weight().permute((3, 2, 0, 1))?.contiguous()?;
        let w = self.init(
            &format!("{name}.w"),
            &[s.c_out, s.c_in, s.kernel, s.kernel],
            &flat(&w)?,
        );
        let b = self.init(&format!("{name}.b"), &[s.c_out], &flat(layer.bias())?);
        let (k, st, p) = (s.kernel as i64, s.stride as i64, s.pad as i64);
        let attrs = [
            attr_ints("kernel_shape", &[k, k]),
            attr_ints("strides", &[st, st]),
            attr_ints("pads", &[p, p, p, p]),
        ];
        Ok(self.node("Conv", &[x, &w, &b], &attrs, output))
    }

    fn relu(&mut self, x: &str) -> String {
        self.node("Relu", &[x], &[], None)
    }

    fn max_pool(&mut self, x: &str) -> String {
        let attrs = [
            attr_ints("kernel_shape", &[2, 2]),
            attr_ints("strides", &[2, 2]),
        ];
        self.node("MaxPool", &[x], &attrs, None)
    }

    /// `Gemm` with the layer's `[in, out]` weight and bias.
    fn linear(&mut self, x: &str, name: &str, layer: &Linear, output: &str) -> Result<String> {
        let (w, b) = layer.params();
        let w = self.init(&format!("{name}.w"), w.dims(), &flat(w)?);
        let b = self.init(&format!("{name}.b"), b.dims(), &flat(b)?);
        Ok(self.node("Gemm", &[x, &w, &b], &[], Some(output)))
    }

    /// The `ModelProto` of this graph with the given inputs and outputs.
    fn model(&self, name: &str, inputs: &[Msg], outputs: &[Msg]) -> Vec<u8> {
        let mut g = Msg::default();
        for n in &self.nodes {
            g.msg(1, n);
        }
        g.string(2, name);
        for t in &self.inits {
            g.msg(5, t);
        }
        for i in inputs {
            g.msg(11, i);
        }
        for o in outputs {
            g.msg(12, o);
        }
        let mut opset = Msg::default();
        opset.string(1, "").int(2, ONNX_OPSET);
        let mut m = Msg::default();
        m.int(1, ONNX_IR_VERSION)
            .string(2, "mmuav-learn")
            .string(3, env!("CARGO_PKG_VERSION"))
            .msg(7, &g)
            .msg(8, &opset);
        m.0
    }
}

fn flat(t: &candle_core::Tensor) -> Result<Vec<f32>> {
    Ok(t.flatten_all()?.to_vec1::<f32>()?)
}

/// The crop classifier as an ONNX model (see the module docs).
pub fn crop_classifier_onnx(model: &CropClassifier) -> Result<Vec<u8>> {
    let net = &model.net;
    let mut g = Graph::new();
    let mut x = g.standardise("input", &model.norm);
    for (i, conv) in net.convs.iter().enumerate() {
        x = g.conv(&x, &format!("conv{}", i + 1), conv, None)?;
        x = g.relu(&x);
        if i + 1 < net.convs.len() {
            x = g.max_pool(&x);
        }
    }
    let pooled = g.node("GlobalAveragePool", &[&x], &[], None);
    let flat = g.node("Flatten", &[&pooled], &[attr_int("axis", 1)], None);
    let logits = g.linear(&flat, "head", &net.head, "logits")?;
    g.node("Softmax", &[&logits], &[attr_int("axis", 1)], Some("probs"));
    let s = CROP_SIZE as i64;
    let input = value_info("input", &[Err("N"), Ok(3), Ok(s), Ok(s)]);
    let outputs = [value_info("logits", &[]), value_info("probs", &[])];
    Ok(g.model("crop_classifier", &[input], &outputs))
}

/// The spotter as an ONNX model (see the module docs).
pub fn spotter_onnx(model: &Spotter) -> Result<Vec<u8>> {
    let net = &model.net;
    let mut g = Graph::new();
    let mut x = g.standardise("input", &model.norm);
    for (i, conv) in net.convs.iter().enumerate() {
        x = g.conv(&x, &format!("conv{}", i + 1), conv, None)?;
        x = g.relu(&x);
        if i == 1 || i == 2 {
            x = g.max_pool(&x);
        }
    }
    let heat = g.conv(&x, "heat", &net.heat, None)?;
    g.node("Sigmoid", &[&heat], &[], Some("prob"));
    let offset = g.conv(&x, "offset", &net.offset, None)?;
    g.node("Sigmoid", &[&offset], &[], Some("offset"));
    let input = value_info("input", &[Err("N"), Ok(3), Err("H"), Err("W")]);
    let outputs = [value_info("prob", &[]), value_info("offset", &[])];
    Ok(g.model("spotter", &[input], &outputs))
}

/// Writes ONNX bytes to `path`, atomically.
pub fn save_onnx(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, bytes)
}

#[cfg(test)]
pub(crate) mod read {
    //! A protobuf reader for the tests: the fields of one message.

    /// A field's value.
    #[derive(Debug, Clone, PartialEq)]
    pub enum Value<'a> {
        Varint(u64),
        Bytes(&'a [u8]),
        Fixed32(u32),
        Fixed64(u64),
    }

    fn varint(b: &[u8], pos: &mut usize) -> Option<u64> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let byte = *b.get(*pos)?;
            *pos += 1;
            v |= u64::from(byte & 0x7f) << shift;
            if byte < 0x80 {
                return Some(v);
            }
        }
        None
    }

    /// The `(field, value)` pairs of a message, `None` if it is malformed.
    pub fn fields(b: &[u8]) -> Option<Vec<(u32, Value<'_>)>> {
        let mut pos = 0;
        let mut out = Vec::new();
        while pos < b.len() {
            let key = varint(b, &mut pos)?;
            let field = u32::try_from(key >> 3).ok()?;
            let v = match key & 7 {
                0 => Value::Varint(varint(b, &mut pos)?),
                2 => {
                    let n = usize::try_from(varint(b, &mut pos)?).ok()?;
                    let s = b.get(pos..pos + n)?;
                    pos += n;
                    Value::Bytes(s)
                }
                5 => {
                    let s = b.get(pos..pos + 4)?;
                    pos += 4;
                    Value::Fixed32(u32::from_le_bytes(s.try_into().ok()?))
                }
                1 => {
                    let s = b.get(pos..pos + 8)?;
                    pos += 8;
                    Value::Fixed64(u64::from_le_bytes(s.try_into().ok()?))
                }
                _ => return None,
            };
            out.push((field, v));
        }
        Some(out)
    }

    /// The length-delimited values of `field`.
    pub fn all<'a>(f: &[(u32, Value<'a>)], field: u32) -> Vec<&'a [u8]> {
        f.iter()
            .filter(|(n, _)| *n == field)
            .filter_map(|(_, v)| match v {
                Value::Bytes(b) => Some(*b),
                _ => None,
            })
            .collect()
    }

    /// The varint values of `field`.
    pub fn ints(f: &[(u32, Value<'_>)], field: u32) -> Vec<i64> {
        f.iter()
            .filter(|(n, _)| *n == field)
            .filter_map(|(_, v)| match v {
                Value::Varint(x) => Some(*x as i64),
                _ => None,
            })
            .collect()
    }

    /// The string of `field` (the first).
    pub fn string<'a>(f: &[(u32, Value<'a>)], field: u32) -> &'a str {
        all(f, field)
            .first()
            .and_then(|b| std::str::from_utf8(b).ok())
            .unwrap_or("")
    }
}

#[cfg(test)]
mod tests {
    use super::read::{all, fields, ints, string};
    use super::*;
    use crate::model::{Network, Trained};
    use crate::params::Params;
    use crate::vision::{CropConfig, SpotterConfig};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn varints_and_keys_by_hand() {
        let mut m = Msg::default();
        m.int(1, 300).string(2, "ab").int(3, -1);
        // 300 = 0b10_0101100: 0xAC 0x02; key 1/varint = 0x08; key 2/bytes = 0x12; -1 is ten
        // bytes of two's complement.
        let mut want = vec![0x08, 0xAC, 0x02, 0x12, 0x02, b'a', b'b', 0x18];
        want.extend([0xFF; 9]);
        want.push(0x01);
        assert_eq!(m.0, want);
        let f = fields(&m.0).unwrap();
        assert_eq!(ints(&f, 1), vec![300]);
        assert_eq!(string(&f, 2), "ab");
        assert_eq!(ints(&f, 3), vec![-1]);
    }

    /// What a graph says, read back: the op types in order, the initializers (name, dims,
    /// bytes), the graph's input and output names; every node input must be the graph input,
    /// an initializer or an earlier node's output.
    pub(crate) struct Parsed {
        pub ops: Vec<String>,
        pub inits: Vec<(String, Vec<i64>, Vec<f32>)>,
        pub outputs: Vec<String>,
    }

    impl Parsed {
        fn init(&self, name: &str) -> (&[i64], &[f32]) {
            let (_, d, v) = self.inits.iter().find(|(n, _, _)| n == name).unwrap();
            (d, v)
        }
    }

    pub(crate) fn parse(bytes: &[u8]) -> Parsed {
        let model = fields(bytes).unwrap();
        assert_eq!(ints(&model, 1), vec![ONNX_IR_VERSION]);
        let opset = fields(all(&model, 8)[0]).unwrap();
        assert_eq!((string(&opset, 1), ints(&opset, 2)), ("", vec![ONNX_OPSET]));
        let graph = fields(all(&model, 7)[0]).unwrap();
        let mut known: Vec<String> = vec!["input".into()];
        let mut inits = Vec::new();
        for t in all(&graph, 5) {
            let t = fields(t).unwrap();
            assert_eq!(ints(&t, 2), vec![FLOAT]);
            let (name, dims) = (string(&t, 8).to_string(), ints(&t, 1));
            let n: i64 = dims.iter().product();
            let raw = all(&t, 9)[0];
            assert_eq!(raw.len(), 4 * n as usize, "{name}");
            let data = raw
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().unwrap()));
            known.push(name.clone());
            inits.push((name, dims, data.collect()));
        }
        let mut ops = Vec::new();
        for n in all(&graph, 1) {
            let n = fields(n).unwrap();
            for i in all(&n, 1) {
                let i = std::str::from_utf8(i).unwrap();
                assert!(
                    known.iter().any(|k| k == i),
                    "input {i} is not defined before its node"
                );
            }
            known.extend(
                all(&n, 2)
                    .iter()
                    .map(|o| String::from_utf8(o.to_vec()).unwrap()),
            );
            for a in all(&n, 5) {
                let a = fields(a).unwrap();
                assert!(!string(&a, 1).is_empty() && !ints(&a, 20).is_empty());
            }
            ops.push(string(&n, 4).to_string());
        }
        let inputs: Vec<String> = all(&graph, 11)
            .iter()
            .map(|v| string(&fields(v).unwrap(), 1).to_string())
            .collect();
        assert_eq!(inputs, vec!["input"]);
        let outputs: Vec<String> = all(&graph, 12)
            .iter()
            .map(|v| string(&fields(v).unwrap(), 1).to_string())
            .collect();
        for o in &outputs {
            assert!(known.contains(o), "output {o} is produced by no node");
        }
        Parsed {
            ops,
            inits,
            outputs,
        }
    }

    fn fresh<N: Network>(config: &N::Config, norm: N::Norm) -> Trained<N> {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut p = Params::fresh(&mut rng);
        let net = N::build(config, &mut p).unwrap();
        let weights = p.into_trainable().weights();
        Trained::new(config.clone(), norm, (net, weights))
    }

    fn norm() -> ChannelNorm {
        ChannelNorm {
            mean: [0.4, 0.5, 0.6],
            std: [0.2, 0.25, 0.3],
        }
    }

    /// The HWIO weight `name` of `model`, at `[y, x, i, o]`.
    fn hwio<N: Network>(model: &Trained<N>, name: &str, [y, x, i, o]: [usize; 4]) -> f32 {
        let w = model.weights().get(name).unwrap();
        let v = w
            .get(y)
            .unwrap()
            .get(x)
            .unwrap()
            .get(i)
            .unwrap()
            .get(o)
            .unwrap();
        v.to_scalar::<f32>().unwrap()
    }

    #[test]
    fn the_crop_classifier_graph_reads_back() {
        let model: CropClassifier = fresh(&CropConfig::default(), norm());
        let p = parse(&crop_classifier_onnx(&model).unwrap());
        let want = [
            "Sub",
            "Div",
            "Conv",
            "Relu",
            "MaxPool",
            "Conv",
            "Relu",
            "MaxPool",
            "Conv",
            "Relu",
            "GlobalAveragePool",
            "Flatten",
            "Gemm",
            "Softmax",
        ];
        assert_eq!(p.ops, want);
        assert_eq!(p.outputs, ["logits", "probs"]);
        assert_eq!(
            p.init("norm.std"),
            (&[1i64, 3, 1, 1][..], &[0.2f32, 0.25, 0.3][..])
        );
        let (dims, w) = p.init("conv2.w");
        assert_eq!(dims, [32, 16, 3, 3]);
        // OIHW [o=5, i=7, y=2, x=0] is HWIO [2, 0, 7, 5].
        assert_eq!(
            w[((5 * 16 + 7) * 3 + 2) * 3],
            hwio(&model, "conv2.w", [2, 0, 7, 5])
        );
        assert_eq!(p.init("head.w").0, [64, 4]);
    }

    #[test]
    fn the_spotter_graph_reads_back() {
        let model: Spotter = fresh(&SpotterConfig::default(), norm());
        let p = parse(&spotter_onnx(&model).unwrap());
        let want = [
            "Sub", "Div", "Conv", "Relu", "Conv", "Relu", "MaxPool", "Conv", "Relu", "MaxPool",
            "Conv", "Relu", "Conv", "Sigmoid", "Conv", "Sigmoid",
        ];
        assert_eq!(p.ops, want);
        assert_eq!(p.outputs, ["prob", "offset"]);
        let (dims, w) = p.init("conv1.w");
        assert_eq!(dims, [16, 3, 4, 4]);
        // OIHW [o=3, i=2, y=1, x=3] is HWIO [1, 3, 2, 3].
        assert_eq!(
            w[((3 * 3 + 2) * 4 + 1) * 4 + 3],
            hwio(&model, "conv1.w", [1, 3, 2, 3])
        );
        assert_eq!(p.init("heat.w").0, [1, 32, 1, 1]);
        assert_eq!(p.init("offset.b").0, [2]);
    }
}
