//! The real robot: a Franka Panda through FCI with franka-rs (=0.4.0).
//!
//! Why franka-rs: pure Rust (no libfranka C++ build), Apache-2.0, speaks FCI v5 (Panda) and v10
//! (FR3), `Robot` is `Send + Sync` (the watchdog can stop it from another thread), typed errors
//! (reflexes arrive as `FrankaError::Control`), and a Cartesian target controller that runs the
//! 1 kHz loop on its own thread with jerk-limited smoothing, so pose targets at the policy's
//! 6-30 Hz become a motion within the arm's velocity/acceleration/jerk limits. Rejected:
//! libfranka-rs 0.9 (dormant since 2023, EUPL, `&mut self`, panics on NaN), franka_rust (needs
//! nightly, panics in constructors).
//!
//! Targets go to `start_cartesian_target_control` with `Backend::RobotController` (the robot's
//! own Cartesian pose controller); the gripper runs on a worker thread because the Franka Hand
//! blocks for a second or more per command, and `stop` reaches it directly.

use std::net::{TcpStream, ToSocketAddrs};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use feelforce_schemas::{ForceUnit, GripperAction, GripperCommand, Header, RobotState};
use franka::{
    Backend, CartesianTargetControl, FrankaError, Gripper, OtgLimits, RealtimeConfig, Robot,
    RobotOptions, TargetControlOptions,
};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};

use crate::{Arm, Config, SinkError};

/// FCI command port of the robot.
pub const ROBOT_PORT: u16 = 1337;
/// Command port of the Franka Hand.
pub const GRIPPER_PORT: u16 = 1338;

/// `host` or `host:port` -> `host:port`.
pub fn with_port(addr: &str, port: u16) -> String {
    if addr
        .rsplit_once(':')
        .is_some_and(|(_, p)| p.parse::<u16>().is_ok())
    {
        addr.to_string()
    } else {
        format!("{addr}:{port}")
    }
}

/// Fails fast when nothing answers at `addr` (a TCP connect to an unreachable robot could
/// otherwise hang for minutes).
pub fn probe(what: &'static str, addr: &str, timeout: Duration) -> Result<(), SinkError> {
    let err = |reason: String| SinkError::Connect {
        what,
        addr: addr.to_string(),
        reason,
    };
    let addrs: Vec<_> = addr
        .to_socket_addrs()
        .map_err(|e| err(format!("cannot resolve: {e}")))?
        .collect();
    let mut last = String::from("no address");
    for a in addrs {
        match TcpStream::connect_timeout(&a, timeout) {
            Ok(_) => return Ok(()),
            Err(e) => last = format!("{e} (after at most {:.1} s)", timeout.as_secs_f64()),
        }
    }
    Err(err(last))
}

/// `Robot::with_options` with a deadline: the handshake runs on a helper thread.
pub fn connect_within(
    addr: &str,
    realtime: RealtimeConfig,
    timeout: Duration,
) -> Result<Robot, SinkError> {
    let (tx, rx) = channel();
    let a = addr.to_string();
    std::thread::Builder::new()
        .name("fci-connect".into())
        .spawn(move || {
            let _ = tx.send(Robot::with_options(&a, RobotOptions::new(realtime)));
        })
        .map_err(|e| SinkError::Robot(format!("cannot start the connect thread: {e}")))?;
    let err = |reason: String| SinkError::Connect {
        what: "robot",
        addr: addr.to_string(),
        reason,
    };
    match rx.recv_timeout(timeout) {
        Ok(Ok(robot)) => Ok(robot),
        Ok(Err(FrankaError::Realtime(m))) => Err(SinkError::Config(format!(
            "{m}: FCI needs a realtime (PREEMPT_RT) kernel, as Franka requires; FF_SINK_REALTIME=false runs without it (emulators, tests - not a real arm)"
        ))),
        Ok(Err(e)) => Err(err(e.to_string())),
        Err(_) => Err(err(format!(
            "no FCI handshake answer within {:.1} s (something accepts the connection but does not speak FCI)",
            timeout.as_secs_f64()
        ))),
    }
}

/// Column-major 4x4 (`O_T_EE`) -> isometry.
pub fn isometry_from_col_major(m: &[f64; 16]) -> Isometry3<f64> {
    let r = Matrix3::new(m[0], m[4], m[8], m[1], m[5], m[9], m[2], m[6], m[10]);
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Isometry3::from_parts(Translation3::new(m[12], m[13], m[14]), rot)
}

/// Isometry -> column-major 4x4.
pub fn col_major_from_isometry(p: &Isometry3<f64>) -> [f64; 16] {
    let r = p.rotation.to_rotation_matrix();
    let m = r.matrix();
    let t = p.translation.vector;
    [
        m[(0, 0)],
        m[(1, 0)],
        m[(2, 0)],
        0.0,
        m[(0, 1)],
        m[(1, 1)],
        m[(2, 1)],
        0.0,
        m[(0, 2)],
        m[(1, 2)],
        m[(2, 2)],
        0.0,
        t.x,
        t.y,
        t.z,
        1.0,
    ]
}

