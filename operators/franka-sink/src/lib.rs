//! # franka-sink: arm and gripper commands -> a Franka Panda or the simulator, behind limits
//!
//! [`Sink`] owns the safety: every end-effector target passes [`ArmGuard`] (workspace box,
//! largest step per command in translation and rotation, non-finite refused), every gripper
//! command is clamped to the hand's limits ([`GripperLimits`]), a watchdog stops the arm when
//! targets stop coming, and an e-stop latches (the arm stops, every later command is refused
//! until the node restarts). The limits live in the operator, so no YAML can switch them off;
//! they can only be narrowed or moved by configuration, which is checked.
//!
//! Backends implement [`Arm`]: [`SimArm`] forwards the filtered commands to the simulator node
//! over dora (its state comes back as an input), [`fci::FciArm`] drives a real Panda through
//! franka-rs (FCI v5): Cartesian target control at 1 kHz with jerk-limited smoothing, the Franka
//! Hand through its own protocol. A reflex or connection loss is a [`SinkError::Robot`].
#![warn(missing_docs)]

pub mod fci;
mod node;

pub use node::SinkNode;

use clap::Parser;
use feelforce_control::safety::{ArmGuard, ArmLimits, Limited, Refusal};
use feelforce_schemas::{
    ControllerEvent, ControllerEventKind, EePose, ForceUnit, GripperAction, GripperCommand, Header,
    RobotState,
};
use nalgebra::Isometry3;

/// Which arm the sink drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendKind {
    /// The simulator node (outputs `sim_pose`, `sim_gripper`; input `sim_state`).
    Sim,
    /// A real Franka Panda through FCI (franka-rs).
    Fci,
}

/// What the sink's time (watchdog, speed over time) counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SinkClock {
    /// The runner's clock (the host's, live).
    Host,
    /// The simulator's: the stamps of its `sim_state` (sim backend; a simulator in lockstep
    /// with simulated-time stamps, which may run slower than real time).
    Sim,
}

/// Configuration (env `FF_SINK_*`).
#[derive(Debug, Clone, Parser)]
#[command(name = "ff-franka-sink")]
pub struct Config {
    /// Backend.
    #[arg(long, env = "FF_SINK_BACKEND", value_enum, default_value_t = BackendKind::Sim)]
    pub backend: BackendKind,
    /// What time counts for the watchdog and the speed limits: host, or sim (the stamps of
    /// `sim_state`, sim backend only).
    #[arg(long, env = "FF_SINK_CLOCK", value_enum, default_value_t = SinkClock::Host)]
    pub clock: SinkClock,
    /// Robot address (FCI), `host` or `host:port`.
    #[arg(long, env = "FF_SINK_ROBOT_IP", default_value = "172.16.0.2")]
    pub robot_ip: String,
    /// Gripper address (Franka Hand), `host` or `host:port`; default: the robot's host;
    /// `none`: no hand.
    #[arg(long, env = "FF_SINK_GRIPPER_IP")]
    pub gripper_ip: Option<String>,
    /// Seconds to wait for the robot to answer before giving up.
    #[arg(long, env = "FF_SINK_CONNECT_TIMEOUT_S", default_value_t = 3.0)]
    pub connect_timeout_s: f64,
    /// Workspace box, lower corner x,y,z (m, base frame).
    #[arg(long, env = "FF_SINK_WORKSPACE_MIN", value_delimiter = ',', default_values_t = [0.2, -0.4, 0.05])]
    pub workspace_min: Vec<f64>,
    /// Workspace box, upper corner x,y,z.
    #[arg(long, env = "FF_SINK_WORKSPACE_MAX", value_delimiter = ',', default_values_t = [0.75, 0.4, 0.7])]
    pub workspace_max: Vec<f64>,
    /// Largest translation per command, m.
    #[arg(long, env = "FF_SINK_MAX_STEP_M", default_value_t = 0.05)]
    pub max_step_m: f64,
    /// Largest rotation per command, rad.
    #[arg(long, env = "FF_SINK_MAX_STEP_RAD", default_value_t = 0.3)]
    pub max_step_rad: f64,
    /// Largest speed over time, m/s: a target moves the arm at most this times the time
    /// since the last one (and at most FF_SINK_MAX_STEP_M), so a flood of targets is slow.
    #[arg(long, env = "FF_SINK_MAX_SPEED_M_S", default_value_t = 1.0)]
    pub max_speed_m_s: f64,
    /// Largest rotational speed over time, rad/s.
    #[arg(long, env = "FF_SINK_MAX_SPEED_RAD_S", default_value_t = 2.5)]
    pub max_speed_rad_s: f64,
    /// Refuse a command whose stamp is more than this older (or newer) than the sink's clock,
    /// s: a queued or delayed target is not applied late.
    #[arg(long, env = "FF_SINK_MAX_COMMAND_AGE_S", default_value_t = 0.5)]
    pub max_command_age_s: f64,
    /// Stop the arm when no target came for this long, s.
    #[arg(long, env = "FF_SINK_WATCHDOG_S", default_value_t = 0.5)]
    pub watchdog_s: f64,
    /// Largest gripper opening, m (Franka Hand: 0.08).
    #[arg(long, env = "FF_SINK_MAX_WIDTH_M", default_value_t = 0.08)]
    pub max_width_m: f64,
    /// Largest finger speed, m/s (Franka Hand: 0.1).
    #[arg(long, env = "FF_SINK_MAX_GRIPPER_SPEED_M_S", default_value_t = 0.1)]
    pub max_gripper_speed_m_s: f64,
    /// Largest grasp force, N (Franka Hand: 70 continuous).
    #[arg(long, env = "FF_SINK_MAX_FORCE_N", default_value_t = 70.0)]
    pub max_force_n: f64,
    /// Require realtime scheduling (FCI backend; needs a PREEMPT_RT kernel, as Franka advises).
    #[arg(long, env = "FF_SINK_REALTIME", default_value_t = true, action = clap::ArgAction::Set)]
    pub realtime: bool,
    /// Cartesian speed limit of the 1 kHz interpolation, m/s (FCI backend).
    #[arg(long, env = "FF_SINK_MAX_VELOCITY_M_S", default_value_t = 0.3)]
    pub max_velocity_m_s: f64,
}

