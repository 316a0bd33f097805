//! Model sizes, action space and the min-max normalisation the model folds in.

use serde::{Deserialize, Serialize};

use crate::{PolicyError, Result};

/// What the gripper channel means and whether force is used (the paper's comparison).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ActionSpace {
    /// Feel the Force: binary gripper state + predicted force; the force controller closes.
    #[default]
    Ftf,
    /// Baseline: binary gripper, no force input and no force prediction used.
    BinaryGripper,
    /// Baseline: continuous gripper opening (finger distance, metres), no force.
    ContinuousGripper,
}

impl ActionSpace {
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "ftf" => Ok(ActionSpace::Ftf),
            "binary_gripper" | "binary" => Ok(ActionSpace::BinaryGripper),
            "continuous_gripper" | "continuous" => Ok(ActionSpace::ContinuousGripper),
            other => Err(PolicyError::Config(format!(
                "unknown action space {other:?}: use ftf, binary_gripper or continuous_gripper"
            ))),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            ActionSpace::Ftf => "ftf",
            ActionSpace::BinaryGripper => "binary_gripper",
            ActionSpace::ContinuousGripper => "continuous_gripper",
        }
    }

    /// Whether the force is a prediction (a training target and an action). Every action
    /// space takes the force history as an input (the paper's baselines are its "Tactile"
    /// variants), unless the config masks it ([`PolicyConfig::force_input`]).
    pub fn uses_force(self) -> bool {
        matches!(self, ActionSpace::Ftf)
    }
}

/// Sizes of the FTF transformer; `Default` is the paper's model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PolicyConfig {
    /// Observation history per token, frames (paper 10).
    pub history: usize,
    /// Predicted future steps (action chunk, paper 20).
    pub chunk: usize,
    /// Robot keypoints (tokens that are predicted).
    pub robot_points: usize,
    /// Scene/object keypoints (input-only tokens).
    pub object_points: usize,
    /// Transformer width (paper 256).
    pub width: usize,
    /// Encoder layers (paper 4).
    pub layers: usize,
    /// Attention heads (paper 2).
    pub heads: usize,
    /// Hidden size of the token projector MLP (paper: projector to 512).
    pub projector_hidden: usize,
    /// Hidden size of the feed-forward block, as a multiple of the width.
    pub mlp_ratio: usize,
    /// Hidden size of the action heads.
    pub head_hidden: usize,
    /// Dropout during training (paper 0.1).
    pub dropout: f64,
    /// Feed the force history in (false: the paper's force-masked variant).
    pub force_input: bool,
    /// Which action space this model predicts.
    pub action_space: ActionSpace,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        PolicyConfig {
            history: 10,
            chunk: 20,
            robot_points: 9,
            object_points: 0,
            width: 256,
            layers: 4,
            heads: 2,
            projector_hidden: 512,
            mlp_ratio: 4,
            head_hidden: 256,
            dropout: 0.1,
            force_input: true,
            action_space: ActionSpace::Ftf,
        }
    }
}

impl PolicyConfig {
    /// The benchmarks' small model (64 wide, 2 layers, narrow heads), otherwise like `self`:
    /// the baseline the paper-sized model's training and inference costs are compared with.
    pub fn small(&self) -> PolicyConfig {
        PolicyConfig {
            width: 64,
            layers: 2,
            projector_hidden: 128,
            head_hidden: 64,
            mlp_ratio: 2,
            ..self.clone()
        }
    }

    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(PolicyError::Config(m));
        if self.history == 0 || self.chunk == 0 {
            return bad(format!(
                "history ({}) and chunk ({}) must be at least 1",
                self.history, self.chunk
            ));
        }
        if self.robot_points == 0 {
            return bad(
                "robot_points must be at least 1 (they are what the policy predicts)".into(),
            );
        }
        if self.width == 0 || self.heads == 0 || !self.width.is_multiple_of(self.heads) {
            return bad(format!(
                "width ({}) must be a positive multiple of heads ({})",
                self.width, self.heads
            ));
        }
        if self.layers == 0
            || self.projector_hidden == 0
            || self.head_hidden == 0
            || self.mlp_ratio == 0
        {
            return bad(
                "layers, projector_hidden, head_hidden and mlp_ratio must be at least 1".into(),
            );
        }
        if !(0.0..1.0).contains(&self.dropout) {
            return bad(format!("dropout {} must be in [0, 1)", self.dropout));
        }
        Ok(())
    }

    /// Tokens: robot points, object points, gripper, force.
    pub fn tokens(&self) -> usize {
        self.robot_points + self.object_points + 2
    }

    /// Whether the force history reaches the model (every action space's input, as the
    /// paper's tactile baselines; off in the force-masked variant).
    pub fn force_fed(&self) -> bool {
        self.force_input
    }
}

