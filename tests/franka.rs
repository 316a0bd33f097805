//! ff-franka-sink with the FCI backend in a real dataflow, driving franka-rs against the loopback
//! emulator of a Panda (feelforce_franka_sink::emulator): targets that leave the workspace box
//! reach the robot clamped, within the step and the arm's limits; the watchdog stops the arm when
//! the targets end; gripper commands reach the hand clamped; a reflex ends the node with the
//! robot's reason.

use feelforce_franka_emulator::{Emulator, EmulatorConfig, GripperCall};
use feelforce_mcap::{LogWriter, WriteOptions};
use feelforce_schemas::{
    ArrowMessage, ControllerEvent, EePose, GripperAction, GripperCommand, Header, RobotState,
};
use feelforce_tests::{Flow, decode_all, read_recording, text};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};

const FLOW: &str = r#"
nodes:
  - id: replay
    path: ff-replay
    env: { FF_REPLAY_PATH: "{dir}/targets.mcap", FF_REPLAY_SPEED: "1", FF_REPLAY_RESTAMP: "true" }
    outputs: [pose, gripper]
  - id: arm
    path: ff-franka-sink
    env:
      FF_SINK_BACKEND: fci
      FF_SINK_ROBOT_IP: "set by flow_for"
      FF_SINK_GRIPPER_IP: "set by flow_for"
      FF_SINK_REALTIME: "false"
      FF_SINK_WATCHDOG_S: "0.4"
    inputs:
      pose: replay/pose
      gripper: replay/gripper
      tick: dora/timer/millis/20
    outputs: [robot_state, event]
  - id: recorder
    path: ff-recorder
    env: { FF_RECORDER_PATH: "{dir}/out.mcap" }
    inputs:
      robot_state: { source: arm/robot_state, queue_size: 1000, queue_policy: backpressure }
      event: { source: arm/event, queue_size: 1000, queue_policy: backpressure }
"#;

fn down() -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::new(
        1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
    )))
}

/// Targets from the home pose toward (0.95, 0.1, 0.3), beyond the box's x 0.75, every 50 ms,
/// and one over-strong grasp.
fn write_targets(path: &std::path::Path, steps: usize, sim_state: bool) {
    let mut w = LogWriter::create(path, WriteOptions::default()).expect("mcap");
    if sim_state {
        let s = RobotState {
            header: Header::new(999_000_000, "base"),
            base_from_ee: Isometry3::from_parts(Translation3::new(0.307, 0.0, 0.487), down()),
            gripper_closed: false,
            gripper_width_m: 0.08,
            force: 0.0,
            force_unit: feelforce_schemas::ForceUnit::Newton,
            keypoints: vec![],
        };
        let (a, m) = s.to_arrow().expect("arrow");
        w.write("sim_state", &a, &m, 999_000_000, 999_000_000)
            .expect("write");
    }
    let (from, to) = (
        nalgebra::Vector3::new(0.307, 0.0, 0.487),
        nalgebra::Vector3::new(0.95, 0.1, 0.3),
    );
    for i in 0..steps {
        let stamp = 1_000_000_000 + i as i64 * 50_000_000;
        let p = from + (to - from) * ((i + 1) as f64 / steps as f64);
        let msg = EePose {
            header: Header::new(stamp, "base"),
            child_frame_id: "ee".into(),
            base_from_ee: Isometry3::from_parts(Translation3::from(p), down()),
        };
        let (a, m) = msg.to_arrow().expect("arrow");
        w.write("pose", &a, &m, stamp as u64, stamp as u64)
            .expect("write");
        if i == steps / 2 {
            let g = GripperCommand {
                header: Header::new(stamp, "base"),
                action: GripperAction::Grasp,
                width_m: 0.02,
                speed_m_s: 0.5,
                force_n: 500.0,
                target_force: None,
            };
            let (a, m) = g.to_arrow().expect("arrow");
            w.write("gripper", &a, &m, stamp as u64, stamp as u64)
                .expect("write");
        }
    }
    w.finish().expect("finish");
}

