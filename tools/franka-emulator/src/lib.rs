//! A loopback emulator of a Franka Panda (Franka Emika Robot, FCI protocol version 5) and its
//! Franka Hand, for tests of code that drives the arm through franka-rs.
//!
//! [`Emulator::start`] binds the robot's TCP command port and the gripper's TCP command port on
//! `127.0.0.1`, each on an ephemeral port, so tests run in parallel. A franka-rs client reaches
//! them with a `"host:port"` address, which `Robot::new`, `Robot::with_options` and
//! `Gripper::new` all accept ([`Emulator::robot_address`], [`Emulator::gripper_address`]).
//!
//! Every wire message is encoded and decoded with the public structs of `franka::wire`
//! (`wire::robot::v5` for the arm, `wire::gripper` for the hand, `wire::HeaderLayout` for the
//! framing); nothing here re-declares a layout.
//!
//! # The arm
//! * `Connect`: version 5 is accepted; any other version (franka-rs's `VersionPolicy::Auto`
//!   tries 10 first) is answered `kIncompatibleLibraryVersion` reporting 5, so the client
//!   reconnects as FCI v5.
//! * The state streams over UDP to the port the client announced, at about 1 kHz
//!   ([`EmulatorConfig::state_period`]). While a motion runs and the client has started
//!   answering, the stream is in lockstep: the next state leaves once the command answering the
//!   last one is in (or after [`EmulatorConfig::command_wait`]), so the echo in every state is
//!   the last command even on a loaded test machine.
//! * `Move` starts the requested motion generator and controller; the pose interface
//!   (`control_cartesian_pose`, target control with `Backend::RobotController`) is emulated in
//!   full: the commanded `O_T_EE_c` is echoed as `O_T_EE_c`, `O_T_EE_d` and `O_T_EE` (perfect
//!   tracking), its finite-differenced twist and acceleration as `O_dP_EE_c` / `O_dP_EE_d` and
//!   `O_ddP_EE_c`, which is what the client's rate limiter reads back. With
//!   [`EmulatorConfig::enforce_limits`] a command whose velocity, acceleration or jerk exceeds
//!   the FER's Cartesian limits raises a reflex, as the real control box would.
//!   The Cartesian velocity interface is integrated into the pose; the joint position and
//!   velocity interfaces are echoed in `q_d` / `q` / `dq_d`; torques are echoed in `tau_J_d`.
//! * `motion_generation_finished` ends the motion with `kSuccess`, `StopMove` preempts it.
//! * The setters (collision behaviour, impedances, `EE`, `K`, load, filters, guiding mode) are
//!   answered `kSuccess` (rejected while a motion runs, like the robot) and logged;
//!   `AutomaticErrorRecovery` clears a reflex.
//!
//! # The hand
//! `Connect` (gripper protocol 3), the state over UDP every
//! [`EmulatorConfig::gripper_state_period`], `Homing`, `Move`, `Grasp` and `Stop`. The width
//! follows a move or grasp at the commanded speed (the motion is shortened to at most
//! [`EmulatorConfig::gripper_max_motion_time`]) and the reply comes when it has arrived.
//!
//! # Faults
//! [`Emulator::inject_reflex`], [`Emulator::drop_udp`], [`Emulator::reject_move`] and
//! [`Emulator::fail_grasp`] act on the running emulator.
//!
//! # Not emulated
//! No dynamics, kinematics or contact: the joints do not follow a Cartesian motion and the pose
//! does not follow a joint motion; torques move nothing. No joint-space limit checks, no
//! packet-loss reflex (`communication_constraints_violation`), no path/goal deviation checks, no
//! virtual walls (`GetCartesianLimit` answers an inactive one), no model library
//! (`LoadModelLibrary` answers `kError`), no FCI v10 (FR3).

use std::io::{self, Read, Write};
use std::net::{Ipv4Addr, Shutdown, SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use franka::wire::gripper::{
    GRIPPER_VERSION, GraspRequest, GripperCommand, GripperCommandResponse, GripperConnectRequest,
    GripperConnectResponse, GripperConnectStatus, GripperMoveRequest, GripperState as WireGripper,
    GripperStatus,
};
use franka::wire::robot::v5;
use franka::wire::{HeaderLayout, f64s_to_f64, f64s_to_wire};
use franka::{ERROR_NAMES, GripperState, MoveControllerMode, RobotState};
use nalgebra::{Matrix3, Rotation3, Vector3};
use zerocopy::little_endian::{U16, U32, U64};
use zerocopy::{FromBytes, FromZeros, Immutable, IntoBytes, KnownLayout};

/// The FCI protocol version the emulated control box speaks.
pub const FCI_VERSION: u16 = v5::ROBOT_VERSION;

/// The nominal control cycle, s: the robot's 1 kHz, used for every finite difference.
const DELTA_T: f64 = 1e-3;

/// A plausible Panda home pose, column-major `O_T_EE`: x 0.307 m, y 0, z 0.487 m, the hand
/// pointing down (rotation `diag(1, -1, -1)`). It is, to a millimetre, the hand's pose at
/// [`READY_JOINTS`].
pub const HOME_POSE: [f64; 16] = [
    1.0, 0.0, 0.0, 0.0, //
    0.0, -1.0, 0.0, 0.0, //
    0.0, 0.0, -1.0, 0.0, //
    0.307, 0.0, 0.487, 1.0,
];

/// libfranka's "ready" joint configuration, rad.
pub const READY_JOINTS: [f64; 7] = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * std::f64::consts::FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_4,
];

/// What [`Emulator::start`] is told.
#[derive(Debug, Clone)]
pub struct EmulatorConfig {
    /// The initial `O_T_EE` (and `O_T_EE_c`, `O_T_EE_d`), column-major. Default [`HOME_POSE`].
    pub initial_pose: [f64; 16],
    /// The initial `q` / `q_d`, rad. Default [`READY_JOINTS`].
    pub initial_joints: [f64; 7],
    /// The initial gripper width, m. Default 0.08.
    pub initial_gripper_width: f64,
    /// The gripper's maximum width, m (what homing opens to). Default 0.08.
    pub gripper_max_width: f64,
    /// Period of the robot state stream. Default 1 ms.
    pub state_period: Duration,
    /// How long the next state waits, during a motion, for the command answering the last one
    /// before it is sent anyway. Default 20 ms.
    pub command_wait: Duration,
    /// Period of the gripper state stream. Default 10 ms.
    pub gripper_state_period: Duration,
    /// The longest a gripper move, grasp or homing takes, whatever its speed. Default 100 ms.
    pub gripper_max_motion_time: Duration,
    /// Raise a reflex when a Cartesian command exceeds [`CartesianRates::FER_LIMITS`], like
    /// the control box does. Default `true`.
    pub enforce_limits: bool,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        EmulatorConfig {
            initial_pose: HOME_POSE,
            initial_joints: READY_JOINTS,
            initial_gripper_width: 0.08,
            gripper_max_width: 0.08,
            state_period: Duration::from_millis(1),
            command_wait: Duration::from_millis(20),
            gripper_state_period: Duration::from_millis(10),
            gripper_max_motion_time: Duration::from_millis(100),
            enforce_limits: true,
        }
    }
}

impl EmulatorConfig {
    /// This configuration with `pose` as the initial `O_T_EE`.
    pub fn with_initial_pose(mut self, pose: [f64; 16]) -> Self {
        self.initial_pose = pose;
        self
    }

    /// This configuration with `width` as the initial gripper width.
    pub fn with_initial_gripper_width(mut self, width: f64) -> Self {
        self.initial_gripper_width = width;
        self
    }
}

