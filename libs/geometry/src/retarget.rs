//! Human-to-robot retargeting (paper: "Human-to-Robot Embodiment Transfer") and its inverse.
//!
//! From the triangulated hand keypoints of frame `t`:
//! * position: the midpoint of the index and thumb tips (paper), or the closest pair of
//!   {index DIP, index tip} x {thumb IP, thumb tip} (the authors' code), shifted by
//!   `tool_offset_m` in the end-effector frame (the code's -0.127 m along z by default);
//! * orientation: `R_t = Kabsch(P_h^0 -> P_h^t) * R_0`, with `R_0` the robot's reset orientation
//!   (rotation vector [pi, 0, 0]);
//! * gripper: closed when the index-thumb tip distance is below 7 cm (paper; the authors' code
//!   uses 9 cm), plus the continuous distance for the continuous-gripper baseline;
//! * robot keypoints: `base_from_ee * offset_i` for the configured rigid offsets.
//!
//! The inverse, used at deployment, fits `base_from_ee` to predicted keypoints by a rigid fit.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::rotation::{kabsch, rigid_fit};
use crate::{GeometryError, Result};

/// The layout of a hand keypoint array.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HandLayout {
    /// MediaPipe's 21 landmarks: 0 wrist, 1-4 thumb CMC..tip, 5-8 index MCP..tip, 9-20 others.
    Mediapipe21,
    /// The authors' 9-point subset, in their order: wrist, index MCP, PIP, DIP, tip,
    /// thumb CMC, MCP, IP, tip (MediaPipe ids 0, 5, 6, 7, 8, 1, 2, 3, 4).
    Ftf9,
}

/// MediaPipe ids of the 9-point subset, in its order.
pub const FTF9_FROM_MEDIAPIPE: [usize; 9] = [0, 5, 6, 7, 8, 1, 2, 3, 4];

impl HandLayout {
    /// Number of points.
    pub fn len(self) -> usize {
        match self {
            Self::Mediapipe21 => 21,
            Self::Ftf9 => 9,
        }
    }

    /// Always false (a layout has points); for clippy's `len_without_is_empty`.
    pub fn is_empty(self) -> bool {
        false
    }

    /// Parses a `point_set` name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "mediapipe21" => Some(Self::Mediapipe21),
            "ftf9" => Some(Self::Ftf9),
            _ => None,
        }
    }

    /// The `point_set` name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Mediapipe21 => "mediapipe21",
            Self::Ftf9 => "ftf9",
        }
    }

    /// Index of a MediaPipe landmark id in this layout (`None` if the layout lacks it).
    pub fn index_of(self, mediapipe_id: usize) -> Option<usize> {
        match self {
            Self::Mediapipe21 => (mediapipe_id < 21).then_some(mediapipe_id),
            Self::Ftf9 => FTF9_FROM_MEDIAPIPE.iter().position(|&m| m == mediapipe_id),
        }
    }
}

const THUMB_IP: usize = 3;
const THUMB_TIP: usize = 4;
const INDEX_DIP: usize = 7;
const INDEX_TIP: usize = 8;

/// How the gripper position is taken from the hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GripperPoint {
    /// Midpoint of index tip and thumb tip (paper).
    Midpoint,
    /// Midpoint of the closest pair of {index DIP, tip} x {thumb IP, tip} (authors' code).
    ClosestPair,
}

/// Retargeting parameters; `Default` is the paper's (code values documented per field).
#[derive(Debug, Clone, PartialEq)]
pub struct RetargetConfig {
    /// Gripper position rule (paper: midpoint).
    pub gripper_point: GripperPoint,
    /// Closed below this index-thumb tip distance, metres (paper 0.07; code 0.09).
    pub close_threshold_m: f64,
    /// Robot reset orientation `R_0` as a rotation vector (code: [pi, 0, 0]).
    pub r0_rotvec: Vector3<f64>,
    /// Offset from the gripper point to the end-effector origin, in the end-effector frame
    /// (code: [0, 0, -0.127]).
    pub tool_offset_m: Vector3<f64>,
    /// Robot keypoints as offsets in the end-effector frame; the first is the wrist.
    pub keypoint_offsets_m: Vec<Vector3<f64>>,
    /// Largest continuous gripper opening, metres (Franka Hand: 0.08).
    pub max_width_m: f64,
    /// The index-thumb tip distance read as a closed gripper, metres (the authors rescale the
    /// human's distance to the gripper's range: the tips' keypoints sit inside the fingers, so
    /// touching pads are two finger half-widths apart). Default 0: the distance as it is.
    pub width_closed_m: f64,
    /// The tip distance read as the gripper fully open (`max_width_m`), metres. Default 0.08:
    /// with `width_closed_m` 0, the distance as it is.
    pub width_open_m: f64,
}

