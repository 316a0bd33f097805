//! The FCI v5 loopback emulator against the real franka-rs client: handshake, state, a
//! Cartesian target-control motion, the gripper, and the injected faults. Every client call
//! runs under a deadline, so a protocol mistake fails the test instead of hanging it.

use std::sync::Arc;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use feelforce_franka_emulator::{
    CartesianRates, Emulator, EmulatorConfig, GripperCall, HOME_POSE, RobotCall,
};
use franka::{
    Backend, FciVersion, FrankaError, Gripper, MoveStatus, RealtimeConfig, Robot, RobotMode,
    RobotOptions, TargetControlOptions, VersionPolicy,
};

/// Runs `f` on its own thread and panics if it has not returned within `seconds`.
fn within<T: Send + 'static>(
    seconds: f64,
    what: &str,
    f: impl FnOnce() -> T + Send + 'static,
) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(Duration::from_secs_f64(seconds)) {
        Ok(value) => value,
        Err(_) => panic!("{what} did not finish within {seconds} s"),
    }
}

/// Polls `condition` every 5 ms for at most `seconds`.
fn wait_until(seconds: f64, mut condition: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + Duration::from_secs_f64(seconds);
    while Instant::now() < deadline {
        if condition() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    condition()
}

fn emulator() -> Emulator {
    Emulator::start(EmulatorConfig::default()).expect("emulator starts")
}

/// `Robot::with_options` as an FER client connects: FCI v5 exactly, no realtime requirement.
fn connect(emulator: &Emulator) -> Arc<Robot> {
    let address = emulator.robot_address();
    within(5.0, "connect", move || {
        let options = RobotOptions::new(RealtimeConfig::Ignore)
            .with_version(VersionPolicy::Exact(FciVersion::V5));
        Arc::new(Robot::with_options(&address, options).expect("connects"))
    })
}

/// Target control on the robot's own Cartesian impedance controller, streaming poses.
fn pose_stream_options() -> TargetControlOptions {
    TargetControlOptions {
        backend: Backend::RobotController,
        ..Default::default()
    }
}

/// The current state. Like a real FER the emulator streams 1 kHz whether anyone listens or not,
/// so after the client has been idle for more than its UDP receive buffer holds (a few tens of
/// ms of states), the first `read_once` drains the buffer and returns the newest state *in it*,
/// which is old; the second is fresh.
fn fresh_state(robot: &Robot) -> franka::FrankaResult<franka::RobotState> {
    robot.read_once()?;
    robot.read_once()
}

fn translation(pose: &[f64; 16]) -> [f64; 3] {
    [pose[12], pose[13], pose[14]]
}

fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn close(a: &[f64; 16], b: &[f64; 16], tolerance: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tolerance)
}

#[test]
fn handshake_state_and_setters() {
    let emulator = emulator();
    let address = emulator.robot_address();
    // The default policy probes FCI v10 first; the emulator refuses it with version 5 and the
    // client reconnects as v5.
    let robot = within(5.0, "auto-version connect", move || {
        Robot::new(&address, RealtimeConfig::Ignore).expect("connects")
    });
    assert_eq!(robot.fci_version(), FciVersion::V5);
    assert_eq!(robot.server_version(), 5);

    let state = within(5.0, "read_once", {
        let robot = Arc::new(robot);
        move || {
            let state = robot.read_once().expect("state");
            robot
                .set_collision_behavior_simple([20.0; 7], [40.0; 7], [20.0; 6], [40.0; 6])
                .expect("collision behaviour");
            robot
                .set_joint_impedance([3000.0, 3000.0, 3000.0, 2500.0, 2500.0, 2000.0, 2000.0])
                .expect("joint impedance");
            robot
                .set_cartesian_impedance([3000.0, 3000.0, 3000.0, 300.0, 300.0, 300.0])
                .expect("cartesian impedance");
            robot.automatic_error_recovery().expect("recovery");
            state
        }
    });
    assert!(
        close(&state.O_T_EE, &HOME_POSE, 1e-12),
        "{:?}",
        state.O_T_EE
    );
    assert!(close(&state.O_T_EE_c, &HOME_POSE, 1e-12));
    assert_eq!(state.robot_mode, RobotMode::Idle);
    assert!(!state.current_errors.any());

    let calls = emulator.robot_commands();
    assert!(
        matches!(calls[0], RobotCall::Connect { version: 10, .. }),
        "{calls:?}"
    );
    assert!(
        matches!(calls[1], RobotCall::Connect { version: 5, .. }),
        "{calls:?}"
    );
    let Some(RobotCall::SetCollisionBehavior(collision)) = calls
        .iter()
        .find(|c| matches!(c, RobotCall::SetCollisionBehavior(_)))
    else {
        panic!("no collision behaviour in {calls:?}");
    };
    assert_eq!(collision.upper_force_thresholds_nominal, [40.0; 6]);
    assert!(calls.contains(&RobotCall::AutomaticErrorRecovery));
    assert!(
        calls
            .iter()
            .any(|c| matches!(c, RobotCall::SetJointImpedance(k) if k[0] == 3000.0))
    );
}

