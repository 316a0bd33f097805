//! What the sensors of a simulated demonstration see, without rendering: the cameras as a
//! feelforce calibration (robot base frame), the synthetic human hand's 9 keypoints (the
//! authors' MediaPipe subset), and 2D projections with detector-like noise and dropouts.

use feelforce_geometry::{Calibration, PinholeCamera, base_from_camera_looking_at};
use feelforce_schemas::{Header, Keypoint2d, Keypoints2d};
use nalgebra::{Isometry3, Matrix3, Point3, Translation3, Vector3};

use crate::scene::{HUMAN_FINGER_RADIUS_M, SceneSpec};
use crate::sim::Sim;
use crate::tasks::Rng;
use crate::{Result, SimError};

/// The robot base in the world frame (the base sits on the table, axes as the world's).
pub fn world_from_base(spec: &SceneSpec) -> Isometry3<f64> {
    let b = spec.base_m;
    Isometry3::from_parts(Translation3::new(b[0], b[1], b[2]), Default::default())
}

/// The scene's cameras as a calibration in the robot base frame (pinhole, no distortion,
/// square pixels from the vertical field of view; the optical frame looks where MuJoCo's
/// camera does).
pub fn calibration(spec: &SceneSpec) -> Result<Calibration> {
    let base_from_world = world_from_base(spec).inverse();
    let (w, h) = spec.image_px;
    let mut cameras = std::collections::BTreeMap::new();
    for c in &spec.cameras {
        let f = (h as f64 / 2.0) / (c.fovy_deg.to_radians() / 2.0).tan();
        let k = Matrix3::new(
            f,
            0.0,
            w as f64 / 2.0,
            0.0,
            f,
            h as f64 / 2.0,
            0.0,
            0.0,
            1.0,
        );
        let eye = base_from_world * Point3::from(c.pos_m);
        let target = base_from_world * Point3::from(c.target_m);
        let pose = base_from_camera_looking_at(eye, target, Vector3::z());
        let cam = PinholeCamera::new(c.name.clone(), w, h, k, &[], pose)
            .map_err(|e| SimError::Model(format!("camera {}: {e}", c.name)))?;
        cameras.insert(c.name.clone(), cam);
    }
    Ok(Calibration {
        frame_id: "base".into(),
        cameras,
    })
}

/// The human hand's keypoints in the authors' order (wrist; index MCP, PIP, DIP, tip; thumb
/// CMC, MCP, IP, tip), world frame: the MPL hand's landmarks where the hand is drawn as the
/// MPL hand ([`SceneSpec::human_hand_mpl`]), else points on the capsule fingers. Either way the
/// tips sit on the finger pads at the hand's origin height, so the midpoint of the tips is the
/// point between the pads (the Panda's TCP).
pub fn human_keypoints(sim: &mut Sim) -> Result<Vec<Point3<f64>>> {
    if sim.human_closure().is_some() {
        let lm = sim.human_landmarks()?;
        return Ok(feelforce_geometry::retarget::FTF9_FROM_MEDIAPIPE
            .iter()
            .map(|&i| lm[i])
            .collect());
    }
    let pose = sim.human_pose()?;
    let [qt, qi] = sim.human_fingers_m()?;
    let r = HUMAN_FINGER_RADIUS_M;
    let (yt, yi) = (r + qt, r + qi);
    let local = [
        Vector3::new(0.03, 0.0, -0.14),               // wrist
        Vector3::new(0.015, 0.03, -0.085),            // index MCP
        Vector3::new(0.008, 0.7 * yi + 0.012, -0.05), // index PIP
        Vector3::new(0.004, yi + 0.006, -0.025),      // index DIP
        Vector3::new(0.0, yi, 0.0),                   // index tip
        Vector3::new(0.02, -0.025, -0.09),            // thumb CMC
        Vector3::new(0.012, -0.6 * yt - 0.02, -0.06), // thumb MCP
        Vector3::new(0.005, -yt - 0.006, -0.028),     // thumb IP
        Vector3::new(0.0, -yt, 0.0),                  // thumb tip
    ];
    Ok(local.iter().map(|v| pose * Point3::from(*v)).collect())
}

/// Projects points (robot base frame) into every camera as [`Keypoints2d`], with Gaussian
/// pixel noise and random dropouts (a detector's misses), seeded.
#[derive(Debug, Clone)]
pub struct Projector {
    calibration: Calibration,
    rng: Rng,
    /// Pixel noise, standard deviation.
    pub noise_px: f64,
    /// Chance that a camera misses the whole set in a frame.
    pub dropout: f64,
}

impl Projector {
    /// A projector for the calibration's cameras.
    pub fn new(calibration: Calibration, noise_px: f64, dropout: f64, seed: u64) -> Self {
        Self {
            calibration,
            rng: Rng::new(seed ^ 0x0B5E_4FE5),
            noise_px,
            dropout,
        }
    }

    /// The calibration.
    pub fn calibration(&self) -> &Calibration {
        &self.calibration
    }

    /// One [`Keypoints2d`] per camera (`frame_id` = the camera) for `points_base`.
    pub fn project(
        &mut self,
        stamp_ns: i64,
        seq: i64,
        point_set: &str,
        points_base: &[Point3<f64>],
    ) -> Vec<Keypoints2d> {
        let mut out = Vec::new();
        for (id, cam) in &self.calibration.cameras {
            let missed = self.rng.uniform() < self.dropout;
            let points = points_base
                .iter()
                .map(|p| match cam.project(p) {
                    Some(px) if !missed => {
                        let u = px.x + self.noise_px * self.rng.gauss();
                        let v = px.y + self.noise_px * self.rng.gauss();
                        let inside = (0.0..cam.width as f64).contains(&u)
                            && (0.0..cam.height as f64).contains(&v);
                        if inside {
                            Keypoint2d {
                                u_px: u,
                                v_px: v,
                                confidence: 0.9,
                                visible: true,
                                interpolated: false,
                            }
                        } else {
                            Keypoint2d::MISSING
                        }
                    }
                    _ => Keypoint2d::MISSING,
                })
                .collect();
            out.push(Keypoints2d {
                header: Header::new(stamp_ns, id.clone()).with_seq(seq),
                point_set: point_set.into(),
                width: cam.width,
                height: cam.height,
                points,
            });
        }
        out
    }
}
