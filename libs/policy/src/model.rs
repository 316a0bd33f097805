//! The FTF transformer in candle.
//!
//! Tokens: one per point track (its history of `H` frames x xyz, frame-major), then a gripper
//! token and a force token whose histories are tiled 3x so that they have the same width. A shared
//! MLP projects every token to the model width, learned positions are added, a non-causal
//! pre-norm encoder mixes them, and deterministic MLP heads read the action chunk for every robot
//! point, the gripper and the force off their own tokens. Object tokens are inputs only.
//!
//! Inputs and outputs are in raw units: the min-max normalisation of the dataset is part of the
//! model (the ONNX export carries it too). One chunk layout everywhere: step, then point, then xyz.

use std::collections::BTreeMap;
use std::path::Path;

use candle_core::{D, DType, Device, Tensor, Var};

use crate::config::{Normalization, PolicyConfig, Range};
use crate::rng::Rng;
use crate::{PolicyError, Result};

/// LayerNorm epsilon (PyTorch's default; the ONNX export uses the same).
pub const LN_EPS: f64 = 1e-5;

/// One batch of observations in raw units.
#[derive(Debug, Clone)]
pub struct ObsBatch {
    /// `[B, H, robot_points, 3]`, metres in `base`.
    pub robot_points: Tensor,
    /// `[B, H, object_points, 3]`; `None` when the model has no object points.
    pub object_points: Option<Tensor>,
    /// `[B, H]`.
    pub gripper: Tensor,
    /// `[B, H]`.
    pub force: Tensor,
}

/// One batch of predicted action chunks.
#[derive(Debug, Clone)]
pub struct ChunkBatch {
    /// `[B, C, robot_points, 3]`.
    pub robot_points: Tensor,
    /// `[B, C]`.
    pub gripper: Tensor,
    /// `[B, C]`.
    pub force: Tensor,
}

/// Normalisation constants as tensors: `(min, span)` per channel group.
#[derive(Debug, Clone)]
struct NormTensors {
    robot: (Tensor, Tensor),
    object: Option<(Tensor, Tensor)>,
    gripper: (f64, f64),
    force: (f64, f64),
}

fn range_tensors(r: &Range, points: usize, dev: &Device) -> Result<(Tensor, Tensor)> {
    let min: Vec<f32> = r.min.iter().map(|&v| v as f32).collect();
    let span: Vec<f32> = r.span().iter().map(|&v| v as f32).collect();
    Ok((
        Tensor::from_vec(min, (points, 3), dev)?,
        Tensor::from_vec(span, (points, 3), dev)?,
    ))
}

fn scalar_range(r: &Range) -> (f64, f64) {
    (r.min[0], r.span()[0])
}

/// The policy network with its parameters.
pub struct PolicyModel {
    cfg: PolicyConfig,
    norm: Normalization,
    norm_t: NormTensors,
    params: BTreeMap<String, Var>,
    device: Device,
}

impl std::fmt::Debug for PolicyModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PolicyModel")
            .field("cfg", &self.cfg)
            .field("parameters", &self.parameter_count())
            .finish()
    }
}

/// Parameter names and shapes of a config, in a fixed order.
pub fn parameter_shapes(cfg: &PolicyConfig) -> Vec<(String, Vec<usize>)> {
    let (d, h3) = (cfg.width, 3 * cfg.history);
    let mut out: Vec<(String, Vec<usize>)> = Vec::new();
    let mut linear = |name: &str, i: usize, o: usize| {
        out.push((format!("{name}.w"), vec![i, o]));
        out.push((format!("{name}.b"), vec![o]));
    };
    linear("proj.0", h3, cfg.projector_hidden);
    linear("proj.1", cfg.projector_hidden, d);
    for l in 0..cfg.layers {
        for part in ["q", "k", "v", "o"] {
            linear(&format!("layer.{l}.attn.{part}"), d, d);
        }
        linear(&format!("layer.{l}.mlp.0"), d, cfg.mlp_ratio * d);
        linear(&format!("layer.{l}.mlp.1"), cfg.mlp_ratio * d, d);
    }
    linear("head.points.0", d, cfg.head_hidden);
    linear("head.points.1", cfg.head_hidden, 3 * cfg.chunk);
    linear("head.gripper.0", d, cfg.head_hidden);
    linear("head.gripper.1", cfg.head_hidden, cfg.chunk);
    linear("head.force.0", d, cfg.head_hidden);
    linear("head.force.1", cfg.head_hidden, cfg.chunk);
    for l in 0..cfg.layers {
        for ln in ["ln1", "ln2"] {
            out.push((format!("layer.{l}.{ln}.w"), vec![d]));
            out.push((format!("layer.{l}.{ln}.b"), vec![d]));
        }
    }
    out.push(("ln_f.w".into(), vec![d]));
    out.push(("ln_f.b".into(), vec![d]));
    out.push(("pos".into(), vec![cfg.tokens(), d]));
    out
}