fn robot_err(e: FrankaError) -> SinkError {
    match e {
        FrankaError::Control(c) => SinkError::Robot(format!("the robot aborted the motion: {c}")),
        FrankaError::Network(m) => SinkError::Robot(format!("connection to the robot lost: {m}")),
        other => SinkError::Robot(other.to_string()),
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct HandState {
    width_m: f64,
    closed: bool,
}

/// A Panda and its hand.
pub struct FciArm {
    robot: Arc<Robot>,
    control: Option<CartesianTargetControl>,
    limits: OtgLimits,
    max_deviation_m: f64,
    gripper: Option<Arc<Gripper>>,
    gripper_tx: Option<Sender<GripperCommand>>,
    hand: Arc<Mutex<HandState>>,
    hand_error: Arc<Mutex<Option<String>>>,
    last_state: Instant,
    state_period: Duration,
}

fn gripper_worker(
    gripper: Arc<Gripper>,
    rx: Receiver<GripperCommand>,
    hand: Arc<Mutex<HandState>>,
    error: Arc<Mutex<Option<String>>>,
) {
    while let Ok(mut cmd) = rx.recv() {
        // Only the latest command matters: the hand is slow (seconds per command).
        while let Ok(newer) = rx.try_recv() {
            cmd = newer;
        }
        let result = match cmd.action {
            GripperAction::Move => gripper.move_gripper(cmd.width_m, cmd.speed_m_s),
            GripperAction::Grasp => {
                gripper.grasp(cmd.width_m, cmd.speed_m_s, cmd.force_n, 0.005, 0.08)
            }
            GripperAction::Homing => gripper.homing(),
            GripperAction::Stop => gripper.stop(),
        };
        match result {
            Ok(ok) => {
                if !ok && cmd.action == GripperAction::Grasp {
                    tracing::warn!(
                        width_m = cmd.width_m,
                        force_n = cmd.force_n,
                        "the Franka Hand reports no object grasped"
                    );
                }
            }
            Err(e) => {
                let m = format!("Franka Hand {:?} failed: {e}", cmd.action);
                tracing::error!("{m}");
                *error.lock().unwrap_or_else(|p| p.into_inner()) = Some(m);
            }
        }
        if let Ok(s) = gripper.read_once() {
            *hand.lock().unwrap_or_else(|p| p.into_inner()) = HandState {
                width_m: s.width,
                closed: s.is_grasped || cmd.action == GripperAction::Grasp,
            };
        }
    }
}

impl FciArm {
    /// Connects to the robot (and its hand unless `gripper_ip` is `none`), failing within
    /// `connect_timeout_s` when nothing answers.
    pub fn connect(cfg: &Config) -> Result<Self, SinkError> {
        let timeout = Duration::from_secs_f64(cfg.connect_timeout_s);
        let robot_addr = with_port(&cfg.robot_ip, ROBOT_PORT);
        probe("robot", &robot_addr, timeout)?;
        // The network first (a peer that accepts TCP but never answers must not hang us), then,
        // if asked, again with realtime enforced (that check needs no network, but its error
        // would hide a missing robot).
        let mut robot = connect_within(&robot_addr, RealtimeConfig::Ignore, timeout)?;
        if cfg.realtime {
            drop(robot);
            robot = connect_within(&robot_addr, RealtimeConfig::Enforce, timeout)?;
        }
        let robot = Arc::new(robot);
        let hand = Arc::new(Mutex::new(HandState::default()));
        let hand_error = Arc::new(Mutex::new(None));
        let (gripper, gripper_tx) = match cfg.gripper_ip.as_deref() {
            Some("none") => (None, None),
            other => {
                let host = other.unwrap_or_else(|| {
                    cfg.robot_ip
                        .rsplit_once(':')
                        .map_or(cfg.robot_ip.as_str(), |(h, _)| h)
                });
                let addr = with_port(host, GRIPPER_PORT);
                probe("Franka Hand", &addr, timeout)?;
                let g = Arc::new(Gripper::new(&addr).map_err(|e| SinkError::Connect {
                    what: "Franka Hand",
                    addr: addr.clone(),
                    reason: e.to_string(),
                })?);
                if let Ok(s) = g.read_once() {
                    *hand.lock().unwrap_or_else(|p| p.into_inner()) = HandState {
                        width_m: s.width,
                        closed: s.is_grasped,
                    };
                }
                let (tx, rx) = channel();
                let (g2, h2, e2) = (Arc::clone(&g), Arc::clone(&hand), Arc::clone(&hand_error));
                std::thread::Builder::new()
                    .name("franka-hand".into())
                    .spawn(move || gripper_worker(g2, rx, h2, e2))
                    .map_err(|e| {
                        SinkError::Robot(format!("cannot start the gripper thread: {e}"))
                    })?;
                (Some(g), Some(tx))
            }
        };
        Ok(Self {
            robot,
            control: None,
            limits: OtgLimits {
                max_velocity: cfg.max_velocity_m_s,
                max_acceleration: 0.5,
                max_jerk: 20.0,
            },
            max_deviation_m: (0..3)
                .map(|a| (cfg.workspace_max[a] - cfg.workspace_min[a]).powi(2))
                .sum::<f64>()
                .sqrt()
                + 0.05,
            gripper,
            gripper_tx,
            hand,
            hand_error,
            last_state: Instant::now() - Duration::from_secs(1),
            state_period: Duration::from_millis(33),
        })
    }

    /// Fails when the motion loop ended (a reflex, a lost connection) or the hand failed.
    fn check(&mut self) -> Result<(), SinkError> {
        if let Some(m) = self
            .hand_error
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take()
        {
            return Err(SinkError::Robot(m));
        }
        if self.control.as_ref().is_some_and(|c| !c.is_running()) {
            let c = self.control.take().expect("checked");
            return match c.stop() {
                Err(e) => Err(robot_err(e)),
                Ok(()) => Err(SinkError::Robot(
                    "the motion loop ended unexpectedly".into(),
                )),
            };
        }
        Ok(())
    }

    fn measured(&self) -> Result<franka::RobotState, SinkError> {
        match &self.control {
            Some(c) => Ok(c.state()),
            // The UDP buffer holds ~50 states: after an idle spell the first read is old, the
            // second is fresh (as on a real robot).
            None => {
                self.robot.read_once().map_err(robot_err)?;
                self.robot.read_once().map_err(robot_err)
            }
        }
    }
}

impl Arm for FciArm {
    fn current_pose(&mut self) -> Result<Option<Isometry3<f64>>, SinkError> {
        Ok(Some(isometry_from_col_major(&self.measured()?.O_T_EE)))
    }

    fn send_pose(&mut self, p: &Isometry3<f64>) -> Result<(), SinkError> {
        self.check()?;
        if self.control.is_none() {
            // franka-rs's own guard ends the loop when the arm strays this far from where the
            // session started; the sink's workspace box is the real bound, so the guard is set
            // to the box's diagonal (any in-box target stays within it).
            let options = TargetControlOptions::default()
                .with_backend(Backend::RobotController)
                .with_limits(self.limits)
                .with_max_deviation(self.max_deviation_m)
                .with_max_angular_deviation(std::f64::consts::PI);
            self.control = Some(
                self.robot
                    .start_cartesian_target_control(options)
                    .map_err(robot_err)?,
            );
        }
        let c = self.control.as_ref().expect("started");
        c.set_pose(&col_major_from_isometry(p)).map_err(robot_err)?;
        Ok(())
    }

    fn hold(&mut self) -> Result<(), SinkError> {
        if let Some(c) = self.control.take() {
            // Stop where the arm is, not where the last target pointed.
            let here = c.state().O_T_EE;
            let _ = c.set_pose(&here);
            c.stop().map_err(robot_err)?;
        }
        Ok(())
    }

    fn gripper(&mut self, cmd: &GripperCommand) -> Result<(), SinkError> {
        self.check()?;
        let (Some(g), Some(tx)) = (&self.gripper, &self.gripper_tx) else {
            tracing::warn!(
                "gripper command ignored: no Franka Hand connected (FF_SINK_GRIPPER_IP=none)"
            );
            return Ok(());
        };
        if cmd.action == GripperAction::Stop {
            g.stop().map_err(robot_err)?;
        }
        tx.send(cmd.clone())
            .map_err(|_| SinkError::Robot("the gripper thread has stopped".into()))
    }

    fn state(&mut self) -> Result<Option<RobotState>, SinkError> {
        self.check()?;
        if self.last_state.elapsed() < self.state_period {
            return Ok(None);
        }
        self.last_state = Instant::now();
        let s = self.measured()?;
        let hand = *self.hand.lock().unwrap_or_else(|p| p.into_inner());
        Ok(Some(RobotState {
            header: Header::new(feelforce_dora::monotonic_ns(), "base"),
            base_from_ee: isometry_from_col_major(&s.O_T_EE),
            gripper_closed: hand.closed,
            gripper_width_m: hand.width_m,
            force: 0.0,
            force_unit: ForceUnit::Newton,
            keypoints: Vec::new(),
        }))
    }
}

impl Drop for FciArm {
    fn drop(&mut self) {
        let _ = self.hold();
    }
}
