//! Inference: the observation history and the exported model through ONNX Runtime.

use std::collections::VecDeque;
use std::path::Path;

use feelforce_ort::ort::{session::Session, value::TensorRef};

use crate::aggregate::ActionStep;
use crate::config::PolicyCard;
use crate::{PolicyError, Result};

/// Flat observation windows: `batch x H x N x 3` points, `batch x H` gripper and force.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FlatObs {
    pub batch: usize,
    pub robot_points: Vec<f32>,
    pub object_points: Vec<f32>,
    pub gripper: Vec<f32>,
    pub force: Vec<f32>,
}

/// Flat chunks: `batch x C x Nr x 3`, `batch x C`, `batch x C`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FlatChunk {
    pub robot_points: Vec<f32>,
    pub gripper: Vec<f32>,
    pub force: Vec<f32>,
}

impl FlatChunk {
    /// The steps of batch element `b`.
    pub fn steps(&self, card: &PolicyCard, b: usize) -> Vec<ActionStep> {
        let (c, n) = (card.model.chunk, card.model.robot_points);
        (0..c)
            .map(|k| {
                let base = (b * c + k) * n * 3;
                ActionStep {
                    robot_points: (0..n)
                        .map(|i| {
                            let p = &self.robot_points[base + 3 * i..base + 3 * i + 3];
                            [p[0] as f64, p[1] as f64, p[2] as f64]
                        })
                        .collect(),
                    gripper: self.gripper[b * c + k] as f64,
                    force: self.force[b * c + k] as f64,
                }
            })
            .collect()
    }
}

/// The exported policy in an ONNX Runtime session.
pub struct OrtPolicy {
    session: Session,
    card: PolicyCard,
}

impl std::fmt::Debug for OrtPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OrtPolicy")
            .field("card", &self.card)
            .finish()
    }
}

impl OrtPolicy {
    /// Opens `model` (a `policy.onnx` written by `feelforce train`).
    ///
    /// The card (what the policy was trained on) and the graph must agree: every input and
    /// output the card implies is in the model with the card's sizes (a card edited or copied
    /// from another model would otherwise fail at the first step, or read the wrong values).
    pub fn load(model: &Path, threads: usize) -> Result<Self> {
        let session = feelforce_ort::session(
            model,
            threads,
            "train and export one with `feelforce train`",
        )
        .map_err(|e| PolicyError::Runtime(e.to_string()))?;
        let card = crate::onnx::read_card(model)?;
        check_signature(model, &card, &session)?;
        Ok(OrtPolicy { session, card })
    }

    pub fn card(&self) -> &PolicyCard {
        &self.card
    }

    /// Runs one batch.
    pub fn predict(&mut self, obs: &FlatObs) -> Result<FlatChunk> {
        let m = &self.card.model;
        let (b, h) = (obs.batch, m.history);
        let check = |name: &str, got: usize, want: usize| {
            if got != want {
                Err(PolicyError::Input(format!(
                    "{name}: {got} values, expected {want}"
                )))
            } else {
                Ok(())
            }
        };
        check(
            "robot_points",
            obs.robot_points.len(),
            b * h * m.robot_points * 3,
        )?;
        check(
            "object_points",
            obs.object_points.len(),
            b * h * m.object_points * 3,
        )?;
        check("gripper", obs.gripper.len(), b * h)?;
        check("force", obs.force.len(), b * h)?;
        let all_finite = [
            &obs.robot_points,
            &obs.object_points,
            &obs.gripper,
            &obs.force,
        ]
        .iter()
        .all(|v| v.iter().all(|x| x.is_finite()));
        if !all_finite {
            return Err(PolicyError::Input(
                "observation holds NaN or infinite values".into(),
            ));
        }
        let rt = |e: feelforce_ort::ort::Error| PolicyError::Runtime(e.to_string());
        let robot =
            TensorRef::from_array_view(([b, h, m.robot_points, 3], obs.robot_points.as_slice()))
                .map_err(rt)?;
        let grip = TensorRef::from_array_view(([b, h], obs.gripper.as_slice())).map_err(rt)?;
        let force = TensorRef::from_array_view(([b, h], obs.force.as_slice())).map_err(rt)?;
        let outputs = if m.object_points > 0 {
            let object = TensorRef::from_array_view((
                [b, h, m.object_points, 3],
                obs.object_points.as_slice(),
            ))
            .map_err(rt)?;
            self.session.run(feelforce_ort::ort::inputs![
                "robot_points" => robot,
                "object_points" => object,
                "gripper" => grip,
                "force" => force,
            ])
        } else {
            self.session.run(feelforce_ort::ort::inputs![
                "robot_points" => robot,
                "gripper" => grip,
                "force" => force,
            ])
        }
        .map_err(rt)?;
        let get = |name: &str| -> Result<Vec<f32>> {
            let (_, data) = outputs[name].try_extract_tensor::<f32>().map_err(rt)?;
            Ok(data.to_vec())
        };
        Ok(FlatChunk {
            robot_points: get("robot_points_chunk")?,
            gripper: get("gripper_chunk")?,
            force: get("force_chunk")?,
        })
    }
}