fn flow_for(emu: &Emulator) -> Flow {
    let dir = tempfile::tempdir().unwrap();
    let mut flow = feelforce_graph::Dataflow::parse(FLOW, &dir.path().join("flow.yml")).unwrap();
    let sink = flow.nodes_running("ff-franka-sink").remove(0);
    flow.set_env(&sink, "FF_SINK_ROBOT_IP", emu.robot_address())
        .unwrap();
    flow.set_env(&sink, "FF_SINK_GRIPPER_IP", emu.gripper_address())
        .unwrap();
    Flow::from_dataflow(dir, flow)
}

fn col_major_xyz(m: &[f64; 16]) -> [f64; 3] {
    [m[12], m[13], m[14]]
}

#[test]
fn the_sink_clamps_targets_to_the_box_and_the_watchdog_stops_the_arm() {
    let emu = Emulator::start(EmulatorConfig::default()).expect("emulator");
    let flow = flow_for(&emu);
    write_targets(&flow.path("targets.mcap"), 40, false);
    // 2 s of targets, then the 0.4 s watchdog: 8 s leaves room for the nodes' start on a
    // loaded 2-core machine (with 5 s the watchdog sometimes came after dora's stop)
    let out = flow.run(8);
    assert!(out.status.success(), "{}", text(&out));

    let poses = emu.commanded_poses();
    assert!(
        poses.len() > 500,
        "only {} commanded poses reached the robot",
        poses.len()
    );
    let mut max_x: f64 = 0.0;
    for m in &poses {
        let [x, y, z] = col_major_xyz(m);
        assert!(
            (0.2 - 1e-6..=0.75 + 1e-6).contains(&x)
                && (-0.4 - 1e-6..=0.4 + 1e-6).contains(&y)
                && (0.05 - 1e-6..=0.7 + 1e-6).contains(&z),
            "commanded pose outside the workspace box: {x} {y} {z}"
        );
        max_x = max_x.max(x);
    }
    assert!(
        max_x > 0.6,
        "the arm did not follow the targets toward the box edge (max x {max_x})"
    );
    assert!(
        emu.limit_violations().is_empty(),
        "{:?}",
        emu.limit_violations()
    );

    let (rec, problems) = read_recording(&flow.path("out.mcap"));
    assert!(problems.is_empty(), "{problems:?}");
    let events: Vec<ControllerEvent> = decode_all(&rec["event"]);
    let kinds: Vec<&str> = events.iter().map(|e| e.event.as_str()).collect();
    assert!(kinds.contains(&"clamped"), "{kinds:?}");
    assert!(
        kinds.contains(&"watchdog"),
        "targets ended but the watchdog did not fire: {kinds:?}"
    );
    let states: Vec<RobotState> = decode_all(&rec["robot_state"]);
    assert!(states.len() > 20, "{} robot states", states.len());
    assert!(
        states
            .iter()
            .all(|s| s.base_from_ee.translation.x <= 0.75 + 1e-6)
    );

    let grasps: Vec<GripperCall> = emu
        .gripper_commands()
        .into_iter()
        .filter(|c| matches!(c, GripperCall::Grasp { .. }))
        .collect();
    match grasps.as_slice() {
        [
            GripperCall::Grasp {
                force,
                speed,
                width,
                ..
            },
        ] => {
            assert_eq!(
                (*force, *speed, *width),
                (70.0, 0.1, 0.02),
                "the grasp was not clamped to the hand"
            );
        }
        other => panic!("expected one grasp, got {other:?}"),
    }
}