/// The authors' robot keypoints: wrist, then fingers and the gripper body.
pub fn default_keypoint_offsets() -> Vec<Vector3<f64>> {
    vec![
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.0, 0.04, 0.16),
        Vector3::new(0.0, -0.04, 0.16),
        Vector3::new(0.0, 0.0, 0.08),
        Vector3::new(0.0, 0.05, 0.08),
        Vector3::new(0.0, -0.05, 0.08),
        Vector3::new(0.0, 0.0, 0.04),
        Vector3::new(0.0, 0.05, 0.04),
        Vector3::new(0.0, -0.05, 0.04),
    ]
}

impl Default for RetargetConfig {
    fn default() -> Self {
        Self {
            gripper_point: GripperPoint::Midpoint,
            close_threshold_m: 0.07,
            r0_rotvec: Vector3::new(std::f64::consts::PI, 0.0, 0.0),
            tool_offset_m: Vector3::new(0.0, 0.0, -0.127),
            keypoint_offsets_m: default_keypoint_offsets(),
            max_width_m: 0.08,
            width_closed_m: 0.0,
            width_open_m: 0.08,
        }
    }
}

impl RetargetConfig {
    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        if !(self.close_threshold_m > 0.0 && self.close_threshold_m.is_finite()) {
            return Err(GeometryError::Config(format!(
                "close threshold must be > 0 m, got {}",
                self.close_threshold_m
            )));
        }
        if !(self.width_closed_m >= 0.0
            && self.width_open_m.is_finite()
            && self.width_open_m > self.width_closed_m
            && self.max_width_m > 0.0
            && self.max_width_m.is_finite())
        {
            return Err(GeometryError::Config(format!(
                "gripper width map: closed at {} m, open at {} m, gripper range {} m (need 0 <= closed < open, range > 0)",
                self.width_closed_m, self.width_open_m, self.max_width_m
            )));
        }
        if self.keypoint_offsets_m.is_empty() {
            return Err(GeometryError::Config(
                "at least one robot keypoint offset is needed".into(),
            ));
        }
        let all = self
            .keypoint_offsets_m
            .iter()
            .chain([&self.r0_rotvec, &self.tool_offset_m]);
        if all.flat_map(|v| v.iter()).any(|v| !v.is_finite()) {
            return Err(GeometryError::NonFinite("retargeting configuration"));
        }
        Ok(())
    }
}

impl RetargetConfig {
    /// The gripper opening for an index-thumb tip distance: `[width_closed_m, width_open_m]`
    /// mapped linearly onto `[0, max_width_m]`, clamped.
    pub fn gripper_width_m(&self, distance_m: f64) -> f64 {
        let share = (distance_m - self.width_closed_m) / (self.width_open_m - self.width_closed_m);
        (share * self.max_width_m).clamp(0.0, self.max_width_m)
    }
}

/// The robot state derived from one hand frame.
#[derive(Debug, Clone, PartialEq)]
pub struct RetargetedState {
    /// End-effector pose.
    pub base_from_ee: Isometry3<f64>,
    /// Binary gripper (true = closed).
    pub gripper_closed: bool,
    /// Index-thumb tip distance clamped to the gripper range, metres.
    pub gripper_width_m: f64,
    /// Robot keypoints in the base frame.
    pub keypoints: Vec<Point3<f64>>,
}

/// Stateful retargeter: remembers the first frame's hand points.
#[derive(Debug, Clone)]
pub struct Retargeter {
    cfg: RetargetConfig,
    layout: HandLayout,
    r0: UnitQuaternion<f64>,
    frame0: Option<Vec<Option<Point3<f64>>>>,
}

