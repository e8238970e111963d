//! Export of a [`Network`] as a standard ONNX graph (opset 17), so a policy runs in any ONNX
//! runtime (ONNX Runtime in a ROS 2 node, for one).
//!
//! Inputs `map` (N x C x H x W, float32, NCHW) and, when the model has low-dimensional inputs,
//! `state` (N x aux_inputs); output `q` (N x outputs), or for an actor
//! ([`Network::to_onnx_squashed`]) `command`, its mean action scaled to the robot's limits
//! (`Slice`, `Tanh`, `Mul`, `Add` after the layers). The batch dimension is symbolic (`N`).
//! Each fused op becomes the standard nodes it computes: a convolution or multi-scale block one
//! `Conv` per branch (weights `[cout, cin, k, k]` as ours), a `Concat` over channels, a `Relu`
//! when fused; `MaxPool` (no padding, floor); `Flatten` then a `Concat` with `state`; a linear
//! layer `Gemm` with `transB = 1` (our weights are `[out, in]`).
//!
//! The protobuf messages are the subset of `onnx.proto` this needs, declared with `prost`
//! (field numbers as in the ONNX repository's `onnx/onnx.proto`; the runtime's own checker is
//! the test, `scripts/onnx_check.py`).

use super::*;

/// The ONNX operator set the graph uses.
pub const OPSET: i64 = 17;
/// The IR version written (IR 8 goes with opsets up to 18).
pub const IR_VERSION: i64 = 8;
/// TensorProto.DataType FLOAT.
const FLOAT: i32 = 1;
/// TensorProto.DataType INT64.
const INT64: i32 = 7;

/// `onnx.proto` messages (only the fields written here).
pub mod proto {
    /// A model: IR version, operator sets, producer, graph.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct ModelProto {
        /// IR version.
        #[prost(int64, tag = "1")]
        pub ir_version: i64,
        /// Operator sets imported.
        #[prost(message, repeated, tag = "8")]
        pub opset_import: Vec<OperatorSetIdProto>,
        /// Producer name.
        #[prost(string, tag = "2")]
        pub producer_name: String,
        /// Producer version.
        #[prost(string, tag = "3")]
        pub producer_version: String,
        /// Documentation.
        #[prost(string, tag = "6")]
        pub doc_string: String,
        /// The graph.
        #[prost(message, optional, tag = "7")]
        pub graph: Option<GraphProto>,
    }

    /// An operator set: domain ("" is the standard one) and version.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct OperatorSetIdProto {
        /// Domain.
        #[prost(string, tag = "1")]
        pub domain: String,
        /// Version.
        #[prost(int64, tag = "2")]
        pub version: i64,
    }

    /// A graph: nodes in topological order, constant tensors, inputs and outputs.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct GraphProto {
        /// Nodes.
        #[prost(message, repeated, tag = "1")]
        pub node: Vec<NodeProto>,
        /// Name.
        #[prost(string, tag = "2")]
        pub name: String,
        /// Constant tensors (the parameters).
        #[prost(message, repeated, tag = "5")]
        pub initializer: Vec<TensorProto>,
        /// Inputs.
        #[prost(message, repeated, tag = "11")]
        pub input: Vec<ValueInfoProto>,
        /// Outputs.
        #[prost(message, repeated, tag = "12")]
        pub output: Vec<ValueInfoProto>,
    }

    /// One node: inputs, outputs, operator and attributes.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct NodeProto {
        /// Input value names.
        #[prost(string, repeated, tag = "1")]
        pub input: Vec<String>,
        /// Output value names.
        #[prost(string, repeated, tag = "2")]
        pub output: Vec<String>,
        /// Node name.
        #[prost(string, tag = "3")]
        pub name: String,
        /// Operator.
        #[prost(string, tag = "4")]
        pub op_type: String,
        /// Attributes.
        #[prost(message, repeated, tag = "5")]
        pub attribute: Vec<AttributeProto>,
    }

    /// An attribute (only integers and integer lists are written).
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct AttributeProto {
        /// Name.
        #[prost(string, tag = "1")]
        pub name: String,
        /// Which field holds the value (2: INT, 7: INTS).
        #[prost(int32, tag = "20")]
        pub r#type: i32,
        /// An integer.
        #[prost(int64, tag = "3")]
        pub i: i64,
        /// A list of integers.
        #[prost(int64, repeated, tag = "8")]
        pub ints: Vec<i64>,
    }

    /// A constant tensor: shape, type, name and little-endian values.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TensorProto {
        /// Shape.
        #[prost(int64, repeated, tag = "1")]
        pub dims: Vec<i64>,
        /// Element type (1: float).
        #[prost(int32, tag = "2")]
        pub data_type: i32,
        /// Name.
        #[prost(string, tag = "8")]
        pub name: String,
        /// Values, little-endian.
        #[prost(bytes = "vec", tag = "9")]
        pub raw_data: Vec<u8>,
    }

    /// A graph input or output: name and type.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct ValueInfoProto {
        /// Name.
        #[prost(string, tag = "1")]
        pub name: String,
        /// Type.
        #[prost(message, optional, tag = "2")]
        pub r#type: Option<TypeProto>,
    }

    /// A type (only tensors).
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TypeProto {
        /// The tensor type.
        #[prost(message, optional, tag = "1")]
        pub tensor_type: Option<TensorTypeProto>,
    }

    /// A tensor type: element type and shape.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TensorTypeProto {
        /// Element type.
        #[prost(int32, tag = "1")]
        pub elem_type: i32,
        /// Shape.
        #[prost(message, optional, tag = "2")]
        pub shape: Option<TensorShapeProto>,
    }

    /// A shape.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TensorShapeProto {
        /// Dimensions.
        #[prost(message, repeated, tag = "1")]
        pub dim: Vec<Dimension>,
    }

    /// One dimension: a size or a symbolic name.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Dimension {
        /// Size.
        #[prost(int64, optional, tag = "1")]
        pub dim_value: Option<i64>,
        /// Symbolic name.
        #[prost(string, optional, tag = "2")]
        pub dim_param: Option<String>,
    }
}

