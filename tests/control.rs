//! The force controller in a real dataflow, closing the loop with the gripper model node.

use feelforce_schemas::{ControllerEvent, ControllerEventKind, ForceSample, GripperCommand};
use feelforce_tests::{Flow, decode_all, read_recording, text};

#[test]
fn force_controller_closes_until_the_model_reads_the_target_then_opens() {
    let flow = Flow::new(
        r#"
nodes:
  - id: model
    path: ff-gripper-model
    env: { FF_MODEL_TARGET: "70", FF_MODEL_SECONDS: "4", FF_MODEL_NOISE: "0.5" }
    inputs:
      gripper: controller/gripper
    outputs: [policy, force]
  - id: controller
    path: ff-force-controller
    env: { FF_FORCE_CEILING: "150" }
    inputs:
      policy: model/policy
      force: model/force
    outputs: [gripper, events]
  - id: recorder
    path: ff-recorder
    env: { FF_RECORDER_PATH: "{dir}/out.mcap" }
    inputs:
      events: { source: controller/events, queue_size: 1000, queue_policy: backpressure }
      gripper: { source: controller/gripper, queue_size: 1000, queue_policy: backpressure }
      force: { source: model/force, queue_size: 2000, queue_policy: backpressure }
"#,
    );
    let out = flow.run(60);
    assert!(out.status.success(), "{}", text(&out));
    let (rec, problems) = read_recording(&flow.path("out.mcap"));
    assert!(problems.is_empty());
    let events: Vec<ControllerEvent> = decode_all(&rec["events"]);
    let kinds: Vec<ControllerEventKind> = events.iter().map(|e| e.event).collect();
    let conv = kinds
        .iter()
        .position(|k| *k == ControllerEventKind::Converged)
        .unwrap_or_else(|| panic!("{kinds:?}"));
    assert!(
        (events[conv].measured_force - 70.0).abs() < 15.0,
        "{:?}",
        events[conv]
    );
    assert_eq!(
        kinds.last(),
        Some(&ControllerEventKind::Opened),
        "{kinds:?}"
    );
    assert!(!kinds.contains(&ControllerEventKind::Ceiling));
    let gripper: Vec<GripperCommand> = decode_all(&rec["gripper"]);
    assert!(gripper.iter().all(|g| (0.0..=0.08).contains(&g.width_m)));
    assert_eq!(gripper.last().unwrap().width_m, 0.08, "opened at the end");
    let force: Vec<ForceSample> = decode_all(&rec["force"]);
    assert!(force.iter().all(|f| f.force < 150.0), "the ceiling held");
}
