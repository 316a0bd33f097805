//! # feelforce-eval: closed-loop trials in the simulator
//!
//! [`run_trial`] puts a trained policy (`policy.onnx`) on the simulated Panda in one of the
//! paper's task scenes and lets it act until the trial's time is up; the task's success rule
//! (feelforce-sim's `Monitor`) decides the outcome. The loop is the deployment graph
//! (`dataflows/deploy-sim.yml`) run in one process, step by step, with the nodes' own logic:
//! ff-sim's robot, sensors and projected scene points, ff-triangulator, ff-policy (temporal
//! aggregation, hysteresis, rigid fit), ff-force-controller for FTF (the baselines' commands go
//! to the hand directly), and the arm limits of ff-franka-sink. In one process the trial is
//! deterministic: a seed gives the same layout, noise and result on every run.
//!
//! As in the authors' code, the arm waits while the force controller closes (their loop
//! blocks the policy until the fingertip reads the predicted force).
//!
//! [`robot_demo`] is a scripted robot teleoperation: the Panda does the task with the Franka
//! Hand's fixed grasp force (as a person holding a teleoperation button would), its fingertip
//! AnySkin recorded; the episode goes through the dataset writer like a human demo's.

use std::path::Path;
use std::time::Instant;

use clap::Parser;
use feelforce_control::safety::{ArmGuard, ArmLimits, Limited};
use feelforce_force_controller::{ForceController, Output};
use feelforce_geometry::retarget::{default_keypoint_offsets, keypoints_from_pose};
use feelforce_policy::ActionSpace;
use feelforce_policy_node::PolicyNode;
use feelforce_schemas::{EePose, GripperAction, GripperCommand, Header, RobotState};
use feelforce_sim::observe::calibration;
use feelforce_sim::{Grip, Outcome, Script, Style, Task};
use feelforce_sim_node::{Clock, Mode, SimNode};
use feelforce_triangulator::Triangulator;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

/// Errors of an evaluation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// Setting a part up failed (the policy file, the scene, a node's configuration).
    #[error("setting up the trial: {0}")]
    Setup(String),
    /// A step of the loop failed.
    #[error("during the trial: {0}")]
    Step(String),
}

fn setup_err(e: impl std::fmt::Display) -> EvalError {
    EvalError::Setup(e.to_string())
}
fn step_err(e: impl std::fmt::Display) -> EvalError {
    EvalError::Step(e.to_string())
}

/// A disturbance during the trial (the paper's test on the bag of chips).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Disturbance {
    /// Someone holds the object down (3 N) for a second once the gripper has closed.
    HoldDown,
    /// Someone presses on the held object from above (4 N) for a second, after the lift.
    Press,
    /// The object is turned by 25 degrees before the trial starts.
    Reorient,
}

impl Disturbance {
    /// All three.
    pub const ALL: [Disturbance; 3] = [
        Disturbance::HoldDown,
        Disturbance::Press,
        Disturbance::Reorient,
    ];

    /// From its name (`hold`, `press`, `reorient`).
    pub fn parse(s: &str) -> Result<Self, EvalError> {
        match s {
            "hold" => Ok(Disturbance::HoldDown),
            "press" => Ok(Disturbance::Press),
            "reorient" => Ok(Disturbance::Reorient),
            _ => Err(EvalError::Setup(format!(
                "disturbance {s:?}: use hold, press or reorient"
            ))),
        }
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Disturbance::HoldDown => "hold",
            Disturbance::Press => "press",
            Disturbance::Reorient => "reorient",
        }
    }
}

/// One trial.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialSpec {
    /// The task.
    pub task: Task,
    /// Layout, sensor noise.
    pub seed: u64,
    /// Simulated seconds the policy has.
    pub duration_s: f64,
    /// Policy steps per second (the dataset's rate: the writer keeps every third 30 fps frame).
    pub policy_hz: f64,
    /// A disturbance, if any.
    pub disturbance: Option<Disturbance>,
}

impl TrialSpec {
    /// A trial with the defaults: 15 s, 10 Hz, undisturbed.
    pub fn new(task: Task, seed: u64) -> Self {
        Self {
            task,
            seed,
            duration_s: 15.0,
            policy_hz: 10.0,
            disturbance: None,
        }
    }
}