#[test]
fn initial_pose_is_configurable() {
    let mut pose = HOME_POSE;
    pose[12] = 0.45;
    pose[14] = 0.3;
    let emulator = Emulator::start(EmulatorConfig::default().with_initial_pose(pose)).unwrap();
    let robot = connect(&emulator);
    let state = within(5.0, "read_once", move || robot.read_once().unwrap());
    assert!(close(&state.O_T_EE, &pose, 1e-12));
}

#[test]
fn cartesian_target_control_moves_to_the_target() {
    let emulator = emulator();
    let robot = connect(&emulator);
    let start = HOME_POSE;
    let mut target = start;
    target[12] += 0.04;
    target[13] -= 0.02;
    target[14] -= 0.03;

    let control = within(5.0, "start", {
        let robot = Arc::clone(&robot);
        move || robot.start_cartesian_target_control(pose_stream_options())
    })
    .expect("target control starts");
    assert!(close(&control.target_pose(), &start, 1e-9));
    control.set_pose(&target).expect("target accepted");

    let goal = translation(&target);
    assert!(
        wait_until(5.0, || distance(&translation(&emulator.pose()), &goal)
            < 1e-3),
        "the arm did not reach the target: {:?}",
        emulator.pose()
    );
    within(5.0, "stop", move || control.stop()).expect("motion finishes regularly");
    assert!(!emulator.is_moving());

    let log = emulator.commanded_pose_log();
    assert!(log.len() > 300, "only {} commands", log.len());
    assert!(close(&log[0].pose, &start, 1e-6));
    let last = log.last().unwrap();
    assert!(last.finished);
    assert!(distance(&translation(&last.pose), &goal) < 1e-3);
    // Monotonically toward the target, with the orientation untouched.
    let mut previous = f64::INFINITY;
    for entry in &log {
        let d = distance(&translation(&entry.pose), &goal);
        assert!(
            d <= previous + 1e-9,
            "moved away from the target: {d} > {previous}"
        );
        previous = d;
        for i in [0, 1, 2, 4, 5, 6, 8, 9, 10] {
            assert!((entry.pose[i] - start[i]).abs() < 1e-6);
        }
    }
    // One command per state: the robot times the commands answer only increase.
    assert!(
        log.windows(2)
            .all(|w| w[1].robot_time_ms > w[0].robot_time_ms)
    );
    let options = pose_stream_options();
    let peak = emulator.peak_rates();
    assert!(peak.within(&CartesianRates::FER_LIMITS), "{peak:?}");
    assert!(
        peak.velocity <= options.limits.max_velocity + 1e-6,
        "{peak:?}"
    );
    assert!(
        peak.acceleration <= options.limits.max_acceleration + 1e-3,
        "{peak:?}"
    );
    assert!(peak.velocity > 0.02, "{peak:?}");
    assert!(emulator.limit_violations().is_empty());

    let moves: Vec<_> = emulator
        .robot_commands()
        .into_iter()
        .filter(|c| matches!(c, RobotCall::Move { .. }))
        .collect();
    assert_eq!(
        moves,
        vec![RobotCall::Move {
            controller: Some(franka::MoveControllerMode::CartesianImpedance),
            generator: Some(franka::wire::robot::v5::MoveMotionGeneratorMode::CartesianPosition),
        }]
    );

    // The state the client reads afterwards is the pose it left the arm at.
    let state = within(5.0, "read_once", move || robot.read_once().unwrap());
    assert_eq!(state.robot_mode, RobotMode::Idle);
    assert!(distance(&translation(&state.O_T_EE), &goal) < 1e-3);
}

