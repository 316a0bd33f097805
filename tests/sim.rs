//! The simulator as the robot in a dataflow: ff-sim (ticked by a dora timer) is the arm of
//! ff-franka-sink's sim backend; replayed targets go through the sink's limits to the simulated
//! Panda, which reaches them, opens its hand as told, and streams its state, both cameras'
//! images and the fingertip AnySkin (raw frames and force) into a recording.

use feelforce_mcap::{LogWriter, WriteOptions};
use feelforce_schemas::{
    AnySkinFrame, ArrowMessage, EePose, ForceSample, GripperAction, GripperCommand, Header, Image,
    RobotState,
};
use feelforce_tests::{Flow, decode_all, read_recording, text};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

const FLOW: &str = r#"
nodes:
  - id: sim
    path: ff-sim
    env: { FF_SIM_DURATION_S: "3" }
    inputs:
      tick: dora/timer/millis/10
      pose: arm/sim_pose
      gripper: arm/sim_gripper
    outputs: [robot_state, camera_1, camera_2, skin, force]
  - id: targets
    path: ff-replay
    env: { FF_REPLAY_PATH: "{dir}/targets.mcap", FF_REPLAY_SPEED: "1", FF_REPLAY_RESTAMP: "true" }
    outputs: [pose, gripper]
  - id: arm
    path: ff-franka-sink
    env: { FF_SINK_BACKEND: sim, FF_SINK_WATCHDOG_S: "5" }
    inputs:
      sim_state: sim/robot_state
      pose: targets/pose
      gripper: targets/gripper
    outputs: [sim_pose, sim_gripper, event]
  - id: recorder
    path: ff-recorder
    env: { FF_RECORDER_PATH: "{dir}/out.mcap" }
    inputs:
      robot_state: { source: sim/robot_state, queue_size: 1000, queue_policy: backpressure }
      camera_1: { source: sim/camera_1, queue_size: 64, queue_policy: backpressure }
      camera_2: { source: sim/camera_2, queue_size: 64, queue_policy: backpressure }
      skin: { source: sim/skin, queue_size: 1000, queue_policy: backpressure }
      force: { source: sim/force, queue_size: 1000, queue_policy: backpressure }
"#;

fn down() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
}

#[test]
fn the_simulated_panda_follows_limited_targets_and_streams_its_sensors() {
    let flow = Flow::new(FLOW);
    // targets from the Panda's home (its TCP at 0.307, 0, 0.487 in the base frame, the end
    // effector, FF_SIM_TOOL_OFFSET_M's default, 0.127 m above it) to a point lower, further
    // out and to the side, over 1 s after a 1 s pause; then the hand closes to 2 cm
    let (from, to) = (
        Vector3::new(0.307, 0.0, 0.614),
        Vector3::new(0.45, 0.1, 0.35),
    );
    let mut w = LogWriter::create(flow.path("targets.mcap"), WriteOptions::default()).unwrap();
    // then the last target held for half a second: under load the replay's targets can come
    // in bursts, which the sink's speed limit rightly shortens, and the arm then reaches the
    // last target from where the shortened ones left it
    let steps = 20;
    for i in 0..=steps + 10 {
        let stamp = 1_000_000_000 + i as i64 * 50_000_000;
        let p = from + (to - from) * (i.min(steps) as f64 / steps as f64);
        let msg = EePose {
            header: Header::new(stamp, "base"),
            child_frame_id: "ee".into(),
            base_from_ee: Isometry3::from_parts(Translation3::from(p), down()),
        };
        let (a, m) = msg.to_arrow().unwrap();
        w.write("pose", &a, &m, stamp as u64, stamp as u64).unwrap();
    }
    let g = GripperCommand {
        header: Header::new(2_100_000_000, "base"),
        action: GripperAction::Move,
        width_m: 0.02,
        speed_m_s: 0.1,
        force_n: 0.0,
        target_force: None,
    };
    let (a, m) = g.to_arrow().unwrap();
    w.write("gripper", &a, &m, 2_100_000_000, 2_100_000_000)
        .unwrap();
    w.finish().unwrap();

    let out = flow.run(120);
    assert!(out.status.success(), "{}", text(&out));
    let (rec, problems) = read_recording(&flow.path("out.mcap"));
    assert!(problems.is_empty(), "{problems:?}");
    let states: Vec<RobotState> = decode_all(&rec["robot_state"]);
    assert_eq!(
        states.len(),
        300,
        "one state per 10 ms tick over 3 simulated seconds"
    );
    let start = states[0].base_from_ee.translation.vector;
    assert!((start - from).norm() < 0.01, "starts at home: {start}");
    let last = states.last().unwrap();
    let err = (last.base_from_ee.translation.vector - to).norm();
    assert!(err < 0.02, "ends {err} m from the last target");
    assert!(
        (last.gripper_width_m - 0.02).abs() < 0.005,
        "width {}",
        last.gripper_width_m
    );
    for cam in ["camera_1", "camera_2"] {
        let images: Vec<Image> = decode_all(&rec[cam]);
        assert!(
            (85..=92).contains(&images.len()),
            "{cam}: {} images in 3 s at 30 Hz",
            images.len()
        );
        assert!(
            images
                .iter()
                .all(|i| i.width == 640 && i.height == 480 && i.header.frame_id == cam)
        );
    }
    let skin: Vec<AnySkinFrame> = decode_all(&rec["skin"]);
    assert_eq!(skin.len(), 300);
    assert!(
        skin.iter()
            .all(|f| f.magnetometers.len() == 5 && f.header.frame_id == "robot_finger")
    );
    let force: Vec<ForceSample> = decode_all(&rec["force"]);
    assert!(
        force.len() >= 290,
        "force once the baseline is known: {}",
        force.len()
    );
    let max = force.iter().map(|f| f.force).fold(0.0, f64::max);
    assert!(
        max < 3.0,
        "nothing touches the pad, yet the force reached {max}"
    );
}

