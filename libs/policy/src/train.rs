//! Training: AdamW on the chunk MSE in normalised space, seeded, with validation on held-out
//! episodes, checkpoints (safetensors + policy.yaml + train_state.json) and exact resume.

use std::path::{Path, PathBuf};

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::config::{Normalization, PolicyCard, PolicyConfig};
use crate::data::{Episode, Sample, Windows};
use crate::model::{ChunkBatch, PolicyModel};
use crate::optim::{AdamW, AdamWConfig};
use crate::rng::Rng;
use crate::{PolicyError, Result};

/// Checkpoint file names inside a checkpoint folder.
pub const WEIGHTS: &str = "model.safetensors";
pub const CARD: &str = "policy.yaml";
pub const OPTIMIZER: &str = "optimizer.safetensors";
pub const STATE: &str = "train_state.json";
pub const ONNX: &str = "policy.onnx";

/// The training recipe; `Default` is the paper's (steps aside: the paper runs ~100k).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    pub steps: u64,
    pub batch: usize,
    pub optimizer: AdamWConfig,
    pub seed: u64,
    /// Random object-point view per sample where several are present.
    pub augment_views: bool,
    /// Validation loss every this many steps (0: only at the end).
    pub validate_every: u64,
    /// Checkpoint every this many steps (0: only at the end).
    pub checkpoint_every: u64,
    /// Most validation samples used (evenly spread over the held-out frames).
    pub validation_samples: usize,
    /// Loss weights: robot points, gripper, force (force is 0 when the action space has none).
    pub loss_weights: [f64; 3],
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            steps: 100_000,
            batch: 64,
            optimizer: AdamWConfig::default(),
            seed: 0,
            augment_views: true,
            validate_every: 1000,
            checkpoint_every: 5000,
            validation_samples: 512,
            loss_weights: [1.0, 1.0, 1.0],
        }
    }
}

/// Everything needed to continue a run exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    pub step: u64,
    pub rng: Rng,
    pub train: TrainConfig,
    pub train_episodes: Vec<usize>,
    pub val_episodes: Vec<usize>,
    /// (step, training loss) per step.
    pub train_loss: Vec<(u64, f64)>,
    /// (step, validation loss).
    pub val_loss: Vec<(u64, f64)>,
}

/// How well a model reproduces held-out trajectories (raw units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// Mean Euclidean error of the predicted robot points over the whole chunk, metres.
    pub points_mean_error_m: f64,
    /// Same, for the first predicted step only.
    pub first_step_error_m: f64,
    /// Binary gripper: fraction of steps on the right side of 0; continuous: mean abs error (m).
    pub gripper: f64,
    /// Mean absolute force error, in the dataset's force unit.
    pub force_mean_abs_error: f64,
    pub samples: usize,
}

/// A training run.
pub struct Trainer<'e> {
    model: PolicyModel,
    opt: AdamW,
    train: Windows<'e>,
    val: Windows<'e>,
    state: TrainState,
}

/// Splits episodes into train / validation: the last `val_fraction` (at least one when there are
/// two or more episodes) are held out.
pub fn split_episodes(n: usize, val_fraction: f64) -> (Vec<usize>, Vec<usize>) {
    let mut val = ((n as f64) * val_fraction.clamp(0.0, 0.9)).round() as usize;
    if n >= 2 && val_fraction > 0.0 {
        val = val.max(1);
    }
    let val = val.min(n.saturating_sub(1));
    ((0..n - val).collect(), (n - val..n).collect())
}

fn mse(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    Ok((a - b)?.sqr()?.mean_all()?)
}

impl<'e> Trainer<'e> {
    /// A new run on `episodes`.
    pub fn new(
        cfg: PolicyConfig,
        norm: Normalization,
        episodes: &'e [Episode],
        train_episodes: Vec<usize>,
        val_episodes: Vec<usize>,
        train: TrainConfig,
    ) -> Result<Self> {
        if train_episodes.is_empty() {
            return Err(PolicyError::Dataset("no training episodes".into()));
        }
        if train.batch == 0 {
            return Err(PolicyError::Config("batch must be at least 1".into()));
        }
        let mut rng = Rng::new(train.seed);
        let model = PolicyModel::new(cfg.clone(), norm, rng.next_u64())?;
        let opt = AdamW::new(model.params(), train.optimizer)?;
        let state = TrainState {
            step: 0,
            rng,
            train,
            train_episodes,
            val_episodes,
            train_loss: Vec::new(),
            val_loss: Vec::new(),
        };
        Self::assemble(model, opt, episodes, state)
    }

