//! The physics: the Panda follows an end-effector target (a mocap body welded to the hand; the
//! arm's joints are a passive, gravity-compensated chain, as under Cartesian impedance control),
//! the hand's actuator opens, closes or squeezes with a force, and the left fingertip pad
//! reports its contact force. Cameras render offscreen (EGL, Mesa's software renderer).

use mujoco_rs::prelude::*;
use std::sync::Arc;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

use crate::gains::{HUMAN_HAND, HandGains, MIN_CTRL, PANDA_HAND};
use crate::render::{Channels, Pose, Renderers};
use crate::scene::{PandaAssets, SceneSpec, build_mjcf, write_mjcf};
use crate::skin::PadForce;
use crate::{Result, SimError};

/// The Panda's usual home configuration (joints 1-7, radians).
pub const HOME_Q: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
/// The hand's fingers open 0.04 m each: the widest opening.
pub const MAX_WIDTH_M: f64 = 0.08;
/// TCP offset along the hand's z axis (the hand model's `TCP` site).
const TCP_Z_M: f64 = 0.1034;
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
    renderers: Option<Renderers>,
    /// Where the render model comes from (built at the first render).
    render_source: RenderSource,
    image_px: (u32, u32),
    cameras: Vec<(String, usize)>,
    hand_body: usize,
    tcp_site: usize,
    finger_q: [usize; 2],
    finger_pad: usize,
    hand_act: usize,
    tendon: usize,
    hand: HandCommand,
    squeeze_from_s: f64,
    /// The most a width command may press each finger with, N (the sink's force limit).
    width_force_cap_n: f64,
    ee_mocap: usize,
    human: Option<Human>,
}

/// The model the cameras draw.
enum RenderSource {
    /// The physics model itself.
    Physics,
    /// The scene's MJCF (no mesh folder) with the assets' meshes simplified to a ratio.
    Simplified {
        xml: String,
        assets: std::path::PathBuf,
        ratio: f32,
    },
}

/// The synthetic human hand's parts (scenes with [`SceneSpec::human_hand`]).
struct Human {
    mocap: usize,
    body: usize,
    slides: [usize; 2],
    thumb_pad: usize,
    act: usize,
    tendon: usize,
    hand: HandCommand,
    squeeze_from_s: f64,
    puppet: Option<Puppet>,
}

/// The MPL hand drawn on the human hand ([`SceneSpec::human_hand_mpl`]).
struct Puppet {
    /// The mount's mocap index.
    mocap: usize,
    /// The human hand's free joint, qpos address.
    free_q: usize,
    /// The pinch's joints: qpos address, dof address, closed angle.
    joints: Vec<(usize, usize, f64)>,
    table: crate::mpl::PinchTable,
    /// The landmarks' bodies and points in them.
    landmarks: Vec<(usize, Vector3<f64>)>,
    /// The closure last posed.
    closure: f64,
    /// The turn about the pinch axis (see [`SceneSpec::human_hand_mpl_tilt_rad`]).
    tilt: UnitQuaternion<f64>,
}