/// One Cartesian command the arm received while a Cartesian motion ran.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandedPose {
    /// Robot time of the state the command answered (its `message_id`, in ms).
    pub robot_time_ms: u64,
    /// Wall time since the emulator started when the command arrived.
    pub received: Duration,
    /// The resulting pose, column-major `O_T_EE_c`.
    pub pose: [f64; 16],
    /// Whether the command carried `motion_generation_finished`.
    pub finished: bool,
}

/// Norms of the translational and rotational velocity, acceleration and jerk of the Cartesian
/// command stream, from finite differences over the 1 ms cycle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CartesianRates {
    /// m/s.
    pub velocity: f64,
    /// m/s^2.
    pub acceleration: f64,
    /// m/s^3.
    pub jerk: f64,
    /// rad/s.
    pub angular_velocity: f64,
    /// rad/s^2.
    pub angular_acceleration: f64,
    /// rad/s^3.
    pub angular_jerk: f64,
}

impl CartesianRates {
    /// The FER's Cartesian limits as libfranka 0.9.2's rate limiter has them
    /// (`include/franka/rate_limiting.h`, before its safety margins).
    pub const FER_LIMITS: CartesianRates = CartesianRates {
        velocity: 2.0,
        acceleration: 13.0,
        jerk: 6500.0,
        angular_velocity: 2.5,
        angular_acceleration: 25.0,
        angular_jerk: 12500.0,
    };

    /// The larger of each component.
    pub fn max(self, other: CartesianRates) -> CartesianRates {
        CartesianRates {
            velocity: self.velocity.max(other.velocity),
            acceleration: self.acceleration.max(other.acceleration),
            jerk: self.jerk.max(other.jerk),
            angular_velocity: self.angular_velocity.max(other.angular_velocity),
            angular_acceleration: self.angular_acceleration.max(other.angular_acceleration),
            angular_jerk: self.angular_jerk.max(other.angular_jerk),
        }
    }

    /// Whether every component is within `limits`.
    pub fn within(&self, limits: &CartesianRates) -> bool {
        self.violation(limits).is_none()
    }

    /// The robot error name of the first component above `limits`, with a description.
    fn violation(&self, limits: &CartesianRates) -> Option<(&'static str, String)> {
        let checks = [
            (
                self.velocity,
                limits.velocity,
                "cartesian_motion_generator_velocity_limits_violation",
                "translational velocity",
            ),
            (
                self.acceleration,
                limits.acceleration,
                "cartesian_motion_generator_velocity_discontinuity",
                "translational acceleration",
            ),
            (
                self.jerk,
                limits.jerk,
                "cartesian_motion_generator_acceleration_discontinuity",
                "translational jerk",
            ),
            (
                self.angular_velocity,
                limits.angular_velocity,
                "cartesian_motion_generator_velocity_limits_violation",
                "rotational velocity",
            ),
            (
                self.angular_acceleration,
                limits.angular_acceleration,
                "cartesian_motion_generator_velocity_discontinuity",
                "rotational acceleration",
            ),
            (
                self.angular_jerk,
                limits.angular_jerk,
                "cartesian_motion_generator_acceleration_discontinuity",
                "rotational jerk",
            ),
        ];
        checks
            .into_iter()
            .find(|(value, limit, _, _)| value.is_nan() || value > limit)
            .map(|(value, limit, name, what)| (name, format!("{what} {value} above {limit}")))
    }
}

/// The moving-collision and force thresholds of a `SetCollisionBehavior`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionBehavior {
    /// Nm.
    pub lower_torque_thresholds_acceleration: [f64; 7],
    /// Nm.
    pub upper_torque_thresholds_acceleration: [f64; 7],
    /// Nm.
    pub lower_torque_thresholds_nominal: [f64; 7],
    /// Nm.
    pub upper_torque_thresholds_nominal: [f64; 7],
    /// N, Nm.
    pub lower_force_thresholds_acceleration: [f64; 6],
    /// N, Nm.
    pub upper_force_thresholds_acceleration: [f64; 6],
    /// N, Nm.
    pub lower_force_thresholds_nominal: [f64; 6],
    /// N, Nm.
    pub upper_force_thresholds_nominal: [f64; 6],
}

/// A TCP command the arm received, with its arguments.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotCall {
    /// The handshake, with the version the client announced and its UDP port.
    Connect {
        /// Announced FCI version.
        version: u16,
        /// The client's UDP port.
        udp_port: u16,
    },
    /// A motion start; `None` for a mode number this protocol does not define.
    Move {
        /// The requested controller.
        controller: Option<MoveControllerMode>,
        /// The requested motion generator.
        generator: Option<v5::MoveMotionGeneratorMode>,
    },
    /// `StopMove` (`Robot::stop`, or a client cancelling a failed motion).
    StopMove,
    /// `GetCartesianLimit` for a virtual wall id.
    GetCartesianLimit(i32),
    /// `SetCollisionBehavior`.
    SetCollisionBehavior(Box<CollisionBehavior>),
    /// `SetJointImpedance`, `K_theta`.
    SetJointImpedance([f64; 7]),
    /// `SetCartesianImpedance`, `K_x`.
    SetCartesianImpedance([f64; 6]),
    /// `SetGuidingMode`.
    SetGuidingMode {
        /// Per Cartesian axis.
        guiding_mode: [bool; 6],
        /// The elbow flag.
        elbow: bool,
    },
    /// `SetEEToK`, `EE_T_K`.
    SetEEToK([f64; 16]),
    /// `SetNEToEE`, `NE_T_EE`.
    SetNEToEE([f64; 16]),
    /// `SetLoad`.
    SetLoad {
        /// kg.
        mass: f64,
        /// Centre of mass in the flange frame, m.
        center_of_mass: [f64; 3],
        /// Column-major, kg m^2.
        inertia: [f64; 9],
    },
    /// `SetFilters`, the five cut-off frequencies in the order of `Robot::set_filters`.
    SetFilters([f64; 5]),
    /// `AutomaticErrorRecovery`.
    AutomaticErrorRecovery,
    /// `LoadModelLibrary`.
    LoadModelLibrary,
}

/// A gripper command, with its arguments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GripperCall {
    /// `Gripper::homing`.
    Homing,
    /// `Gripper::move_gripper(width, speed)`.
    Move {
        /// m.
        width: f64,
        /// m/s.
        speed: f64,
    },
    /// `Gripper::grasp(width, speed, force, epsilon_inner, epsilon_outer)`.
    Grasp {
        /// m.
        width: f64,
        /// m/s.
        speed: f64,
        /// N.
        force: f64,
        /// m.
        epsilon_inner: f64,
        /// m.
        epsilon_outer: f64,
    },
    /// `Gripper::stop`.
    Stop,
}

/// The running emulator; dropping it closes every connection and joins its threads.
pub struct Emulator {
    shared: Arc<Shared>,
    robot_port: u16,
    gripper_port: u16,
    threads: Vec<JoinHandle<()>>,
}

impl std::fmt::Debug for Emulator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Emulator")
            .field("robot_port", &self.robot_port)
            .field("gripper_port", &self.gripper_port)
            .finish_non_exhaustive()
    }
}

