//! `feelforce train` and `feelforce export-policy`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use feelforce_policy::dataset::{FeatureNames, load};
use feelforce_policy::train::{self, TrainConfig, Trainer, split_episodes};
use feelforce_policy::{ActionSpace, PolicyConfig};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Deserialize;

use crate::plot::{Series, log_lines};

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// The LeRobot v3 dataset folder (from `feelforce preprocess` / the dataset writer).
    pub dataset: PathBuf,
    /// Checkpoint folder: model.safetensors, policy.yaml, optimizer + training state,
    /// policy.onnx and curves.png.
    #[arg(long, default_value = "policy")]
    pub out: PathBuf,
    /// YAML with optional `model:` (PolicyConfig), `train:` (TrainConfig) and `features:`
    /// sections; flags below override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Action space: ftf (force target), binary_gripper (fixed grasp force) or
    /// continuous_gripper (the opening); `binary` and `continuous` are short forms.
    #[arg(long, default_value = "ftf", value_parser = ["ftf", "binary_gripper", "continuous_gripper", "binary", "continuous"])]
    pub action_space: String,
    /// Training steps (paper ~100k).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Batch size (default: the config's `train.batch`, else 64).
    #[arg(long)]
    pub batch: Option<usize>,
    /// Learning rate of AdamW (default: the config's, else 1e-4).
    #[arg(long)]
    pub lr: Option<f64>,
    /// Seed of the weights' initialisation and the batch order (default: the config's, else 0).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Fraction of episodes held out for validation (the last ones).
    #[arg(long, default_value_t = 0.1)]
    pub val_fraction: f64,
    /// Do not feed the force history (the paper's force-masked variant).
    #[arg(long)]
    pub mask_force: bool,
    /// Continue the run in --out (same dataset); --steps sets the new total.
    #[arg(long)]
    pub resume: bool,
}

#[derive(Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct TrainFile {
    model: Option<PolicyConfig>,
    train: Option<TrainConfig>,
    features: Option<FeatureNames>,
}

