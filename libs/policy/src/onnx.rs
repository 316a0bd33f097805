//! ONNX export (opset 17) of a [`PolicyModel`], written op by op with candle-onnx's prost types.
//!
//! The graph mirrors `PolicyModel::forward` exactly, normalisation included, so the exported model
//! takes and returns raw units. Inputs: `robot_points [batch, H, Nr, 3]`, `object_points
//! [batch, H, No, 3]` (only when `No > 0`), `gripper [batch, H]`, `force [batch, H]`. Outputs:
//! `robot_points_chunk [batch, C, Nr, 3]`, `gripper_chunk [batch, C]`, `force_chunk [batch, C]`.
//! The policy card (config + normalisation, YAML) is stored in the metadata under
//! [`CARD_KEY`].

use std::path::Path;

use candle_onnx::onnx;
use prost::Message;

use crate::config::{PolicyCard, Range};
use crate::model::{LN_EPS, PolicyModel};
use crate::{PolicyError, Result};

/// Metadata key of the policy card (YAML) in the exported model.
pub const CARD_KEY: &str = "feelforce.policy_card";
/// The opset the export targets (LayerNormalization is standard from 17).
pub const OPSET: i64 = 17;

const FLOAT: i32 = onnx::tensor_proto::DataType::Float as i32;
const INT64: i32 = onnx::tensor_proto::DataType::Int64 as i32;

struct Graph {
    nodes: Vec<onnx::NodeProto>,
    inits: Vec<onnx::TensorProto>,
    counter: usize,
}

fn attr_int(name: &str, v: i64) -> onnx::AttributeProto {
    onnx::AttributeProto {
        name: name.into(),
        r#type: onnx::attribute_proto::AttributeType::Int as i32,
        i: v,
        ..Default::default()
    }
}

fn attr_float(name: &str, v: f32) -> onnx::AttributeProto {
    onnx::AttributeProto {
        name: name.into(),
        r#type: onnx::attribute_proto::AttributeType::Float as i32,
        f: v,
        ..Default::default()
    }
}

fn attr_ints(name: &str, v: &[i64]) -> onnx::AttributeProto {
    onnx::AttributeProto {
        name: name.into(),
        r#type: onnx::attribute_proto::AttributeType::Ints as i32,
        ints: v.to_vec(),
        ..Default::default()
    }
}

impl Graph {
    fn f32(&mut self, name: &str, dims: &[usize], data: Vec<f32>) -> String {
        self.inits.push(onnx::TensorProto {
            name: name.into(),
            dims: dims.iter().map(|&d| d as i64).collect(),
            data_type: FLOAT,
            float_data: data,
            ..Default::default()
        });
        name.into()
    }

    fn i64s(&mut self, data: &[i64]) -> String {
        self.counter += 1;
        let name = format!("const_i64_{}", self.counter);
        self.inits.push(onnx::TensorProto {
            name: name.clone(),
            dims: vec![data.len() as i64],
            data_type: INT64,
            int64_data: data.to_vec(),
            ..Default::default()
        });
        name
    }

    fn scalar_i64(&mut self, v: i64) -> String {
        self.counter += 1;
        let name = format!("const_i64_{}", self.counter);
        self.inits.push(onnx::TensorProto {
            name: name.clone(),
            dims: vec![],
            data_type: INT64,
            int64_data: vec![v],
            ..Default::default()
        });
        name
    }

    fn scalar(&mut self, v: f32) -> String {
        self.counter += 1;
        let name = format!("const_f32_{}", self.counter);
        self.f32(&name, &[], vec![v])
    }

    fn op(&mut self, op: &str, inputs: &[&str], attrs: Vec<onnx::AttributeProto>) -> String {
        self.counter += 1;
        let out = format!("{}_{}", op.to_lowercase(), self.counter);
        self.nodes.push(onnx::NodeProto {
            name: out.clone(),
            op_type: op.into(),
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![out.clone()],
            attribute: attrs,
            ..Default::default()
        });
        out
    }

    /// An op whose output gets a fixed (graph output) name.
    fn rename_last(&mut self, name: &str) {
        if let Some(n) = self.nodes.last_mut() {
            n.output = vec![name.into()];
        }
    }

    fn reshape(&mut self, x: &str, shape: &[i64]) -> String {
        let s = self.i64s(shape);
        self.op("Reshape", &[x, &s], vec![])
    }

    fn transpose(&mut self, x: &str, perm: &[i64]) -> String {
        self.op("Transpose", &[x], vec![attr_ints("perm", perm)])
    }
}

