//! The policy end to end: `feelforce example-dataset` data -> `feelforce train` (small model) ->
//! policy.onnx -> a real dora dataflow (replay of a held-out demo's robot states and object
//! points -> ff-policy -> recorder). The recorded poses must follow the demo and the gripper must
//! grasp with the demo's force once the demo closes.

use std::process::Command;

use feelforce_lerobot::Dataset;
use feelforce_mcap::{LogWriter, WriteOptions};
use feelforce_schemas::{
    ArrowMessage, EePose, ForceUnit, GripperAction, GripperCommand, Header, Point3dObs, Points3d,
    RobotState,
};
use feelforce_synth::dataset::{ReachGraspSpec, write_reach_grasp};
use feelforce_tests::{Flow, decode_all, node_bin, read_recording, text};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion};

const FLOW: &str = r#"
nodes:
  - id: replay
    path: ff-replay
    env: { FF_REPLAY_PATH: "{dir}/demo.mcap", FF_REPLAY_SPEED: "0" }
    outputs: [robot_state, object_points]
  - id: policy
    path: ff-policy
    env: { FF_POLICY_MODEL: "{dir}/policy/policy.onnx" }
    inputs:
      object_points: { source: replay/object_points, queue_size: 1000, queue_policy: backpressure }
      robot_state: { source: replay/robot_state, queue_size: 1000, queue_policy: backpressure }
    outputs: [ee_pose, gripper_command, chunk]
  - id: recorder
    path: ff-recorder
    env: { FF_RECORDER_PATH: "{dir}/out.mcap" }
    inputs:
      ee_pose: { source: policy/ee_pose, queue_size: 1000, queue_policy: backpressure }
      gripper_command: { source: policy/gripper_command, queue_size: 1000, queue_policy: backpressure }
      chunk: { source: policy/chunk, queue_size: 1000, queue_policy: backpressure }
"#;

fn frame_pose(ds: &Dataset, ep: usize, t: usize) -> Isometry3<f64> {
    let p = &ds.episode_column(ep, "observation.ee_pose").unwrap()[7 * t..7 * t + 7];
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(p[3], p[4], p[5], p[6])),
    )
}

#[test]
fn a_trained_policy_follows_a_held_out_demo_in_a_dataflow() {
    let flow = Flow::new(FLOW);
    let ds_dir = flow.path("dataset");
    write_reach_grasp(&ds_dir, &ReachGraspSpec::default()).unwrap();
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap();
    let out = Command::new(node_bin("feelforce"))
        .arg("train")
        .arg(&ds_dir)
        .arg("--config")
        .arg(repo.join("examples/policy-small.yml"))
        .arg("--out")
        .arg(flow.path("policy"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    assert!(flow.path("policy/curves.png").is_file());

    // the last episode is held out by `feelforce train` (val fraction 0.1 of 24 -> episodes 22, 23)
    let ds = Dataset::open(&ds_dir).unwrap();
    let ep = ds.episodes.len() - 1;
    let len = ds.episodes[ep].length as usize;
    let col = |name: &str| ds.episode_column(ep, name).unwrap().to_vec();
    let (robot, object, gripper, width, force) = (
        col("observation.robot_points"),
        col("observation.object_points"),
        col("observation.gripper"),
        col("observation.gripper_width"),
        col("observation.force"),
    );
    let mut w = LogWriter::create(flow.path("demo.mcap"), WriteOptions::default()).unwrap();
    for t in 0..len {
        let stamp = 1_000_000_000 + t as i64 * 166_666_667;
        let objects = Points3d {
            header: Header::new(stamp, "base").with_seq(t as i64),
            point_set: "scene".into(),
            points: vec![Point3dObs {
                position_m: Point3::new(object[3 * t], object[3 * t + 1], object[3 * t + 2]),
                valid: true,
                reprojection_error_px: None,
            }],
        };
        let (a, m) = objects.to_arrow().unwrap();
        w.write("object_points", &a, &m, stamp as u64, stamp as u64)
            .unwrap();
        let state = RobotState {
            header: Header::new(stamp + 1, "base").with_seq(t as i64),
            base_from_ee: frame_pose(&ds, ep, t),
            gripper_closed: gripper[t] > 0.0,
            gripper_width_m: width[t],
            force: force[t],
            force_unit: ForceUnit::RawNorm,
            keypoints: robot[27 * t..27 * t + 27]
                .chunks(3)
                .map(|p| Point3::new(p[0], p[1], p[2]))
                .collect(),
        };
        let (a, m) = state.to_arrow().unwrap();
        w.write(
            "robot_state",
            &a,
            &m,
            (stamp + 1) as u64,
            (stamp + 1) as u64,
        )
        .unwrap();
    }
    w.finish().unwrap();

    let out = flow.run(120);
    assert!(out.status.success(), "{}", text(&out));
    let (rec, problems) = read_recording(&flow.path("out.mcap"));
    assert!(problems.is_empty(), "{problems:?}");
    let poses: Vec<EePose> = decode_all(&rec["ee_pose"]);
    let grips: Vec<GripperCommand> = decode_all(&rec["gripper_command"]);
    // One action per robot state once the object points are known. dora does not order two
    // inputs against each other: the first state may come before the first object points,
    // and then has no action.
    let skipped = len - poses.len();
    assert!(
        skipped <= 1,
        "{} actions for {len} robot states",
        poses.len()
    );
    assert_eq!(grips.len(), poses.len());
    assert_eq!(rec["chunk"].len(), poses.len());
    // the action after observation t targets frame t + 1
    let errors: Vec<f64> = (0..poses.len())
        .map(|k| {
            let t = k + skipped;
            let want = frame_pose(&ds, ep, (t + 1).min(len - 1));
            (poses[k].base_from_ee.translation.vector - want.translation.vector).norm()
        })
        .collect();
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    eprintln!(
        "held-out pose error: mean {:.1} mm, max {:.1} mm",
        1e3 * mean,
        1e3 * errors.iter().cloned().fold(0.0, f64::max)
    );
    assert!(mean < 0.04, "mean position error {mean} m");
    // open while the demo is open, grasp with about the demo's force at the end
    assert!(
        grips[..20].iter().all(|g| g.action == GripperAction::Move),
        "{:?}",
        grips.iter().map(|g| g.action).collect::<Vec<_>>()
    );
    let last = grips.last().unwrap();
    assert_eq!(last.action, GripperAction::Grasp);
    let target = force[len - 1];
    let predicted = last.target_force.expect("FTF grasps carry a force target");
    assert!(
        (predicted - target).abs() < 0.3 * target.max(1.0),
        "grasp force {predicted} vs demo {target}"
    );
}