impl Emulator {
    /// Binds the four sockets on `127.0.0.1` (ephemeral ports) and starts the threads.
    ///
    /// # Errors
    /// Whatever binding or spawning fails with.
    pub fn start(cfg: EmulatorConfig) -> io::Result<Emulator> {
        let robot_listener = TcpListener::bind((Ipv4Addr::LOCALHOST, 0))?;
        let gripper_listener = TcpListener::bind((Ipv4Addr::LOCALHOST, 0))?;
        let robot_udp = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0))?;
        let gripper_udp = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0))?;
        robot_listener.set_nonblocking(true)?;
        gripper_listener.set_nonblocking(true)?;
        let robot_port = robot_listener.local_addr()?.port();
        let gripper_port = gripper_listener.local_addr()?.port();

        let shared = Arc::new(Shared::new(cfg));
        let mut emulator = Emulator {
            shared: Arc::clone(&shared),
            robot_port,
            gripper_port,
            threads: Vec::new(),
        };
        let spawn = |name: &str, body: Box<dyn FnOnce() + Send>| {
            std::thread::Builder::new()
                .name(name.to_string())
                .spawn(body)
        };
        let s = Arc::clone(&shared);
        emulator.threads.push(spawn(
            "fci-emu-robot-tcp",
            Box::new(move || accept_loop(s, robot_listener, Side::Robot)),
        )?);
        let s = Arc::clone(&shared);
        emulator.threads.push(spawn(
            "fci-emu-gripper-tcp",
            Box::new(move || accept_loop(s, gripper_listener, Side::Gripper)),
        )?);
        let s = Arc::clone(&shared);
        emulator.threads.push(spawn(
            "fci-emu-robot-udp",
            Box::new(move || robot_udp_loop(s, robot_udp)),
        )?);
        let s = Arc::clone(&shared);
        emulator.threads.push(spawn(
            "fci-emu-gripper-udp",
            Box::new(move || gripper_udp_loop(s, gripper_udp)),
        )?);
        Ok(emulator)
    }

    /// The robot's TCP command port on `127.0.0.1`.
    pub fn robot_port(&self) -> u16 {
        self.robot_port
    }

    /// The gripper's TCP command port on `127.0.0.1`.
    pub fn gripper_port(&self) -> u16 {
        self.gripper_port
    }

    /// `"127.0.0.1:<robot_port>"`, what `franka::Robot::new` / `with_options` take.
    pub fn robot_address(&self) -> String {
        format!("127.0.0.1:{}", self.robot_port)
    }

    /// `"127.0.0.1:<gripper_port>"`, what `franka::Gripper::new` takes.
    pub fn gripper_address(&self) -> String {
        format!("127.0.0.1:{}", self.gripper_port)
    }

    /// Every pose commanded so far (Cartesian pose or velocity interface), oldest first.
    pub fn commanded_poses(&self) -> Vec<[f64; 16]> {
        lock(&self.shared.logs)
            .poses
            .iter()
            .map(|p| p.pose)
            .collect()
    }

    /// [`Emulator::commanded_poses`] with the time of each.
    pub fn commanded_pose_log(&self) -> Vec<CommandedPose> {
        lock(&self.shared.logs).poses.clone()
    }

    /// Every joint position command (joint position or velocity interface), oldest first.
    pub fn commanded_joint_positions(&self) -> Vec<[f64; 7]> {
        lock(&self.shared.logs).joints.clone()
    }

    /// The largest Cartesian rates the command stream has had.
    pub fn peak_rates(&self) -> CartesianRates {
        lock(&self.shared.logs).peak
    }

    /// Every Cartesian limit violation the arm saw (each raised a reflex with
    /// [`EmulatorConfig::enforce_limits`]).
    pub fn limit_violations(&self) -> Vec<String> {
        lock(&self.shared.logs).violations.clone()
    }

    /// Every TCP command the arm received, in order.
    pub fn robot_commands(&self) -> Vec<RobotCall> {
        lock(&self.shared.logs).robot_calls.clone()
    }

    /// Every gripper command received, in order (the handshake is not logged).
    pub fn gripper_commands(&self) -> Vec<GripperCall> {
        lock(&self.shared.logs).gripper_calls.clone()
    }

    /// Empties every log and resets [`Emulator::peak_rates`].
    pub fn clear_logs(&self) {
        *lock(&self.shared.logs) = Logs::default();
    }

    /// The arm's current state, as a client would decode it.
    pub fn robot_state(&self) -> RobotState {
        RobotState::from_wire_v5(&lock(&self.shared.robot).state)
    }

    /// The current `O_T_EE`, column-major.
    pub fn pose(&self) -> [f64; 16] {
        f64s_to_f64(&lock(&self.shared.robot).state.O_T_EE)
    }

    /// Whether a motion is running.
    pub fn is_moving(&self) -> bool {
        lock(&self.shared.robot).motion.is_some()
    }

    /// Whether a client completed the handshake and is connected to the arm.
    pub fn robot_connected(&self) -> bool {
        lock(&self.shared.robot).session.is_some()
    }

    /// The hand's current state.
    pub fn gripper_state(&self) -> GripperState {
        let mut sim = lock(&self.shared.gripper);
        sim.progress(Instant::now());
        GripperState::from(&sim.state)
    }

    /// The current gripper width, m.
    pub fn gripper_width(&self) -> f64 {
        self.gripper_state().width
    }

    /// A reflex (`cartesian_reflex`): the robot goes to `Reflex` with the error set in
    /// `current_errors` and `last_motion_errors`, a running motion ends with
    /// `kReflexAborted`, and every `Move` is refused until `AutomaticErrorRecovery`.
    pub fn inject_reflex(&self) {
        self.inject_reflex_with(&["cartesian_reflex"]);
    }

    /// [`Emulator::inject_reflex`] with these error names (of `franka::ERROR_NAMES`; unknown
    /// names are ignored, and none at all means `cartesian_reflex`).
    pub fn inject_reflex_with(&self, errors: &[&str]) {
        let mut indices: Vec<usize> = errors.iter().filter_map(|name| error_index(name)).collect();
        if indices.is_empty() {
            indices.extend(error_index("cartesian_reflex"));
        }
        lock(&self.shared.robot).raise_reflex(&indices);
    }

    /// Stops (`true`) or resumes (`false`) both UDP state streams, arm and hand: a lost link.
    pub fn drop_udp(&self, drop: bool) {
        self.drop_robot_udp(drop);
        self.drop_gripper_udp(drop);
    }

    /// Stops or resumes the arm's state stream only.
    pub fn drop_robot_udp(&self, drop: bool) {
        self.shared.drop_robot_udp.store(drop, Ordering::SeqCst);
    }

    /// Stops or resumes the hand's state stream only.
    pub fn drop_gripper_udp(&self, drop: bool) {
        self.shared.drop_gripper_udp.store(drop, Ordering::SeqCst);
    }

    /// Answers every `Move` with `kCommandNotPossibleRejected` while `true`.
    pub fn reject_move(&self, reject: bool) {
        self.shared.reject_move.store(reject, Ordering::SeqCst);
    }

    /// Makes every grasp find nothing while `true`: the fingers close and `Grasp` answers
    /// `kUnsuccessful`, which `Gripper::grasp` returns as `Ok(false)`.
    pub fn fail_grasp(&self, fail: bool) {
        self.shared.fail_grasp.store(fail, Ordering::SeqCst);
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        self.shared.close_streams();
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
        // An accept that raced the stop may have registered one more stream.
        self.shared.close_streams();
        let sessions = std::mem::take(&mut *lock(&self.shared.sessions));
        for thread in sessions {
            let _ = thread.join();
        }
    }
}

// -- Internals --------------------------------------------------------------------------------

fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(PoisonError::into_inner)
}

fn error_index(name: &str) -> Option<usize> {
    ERROR_NAMES.iter().position(|known| *known == name)
}

type Writer = Arc<Mutex<TcpStream>>;

/// Writes one response message (header and payload) for `command` / `command_id`.
fn reply(writer: &Writer, layout: HeaderLayout, command: u32, command_id: u32, payload: &[u8]) {
    let mut message = layout.encode_header(command, command_id, payload.len());
    message.extend_from_slice(payload);
    let mut stream = lock(writer);
    let _ = stream.write_all(&message);
    let _ = stream.flush();
}