impl PolicyModel {
    /// A freshly initialised model (PyTorch-style uniform fan-in init, unit LayerNorms, positions
    /// N(0, 0.02)), deterministic in `seed`.
    pub fn new(cfg: PolicyConfig, norm: Normalization, seed: u64) -> Result<Self> {
        cfg.validate()?;
        norm.validate(&cfg)?;
        let device = Device::Cpu;
        let mut rng = Rng::new(seed);
        let mut params = BTreeMap::new();
        let shapes = parameter_shapes(&cfg);
        for (name, shape) in shapes.iter().cloned() {
            let n: usize = shape.iter().product();
            let values: Vec<f32> = if name == "pos" {
                (0..n).map(|_| (0.02 * rng.normal()) as f32).collect()
            } else if name.contains(".ln") || name.starts_with("ln_f") {
                vec![if name.ends_with(".w") { 1.0 } else { 0.0 }; n]
            } else {
                let fan_in = if name.ends_with(".w") {
                    shape[0]
                } else {
                    // a bias: the fan-in of its weight
                    shapes
                        .iter()
                        .find(|(w, _)| *w == name.replace(".b", ".w"))
                        .map(|(_, s)| s[0])
                        .unwrap_or(1)
                };
                let bound = 1.0 / (fan_in as f64).sqrt();
                (0..n)
                    .map(|_| ((rng.uniform() * 2.0 - 1.0) * bound) as f32)
                    .collect()
            };
            let t = Tensor::from_vec(values, shape.as_slice(), &device)?;
            params.insert(name, Var::from_tensor(&t)?);
        }
        Self::from_params(cfg, norm, params, device)
    }

    fn from_params(
        cfg: PolicyConfig,
        norm: Normalization,
        params: BTreeMap<String, Var>,
        device: Device,
    ) -> Result<Self> {
        let norm_t = NormTensors {
            robot: range_tensors(&norm.robot_points, cfg.robot_points, &device)?,
            object: if cfg.object_points > 0 {
                Some(range_tensors(
                    &norm.object_points,
                    cfg.object_points,
                    &device,
                )?)
            } else {
                None
            },
            gripper: scalar_range(&norm.gripper),
            force: scalar_range(&norm.force),
        };
        Ok(PolicyModel {
            cfg,
            norm,
            norm_t,
            params,
            device,
        })
    }

    /// Loads weights saved by [`PolicyModel::save_weights`]; every parameter must be present
    /// with the shape the config implies.
    pub fn load(cfg: PolicyConfig, norm: Normalization, weights: &Path) -> Result<Self> {
        cfg.validate()?;
        norm.validate(&cfg)?;
        let device = Device::Cpu;
        let mut tensors = candle_core::safetensors::load(weights, &device).map_err(|e| {
            PolicyError::file(weights, format!("cannot read the policy weights: {e}"))
        })?;
        let mut params = BTreeMap::new();
        for (name, shape) in parameter_shapes(&cfg) {
            let t = tensors.remove(&name).ok_or_else(|| {
                PolicyError::file(
                    weights,
                    format!("parameter {name} is missing: the weights do not match policy.yaml"),
                )
            })?;
            if t.dims() != shape.as_slice() {
                return Err(PolicyError::file(
                    weights,
                    format!(
                        "parameter {name} has shape {:?}, the config needs {shape:?}",
                        t.dims()
                    ),
                ));
            }
            params.insert(name, Var::from_tensor(&t.to_dtype(DType::F32)?)?);
        }
        Self::from_params(cfg, norm, params, device)
    }

