//! The physics: the Panda follows an end-effector target (a mocap body welded to the hand; the
//! arm's joints are a passive, gravity-compensated chain, as under Cartesian impedance control),
//! the hand's actuator opens, closes or squeezes with a force, and the left fingertip pad
//! reports its contact force. Cameras render offscreen (EGL, Mesa's software renderer).

use mujoco_rs::prelude::*;
use mujoco_rs::renderer::MjRenderer;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

use crate::scene::{PandaAssets, SceneSpec, build_mjcf};
use crate::{Result, SimError};

/// The Panda's usual home configuration (joints 1-7, radians).
pub const HOME_Q: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
/// The hand's fingers open 0.04 m each: the widest opening.
pub const MAX_WIDTH_M: f64 = 0.08;
/// TCP offset along the hand's z axis (the hand model's `TCP` site).
const TCP_Z_M: f64 = 0.1034;
// The hand actuator: force = GAIN * ctrl - STIFF * length - DAMP * velocity on the tendon
// (the mean finger opening); ctrl in [0, 1].
const GAIN: f64 = 24.0;
const STIFF: f64 = 600.0;
const DAMP: f64 = 50.0;
/// Lowest hand control: -6 * 24 = -144 N on the tendon, past the 140 N force limit.
pub(crate) const MIN_CTRL: f64 = -6.0;

/// What the hand is asked to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HandCommand {
    /// Go to this opening (metres between the fingers).
    Width(f64),
    /// Close and press each finger on what is between them with this force (N, at most 70).
    Squeeze(f64),
}

/// The simulator.
pub struct Sim {
    data: MjData<std::sync::Arc<MjModel>>,
    model: std::sync::Arc<MjModel>,
    renderer: Option<MjRenderer>,
    image_px: (u32, u32),
    cameras: Vec<(String, usize)>,
    hand_body: usize,
    tcp_site: usize,
    finger_q: [usize; 2],
    finger_pad: usize,
    hand_act: usize,
    tendon: usize,
    hand: HandCommand,
}

