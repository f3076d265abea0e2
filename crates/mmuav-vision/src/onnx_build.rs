//! Writing ONNX files: a small graph builder over `tract-onnx`'s protobuf types, so that the
//! built-in networks can be exported and tests can write the tiny models they run.

use tract_onnx::pb;

/// ONNX opset the builder declares.
pub const OPSET: i64 = 13;
const FLOAT: i32 = pb::tensor_proto::DataType::Float as i32;

/// An attribute value.
#[derive(Debug, Clone)]
pub enum Attr {
    Int(i64),
    Ints(Vec<i64>),
    Float(f32),
}

/// A graph being built.
#[derive(Debug, Default, Clone)]
pub struct Graph {
    nodes: Vec<pb::NodeProto>,
    initializers: Vec<pb::TensorProto>,
    inputs: Vec<pb::ValueInfoProto>,
    outputs: Vec<pb::ValueInfoProto>,
}

fn value_info(name: &str, dims: &[i64]) -> pb::ValueInfoProto {
    let dim = dims
        .iter()
        .map(|&d| pb::tensor_shape_proto::Dimension {
            denotation: String::new(),
            value: Some(pb::tensor_shape_proto::dimension::Value::DimValue(d)),
        })
        .collect();
    pb::ValueInfoProto {
        name: name.to_string(),
        r#type: Some(pb::TypeProto {
            denotation: String::new(),
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: FLOAT,
                shape: Some(pb::TensorShapeProto { dim }),
            })),
        }),
        doc_string: String::new(),
    }
}

impl Graph {
    /// A float input of fixed shape.
    pub fn input(&mut self, name: &str, dims: &[i64]) -> &mut Self {
        self.inputs.push(value_info(name, dims));
        self
    }

    /// A float output of fixed shape.
    pub fn output(&mut self, name: &str, dims: &[i64]) -> &mut Self {
        self.outputs.push(value_info(name, dims));
        self
    }

    /// A float constant (weights), row-major.
    pub fn constant(&mut self, name: &str, dims: &[i64], data: &[f32]) -> &mut Self {
        self.initializers.push(pb::TensorProto {
            dims: dims.to_vec(),
            data_type: FLOAT,
            float_data: data.to_vec(),
            name: name.to_string(),
            ..Default::default()
        });
        self
    }

    /// An int64 constant (shapes, axes).
    pub fn constant_i64(&mut self, name: &str, data: &[i64]) -> &mut Self {
        self.initializers.push(pb::TensorProto {
            dims: vec![data.len() as i64],
            data_type: pb::tensor_proto::DataType::Int64 as i32,
            int64_data: data.to_vec(),
            name: name.to_string(),
            ..Default::default()
        });
        self
    }

    /// A node of the default domain.
    pub fn node(
        &mut self,
        op: &str,
        inputs: &[&str],
        outputs: &[&str],
        attrs: &[(&str, Attr)],
    ) -> &mut Self {
        let attribute = attrs
            .iter()
            .map(|(name, a)| {
                use pb::attribute_proto::AttributeType as T;
                let mut p = pb::AttributeProto {
                    name: name.to_string(),
                    ..Default::default()
                };
                match a {
                    Attr::Int(i) => {
                        p.r#type = T::Int as i32;
                        p.i = *i;
                    }
                    Attr::Ints(v) => {
                        p.r#type = T::Ints as i32;
                        p.ints = v.clone();
                    }
                    Attr::Float(f) => {
                        p.r#type = T::Float as i32;
                        p.f = *f;
                    }
                }
                p
            })
            .collect();
        let name = format!("{op}_{}", self.nodes.len());
        self.nodes.push(pb::NodeProto {
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: outputs.iter().map(|s| s.to_string()).collect(),
            name,
            op_type: op.to_string(),
            attribute,
            ..Default::default()
        });
        self
    }

    /// The model file's bytes.
    pub fn encode(&self, producer: &str) -> Vec<u8> {
        use prost::Message;
        let model = pb::ModelProto {
            ir_version: 7,
            opset_import: vec![pb::OperatorSetIdProto {
                domain: String::new(),
                version: OPSET,
            }],
            producer_name: producer.to_string(),
            graph: Some(pb::GraphProto {
                node: self.nodes.clone(),
                name: "graph".into(),
                initializer: self.initializers.clone(),
                input: self.inputs.clone(),
                output: self.outputs.clone(),
                ..Default::default()
            }),
            ..Default::default()
        };
        model.encode_to_vec()
    }
}

/// A stand-in YOLO-style detector for tests and examples: its output is the fixed `boxes`
/// (centre x, centre y, width, height in input pixels) with their class `scores`, as
/// `[1, 4 + classes, n]` (channels first) or `[1, n, 4 + classes]`, plus zero times the input's
/// mean so that the input flows through the graph. Input `[1, 3, side, side]`.
pub fn fixed_boxes_model(
    boxes: &[[f32; 4]],
    scores: &[Vec<f32>],
    side: i64,
    channels_first: bool,
) -> Vec<u8> {
    let n = boxes.len();
    let classes = scores.first().map_or(0, Vec::len);
    let ch = 4 + classes;
    let mut data = vec![0f32; ch * n];
    for (k, (b, sc)) in boxes.iter().zip(scores).enumerate() {
        let row = b
            .iter()
            .copied()
            .chain((0..classes).map(|j| sc.get(j).copied().unwrap_or(0.0)));
        for (c, v) in row.enumerate() {
            let i = if channels_first {
                c * n + k
            } else {
                k * ch + c
            };
            data[i] = v;
        }
    }
    let dims = if channels_first {
        vec![1, ch as i64, n as i64]
    } else {
        vec![1, n as i64, ch as i64]
    };
    let mut g = Graph::default();
    g.input("image", &[1, 3, side, side])
        .constant("boxes", &dims, &data)
        .constant("zero", &[1], &[0.0])
        .constant_i64("flat", &[1, 1, 1])
        .node(
            "ReduceMean",
            &["image"],
            &["m"],
            &[("keepdims", Attr::Int(1))],
        )
        .node("Reshape", &["m", "flat"], &["m3"], &[])
        .node("Mul", &["m3", "zero"], &["z"], &[])
        .node("Add", &["boxes", "z"], &["out"], &[])
        .output("out", &dims);
    g.encode("mmuav-test")
}