/// Hard ceilings the configuration cannot exceed (the Panda and its hand).
pub mod ceilings {
    /// Workspace the box must stay inside (m): the Panda's reach around its base.
    pub const REACH_MIN_M: [f64; 3] = [-0.855, -0.855, -0.36];
    /// Upper corner.
    pub const REACH_MAX_M: [f64; 3] = [0.855, 0.855, 1.19];
    /// Franka Hand opening, m.
    pub const MAX_WIDTH_M: f64 = 0.08;
    /// Franka Hand finger speed, m/s.
    pub const MAX_GRIPPER_SPEED_M_S: f64 = 0.1;
    /// Franka Hand force, N (continuous).
    pub const MAX_FORCE_N: f64 = 70.0;
    /// Panda end-effector speed, m/s (FCI limit 1.7; the sink allows at most 1.0).
    pub const MAX_VELOCITY_M_S: f64 = 1.0;
    /// Panda end-effector rotational speed, rad/s (FCI limit 2.5).
    pub const MAX_SPEED_RAD_S: f64 = 2.5;
}

/// Errors of the sink.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SinkError {
    /// The configuration is out of range.
    #[error("franka-sink configuration: {0}")]
    Config(String),
    /// The robot cannot be reached.
    #[error(
        "cannot connect to the {what} at {addr}: {reason} (is it on, in FCI mode, and reachable from this machine? check FF_SINK_ROBOT_IP)"
    )]
    Connect {
        /// Robot or gripper.
        what: &'static str,
        /// The address.
        addr: String,
        /// Why.
        reason: String,
    },
    /// The robot reported an error while running (a reflex, lost connection, rejected motion).
    #[error("robot error: {0} (the arm has stopped; clear the cause, then restart the dataflow)")]
    Robot(String),
}

/// Limits of gripper commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperLimits {
    /// Largest opening, m.
    pub max_width_m: f64,
    /// Largest speed, m/s.
    pub max_speed_m_s: f64,
    /// Largest force, N.
    pub max_force_n: f64,
}

