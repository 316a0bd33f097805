//! LeRobotDataset v3.0, written and read without Python.
//!
//! Layout (LeRobot's `lerobot/datasets/utils.py`, checked against lerobot 0.4.4 loading our files):
//! `meta/info.json`, `meta/stats.json`, `meta/tasks.parquet` (task strings as the pandas index,
//! with the `pandas` schema metadata that LeRobot needs to get the strings back),
//! `meta/episodes/chunk-000/file-000.parquet`, `data/chunk-XXX/file-YYY.parquet`, the cameras
//! as H.264 MP4 files in `videos/<key>/chunk-XXX/file-YYY.mp4` ([`video`]) and a dataset card
//! (`README.md`, the Hugging Face card format). The loader takes column types from
//! `info.json`: shape-[1] features are plain scalar columns, vectors `fixed_size_list<float>[n]`;
//! extra columns make it fail, so the data files hold exactly the declared non-video features
//! plus the five automatic ones (video features have no data column: the episodes metadata
//! says where each episode's frames are in which file).

pub mod episode;
mod error;
mod reader;
mod stats;
pub mod video;
mod writer;

pub use error::{LeRobotError, Result};
pub use reader::VideoSpan;
pub use reader::{Dataset, EpisodeInfo};
pub use stats::FeatureStats;
pub use writer::{CardOptions, DatasetWriter, EpisodeFrames, EpisodeVideo};

use serde::{Deserialize, Serialize};

/// The layout version this crate writes and reads.
pub const CODEBASE_VERSION: &str = "v3.0";
/// Data file path template (chunk, file).
pub const DATA_PATH: &str = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet";
/// Video file path template (key, chunk, file).
pub const VIDEO_PATH: &str = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4";
/// LeRobot's defaults.
pub const CHUNKS_SIZE: u64 = 1000;
pub const DATA_FILES_SIZE_IN_MB: u64 = 100;
pub const VIDEO_FILES_SIZE_IN_MB: u64 = 200;
/// The features LeRobot adds to every dataset.
pub const DEFAULT_FEATURES: [&str; 5] = [
    "timestamp",
    "frame_index",
    "episode_index",
    "index",
    "task_index",
];

/// One feature of `info.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Feature {
    pub dtype: String,
    pub shape: Vec<usize>,
    pub names: Option<Vec<String>>,
    /// Video features: LeRobot's `info` (`video.height`, `video.codec`, ...), filled in by
    /// the writer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub info: Option<serde_json::Value>,
}

impl Feature {
    /// A float32 vector feature (`shape [n]`).
    pub fn float32(names: Vec<String>) -> Self {
        Feature {
            dtype: "float32".into(),
            shape: vec![names.len()],
            names: Some(names),
            info: None,
        }
    }

    /// A camera as an H.264 video feature of `width` x `height` RGB frames (LeRobot's shape
    /// `[height, width, 3]`).
    pub fn video(width: u32, height: u32) -> Self {
        Feature {
            dtype: "video".into(),
            shape: vec![height as usize, width as usize, 3],
            names: Some(vec!["height".into(), "width".into(), "channels".into()]),
            info: None,
        }
    }

    /// A video feature's `(width, height)`.
    pub fn video_size(&self) -> Option<(u32, u32)> {
        match (self.dtype.as_str(), self.shape.as_slice()) {
            ("video", [h, w, 3]) => Some((*w as u32, *h as u32)),
            _ => None,
        }
    }

    /// Number of values per frame.
    pub fn width(&self) -> usize {
        self.shape.iter().product()
    }
}

fn xyz_names(prefix: &str, n: usize) -> Vec<String> {
    (0..n)
        .flat_map(|i| ["x", "y", "z"].map(|a| format!("{prefix}{i}.{a}_m")))
        .collect()
}

/// The names of `observation.state` and `action` (robot frame): the robot keypoints' xyz (m),
/// then `gripper.closed` (1 closed, -1 open), `gripper.width_m` and `force`.
pub fn state_names(robot_points: usize) -> Vec<String> {
    let mut n = xyz_names("robot", robot_points);
    n.extend(["gripper.closed", "gripper.width_m", "force"].map(String::from));
    n
}

/// The features of a feelforce training dataset (what `feelforce train` reads by default):
/// `observation.robot_points` (`robot_points` x xyz, base frame, m), `observation.object_points`
/// (omitted when `object_points` is 0), `observation.gripper` (1 closed, -1 open),
/// `observation.gripper_width` (m), `observation.force`, `observation.ee_pose`
/// (x, y, z, qw, qx, qy, qz); for LeRobot's policies also `observation.state` (the robot
/// state the policy sees: robot points, gripper, width, force; [`state_names`]) and `action`
/// (what FTF predicts for the next step, the same layout: the next frame's state, the last
/// frame's own); both are filled in by [`add_state_action`].
pub fn ftf_features(robot_points: usize, object_points: usize) -> Vec<(String, Feature)> {
    let mut f = vec![(
        "observation.robot_points".to_string(),
        Feature::float32(xyz_names("robot", robot_points)),
    )];
    if object_points > 0 {
        f.push((
            "observation.object_points".into(),
            Feature::float32(xyz_names("object", object_points)),
        ));
    }
    f.push((
        "observation.gripper".into(),
        Feature::float32(vec!["closed".into()]),
    ));
    f.push((
        "observation.gripper_width".into(),
        Feature::float32(vec!["width_m".into()]),
    ));
    f.push((
        "observation.force".into(),
        Feature::float32(vec!["force".into()]),
    ));
    f.push((
        "observation.ee_pose".into(),
        Feature::float32(
            ["x_m", "y_m", "z_m", "qw", "qx", "qy", "qz"]
                .map(String::from)
                .to_vec(),
        ),
    ));
    f.push((
        "observation.state".into(),
        Feature::float32(state_names(robot_points)),
    ));
    f.push(("action".into(), Feature::float32(state_names(robot_points))));
    f
}