/// A request whose payload is shorter than its type: the connection is closed.
#[derive(Debug)]
struct Malformed;

fn parse<T: FromBytes + KnownLayout + Immutable>(payload: &[u8]) -> Result<T, Malformed> {
    T::read_from_prefix(payload)
        .map(|(value, _rest)| value)
        .map_err(|_| Malformed)
}

/// Reads one whole message; `None` at the end of the stream.
fn read_message(
    stream: &mut TcpStream,
    layout: HeaderLayout,
) -> io::Result<Option<(u32, u32, Vec<u8>)>> {
    let mut header = vec![0u8; layout.header_len()];
    match stream.read_exact(&mut header) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => return Ok(None),
        Err(e) => return Err(e),
    }
    let Some((command, command_id, size)) = layout.decode_header(&header) else {
        return Ok(None);
    };
    let size = size as usize;
    if size < layout.header_len() || size > (1 << 20) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            "bad message size",
        ));
    }
    let mut payload = vec![0u8; size - layout.header_len()];
    stream.read_exact(&mut payload)?;
    Ok(Some((command, command_id, payload)))
}

#[derive(Debug, Default)]
struct Logs {
    poses: Vec<CommandedPose>,
    joints: Vec<[f64; 7]>,
    robot_calls: Vec<RobotCall>,
    gripper_calls: Vec<GripperCall>,
    violations: Vec<String>,
    peak: CartesianRates,
}

struct Shared {
    cfg: EmulatorConfig,
    stop: AtomicBool,
    drop_robot_udp: AtomicBool,
    drop_gripper_udp: AtomicBool,
    reject_move: AtomicBool,
    fail_grasp: AtomicBool,
    robot: Mutex<RobotSim>,
    gripper: Mutex<GripperSim>,
    logs: Arc<Mutex<Logs>>,
    /// A clone of every accepted stream, shut down on drop so that blocked reads return.
    streams: Mutex<Vec<TcpStream>>,
    sessions: Mutex<Vec<JoinHandle<()>>>,
    next_session: AtomicU64,
}

impl Shared {
    fn new(cfg: EmulatorConfig) -> Shared {
        let logs = Arc::new(Mutex::new(Logs::default()));
        let epoch = Instant::now();
        Shared {
            robot: Mutex::new(RobotSim::new(&cfg, Arc::clone(&logs), epoch)),
            gripper: Mutex::new(GripperSim::new(&cfg)),
            cfg,
            stop: AtomicBool::new(false),
            drop_robot_udp: AtomicBool::new(false),
            drop_gripper_udp: AtomicBool::new(false),
            reject_move: AtomicBool::new(false),
            fail_grasp: AtomicBool::new(false),
            logs,
            streams: Mutex::new(Vec::new()),
            sessions: Mutex::new(Vec::new()),
            next_session: AtomicU64::new(1),
        }
    }

    fn stopped(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }

    fn close_streams(&self) {
        for stream in lock(&self.streams).drain(..) {
            let _ = stream.shutdown(Shutdown::Both);
        }
    }

    fn log_robot(&self, call: RobotCall) {
        lock(&self.logs).robot_calls.push(call);
    }

    fn log_gripper(&self, call: GripperCall) {
        lock(&self.logs).gripper_calls.push(call);
    }
}

#[derive(Debug, Clone, Copy)]
enum Side {
    Robot,
    Gripper,
}

fn accept_loop(shared: Arc<Shared>, listener: TcpListener, side: Side) {
    while !shared.stopped() {
        match listener.accept() {
            Ok((stream, peer)) => {
                if shared.stopped() {
                    break;
                }
                let _ = stream.set_nonblocking(false);
                let _ = stream.set_nodelay(true);
                let Ok(clone) = stream.try_clone() else {
                    continue;
                };
                lock(&shared.streams).push(clone);
                let id = shared.next_session.fetch_add(1, Ordering::SeqCst);
                let s = Arc::clone(&shared);
                let thread = std::thread::Builder::new()
                    .name(format!("fci-emu-session-{id}"))
                    .spawn(move || match side {
                        Side::Robot => robot_session(s, stream, peer, id),
                        Side::Gripper => gripper_session(s, stream, peer, id),
                    });
                if let Ok(thread) = thread {
                    lock(&shared.sessions).push(thread);
                }
            }
            Err(_) => std::thread::sleep(Duration::from_millis(2)),
        }
    }
}

// -- The arm ----------------------------------------------------------------------------------

struct RobotSession {
    id: u64,
    writer: Writer,
    udp_target: SocketAddr,
}

struct Motion {
    move_id: u32,
    generator: v5::MoveMotionGeneratorMode,
    /// Commands received in this motion.
    commands: u64,
    /// Twist and acceleration of the last Cartesian command, the finite-difference reference.
    twist: [f64; 6],
    acceleration: [f64; 6],
}

struct RobotSim {
    state: v5::RobotState,
    session: Option<RobotSession>,
    motion: Option<Motion>,
    next_message_id: u64,
    last_sent_id: u64,
    /// A state went out during a motion and its command has not come back yet.
    awaiting_command: bool,
    limits: Option<CartesianRates>,
    logs: Arc<Mutex<Logs>>,
    epoch: Instant,
}

const IDENTITY: [f64; 16] = [
    1.0, 0.0, 0.0, 0.0, //
    0.0, 1.0, 0.0, 0.0, //
    0.0, 0.0, 1.0, 0.0, //
    0.0, 0.0, 0.0, 1.0,
];

/// The Franka Hand's flange-to-fingertip transform: 0.1034 m along z, turned -45 deg about z.
const HAND_F_T_NE: [f64; 16] = [
    std::f64::consts::FRAC_1_SQRT_2,
    -std::f64::consts::FRAC_1_SQRT_2,
    0.0,
    0.0,
    std::f64::consts::FRAC_1_SQRT_2,
    std::f64::consts::FRAC_1_SQRT_2,
    0.0,
    0.0,
    0.0,
    0.0,
    1.0,
    0.0,
    0.0,
    0.0,
    0.1034,
    1.0,
];

impl RobotSim {
    fn new(cfg: &EmulatorConfig, logs: Arc<Mutex<Logs>>, epoch: Instant) -> RobotSim {
        let mut s = v5::RobotState::new_zeroed();
        let pose = f64s_to_wire(&cfg.initial_pose);
        s.O_T_EE = pose;
        s.O_T_EE_d = pose;
        s.O_T_EE_c = pose;
        s.F_T_NE = f64s_to_wire(&HAND_F_T_NE);
        s.NE_T_EE = f64s_to_wire(&IDENTITY);
        s.F_T_EE = f64s_to_wire(&HAND_F_T_NE);
        s.EE_T_K = f64s_to_wire(&IDENTITY);
        s.m_ee = f64s_to_wire(&[0.73])[0];
        s.I_ee = f64s_to_wire(&[0.001, 0.0, 0.0, 0.0, 0.0025, 0.0, 0.0, 0.0, 0.0017]);
        s.F_x_Cee = f64s_to_wire(&[-0.01, 0.0, 0.03]);
        let q = f64s_to_wire(&cfg.initial_joints);
        s.q = q;
        s.q_d = q;
        s.theta = q;
        let elbow = f64s_to_wire(&[cfg.initial_joints[2], cfg.initial_joints[3].signum()]);
        s.elbow = elbow;
        s.elbow_d = elbow;
        s.elbow_c = elbow;
        s.O_ddP_O = f64s_to_wire(&[0.0, 0.0, -9.81]);
        s.robot_mode = v5::RobotMode::Idle.to_u8();
        s.motion_generator_mode = v5::MotionGeneratorMode::Idle.to_u8();
        s.controller_mode = v5::ControllerMode::JointImpedance.to_u8();
        RobotSim {
            state: s,
            session: None,
            motion: None,
            next_message_id: 1,
            last_sent_id: 0,
            awaiting_command: false,
            limits: cfg.enforce_limits.then_some(CartesianRates::FER_LIMITS),
            logs,
            epoch,
        }
    }

