//! Robot-teleoperation demos through the deployment's limits and sensors; errors name what is
//! wrong. (Closed-loop trials of trained policies: tests/demo.rs in the workspace tests.)

use feelforce_eval::{Disturbance, TrialSpec, robot_demo, run_trial};
use feelforce_sim::{Outcome, Task};

#[test]
fn a_teleoperated_robot_records_states_object_points_and_its_fingertip() {
    // 10 N is a firm grasp: fine for the cap, too much for the stacked cups
    let (ep, outcome) = robot_demo(Task::Cap, 1, 10.0).unwrap();
    assert_eq!(outcome, Outcome::Success);
    let secs =
        (ep.states.last().unwrap().header.stamp_ns - ep.states[0].header.stamp_ns) as f64 * 1e-9;
    let rate = (ep.states.len() - 1) as f64 / secs;
    assert!((rate - 30.0).abs() < 1.0, "{rate} Hz");
    assert!(ep.states.iter().all(|s| s.keypoints.len() == 9));
    assert!(ep.states.iter().any(|s| s.gripper_closed));
    assert!(ep.objects.len() + 5 >= ep.states.len());
    assert!(ep.objects.iter().all(|o| o.points.len() == 2));
    assert!(ep.forces.len() > 3 * ep.states.len());
    let peak = ep.forces.iter().map(|f| f.force).fold(0.0, f64::max);
    // 12 sensor units per newton, 10 N on the pad (plus the touch transient)
    assert!((90.0..220.0).contains(&peak), "{peak}");
    let (_, cups) = robot_demo(Task::Cups, 1, 10.0).unwrap();
    assert_eq!(cups, Outcome::LiftedStack);
}

#[test]
fn bad_settings_are_named() {
    let e = robot_demo(Task::Egg, 1, 100.0).unwrap_err().to_string();
    assert!(e.contains("0-70 N"), "{e}");
    let e = run_trial(
        std::path::Path::new("/nonexistent/policy.onnx"),
        &TrialSpec::new(Task::Egg, 1),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("/nonexistent/policy.onnx"), "{e}");
    let e = run_trial(
        std::path::Path::new("/nonexistent/policy.onnx"),
        &TrialSpec {
            duration_s: 0.0,
            ..TrialSpec::new(Task::Egg, 1)
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("must be > 0"), "{e}");
    assert!(
        Disturbance::parse("shake")
            .unwrap_err()
            .to_string()
            .contains("hold, press or reorient")
    );
}