fn finite(p: &Point3<f64>) -> bool {
    p.coords.iter().all(|v| v.is_finite())
}

impl Retargeter {
    /// A retargeter for hands in `layout`.
    pub fn new(cfg: RetargetConfig, layout: HandLayout) -> Result<Self> {
        cfg.validate()?;
        Ok(Self {
            r0: UnitQuaternion::from_scaled_axis(cfg.r0_rotvec),
            cfg,
            layout,
            frame0: None,
        })
    }

    /// Forgets the reference frame (a new demonstration starts).
    pub fn reset(&mut self) {
        self.frame0 = None;
    }

    fn get(&self, hand: &[Option<Point3<f64>>], mediapipe_id: usize) -> Option<Point3<f64>> {
        let i = self.layout.index_of(mediapipe_id)?;
        hand.get(i).copied().flatten().filter(finite)
    }

    /// Retargets one frame. `hand[i]` is `None` where point `i` was not triangulated.
    ///
    /// The first frame with enough valid points becomes the orientation reference. Errors when
    /// the tips are missing or fewer than 3 non-collinear points are valid in both this frame
    /// and the reference: the caller marks the frame missing (gap filling happens offline).
    pub fn retarget(&mut self, hand: &[Option<Point3<f64>>]) -> Result<RetargetedState> {
        if hand.len() != self.layout.len() {
            return Err(GeometryError::SizeMismatch(hand.len(), self.layout.len()));
        }
        let (Some(it), Some(tt)) = (self.get(hand, INDEX_TIP), self.get(hand, THUMB_TIP)) else {
            return Err(GeometryError::DegeneratePoints(
                "index or thumb tip missing in this frame".into(),
            ));
        };
        let frame0 = match &self.frame0 {
            Some(f) => f.clone(),
            None => {
                let valid: Vec<_> = hand
                    .iter()
                    .flatten()
                    .filter(|p| finite(p))
                    .copied()
                    .collect();
                // Validate the reference can define a rotation before adopting it.
                kabsch(&valid, &valid)?;
                self.frame0 = Some(hand.to_vec());
                hand.to_vec()
            }
        };
        let (a, b): (Vec<_>, Vec<_>) = frame0
            .iter()
            .zip(hand)
            .filter_map(|(p0, pt)| match (p0, pt) {
                (Some(p0), Some(pt)) if finite(p0) && finite(pt) => Some((*p0, *pt)),
                _ => None,
            })
            .unzip();
        let delta = kabsch(&a, &b)?;
        let rotation = UnitQuaternion::from_rotation_matrix(&delta) * self.r0;

        let grip = match self.cfg.gripper_point {
            GripperPoint::Midpoint => nalgebra::center(&it, &tt),
            GripperPoint::ClosestPair => {
                let index = [self.get(hand, INDEX_DIP), Some(it)];
                let thumb = [self.get(hand, THUMB_IP), Some(tt)];
                let mut best = (f64::INFINITY, nalgebra::center(&it, &tt));
                for i in index.iter().flatten() {
                    for t in thumb.iter().flatten() {
                        let d = (i - t).norm();
                        if d < best.0 {
                            best = (d, nalgebra::center(i, t));
                        }
                    }
                }
                best.1
            }
        };
        let position = grip + rotation * self.cfg.tool_offset_m;
        let base_from_ee = Isometry3::from_parts(Translation3::from(position.coords), rotation);
        let distance = (it - tt).norm();
        Ok(RetargetedState {
            keypoints: keypoints_from_pose(&base_from_ee, &self.cfg.keypoint_offsets_m),
            base_from_ee,
            gripper_closed: distance < self.cfg.close_threshold_m,
            gripper_width_m: self.cfg.gripper_width_m(distance),
        })
    }
}

/// Robot keypoints of a pose: `base_from_ee * offset_i`.
pub fn keypoints_from_pose(
    base_from_ee: &Isometry3<f64>,
    offsets: &[Vector3<f64>],
) -> Vec<Point3<f64>> {
    offsets
        .iter()
        .map(|o| base_from_ee * Point3::from(*o))
        .collect()
}