    fn reply_move(&self, move_id: u32, status: v5::MoveStatus) {
        if let Some(session) = &self.session {
            let response = v5::MoveResponse {
                status: status.to_u8(),
            };
            reply(
                &session.writer,
                HeaderLayout::Robot,
                v5::Command::Move.to_u32(),
                move_id,
                response.as_bytes(),
            );
        }
    }

    /// Ends the running motion (if any) with `status` and brings the modes back to idle.
    fn end_motion(&mut self, status: v5::MoveStatus) {
        if let Some(motion) = self.motion.take() {
            self.reply_move(motion.move_id, status);
        }
        let s = &mut self.state;
        s.motion_generator_mode = v5::MotionGeneratorMode::Idle.to_u8();
        s.controller_mode = v5::ControllerMode::JointImpedance.to_u8();
        if s.robot_mode == v5::RobotMode::Move.to_u8() {
            s.robot_mode = v5::RobotMode::Idle.to_u8();
        }
        let zero6 = f64s_to_wire(&[0.0; 6]);
        let zero7 = f64s_to_wire(&[0.0; 7]);
        s.O_dP_EE_c = zero6;
        s.O_dP_EE_d = zero6;
        s.O_ddP_EE_c = zero6;
        s.dq = zero7;
        s.dq_d = zero7;
        s.ddq_d = zero7;
        s.delbow_c = f64s_to_wire(&[0.0; 2]);
        s.ddelbow_c = f64s_to_wire(&[0.0; 2]);
        self.awaiting_command = false;
    }

    fn raise_reflex(&mut self, errors: &[usize]) {
        for &i in errors {
            self.state.errors[i] = 1;
            self.state.reflex_reason[i] = 1;
        }
        self.state.robot_mode = v5::RobotMode::Reflex.to_u8();
        self.end_motion(v5::MoveStatus::ReflexAborted);
    }

    fn start_motion(
        &mut self,
        move_id: u32,
        controller: MoveControllerMode,
        generator: v5::MoveMotionGeneratorMode,
    ) {
        use v5::MotionGeneratorMode as State;
        use v5::MoveMotionGeneratorMode as Requested;
        let s = &mut self.state;
        s.motion_generator_mode = match generator {
            Requested::JointPosition => State::JointPosition,
            Requested::JointVelocity => State::JointVelocity,
            Requested::CartesianPosition => State::CartesianPosition,
            Requested::CartesianVelocity => State::CartesianVelocity,
        }
        .to_u8();
        s.controller_mode = match controller {
            MoveControllerMode::JointImpedance => v5::ControllerMode::JointImpedance,
            MoveControllerMode::CartesianImpedance => v5::ControllerMode::CartesianImpedance,
            MoveControllerMode::ExternalController => v5::ControllerMode::ExternalController,
        }
        .to_u8();
        s.robot_mode = v5::RobotMode::Move.to_u8();
        s.reflex_reason = [0; v5::ERROR_COUNT];
        // The command starts where the robot is.
        s.O_T_EE_c = s.O_T_EE;
        s.q_d = s.q;
        self.motion = Some(Motion {
            move_id,
            generator,
            commands: 0,
            twist: [0.0; 6],
            acceleration: [0.0; 6],
        });
        self.awaiting_command = false;
    }

    /// One UDP robot command.
    fn command(&mut self, bytes: &[u8]) {
        let Ok(command) = v5::RobotCommand::read_from_bytes(bytes) else {
            return;
        };
        let Some(motion) = self.motion.as_mut() else {
            return;
        };
        let message_id = command.message_id.get();
        if message_id >= self.last_sent_id {
            self.awaiting_command = false;
        }
        motion.commands += 1;
        let generator = motion.generator;
        let motion_command = command.motion;
        let finished = motion_command.motion_generation_finished != 0;
        if self.state.controller_mode == v5::ControllerMode::ExternalController.to_u8() {
            self.state.tau_J_d = command.control.tau_J_d;
        }
        match generator {
            v5::MoveMotionGeneratorMode::CartesianPosition => {
                let pose = f64s_to_f64(&motion_command.O_T_EE_c);
                if !self.cartesian(pose, message_id, finished) {
                    return;
                }
            }
            v5::MoveMotionGeneratorMode::CartesianVelocity => {
                let twist = f64s_to_f64(&motion_command.O_dP_EE_c);
                let last = f64s_to_f64(&self.state.O_T_EE_c);
                let pose = integrate(&last, &twist);
                if !self.cartesian(pose, message_id, finished) {
                    return;
                }
            }
            v5::MoveMotionGeneratorMode::JointPosition => {
                let q = f64s_to_f64(&motion_command.q_c);
                self.joints(q, None);
            }
            v5::MoveMotionGeneratorMode::JointVelocity => {
                let dq = f64s_to_f64(&motion_command.dq_c);
                let q_d = f64s_to_f64(&self.state.q_d);
                let q = std::array::from_fn(|i| q_d[i] + dq[i] * DELTA_T);
                self.joints(q, Some(dq));
            }
        }
        if motion_command.valid_elbow != 0 {
            self.state.elbow_c = motion_command.elbow_c;
            self.state.elbow_d = motion_command.elbow_c;
            self.state.elbow = motion_command.elbow_c;
        }
        if finished {
            self.end_motion(v5::MoveStatus::Success);
        }
    }

    /// Applies a Cartesian command; `false` when it raised a reflex.
    fn cartesian(&mut self, pose: [f64; 16], message_id: u64, finished: bool) -> bool {
        if !is_pose(&pose) {
            let errors: Vec<usize> =
                error_index("cartesian_position_motion_generator_invalid_frame_flag")
                    .into_iter()
                    .collect();
            lock(&self.logs)
                .violations
                .push(format!("invalid pose {pose:?}"));
            self.raise_reflex(&errors);
            return false;
        }
        let Some(motion) = self.motion.as_mut() else {
            return false;
        };
        let last = f64s_to_f64(&self.state.O_T_EE_c);
        let twist = twist_between(&last, &pose);
        let acceleration: [f64; 6] =
            std::array::from_fn(|i| (twist[i] - motion.twist[i]) / DELTA_T);
        let jerk: [f64; 6] =
            std::array::from_fn(|i| (acceleration[i] - motion.acceleration[i]) / DELTA_T);
        motion.twist = twist;
        motion.acceleration = acceleration;
        let rates = CartesianRates {
            velocity: norm3(&twist[..3]),
            acceleration: norm3(&acceleration[..3]),
            jerk: norm3(&jerk[..3]),
            angular_velocity: norm3(&twist[3..]),
            angular_acceleration: norm3(&acceleration[3..]),
            angular_jerk: norm3(&jerk[3..]),
        };

        let s = &mut self.state;
        let wire_pose = f64s_to_wire(&pose);
        s.O_T_EE_c = wire_pose;
        s.O_T_EE_d = wire_pose;
        s.O_T_EE = wire_pose;
        s.O_dP_EE_c = f64s_to_wire(&twist);
        s.O_dP_EE_d = f64s_to_wire(&twist);
        s.O_ddP_EE_c = f64s_to_wire(&acceleration);

        let violation = {
            let mut logs = lock(&self.logs);
            logs.poses.push(CommandedPose {
                robot_time_ms: message_id,
                received: self.epoch.elapsed(),
                pose,
                finished,
            });
            logs.peak = logs.peak.max(rates);
            let violation = self.limits.and_then(|limits| rates.violation(&limits));
            if let Some((_, text)) = &violation {
                logs.violations.push(text.clone());
            }
            violation
        };
        if let Some((name, _)) = violation {
            let errors: Vec<usize> = error_index(name).into_iter().collect();
            self.raise_reflex(&errors);
            return false;
        }
        true
    }