fn tensor_value(m: &PolicyModel, name: &str) -> Result<(Vec<usize>, Vec<f32>)> {
    let v = m
        .params()
        .get(name)
        .ok_or_else(|| PolicyError::Config(format!("parameter {name} is missing")))?;
    let t = v.as_tensor();
    Ok((t.dims().to_vec(), t.flatten_all()?.to_vec1::<f32>()?))
}

fn value_info(name: &str, dims: &[Option<usize>]) -> onnx::ValueInfoProto {
    use onnx::tensor_shape_proto::{Dimension, dimension::Value};
    onnx::ValueInfoProto {
        name: name.into(),
        r#type: Some(onnx::TypeProto {
            value: Some(onnx::type_proto::Value::TensorType(
                onnx::type_proto::Tensor {
                    elem_type: FLOAT,
                    shape: Some(onnx::TensorShapeProto {
                        dim: dims
                            .iter()
                            .map(|d| Dimension {
                                value: Some(match d {
                                    Some(n) => Value::DimValue(*n as i64),
                                    None => Value::DimParam("batch".into()),
                                }),
                                ..Default::default()
                            })
                            .collect(),
                    }),
                },
            )),
            ..Default::default()
        }),
        ..Default::default()
    }
}

struct Exporter<'m> {
    m: &'m PolicyModel,
    g: Graph,
}