    pub fn save_weights(&self, path: &Path) -> Result<()> {
        let map: std::collections::HashMap<String, Tensor> = self
            .params
            .iter()
            .map(|(k, v)| (k.clone(), v.as_tensor().clone()))
            .collect();
        candle_core::safetensors::save(&map, path)
            .map_err(|e| PolicyError::file(path, format!("cannot write the weights: {e}")))
    }

    pub fn config(&self) -> &PolicyConfig {
        &self.cfg
    }

    pub fn normalization(&self) -> &Normalization {
        &self.norm
    }

    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Parameters by name, in a fixed order.
    /// A model whose output heads are constant (their last layers' weights zero, their biases
    /// the values, normalised to [0, 1]): it always predicts the low end of the robot points'
    /// range, gripper `gripper_01` and force `force_01`. For tests and smoke runs of a
    /// deployment graph, where what comes out must be known.
    pub fn with_constant_heads(
        cfg: PolicyConfig,
        norm: Normalization,
        gripper_01: f64,
        force_01: f64,
    ) -> Result<Self> {
        let model = Self::new(cfg, norm, 1)?;
        for (name, value) in [
            ("head.points.1", 0.0),
            ("head.gripper.1", gripper_01),
            ("head.force.1", force_01),
        ] {
            let w = &model.params[&format!("{name}.w")];
            w.set(&w.as_tensor().zeros_like()?)?;
            let b = &model.params[&format!("{name}.b")];
            b.set(&(b.as_tensor().ones_like()? * value)?)?;
        }
        Ok(model)
    }

    pub fn params(&self) -> &BTreeMap<String, Var> {
        &self.params
    }

    pub fn parameter_count(&self) -> usize {
        self.params.values().map(|v| v.elem_count()).sum()
    }

    fn p(&self, name: &str) -> Result<&Tensor> {
        self.params
            .get(name)
            .map(|v| v.as_tensor())
            .ok_or_else(|| PolicyError::Config(format!("parameter {name} is missing")))
    }

    fn linear(&self, x: &Tensor, name: &str) -> Result<Tensor> {
        let w = self.p(&format!("{name}.w"))?;
        let b = self.p(&format!("{name}.b"))?;
        Ok(x.broadcast_matmul(w)?.broadcast_add(b)?)
    }

    fn mlp(&self, x: &Tensor, name: &str) -> Result<Tensor> {
        let h = self.linear(x, &format!("{name}.0"))?.gelu_erf()?;
        self.linear(&h, &format!("{name}.1"))
    }

    fn layer_norm(&self, x: &Tensor, name: &str) -> Result<Tensor> {
        let mean = x.mean_keepdim(D::Minus1)?;
        let centred = x.broadcast_sub(&mean)?;
        let var = centred.sqr()?.mean_keepdim(D::Minus1)?;
        let normed = centred.broadcast_div(&(var + LN_EPS)?.sqrt()?)?;
        Ok(normed
            .broadcast_mul(self.p(&format!("{name}.w"))?)?
            .broadcast_add(self.p(&format!("{name}.b"))?)?)
    }

    fn dropout(&self, x: &Tensor, rng: Option<&mut Rng>) -> Result<Tensor> {
        let p = self.cfg.dropout;
        match rng {
            Some(rng) if p > 0.0 => {
                let keep = (1.0 / (1.0 - p)) as f32;
                let mask: Vec<f32> = (0..x.elem_count())
                    .map(|_| if rng.uniform() < p { 0.0 } else { keep })
                    .collect();
                Ok((x * Tensor::from_vec(mask, x.shape(), &self.device)?)?)
            }
            _ => Ok(x.clone()),
        }
    }

    fn attention(&self, x: &Tensor, l: usize) -> Result<Tensor> {
        let (b, t, d) = x.dims3()?;
        let nh = self.cfg.heads;
        let dh = d / nh;
        let split = |part: &str| -> Result<Tensor> {
            Ok(self
                .linear(x, &format!("layer.{l}.attn.{part}"))?
                .reshape((b, t, nh, dh))?
                .transpose(1, 2)?
                .contiguous()?)
        };
        let (q, k, v) = (split("q")?, split("k")?, split("v")?);
        let scores = (q.matmul(&k.transpose(2, 3)?.contiguous()?)? * (1.0 / (dh as f64).sqrt()))?;
        let weights = candle_nn::ops::softmax(&scores, D::Minus1)?;
        let y = weights
            .matmul(&v)?
            .transpose(1, 2)?
            .contiguous()?
            .reshape((b, t, d))?;
        self.linear(&y, &format!("layer.{l}.attn.o"))
    }