#[test]
fn a_reflex_ends_the_sink_with_the_robots_reason() {
    let emu = Emulator::start(EmulatorConfig::default()).expect("emulator");
    let flow = flow_for(&emu);
    write_targets(&flow.path("targets.mcap"), 60, false);
    // Inject the reflex once the motion runs.
    let emu = std::sync::Arc::new(emu);
    let e2 = std::sync::Arc::clone(&emu);
    let injector = std::thread::spawn(move || {
        let t0 = std::time::Instant::now();
        while !e2.is_moving() && t0.elapsed() < std::time::Duration::from_secs(20) {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        std::thread::sleep(std::time::Duration::from_millis(300));
        e2.inject_reflex();
    });
    let out = flow.run(20);
    injector.join().expect("injector");
    let all = text(&out);
    assert!(
        !out.status.success(),
        "a reflex must fail the dataflow: {all}"
    );
    assert!(
        all.contains("robot error") && all.contains("reflex"),
        "{all}"
    );
}

/// The sim backend in a dataflow: the same limits, the filtered targets on `sim_pose` for the
/// simulator node, the clamped grasp on `sim_gripper`.
#[test]
fn the_sim_backend_forwards_only_limited_commands_to_the_simulator() {
    let flow = Flow::new(
        r#"
nodes:
  - id: replay
    path: ff-replay
    env: { FF_REPLAY_PATH: "{dir}/targets.mcap", FF_REPLAY_SPEED: "1", FF_REPLAY_RESTAMP: "true" }   # as recorded: a flood would be slowed by the speed limit
    outputs: [pose, gripper, sim_state]
  - id: arm
    path: ff-franka-sink
    env: { FF_SINK_BACKEND: sim }
    inputs:
      sim_state: { source: replay/sim_state, queue_size: 1000, queue_policy: backpressure }
      pose: { source: replay/pose, queue_size: 1000, queue_policy: backpressure }
      gripper: { source: replay/gripper, queue_size: 1000, queue_policy: backpressure }
    outputs: [sim_pose, sim_gripper, event]
  - id: recorder
    path: ff-recorder
    env: { FF_RECORDER_PATH: "{dir}/out.mcap" }
    inputs:
      sim_pose: { source: arm/sim_pose, queue_size: 1000, queue_policy: backpressure }
      sim_gripper: { source: arm/sim_gripper, queue_size: 1000, queue_policy: backpressure }
      event: { source: arm/event, queue_size: 1000, queue_policy: backpressure }
"#,
    );
    write_targets(&flow.path("targets.mcap"), 40, true);
    let out = flow.run(60);
    assert!(out.status.success(), "{}", text(&out));
    let (rec, problems) = read_recording(&flow.path("out.mcap"));
    assert!(problems.is_empty(), "{problems:?}");
    let poses: Vec<EePose> = decode_all(&rec["sim_pose"]);
    // dora may deliver the first target before the simulator's first state (two inputs, no
    // order between them): such a target is refused (the pose is not known yet), never sent.
    let events: Vec<ControllerEvent> = rec.get("event").map(|m| decode_all(m)).unwrap_or_default();
    let refused = events
        .iter()
        .filter(|e| e.event == feelforce_schemas::ControllerEventKind::Refused)
        .count();
    assert!(
        refused <= 1,
        "{refused} targets refused: only one before the first state may be"
    );
    // One limited target per accepted target, then the stop at the end of the stream (the last
    // again).
    assert_eq!(
        poses.len(),
        41 - refused,
        "one limited target per accepted target, plus the final hold"
    );
    let n = poses.len();
    assert_eq!(
        poses[n - 1].base_from_ee,
        poses[n - 2].base_from_ee,
        "the hold keeps the last target"
    );
    for w in poses.windows(2) {
        let step =
            (w[1].base_from_ee.translation.vector - w[0].base_from_ee.translation.vector).norm();
        assert!(step <= 0.05 + 1e-9, "step {step}");
    }
    for p in &poses {
        let t = p.base_from_ee.translation.vector;
        assert!(t.x <= 0.75 + 1e-9 && t.z >= 0.05 - 1e-9, "{t}");
    }
    assert!(
        (poses[n - 2].base_from_ee.translation.x - 0.75).abs() < 1e-9,
        "ends clamped at the box edge"
    );
    let grips: Vec<GripperCommand> = decode_all(&rec["sim_gripper"]);
    assert_eq!(grips.len(), 1);
    assert_eq!((grips[0].force_n, grips[0].speed_m_s), (70.0, 0.1));
}

const POLICY_FLOW: &str = r#"
nodes:
  - id: replay
    path: ff-replay
    env: { FF_REPLAY_PATH: "{dir}/inputs.mcap", FF_REPLAY_SPEED: "1", FF_REPLAY_RESTAMP: "true" }
    outputs: [object_points, force]
  - id: policy
    path: ff-policy
    env: { FF_POLICY_MODEL: "{dir}/policy.onnx", FF_POLICY_TRIGGER: tick }
    inputs:
      robot_state: { source: arm/robot_state, queue_size: 1, queue_policy: drop_oldest }
      object_points: { source: replay/object_points, queue_size: 1, queue_policy: drop_oldest }
      force: { source: replay/force, queue_size: 1, queue_policy: drop_oldest }
      gripper_events: force_controller/events
      tick: dora/timer/millis/100
    outputs: [ee_pose, gripper_command, chunk]
  - id: force_controller
    path: ff-force-controller
    env: { FF_FORCE_SETTLE_SAMPLES: "4" }
    inputs:
      policy: policy/gripper_command
      force: replay/force
    outputs: [gripper, events]
  - id: arm
    path: ff-franka-sink
    env:
      FF_SINK_BACKEND: fci
      FF_SINK_ROBOT_IP: "set by the test"
      FF_SINK_GRIPPER_IP: "set by the test"
      FF_SINK_REALTIME: "false"
      FF_SINK_WATCHDOG_S: "1"
    inputs:
      pose: policy/ee_pose
      gripper: force_controller/gripper
      tick: dora/timer/millis/20
    outputs: [robot_state, event]
  - id: recorder
    path: ff-recorder
    env: { FF_RECORDER_PATH: "{dir}/out.mcap" }
    inputs:
      chunk: { source: policy/chunk, queue_size: 1000, queue_policy: backpressure }
      robot_state: { source: arm/robot_state, queue_size: 1000, queue_policy: backpressure }
      force_events: { source: force_controller/events, queue_size: 1000, queue_policy: backpressure }
"#;

/// The gripper-state bug on the Franka backend (issue #20): the force controller squeezes with
/// `move` commands, so the robot reports `is_grasped = false` while the fingers hold the
/// object. In a real graph (FTF policy, force controller, the sink on the emulated Panda), the
/// policy's gripper observation after its grasp is "closed" (its own command, as in its
/// training data), not the robot's "open"; the chunks carry what it saw.
#[test]
fn the_policy_sees_its_grasp_while_the_franka_reports_open() {
    use feelforce_schemas::{ForceSample, ForceUnit, Point3dObs, Points3d};
    let emu = Emulator::start(EmulatorConfig::default()).expect("emulator");
    let dir = tempfile::tempdir().unwrap();
    let mut flow =
        feelforce_graph::Dataflow::parse(POLICY_FLOW, &dir.path().join("flow.yml")).unwrap();
    flow.set_env("arm", "FF_SINK_ROBOT_IP", emu.robot_address())
        .unwrap();
    flow.set_env("arm", "FF_SINK_GRIPPER_IP", emu.gripper_address())
        .unwrap();
    let flow = Flow::from_dataflow(dir, flow);
    // an FTF policy that always grasps with a target of 30 units, 5 cm from home
    let target = Isometry3::from_parts(Translation3::new(0.33, 0.0, 0.45), down());
    feelforce_tests::constant_policy(&flow.path("policy.onnx"), &target, 1, 0.95, 30.0 / 50.0);
    // 4 s: the object's point at 10 Hz, the fingertip's force rising 0 -> 40 units at 100 Hz
    let mut w = LogWriter::create(flow.path("inputs.mcap"), WriteOptions::default()).unwrap();
    for i in 0..400i64 {
        let stamp = 1_000_000_000 + i * 10_000_000;
        if i % 10 == 0 {
            let p = Points3d {
                header: Header::new(stamp, "base"),
                point_set: "scene".into(),
                points: vec![Point3dObs {
                    position_m: nalgebra::Point3::new(0.4, 0.0, 0.05),
                    valid: true,
                    reprojection_error_px: Some(0.3),
                }],
            };
            let (a, m) = p.to_arrow().unwrap();
            w.write("object_points", &a, &m, stamp as u64, stamp as u64)
                .unwrap();
        }
        let f = ForceSample {
            header: Header::new(stamp, "robot_finger"),
            force: 40.0 * i as f64 / 400.0,
            unit: ForceUnit::RawNorm,
        };
        let (a, m) = f.to_arrow().unwrap();
        w.write("force", &a, &m, stamp as u64, stamp as u64)
            .unwrap();
    }
    w.finish().unwrap();

    let out = flow.run(8);
    assert!(out.status.success(), "{}", text(&out));
    let (rec, problems) = read_recording(&flow.path("out.mcap"));
    assert!(problems.is_empty(), "{problems:?}");
    let events: Vec<ControllerEvent> = decode_all(&rec["force_events"]);
    assert!(
        events
            .iter()
            .any(|e| e.event == feelforce_schemas::ControllerEventKind::Closing),
        "the force controller never closed: {events:?}"
    );
    // the gripper observation of every step, in order: the policy grasps from its first step
    let seen: Vec<f64> = rec["chunk"]
        .iter()
        .map(|m| {
            let (_, meta) = feelforce_mcap::codec::decode("chunk", &m.data).unwrap();
            match meta.get(feelforce_policy_node::GRIPPER_OBSERVED) {
                Some(feelforce_schemas::MetaValue::Float(g)) => *g,
                other => panic!(
                    "chunk without {}: {other:?}",
                    feelforce_policy_node::GRIPPER_OBSERVED
                ),
            }
        })
        .collect();
    assert!(seen.len() >= 4, "policy steps: {seen:?}");
    assert_eq!(
        seen[0], -1.0,
        "before its first decision the policy sees the robot's report"
    );
    assert!(
        seen[1..].iter().all(|&g| g == 1.0),
        "the policy saw its gripper open while the force controller squeezed: {seen:?}"
    );
    // while the robot, squeezed by move commands only, reported open throughout
    let states: Vec<RobotState> = decode_all(&rec["robot_state"]);
    assert!(states.iter().all(|s| !s.gripper_closed));
    let calls = emu.gripper_commands();
    assert!(
        calls.iter().any(|c| matches!(c, GripperCall::Move { .. }))
            && !calls.iter().any(|c| matches!(c, GripperCall::Grasp { .. })),
        "{calls:?}"
    );
}

/// One run of [`FLOW`] with the recorder's inputs dropping the oldest (deploy.yml's), the
/// recorder SIGSTOPped at the arm's first command when `stop_recorder`: seconds from the first
/// command to the motion's end (the watchdog's stop), and the recording.
fn watchdog_run(stop_recorder: bool) -> (f64, Flow) {
    let emu = Emulator::start(EmulatorConfig::default()).expect("emulator");
    let dir = tempfile::tempdir().unwrap();
    let mut flow = feelforce_graph::Dataflow::parse(FLOW, &dir.path().join("flow.yml")).unwrap();
    flow.set_env("arm", "FF_SINK_ROBOT_IP", emu.robot_address())
        .unwrap();
    flow.set_env("arm", "FF_SINK_GRIPPER_IP", emu.gripper_address())
        .unwrap();
    let long = |source: &str, size: u64, policy: &str| feelforce_graph::InputDecl::Long {
        source: source.into(),
        queue_size: Some(size),
        queue_policy: Some(policy.into()),
        extra: Default::default(),
    };
    // deploy.yml's wiring: the recorder takes the commands too, dropping the oldest; the sink
    // takes them with backpressure (dora's reliable daemon path, which a stopped recorder
    // must not hold up)
    for (input, source) in [
        ("robot_state", "arm/robot_state"),
        ("event", "arm/event"),
        ("pose", "replay/pose"),
        ("gripper", "replay/gripper"),
    ] {
        flow.set_input("recorder", input, long(source, 1000, "drop_oldest"))
            .unwrap();
    }
    for (input, source) in [("pose", "replay/pose"), ("gripper", "replay/gripper")] {
        flow.set_input("arm", input, long(source, 10, "backpressure"))
            .unwrap();
    }
    let flow = Flow::from_dataflow(dir, flow);
    write_targets(&flow.path("targets.mcap"), 40, false);
    let out_mcap = flow.path("out.mcap");
    let mut child = feelforce_tests::dora()
        .arg("run")
        .arg(&flow.yaml)
        .args(["--stop-after", "12s"])
        .current_dir(flow.path(""))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("dora run");
    let out_s = out_mcap.display().to_string();
    let t0 = std::time::Instant::now();
    let recorder = loop {
        if let Some(&p) = feelforce_tests::pids_with_env("FF_RECORDER_PATH", &out_s).first() {
            break p;
        }
        assert!(t0.elapsed().as_secs() < 30, "no recorder process");
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    // once the dataflow runs (dora starts it when every node is ready): the first command
    while emu.commanded_pose_log().is_empty() {
        assert!(t0.elapsed().as_secs() < 30, "the arm was never commanded");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    if stop_recorder {
        feelforce_tests::signal(recorder, libc::SIGSTOP);
    }
    let t0 = std::time::Instant::now();
    let (first, end) = loop {
        let log = emu.commanded_pose_log();
        if let Some(f) = log.iter().find(|c| c.finished) {
            break (log[0].received, f.received);
        }
        assert!(
            t0.elapsed().as_secs() < 20,
            "the motion never ended (recorder stopped: {stop_recorder}; {} commands)",
            log.len()
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    if stop_recorder {
        feelforce_tests::signal(recorder, libc::SIGCONT);
    }
    let status = child.wait().unwrap();
    assert!(status.success(), "{status}");
    ((end - first).as_secs_f64(), flow)
}

/// The watchdog acts in time with the recorder stopped (issue #24, point 4): the same 2 s of
/// targets end in the same time whether the recorder runs or is SIGSTOPped from the arm's first
/// command on (the sink never waits for it, though it takes its commands with backpressure and
/// the recorder takes them too); resumed, the recorder writes a readable file with the
/// watchdog event.
#[test]
fn the_watchdog_stops_the_arm_while_the_recorder_is_stopped() {
    let (base, _) = watchdog_run(false);
    let (stalled, flow) = watchdog_run(true);
    eprintln!(
        "first command to the motion's end: {base:.2} s with the recorder running, {stalled:.2} s with it stopped"
    );
    assert!(
        (stalled - base).abs() < 0.5,
        "the watchdog's stop came {stalled:.2} s after the first command with the recorder stopped, {base:.2} s with it running"
    );
    let (rec, problems) = read_recording(&flow.path("out.mcap"));
    assert!(problems.is_empty(), "{problems:?}");
    let events: Vec<ControllerEvent> = decode_all(&rec["event"]);
    assert!(
        events.iter().any(|e| e.event.as_str() == "watchdog"),
        "{events:?}"
    );
    // every target reached the sink (the commands' reliable path): it clamped the last ones
    assert!(
        events.iter().any(|e| e.event.as_str() == "clamped"),
        "{events:?}"
    );
}