impl GripperLimits {
    /// The command to send for `cmd`, and whether anything was clamped.
    pub fn filter(&self, cmd: &GripperCommand) -> (GripperCommand, bool) {
        let mut out = cmd.clone();
        out.width_m = cmd.width_m.clamp(0.0, self.max_width_m);
        out.speed_m_s = cmd.speed_m_s.clamp(0.0, self.max_speed_m_s);
        out.force_n = cmd.force_n.clamp(0.0, self.max_force_n);
        let clamped = out.width_m != cmd.width_m
            || out.speed_m_s != cmd.speed_m_s
            || out.force_n != cmd.force_n;
        if out.action == GripperAction::Move && out.force_n <= 0.0 {
            // a move carries the most it may press with: the force limit binds every command
            // (the simulator applies it; a move without a force would press with the hand's all)
            out.force_n = self.max_force_n;
        }
        (out, clamped)
    }
}

impl Config {
    /// Checks every value against the hard ceilings, before the node connects to anything:
    /// an error names the variable, the value given and the allowed range.
    pub fn validate(&self) -> Result<(), SinkError> {
        self.limits().map(|_| ())?;
        if self.clock == SinkClock::Sim && self.backend != BackendKind::Sim {
            return Err(SinkError::Config(
                "FF_SINK_CLOCK=sim needs FF_SINK_BACKEND=sim: a real arm runs on the host's clock"
                    .into(),
            ));
        }
        Ok(())
    }

    /// Checks every value against the hard ceilings; returns the arm and gripper limits.
    pub fn limits(&self) -> Result<(ArmLimits, GripperLimits), SinkError> {
        use feelforce_node::check;
        let bad = |m: String| Err(SinkError::Config(m));
        if self.workspace_min.len() != 3 || self.workspace_max.len() != 3 {
            return bad(format!(
                "FF_SINK_WORKSPACE_MIN={:?} / FF_SINK_WORKSPACE_MAX={:?}: each takes three values x,y,z (metres, base frame)",
                self.workspace_min, self.workspace_max
            ));
        }
        for (a, ax) in ["x", "y", "z"].into_iter().enumerate() {
            let (lo, hi) = (self.workspace_min[a], self.workspace_max[a]);
            let (rlo, rhi) = (ceilings::REACH_MIN_M[a], ceilings::REACH_MAX_M[a]);
            check::in_range(&format!("FF_SINK_WORKSPACE_MIN ({ax})"), lo, rlo, rhi)
                .and(check::in_range(
                    &format!("FF_SINK_WORKSPACE_MAX ({ax})"),
                    hi,
                    rlo,
                    rhi,
                ))
                .map_err(|e| SinkError::Config(format!("{e} m (the Panda's reach)")))?;
            if lo >= hi {
                return bad(format!(
                    "FF_SINK_WORKSPACE_MIN ({ax})={lo} is not below FF_SINK_WORKSPACE_MAX ({ax})={hi}: the box's min must be below its max"
                ));
            }
        }
        check::above_up_to("FF_SINK_MAX_STEP_M", self.max_step_m, 0.0, 0.2)
            .and(check::above_up_to(
                "FF_SINK_MAX_STEP_RAD",
                self.max_step_rad,
                0.0,
                1.0,
            ))
            .and(check::above_up_to(
                "FF_SINK_WATCHDOG_S",
                self.watchdog_s,
                0.0,
                5.0,
            ))
            .and(check::above_up_to(
                "FF_SINK_MAX_SPEED_M_S",
                self.max_speed_m_s,
                0.0,
                ceilings::MAX_VELOCITY_M_S,
            ))
            .and(check::above_up_to(
                "FF_SINK_MAX_SPEED_RAD_S",
                self.max_speed_rad_s,
                0.0,
                ceilings::MAX_SPEED_RAD_S,
            ))
            .and(check::above_up_to(
                "FF_SINK_MAX_COMMAND_AGE_S",
                self.max_command_age_s,
                0.0,
                10.0,
            ))
            .and(check::above_up_to(
                "FF_SINK_MAX_WIDTH_M",
                self.max_width_m,
                0.0,
                ceilings::MAX_WIDTH_M,
            ))
            .and(check::above_up_to(
                "FF_SINK_MAX_GRIPPER_SPEED_M_S",
                self.max_gripper_speed_m_s,
                0.0,
                ceilings::MAX_GRIPPER_SPEED_M_S,
            ))
            .and(check::above_up_to(
                "FF_SINK_MAX_FORCE_N",
                self.max_force_n,
                0.0,
                ceilings::MAX_FORCE_N,
            ))
            .and(check::above_up_to(
                "FF_SINK_MAX_VELOCITY_M_S",
                self.max_velocity_m_s,
                0.0,
                ceilings::MAX_VELOCITY_M_S,
            ))
            .and(check::above_up_to(
                "FF_SINK_CONNECT_TIMEOUT_S",
                self.connect_timeout_s,
                0.0,
                60.0,
            ))
            .and(check::non_empty("FF_SINK_ROBOT_IP", &self.robot_ip))
            .map_err(SinkError::Config)?;
        Ok((
            ArmLimits {
                min_m: [
                    self.workspace_min[0],
                    self.workspace_min[1],
                    self.workspace_min[2],
                ],
                max_m: [
                    self.workspace_max[0],
                    self.workspace_max[1],
                    self.workspace_max[2],
                ],
                max_step_m: self.max_step_m,
                max_step_rad: self.max_step_rad,
                max_speed_m_s: self.max_speed_m_s,
                max_speed_rad_s: self.max_speed_rad_s,
                watchdog_s: self.watchdog_s,
            },
            GripperLimits {
                max_width_m: self.max_width_m,
                max_speed_m_s: self.max_gripper_speed_m_s,
                max_force_n: self.max_force_n,
            },
        ))
    }
}