/// One row of a trial's trace (every 10 ms).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    /// Simulated time, s.
    pub t_s: f64,
    /// The force the policy asks for (sensor units; FTF only, else NaN).
    pub force_target: f64,
    /// The fingertip AnySkin's force (sensor units).
    pub force_measured: f64,
    /// The finger force on the object, N (the physics).
    pub object_force_n: f64,
    /// Whether the policy says closed.
    pub grasping: bool,
    /// Gripper opening, m.
    pub width_m: f64,
    /// TCP height above the table, m.
    pub tcp_z_m: f64,
    /// TCP rotation about the vertical from where it started, rad (the cap's twist).
    pub tcp_yaw_rad: f64,
}

/// What a trial gave.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialResult {
    /// The trial.
    pub spec: TrialSpec,
    /// The policy's action space (FTF or a baseline).
    pub action_space: ActionSpace,
    /// The outcome the physics says.
    pub outcome: Outcome,
    /// Largest finger force on the object, N.
    pub max_force_n: f64,
    /// Trace, every 10 ms.
    pub trace: Vec<TraceRow>,
    /// Compute time of each policy step (triangulated points in, limited pose out), ms.
    pub step_ms: Vec<f64>,
    /// Targets the arm limits changed (clamped) or refused.
    pub limited: usize,
}

/// The arm limits in the simulator: the authors' box, but down to 1 cm above the table (their
/// 5 cm floor is above the grasp point of the lower objects here).
pub fn sim_arm_limits() -> ArmLimits {
    ArmLimits {
        min_m: [0.2, -0.4, 0.01],
        ..ArmLimits::default()
    }
}

fn sim_node(task: Task, seed: u64) -> Result<SimNode, EvalError> {
    let mut cfg = feelforce_sim_node::Config::try_parse_from(["ff-sim"]).map_err(setup_err)?;
    cfg.task = Some(task.name().into());
    cfg.seed = seed;
    cfg.mode = Mode::Robot;
    cfg.camera_hz = 0.0;
    cfg.tick_s = 0.01;
    cfg.clock = Clock::Sim;
    cfg.duration_s = 0.0;
    SimNode::new(cfg).map_err(setup_err)
}

fn triangulator(node: &SimNode) -> Result<Triangulator, EvalError> {
    let cfg = feelforce_triangulator::Config::try_parse_from([
        "ff-triangulator",
        "--calibration",
        "simulated",
    ])
    .map_err(setup_err)?;
    let calib = calibration(node.spec()).map_err(setup_err)?;
    Triangulator::with_calibration(calib, &cfg).map_err(setup_err)
}

fn stamp(node: &SimNode) -> i64 {
    // the stamp of what the next tick produces: simulated time at its end
    ((node.time_s() + node.config().tick_s) * 1e9).round() as i64
}

fn pose_msg(stamp_ns: i64, base_from_ee: Isometry3<f64>) -> EePose {
    EePose {
        header: Header::new(stamp_ns, "base"),
        child_frame_id: "ee".into(),
        base_from_ee,
    }
}

/// The force controller for the simulator: the paper's gain and tolerance; 4 samples per
/// iteration (the sim's AnySkin sends 100 Hz), up to 5% closure per iteration, and the sim's
/// stiffest contact as the prior (the hand's position servo: 750 N/m of finger force per metre
/// of width x 12 units/N x the 0.08 m stroke = 720 units per unit of closure, twice for margin;
/// as in dataflows/deploy-sim.yml).
fn force_controller() -> Result<ForceController, EvalError> {
    let cfg = feelforce_force_controller::Config::try_parse_from([
        "ff-force-controller",
        "--settle-samples",
        "4",
        "--max-step",
        "0.05",
        "--timeout-s",
        "3",
        "--max-stiffness",
        "1500",
    ])
    .map_err(setup_err)?;
    ForceController::new(cfg).map_err(setup_err)
}

/// The force controller's commands for the hand (its events are not needed here).
fn gripper_commands(outputs: Vec<Output>) -> impl Iterator<Item = GripperCommand> {
    outputs.into_iter().filter_map(|o| match o {
        Output::Gripper(g) => Some(g),
        Output::Event(_) => None,
    })
}