/// The inverse at deployment: the pose whose keypoints best match `predicted` (rigid fit).
pub fn pose_from_keypoints(
    predicted: &[Point3<f64>],
    offsets: &[Vector3<f64>],
) -> Result<Isometry3<f64>> {
    let model: Vec<Point3<f64>> = offsets.iter().map(|o| Point3::from(*o)).collect();
    rigid_fit(&model, predicted)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A plausible hand in MediaPipe layout, moved by `pose`, with tips `gap` apart.
    fn hand(pose: &Isometry3<f64>, gap: f64) -> Vec<Option<Point3<f64>>> {
        let mut pts = vec![Point3::origin(); 21];
        pts[0] = Point3::new(0.0, 0.0, 0.0);
        for (k, i) in (1..=4).enumerate() {
            pts[i] = Point3::new(0.02 + 0.015 * k as f64, -0.02 - 0.01 * k as f64, 0.01);
        }
        for (k, i) in (5..=8).enumerate() {
            pts[i] = Point3::new(0.03 + 0.02 * k as f64, 0.01, 0.0);
        }
        for (f, base) in [(9usize, 0.0), (13, -0.015), (17, -0.03)] {
            for k in 0..4 {
                pts[f + k] = Point3::new(0.03 + 0.018 * k as f64, base + 0.03, -0.005 * k as f64);
            }
        }
        // Put the thumb tip `gap` from the index tip.
        pts[4] = pts[8] + Vector3::new(0.0, -gap, 0.0);
        pts.into_iter().map(|p| Some(pose * p)).collect()
    }

    fn ftf9(h: &[Option<Point3<f64>>]) -> Vec<Option<Point3<f64>>> {
        FTF9_FROM_MEDIAPIPE.iter().map(|&i| h[i]).collect()
    }

    #[test]
    fn first_frame_gives_the_reset_orientation_and_the_tip_midpoint() {
        let mut r = Retargeter::new(RetargetConfig::default(), HandLayout::Mediapipe21).unwrap();
        let h = hand(&Isometry3::translation(0.4, 0.0, 0.2), 0.05);
        let s = r.retarget(&h).unwrap();
        let r0 = UnitQuaternion::from_scaled_axis(Vector3::new(std::f64::consts::PI, 0.0, 0.0));
        assert!(s.base_from_ee.rotation.angle_to(&r0) < 1e-9);
        let mid = nalgebra::center(&h[8].unwrap(), &h[4].unwrap());
        let expected = mid + r0 * Vector3::new(0.0, 0.0, -0.127);
        assert!((s.base_from_ee.translation.vector - expected.coords).norm() < 1e-12);
        assert!(s.gripper_closed, "5 cm < 7 cm");
        assert_eq!(s.keypoints.len(), 9);
    }

    proptest! {
        /// A hand rotated by Delta R gives R_t = Delta R * R_0, in both layouts.
        #[test]
        fn hand_rotation_carries_over_to_the_end_effector(
            rv in prop::array::uniform3(-1.5f64..1.5), t in prop::array::uniform3(-0.2f64..0.2)
        ) {
            let start = Isometry3::translation(0.45, 0.0, 0.15);
            let delta = Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]),
                UnitQuaternion::from_scaled_axis(Vector3::new(rv[0], rv[1], rv[2])));
            for layout in [HandLayout::Mediapipe21, HandLayout::Ftf9] {
                let mut r = Retargeter::new(RetargetConfig::default(), layout).unwrap();
                let pick = |h: Vec<Option<Point3<f64>>>| if layout == HandLayout::Ftf9 { ftf9(&h) } else { h };
                r.retarget(&pick(hand(&start, 0.1))).unwrap();
                let moved = Isometry3::from_parts(start.translation, UnitQuaternion::identity());
                let moved = delta * moved;
                let s = r.retarget(&pick(hand(&moved, 0.1))).unwrap();
                let expected = delta.rotation * r.r0;
                prop_assert!(s.base_from_ee.rotation.angle_to(&expected) < 1e-9);
                prop_assert!(!s.gripper_closed);
            }
        }

        /// pose -> keypoints -> pose is the identity.
        #[test]
        fn pose_keypoints_pose_roundtrips(rv in prop::array::uniform3(-3.0f64..3.0), t in prop::array::uniform3(-1.0f64..1.0)) {
            let pose = Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]),
                UnitQuaternion::from_scaled_axis(Vector3::new(rv[0], rv[1], rv[2])));
            let offsets = default_keypoint_offsets();
            let back = pose_from_keypoints(&keypoints_from_pose(&pose, &offsets), &offsets).unwrap();
            prop_assert!(back.rotation.angle_to(&pose.rotation) < 1e-9);
            prop_assert!((back.translation.vector - pose.translation.vector).norm() < 1e-9);
        }
    }

    #[test]
    fn threshold_is_configurable_paper_7cm_code_9cm() {
        let h = hand(&Isometry3::translation(0.4, 0.0, 0.2), 0.08);
        let mut paper =
            Retargeter::new(RetargetConfig::default(), HandLayout::Mediapipe21).unwrap();
        assert!(!paper.retarget(&h).unwrap().gripper_closed);
        let code = RetargetConfig {
            close_threshold_m: 0.09,
            ..Default::default()
        };
        let mut code = Retargeter::new(code, HandLayout::Mediapipe21).unwrap();
        let s = code.retarget(&h).unwrap();
        assert!(s.gripper_closed);
        assert!((s.gripper_width_m - 0.08).abs() < 1e-12);
        // the authors' rescaling: the human's range onto the gripper's
        let scaled = RetargetConfig {
            width_closed_m: 0.016,
            width_open_m: 0.116,
            ..RetargetConfig::default()
        };
        assert_eq!(scaled.gripper_width_m(0.016), 0.0);
        assert_eq!(scaled.gripper_width_m(0.01), 0.0);
        assert!((scaled.gripper_width_m(0.066) - 0.04).abs() < 1e-12);
        assert_eq!(scaled.gripper_width_m(0.2), 0.08);
        assert_eq!(RetargetConfig::default().gripper_width_m(0.05), 0.05);
        for (c, o) in [(0.05, 0.05), (-0.01, 0.1), (0.0, f64::NAN)] {
            let bad = RetargetConfig {
                width_closed_m: c,
                width_open_m: o,
                ..RetargetConfig::default()
            };
            assert!(
                bad.validate()
                    .unwrap_err()
                    .to_string()
                    .contains("width map")
            );
        }
    }

    #[test]
    fn closest_pair_uses_the_nearest_joints() {
        let mut h = hand(&Isometry3::identity(), 0.1);
        // Bring the index DIP next to the thumb IP: that pair is now the closest.
        h[7] = Some(Point3::new(0.5, 0.5, 0.5));
        h[3] = Some(Point3::new(0.5, 0.51, 0.5));
        let cfg = RetargetConfig {
            gripper_point: GripperPoint::ClosestPair,
            tool_offset_m: Vector3::zeros(),
            ..Default::default()
        };
        let mut r = Retargeter::new(cfg, HandLayout::Mediapipe21).unwrap();
        let s = r.retarget(&h).unwrap();
        assert!((s.base_from_ee.translation.vector - Vector3::new(0.5, 0.505, 0.5)).norm() < 1e-12);
    }

    #[test]
    fn missing_tips_or_too_few_points_are_errors_not_nan() {
        let mut r = Retargeter::new(RetargetConfig::default(), HandLayout::Mediapipe21).unwrap();
        let mut h = hand(&Isometry3::identity(), 0.05);
        h[8] = None;
        assert!(r.retarget(&h).is_err());
        let mut sparse = vec![None; 21];
        sparse[8] = Some(Point3::new(0.0, 0.0, 0.0));
        sparse[4] = Some(Point3::new(0.01, 0.0, 0.0));
        assert!(r.retarget(&sparse).is_err());
        let mut nan = hand(&Isometry3::identity(), 0.05);
        nan[4] = Some(Point3::new(f64::NAN, 0.0, 0.0));
        assert!(r.retarget(&nan).is_err());
        assert!(r.retarget(&nan[..9]).is_err());
    }
}