/// Per-channel minimum and maximum (the dataset's stats); the model maps them to [0, 1].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Range {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
}

impl Range {
    pub fn new(min: Vec<f64>, max: Vec<f64>) -> Self {
        Range { min, max }
    }

    /// Width of each channel, never zero (a constant channel maps to 0).
    pub fn span(&self) -> Vec<f64> {
        self.min
            .iter()
            .zip(&self.max)
            .map(|(lo, hi)| if hi - lo > 1e-9 { hi - lo } else { 1.0 })
            .collect()
    }

    fn check(&self, name: &str, len: usize) -> Result<()> {
        if self.min.len() != len || self.max.len() != len {
            return Err(PolicyError::Config(format!(
                "normalisation {name}: expected {len} values, have min {} / max {}",
                self.min.len(),
                self.max.len()
            )));
        }
        if let Some(i) = (0..len).find(|&i| {
            !self.min[i].is_finite() || !self.max[i].is_finite() || self.max[i] < self.min[i]
        }) {
            return Err(PolicyError::Config(format!(
                "normalisation {name}[{i}]: min {} / max {} must be finite with min <= max",
                self.min[i], self.max[i]
            )));
        }
        Ok(())
    }
}

/// The min-max statistics the model folds in (inputs and outputs are in raw units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    /// 3 x robot_points values, point-major (x, y, z of point 0 first).
    pub robot_points: Range,
    /// 3 x object_points values.
    pub object_points: Range,
    pub gripper: Range,
    pub force: Range,
}

impl Normalization {
    /// Identity-like stats (min 0, max 1) for a config; useful before data is seen.
    pub fn unit(cfg: &PolicyConfig) -> Self {
        let r = |n: usize| Range::new(vec![0.0; n], vec![1.0; n]);
        Normalization {
            robot_points: r(3 * cfg.robot_points),
            object_points: r(3 * cfg.object_points),
            gripper: r(1),
            force: r(1),
        }
    }

    pub fn validate(&self, cfg: &PolicyConfig) -> Result<()> {
        self.robot_points
            .check("robot_points", 3 * cfg.robot_points)?;
        self.object_points
            .check("object_points", 3 * cfg.object_points)?;
        self.gripper.check("gripper", 1)?;
        self.force.check("force", 1)
    }
}

/// What a checkpoint folder holds beside the weights (`policy.yaml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyCard {
    pub model: PolicyConfig,
    pub normalization: Normalization,
    /// Training steps behind these weights.
    pub step: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_paper_and_validation_names_the_field() {
        let c = PolicyConfig::default();
        c.validate().unwrap();
        assert_eq!(
            (c.history, c.chunk, c.width, c.layers, c.heads),
            (10, 20, 256, 4, 2)
        );
        let bad = PolicyConfig {
            width: 255,
            ..c.clone()
        };
        assert!(bad.validate().unwrap_err().to_string().contains("width"));
        let n = Normalization::unit(&c);
        n.validate(&c).unwrap();
        let mut wrong = n.clone();
        wrong.force.max[0] = f64::NAN;
        assert!(
            wrong
                .validate(&c)
                .unwrap_err()
                .to_string()
                .contains("force[0]")
        );
        assert!(serde_yaml::from_str::<PolicyConfig>("widht: 3").is_err());
        assert_eq!(Range::new(vec![2.0], vec![2.0]).span(), vec![1.0]);
    }
}