/// Lockstep: with `sync` wired, ff-sim sends a `clock` tick every 100 ms of simulated time
/// and steps past it only once an answer with that stamp is back; timer ticks meanwhile wait
/// (they simulate nothing). Without `sync` it never waits.
#[test]
fn the_simulator_waits_at_each_clock_tick_for_its_answer() {
    use feelforce_graph::Registry;
    use feelforce_node::{Ctx, Env, Message, Node};
    use feelforce_schemas::Tick;
    let dir = tempfile::tempdir().unwrap();
    let env: Env = [
        ("FF_SIM_TASK", "chips"),
        ("FF_SIM_CAMERA_HZ", "0"),
        ("FF_SIM_CLOCK", "sim"),
        ("FF_SIM_CLOCK_HZ", "10"),
    ]
    .iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .collect();
    let build = |inputs: &[&str]| {
        let mut n = feelforce_nodes::Nodes
            .build("ff-sim", &env, dir.path())
            .unwrap()
            .unwrap();
        n.declared_inputs(&inputs.iter().map(|s| s.to_string()).collect::<Vec<_>>())
            .unwrap();
        n
    };
    // one timer tick at runner time `ms`: (robot states sent, clock stamps sent)
    let tick = |n: &mut Box<dyn Node>, ms: i64| {
        let mut ctx = Ctx::new(ms * 1_000_000);
        n.on_input(&mut ctx, "tick", &Message::tick(0)).unwrap();
        let mut states = 0;
        let mut clocks = Vec::new();
        for (id, m) in ctx.take() {
            match id.as_ref() {
                "robot_state" => states += 1,
                "clock" => clocks.push(
                    Tick::from_arrow(m.data.as_ref(), &m.meta)
                        .unwrap()
                        .header
                        .stamp_ns,
                ),
                _ => {}
            }
        }
        (states, clocks)
    };
    let mut sim = build(&["tick", "pose", "gripper", "sync"]);
    for ms in 1..=10 {
        assert_eq!(tick(&mut sim, ms * 10), (1, vec![]), "tick {ms} simulates");
    }
    // 100 ms simulated: the next timer tick sends the clock tick (the last step's stamp, on
    // the runner's clock: the origin is one tick before the first) and waits
    assert_eq!(tick(&mut sim, 110), (0, vec![100_000_000]));
    for ms in 12..=15 {
        assert_eq!(tick(&mut sim, ms * 10), (0, vec![]), "tick {ms} waits");
    }
    // an answer to an older tick does not release it; the right one simulates the held tick
    let answer_sends = |sim: &mut Box<dyn Node>, stamp_ns: i64| {
        let m = Message::encode(
            "step",
            &Tick {
                header: Header::new(stamp_ns, "policy"),
            },
            0,
        )
        .unwrap();
        let mut ctx = Ctx::new(160_000_000);
        sim.on_input(&mut ctx, "sync", &m).unwrap();
        ctx.take()
            .into_iter()
            .filter(|(id, _)| id.as_ref() == "robot_state")
            .count()
    };
    assert_eq!(answer_sends(&mut sim, 90_000_000), 0);
    assert_eq!(tick(&mut sim, 160).0, 0);
    assert_eq!(answer_sends(&mut sim, 100_000_000), 1);
    for ms in 17..=25 {
        assert_eq!(
            tick(&mut sim, ms * 10),
            (1, vec![]),
            "tick {ms} simulates again"
        );
    }
    // simulated time went on from where it waited: the next clock tick is at 200 ms
    assert_eq!(tick(&mut sim, 260), (0, vec![200_000_000]));
    assert_eq!(answer_sends(&mut sim, 200_000_000), 1);
    // the policy ended (sync closed): no more waiting
    sim.on_input_closed(&mut Ctx::new(0), "sync").unwrap();
    for ms in 27..=40 {
        assert_eq!(tick(&mut sim, ms * 10).0, 1, "tick {ms}");
    }

    // without sync wired: the clock is sent, nothing waits
    let mut free = build(&["tick", "pose", "gripper"]);
    let sent: usize = (1..=25).map(|ms| tick(&mut free, ms * 10).0).sum();
    assert_eq!(sent, 25);
}