impl Exporter<'_> {
    fn param(&mut self, name: &str) -> Result<String> {
        let (dims, data) = tensor_value(self.m, name)?;
        Ok(self.g.f32(name, &dims, data))
    }

    fn linear(&mut self, x: &str, name: &str) -> Result<String> {
        let w = self.param(&format!("{name}.w"))?;
        let b = self.param(&format!("{name}.b"))?;
        let y = self.g.op("MatMul", &[x, &w], vec![]);
        Ok(self.g.op("Add", &[&y, &b], vec![]))
    }

    /// GELU (erf form): 0.5 x (1 + erf(x / sqrt 2)).
    fn gelu(&mut self, x: &str) -> String {
        let inv_sqrt2 = self.g.scalar(std::f32::consts::FRAC_1_SQRT_2);
        let half = self.g.scalar(0.5);
        let one = self.g.scalar(1.0);
        let s = self.g.op("Mul", &[x, &inv_sqrt2], vec![]);
        let e = self.g.op("Erf", &[&s], vec![]);
        let p = self.g.op("Add", &[&e, &one], vec![]);
        let h = self.g.op("Mul", &[x, &half], vec![]);
        self.g.op("Mul", &[&h, &p], vec![])
    }

    fn mlp(&mut self, x: &str, name: &str) -> Result<String> {
        let h = self.linear(x, &format!("{name}.0"))?;
        let h = self.gelu(&h);
        self.linear(&h, &format!("{name}.1"))
    }

    fn layer_norm(&mut self, x: &str, name: &str) -> Result<String> {
        let w = self.param(&format!("{name}.w"))?;
        let b = self.param(&format!("{name}.b"))?;
        Ok(self.g.op(
            "LayerNormalization",
            &[x, &w, &b],
            vec![attr_int("axis", -1), attr_float("epsilon", LN_EPS as f32)],
        ))
    }

    /// `(x - min) / span` with `[points, 3]` constants.
    fn normalise_points(&mut self, x: &str, r: &Range, points: usize, name: &str) -> String {
        let min = self.g.f32(
            &format!("{name}.min"),
            &[points, 3],
            r.min.iter().map(|&v| v as f32).collect(),
        );
        let span = self.g.f32(
            &format!("{name}.span"),
            &[points, 3],
            r.span().iter().map(|&v| v as f32).collect(),
        );
        let d = self.g.op("Sub", &[x, &min], vec![]);
        self.g.op("Div", &[&d, &span], vec![])
    }

    fn normalise_scalar(&mut self, x: &str, r: &Range, name: &str) -> String {
        let min = self
            .g
            .f32(&format!("{name}.min"), &[1], vec![r.min[0] as f32]);
        let span = self
            .g
            .f32(&format!("{name}.span"), &[1], vec![r.span()[0] as f32]);
        let d = self.g.op("Sub", &[x, &min], vec![]);
        self.g.op("Div", &[&d, &span], vec![])
    }

    fn denormalise(&mut self, x: &str, min: &str, span: &str, out: &str) -> String {
        let s = self.g.op("Mul", &[x, span], vec![]);
        self.g.op("Add", &[&s, min], vec![]);
        self.g.rename_last(out);
        out.into()
    }

    fn build(mut self, step: u64) -> Result<onnx::ModelProto> {
        let cfg = self.m.config().clone();
        let norm = self.m.normalization().clone();
        let (h, c, nr, no) = (cfg.history, cfg.chunk, cfg.robot_points, cfg.object_points);
        let (d, t) = (cfg.width, cfg.tokens());
        let h3 = (3 * h) as i64;

        let mut inputs = vec![value_info(
            "robot_points",
            &[None, Some(h), Some(nr), Some(3)],
        )];
        let r = self.normalise_points("robot_points", &norm.robot_points, nr, "norm.robot_points");
        let r = self.g.transpose(&r, &[0, 2, 1, 3]);
        let mut tokens = vec![self.g.reshape(&r, &[0, nr as i64, h3])];
        if no > 0 {
            inputs.push(value_info(
                "object_points",
                &[None, Some(h), Some(no), Some(3)],
            ));
            let o = self.normalise_points(
                "object_points",
                &norm.object_points,
                no,
                "norm.object_points",
            );
            let o = self.g.transpose(&o, &[0, 2, 1, 3]);
            tokens.push(self.g.reshape(&o, &[0, no as i64, h3]));
        }
        inputs.push(value_info("gripper", &[None, Some(h)]));
        inputs.push(value_info("force", &[None, Some(h)]));
        let axes2 = self.g.i64s(&[2]);
        let tile = self.g.i64s(&[1, 1, 3]);
        for (name, range) in [("gripper", &norm.gripper), ("force", &norm.force)] {
            let mut x = self.normalise_scalar(name, range, &format!("norm.{name}"));
            if name == "force" && !cfg.force_fed() {
                let zero = self.g.scalar(0.0);
                x = self.g.op("Mul", &[&x, &zero], vec![]);
            }
            let u = self.g.op("Unsqueeze", &[&x, &axes2], vec![]);
            let e = self.g.op("Expand", &[&u, &tile], vec![]);
            tokens.push(self.g.reshape(&e, &[0, 1, h3]));
        }
        let refs: Vec<&str> = tokens.iter().map(|s| s.as_str()).collect();
        let tok = self.g.op("Concat", &refs, vec![attr_int("axis", 1)]);

        let x = self.mlp(&tok, "proj")?;
        let pos = self.param("pos")?;
        let mut x = self.g.op("Add", &[&x, &pos], vec![]);
        let (nh, dh) = (cfg.heads as i64, (d / cfg.heads) as i64);
        let scale = self.g.scalar((1.0 / (dh as f64).sqrt()) as f32);
        for l in 0..cfg.layers {
            let hn = self.layer_norm(&x, &format!("layer.{l}.ln1"))?;
            let mut split = |part: &str, perm: &[i64]| -> Result<String> {
                let y = self.linear(&hn, &format!("layer.{l}.attn.{part}"))?;
                let y = self.g.reshape(&y, &[0, t as i64, nh, dh]);
                Ok(self.g.transpose(&y, perm))
            };
            let q = split("q", &[0, 2, 1, 3])?;
            let k = split("k", &[0, 2, 3, 1])?;
            let v = split("v", &[0, 2, 1, 3])?;
            let s = self.g.op("MatMul", &[&q, &k], vec![]);
            let s = self.g.op("Mul", &[&s, &scale], vec![]);
            let w = self.g.op("Softmax", &[&s], vec![attr_int("axis", -1)]);
            let y = self.g.op("MatMul", &[&w, &v], vec![]);
            let y = self.g.transpose(&y, &[0, 2, 1, 3]);
            let y = self.g.reshape(&y, &[0, t as i64, d as i64]);
            let a = self.linear(&y, &format!("layer.{l}.attn.o"))?;
            x = self.g.op("Add", &[&x, &a], vec![]);
            let hn = self.layer_norm(&x, &format!("layer.{l}.ln2"))?;
            let m = self.mlp(&hn, &format!("layer.{l}.mlp"))?;
            x = self.g.op("Add", &[&x, &m], vec![]);
        }
        let x = self.layer_norm(&x, "ln_f")?;

        let (s0, e0, ax) = (
            self.g.i64s(&[0]),
            self.g.i64s(&[nr as i64]),
            self.g.i64s(&[1]),
        );
        let robot = self.g.op("Slice", &[&x, &s0, &e0, &ax], vec![]);
        let robot = self.mlp(&robot, "head.points")?;
        let robot = self.g.reshape(&robot, &[0, nr as i64, c as i64, 3]);
        let robot = self.g.transpose(&robot, &[0, 2, 1, 3]);
        let (rmin, rspan) = ("norm.robot_points.min", "norm.robot_points.span");
        self.denormalise(&robot, rmin, rspan, "robot_points_chunk");
        let p = (nr + no) as i64;
        for (i, name) in ["gripper", "force"].into_iter().enumerate() {
            let idx = self.g.scalar_i64(p + i as i64);
            let tokn = self.g.op("Gather", &[&x, &idx], vec![attr_int("axis", 1)]);
            let y = self.mlp(&tokn, &format!("head.{name}"))?;
            let (min, span) = (format!("norm.{name}.min"), format!("norm.{name}.span"));
            self.denormalise(&y, &min, &span, &format!("{name}_chunk"));
        }

        let outputs = vec![
            value_info("robot_points_chunk", &[None, Some(c), Some(nr), Some(3)]),
            value_info("gripper_chunk", &[None, Some(c)]),
            value_info("force_chunk", &[None, Some(c)]),
        ];
        let card = PolicyCard {
            model: cfg,
            normalization: norm,
            step,
        };
        let card_yaml = serde_yaml::to_string(&card)
            .map_err(|e| PolicyError::Config(format!("cannot serialise the policy card: {e}")))?;
        Ok(onnx::ModelProto {
            ir_version: 8,
            producer_name: "feelforce".into(),
            producer_version: env!("CARGO_PKG_VERSION").into(),
            opset_import: vec![onnx::OperatorSetIdProto {
                domain: String::new(),
                version: OPSET,
            }],
            metadata_props: vec![onnx::StringStringEntryProto {
                key: CARD_KEY.into(),
                value: card_yaml,
            }],
            graph: Some(onnx::GraphProto {
                name: "ftf_policy".into(),
                node: self.g.nodes,
                initializer: self.g.inits,
                input: inputs,
                output: outputs,
                ..Default::default()
            }),
            ..Default::default()
        })
    }
}