impl Puppet {
    fn new(model: &MjModel, data: &mut MjData<Arc<MjModel>>, tilt_rad: f64) -> Result<Self> {
        let err = |what: String| SimError::Model(format!("the MPL hand on the human hand: {what}"));
        let mount = model
            .body(crate::mpl::MOUNT)
            .ok_or_else(|| err(format!("no body {}", crate::mpl::MOUNT)))?;
        let mocap = usize::try_from(model.body_mocapid()[mount.id])
            .map_err(|_| err("the mount is not a mocap body".into()))?;
        let free = model
            .joint("human_hand_free")
            .ok_or_else(|| err("no joint human_hand_free".into()))?;
        for (name, _) in crate::mpl::PINCH_CLOSED {
            model
                .joint(name)
                .ok_or_else(|| err(format!("no joint {name}")))?;
        }
        // every joint of the hand is posed (the pinch's at their share of the closed angle,
        // the wrist's and the rest at 0): none is left to gravity
        let mut joints = Vec::new();
        for j in 0..model.njnt() as usize {
            let Some(name) = model.id_to_name(MjtObjBase::mjOBJ_JOINT, j) else {
                continue;
            };
            if !name.starts_with("prosthesis/") {
                continue;
            }
            let closed = crate::mpl::PINCH_CLOSED
                .iter()
                .find(|(n, _)| *n == name)
                .map_or(0.0, |(_, q)| *q);
            joints.push((
                model.jnt_qposadr()[j] as usize,
                model.jnt_dofadr()[j] as usize,
                closed,
            ));
        }
        let mut landmarks = Vec::new();
        for (b, p) in crate::mpl::LANDMARKS {
            let body = model.body(b).ok_or_else(|| err(format!("no body {b}")))?;
            landmarks.push((body.id, Vector3::from(p)));
        }
        let mut puppet = Self {
            mocap,
            free_q: model.jnt_qposadr()[free.id] as usize,
            joints,
            table: crate::mpl::PinchTable { rows: vec![] },
            landmarks,
            closure: 0.0,
            // about the pinch frame's y (the tips' line); positive swings the wrist (pinch -z)
            // toward +x
            tilt: UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -tilt_rad),
        };
        // the pinch measured with the mount at the origin: its landmarks are in its frame
        data.mocap_pos_mut()[mocap] = [0.0; 3];
        data.mocap_quat_mut()[mocap] = [1.0, 0.0, 0.0, 0.0];
        let mut rows = Vec::new();
        for k in 0..=PINCH_ROWS {
            let s = k as f64 / PINCH_ROWS as f64;
            puppet.set_closure(data, s);
            data.forward();
            let lm = puppet.landmarks_of(data);
            let frame = crate::mpl::pinch_frame(&lm).ok_or_else(|| {
                err(format!(
                    "no pinch frame at closure {s}: the tips meet, or the wrist is on their line"
                ))
            })?;
            let d = (lm[crate::mpl::INDEX_TIP] - lm[crate::mpl::THUMB_TIP]).norm();
            rows.push((s, d, frame));
        }
        if rows.windows(2).any(|w| w[1].1 > w[0].1 + 1e-9) {
            return Err(err(
                "the tips' distance does not fall as the pinch closes (PINCH_CLOSED)".into(),
            ));
        }
        puppet.table = crate::mpl::PinchTable { rows };
        Ok(puppet)
    }

    fn set_closure(&mut self, data: &mut MjData<Arc<MjModel>>, s: f64) {
        self.closure = s;
        for &(q, v, closed) in &self.joints {
            data.qpos_mut()[q] = closed * s;
            data.qvel_mut()[v] = 0.0;
        }
    }

    fn landmarks_of(&self, data: &MjData<Arc<MjModel>>) -> Vec<nalgebra::Point3<f64>> {
        self.landmarks
            .iter()
            .map(|(b, p)| {
                let t = Vector3::from(data.xpos()[*b]);
                nalgebra::Point3::from(t + quat_of(data.xquat()[*b]) * p)
            })
            .collect()
    }

    /// Puts the MPL hand on the human hand's state in `data.qpos` (the thumb and index tips on
    /// the capsule fingers' tips, the pinch closed to their distance).
    fn pose(&mut self, data: &mut MjData<Arc<MjModel>>, slides: [usize; 2]) {
        let q = data.qpos();
        let f = self.free_q;
        let hand = Isometry3::from_parts(
            Translation3::new(q[f], q[f + 1], q[f + 2]),
            quat_of([q[f + 3], q[f + 4], q[f + 5], q[f + 6]]),
        );
        let (qt, qi) = (q[slides[0]], q[slides[1]]);
        let r = crate::scene::HUMAN_FINGER_RADIUS_M;
        let pinch = hand * Translation3::new(0.0, (qi - qt) / 2.0, 0.0) * self.tilt;
        let (s, mount) = self.table.mount_for(&pinch, 2.0 * r + qt + qi);
        let t = mount.translation.vector;
        let m = mount.rotation.into_inner();
        data.mocap_pos_mut()[self.mocap] = [t.x, t.y, t.z];
        data.mocap_quat_mut()[self.mocap] = [m.w, m.i, m.j, m.k];
        self.set_closure(data, s);
    }
}

/// Rows of the MPL pinch's table (closures from 0 to 1).
const PINCH_ROWS: usize = 40;

/// The Franka Hand's continuous force, newtons (a squeeze's and a width command's ceiling).
pub const MAX_FINGER_FORCE_N: f64 = 70.0;
/// How fast a squeeze builds up, newtons per second per finger.
pub const SQUEEZE_RATE_N_S: f64 = 100.0;