    fn assemble(
        model: PolicyModel,
        opt: AdamW,
        episodes: &'e [Episode],
        state: TrainState,
    ) -> Result<Self> {
        let cfg = model.config().clone();
        let train = Windows::new(&cfg, episodes, &state.train_episodes)?;
        let val = Windows::new(&cfg, episodes, &state.val_episodes)?;
        Ok(Trainer {
            model,
            opt,
            train,
            val,
            state,
        })
    }

    /// Continues the run saved in `dir` (same episodes). `steps` replaces the target step count.
    pub fn resume(dir: &Path, episodes: &'e [Episode], steps: Option<u64>) -> Result<Self> {
        let card = read_card(&dir.join(CARD))?;
        let state_path = dir.join(STATE);
        let text = std::fs::read_to_string(&state_path)
            .map_err(|e| PolicyError::file(&state_path, format!("cannot read: {e}")))?;
        let mut state: TrainState = serde_json::from_str(&text)
            .map_err(|e| PolicyError::file(&state_path, format!("bad training state: {e}")))?;
        if let Some(s) = steps {
            state.train.steps = s;
        }
        let model = PolicyModel::load(card.model, card.normalization, &dir.join(WEIGHTS))?;
        let mut opt = AdamW::new(model.params(), state.train.optimizer)?;
        opt.load(&dir.join(OPTIMIZER))?;
        if opt.step_count() != state.step {
            return Err(PolicyError::file(
                dir,
                format!(
                    "optimiser state is at step {} but train_state.json says {}: the checkpoint is inconsistent",
                    opt.step_count(),
                    state.step
                ),
            ));
        }
        Self::assemble(model, opt, episodes, state)
    }

    pub fn model(&self) -> &PolicyModel {
        &self.model
    }

    pub fn state(&self) -> &TrainState {
        &self.state
    }

    pub fn done(&self) -> bool {
        self.state.step >= self.state.train.steps
    }

    fn loss(&self, pred: &ChunkBatch, target: &ChunkBatch) -> Result<Tensor> {
        let w = self.state.train.loss_weights;
        let wf = if self.model.config().action_space.uses_force() {
            w[2]
        } else {
            0.0
        };
        let l = ((mse(&pred.robot_points, &target.robot_points)? * w[0])?
            + (mse(&pred.gripper, &target.gripper)? * w[1])?)?;
        Ok((l + (mse(&pred.force, &target.force)? * wf)?)?)
    }

    /// One optimisation step; returns its training loss.
    pub fn step(&mut self) -> Result<f64> {
        let dev = Device::Cpu;
        let tc = &self.state.train;
        let (obs, target) =
            self.train
                .random_batch(&mut self.state.rng, tc.batch, tc.augment_views, &dev)?;
        let obs = self.model.normalise(&obs)?;
        let target = self.model.normalise_chunk(&target)?;
        let mut dropout = self.state.rng.fork();
        let pred = self.model.forward_normalised(&obs, Some(&mut dropout))?;
        let loss = self.loss(&pred, &target)?;
        let grads = loss.backward()?;
        self.opt.step(&grads)?;
        let value = loss.to_scalar::<f32>()? as f64;
        if !value.is_finite() {
            return Err(PolicyError::Dataset(format!(
                "training loss became {value} at step {}: lower the learning rate or check the data",
                self.state.step
            )));
        }
        self.state.step += 1;
        self.state.train_loss.push((self.state.step, value));
        Ok(value)
    }

    fn val_samples(&self) -> Vec<Sample> {
        let all = self.val.samples();
        let n = self.state.train.validation_samples.max(1);
        if all.len() <= n {
            return all.to_vec();
        }
        (0..n).map(|i| all[i * all.len() / n]).collect()
    }

    /// Loss on the held-out episodes (no dropout); `None` without validation episodes.
    pub fn validate(&mut self) -> Result<Option<f64>> {
        if self.val.is_empty() {
            return Ok(None);
        }
        let samples = self.val_samples();
        let mut total = 0.0;
        for chunk in samples.chunks(self.state.train.batch.max(1)) {
            let (obs, target) = self.val.batch(chunk, &vec![0; chunk.len()], &Device::Cpu)?;
            let pred = self
                .model
                .forward_normalised(&self.model.normalise(&obs)?, None)?;
            let l = self.loss(&pred, &self.model.normalise_chunk(&target)?)?;
            total += l.to_scalar::<f32>()? as f64 * chunk.len() as f64;
        }
        let v = total / samples.len() as f64;
        self.state.val_loss.push((self.state.step, v));
        Ok(Some(v))
    }