pub fn run(a: TrainArgs) -> anyhow::Result<()> {
    let file: TrainFile = match &a.config {
        Some(p) => serde_yaml::from_str(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        )
        .with_context(|| format!("{}: bad training config", p.display()))?,
        None => TrainFile::default(),
    };
    let space = ActionSpace::parse(&a.action_space)?;
    let names = file.features.unwrap_or_default();
    let file_validate_every = file.train.as_ref().map(|t| t.validate_every);
    let data = load(&a.dataset, &names, space)?;
    println!(
        "dataset {}: {} episodes, {} frames at {} fps, {} robot + {} object points, tasks: {}",
        a.dataset.display(),
        data.episodes.len(),
        data.episodes.iter().map(|e| e.len).sum::<usize>(),
        data.fps,
        data.robot_points,
        data.object_points,
        data.tasks.join("; ")
    );
    let mut trainer = if a.resume {
        let t = Trainer::resume(&a.out, &data.episodes, a.steps)?;
        println!("resuming {} at step {}", a.out.display(), t.state().step);
        t
    } else {
        if a.out.join(train::STATE).exists() {
            anyhow::bail!(
                "{} already holds a training run: pass --resume to continue it or choose another --out",
                a.out.display()
            );
        }
        let mut cfg = file.model.unwrap_or_default();
        cfg.robot_points = data.robot_points;
        cfg.object_points = data.object_points;
        cfg.action_space = space;
        if a.mask_force {
            cfg.force_input = false;
        }
        let mut tc = file.train.unwrap_or_default();
        if let Some(s) = a.steps {
            tc.steps = s;
        }
        if let Some(b) = a.batch {
            tc.batch = b;
        }
        if let Some(lr) = a.lr {
            tc.optimizer.lr = lr;
        }
        if let Some(s) = a.seed {
            tc.seed = s;
        }
        if file_validate_every.is_none() {
            // about 20 validation points over the run unless the config says otherwise
            tc.validate_every = tc.validate_every.min((tc.steps / 20).max(1));
        }
        let (tr, va) = split_episodes(data.episodes.len(), a.val_fraction);
        println!(
            "training on {} episodes, validating on {}",
            tr.len(),
            va.len()
        );
        Trainer::new(cfg, data.normalization.clone(), &data.episodes, tr, va, tc)?
    };
    println!(
        "model: {} parameters, {} tokens, action space {}",
        trainer.model().parameter_count(),
        trainer.model().config().tokens(),
        space.name()
    );
    let total = trainer.state().train.steps;
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} steps  {per_sec}  eta {eta}  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_position(trainer.state().step);
    let started = Instant::now();
    let first_step = trainer.state().step;
    let (val_every, ckpt_every) = (
        trainer.state().train.validate_every,
        trainer.state().train.checkpoint_every,
    );
    let mut last_val = trainer.state().val_loss.last().map(|v| v.1);
    let mut smoothed: Option<f64> = None;
    while !trainer.done() {
        let loss = trainer.step()?;
        smoothed = Some(smoothed.map_or(loss, |s| 0.98 * s + 0.02 * loss));
        let step = trainer.state().step;
        if val_every > 0 && step % val_every == 0 {
            last_val = trainer.validate()?;
        }
        if ckpt_every > 0 && step % ckpt_every == 0 {
            trainer.save(&a.out)?;
        }
        bar.set_position(step);
        bar.set_message(match last_val {
            Some(v) => format!("loss {:.5}  val {v:.5}", smoothed.unwrap_or(loss)),
            None => format!("loss {:.5}", smoothed.unwrap_or(loss)),
        });
    }
    bar.finish();
    let val = trainer.validate()?;
    trainer.save(&a.out)?;
    let onnx = train::onnx_path(&a.out);
    feelforce_policy::onnx::export(trainer.model(), trainer.state().step, &onnx)?;
    let steps_run = trainer.state().step - first_step;
    let secs = started.elapsed().as_secs_f64();
    if steps_run > 0 {
        println!(
            "{steps_run} steps in {secs:.1} s ({:.1} steps/s)",
            steps_run as f64 / secs
        );
    }
    if let Some(v) = val {
        println!("validation loss {v:.5}");
    }
    if let Some(e) = trainer.evaluate()? {
        println!(
            "held-out episodes: robot points {:.1} mm mean over the chunk ({:.1} mm first step), gripper {:.3}, force MAE {:.3}",
            1e3 * e.points_mean_error_m,
            1e3 * e.first_step_error_m,
            e.gripper,
            e.force_mean_abs_error
        );
    }
    let curves = a.out.join("curves.png");
    plot_curves(&curves, trainer.state())?;
    println!(
        "wrote {} (weights, policy.yaml, policy.onnx, {})",
        a.out.display(),
        curves.display()
    );
    Ok(())
}

fn plot_curves(path: &Path, s: &train::TrainState) -> anyhow::Result<()> {
    let train: Vec<(f64, f64)> = s.train_loss.iter().map(|&(x, y)| (x as f64, y)).collect();
    // a trailing mean over 20 steps keeps the curve readable without lagging much
    let smooth: Vec<(f64, f64)> = (0..train.len())
        .map(|i| {
            let w = &train[i.saturating_sub(19)..=i];
            (
                train[i].0,
                w.iter().map(|p| p.1).sum::<f64>() / w.len() as f64,
            )
        })
        .collect();
    let val: Vec<(f64, f64)> = s.val_loss.iter().map(|&(x, y)| (x as f64, y)).collect();
    log_lines(
        path,
        "FTF policy training",
        "step",
        "loss (normalised MSE)",
        &[
            Series {
                name: "train",
                points: &train,
                color: plotters::style::RGBColor(190, 200, 230),
                markers: false,
            },
            Series {
                name: "train (running mean of 20)",
                points: &smooth,
                color: plotters::style::RGBColor(30, 80, 200),
                markers: false,
            },
            Series {
                name: "validation (held-out episodes)",
                points: &val,
                color: plotters::style::RGBColor(220, 60, 30),
                markers: true,
            },
        ],
    )
}

/// Re-exports `policy.onnx` from a checkpoint folder.
pub fn export(checkpoint: &Path, out: Option<PathBuf>) -> anyhow::Result<()> {
    let (model, step) = train::load_checkpoint(checkpoint)?;
    let out = out.unwrap_or_else(|| train::onnx_path(checkpoint));
    feelforce_policy::onnx::export(&model, step, &out)?;
    println!(
        "wrote {} (opset {}, step {step})",
        out.display(),
        feelforce_policy::onnx::OPSET
    );
    Ok(())
}
