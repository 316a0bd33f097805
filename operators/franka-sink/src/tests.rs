//! The sink's limits with the simulator backend (no dora, no robot).

use super::*;
use nalgebra::{Translation3, UnitQuaternion, Vector3};

fn cfg() -> Config {
    Config::parse_from(["ff-franka-sink"])
}

fn pose(x: f64, y: f64, z: f64) -> EePose {
    EePose {
        header: Header::new(0, "base"),
        child_frame_id: "ee".into(),
        base_from_ee: Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::identity()),
    }
}

fn state_at(x: f64, y: f64, z: f64) -> RobotState {
    RobotState {
        header: Header::new(0, "base"),
        base_from_ee: pose(x, y, z).base_from_ee,
        gripper_closed: false,
        gripper_width_m: 0.08,
        force: 0.0,
        force_unit: ForceUnit::Newton,
        keypoints: vec![],
    }
}

fn grip(action: GripperAction, w: f64, v: f64, f: f64) -> GripperCommand {
    GripperCommand {
        header: Header::new(0, "base"),
        action,
        width_m: w,
        speed_m_s: v,
        force_n: f,
        target_force: None,
    }
}

fn sink() -> Sink<SimArm> {
    let (a, g) = cfg().limits().expect("defaults are valid");
    let mut arm = SimArm::default();
    arm.observe(state_at(0.4, 0.0, 0.3));
    Sink::new(arm, a, g, 0.0).expect("sink")
}

#[test]
fn targets_outside_the_box_are_clamped_and_steps_are_limited() {
    let mut s = sink();
    // Far outside the authors' box (x 0.2-0.75, y -0.4-0.4, z 0.05-0.7) and far from the arm.
    let mut sent = Vec::new();
    for i in 0..40 {
        let out = s
            .on_pose(0.1 * i as f64, 0, &pose(2.0, -3.0, -1.0))
            .expect("ok")
            .expect("sent");
        sent.push(out.translation.vector);
    }
    let mut prev = Vector3::new(0.4, 0.0, 0.3);
    for p in &sent {
        assert!(
            (p - prev).norm() <= 0.05 + 1e-12,
            "step {} m",
            (p - prev).norm()
        );
        assert!(
            p.x >= 0.2 && p.x <= 0.75 && p.y >= -0.4 && p.y <= 0.4 && p.z >= 0.05 && p.z <= 0.7,
            "{p}"
        );
        prev = *p;
    }
    let last = sent.last().expect("sent");
    assert!(
        (last - Vector3::new(0.75, -0.4, 0.05)).norm() < 1e-9,
        "ends at the box corner: {last}"
    );
    let ev = s.take_events();
    assert!(ev.iter().all(|e| e.event == ControllerEventKind::Clamped) && !ev.is_empty());
    assert_eq!(s.arm().poses.len(), 40);
}

#[test]
fn non_finite_targets_are_refused_and_nothing_is_sent() {
    let mut s = sink();
    let mut bad = pose(0.4, 0.0, 0.3);
    bad.base_from_ee.translation.vector.x = f64::NAN;
    assert!(s.on_pose(0.0, 0, &bad).expect("ok").is_none());
    assert!(s.arm().poses.is_empty());
    assert_eq!(s.take_events()[0].event, ControllerEventKind::Refused);
}

#[test]
fn the_watchdog_stops_the_arm_when_targets_stop_coming() {
    let mut s = sink();
    s.on_pose(0.0, 0, &pose(0.41, 0.0, 0.3)).expect("ok");
    assert!(
        !s.on_tick(0.3).expect("tick"),
        "0.3 s of silence is within the 0.5 s watchdog"
    );
    assert!(s.on_tick(0.6).expect("tick"), "0.6 s of silence fires it");
    assert_eq!(s.arm().holds, 1);
    assert!(!s.on_tick(0.9).expect("tick"), "fires once per silence");
    s.take_events();
    s.on_pose(1.0, 0, &pose(0.42, 0.0, 0.3)).expect("ok");
    assert!(s.on_tick(1.6).expect("tick"), "a new silence fires again");
    assert_eq!(s.arm().holds, 2);
    assert_eq!(
        s.take_events().last().expect("event").event,
        ControllerEventKind::Watchdog
    );
}