    /// Maps a raw observation batch to the model's [0, 1] space.
    pub fn normalise(&self, obs: &ObsBatch) -> Result<ObsBatch> {
        let (rmin, rspan) = &self.norm_t.robot;
        let robot = obs.robot_points.broadcast_sub(rmin)?.broadcast_div(rspan)?;
        let object = match (&obs.object_points, &self.norm_t.object) {
            (Some(o), Some((omin, ospan))) => Some(o.broadcast_sub(omin)?.broadcast_div(ospan)?),
            (None, None) => None,
            (Some(_), None) => {
                return Err(PolicyError::Input(
                    "object points given but the model has object_points: 0".into(),
                ));
            }
            (None, Some(_)) => {
                return Err(PolicyError::Input(format!(
                    "the model expects {} object points, none given",
                    self.cfg.object_points
                )));
            }
        };
        let (gmin, gspan) = self.norm_t.gripper;
        let (fmin, fspan) = self.norm_t.force;
        Ok(ObsBatch {
            robot_points: robot,
            object_points: object,
            gripper: ((&obs.gripper - gmin)? / gspan)?,
            force: ((&obs.force - fmin)? / fspan)?,
        })
    }

    /// Maps a raw chunk batch (training targets) to the model's [0, 1] space.
    pub fn normalise_chunk(&self, c: &ChunkBatch) -> Result<ChunkBatch> {
        let (rmin, rspan) = &self.norm_t.robot;
        let (gmin, gspan) = self.norm_t.gripper;
        let (fmin, fspan) = self.norm_t.force;
        Ok(ChunkBatch {
            robot_points: c.robot_points.broadcast_sub(rmin)?.broadcast_div(rspan)?,
            gripper: ((&c.gripper - gmin)? / gspan)?,
            force: ((&c.force - fmin)? / fspan)?,
        })
    }

    /// Maps a normalised chunk batch back to raw units.
    pub fn denormalise(&self, c: &ChunkBatch) -> Result<ChunkBatch> {
        let (rmin, rspan) = &self.norm_t.robot;
        let (gmin, gspan) = self.norm_t.gripper;
        let (fmin, fspan) = self.norm_t.force;
        Ok(ChunkBatch {
            robot_points: c.robot_points.broadcast_mul(rspan)?.broadcast_add(rmin)?,
            gripper: ((&c.gripper * gspan)? + gmin)?,
            force: ((&c.force * fspan)? + fmin)?,
        })
    }

    fn check_shapes(&self, obs: &ObsBatch) -> Result<usize> {
        let c = &self.cfg;
        let (b, h, n, three) = obs.robot_points.dims4().map_err(|_| {
            PolicyError::Input(format!(
                "robot_points must be [batch, {}, {}, 3], got {:?}",
                c.history,
                c.robot_points,
                obs.robot_points.dims()
            ))
        })?;
        if h != c.history || n != c.robot_points || three != 3 {
            return Err(PolicyError::Input(format!(
                "robot_points must be [batch, {}, {}, 3], got {:?}",
                c.history,
                c.robot_points,
                obs.robot_points.dims()
            )));
        }
        if let Some(o) = &obs.object_points
            && o.dims() != [b, c.history, c.object_points, 3]
        {
            return Err(PolicyError::Input(format!(
                "object_points must be [{b}, {}, {}, 3], got {:?}",
                c.history,
                c.object_points,
                o.dims()
            )));
        }
        for (name, t) in [("gripper", &obs.gripper), ("force", &obs.force)] {
            if t.dims() != [b, c.history] {
                return Err(PolicyError::Input(format!(
                    "{name} must be [{b}, {}], got {:?}",
                    c.history,
                    t.dims()
                )));
            }
        }
        Ok(b)
    }