#[test]
fn reflex_is_a_control_exception_and_recovery_clears_it() {
    let emulator = emulator();
    let robot = connect(&emulator);
    let control = within(5.0, "start", {
        let robot = Arc::clone(&robot);
        move || robot.start_cartesian_target_control(pose_stream_options())
    })
    .expect("starts");
    let mut target = HOME_POSE;
    target[12] += 0.05;
    control.set_pose(&target).unwrap();
    assert!(wait_until(2.0, || emulator.commanded_poses().len() > 100));

    emulator.inject_reflex();
    assert!(
        wait_until(2.0, || !control.is_running()),
        "the loop kept running"
    );
    assert!(matches!(
        control.set_pose(&HOME_POSE),
        Err(FrankaError::InvalidOperation(_))
    ));
    let error = within(5.0, "stop", move || control.stop()).expect_err("a reflex");
    let FrankaError::Control(exception) = &error else {
        panic!("not a control exception: {error:?}");
    };
    assert_eq!(exception.move_status, Some(MoveStatus::ReflexAborted));
    assert!(
        exception.message.contains("reflex"),
        "{}",
        exception.message
    );
    assert_eq!(
        exception.last_motion_errors.names(),
        vec!["cartesian_reflex"]
    );

    // In reflex mode a new motion is refused until the error is recovered.
    let robot2 = Arc::clone(&robot);
    let refused = within(5.0, "start in reflex", move || {
        let state = fresh_state(&robot2).unwrap();
        let refused = robot2
            .start_cartesian_target_control(pose_stream_options())
            .err();
        (state, refused)
    });
    assert_eq!(refused.0.robot_mode, RobotMode::Reflex);
    assert!(refused.0.current_errors.any());
    assert!(
        matches!(&refused.1, Some(FrankaError::Command(text)) if text.contains("not possible")),
        "{:?}",
        refused.1
    );

    let result = within(5.0, "recover and restart", move || {
        robot.automatic_error_recovery()?;
        let state = fresh_state(&robot)?;
        let control = robot.start_cartesian_target_control(pose_stream_options())?;
        control.stop()?;
        Ok::<_, FrankaError>(state)
    });
    let state = result.expect("recovered");
    assert_eq!(state.robot_mode, RobotMode::Idle);
    assert!(!state.current_errors.any());
}

#[test]
fn rejected_move_is_a_command_error() {
    let emulator = emulator();
    let robot = connect(&emulator);
    emulator.reject_move(true);
    let error = within(5.0, "start", {
        let robot = Arc::clone(&robot);
        move || {
            robot
                .start_cartesian_target_control(pose_stream_options())
                .err()
        }
    })
    .expect("refused");
    assert!(matches!(error, FrankaError::Command(_)), "{error:?}");
    emulator.reject_move(false);
    within(5.0, "start again", move || {
        robot
            .start_cartesian_target_control(pose_stream_options())?
            .stop()
    })
    .expect("accepted once the fault is cleared");
}

#[test]
fn lost_udp_is_a_network_timeout() {
    let emulator = emulator();
    let robot = connect(&emulator);

    // During a motion: the loop ends with the UDP timeout, it does not hang.
    let control = within(5.0, "start", {
        let robot = Arc::clone(&robot);
        move || robot.start_cartesian_target_control(pose_stream_options())
    })
    .expect("starts");
    let started = Instant::now();
    emulator.drop_udp(true);
    let error = within(5.0, "stop after the link is lost", move || control.stop())
        .expect_err("the link is gone");
    assert!(
        matches!(&error, FrankaError::Network(text) if text.contains("Timeout")),
        "{error:?}"
    );
    assert!(started.elapsed() < Duration::from_secs(3));

    // Read-only: the same timeout.
    let emulator2 = Emulator::start(EmulatorConfig::default()).unwrap();
    let robot2 = connect(&emulator2);
    emulator2.drop_udp(true);
    // states already in the socket's buffer are still read; then the timeout
    let error = within(5.0, "read_once", move || -> Result<(), FrankaError> {
        for _ in 0..100 {
            robot2.read_once()?;
        }
        Ok(())
    })
    .expect_err("no state once the buffered ones are read");
    assert!(matches!(error, FrankaError::Network(_)), "{error:?}");
    drop(robot);
}