/// An arm + hand the sink can drive.
pub trait Arm: Send {
    /// The measured end-effector pose, if known yet.
    fn current_pose(&mut self) -> Result<Option<Isometry3<f64>>, SinkError>;
    /// Moves toward `base_from_ee` (already limited).
    fn send_pose(&mut self, base_from_ee: &Isometry3<f64>) -> Result<(), SinkError>;
    /// Stops the arm where it is (watchdog, e-stop).
    fn hold(&mut self) -> Result<(), SinkError>;
    /// Runs a gripper command (already limited).
    fn gripper(&mut self, cmd: &GripperCommand) -> Result<(), SinkError>;
    /// The latest robot state for the `robot_state` output, if any.
    fn state(&mut self) -> Result<Option<RobotState>, SinkError>;
}

/// The simulator backend: filtered commands wait in an outbox the node sends on `sim_pose` /
/// `sim_gripper`; the simulator's `robot_state` comes back through [`SimArm::observe`].
#[derive(Debug, Default)]
pub struct SimArm {
    last: Option<RobotState>,
    /// Targets to send, oldest first.
    pub poses: Vec<Isometry3<f64>>,
    /// Gripper commands to send.
    pub grippers: Vec<GripperCommand>,
    /// Hold requests (each re-sends the last target).
    pub holds: u64,
    last_sent: Option<Isometry3<f64>>,
    /// Targets sent so far.
    sent: u64,
}

impl SimArm {
    /// Feeds the simulator's state.
    pub fn observe(&mut self, state: RobotState) {
        self.last = Some(state);
    }

    /// The last target sent on (already limited), if any.
    pub fn last_sent(&self) -> Option<Isometry3<f64>> {
        self.last_sent
    }

    /// How many targets have been sent on.
    pub fn sent(&self) -> u64 {
        self.sent
    }
}

impl Arm for SimArm {
    fn current_pose(&mut self) -> Result<Option<Isometry3<f64>>, SinkError> {
        Ok(self.last.as_ref().map(|s| s.base_from_ee))
    }
    fn send_pose(&mut self, p: &Isometry3<f64>) -> Result<(), SinkError> {
        self.poses.push(*p);
        self.last_sent = Some(*p);
        self.sent += 1;
        Ok(())
    }
    fn hold(&mut self) -> Result<(), SinkError> {
        // Stop = keep the last target (already limited); never jump to an older state.
        self.holds += 1;
        if let Some(p) = self.last_sent {
            self.poses.push(p);
        }
        Ok(())
    }
    fn gripper(&mut self, cmd: &GripperCommand) -> Result<(), SinkError> {
        self.grippers.push(cmd.clone());
        Ok(())
    }
    fn state(&mut self) -> Result<Option<RobotState>, SinkError> {
        Ok(self.last.take())
    }
}