    /// Forward pass in normalised space. `train` carries the dropout generator (None: eval).
    pub fn forward_normalised(
        &self,
        obs: &ObsBatch,
        mut train: Option<&mut Rng>,
    ) -> Result<ChunkBatch> {
        let c = &self.cfg;
        let b = self.check_shapes(obs)?;
        let h3 = 3 * c.history;
        // [B, H, N, 3] -> [B, N, H, 3] -> [B, N, 3H]
        let track_tokens = |t: &Tensor, n: usize| -> Result<Tensor> {
            Ok(t.transpose(1, 2)?.contiguous()?.reshape((b, n, h3))?)
        };
        // [B, H] -> [B, H, 3] (tiled) -> [B, 1, 3H]
        let tiled = |t: &Tensor| -> Result<Tensor> {
            Ok(t.unsqueeze(2)?
                .broadcast_as((b, c.history, 3))?
                .contiguous()?
                .reshape((b, 1, h3))?)
        };
        let mut parts = vec![track_tokens(&obs.robot_points, c.robot_points)?];
        if let Some(o) = &obs.object_points {
            parts.push(track_tokens(o, c.object_points)?);
        }
        parts.push(tiled(&obs.gripper)?);
        let force = if c.force_fed() {
            obs.force.clone()
        } else {
            obs.force.zeros_like()?
        };
        parts.push(tiled(&force)?);
        let tokens = Tensor::cat(&parts, 1)?;

        let mut x = self.mlp(&tokens, "proj")?.broadcast_add(self.p("pos")?)?;
        x = self.dropout(&x, train.as_deref_mut())?;
        for l in 0..c.layers {
            let a = self.attention(&self.layer_norm(&x, &format!("layer.{l}.ln1"))?, l)?;
            x = (x + self.dropout(&a, train.as_deref_mut())?)?;
            let m = self.mlp(
                &self.layer_norm(&x, &format!("layer.{l}.ln2"))?,
                &format!("layer.{l}.mlp"),
            )?;
            x = (x + self.dropout(&m, train.as_deref_mut())?)?;
        }
        let x = self.layer_norm(&x, "ln_f")?;

        let robot = self
            .mlp(&x.narrow(1, 0, c.robot_points)?, "head.points")? // [B, N, 3C]
            .reshape((b, c.robot_points, c.chunk, 3))?
            .transpose(1, 2)?
            .contiguous()?; // [B, C, N, 3]
        let p = c.robot_points + c.object_points;
        let gripper = self.mlp(&x.narrow(1, p, 1)?.squeeze(1)?, "head.gripper")?;
        let force = self.mlp(&x.narrow(1, p + 1, 1)?.squeeze(1)?, "head.force")?;
        Ok(ChunkBatch {
            robot_points: robot,
            gripper,
            force,
        })
    }

    /// Inference in raw units (no dropout).
    pub fn forward(&self, obs: &ObsBatch) -> Result<ChunkBatch> {
        let n = self.normalise(obs)?;
        self.denormalise(&self.forward_normalised(&n, None)?)
    }
}

/// Builds an [`ObsBatch`] from flat raw values (the layouts the ONNX model takes).
pub fn obs_batch(
    cfg: &PolicyConfig,
    batch: usize,
    robot_points: Vec<f32>,
    object_points: Option<Vec<f32>>,
    gripper: Vec<f32>,
    force: Vec<f32>,
    dev: &Device,
) -> Result<ObsBatch> {
    let h = cfg.history;
    let check = |name: &str, got: usize, want: usize| {
        if got == want {
            Ok(())
        } else {
            Err(PolicyError::Input(format!(
                "{name}: {got} values, expected {want}"
            )))
        }
    };
    check(
        "robot_points",
        robot_points.len(),
        batch * h * cfg.robot_points * 3,
    )?;
    check("gripper", gripper.len(), batch * h)?;
    check("force", force.len(), batch * h)?;
    let object = match object_points {
        Some(o) if cfg.object_points > 0 => {
            check("object_points", o.len(), batch * h * cfg.object_points * 3)?;
            Some(Tensor::from_vec(o, (batch, h, cfg.object_points, 3), dev)?)
        }
        _ if cfg.object_points > 0 => {
            return Err(PolicyError::Input(format!(
                "the model expects {} object points, none given",
                cfg.object_points
            )));
        }
        _ => None,
    };
    Ok(ObsBatch {
        robot_points: Tensor::from_vec(robot_points, (batch, h, cfg.robot_points, 3), dev)?,
        object_points: object,
        gripper: Tensor::from_vec(gripper, (batch, h), dev)?,
        force: Tensor::from_vec(force, (batch, h), dev)?,
    })
}