#[test]
fn gripper_commands_are_executed_and_logged() {
    let emulator = emulator();
    let address = emulator.gripper_address();
    let gripper = within(5.0, "gripper connect", move || {
        Gripper::new(&address).unwrap()
    });
    let gripper = Arc::new(gripper);

    let g = Arc::clone(&gripper);
    let (initial, homed, moved, after_move, grasped, after_grasp) =
        within(5.0, "gripper", move || {
            let initial = g.read_once().unwrap();
            let homed = g.homing().unwrap();
            let moved = g.move_gripper(0.04, 0.1).unwrap();
            let after_move = g.read_once().unwrap();
            let grasped = g.grasp(0.02, 0.05, 30.0, 0.005, 0.005).unwrap();
            let after_grasp = g.read_once().unwrap();
            (initial, homed, moved, after_move, grasped, after_grasp)
        });
    assert!((initial.width - 0.08).abs() < 1e-12);
    assert!((initial.max_width - 0.08).abs() < 1e-12);
    assert!(homed && moved && grasped);
    assert!((after_move.width - 0.04).abs() < 1e-9, "{after_move:?}");
    assert!(!after_move.is_grasped);
    assert!((after_grasp.width - 0.02).abs() < 1e-9, "{after_grasp:?}");
    assert!(after_grasp.is_grasped);

    emulator.fail_grasp(true);
    let g = Arc::clone(&gripper);
    let (missed, state, stopped) = within(5.0, "failed grasp", move || {
        let missed = g.grasp(0.03, 0.05, 30.0, 0.005, 0.005).unwrap();
        let state = g.read_once().unwrap();
        (missed, state, g.stop().unwrap())
    });
    assert!(!missed);
    assert!(!state.is_grasped);
    assert!(stopped);

    assert_eq!(
        emulator.gripper_commands(),
        vec![
            GripperCall::Homing,
            GripperCall::Move {
                width: 0.04,
                speed: 0.1
            },
            GripperCall::Grasp {
                width: 0.02,
                speed: 0.05,
                force: 30.0,
                epsilon_inner: 0.005,
                epsilon_outer: 0.005
            },
            GripperCall::Grasp {
                width: 0.03,
                speed: 0.05,
                force: 30.0,
                epsilon_inner: 0.005,
                epsilon_outer: 0.005
            },
            GripperCall::Stop,
        ]
    );

    // A lost link: read_once times out instead of blocking.
    emulator.drop_udp(true);
    let error =
        within(5.0, "gripper read_once", move || gripper.read_once()).expect_err("no state");
    assert!(matches!(error, FrankaError::Network(_)), "{error:?}");
}

#[test]
fn robot_stop_preempts_the_motion() {
    let emulator = emulator();
    let robot = connect(&emulator);
    let control = within(5.0, "start", {
        let robot = Arc::clone(&robot);
        move || robot.start_cartesian_target_control(pose_stream_options())
    })
    .expect("starts");
    let mut target = HOME_POSE;
    target[14] += 0.05;
    control.set_pose(&target).unwrap();
    assert!(wait_until(2.0, || emulator.commanded_poses().len() > 50));
    let stopper = Arc::clone(&robot);
    within(5.0, "Robot::stop", move || stopper.stop()).expect("StopMove accepted");
    let error = within(5.0, "stop", move || control.stop()).expect_err("preempted");
    assert!(
        matches!(&error, FrankaError::Control(e) if e.message.contains("preempted")),
        "{error:?}"
    );
    assert!(emulator.robot_commands().contains(&RobotCall::StopMove));
    assert!(!emulator.is_moving());
}

#[test]
fn a_command_beyond_the_fer_limits_raises_a_reflex() {
    let emulator = emulator();
    let robot = connect(&emulator);
    // A 1 cm step in one cycle, with the client's rate limiter off: 10 m/s.
    let error = within(5.0, "jump", move || {
        robot
            .control_cartesian_pose(
                |_state, _period| {
                    let mut pose = HOME_POSE;
                    pose[12] += 0.01;
                    franka::CartesianPose::new(pose)
                },
                franka::ControllerMode::CartesianImpedance,
                false,
                franka::MAX_CUTOFF_FREQUENCY,
            )
            .expect_err("refused by the robot")
    });
    let FrankaError::Control(exception) = &error else {
        panic!("{error:?}");
    };
    assert_eq!(exception.move_status, Some(MoveStatus::ReflexAborted));
    assert_eq!(
        exception.last_motion_errors.names(),
        vec!["cartesian_motion_generator_velocity_limits_violation"]
    );
    assert_eq!(emulator.limit_violations().len(), 1);
    assert!(emulator.robot_state().robot_mode == RobotMode::Reflex);
}