/// The safety layer around an [`Arm`].
pub struct Sink<A: Arm> {
    arm: A,
    guard: ArmGuard,
    gripper_limits: GripperLimits,
    started_s: f64,
    holding: bool,
    /// Whether the arm's pose has been measured (targets are refused until then: the first
    /// step must be measured from somewhere).
    measured: bool,
    /// Commands stamped further than this from the clock are refused, ns.
    max_age_ns: i64,
    events: Vec<ControllerEvent>,
}

/// The default of FF_SINK_MAX_COMMAND_AGE_S, s.
pub const DEFAULT_MAX_COMMAND_AGE_S: f64 = 0.5;

impl<A: Arm> Sink<A> {
    /// Wraps `arm`; the first step is measured from its current pose when known.
    pub fn new(
        mut arm: A,
        arm_limits: ArmLimits,
        gripper_limits: GripperLimits,
        t_s: f64,
    ) -> Result<Self, SinkError> {
        let current = arm.current_pose()?;
        Ok(Self {
            arm,
            guard: ArmGuard::new(arm_limits, current),
            gripper_limits,
            started_s: t_s,
            holding: true,
            measured: current.is_some(),
            max_age_ns: (DEFAULT_MAX_COMMAND_AGE_S * 1e9) as i64,
            events: Vec::new(),
        })
    }

    /// Commands stamped more than `age_s` from the sink's clock are refused.
    pub fn with_max_command_age_s(mut self, age_s: f64) -> Self {
        self.max_age_ns = (age_s * 1e9).round() as i64;
        self
    }

    /// Why a command stamped `stamp_ns` is too old (or from the future) at `now_ns`, if it is.
    fn stale(&self, now_ns: i64, stamp_ns: i64) -> Option<String> {
        let age = now_ns.checked_sub(stamp_ns);
        match age {
            Some(a) if a.abs() <= self.max_age_ns => None,
            Some(a) if a > 0 => Some(format!(
                "stamped {:.3} s ago (FF_SINK_MAX_COMMAND_AGE_S = {:.3} s): too old to apply",
                a as f64 * 1e-9,
                self.max_age_ns as f64 * 1e-9
            )),
            Some(a) => Some(format!(
                "stamped {:.3} s in the future of the sink's clock (more than FF_SINK_MAX_COMMAND_AGE_S = {:.3} s): another clock?",
                -a as f64 * 1e-9,
                self.max_age_ns as f64 * 1e-9
            )),
            None => Some(format!("stamp {stamp_ns} ns is out of range")),
        }
    }

    /// The arm, to look at.
    pub fn arm_ref(&self) -> &A {
        &self.arm
    }

    /// The backend.
    pub fn arm(&mut self) -> &mut A {
        &mut self.arm
    }

    /// Events since the last call (clamped, refused, watchdog, estop, fault).
    pub fn take_events(&mut self) -> Vec<ControllerEvent> {
        std::mem::take(&mut self.events)
    }

    fn event(&mut self, t_s: f64, kind: ControllerEventKind, width: f64, detail: String) {
        match kind {
            ControllerEventKind::Clamped => tracing::debug!("{detail}"),
            _ => tracing::warn!(event = kind.as_str(), "{detail}"),
        }
        self.events.push(ControllerEvent {
            header: Header::new((t_s * 1e9) as i64, "base"),
            event: kind,
            target_force: 0.0,
            measured_force: 0.0,
            gripper_width_m: width,
            iteration: 0,
            force_unit: ForceUnit::Newton,
            detail,
        });
    }

    /// The arm's pose became known (simulator state arrived): steps are measured from it.
    pub fn pose_known(&mut self) -> Result<(), SinkError> {
        let current = self.arm.current_pose()?;
        if let (Some(p), false, true) = (current, self.guard.is_stopped(), self.holding) {
            self.guard.reset(p);
        }
        self.measured |= current.is_some();
        Ok(())
    }

