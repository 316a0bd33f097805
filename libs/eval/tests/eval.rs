//! A trial is the dataflow with the trial set on top, nothing else changed; errors name what
//! is wrong. (Closed-loop trials of trained policies: tests/demo.rs in the workspace tests.)

use std::path::Path;

use feelforce_eval::{TrialSpec, overlay};
use feelforce_graph::Dataflow;
use feelforce_sim::{Disturbance, Task};

const FLOW: &str = "
nodes:
  - id: sim
    path: ff-sim
    inputs: { tick: dora/timer/millis/10 }
    outputs: [robot_state]
    env: { FF_SIM_TASK: bread, FF_SIM_SEED: 1, FF_SIM_DISTURBANCE: press, FF_SIM_SKIN_GAIN: 9 }
  - id: pol
    path: ff-policy
    inputs: { robot_state: sim/robot_state }
    env: { FF_POLICY_MODEL: policy/policy.onnx, FF_POLICY_TRIGGER: robot_state }
  - id: rec
    path: ff-recorder
    inputs: { robot_state: sim/robot_state }
    env: { FF_RECORDER_PATH: out/deploy-sim.mcap }
  - id: tracker
    path: ff-point-tracker
    inputs: { camera_1: sim/camera_1 }
    env: { FF_TRACKER_ANNOTATION: sim-scene.yml }
";

#[test]
fn the_trial_goes_on_top_and_the_rest_is_the_users() {
    let flow = Dataflow::parse(FLOW, Path::new("flows/f.yml")).unwrap();
    let spec = TrialSpec {
        disturbance: Some(Disturbance::HoldDown),
        ..TrialSpec::new(Task::Egg, 1007)
    };
    let f = overlay(
        &flow,
        Path::new("/p/policy.onnx"),
        &spec,
        Path::new("/trial"),
    )
    .unwrap();
    let sim = f.node("sim").unwrap().env_strings();
    assert_eq!(sim["FF_SIM_TASK"], "egg");
    assert_eq!(sim["FF_SIM_SEED"], "1007");
    assert_eq!(sim["FF_SIM_DISTURBANCE"], "hold");
    assert_eq!(sim["FF_SIM_OUTCOME_FILE"], "/trial/outcome.json");
    assert_eq!(sim["FF_SIM_SKIN_GAIN"], "9", "the user's settings stay");
    assert_eq!(
        f.node("pol").unwrap().env_strings()["FF_POLICY_MODEL"],
        "/p/policy.onnx"
    );
    assert_eq!(
        f.node("pol").unwrap().env_strings()["FF_POLICY_TRIGGER"],
        "robot_state"
    );
    assert_eq!(
        f.node("rec").unwrap().env_strings()["FF_RECORDER_PATH"],
        "/trial/deploy-sim.mcap"
    );
    assert_eq!(
        f.node("tracker").unwrap().env_strings()["FF_TRACKER_ANNOTATION"],
        "sim-scene.yml",
        "no annotation for the trial: the file's"
    );
    let with_scene = TrialSpec {
        annotation: Some("/demos/egg/scene.yml".into()),
        ..spec.clone()
    };
    let f = overlay(&flow, Path::new("/p.onnx"), &with_scene, Path::new("/t")).unwrap();
    assert_eq!(
        f.node("tracker").unwrap().env_strings()["FF_TRACKER_ANNOTATION"],
        "/demos/egg/scene.yml",
        "the task's annotation for every tracker"
    );
    // undisturbed: the file's disturbance goes
    let f = overlay(
        &flow,
        Path::new("/p/policy.onnx"),
        &TrialSpec::new(Task::Egg, 1),
        Path::new("/t"),
    )
    .unwrap();
    assert!(
        !f.node("sim")
            .unwrap()
            .env
            .contains_key("FF_SIM_DISTURBANCE")
    );
}

#[test]
fn bad_settings_are_named() {
    let flow = Dataflow::parse(FLOW, Path::new("flows/f.yml")).unwrap();
    let zero = TrialSpec {
        duration_s: 0.0,
        ..TrialSpec::new(Task::Egg, 1)
    };
    let e = overlay(&flow, Path::new("p.onnx"), &zero, Path::new("/t"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("must be > 0"), "{e}");
    let mut no_sim = flow.clone();
    no_sim.remove_node("sim").unwrap();
    let e = overlay(
        &no_sim,
        Path::new("p.onnx"),
        &TrialSpec::new(Task::Egg, 1),
        Path::new("/t"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("flows/f.yml") && e.contains("no node runs ff-sim"),
        "{e}"
    );
    assert!(
        Disturbance::parse("shake")
            .unwrap_err()
            .contains("hold, press or reorient")
    );
}