#[test]
fn the_estop_latches_and_refuses_every_command() {
    let mut s = sink();
    s.estop(0.0).expect("estop");
    assert_eq!(
        s.arm().grippers.last().expect("stop sent").action,
        GripperAction::Stop
    );
    assert!(
        s.on_pose(0.1, 0, &pose(0.4, 0.0, 0.3))
            .expect("ok")
            .is_none()
    );
    assert!(
        s.on_gripper(0.1, 0, &grip(GripperAction::Grasp, 0.02, 0.05, 20.0))
            .expect("ok")
            .is_none()
    );
    assert_eq!(
        s.arm().grippers.len(),
        1,
        "only the e-stop's stop reached the hand"
    );
    let kinds: Vec<_> = s.take_events().iter().map(|e| e.event).collect();
    assert_eq!(
        kinds,
        [
            ControllerEventKind::EStop,
            ControllerEventKind::Refused,
            ControllerEventKind::Refused
        ]
    );
}

#[test]
fn gripper_commands_are_clamped_to_the_hand() {
    let mut s = sink();
    let out = s
        .on_gripper(0.0, 0, &grip(GripperAction::Grasp, 0.5, 3.0, 500.0))
        .expect("ok")
        .expect("sent");
    assert_eq!((out.width_m, out.speed_m_s, out.force_n), (0.08, 0.1, 70.0));
    assert_eq!(s.take_events()[0].event, ControllerEventKind::Clamped);
}

#[test]
fn configuration_cannot_exceed_the_ceilings() {
    let cases: &[(&[&str], &str)] = &[
        (
            &["--workspace-max", "2.0,0.4,0.7"],
            "FF_SINK_WORKSPACE_MAX (x)=2",
        ),
        (
            &["--workspace-min", "0.8,-0.4,0.05"],
            "FF_SINK_WORKSPACE_MIN (x)=0.8 is not below",
        ),
        (&["--workspace-min", "0.2,-0.4"], "FF_SINK_WORKSPACE_MIN"),
        (
            &["--workspace-min", "NaN,-0.4,0.05"],
            "FF_SINK_WORKSPACE_MIN (x)=NaN",
        ),
        (&["--max-force-n", "200"], "FF_SINK_MAX_FORCE_N=200"),
        (&["--watchdog-s", "0"], "FF_SINK_WATCHDOG_S=0"),
        (&["--max-step-m", "NaN"], "FF_SINK_MAX_STEP_M=NaN"),
        (&["--max-step-rad", "2"], "FF_SINK_MAX_STEP_RAD=2"),
        (&["--max-speed-m-s", "3"], "FF_SINK_MAX_SPEED_M_S=3"),
        (&["--max-speed-rad-s=-1"], "FF_SINK_MAX_SPEED_RAD_S=-1"),
        (&["--max-command-age-s", "0"], "FF_SINK_MAX_COMMAND_AGE_S=0"),
        (
            &["--max-command-age-s", "inf"],
            "FF_SINK_MAX_COMMAND_AGE_S=inf",
        ),
        (&["--max-width-m=-0.08"], "FF_SINK_MAX_WIDTH_M=-0.08"),
        (
            &["--max-gripper-speed-m-s", "nan"],
            "FF_SINK_MAX_GRIPPER_SPEED_M_S=NaN",
        ),
        (&["--max-velocity-m-s", "0"], "FF_SINK_MAX_VELOCITY_M_S=0"),
        (
            &["--connect-timeout-s", "nan"],
            "FF_SINK_CONNECT_TIMEOUT_S=NaN",
        ),
        (&["--robot-ip", ""], "FF_SINK_ROBOT_IP"),
    ];
    for (args, want) in cases {
        let c = Config::parse_from(std::iter::once("ff-franka-sink").chain(args.iter().copied()));
        let e = c.validate().expect_err(want).to_string();
        assert!(e.contains(want), "{e} lacks {want}");
    }
    let c = Config::parse_from(["ff-franka-sink", "--clock", "sim", "--backend", "fci"]);
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("FF_SINK_CLOCK=sim"), "{e}");
    assert!(cfg().validate().is_ok());
}