/// Runs one trial of `policy` (an exported `policy.onnx`).
pub fn run_trial(policy: &Path, spec: &TrialSpec) -> Result<TrialResult, EvalError> {
    if !(spec.duration_s > 0.0 && spec.policy_hz > 0.0 && spec.policy_hz <= 100.0) {
        return Err(EvalError::Setup(format!(
            "duration {} s and policy rate {} Hz: both must be > 0 (rate at most 100)",
            spec.duration_s, spec.policy_hz
        )));
    }
    let mut node = sim_node(spec.task, spec.seed)?;
    let mut tri = triangulator(&node)?;
    let pcfg = feelforce_policy_node::Config::try_parse_from([
        "ff-policy".as_ref(),
        "--model".as_ref(),
        policy.as_os_str(),
    ])
    .map_err(setup_err)?;
    let mut pol = PolicyNode::new(pcfg).map_err(setup_err)?;
    let space = pol.card().model.action_space;
    let mut fc = force_controller()?;
    let world_from_base = feelforce_sim::observe::world_from_base(node.spec());
    let base_from_world = world_from_base.inverse();
    let body = spec.task.grasped_body();
    if spec.disturbance == Some(Disturbance::Reorient) {
        let p = node.sim().body_pose(body).map_err(setup_err)?;
        let turned = Isometry3::from_parts(
            p.translation,
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 25f64.to_radians()) * p.rotation,
        );
        node.sim_mut()
            .set_free_body_pose(body, &turned)
            .map_err(setup_err)?;
    }
    let start = base_from_world * node.sim().tcp_pose();
    let yaw0 = node.sim().tcp_pose().rotation;
    let mut guard = ArmGuard::new(sim_arm_limits(), Some(start));
    let period = (100.0 / spec.policy_hz).round().max(1.0) as u64;
    let ticks = (spec.duration_s / node.config().tick_s).round() as u64;
    let (mut grasping, mut target) = (false, f64::NAN);
    let (mut trace, mut step_ms, mut limited) = (Vec::new(), Vec::new(), 0usize);
    let mut force_measured = 0.0;
    let mut closed_at: Option<f64> = None;
    let mut lifted_at: Option<f64> = None;
    let z0 = node.sim().body_pose(body).map_err(setup_err)?.translation.z;
    for tick in 0..ticks {
        let now = stamp(&node);
        let mut out = node.tick(now, tick as i64).map_err(step_err)?;
        let t = node.time_s();
        for k in out.scene_keypoints.drain(..) {
            if let Some(p) = tri.push(k).map_err(step_err)? {
                pol.on_object_points(&p).map_err(step_err)?;
            }
        }
        let mut to_hand: Vec<GripperCommand> = Vec::new();
        if let Some(f) = &out.force {
            force_measured = f.force;
            pol.on_force(f);
            if space == ActionSpace::Ftf {
                to_hand.extend(gripper_commands(fc.on_force(f)));
            }
        }
        // disturbances by a person's hand, as forces on the object
        let obj_z = node.sim().body_pose(body).map_err(step_err)?.translation.z;
        if grasping && closed_at.is_none() {
            closed_at = Some(t);
        }
        if obj_z > z0 + 0.03 && lifted_at.is_none() {
            lifted_at = Some(t);
        }
        let push = match spec.disturbance {
            Some(Disturbance::HoldDown) => closed_at.is_some_and(|c| t >= c && t < c + 1.0),
            Some(Disturbance::Press) => lifted_at.is_some_and(|l| t >= l + 0.5 && t < l + 1.5),
            _ => false,
        };
        let down = match spec.disturbance {
            Some(Disturbance::HoldDown) => 3.0,
            _ => 4.0,
        };
        node.sim_mut()
            .set_external_force(body, Vector3::new(0.0, 0.0, if push { -down } else { 0.0 }))
            .map_err(step_err)?;
        let blocked = space == ActionSpace::Ftf && fc.controller().is_closing();
        if tick % period == 0
            && !blocked
            && let Some(state) = &out.state
        {
            let mut s: RobotState = state.clone();
            s.gripper_closed = grasping;
            let t0 = Instant::now();
            if let Some(a) = pol.on_robot_state(&s).map_err(step_err)? {
                match guard.filter(t, &a.pose.base_from_ee) {
                    Ok((pose, l)) => {
                        if l != Limited::No {
                            limited += 1;
                        }
                        node.on_pose(&pose_msg(now, pose));
                    }
                    Err(_) => limited += 1,
                }
                grasping = a.gripper.action == GripperAction::Grasp;
                match space {
                    ActionSpace::Ftf => {
                        target = if grasping {
                            a.gripper.force_n
                        } else {
                            f64::NAN
                        };
                        to_hand.extend(gripper_commands(fc.on_policy(&a.gripper, now)));
                    }
                    _ => to_hand.push(a.gripper.clone()),
                }
            }
            step_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        for g in &to_hand {
            node.on_gripper(g);
        }
        let tcp = node.sim().tcp_pose();
        trace.push(TraceRow {
            t_s: t,
            force_target: target,
            force_measured,
            object_force_n: node.object_force_n(),
            grasping,
            width_m: node.sim().gripper_width_m(),
            tcp_z_m: tcp.translation.z - node.spec().table_top_m,
            tcp_yaw_rad: {
                let r = tcp.rotation * yaw0.inverse();
                let a = r.scaled_axis();
                a.z
            },
        });
    }
    let end = node
        .trial_end()
        .map_err(step_err)?
        .ok_or_else(|| EvalError::Step("no task loaded".into()))?;
    Ok(TrialResult {
        spec: spec.clone(),
        action_space: space,
        outcome: end.outcome,
        max_force_n: end.max_force_n,
        trace,
        step_ms,
        limited,
    })
}

