//! A synthetic FTF training dataset (LeRobot v3): reach-and-grasp demonstrations in the robot
//! frame, with the authors' 9 robot keypoints, one object point, binary and continuous gripper,
//! and a force that ramps to a level set by the object (so a policy can learn it).
//!
//! Each episode: the end effector moves from a start pose to just above a random object with a
//! smooth-step profile (60% of the episode), the gripper closes at 70%, the force ramps up over
//! 4 frames to `4 + 40 (z_object - 0.05)` and the object is lifted 5 cm in the last 15%.

use std::collections::BTreeMap;
use std::path::Path;

use feelforce_geometry::retarget::{default_keypoint_offsets, keypoints_from_pose};
use feelforce_lerobot::{DatasetWriter, EpisodeFrames, Feature};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// What to generate.
#[derive(Debug, Clone, PartialEq)]
pub struct ReachGraspSpec {
    /// Number of demonstrations.
    pub episodes: usize,
    /// Frames per demonstration.
    pub frames: usize,
    /// Frame rate (the policy rate; the paper ~6 Hz).
    pub fps: u32,
    /// Seed of the object placements.
    pub seed: u64,
    /// The task string of every episode.
    pub task: String,
}

impl Default for ReachGraspSpec {
    fn default() -> Self {
        ReachGraspSpec {
            episodes: 24,
            frames: 40,
            fps: 6,
            seed: 5,
            task: "reach and grasp the object".into(),
        }
    }
}

/// Splitmix64 in [0, 1).
fn uniform(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// The feature layout of feelforce datasets (see [`feelforce_lerobot::ftf_features`]).
pub fn features(robot_points: usize, object_points: usize) -> Vec<(String, Feature)> {
    feelforce_lerobot::ftf_features(robot_points, object_points)
}

/// Writes the dataset into `root`; returns the number of frames.
pub fn write_reach_grasp(
    root: &Path,
    spec: &ReachGraspSpec,
) -> Result<usize, feelforce_lerobot::LeRobotError> {
    let offsets = default_keypoint_offsets();
    let mut w = DatasetWriter::create(
        root,
        spec.fps,
        Some("franka_panda"),
        features(offsets.len(), 1),
    )?;
    let mut rng = spec.seed ^ 0x5eed;
    let n = spec.frames.max(2) as f64;
    let mut total = 0;
    for _ in 0..spec.episodes {
        let start = Vector3::new(0.45, 0.0, 0.45);
        let object = Vector3::new(
            0.35 + 0.2 * uniform(&mut rng),
            -0.2 + 0.4 * uniform(&mut rng),
            0.05 + 0.1 * uniform(&mut rng),
        );
        let yaw = -0.4 + 0.8 * uniform(&mut rng);
        let target_force = 4.0 + 40.0 * (object.z - 0.05);
        let grasp_height = 0.1;
        let mut f: BTreeMap<String, Vec<f32>> = BTreeMap::new();
        for t in 0..spec.frames {
            let phase = t as f64 / n;
            let s = (phase / 0.6).min(1.0);
            let s = s * s * (3.0 - 2.0 * s);
            let above = object + Vector3::new(0.0, 0.0, grasp_height);
            let lift = ((phase - 0.85) / 0.15).clamp(0.0, 1.0) * 0.05;
            let position = start + (above - start) * s + Vector3::new(0.0, 0.0, lift);
            let rotation = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, yaw * s))
                * UnitQuaternion::from_scaled_axis(Vector3::new(std::f64::consts::PI, 0.0, 0.0));
            let pose = Isometry3::from_parts(Translation3::from(position), rotation);
            let closed = phase >= 0.7;
            let since = ((phase - 0.7) * n).max(0.0);
            let width = if closed {
                (0.08 - 0.02 * since).max(0.04)
            } else {
                0.08
            };
            let force = if closed {
                target_force * (since / 4.0).min(1.0)
            } else {
                0.0
            };
            let kp = keypoints_from_pose(&pose, &offsets);
            f.entry("observation.robot_points".into())
                .or_default()
                .extend(kp.iter().flat_map(|p| [p.x as f32, p.y as f32, p.z as f32]));
            let obj_now = object + Vector3::new(0.0, 0.0, lift);
            f.entry("observation.object_points".into())
                .or_default()
                .extend([obj_now.x as f32, obj_now.y as f32, obj_now.z as f32]);
            f.entry("observation.gripper".into())
                .or_default()
                .push(if closed { 1.0 } else { -1.0 });
            f.entry("observation.gripper_width".into())
                .or_default()
                .push(width as f32);
            f.entry("observation.force".into())
                .or_default()
                .push(force as f32);
            let q = pose.rotation.quaternion();
            f.entry("observation.ee_pose".into())
                .or_default()
                .extend([position.x, position.y, position.z, q.w, q.i, q.j, q.k].map(|v| v as f32));
        }
        w.add_episode(&EpisodeFrames {
            len: spec.frames,
            task: spec.task.clone(),
            features: f,
        })?;
        total += spec.frames;
    }
    w.finish()?;
    Ok(total)
}