/// The Panda model folder set in a YAML's env is the one the simulator opens, in-process too
/// (where the nodes share one process environment): a wrong folder is an error naming it.
#[test]
fn the_yaml_panda_assets_is_the_one_used_in_process() {
    use feelforce_graph::Registry;
    let env: feelforce_node::Env = [("FF_PANDA_ASSETS", "/nowhere/panda")]
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    let e = feelforce_nodes::Nodes
        .build("ff-sim", &env, std::path::Path::new("."))
        .unwrap()
        .err()
        .expect("a missing model folder is an error")
        .to_string();
    assert!(e.contains("/nowhere/panda/panda.xml not found"), "{e}");
}

/// The simulator's clock is for the simulator: a real arm keeps the host's.
#[test]
fn the_sinks_sim_clock_needs_the_sim_backend() {
    use feelforce_graph::Registry;
    let env: feelforce_node::Env = [("FF_SINK_BACKEND", "fci"), ("FF_SINK_CLOCK", "sim")]
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    let e = feelforce_nodes::Nodes
        .build("ff-franka-sink", &env, std::path::Path::new("."))
        .unwrap()
        .err()
        .expect("refused")
        .to_string();
    assert!(
        e.contains("FF_SINK_CLOCK=sim needs FF_SINK_BACKEND=sim"),
        "{e}"
    );
}

/// The MPL hand (the synthetic human's hand of issue #21) in the simulator's scene, rendered
/// by both cameras and run through the hand detector: `feelforce sim hand-check` finds it in a
/// view from the side with the landmarks near the model's own joints, and writes one CSV row
/// per posture and camera.
#[test]
fn the_mpl_hand_is_rendered_and_the_detector_finds_it_from_the_side() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("views.csv");
    let out = std::process::Command::new(feelforce_tests::node_bin("feelforce"))
        .args([
            "sim",
            "hand-check",
            "--pointing",
            "across",
            "--roll-deg",
            "0",
            "--csv",
        ])
        .arg(&csv)
        .arg("--images")
        .arg(dir.path().join("views"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let rows: Vec<Vec<String>> = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    // 3 postures x 2 cameras, all 21 landmarks inside the image
    assert_eq!(rows.len(), 6, "{rows:?}");
    assert!(rows.iter().all(|r| r[6] == "21"), "{rows:?}");
    let found: Vec<f64> = rows
        .iter()
        .filter(|r| r[4] == "true")
        .map(|r| r[5].parse().unwrap())
        .collect();
    assert!(!found.is_empty(), "never found: {rows:?}");
    assert!(found.iter().all(|e| *e < 30.0), "{rows:?}");
    assert!(found.iter().any(|e| *e < 10.0), "{rows:?}");
    // the views are written, plain and marked
    assert!(
        dir.path()
            .join("views/open_across_0_camera_2.png")
            .is_file()
    );
    assert!(
        dir.path()
            .join("views/open_across_0_camera_2.marked.png")
            .is_file()
    );
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("| open | across |"), "{table}");
}