/// The streams of one demonstration, ready for the dataset writer.
pub type Episode = feelforce_dataset_writer::Episode;

/// A scripted robot teleoperation of `task`: the Panda follows the demonstrator's path with
/// the hand grasping at `grasp_force_n` (the Franka Hand's grasp force; the operator's button
/// is binary). Robot states and object points at 30 Hz, the fingertip force at 100 Hz. Also
/// returns the outcome of the demonstration itself.
pub fn robot_demo(
    task: Task,
    seed: u64,
    grasp_force_n: f64,
) -> Result<(Episode, Outcome), EvalError> {
    if !(grasp_force_n.is_finite() && grasp_force_n > 0.0 && grasp_force_n <= 70.0) {
        return Err(EvalError::Setup(format!(
            "grasp force {grasp_force_n} N: the Franka Hand grasps with 0-70 N"
        )));
    }
    let mut node = sim_node(task, seed)?;
    let mut tri = triangulator(&node)?;
    let setup = node
        .setup()
        .cloned()
        .ok_or_else(|| EvalError::Setup("no task".into()))?;
    let world_from_base = feelforce_sim::observe::world_from_base(node.spec());
    let base_from_world = world_from_base.inverse();
    let script = Script::demonstrate(
        &setup,
        &node.sim().tcp_pose(),
        Style {
            force_n: Some(grasp_force_n),
            ..Style::default()
        },
        seed,
    );
    let mut guard = ArmGuard::new(
        sim_arm_limits(),
        Some(base_from_world * node.sim().tcp_pose()),
    );
    let offsets = default_keypoint_offsets();
    let mut ep = Episode::default();
    let ticks = ((script.duration_s() + 0.5) / node.config().tick_s).round() as u64;
    let mut last_kp = f64::NEG_INFINITY;
    for tick in 0..ticks {
        let now = stamp(&node);
        let (pose, grip) = script.at(node.time_s());
        let (limited, _) = guard
            .filter(node.time_s(), &(base_from_world * pose))
            .map_err(step_err)?;
        node.on_pose(&pose_msg(now, limited));
        let closed = matches!(grip, Grip::Squeeze(_));
        node.on_gripper(&GripperCommand {
            header: Header::new(now, "gripper"),
            action: if closed {
                GripperAction::Grasp
            } else {
                GripperAction::Move
            },
            width_m: 0.08,
            speed_m_s: 0.1,
            force_n: if closed { grasp_force_n } else { 0.0 },
            target_force: None,
        });
        let mut out = node.tick(now, tick as i64).map_err(step_err)?;
        let had_keypoints = !out.scene_keypoints.is_empty();
        for k in out.scene_keypoints.drain(..) {
            if let Some(p) = tri.push(k).map_err(step_err)? {
                ep.objects.push(p);
            }
        }
        if let Some(f) = out.force.take() {
            ep.forces.push(f);
        }
        // one state per camera frame, as a human demo's retargeted states
        if had_keypoints
            && node.time_s() > last_kp
            && let Some(mut s) = out.state.take()
        {
            last_kp = node.time_s();
            s.gripper_closed = closed;
            s.keypoints = keypoints_from_pose(&s.base_from_ee, &offsets);
            ep.states.push(s);
        }
    }
    let end = node
        .trial_end()
        .map_err(step_err)?
        .ok_or_else(|| EvalError::Step("no task loaded".into()))?;
    Ok((ep, end.outcome))
}