/// A tensor's name and its sizes (`-1`: any size, the batch).
type Tensor = (&'static str, Vec<i64>);

/// The inputs and outputs `card` implies, in the model's order.
fn expected_signature(card: &PolicyCard) -> (Vec<Tensor>, Vec<Tensor>) {
    let m = &card.model;
    let (h, nr, no, c) = (
        m.history as i64,
        m.robot_points as i64,
        m.object_points as i64,
        m.chunk as i64,
    );
    let mut inputs = vec![("robot_points", vec![-1, h, nr, 3])];
    if no > 0 {
        inputs.push(("object_points", vec![-1, h, no, 3]));
    }
    inputs.push(("gripper", vec![-1, h]));
    inputs.push(("force", vec![-1, h]));
    let outputs = vec![
        ("robot_points_chunk", vec![-1, c, nr, 3]),
        ("gripper_chunk", vec![-1, c]),
        ("force_chunk", vec![-1, c]),
    ];
    (inputs, outputs)
}

/// Compares the model's declared inputs and outputs with its card's.
fn check_signature(path: &Path, card: &PolicyCard, session: &Session) -> Result<()> {
    let (want_in, want_out) = expected_signature(card);
    let fmt = |d: &[i64]| {
        let v: Vec<String> = d
            .iter()
            .map(|x| {
                if *x < 0 {
                    "batch".into()
                } else {
                    x.to_string()
                }
            })
            .collect();
        format!("[{}]", v.join(", "))
    };
    for (input, want, names) in [
        (
            true,
            &want_in,
            session
                .inputs()
                .iter()
                .map(|o| o.name().to_string())
                .collect::<Vec<_>>(),
        ),
        (
            false,
            &want_out,
            session
                .outputs()
                .iter()
                .map(|o| o.name().to_string())
                .collect(),
        ),
    ] {
        let what = if input { "input" } else { "output" };
        let wanted: Vec<&str> = want.iter().map(|(n, _)| *n).collect();
        if names.len() != wanted.len() || wanted.iter().any(|w| !names.iter().any(|n| n == w)) {
            return Err(PolicyError::file(
                path,
                format!(
                    "the model's {what}s are {names:?}, its policy card implies {wanted:?}: the card does not describe this model (export it again with `feelforce export-policy`)"
                ),
            ));
        }
        for (name, dims) in want {
            let k = names.iter().position(|n| n == name).unwrap_or(0);
            let got = feelforce_ort::tensor_dims(session, input, k).unwrap_or_default();
            let agrees = got.len() == dims.len()
                && got
                    .iter()
                    .zip(dims)
                    .all(|(g, w)| *w < 0 || *g < 0 || g == w);
            if !agrees {
                return Err(PolicyError::file(
                    path,
                    format!(
                        "{what} `{name}` is {} in the model, {} by its policy card (history, chunk and point counts): the card does not describe this model (export it again with `feelforce export-policy`)",
                        fmt(&got),
                        fmt(dims)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The last `H` observations; before `H` arrive, the first is repeated (as in training).
#[derive(Debug, Clone)]
pub struct ObservationHistory {
    history: usize,
    frames: VecDeque<(Vec<f32>, Vec<f32>, f32, f32)>,
}

impl ObservationHistory {
    pub fn new(history: usize) -> Self {
        ObservationHistory {
            history: history.max(1),
            frames: VecDeque::new(),
        }
    }

    pub fn clear(&mut self) {
        self.frames.clear();
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Adds one frame: robot points (xyz flat), object points (xyz flat), gripper, force.
    pub fn push(&mut self, robot: Vec<f32>, object: Vec<f32>, gripper: f32, force: f32) {
        if self.frames.len() == self.history {
            self.frames.pop_front();
        }
        self.frames.push_back((robot, object, gripper, force));
    }

    /// The window as a batch of one; `None` before the first frame.
    pub fn window(&self) -> Option<FlatObs> {
        let first = self.frames.front()?;
        let pad = self.history - self.frames.len();
        let mut obs = FlatObs {
            batch: 1,
            ..Default::default()
        };
        for f in std::iter::repeat_n(first, pad).chain(self.frames.iter()) {
            obs.robot_points.extend_from_slice(&f.0);
            obs.object_points.extend_from_slice(&f.1);
            obs.gripper.push(f.2);
            obs.force.push(f.3);
        }
        Some(obs)
    }
}