/// The exported model as an ONNX `ModelProto`.
pub fn to_onnx(model: &PolicyModel, step: u64) -> Result<onnx::ModelProto> {
    Exporter {
        m: model,
        g: Graph {
            nodes: Vec::new(),
            inits: Vec::new(),
            counter: 0,
        },
    }
    .build(step)
}

/// Writes the model to `path` (`.onnx`).
pub fn export(model: &PolicyModel, step: u64, path: &Path) -> Result<()> {
    let bytes = to_onnx(model, step)?.encode_to_vec();
    std::fs::write(path, bytes).map_err(|e| PolicyError::file(path, format!("cannot write: {e}")))
}

/// Reads the policy card back from an exported model.
/// The largest policy model read (feelforce's exports are a few MB).
pub const MAX_MODEL_BYTES: u64 = 256 << 20;
/// The largest policy card read (its normalisation is a few KB).
pub const MAX_CARD_BYTES: usize = 4 << 20;

pub fn read_card(path: &Path) -> Result<PolicyCard> {
    // a policy export is a few MB; a larger (or endless) file is not one
    let bytes = feelforce_schemas::untrusted::read_capped(path, MAX_MODEL_BYTES).map_err(|e| {
        PolicyError::file(path, format!("cannot read the policy model: {e} (export one with `feelforce train` or `feelforce export-policy`)"))
    })?;
    let proto = onnx::ModelProto::decode(bytes.as_slice())
        .map_err(|e| PolicyError::file(path, format!("not an ONNX model: {e}")))?;
    let card = proto
        .metadata_props
        .iter()
        .find(|p| p.key == CARD_KEY)
        .ok_or_else(|| {
            PolicyError::file(
                path,
                format!("no {CARD_KEY} metadata: not a feelforce policy export"),
            )
        })?;
    if card.value.len() > MAX_CARD_BYTES {
        return Err(PolicyError::file(
            path,
            format!(
                "the policy card is {} bytes (at most {MAX_CARD_BYTES}): not a feelforce policy export",
                card.value.len()
            ),
        ));
    }
    feelforce_schemas::untrusted::check_yaml_nesting(&card.value, 16)
        .map_err(|e| PolicyError::file(path, format!("bad policy card: {e}")))?;
    let card: PolicyCard = serde_yaml::from_str(&card.value)
        .map_err(|e| PolicyError::file(path, format!("bad policy card: {e}")))?;
    card.model.validate()?;
    card.normalization.validate(&card.model)?;
    Ok(card)
}