    fn joints(&mut self, q: [f64; 7], dq: Option<[f64; 7]>) {
        let last = f64s_to_f64(&self.state.q_d);
        let last_dq = f64s_to_f64(&self.state.dq_d);
        let dq = dq.unwrap_or_else(|| std::array::from_fn(|i| (q[i] - last[i]) / DELTA_T));
        let ddq: [f64; 7] = std::array::from_fn(|i| (dq[i] - last_dq[i]) / DELTA_T);
        let s = &mut self.state;
        s.q_d = f64s_to_wire(&q);
        s.q = f64s_to_wire(&q);
        s.theta = f64s_to_wire(&q);
        s.dq_d = f64s_to_wire(&dq);
        s.dq = f64s_to_wire(&dq);
        s.ddq_d = f64s_to_wire(&ddq);
        lock(&self.logs).joints.push(q);
    }
}

fn norm3(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn rotation(pose: &[f64; 16]) -> Matrix3<f64> {
    Matrix3::new(
        pose[0], pose[4], pose[8], //
        pose[1], pose[5], pose[9], //
        pose[2], pose[6], pose[10],
    )
}

/// A finite, homogeneous pose with an orthonormal rotation block.
fn is_pose(pose: &[f64; 16]) -> bool {
    if pose.iter().any(|v| !v.is_finite()) {
        return false;
    }
    if pose[3] != 0.0 || pose[7] != 0.0 || pose[11] != 0.0 || pose[15] != 1.0 {
        return false;
    }
    let r = rotation(pose);
    (r.transpose() * r - Matrix3::identity()).abs().max() < 1e-3 && r.determinant() > 0.0
}

/// The twist from `from` to `to` over one cycle: translation difference and the base-frame
/// rotation vector of `R_to * R_from^T`, both divided by the cycle.
fn twist_between(from: &[f64; 16], to: &[f64; 16]) -> [f64; 6] {
    let delta = rotation(to) * rotation(from).transpose();
    let w = Rotation3::from_matrix(&delta).scaled_axis();
    [
        (to[12] - from[12]) / DELTA_T,
        (to[13] - from[13]) / DELTA_T,
        (to[14] - from[14]) / DELTA_T,
        w[0] / DELTA_T,
        w[1] / DELTA_T,
        w[2] / DELTA_T,
    ]
}

/// `pose` moved by `twist` for one cycle.
fn integrate(pose: &[f64; 16], twist: &[f64; 6]) -> [f64; 16] {
    let turn = Rotation3::from_scaled_axis(Vector3::new(twist[3], twist[4], twist[5]) * DELTA_T);
    let r = turn.matrix() * rotation(pose);
    let mut out = *pose;
    for col in 0..3 {
        for row in 0..3 {
            out[col * 4 + row] = r[(row, col)];
        }
    }
    for i in 0..3 {
        out[12 + i] = pose[12 + i] + twist[i] * DELTA_T;
    }
    out
}

fn robot_session(shared: Arc<Shared>, mut stream: TcpStream, peer: SocketAddr, id: u64) {
    let writer: Writer = match stream.try_clone() {
        Ok(clone) => Arc::new(Mutex::new(clone)),
        Err(_) => return,
    };
    while let Ok(Some((command, command_id, payload))) =
        read_message(&mut stream, HeaderLayout::Robot)
    {
        if shared.stopped() {
            break;
        }
        let handled = robot_request(&shared, id, &writer, peer, command, command_id, &payload);
        if handled.is_err() {
            break;
        }
    }
    let _ = stream.shutdown(Shutdown::Both);
    let mut sim = lock(&shared.robot);
    if sim.session.as_ref().is_some_and(|s| s.id == id) {
        sim.end_motion(v5::MoveStatus::Aborted);
        sim.session = None;
    }
}

fn robot_request(
    shared: &Shared,
    session: u64,
    writer: &Writer,
    peer: SocketAddr,
    command: u32,
    command_id: u32,
    payload: &[u8],
) -> Result<(), Malformed> {
    use v5::Command as C;
    let kind = C::from_u32(command).ok_or(Malformed)?;
    let respond = |bytes: &[u8]| reply(writer, HeaderLayout::Robot, command, command_id, bytes);
    let mut sim = lock(&shared.robot);
    let active = sim.session.as_ref().is_some_and(|s| s.id == session);
    let setter_status = if active && sim.motion.is_none() {
        v5::GetterSetterStatus::Success
    } else {
        v5::GetterSetterStatus::CommandNotPossibleRejected
    };
    let setter = v5::GetterSetterResponse {
        status: setter_status.to_u8(),
    };
    match kind {
        C::Connect => {
            let request: v5::ConnectRequest = parse(payload)?;
            let version = request.version.get();
            let udp_port = request.udp_port.get();
            shared.log_robot(RobotCall::Connect { version, udp_port });
            let status = if version == FCI_VERSION {
                // A new session replaces the old one, and ends whatever it was doing.
                sim.end_motion(v5::MoveStatus::Aborted);
                sim.session = Some(RobotSession {
                    id: session,
                    writer: Arc::clone(writer),
                    udp_target: SocketAddr::new(peer.ip(), udp_port),
                });
                v5::ConnectStatus::Success
            } else {
                v5::ConnectStatus::IncompatibleLibraryVersion
            };
            respond(v5::ConnectResponse::new(status, FCI_VERSION).as_bytes());
        }
        C::Move => {
            let request: v5::MoveRequest = parse(payload)?;
            let controller = MoveControllerMode::from_u32(request.controller_mode.get());
            let generator =
                v5::MoveMotionGeneratorMode::from_u32(request.motion_generator_mode.get());
            shared.log_robot(RobotCall::Move {
                controller,
                generator,
            });
            let possible = active
                && !shared.reject_move.load(Ordering::SeqCst)
                && sim.motion.is_none()
                && sim.state.robot_mode == v5::RobotMode::Idle.to_u8();
            let status = match (controller, generator) {
                (Some(controller), Some(generator)) if possible => {
                    sim.start_motion(command_id, controller, generator);
                    v5::MoveStatus::MotionStarted
                }
                (None, _) | (_, None) if possible => v5::MoveStatus::InvalidArgumentRejected,
                _ => v5::MoveStatus::CommandNotPossibleRejected,
            };
            respond(
                v5::MoveResponse {
                    status: status.to_u8(),
                }
                .as_bytes(),
            );
        }
        C::StopMove => {
            shared.log_robot(RobotCall::StopMove);
            let status = if sim.motion.is_some() {
                sim.end_motion(v5::MoveStatus::Preempted);
                v5::StopMoveStatus::Success
            } else if sim.state.robot_mode == v5::RobotMode::Reflex.to_u8() {
                v5::StopMoveStatus::ReflexAborted
            } else {
                v5::StopMoveStatus::Success
            };
            respond(
                v5::StopMoveResponse {
                    status: status.to_u8(),
                }
                .as_bytes(),
            );
        }
        C::GetCartesianLimit => {
            let request: v5::GetCartesianLimitRequest = parse(payload)?;
            shared.log_robot(RobotCall::GetCartesianLimit(request.id.get()));
            let mut response = v5::GetCartesianLimitResponse::new_zeroed();
            response.status = v5::GetterSetterStatus::Success.to_u8();
            response.object_frame = f64s_to_wire(&IDENTITY);
            respond(response.as_bytes());
        }
        C::SetCollisionBehavior => {
            let r: v5::SetCollisionBehaviorRequest = parse(payload)?;
            shared.log_robot(RobotCall::SetCollisionBehavior(Box::new(
                CollisionBehavior {
                    lower_torque_thresholds_acceleration: f64s_to_f64(
                        &r.lower_torque_thresholds_acceleration,
                    ),
                    upper_torque_thresholds_acceleration: f64s_to_f64(
                        &r.upper_torque_thresholds_acceleration,
                    ),
                    lower_torque_thresholds_nominal: f64s_to_f64(
                        &r.lower_torque_thresholds_nominal,
                    ),
                    upper_torque_thresholds_nominal: f64s_to_f64(
                        &r.upper_torque_thresholds_nominal,
                    ),
                    lower_force_thresholds_acceleration: f64s_to_f64(
                        &r.lower_force_thresholds_acceleration,
                    ),
                    upper_force_thresholds_acceleration: f64s_to_f64(
                        &r.upper_force_thresholds_acceleration,
                    ),
                    lower_force_thresholds_nominal: f64s_to_f64(&r.lower_force_thresholds_nominal),
                    upper_force_thresholds_nominal: f64s_to_f64(&r.upper_force_thresholds_nominal),
                },
            )));
            respond(setter.as_bytes());
        }
        C::SetJointImpedance => {
            let r: v5::SetJointImpedanceRequest = parse(payload)?;
            shared.log_robot(RobotCall::SetJointImpedance(f64s_to_f64(&r.K_theta)));
            respond(setter.as_bytes());
        }
        C::SetCartesianImpedance => {
            let r: v5::SetCartesianImpedanceRequest = parse(payload)?;
            shared.log_robot(RobotCall::SetCartesianImpedance(f64s_to_f64(&r.K_x)));
            respond(setter.as_bytes());
        }
        C::SetGuidingMode => {
            let r: v5::SetGuidingModeRequest = parse(payload)?;
            shared.log_robot(RobotCall::SetGuidingMode {
                guiding_mode: r.guiding_mode.map(|g| g != 0),
                elbow: r.nullspace != 0,
            });
            respond(setter.as_bytes());
        }
        C::SetEEToK => {
            let r: v5::SetEEToKRequest = parse(payload)?;
            shared.log_robot(RobotCall::SetEEToK(f64s_to_f64(&r.EE_T_K)));
            if setter_status == v5::GetterSetterStatus::Success {
                sim.state.EE_T_K = r.EE_T_K;
            }
            respond(setter.as_bytes());
        }
        C::SetNEToEE => {
            let r: v5::SetNEToEERequest = parse(payload)?;
            shared.log_robot(RobotCall::SetNEToEE(f64s_to_f64(&r.NE_T_EE)));
            if setter_status == v5::GetterSetterStatus::Success {
                sim.state.NE_T_EE = r.NE_T_EE;
            }
            respond(setter.as_bytes());
        }
        C::SetLoad => {
            let r: v5::SetLoadRequest = parse(payload)?;
            shared.log_robot(RobotCall::SetLoad {
                mass: r.m_load.get(),
                center_of_mass: f64s_to_f64(&r.F_x_Cload),
                inertia: f64s_to_f64(&r.I_load),
            });
            if setter_status == v5::GetterSetterStatus::Success {
                sim.state.m_load = r.m_load;
                sim.state.F_x_Cload = r.F_x_Cload;
                sim.state.I_load = r.I_load;
            }
            respond(setter.as_bytes());
        }
        C::SetFilters => {
            let r: v5::SetFiltersRequest = parse(payload)?;
            shared.log_robot(RobotCall::SetFilters([
                r.joint_position_filter_frequency.get(),
                r.joint_velocity_filter_frequency.get(),
                r.cartesian_position_filter_frequency.get(),
                r.cartesian_velocity_filter_frequency.get(),
                r.controller_filter_frequency.get(),
            ]));
            respond(setter.as_bytes());
        }
        C::AutomaticErrorRecovery => {
            shared.log_robot(RobotCall::AutomaticErrorRecovery);
            let status = if sim.motion.is_some() || !active {
                v5::AutomaticErrorRecoveryStatus::CommandNotPossibleRejected
            } else {
                sim.state.errors = [0; v5::ERROR_COUNT];
                sim.state.robot_mode = v5::RobotMode::Idle.to_u8();
                v5::AutomaticErrorRecoveryStatus::Success
            };
            respond(
                v5::AutomaticErrorRecoveryResponse {
                    status: status.to_u8(),
                }
                .as_bytes(),
            );
        }
        C::LoadModelLibrary => {
            let _request: v5::LoadModelLibraryRequest = parse(payload)?;
            shared.log_robot(RobotCall::LoadModelLibrary);
            let response = v5::LoadModelLibraryResponse {
                status: v5::LoadModelLibraryStatus::Error.to_u8(),
            };
            respond(response.as_bytes());
        }
    }
    Ok(())
}

fn robot_udp_loop(shared: Arc<Shared>, socket: UdpSocket) {
    let period = shared.cfg.state_period;
    let wait = shared.cfg.command_wait;
    let mut buffer = [0u8; 4096];
    let mut last_sent = Instant::now();
    while !shared.stopped() {
        let awaiting = lock(&shared.robot).awaiting_command;
        let now = Instant::now();
        if awaiting {
            // Block on the socket: the command wakes it at once. (A socket timeout is only as
            // fine as the kernel's tick, so it is used for this deadline and nothing else.)
            let deadline = last_sent + wait;
            if now < deadline {
                let _ = socket.set_read_timeout(Some(deadline - now));
                if let Ok((n, _from)) = socket.recv_from(&mut buffer) {
                    lock(&shared.robot).command(&buffer[..n]);
                }
                continue;
            }
        } else if now < last_sent + period {
            std::thread::sleep(last_sent + period - now);
        }
        // Whatever came in meanwhile, then the next state.
        if socket.set_nonblocking(true).is_ok() {
            while let Ok((n, _from)) = socket.recv_from(&mut buffer) {
                lock(&shared.robot).command(&buffer[..n]);
            }
            let _ = socket.set_nonblocking(false);
        }
        last_sent = Instant::now();
        send_robot_state(&shared, &socket);
    }
}

fn send_robot_state(shared: &Shared, socket: &UdpSocket) {
    let mut sim = lock(&shared.robot);
    let Some(target) = sim.session.as_ref().map(|s| s.udp_target) else {
        return;
    };
    if shared.drop_robot_udp.load(Ordering::SeqCst) {
        sim.awaiting_command = false;
        return;
    }
    let id = sim.next_message_id;
    sim.next_message_id += 1;
    sim.state.message_id = U64::new(id);
    let moving = sim.motion.is_some();
    sim.state.control_command_success_rate = f64s_to_wire(&[if moving { 1.0 } else { 0.0 }])[0];
    let _ = socket.send_to(sim.state.as_bytes(), target);
    sim.last_sent_id = id;
    sim.awaiting_command = sim.motion.as_ref().is_some_and(|m| m.commands > 0);
}

// -- The hand ---------------------------------------------------------------------------------

struct GripperSession {
    id: u64,
    udp_target: SocketAddr,
}

/// A running move, grasp or homing.
struct GripperOp {
    from: f64,
    to: f64,
    started: Instant,
    duration: Duration,
    grasped: bool,
    status: GripperStatus,
    writer: Writer,
    command: u32,
    command_id: u32,
}

struct GripperSim {
    state: WireGripper,
    session: Option<GripperSession>,
    op: Option<GripperOp>,
    next_message_id: u32,
    max_motion_time: Duration,
}

impl GripperSim {
    fn new(cfg: &EmulatorConfig) -> GripperSim {
        let mut state = WireGripper::new_zeroed();
        state.width = f64s_to_wire(&[cfg.initial_gripper_width])[0];
        state.max_width = f64s_to_wire(&[cfg.gripper_max_width])[0];
        state.temperature = U16::new(30);
        GripperSim {
            state,
            session: None,
            op: None,
            next_message_id: 1,
            max_motion_time: cfg.gripper_max_motion_time,
        }
    }

    fn width(&self) -> f64 {
        self.state.width.get()
    }

    fn set_width(&mut self, width: f64) {
        self.state.width = f64s_to_wire(&[width])[0];
    }

    /// Moves the fingers along the running operation and answers it once it has arrived.
    fn progress(&mut self, now: Instant) {
        let Some(op) = &self.op else {
            return;
        };
        let elapsed = now.saturating_duration_since(op.started);
        if elapsed >= op.duration {
            let op = self.op.take().expect("checked above");
            self.set_width(op.to);
            self.state.is_grasped = u8::from(op.grasped);
            respond_gripper(&op.writer, op.command, op.command_id, op.status);
        } else {
            let fraction = elapsed.as_secs_f64() / op.duration.as_secs_f64();
            let width = op.from + (op.to - op.from) * fraction;
            self.set_width(width);
        }
    }

    /// Aborts the running operation where the fingers are.
    fn abort(&mut self) {
        self.progress(Instant::now());
        if let Some(op) = self.op.take() {
            self.state.is_grasped = 0;
            respond_gripper(
                &op.writer,
                op.command,
                op.command_id,
                GripperStatus::Aborted,
            );
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn begin(
        &mut self,
        to: f64,
        speed: f64,
        grasped: bool,
        status: GripperStatus,
        writer: &Writer,
        command: u32,
        command_id: u32,
    ) {
        self.abort();
        let from = self.width();
        let natural = if speed > 0.0 {
            (to - from).abs() / speed
        } else {
            f64::INFINITY
        };
        let duration = Duration::from_secs_f64(natural.min(self.max_motion_time.as_secs_f64()));
        self.state.is_grasped = 0;
        self.op = Some(GripperOp {
            from,
            to,
            started: Instant::now(),
            duration,
            grasped,
            status,
            writer: Arc::clone(writer),
            command,
            command_id,
        });
        self.progress(Instant::now());
    }
}

fn respond_gripper(writer: &Writer, command: u32, command_id: u32, status: GripperStatus) {
    let response = GripperCommandResponse {
        status: U16::new(status.to_u16()),
    };
    reply(
        writer,
        HeaderLayout::Gripper,
        command,
        command_id,
        response.as_bytes(),
    );
}

fn gripper_session(shared: Arc<Shared>, mut stream: TcpStream, peer: SocketAddr, id: u64) {
    let writer: Writer = match stream.try_clone() {
        Ok(clone) => Arc::new(Mutex::new(clone)),
        Err(_) => return,
    };
    while let Ok(Some((command, command_id, payload))) =
        read_message(&mut stream, HeaderLayout::Gripper)
    {
        if shared.stopped() {
            break;
        }
        if gripper_request(&shared, id, &writer, peer, command, command_id, &payload).is_err() {
            break;
        }
    }
    let _ = stream.shutdown(Shutdown::Both);
    let mut sim = lock(&shared.gripper);
    if sim.session.as_ref().is_some_and(|s| s.id == id) {
        sim.progress(Instant::now());
        sim.op = None;
        sim.session = None;
    }
}

fn gripper_request(
    shared: &Shared,
    session: u64,
    writer: &Writer,
    peer: SocketAddr,
    command: u32,
    command_id: u32,
    payload: &[u8],
) -> Result<(), Malformed> {
    let kind = GripperCommand::from_u16(command as u16).ok_or(Malformed)?;
    let mut sim = lock(&shared.gripper);
    let max_width = sim.state.max_width.get();
    let valid_width = |w: f64| w.is_finite() && (0.0..=max_width + 1e-6).contains(&w);
    match kind {
        GripperCommand::Connect => {
            let request: GripperConnectRequest = parse(payload)?;
            let status = if request.version.get() == GRIPPER_VERSION {
                sim.abort();
                sim.session = Some(GripperSession {
                    id: session,
                    udp_target: SocketAddr::new(peer.ip(), request.udp_port.get()),
                });
                GripperConnectStatus::Success
            } else {
                GripperConnectStatus::IncompatibleLibraryVersion
            };
            let response = GripperConnectResponse {
                status: U16::new(status.to_u16()),
                version: U16::new(GRIPPER_VERSION),
            };
            reply(
                writer,
                HeaderLayout::Gripper,
                command,
                command_id,
                response.as_bytes(),
            );
        }
        GripperCommand::Homing => {
            shared.log_gripper(GripperCall::Homing);
            sim.begin(
                max_width,
                0.0,
                false,
                GripperStatus::Success,
                writer,
                command,
                command_id,
            );
        }
        GripperCommand::Move => {
            let r: GripperMoveRequest = parse(payload)?;
            let (width, speed) = (r.width.get(), r.speed.get());
            shared.log_gripper(GripperCall::Move { width, speed });
            if valid_width(width) && speed.is_finite() && speed > 0.0 {
                let status = GripperStatus::Success;
                sim.begin(width, speed, false, status, writer, command, command_id);
            } else {
                respond_gripper(writer, command, command_id, GripperStatus::Fail);
            }
        }
        GripperCommand::Grasp => {
            let r: GraspRequest = parse(payload)?;
            let (width, speed, force) = (r.width.get(), r.speed.get(), r.force.get());
            shared.log_gripper(GripperCall::Grasp {
                width,
                speed,
                force,
                epsilon_inner: r.epsilon_inner.get(),
                epsilon_outer: r.epsilon_outer.get(),
            });
            if valid_width(width) && speed.is_finite() && speed > 0.0 && force.is_finite() {
                if shared.fail_grasp.load(Ordering::SeqCst) {
                    // Nothing between the fingers: they close all the way.
                    let status = GripperStatus::Unsuccessful;
                    sim.begin(0.0, speed, false, status, writer, command, command_id);
                } else {
                    let status = GripperStatus::Success;
                    sim.begin(width, speed, true, status, writer, command, command_id);
                }
            } else {
                respond_gripper(writer, command, command_id, GripperStatus::Fail);
            }
        }
        GripperCommand::Stop => {
            shared.log_gripper(GripperCall::Stop);
            sim.abort();
            respond_gripper(writer, command, command_id, GripperStatus::Success);
        }
    }
    Ok(())
}

fn gripper_udp_loop(shared: Arc<Shared>, socket: UdpSocket) {
    let period = shared.cfg.gripper_state_period;
    let mut next_state = Instant::now();
    while !shared.stopped() {
        let now = Instant::now();
        {
            let mut sim = lock(&shared.gripper);
            sim.progress(now);
            if now >= next_state {
                next_state = now + period;
                let target = sim.session.as_ref().map(|s| s.udp_target);
                if let Some(target) = target
                    && !shared.drop_gripper_udp.load(Ordering::SeqCst)
                {
                    let id = sim.next_message_id;
                    sim.next_message_id = id.wrapping_add(1);
                    sim.state.message_id = U32::new(id);
                    let _ = socket.send_to(sim.state.as_bytes(), target);
                }
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}