/// Fills `observation.state` and `action` of an episode from its `observation.robot_points`,
/// `observation.gripper`, `observation.gripper_width` and `observation.force` (see
/// [`ftf_features`]): the action of frame `t` is the state of frame `t + 1`, the last frame's
/// is its own state (hold).
pub fn add_state_action(ep: &mut EpisodeFrames) -> Result<()> {
    let get = |name: &str| {
        ep.features.get(name).ok_or_else(|| {
            LeRobotError::Invalid(format!(
                "observation.state needs {name}, which the episode lacks"
            ))
        })
    };
    let (rp, g, w, f) = (
        get("observation.robot_points")?,
        get("observation.gripper")?,
        get("observation.gripper_width")?,
        get("observation.force")?,
    );
    let n = ep.len;
    if n == 0 || rp.len() % n != 0 || g.len() != n || w.len() != n || f.len() != n {
        return Err(LeRobotError::Invalid(format!(
            "observation.state: {n} frames but {} robot point, {} gripper, {} width and {} force values",
            rp.len(),
            g.len(),
            w.len(),
            f.len()
        )));
    }
    let width = rp.len() / n;
    let mut state = Vec::with_capacity(n * (width + 3));
    for t in 0..n {
        state.extend_from_slice(&rp[t * width..(t + 1) * width]);
        state.extend([g[t], w[t], f[t]]);
    }
    let k = width + 3;
    let mut action = state[k..].to_vec();
    action.extend_from_slice(&state[(n - 1) * k..]);
    ep.features.insert("observation.state".into(), state);
    ep.features.insert("action".into(), action);
    Ok(())
}

/// `meta/info.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Info {
    pub codebase_version: String,
    pub robot_type: Option<String>,
    pub total_episodes: u64,
    pub total_frames: u64,
    pub total_tasks: u64,
    pub chunks_size: u64,
    pub data_files_size_in_mb: u64,
    pub video_files_size_in_mb: u64,
    pub fps: u32,
    pub splits: std::collections::BTreeMap<String, String>,
    pub data_path: String,
    pub video_path: Option<String>,
    pub features: indexmap_like::OrderedFeatures,
}

/// Feature maps keep their insertion order in `info.json` (LeRobot's own files list the user
/// features first, then the automatic ones).
pub mod indexmap_like {
    use serde::de::{MapAccess, Visitor};
    use serde::ser::SerializeMap;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    use super::Feature;

    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct OrderedFeatures(pub Vec<(String, Feature)>);

    impl OrderedFeatures {
        pub fn get(&self, name: &str) -> Option<&Feature> {
            self.0.iter().find(|(n, _)| n == name).map(|(_, f)| f)
        }

        pub fn names(&self) -> impl Iterator<Item = &str> {
            self.0.iter().map(|(n, _)| n.as_str())
        }
    }

    impl Serialize for OrderedFeatures {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            let mut m = s.serialize_map(Some(self.0.len()))?;
            for (k, v) in &self.0 {
                m.serialize_entry(k, v)?;
            }
            m.end()
        }
    }

    impl<'de> Deserialize<'de> for OrderedFeatures {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl<'de> Visitor<'de> for V {
                type Value = OrderedFeatures;
                fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                    f.write_str("a map of features")
                }
                fn visit_map<A: MapAccess<'de>>(self, mut a: A) -> Result<Self::Value, A::Error> {
                    let mut out = Vec::new();
                    while let Some((k, v)) = a.next_entry::<String, Feature>()? {
                        out.push((k, v));
                    }
                    Ok(OrderedFeatures(out))
                }
            }
            d.deserialize_map(V)
        }
    }
}

/// The file of `data_path` for a chunk and file index.
pub fn data_file(chunk: u64, file: u64) -> String {
    format!("data/chunk-{chunk:03}/file-{file:03}.parquet")
}

/// The video file of `video_path` for a camera key, chunk and file index.
pub fn video_file(key: &str, chunk: u64, file: u64) -> String {
    format!("videos/{key}/chunk-{chunk:03}/file-{file:03}.mp4")
}

/// The episodes metadata file for a chunk and file index.
pub fn episodes_file(chunk: u64, file: u64) -> String {
    format!("meta/episodes/chunk-{chunk:03}/file-{file:03}.parquet")
}

#[cfg(test)]
mod tests;