    /// A target pose at `t_s`; returns what was sent, `None` if refused.
    pub fn on_pose(
        &mut self,
        t_s: f64,
        now_ns: i64,
        target: &EePose,
    ) -> Result<Option<Isometry3<f64>>, SinkError> {
        if let Some(why) = self.stale(now_ns, target.header.stamp_ns) {
            self.event(
                t_s,
                ControllerEventKind::Refused,
                0.0,
                format!("target refused: {why}"),
            );
            return Ok(None);
        }
        if !self.measured {
            self.event(
                t_s,
                ControllerEventKind::Refused,
                0.0,
                "target refused: the arm's pose is not known yet (no robot state from the simulator)".into(),
            );
            return Ok(None);
        }
        match self.guard.filter(t_s, &target.base_from_ee) {
            Ok((pose, limited)) => {
                if limited == Limited::Clamped {
                    let d =
                        (pose.translation.vector - target.base_from_ee.translation.vector).norm();
                    self.event(
                        t_s,
                        ControllerEventKind::Clamped,
                        0.0,
                        format!(
                            "target clamped by {:.1} mm to the workspace box / step limit",
                            d * 1e3
                        ),
                    );
                }
                self.arm.send_pose(&pose)?;
                self.holding = false;
                Ok(Some(pose))
            }
            Err(r) => {
                let hint = if r == Refusal::EStop {
                    " (restart the node to release it)"
                } else {
                    ""
                };
                self.event(
                    t_s,
                    ControllerEventKind::Refused,
                    0.0,
                    format!("target refused: {r}{hint}"),
                );
                Ok(None)
            }
        }
    }

    /// A gripper command at `t_s`; returns what was sent, `None` if refused.
    pub fn on_gripper(
        &mut self,
        t_s: f64,
        now_ns: i64,
        cmd: &GripperCommand,
    ) -> Result<Option<GripperCommand>, SinkError> {
        // a stop is applied whatever its age; anything else only while it is current
        if cmd.action != GripperAction::Stop
            && let Some(why) = self.stale(now_ns, cmd.header.stamp_ns)
        {
            self.event(
                t_s,
                ControllerEventKind::Refused,
                cmd.width_m,
                format!("gripper command refused: {why}"),
            );
            return Ok(None);
        }
        if self.guard.is_stopped() && cmd.action != GripperAction::Stop {
            self.event(
                t_s,
                ControllerEventKind::Refused,
                cmd.width_m,
                "gripper command refused: e-stop latched".into(),
            );
            return Ok(None);
        }
        let (out, clamped) = self.gripper_limits.filter(cmd);
        if clamped {
            self.event(
                t_s,
                ControllerEventKind::Clamped,
                out.width_m,
                format!(
                    "gripper command clamped to width {:.3} m, speed {:.3} m/s, force {:.1} N",
                    out.width_m, out.speed_m_s, out.force_n
                ),
            );
        }
        self.arm.gripper(&out)?;
        Ok(Some(out))
    }

    /// Periodic check at `t_s`: the watchdog stops the arm when targets stopped coming.
    pub fn on_tick(&mut self, t_s: f64) -> Result<bool, SinkError> {
        if !self.holding && self.guard.watchdog(t_s, self.started_s) {
            self.arm.hold()?;
            self.holding = true;
            let w = self.guard.limits().watchdog_s;
            self.event(
                t_s,
                ControllerEventKind::Watchdog,
                0.0,
                format!("no target for more than {w} s: arm stopped"),
            );
            return Ok(true);
        }
        Ok(false)
    }

    /// The e-stop: stop the arm and the gripper, refuse everything from now on.
    pub fn estop(&mut self, t_s: f64) -> Result<(), SinkError> {
        self.guard.estop();
        self.arm.hold()?;
        self.holding = true;
        let stop = GripperCommand {
            header: Header::new((t_s * 1e9) as i64, "base"),
            action: GripperAction::Stop,
            width_m: 0.0,
            speed_m_s: 0.0,
            force_n: 0.0,
            target_force: None,
        };
        self.arm.gripper(&stop)?;
        self.event(
            t_s,
            ControllerEventKind::EStop,
            0.0,
            "e-stop: arm and gripper stopped; commands refused until restart".into(),
        );
        Ok(())
    }

    /// Records a robot fault as an event (the node then stops).
    pub fn fault(&mut self, t_s: f64, e: &SinkError) {
        self.event(t_s, ControllerEventKind::Fault, 0.0, e.to_string());
    }
}

#[cfg(test)]
mod tests;