use proto::*;

fn ints(name: &str, v: &[usize]) -> AttributeProto {
    AttributeProto {
        name: name.into(),
        r#type: 7,
        i: 0,
        ints: v.iter().map(|&x| x as i64).collect(),
    }
}

fn int(name: &str, v: i64) -> AttributeProto {
    AttributeProto {
        name: name.into(),
        r#type: 2,
        i: v,
        ints: Vec::new(),
    }
}

fn node(
    op: &str,
    name: String,
    input: Vec<String>,
    output: &str,
    attr: Vec<AttributeProto>,
) -> NodeProto {
    NodeProto {
        input,
        output: vec![output.into()],
        name,
        op_type: op.into(),
        attribute: attr,
    }
}

fn tensor(p: &Param) -> TensorProto {
    TensorProto {
        dims: p.shape.iter().map(|&d| d as i64).collect(),
        data_type: FLOAT,
        name: p.name.clone(),
        raw_data: p.w.iter().flat_map(|v| v.to_le_bytes()).collect(),
    }
}

fn floats(name: &str, v: &[f32]) -> TensorProto {
    TensorProto {
        dims: vec![v.len() as i64],
        data_type: FLOAT,
        name: name.into(),
        raw_data: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}

fn int64s(name: &str, v: &[i64]) -> TensorProto {
    TensorProto {
        dims: vec![v.len() as i64],
        data_type: INT64,
        name: name.into(),
        raw_data: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}

fn value(name: &str, dims: &[usize]) -> ValueInfoProto {
    let mut dim = vec![Dimension {
        dim_value: None,
        dim_param: Some("N".into()),
    }];
    dim.extend(dims.iter().map(|&d| Dimension {
        dim_value: Some(d as i64),
        dim_param: None,
    }));
    ValueInfoProto {
        name: name.into(),
        r#type: Some(TypeProto {
            tensor_type: Some(TensorTypeProto {
                elem_type: FLOAT,
                shape: Some(TensorShapeProto { dim }),
            }),
        }),
    }
}

