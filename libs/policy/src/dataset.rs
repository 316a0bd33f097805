//! Episodes from a LeRobot v3 dataset written by feelforce's dataset writer.

use std::path::Path;

use feelforce_lerobot::Dataset;
use serde::{Deserialize, Serialize};

use crate::config::{ActionSpace, Normalization, PolicyConfig, Range};
use crate::data::Episode;
use crate::{PolicyError, Result};

/// Which dataset features feed which channel (defaults: feelforce's dataset writer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureNames {
    pub robot_points: String,
    pub object_points: String,
    /// Prefix of per-camera object point features (`<prefix><camera>`), used for augmentation.
    pub object_point_views_prefix: String,
    /// Binary gripper, -1 open / 1 closed.
    pub gripper: String,
    /// Continuous gripper opening, metres.
    pub gripper_width: String,
    pub force: String,
}

impl Default for FeatureNames {
    fn default() -> Self {
        FeatureNames {
            robot_points: "observation.robot_points".into(),
            object_points: "observation.object_points".into(),
            object_point_views_prefix: "observation.object_points.".into(),
            gripper: "observation.gripper".into(),
            gripper_width: "observation.gripper_width".into(),
            force: "observation.force".into(),
        }
    }
}

fn width_of(ds: &Dataset, name: &str) -> Option<usize> {
    ds.info.features.get(name).map(|f| f.width())
}

/// What a dataset implies for the model: point counts and the normalisation from stats.json.
#[derive(Debug, Clone)]
pub struct LoadedDataset {
    pub episodes: Vec<Episode>,
    pub normalization: Normalization,
    pub robot_points: usize,
    pub object_points: usize,
    pub tasks: Vec<String>,
    pub fps: u32,
}

/// Reads the episodes of `root` for `action_space`; fills `cfg.robot_points` /
/// `cfg.object_points` from the dataset.
pub fn load(root: &Path, names: &FeatureNames, action_space: ActionSpace) -> Result<LoadedDataset> {
    let ds = Dataset::open(root).map_err(|e| PolicyError::Dataset(e.to_string()))?;
    let need = |name: &str| -> Result<usize> {
        width_of(&ds, name).ok_or_else(|| {
            PolicyError::Dataset(format!(
                "{}: no feature {name} (features: {})",
                root.display(),
                ds.info.features.names().collect::<Vec<_>>().join(", ")
            ))
        })
    };
    let rw = need(&names.robot_points)?;
    if !rw.is_multiple_of(3) || rw == 0 {
        return Err(PolicyError::Dataset(format!(
            "{} has {rw} values per frame: not xyz points",
            names.robot_points
        )));
    }
    let ow = width_of(&ds, &names.object_points).unwrap_or(0);
    if !ow.is_multiple_of(3) {
        return Err(PolicyError::Dataset(format!(
            "{} has {ow} values per frame: not xyz points",
            names.object_points
        )));
    }
    let gripper_name = match action_space {
        ActionSpace::ContinuousGripper => &names.gripper_width,
        _ => &names.gripper,
    };
    if need(gripper_name)? != 1 {
        return Err(PolicyError::Dataset(format!(
            "{gripper_name} must have one value per frame"
        )));
    }
    if need(&names.force)? != 1 {
        return Err(PolicyError::Dataset(format!(
            "{} must have one value per frame",
            names.force
        )));
    }
    let views: Vec<String> = ds
        .info
        .features
        .names()
        .filter(|n| n.starts_with(&names.object_point_views_prefix) && width_of(&ds, n) == Some(ow))
        .map(String::from)
        .collect();
    let f32s = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    let mut episodes = Vec::new();
    for e in 0..ds.episodes.len() {
        let col = |n: &str| {
            ds.episode_column(e, n)
                .map(f32s)
                .map_err(|err| PolicyError::Dataset(err.to_string()))
        };
        episodes.push(Episode {
            len: ds.episodes[e].length as usize,
            robot_points: col(&names.robot_points)?,
            object_points: if ow > 0 {
                col(&names.object_points)?
            } else {
                Vec::new()
            },
            object_point_views: views.iter().map(|v| col(v)).collect::<Result<_>>()?,
            gripper: col(gripper_name)?,
            force: col(&names.force)?,
        });
    }
    let cfg = PolicyConfig {
        robot_points: rw / 3,
        object_points: ow / 3,
        action_space,
        ..PolicyConfig::default()
    };
    // min-max from stats.json where present, else computed from the frames
    let computed = crate::data::normalization_of(&cfg, &episodes);
    let from_stats = |name: &str, fallback: Range| -> Range {
        match ds.min_max(name) {
            Some((min, max))
                if min.len() == fallback.min.len() && max.len() == fallback.max.len() =>
            {
                Range::new(min, max)
            }
            _ => fallback,
        }
    };
    let mut normalization = Normalization {
        robot_points: from_stats(&names.robot_points, computed.robot_points.clone()),
        object_points: if ow > 0 {
            // views widen the range: take the union with the computed one
            let s = from_stats(&names.object_points, computed.object_points.clone());
            Range::new(
                s.min
                    .iter()
                    .zip(&computed.object_points.min)
                    .map(|(a, b)| a.min(*b))
                    .collect(),
                s.max
                    .iter()
                    .zip(&computed.object_points.max)
                    .map(|(a, b)| a.max(*b))
                    .collect(),
            )
        } else {
            computed.object_points.clone()
        },
        gripper: computed.gripper.clone(),
        force: from_stats(&names.force, computed.force.clone()),
    };
    if action_space == ActionSpace::ContinuousGripper {
        normalization.gripper = from_stats(gripper_name, computed.gripper);
    }
    normalization.validate(&cfg)?;
    Ok(LoadedDataset {
        episodes,
        normalization,
        robot_points: rw / 3,
        object_points: ow / 3,
        tasks: ds.tasks.clone(),
        fps: ds.info.fps,
    })
}