fn quat_of(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

impl Sim {
    /// Builds the scene from the Panda model files and puts the arm at home, the hand open.
    pub fn new(assets: &PandaAssets, spec: &SceneSpec) -> Result<Self> {
        let xml = build_mjcf(assets, spec)?;
        Self::from_xml(&xml, spec)
    }

    /// [`Sim::new`] from MJCF text (what [`build_mjcf`] writes).
    pub fn from_xml(xml: &str, spec: &SceneSpec) -> Result<Self> {
        let model = std::sync::Arc::new(
            MjModel::from_xml_string(xml).map_err(|e| SimError::Model(e.to_string()))?,
        );
        let id = |what: &str, found: Option<usize>| {
            found.ok_or_else(|| SimError::Model(format!("the scene has no {what}")))
        };
        let hand_body = id("body panda_hand", model.body("panda_hand").map(|b| b.id))?;
        let tcp_site = id("site TCP", model.site("TCP").map(|s| s.id))?;
        let finger_pad = id(
            "geom panda_leftfinger_collision",
            model.geom("panda_leftfinger_collision").map(|g| g.id),
        )?;
        let hand_act = id(
            "actuator panda_hand_actuator",
            model.actuator("panda_hand_actuator").map(|a| a.id),
        )?;
        let tendon = id("tendon split", model.tendon("split").map(|t| t.id))?;
        let qadr = |j: &str| -> Result<usize> {
            let jid = id(&format!("joint {j}"), model.joint(j).map(|j| j.id))?;
            Ok(model.jnt_qposadr()[jid] as usize)
        };
        let finger_q = [qadr("panda_finger_joint1")?, qadr("panda_finger_joint2")?];
        let mut cameras = Vec::new();
        for c in &spec.cameras {
            cameras.push((
                c.name.clone(),
                id(
                    &format!("camera {}", c.name),
                    model.camera(&c.name).map(|c| c.id),
                )?,
            ));
        }
        let mut data = MjData::new(model.clone());
        for (i, q) in HOME_Q.iter().enumerate() {
            let a = qadr(&format!("panda_joint{}", i + 1))?;
            data.qpos_mut()[a] = *q;
        }
        data.qpos_mut()[finger_q[0]] = MAX_WIDTH_M / 2.0;
        data.qpos_mut()[finger_q[1]] = MAX_WIDTH_M / 2.0;
        data.forward();
        let mut sim = Self {
            data,
            model,
            renderer: None,
            image_px: spec.image_px,
            cameras,
            hand_body,
            tcp_site,
            finger_q,
            finger_pad,
            hand_act,
            tendon,
            hand: HandCommand::Width(MAX_WIDTH_M),
        };
        // the target where the hand is: nothing moves until told
        let tcp = sim.tcp_pose();
        sim.set_tcp_target(&tcp);
        Ok(sim)
    }

    /// Simulated time, seconds.
    pub fn time_s(&self) -> f64 {
        self.data.time()
    }

    /// The physics time step, seconds.
    pub fn timestep_s(&self) -> f64 {
        self.model.opt().timestep
    }

    /// The TCP (between the fingertips) in the world frame.
    pub fn tcp_pose(&self) -> Isometry3<f64> {
        let p = self.data.site_xpos()[self.tcp_site];
        let m = self.data.site_xmat()[self.tcp_site];
        let r = nalgebra::Matrix3::from_row_slice(&m);
        let q =
            UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(r));
        Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), q)
    }

    /// Moves the hand's target so the TCP goes to `world_from_tcp`.
    pub fn set_tcp_target(&mut self, world_from_tcp: &Isometry3<f64>) {
        let hand = world_from_tcp * Isometry3::translation(0.0, 0.0, -TCP_Z_M);
        let t = hand.translation.vector;
        let q = hand.rotation.into_inner();
        self.data.mocap_pos_mut()[0] = [t.x, t.y, t.z];
        self.data.mocap_quat_mut()[0] = [q.w, q.i, q.j, q.k];
    }

    /// The hand's next command.
    pub fn set_hand(&mut self, cmd: HandCommand) {
        self.hand = cmd;
    }

    /// Opening between the fingers, metres.
    pub fn gripper_width_m(&self) -> f64 {
        let q = self.data.qpos();
        q[self.finger_q[0]] + q[self.finger_q[1]]
    }

    /// Normal contact force on the left fingertip pad, newtons (what an AnySkin there feels).
    pub fn fingertip_force_n(&self) -> f64 {
        let pad = self.finger_pad as i32;
        let mut f = 0.0;
        for (i, c) in self.data.contact().iter().enumerate() {
            if c.geom1 == pad || c.geom2 == pad {
                f += self.data.contact_force(i)[0].abs();
            }
        }
        f
    }

    /// Position of a body (an object), world frame.
    pub fn body_position(&self, name: &str) -> Result<Vector3<f64>> {
        let b = self
            .model
            .body(name)
            .ok_or_else(|| SimError::Model(format!("no body {name:?}")))?;
        Ok(Vector3::from(self.data.xpos()[b.id]))
    }

    /// The hand body's orientation, world frame.
    pub fn hand_rotation(&self) -> UnitQuaternion<f64> {
        quat_of(self.data.xquat()[self.hand_body])
    }

    fn apply_hand(&mut self) {
        let ctrl = match self.hand {
            HandCommand::Width(w) => (w.clamp(0.0, MAX_WIDTH_M) / MAX_WIDTH_M).clamp(0.0, 1.0),
            HandCommand::Squeeze(f) => {
                // the tendon carries both fingers (coefficients 0.5): twice the finger force
                let len = self.data.ten_length()[self.tendon];
                let vel = self.data.ten_velocity()[self.tendon];
                let tendon_n = 2.0 * f.clamp(0.0, 70.0);
                ((STIFF * len + DAMP * vel - tendon_n) / GAIN).clamp(MIN_CTRL, 1.0)
            }
        };
        self.data.ctrl_mut()[self.hand_act] = ctrl;
    }

    /// Advances the physics by `seconds` (whole steps).
    pub fn advance(&mut self, seconds: f64) {
        let n = (seconds / self.timestep_s()).round().max(1.0) as usize;
        for _ in 0..n {
            self.apply_hand();
            self.data.step();
        }
    }

    /// The camera names.
    pub fn camera_names(&self) -> Vec<String> {
        self.cameras.iter().map(|(n, _)| n.clone()).collect()
    }

    /// Renders a camera: RGB rows top first, `width * height * 3` bytes.
    pub fn render(&mut self, camera: &str) -> Result<Vec<u8>> {
        let id = self
            .cameras
            .iter()
            .find(|(n, _)| n == camera)
            .map(|(_, i)| *i)
            .ok_or_else(|| {
                SimError::Model(format!(
                    "no camera {camera:?} (cameras: {:?})",
                    self.camera_names()
                ))
            })?;
        if self.renderer.is_none() {
            let (w, h) = self.image_px;
            let r = MjRenderer::builder()
                .width(w)
                .height(h)
                .build(&self.model)
                .map_err(|e| SimError::Render(format!("{e:?}")))?;
            self.renderer = Some(r);
        }
        let r = self.renderer.as_mut().expect("renderer");
        r.set_camera(MjvCamera::new_fixed(id));
        r.sync_data(&mut self.data)
            .map_err(|e| SimError::Render(format!("{e:?}")))?;
        r.render().map_err(|e| SimError::Render(format!("{e:?}")))?;
        r.rgb_flat()
            .map(<[u8]>::to_vec)
            .ok_or_else(|| SimError::Render("the renderer gave no RGB buffer".into()))
    }
}