impl Network {
    /// The network as an ONNX model ([`OPSET`]): inputs `map` and (with `aux_inputs` > 0)
    /// `state`, output `q`; `producer` names the exporting tool and version.
    pub fn to_onnx(&self, producer: &str) -> ModelProto {
        let (nodes, init) = self.graph_nodes("q");
        self.model(
            producer,
            "Q-network exported by nav-cnn: inputs map (NCHW) and state, output q",
            "q_network",
            nodes,
            init,
            value("q", &[self.output_len()]),
        )
    }

    /// A squashed-Gaussian actor's deterministic action as an ONNX model: the network's first
    /// `scale.len()` outputs (the Gaussian's means μ) through `tanh`, times `scale`, plus
    /// `offset`, as output `command` (N x `scale.len()`; for the soft actor-critic of
    /// nav-agents v m/s and ω rad/s). Inputs as [`Network::to_onnx`].
    ///
    /// # Panics
    /// If `scale` and `offset` differ in length, or are empty or longer than the outputs.
    pub fn to_onnx_squashed(&self, producer: &str, scale: &[f32], offset: &[f32]) -> ModelProto {
        let d = scale.len();
        assert!(
            d == offset.len() && d > 0 && d <= self.output_len(),
            "to_onnx_squashed: scale and offset must have the same length, 1 to {} values",
            self.output_len()
        );
        let (mut nodes, mut init) = self.graph_nodes("head");
        init.push(int64s("action_starts", &[0]));
        init.push(int64s("action_ends", &[d as i64]));
        init.push(int64s("action_axes", &[1]));
        init.push(floats("action_scale", scale));
        init.push(floats("action_offset", offset));
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        nodes.push(node(
            "Slice",
            "action_mean".into(),
            names(&["head", "action_starts", "action_ends", "action_axes"]),
            "mu",
            vec![],
        ));
        nodes.push(node(
            "Tanh",
            "action_tanh".into(),
            names(&["mu"]),
            "y",
            vec![],
        ));
        nodes.push(node(
            "Mul",
            "action_mul".into(),
            names(&["y", "action_scale"]),
            "y_scaled",
            vec![],
        ));
        nodes.push(node(
            "Add",
            "action_add".into(),
            names(&["y_scaled", "action_offset"]),
            "command",
            vec![],
        ));
        self.model(
            producer,
            "Actor exported by nav-cnn: inputs map (NCHW) and state, output command = \
             offset + scale * tanh(mean)",
            "actor",
            nodes,
            init,
            value("command", &[d]),
        )
    }