    /// Trajectory errors on the held-out episodes.
    pub fn evaluate(&self) -> Result<Option<EvalReport>> {
        if self.val.is_empty() {
            return Ok(None);
        }
        evaluate(&self.model, &self.val, &self.val_samples()).map(Some)
    }

    /// Writes weights, card, optimiser state and training state into `dir`.
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir)
            .map_err(|e| PolicyError::file(dir, format!("cannot create: {e}")))?;
        // write to temporaries, then rename: a crash mid-save leaves the previous checkpoint
        let tmp = |name: &str| dir.join(format!(".{name}.tmp"));
        self.model.save_weights(&tmp(WEIGHTS))?;
        self.opt.save(&tmp(OPTIMIZER))?;
        let card = PolicyCard {
            model: self.model.config().clone(),
            normalization: self.model.normalization().clone(),
            step: self.state.step,
        };
        write_text(
            &tmp(CARD),
            &serde_yaml::to_string(&card).map_err(|e| PolicyError::Config(e.to_string()))?,
        )?;
        write_text(
            &tmp(STATE),
            &serde_json::to_string(&self.state).map_err(|e| PolicyError::Config(e.to_string()))?,
        )?;
        for name in [WEIGHTS, OPTIMIZER, CARD, STATE] {
            std::fs::rename(tmp(name), dir.join(name))
                .map_err(|e| PolicyError::file(dir.join(name), format!("cannot write: {e}")))?;
        }
        Ok(())
    }
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| PolicyError::file(path, format!("cannot write: {e}")))
}

/// Reads `policy.yaml`.
pub fn read_card(path: &Path) -> Result<PolicyCard> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        PolicyError::file(path, format!("cannot read the policy card: {e} (is this a checkpoint folder written by `feelforce train`?)"))
    })?;
    let card: PolicyCard = serde_yaml::from_str(&text)
        .map_err(|e| PolicyError::file(path, format!("bad policy card: {e}")))?;
    card.model.validate()?;
    card.normalization.validate(&card.model)?;
    Ok(card)
}

/// Loads the model of a checkpoint folder.
pub fn load_checkpoint(dir: &Path) -> Result<(PolicyModel, u64)> {
    let card = read_card(&dir.join(CARD))?;
    let step = card.step;
    Ok((
        PolicyModel::load(card.model, card.normalization, &dir.join(WEIGHTS))?,
        step,
    ))
}

/// Trajectory errors of `model` on `samples` of `windows`.
pub fn evaluate(
    model: &PolicyModel,
    windows: &Windows<'_>,
    samples: &[Sample],
) -> Result<EvalReport> {
    let cfg = model.config();
    let (mut err, mut first, mut grip, mut force, mut n) = (0.0, 0.0, 0.0, 0.0, 0usize);
    for chunk in samples.chunks(64) {
        let (obs, target) = windows.batch(chunk, &vec![0; chunk.len()], &Device::Cpu)?;
        let pred = model.forward(&obs)?;
        let p = pred.robot_points.flatten_all()?.to_vec1::<f32>()?;
        let t = target.robot_points.flatten_all()?.to_vec1::<f32>()?;
        let per_sample = cfg.chunk * cfg.robot_points;
        for (k, (a, b)) in p.chunks(3).zip(t.chunks(3)).enumerate() {
            let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
                as f64;
            err += d / per_sample as f64;
            if k % per_sample < cfg.robot_points {
                first += d / cfg.robot_points as f64;
            }
        }
        let pg = pred.gripper.flatten_all()?.to_vec1::<f32>()?;
        let tg = target.gripper.flatten_all()?.to_vec1::<f32>()?;
        for (a, b) in pg.iter().zip(&tg) {
            grip += match cfg.action_space {
                crate::ActionSpace::ContinuousGripper => (a - b).abs() as f64,
                _ => ((*a > 0.0) == (*b > 0.0)) as u8 as f64,
            } / cfg.chunk as f64;
        }
        let pf = pred.force.flatten_all()?.to_vec1::<f32>()?;
        let tf = target.force.flatten_all()?.to_vec1::<f32>()?;
        force += pf
            .iter()
            .zip(&tf)
            .map(|(a, b)| (a - b).abs() as f64)
            .sum::<f64>()
            / cfg.chunk as f64;
        n += chunk.len();
    }
    let n_f = n.max(1) as f64;
    Ok(EvalReport {
        points_mean_error_m: err / n_f,
        first_step_error_m: first / n_f,
        gripper: grip / n_f,
        force_mean_abs_error: force / n_f,
        samples: n,
    })
}

/// The checkpoint folder's ONNX export path.
pub fn onnx_path(dir: &Path) -> PathBuf {
    dir.join(ONNX)
}