/// The control of one hand actuator for a command.
fn hand_ctrl(cmd: HandCommand, g: HandGains, len: f64, max_width_m: f64, min_ctrl: f64) -> f64 {
    let (gain, stiff) = (g.gain, g.stiffness_n_m);
    match cmd {
        // the tendon's length is half the opening: ctrl = stiffness * width / 2 / gain
        HandCommand::Width(w) => (stiff * w.clamp(0.0, max_width_m) / 2.0 / gain).clamp(0.0, 2.0),
        HandCommand::Squeeze(f) => {
            // the tendon carries both fingers (coefficients 0.5): twice the finger force; the
            // stiffness is cancelled, the damping kept (fingers close at a finite speed)
            let tendon_n = 2.0 * f.clamp(0.0, 70.0);
            ((stiff * len - tendon_n) / gain).clamp(min_ctrl, 2.0)
        }
    }
}

fn quat_of(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

impl Sim {
    /// Builds the scene from the Panda model files and puts the arm at home, the hand open.
    pub fn new(assets: &PandaAssets, spec: &SceneSpec) -> Result<Self> {
        // checked before the physics model is compiled
        let ratio = spec.render_mesh_ratio;
        if !(ratio > 0.0 && ratio <= 1.0) {
            return Err(SimError::Model(format!(
                "render_mesh_ratio {ratio} is outside (0, 1]: the share of mesh triangles drawn"
            )));
        }
        let xml = build_mjcf(assets, spec)?;
        let mut sim = Self::from_xml(&xml, spec)?;
        if ratio < 1.0 {
            sim.render_source = RenderSource::Simplified {
                xml: write_mjcf(assets, spec, None)?,
                assets: assets.dir.clone(),
                ratio,
            };
        }
        Ok(sim)
    }

    /// [`Sim::new`] from MJCF text (what [`build_mjcf`] writes); the cameras draw this model.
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
        let ee_target = id("body ee_target", model.body("ee_target").map(|b| b.id))?;
        let ee_mocap = model.body_mocapid()[ee_target] as usize;
        let mut human = if spec.human_hand {
            let mocap_body = id(
                "body human_target",
                model.body("human_target").map(|b| b.id),
            )?;
            Some(Human {
                mocap: model.body_mocapid()[mocap_body] as usize,
                body: id("body human_hand", model.body("human_hand").map(|b| b.id))?,
                slides: [qadr("human_thumb_slide")?, qadr("human_index_slide")?],
                thumb_pad: id(
                    "geom human_thumb_pad",
                    model.geom("human_thumb_pad").map(|g| g.id),
                )?,
                act: id(
                    "actuator human_hand_actuator",
                    model.actuator("human_hand_actuator").map(|a| a.id),
                )?,
                tendon: id(
                    "tendon human_split",
                    model.tendon("human_split").map(|t| t.id),
                )?,
                hand: HandCommand::Width(crate::scene::HUMAN_MAX_WIDTH_M),
                squeeze_from_s: 0.0,
                puppet: None,
            })
        } else {
            None
        };
        let mut data = MjData::new(model.clone());
        for (i, q) in HOME_Q.iter().enumerate() {
            let a = qadr(&format!("panda_joint{}", i + 1))?;
            data.qpos_mut()[a] = *q;
        }
        data.qpos_mut()[finger_q[0]] = MAX_WIDTH_M / 2.0;
        data.qpos_mut()[finger_q[1]] = MAX_WIDTH_M / 2.0;
        if let Some(h) = &mut human {
            for a in h.slides {
                data.qpos_mut()[a] = crate::scene::HUMAN_MAX_WIDTH_M / 2.0;
            }
            if spec.human_hand_mpl {
                if !spec.human_hand_mpl_tilt_rad.is_finite() {
                    return Err(SimError::Model(format!(
                        "human_hand_mpl_tilt_rad {}: a finite angle",
                        spec.human_hand_mpl_tilt_rad
                    )));
                }
                let mut p = Puppet::new(&model, &mut data, spec.human_hand_mpl_tilt_rad)?;
                p.pose(&mut data, h.slides);
                h.puppet = Some(p);
            }
        }
        data.forward();
        let mut sim = Self {
            data,
            model,
            renderers: None,
            render_source: RenderSource::Physics,
            image_px: spec.image_px,
            cameras,
            hand_body,
            tcp_site,
            finger_q,
            finger_pad,
            hand_act,
            tendon,
            hand: HandCommand::Width(MAX_WIDTH_M),
            squeeze_from_s: 0.0,
            width_force_cap_n: MAX_FINGER_FORCE_N,
            ee_mocap,
            human,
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
        self.data.mocap_pos_mut()[self.ee_mocap] = [t.x, t.y, t.z];
        self.data.mocap_quat_mut()[self.ee_mocap] = [q.w, q.i, q.j, q.k];
    }

    /// A width command presses each finger with at most `force_n` (clamped to 0-70 N) on
    /// what is between them, as a squeeze does: the force limit of every gripper command.
    pub fn set_width_force_cap(&mut self, force_n: f64) {
        self.width_force_cap_n = if force_n.is_finite() {
            force_n.clamp(0.0, MAX_FINGER_FORCE_N)
        } else {
            MAX_FINGER_FORCE_N
        };
    }

    /// The hand's next command. A squeeze builds up at [`SQUEEZE_RATE_N_S`] from the moment
    /// it is first asked for, as a gripper's grasp closes at a finite speed.
    pub fn set_hand(&mut self, cmd: HandCommand) {
        if !matches!(self.hand, HandCommand::Squeeze(_)) || !matches!(cmd, HandCommand::Squeeze(_))
        {
            self.squeeze_from_s = self.data.time();
        }
        self.hand = cmd;
    }

    /// Opening between the fingers, metres.
    pub fn gripper_width_m(&self) -> f64 {
        let q = self.data.qpos();
        q[self.finger_q[0]] + q[self.finger_q[1]]
    }

    /// Normal contact force on the left fingertip pad, newtons (what an AnySkin there feels).
    pub fn fingertip_force_n(&self) -> f64 {
        self.fingertip_pad().normal_n
    }

    /// Normal and shear contact force on the left fingertip pad (the robot's AnySkin).
    pub fn fingertip_pad(&self) -> PadForce {
        self.pad_force(self.finger_pad)
    }

    /// Normal and shear contact force on the human thumb's pad (the glove's AnySkin).
    pub fn thumb_pad(&self) -> Result<PadForce> {
        Ok(self.pad_force(self.human()?.thumb_pad))
    }

    /// Sums of the normal forces and of the tangential force magnitudes of the contacts that
    /// touch geom `pad`, newtons.
    fn pad_force(&self, pad: usize) -> PadForce {
        let pad = pad as i32;
        let mut out = PadForce::default();
        for (i, c) in self.data.contact().iter().enumerate() {
            if c.geom1 == pad || c.geom2 == pad {
                let f = self.data.contact_force(i);
                out.normal_n += f[0].abs();
                out.shear_n += (f[1] * f[1] + f[2] * f[2]).sqrt();
            }
        }
        out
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
        let ramp = |cmd: HandCommand, from_s: f64, now_s: f64| match cmd {
            HandCommand::Squeeze(f) => {
                HandCommand::Squeeze(f.min(SQUEEZE_RATE_N_S * (now_s - from_s).max(0.0)))
            }
            c => c,
        };
        let now = self.data.time();
        let len = self.data.ten_length()[self.tendon];
        let cmd = ramp(self.hand, self.squeeze_from_s, now);
        let mut ctrl = hand_ctrl(cmd, PANDA_HAND, len, MAX_WIDTH_M, MIN_CTRL);
        if matches!(cmd, HandCommand::Width(_)) {
            // a width command presses at most with the cap: the control that would squeeze
            // with it is the lowest allowed
            let capped = HandCommand::Squeeze(self.width_force_cap_n);
            ctrl = ctrl.max(hand_ctrl(capped, PANDA_HAND, len, MAX_WIDTH_M, MIN_CTRL));
        }
        let ctrl = ctrl.min(1.0);
        self.data.ctrl_mut()[self.hand_act] = ctrl;
        if let Some(h) = &self.human {
            let len = self.data.ten_length()[h.tendon];
            let cmd = ramp(h.hand, h.squeeze_from_s, now);
            let ctrl = hand_ctrl(
                cmd,
                HUMAN_HAND,
                len,
                crate::scene::HUMAN_MAX_WIDTH_M,
                MIN_CTRL,
            );
            self.data.ctrl_mut()[h.act] = ctrl;
        }
    }

    /// Advances the physics by `seconds` (whole steps).
    pub fn advance(&mut self, seconds: f64) {
        let n = (seconds / self.timestep_s()).round().max(1.0) as usize;
        for _ in 0..n {
            self.step();
        }
    }

    /// One physics step.
    pub fn step(&mut self) {
        self.apply_hand();
        self.data.step();
        if let Some(h) = &mut self.human
            && let Some(p) = &mut h.puppet
        {
            p.pose(&mut self.data, h.slides);
        }
    }

    /// The MPL hand's 21 landmarks (MediaPipe's order, world frame) where it is drawn on the
    /// human hand now ([`SceneSpec::human_hand_mpl`]): the truth a detector is measured
    /// against. Recomputes the kinematics (the physics goes on from there).
    pub fn human_landmarks(&mut self) -> Result<Vec<nalgebra::Point3<f64>>> {
        let h = self
            .human
            .as_mut()
            .ok_or_else(|| SimError::Model("this scene has no human hand".into()))?;
        let p = h.puppet.as_mut().ok_or_else(|| {
            SimError::Model("the human hand is not drawn as the MPL hand (human_hand_mpl)".into())
        })?;
        p.pose(&mut self.data, h.slides);
        self.data.forward();
        Ok(p.landmarks_of(&self.data))
    }

    /// The MPL pinch's closure last drawn (0 open, 1 closed), if the human hand is drawn as
    /// the MPL hand.
    pub fn human_closure(&self) -> Option<f64> {
        self.human.as_ref()?.puppet.as_ref().map(|p| p.closure)
    }

    /// The MPL pinch's table, if the human hand is drawn as the MPL hand.
    pub fn human_pinch_table(&self) -> Option<&crate::mpl::PinchTable> {
        self.human.as_ref()?.puppet.as_ref().map(|p| &p.table)
    }

    fn human(&self) -> Result<&Human> {
        self.human
            .as_ref()
            .ok_or_else(|| SimError::Model("this scene has no human hand".into()))
    }

    /// Puts the human hand at `world_from_hand` at rest (its free joint, its velocity and its
    /// target: no flight from where the model placed it), the MPL hand posed on it: where a
    /// demonstration starts.
    pub fn place_human(&mut self, world_from_hand: &Isometry3<f64>) -> Result<()> {
        let body = self.human()?.body;
        let j = self.model.body_jntadr()[body];
        if j < 0 {
            return Err(SimError::Model("the human hand has no free joint".into()));
        }
        let dof = self.model.jnt_dofadr()[j as usize] as usize;
        self.set_free_body_pose(crate::scene::HUMAN_HAND, world_from_hand)?;
        self.data.qvel_mut()[dof..dof + 6].fill(0.0);
        self.set_human_target(world_from_hand)?;
        if let Some(h) = &mut self.human
            && let Some(p) = &mut h.puppet
        {
            p.pose(&mut self.data, h.slides);
        }
        self.data.forward();
        Ok(())
    }

    /// Moves the human hand's target (the point between its fingertips, the Panda TCP's axes).
    pub fn set_human_target(&mut self, world_from_hand: &Isometry3<f64>) -> Result<()> {
        let m = self.human()?.mocap;
        let t = world_from_hand.translation.vector;
        let q = world_from_hand.rotation.into_inner();
        self.data.mocap_pos_mut()[m] = [t.x, t.y, t.z];
        self.data.mocap_quat_mut()[m] = [q.w, q.i, q.j, q.k];
        Ok(())
    }

    /// The human hand's next command (width between the finger surfaces, or squeeze).
    pub fn set_human_hand(&mut self, cmd: HandCommand) -> Result<()> {
        self.human()?;
        let now = self.data.time();
        if let Some(h) = self.human.as_mut() {
            if !matches!(h.hand, HandCommand::Squeeze(_)) || !matches!(cmd, HandCommand::Squeeze(_))
            {
                h.squeeze_from_s = now;
            }
            h.hand = cmd;
        }
        Ok(())
    }

    /// The human hand's pose (its frame: origin between the fingertips, z along the fingers).
    pub fn human_pose(&self) -> Result<Isometry3<f64>> {
        let b = self.human()?.body;
        let p = self.data.xpos()[b];
        Ok(Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            quat_of(self.data.xquat()[b]),
        ))
    }

    /// The human fingers' slide positions (thumb, index), metres from closed.
    pub fn human_fingers_m(&self) -> Result<[f64; 2]> {
        let h = self.human()?;
        let q = self.data.qpos();
        Ok([q[h.slides[0]], q[h.slides[1]]])
    }

    /// Normal contact force on the human thumb's pad (the glove's AnySkin), newtons.
    pub fn thumb_force_n(&self) -> Result<f64> {
        let pad = self.human()?.thumb_pad;
        Ok(self.contact_normal_force_n(&[pad], None))
    }

    /// Sum of normal contact forces between geoms in `a` and geoms in `b` (any geom if `None`),
    /// newtons.
    pub fn contact_normal_force_n(&self, a: &[usize], b: Option<&[usize]>) -> f64 {
        let mut f = 0.0;
        for (i, c) in self.data.contact().iter().enumerate() {
            let (g1, g2) = (c.geom1 as usize, c.geom2 as usize);
            let hit = |x: usize, y: usize| a.contains(&x) && b.is_none_or(|b| b.contains(&y));
            if hit(g1, g2) || hit(g2, g1) {
                f += self.data.contact_force(i)[0].abs();
            }
        }
        f
    }

    /// A geom's id by name.
    pub fn geom_id(&self, name: &str) -> Result<usize> {
        self.model
            .geom(name)
            .map(|g| g.id)
            .ok_or_else(|| SimError::Model(format!("no geom {name:?}")))
    }

    /// The geoms of a body (by body name).
    pub fn body_geoms(&self, body: &str) -> Result<Vec<usize>> {
        let b = self
            .model
            .body(body)
            .ok_or_else(|| SimError::Model(format!("no body {body:?}")))?
            .id as i32;
        Ok(self
            .model
            .geom_bodyid()
            .iter()
            .enumerate()
            .filter(|(_, id)| **id == b)
            .map(|(g, _)| g)
            .collect())
    }

    /// The pose of a body, world frame.
    pub fn body_pose(&self, name: &str) -> Result<Isometry3<f64>> {
        let b = self
            .model
            .body(name)
            .ok_or_else(|| SimError::Model(format!("no body {name:?}")))?;
        let p = self.data.xpos()[b.id];
        Ok(Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            quat_of(self.data.xquat()[b.id]),
        ))
    }

    /// Applies a force (newtons, world frame) at a body's centre of mass until changed
    /// (zero to stop): a hand holding, pressing or pushing an object.
    pub fn set_external_force(&mut self, body: &str, force_n: Vector3<f64>) -> Result<()> {
        let b = self
            .model
            .body(body)
            .ok_or_else(|| SimError::Model(format!("no body {body:?}")))?;
        self.data.xfrc_applied_mut()[b.id] = [force_n.x, force_n.y, force_n.z, 0.0, 0.0, 0.0];
        Ok(())
    }

    /// Puts a free body (an object) at a pose, at rest.
    pub fn set_free_body_pose(
        &mut self,
        body: &str,
        world_from_body: &Isometry3<f64>,
    ) -> Result<()> {
        let b = self
            .model
            .body(body)
            .ok_or_else(|| SimError::Model(format!("no body {body:?}")))?;
        let j = self.model.body_jntadr()[b.id];
        if j < 0 {
            return Err(SimError::Model(format!("body {body:?} has no free joint")));
        }
        let qa = self.model.jnt_qposadr()[j as usize] as usize;
        let t = world_from_body.translation.vector;
        let q = world_from_body.rotation.into_inner();
        let qpos = self.data.qpos_mut();
        qpos[qa..qa + 7].copy_from_slice(&[t.x, t.y, t.z, q.w, q.i, q.j, q.k]);
        self.data.forward();
        Ok(())
    }

    /// Sets hinge or slide joints' positions (radians, metres) and recomputes the kinematics
    /// (a posed scene for the cameras; the physics goes on from there).
    pub fn set_joint_positions(&mut self, joints: &[(&str, f64)]) -> Result<()> {
        let mut at = Vec::with_capacity(joints.len());
        for (name, q) in joints {
            let j = self
                .model
                .joint(name)
                .ok_or_else(|| SimError::Model(format!("no joint {name:?}")))?;
            if !q.is_finite() {
                return Err(SimError::Model(format!("joint {name:?}: position {q}")));
            }
            let kind = self.model.jnt_type()[j.id];
            if kind != MjtJoint::mjJNT_HINGE && kind != MjtJoint::mjJNT_SLIDE {
                return Err(SimError::Model(format!(
                    "joint {name:?} is not a hinge or a slide: it has more than one position"
                )));
            }
            at.push((self.model.jnt_qposadr()[j.id] as usize, *q));
        }
        let qpos = self.data.qpos_mut();
        for (a, q) in at {
            qpos[a] = q;
        }
        self.data.forward();
        Ok(())
    }

    /// A scalar joint's position (hinge: radians, slide: metres).
    pub fn joint_position(&self, name: &str) -> Result<f64> {
        let j = self
            .model
            .joint(name)
            .ok_or_else(|| SimError::Model(format!("no joint {name:?}")))?;
        Ok(self.data.qpos()[self.model.jnt_qposadr()[j.id] as usize])
    }

    /// Turns an equality constraint on or off.
    pub fn set_equality(&mut self, name: &str, active: bool) -> Result<()> {
        let e = self
            .model
            .equality(name)
            .ok_or_else(|| SimError::Model(format!("no equality constraint {name:?}")))?;
        self.data.eq_active_mut()[e.id] = active;
        Ok(())
    }

    /// Whether an equality constraint is on.
    pub fn equality_active(&self, name: &str) -> Result<bool> {
        let e = self
            .model
            .equality(name)
            .ok_or_else(|| SimError::Model(format!("no equality constraint {name:?}")))?;
        Ok(self.data.eq_active()[e.id])
    }

    /// The Panda fingers' collision geoms (left, right).
    pub fn finger_geoms(&self) -> [usize; 2] {
        [
            self.finger_pad,
            self.model
                .geom("panda_rightfinger_collision")
                .map(|g| g.id)
                .unwrap_or(self.finger_pad),
        ]
    }

    /// The cameras' image size, pixels.
    pub fn image_px(&self) -> (u32, u32) {
        self.image_px
    }

    /// The camera names.
    pub fn camera_names(&self) -> Vec<String> {
        self.cameras.iter().map(|(n, _)| n.clone()).collect()
    }

    /// Renders a camera: RGB rows top first, `width * height * 3` bytes.
    pub fn render(&mut self, camera: &str) -> Result<Vec<u8>> {
        let i = self
            .cameras
            .iter()
            .position(|(n, _)| n == camera)
            .ok_or_else(|| {
                SimError::Model(format!(
                    "no camera {camera:?} (cameras: {:?})",
                    self.camera_names()
                ))
            })?;
        let mut f = self.render_cameras(&[i], Channels::Rgb)?;
        Ok(f.remove(0).into_vec())
    }

    /// Renders every camera, in the order of
    /// [`Sim::camera_names`]: `width * height * 3` bytes each, rows top first. A camera whose
    /// scene has not moved since its last frame gives that frame again (the same shared buffer,
    /// which an `Image` takes without a copy).
    pub fn render_all(&mut self, channels: Channels) -> Result<Vec<feelforce_schemas::Pixels>> {
        self.render_cameras(&[], channels)
    }

    /// Frames drawn and frames given again because nothing had moved, over all cameras.
    pub fn render_counts(&self) -> (u64, u64) {
        self.renderers
            .as_ref()
            .map(|r| (r.drawn, r.reused))
            .unwrap_or((0, 0))
    }

    fn render_cameras(
        &mut self,
        which: &[usize],
        channels: Channels,
    ) -> Result<Vec<feelforce_schemas::Pixels>> {
        if self.renderers.is_none() {
            let model = match &self.render_source {
                RenderSource::Physics => self.model.clone(),
                RenderSource::Simplified { xml, assets, ratio } => {
                    let m = crate::render::render_model(xml, assets, *ratio)?;
                    if (m.ffi().nq, m.ffi().nmocap)
                        != (self.model.ffi().nq, self.model.ffi().nmocap)
                    {
                        return Err(SimError::Model(
                            "the render model's joints differ from the physics model's".into(),
                        ));
                    }
                    Arc::new(m)
                }
            };
            let ids: Vec<usize> = self.cameras.iter().map(|(_, i)| *i).collect();
            self.renderers = Some(Renderers::start(model, &ids, self.image_px)?);
        }
        let pose = Pose::of(&self.data);
        self.renderers
            .as_mut()
            .expect("renderers")
            .render(pose, which, channels)
    }
}