    /// The layers' nodes and parameter tensors, the last node writing `output`.
    fn graph_nodes(&self, output: &str) -> (Vec<NodeProto>, Vec<TensorProto>) {
        let mut nodes = Vec::new();
        let mut init = Vec::new();
        let mut cur = "map".to_string();
        let last = self.ops.len().saturating_sub(1);
        for (i, op) in self.ops.iter().enumerate() {
            let out = if i == last {
                output.to_string()
            } else {
                format!("op{i}")
            };
            match op {
                Op::Conv { branches, relu, .. } => {
                    let mut outs = Vec::new();
                    for (b, br) in branches.iter().enumerate() {
                        let s = &br.shape;
                        let y = if branches.len() == 1 && !relu {
                            out.clone()
                        } else {
                            format!("op{i}_b{b}")
                        };
                        init.push(tensor(&br.weight));
                        init.push(tensor(&br.bias));
                        nodes.push(node(
                            "Conv",
                            format!("op{i}_conv{b}"),
                            vec![cur.clone(), br.weight.name.clone(), br.bias.name.clone()],
                            &y,
                            vec![
                                ints("kernel_shape", &[s.kernel, s.kernel]),
                                ints("strides", &[s.stride, s.stride]),
                                ints("pads", &[s.padding; 4]),
                            ],
                        ));
                        outs.push(y);
                    }
                    let joined = if outs.len() > 1 {
                        let y = if *relu {
                            format!("op{i}_cat")
                        } else {
                            out.clone()
                        };
                        nodes.push(node(
                            "Concat",
                            format!("op{i}_concat"),
                            outs,
                            &y,
                            vec![int("axis", 1)],
                        ));
                        y
                    } else {
                        outs.remove(0)
                    };
                    if *relu {
                        nodes.push(node(
                            "Relu",
                            format!("op{i}_relu"),
                            vec![joined],
                            &out,
                            vec![],
                        ));
                    }
                }
                Op::Relu => nodes.push(node(
                    "Relu",
                    format!("op{i}_relu"),
                    vec![cur.clone()],
                    &out,
                    vec![],
                )),
                Op::MaxPool { shape, .. } => nodes.push(node(
                    "MaxPool",
                    format!("op{i}_pool"),
                    vec![cur.clone()],
                    &out,
                    vec![
                        ints("kernel_shape", &[shape.kernel, shape.kernel]),
                        ints("strides", &[shape.stride, shape.stride]),
                    ],
                )),
                Op::Flatten { .. } => {
                    if self.cfg.aux_inputs > 0 {
                        let flat = format!("op{i}_flat");
                        nodes.push(node(
                            "Flatten",
                            format!("op{i}_flatten"),
                            vec![cur.clone()],
                            &flat,
                            vec![int("axis", 1)],
                        ));
                        nodes.push(node(
                            "Concat",
                            format!("op{i}_state"),
                            vec![flat, "state".into()],
                            &out,
                            vec![int("axis", 1)],
                        ));
                    } else {
                        nodes.push(node(
                            "Flatten",
                            format!("op{i}_flatten"),
                            vec![cur.clone()],
                            &out,
                            vec![int("axis", 1)],
                        ));
                    }
                }
                Op::Linear {
                    weight, bias, relu, ..
                } => {
                    init.push(tensor(weight));
                    init.push(tensor(bias));
                    let y = if *relu {
                        format!("op{i}_gemm")
                    } else {
                        out.clone()
                    };
                    nodes.push(node(
                        "Gemm",
                        format!("op{i}_gemm"),
                        vec![cur.clone(), weight.name.clone(), bias.name.clone()],
                        &y,
                        vec![int("transB", 1)],
                    ));
                    if *relu {
                        nodes.push(node("Relu", format!("op{i}_relu"), vec![y], &out, vec![]));
                    }
                }
            }
            cur = out;
        }
        (nodes, init)
    }

    /// The model around a graph of `nodes` with inputs `map` (and `state`).
    fn model(
        &self,
        producer: &str,
        doc: &str,
        name: &str,
        nodes: Vec<NodeProto>,
        init: Vec<TensorProto>,
        output: ValueInfoProto,
    ) -> ModelProto {
        let mut input = vec![value("map", &self.cfg.input)];
        if self.cfg.aux_inputs > 0 {
            input.push(value("state", &[self.cfg.aux_inputs]));
        }
        ModelProto {
            ir_version: IR_VERSION,
            opset_import: vec![OperatorSetIdProto {
                domain: String::new(),
                version: OPSET,
            }],
            producer_name: producer.into(),
            producer_version: env!("CARGO_PKG_VERSION").into(),
            doc_string: doc.into(),
            graph: Some(GraphProto {
                node: nodes,
                name: name.into(),
                initializer: init,
                input,
                output: vec![output],
            }),
        }
    }

    /// [`Network::to_onnx`] serialised: the bytes of a `.onnx` file.
    pub fn to_onnx_bytes(&self, producer: &str) -> Vec<u8> {
        prost::Message::encode_to_vec(&self.to_onnx(producer))
    }

    /// [`Network::to_onnx_squashed`] serialised: the bytes of a `.onnx` file.
    pub fn to_onnx_squashed_bytes(&self, producer: &str, scale: &[f32], offset: &[f32]) -> Vec<u8> {
        prost::Message::encode_to_vec(&self.to_onnx_squashed(producer, scale, offset))
    }
}
