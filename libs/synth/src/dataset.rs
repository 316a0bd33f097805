//! A synthetic FTF training dataset (LeRobot v3): reach-and-grasp demonstrations in the robot
//! frame, with the authors' 9 robot keypoints, one object point, binary and continuous gripper,
//! and a force that ramps to a level set by the object (so a policy can learn it).
//!
//! Each episode: the end effector moves from a start pose to just above a random object with a
//! smooth-step profile (60% of the episode), the gripper closes at 70%, the force ramps up over
//! 4 frames to `4 + 40 (z_object - 0.05)` and the object is lifted 5 cm in the last 15%.
//!
//! Two synthetic cameras, `observation.images.top` (looking down: x, y) and
//! `observation.images.side` (x, z), [`CAMERA_WIDTH`] x [`CAMERA_HEIGHT`], draw the table, the
//! object (red) and the robot keypoints (green open, blue closed), so the videos show the
//! demonstration.

use std::collections::BTreeMap;
use std::path::Path;

use feelforce_geometry::retarget::{default_keypoint_offsets, keypoints_from_pose};
use feelforce_lerobot::{DatasetWriter, EpisodeFrames, EpisodeVideo, Feature};
use feelforce_schemas::{Header, Image, ImageEncoding};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// Width of the synthetic camera frames.
pub const CAMERA_WIDTH: u32 = 96;
/// Height of the synthetic camera frames.
pub const CAMERA_HEIGHT: u32 = 72;
/// The synthetic cameras.
pub const CAMERAS: [&str; 2] = ["top", "side"];

/// A frame of camera `view` (0 top, 1 side) with the object and the keypoints.
fn render(
    view: usize,
    object: &Vector3<f64>,
    keypoints: &[Point3<f64>],
    closed: bool,
    stamp_ns: i64,
) -> Image {
    let (w, h) = (CAMERA_WIDTH as i64, CAMERA_HEIGHT as i64);
    // table grey, the far half a little darker so the frame is not flat
    let mut data = vec![0u8; (w * h * 3) as usize];
    for y in 0..h {
        for x in 0..w {
            let g = if y < h / 2 { 150 } else { 170 } as u8;
            let i = ((y * w + x) * 3) as usize;
            data[i..i + 3].copy_from_slice(&[g, g, g]);
        }
    }
    // metres -> pixels: x (0.2..0.7 m) across, then y (-0.3..0.3 m) or z (0..0.6 m) down
    let to_px = |p: &Vector3<f64>| -> (i64, i64) {
        let u = (p.x - 0.2) / 0.5 * w as f64;
        let v = if view == 0 {
            (p.y + 0.3) / 0.6
        } else {
            1.0 - p.z / 0.6
        } * h as f64;
        (u.round() as i64, v.round() as i64)
    };
    let mut disc = |c: (i64, i64), r: i64, bgr: [u8; 3]| {
        for y in (c.1 - r).max(0)..(c.1 + r + 1).min(h) {
            for x in (c.0 - r).max(0)..(c.0 + r + 1).min(w) {
                if (x - c.0).pow(2) + (y - c.1).pow(2) <= r * r {
                    let i = ((y * w + x) * 3) as usize;
                    data[i..i + 3].copy_from_slice(&bgr);
                }
            }
        }
    };
    disc(to_px(object), 4, [40, 40, 220]);
    let colour = if closed { [220, 80, 40] } else { [60, 200, 60] };
    for k in keypoints {
        disc(to_px(&k.coords), 1, colour);
    }
    Image {
        header: Header::new(stamp_ns, CAMERAS[view]),
        encoding: ImageEncoding::Bgr8,
        width: CAMERA_WIDTH,
        height: CAMERA_HEIGHT,
        data: data.into(),
    }
}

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

/// The feature layout of feelforce datasets (see [`feelforce_lerobot::ftf_features`]) and the
/// two synthetic cameras.
pub fn features(robot_points: usize, object_points: usize) -> Vec<(String, Feature)> {
    let mut f = feelforce_lerobot::ftf_features(robot_points, object_points);
    for c in CAMERAS {
        f.push((
            feelforce_lerobot::episode::camera_key(c),
            Feature::video(CAMERA_WIDTH, CAMERA_HEIGHT),
        ));
    }
    f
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
    )?
    .with_card(feelforce_lerobot::CardOptions {
        description: "Synthetic reach-and-grasp demonstrations written by `feelforce example-dataset` (no real robot or human data): the end effector moves to a random object, closes the gripper, presses with a force set by the object's height and lifts it. Two synthetic cameras (top, side) draw the object and the robot keypoints.".into(),
        ..Default::default()
    });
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
        let mut views: [Vec<Image>; 2] = Default::default();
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
            let stamp = (t as f64 / spec.fps.max(1) as f64 * 1e9) as i64;
            for (v, frames) in views.iter_mut().enumerate() {
                frames.push(render(v, &obj_now, &kp, closed, stamp));
            }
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
        let mut ep = EpisodeFrames {
            len: spec.frames,
            task: spec.task.clone(),
            features: f,
            videos: CAMERAS
                .iter()
                .zip(views)
                .map(|(c, v)| {
                    (
                        feelforce_lerobot::episode::camera_key(c),
                        EpisodeVideo::Images(v),
                    )
                })
                .collect(),
        };
        feelforce_lerobot::add_state_action(&mut ep)?;
        w.add_episode(&ep)?;
        total += spec.frames;
    }
    w.finish()?;
    Ok(total)
}