#[test]
fn targets_wait_for_the_first_measured_pose() {
    let (a, g) = cfg().limits().expect("defaults are valid");
    let mut s = Sink::new(SimArm::default(), a, g, 0.0).expect("sink");
    assert!(
        s.on_pose(0.0, 0, &pose(0.4, 0.0, 0.3))
            .expect("ok")
            .is_none(),
        "no pose known yet"
    );
    assert_eq!(s.take_events()[0].event, ControllerEventKind::Refused);
    s.arm().observe(state_at(0.3, 0.0, 0.4));
    s.pose_known().expect("known");
    let sent = s
        .on_pose(0.1, 0, &pose(0.7, 0.0, 0.4))
        .expect("ok")
        .expect("sent");
    assert!(
        (sent.translation.vector - Vector3::new(0.35, 0.0, 0.4)).norm() < 1e-9,
        "first step measured from the arm: {sent:?}"
    );
}

fn stamped(mut p: EePose, stamp_ns: i64) -> EePose {
    p.header.stamp_ns = stamp_ns;
    p
}

/// A target or gripper command stamped more than FF_SINK_MAX_COMMAND_AGE_S before (or
/// after) the sink's clock is refused, nothing is sent; a stop goes through whatever its age;
/// stamps at the ends of i64 are refused, not an overflow.
#[test]
fn stale_commands_are_refused_by_their_stamp() {
    let mut s = sink().with_max_command_age_s(0.2);
    let now = 10_000_000_000;
    let fresh = stamped(pose(0.41, 0.0, 0.3), now - 150_000_000);
    assert!(s.on_pose(0.0, now, &fresh).expect("ok").is_some());
    s.take_events();
    for (stamp, why) in [
        (now - 250_000_000, "too old"),
        (now + 250_000_000, "future"),
        (i64::MIN, "out of range"),
        (i64::MAX, "future"),
    ] {
        let before = s.arm().poses.len();
        assert!(
            s.on_pose(0.1, now, &stamped(pose(0.42, 0.0, 0.3), stamp))
                .expect("ok")
                .is_none()
        );
        assert_eq!(s.arm().poses.len(), before, "nothing sent for {stamp}");
        let ev = s.take_events();
        assert_eq!(ev[0].event, ControllerEventKind::Refused);
        assert!(ev[0].detail.contains(why), "{}", ev[0].detail);
        let mut g = grip(GripperAction::Grasp, 0.0, 0.05, 20.0);
        g.header.stamp_ns = stamp;
        assert!(s.on_gripper(0.1, now, &g).expect("ok").is_none());
        assert_eq!(s.take_events()[0].event, ControllerEventKind::Refused);
        g.action = GripperAction::Stop;
        assert!(
            s.on_gripper(0.1, now, &g).expect("ok").is_some(),
            "a stop always goes"
        );
    }
}

/// A move carries the force limit (what the simulator presses with at most on a width
/// command); a move asking less keeps its own.
#[test]
fn every_gripper_command_carries_the_force_limit() {
    let mut s = sink();
    let out = s
        .on_gripper(0.0, 0, &grip(GripperAction::Move, 0.0, 0.05, 0.0))
        .expect("ok")
        .expect("sent");
    assert_eq!(out.force_n, 70.0);
    let out = s
        .on_gripper(0.0, 0, &grip(GripperAction::Move, 0.0, 0.05, 12.0))
        .expect("ok")
        .expect("sent");
    assert_eq!(out.force_n, 12.0);
}

/// The flood through the sink: 20 targets a millisecond apart at the far corner
/// move the arm about one step, not across the box.
#[test]
fn a_flood_of_targets_is_slowed_to_the_speed_limit() {
    let mut s = sink();
    for k in 0..20 {
        s.on_pose(1.0 + k as f64 * 1e-3, 0, &pose(0.75, 0.4, 0.7))
            .expect("ok")
            .expect("sent");
    }
    let last = s.arm().poses.last().expect("sent").translation.vector;
    let moved = (last - Vector3::new(0.4, 0.0, 0.3)).norm();
    assert!(moved <= 0.05 + 1.0 * 0.019 + 1e-9, "moved {moved} m");
}
