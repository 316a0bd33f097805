use super::*;
use feelforce_geometry::retarget::keypoints_from_pose;
use feelforce_policy::config::{Normalization, PolicyConfig, Range};
use feelforce_policy::model::PolicyModel;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

fn target_pose() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.5, -0.1, 0.3),
        UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.1, 0.3),
    )
}

/// A policy whose heads are constant: it always predicts the keypoints of `target_pose`, the
/// given gripper value (in [-1, 1]) and force (in [0, 50]).
fn constant_policy(dir: &std::path::Path, gripper: f64, force: f64, space: ActionSpace) -> PathBuf {
    let offsets = default_keypoint_offsets();
    let kp: Vec<f64> = keypoints_from_pose(&target_pose(), &offsets)
        .iter()
        .flat_map(|p| [p.x, p.y, p.z])
        .collect();
    let cfg = PolicyConfig {
        history: 3,
        chunk: 4,
        robot_points: offsets.len(),
        object_points: 1,
        width: 16,
        layers: 1,
        heads: 2,
        projector_hidden: 16,
        head_hidden: 8,
        action_space: space,
        ..PolicyConfig::default()
    };
    let norm = Normalization {
        robot_points: Range::new(kp.clone(), kp.iter().map(|v| v + 1.0).collect()),
        object_points: Range::new(vec![0.0; 3], vec![1.0; 3]),
        gripper: Range::new(vec![-1.0], vec![1.0]),
        force: Range::new(vec![0.0], vec![50.0]),
    };
    let model =
        PolicyModel::with_constant_heads(cfg, norm, (gripper + 1.0) / 2.0, force / 50.0).unwrap();
    let path = dir.join(format!("policy-{gripper}-{}.onnx", space.name()));
    feelforce_policy::onnx::export(&model, 0, &path).unwrap();
    path
}

fn config(model: PathBuf) -> Config {
    Config::parse_from(["ff-policy", "--model", model.to_str().unwrap()])
}

fn state(t: i64) -> RobotState {
    let pose = Isometry3::translation(0.4, 0.0, 0.4)
        * UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
    RobotState {
        header: Header::new(t, "base"),
        base_from_ee: pose,
        gripper_closed: false,
        gripper_width_m: 0.08,
        force: 0.0,
        force_unit: ForceUnit::RawNorm,
        keypoints: keypoints_from_pose(&pose, &default_keypoint_offsets()),
    }
}

fn objects() -> Points3d {
    Points3d {
        header: Header::new(0, "base"),
        point_set: "scene".into(),
        points: vec![feelforce_schemas::Point3dObs {
            position_m: Point3::new(0.5, 0.0, 0.05),
            valid: true,
            reprojection_error_px: None,
        }],
    }
}

#[test]
fn pose_follows_predicted_keypoints_and_gripper_carries_the_force() {
    let dir = tempfile::tempdir().unwrap();
    let mut node = PolicyNode::new(config(constant_policy(
        dir.path(),
        0.8,
        30.0,
        ActionSpace::Ftf,
    )))
    .unwrap();
    // no object points yet: nothing to do
    assert!(node.on_robot_state(&state(1)).unwrap().is_none());
    node.on_object_points(&objects()).unwrap();
    let a = node.on_robot_state(&state(2)).unwrap().unwrap();
    let err = (a.pose.base_from_ee.translation.vector - target_pose().translation.vector).norm();
    assert!(err < 1e-4, "position error {err}");
    assert!(
        a.pose
            .base_from_ee
            .rotation
            .angle_to(&target_pose().rotation)
            < 1e-3
    );
    assert_eq!(a.gripper.action, GripperAction::Grasp);
    // FTF: a force target for the force controller, no grasp force in newtons
    let target = a
        .gripper
        .target_force
        .expect("an FTF grasp carries its force target");
    assert!((target - 30.0).abs() < 1e-3, "{target}");
    assert_eq!(a.gripper.force_n, 0.0);
    assert_eq!(a.chunk.steps.len(), 4);
    // a wrong-sized observation is an error, not a panic
    let mut bad = state(3);
    bad.keypoints.pop();
    assert!(
        node.on_robot_state(&bad)
            .unwrap_err()
            .to_string()
            .contains("keypoints")
    );
}

#[test]
fn open_predictions_open_and_baselines_use_their_own_channel() {
    let dir = tempfile::tempdir().unwrap();
    let mut node = PolicyNode::new(config(constant_policy(
        dir.path(),
        -0.9,
        30.0,
        ActionSpace::Ftf,
    )))
    .unwrap();
    node.on_object_points(&objects()).unwrap();
    let a = node.on_robot_state(&state(2)).unwrap().unwrap();
    assert_eq!(
        (a.gripper.action, a.gripper.width_m),
        (GripperAction::Move, 0.08)
    );

    let mut binary = PolicyNode::new(config(constant_policy(
        dir.path(),
        0.9,
        5.0,
        ActionSpace::BinaryGripper,
    )))
    .unwrap();
    binary.on_object_points(&objects()).unwrap();
    let a = binary.on_robot_state(&state(2)).unwrap().unwrap();
    assert_eq!(
        (a.gripper.action, a.gripper.force_n, a.gripper.target_force),
        (GripperAction::Grasp, 70.0, None)
    );

    // continuous: the gripper value is an opening in metres, clamped to the hand's range
    let mut cont = PolicyNode::new(config(constant_policy(
        dir.path(),
        0.5,
        5.0,
        ActionSpace::ContinuousGripper,
    )))
    .unwrap();
    cont.on_object_points(&objects()).unwrap();
    let a = cont.on_robot_state(&state(2)).unwrap().unwrap();
    assert_eq!(a.gripper.action, GripperAction::Move);
    assert!((a.gripper.width_m - 0.08).abs() < 1e-9);
}

#[test]
fn config_errors_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let missing = PolicyNode::new(config(dir.path().join("nope.onnx")))
        .err()
        .unwrap()
        .to_string();
    assert!(
        missing.contains("nope.onnx") && missing.contains("feelforce train"),
        "{missing}"
    );
    let corrupt = dir.path().join("corrupt.onnx");
    std::fs::write(&corrupt, b"\x08\x07garbage").unwrap();
    let e = PolicyNode::new(config(corrupt)).err().unwrap().to_string();
    assert!(e.contains("corrupt.onnx"), "{e}");
    let model = constant_policy(dir.path(), 0.0, 0.0, ActionSpace::Ftf);
    let mut c = config(model);
    c.keypoint_offsets = Some("0,0,0;0,0,0.1".into());
    let e = PolicyNode::new(c).err().unwrap().to_string();
    assert!(e.contains("keypoint offsets"), "{e}");
    // bounds of the gripper commands that would panic at the first command
    for (set, name) in [
        (
            (|c: &mut Config| c.open_width_m = -0.01) as fn(&mut Config),
            "FF_POLICY_OPEN_WIDTH_M",
        ),
        (
            |c: &mut Config| c.max_force = f64::NAN,
            "FF_POLICY_MAX_FORCE",
        ),
        (|c: &mut Config| c.temporal_k = -1.0, "FF_POLICY_TEMPORAL_K"),
        (|c: &mut Config| c.threads = 100, "FF_POLICY_THREADS=100"),
        (
            |c: &mut Config| c.close_above = f64::NAN,
            "FF_POLICY_CLOSE_ABOVE=NaN",
        ),
        (
            |c: &mut Config| c.open_below = 0.0,
            "FF_POLICY_OPEN_BELOW=0 is above",
        ),
        (
            |c: &mut Config| c.gripper_speed_m_s = 0.0,
            "FF_POLICY_GRIPPER_SPEED_M_S=0",
        ),
        (
            |c: &mut Config| c.binary_force_n = f64::INFINITY,
            "FF_POLICY_BINARY_FORCE_N=inf",
        ),
        (
            |c: &mut Config| c.max_observation_age_s = 0.0,
            "FF_POLICY_MAX_OBSERVATION_AGE_S=0",
        ),
        (
            |c: &mut Config| c.max_points_age_s = f64::NAN,
            "FF_POLICY_MAX_POINTS_AGE_S=NaN",
        ),
        (
            |c: &mut Config| c.trigger = "camera".into(),
            "FF_POLICY_TRIGGER",
        ),
        (
            |c: &mut Config| c.keypoint_offsets = Some("0,0".into()),
            "FF_POLICY_KEYPOINT_OFFSETS",
        ),
    ] {
        // checked before the model is loaded (this one does not exist)
        let mut c = config(dir.path().join("nope.onnx"));
        set(&mut c);
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains(name), "{e}");
        let e = PolicyNode::new(c).err().unwrap().to_string();
        assert!(e.contains(name), "{e}");
    }
    let mut c = config(dir.path().join("nope.onnx"));
    c.max_points_age_s = f64::INFINITY;
    assert!(c.validate().is_ok(), "inf: no limit");
}

#[test]
fn a_robot_state_without_keypoints_gets_them_from_its_pose() {
    // franka-sink reports only the pose; the node adds the keypoints from its offsets.
    let dir = tempfile::tempdir().unwrap();
    let model = constant_policy(dir.path(), 0.8, 30.0, ActionSpace::Ftf);
    let (mut with, mut without) = (
        PolicyNode::new(config(model.clone())).unwrap(),
        PolicyNode::new(config(model)).unwrap(),
    );
    with.on_object_points(&objects()).unwrap();
    without.on_object_points(&objects()).unwrap();
    let mut bare = state(2);
    bare.keypoints.clear();
    let a = with.on_robot_state(&state(2)).unwrap().unwrap();
    let b = without.on_robot_state(&bare).unwrap().unwrap();
    assert_eq!(a.chunk, b.chunk, "the same observation either way");
}

#[test]
fn an_object_points_trigger_steps_on_each_observation_stamped_with_its_robot_state() {
    let dir = tempfile::tempdir().unwrap();
    let model = constant_policy(dir.path(), 0.8, 30.0, ActionSpace::Ftf);
    let mut c = config(model);
    c.trigger = "object_points".into();
    let mut node = PolicyNode::new(c).unwrap();
    // points before any robot state: nothing to step on yet
    assert!(node.on_object_points(&objects()).unwrap().is_none());
    // robot states only update the observation
    assert!(node.on_robot_state(&state(100_000_000)).unwrap().is_none());
    let mut seen = objects();
    seen.header.stamp_ns = 123_456_789;
    let a = node.on_object_points(&seen).unwrap().unwrap();
    // the action starts from that robot state: it carries its stamp (its age shows)
    assert_eq!(a.pose.header.stamp_ns, 100_000_000);
    assert_eq!(a.gripper.header.stamp_ns, 100_000_000);
    assert_eq!(a.gripper.action, GripperAction::Grasp);
    // a tick wired in as well does not step it too: it is only answered on `step`
    use feelforce_node::{Ctx, Message, Node};
    let mut ctx = Ctx::new(200_000_000);
    node.on_input(&mut ctx, "tick", &Message::tick(200_000_000))
        .unwrap();
    let sent: Vec<String> = ctx
        .take()
        .into_iter()
        .map(|(id, _)| id.into_owned())
        .collect();
    assert_eq!(
        sent,
        ["step"],
        "a tick stepped an object_points-triggered policy"
    );
    // an unknown trigger names the choices
    let mut bad = config(constant_policy(dir.path(), 0.0, 0.0, ActionSpace::Ftf));
    bad.trigger = "camera".into();
    let e = PolicyNode::new(bad).err().unwrap().to_string();
    assert!(e.contains("object_points"), "{e}");
}

/// The gripper-state bug of deploy.yml and deploy-sim.yml: the force controller squeezes with
/// `move` commands, so the simulator reports `gripper_closed = false` and a Franka reports
/// `is_grasped = false` while the fingers hold the object. The policy's gripper observation is
/// what it commanded (as in its training data), whatever the backend reports.
#[test]
fn the_policy_observes_its_commanded_grasp_while_the_robot_reports_open() {
    let dir = tempfile::tempdir().unwrap();
    let mut node = PolicyNode::new(config(constant_policy(
        dir.path(),
        0.9,
        30.0,
        ActionSpace::Ftf,
    )))
    .unwrap();
    node.on_object_points(&objects()).unwrap();
    let open = state(2);
    assert!(
        !open.gripper_closed,
        "both backends report open under move commands"
    );
    let a = node.on_robot_state(&open).unwrap().unwrap();
    assert_eq!(a.gripper.action, GripperAction::Grasp);
    // before any decision: the robot's report
    assert_eq!(node.gripper_observation(), Some(-1.0));
    node.on_robot_state(&state(3)).unwrap().unwrap();
    assert_eq!(
        node.gripper_observation(),
        Some(1.0),
        "the policy must see its grasp"
    );
    assert_eq!(node.commanded_closed(), Some(true));
}

/// While the force controller closes (its `closing` event), the policy does not step, so the
/// arm holds its pose; any end of the episode releases it.
#[test]
fn the_policy_holds_while_the_force_controller_closes() {
    use feelforce_schemas::{ControllerEvent, ControllerEventKind, ForceUnit, Header};
    let dir = tempfile::tempdir().unwrap();
    let mut node = PolicyNode::new(config(constant_policy(
        dir.path(),
        0.9,
        30.0,
        ActionSpace::Ftf,
    )))
    .unwrap();
    node.on_object_points(&objects()).unwrap();
    let event = |kind| ControllerEvent {
        header: Header::new(0, "gripper"),
        event: kind,
        target_force: 30.0,
        measured_force: 0.0,
        gripper_width_m: 0.08,
        iteration: 0,
        force_unit: ForceUnit::RawNorm,
        detail: String::new(),
    };
    node.on_controller_event(&event(ControllerEventKind::Closing));
    assert!(node.on_robot_state(&state(2)).unwrap().is_none());
    node.on_controller_event(&event(ControllerEventKind::Trace));
    assert!(node.holding());
    node.on_controller_event(&event(ControllerEventKind::Converged));
    assert!(node.on_robot_state(&state(3)).unwrap().is_some());
}

/// Ticked by the simulator's clock: the step is at the clock's time (not the runner's), and
/// every tick is answered once (the simulator's lockstep): by the action, or on `step`.
#[test]
fn a_clock_tick_steps_at_its_stamp_and_is_always_answered() {
    use feelforce_node::{Ctx, Message, Node};
    use feelforce_schemas::{ArrowMessage, EePose, Header, Tick};
    let dir = tempfile::tempdir().unwrap();
    let mut c = config(constant_policy(dir.path(), 0.9, 30.0, ActionSpace::Ftf));
    c.trigger = "tick".into();
    let mut node = PolicyNode::new(c).unwrap();
    let tick = |ns: i64| {
        Message::encode(
            "clock",
            &Tick {
                header: Header::new(ns, "sim"),
            },
            0,
        )
        .unwrap()
    };
    let sent = |ctx: &mut Ctx| -> Vec<(String, Message)> {
        ctx.take()
            .into_iter()
            .map(|(id, m)| (id.into_owned(), m))
            .collect()
    };
    // nothing observed yet: no action, but the tick is answered with its own stamp
    let mut ctx = Ctx::new(5);
    node.on_input(&mut ctx, "tick", &tick(100_000_000)).unwrap();
    let out = sent(&mut ctx);
    assert_eq!(
        out.len(),
        1,
        "{:?}",
        out.iter().map(|o| &o.0).collect::<Vec<_>>()
    );
    let step = Tick::from_arrow(out[0].1.data.as_ref(), &out[0].1.meta).unwrap();
    assert_eq!(
        (out[0].0.as_str(), step.header.stamp_ns),
        ("step", 100_000_000)
    );
    // points captured at the tick's own instant wait for the next tick (in a simulated
    // lockstep they may or may not have been triangulated by then)
    node.on_robot_state(&state(2)).unwrap();
    let mut late = objects();
    late.header.stamp_ns = 150_000_000;
    node.on_object_points(&late).unwrap();
    let mut ctx = Ctx::new(5);
    node.on_input(&mut ctx, "tick", &tick(150_000_000)).unwrap();
    let ids: Vec<String> = sent(&mut ctx).into_iter().map(|o| o.0).collect();
    assert_eq!(
        ids,
        ["step"],
        "no points captured before the tick yet: no action"
    );
    // observed, with a robot state older than the tick: the action carries the state's
    // stamp (its observation's), and answers the tick by its metadata: no second answer on
    // `step`
    let mut ctx = Ctx::new(5);
    node.on_input(&mut ctx, "tick", &tick(200_000_000)).unwrap();
    let out = sent(&mut ctx);
    let ids: Vec<&str> = out.iter().map(|o| o.0.as_str()).collect();
    assert_eq!(ids, ["ee_pose", "gripper_command", "chunk"]);
    let pose = EePose::from_arrow(out[0].1.data.as_ref(), &out[0].1.meta).unwrap();
    assert_eq!(pose.header.stamp_ns, 2);
    assert_eq!(
        out[0].1.meta.get(feelforce_schemas::meta::keys::ANSWERS_NS),
        Some(&feelforce_schemas::MetaValue::Int(200_000_000))
    );
    // a robot state 0.6 s old at the tick (FF_POLICY_MAX_OBSERVATION_AGE_S 0.5): no action,
    // the reason reported, the tick still answered
    let mut ctx = Ctx::new(5);
    let e = node
        .on_input(&mut ctx, "tick", &tick(900_000_000))
        .expect_err("stale");
    assert!(
        e.to_string().contains("FF_POLICY_MAX_OBSERVATION_AGE_S"),
        "{e}"
    );
    let ids: Vec<String> = sent(&mut ctx).into_iter().map(|o| o.0).collect();
    assert_eq!(ids, ["step"]);
    // the clock's end ends a tick-triggered policy
    let mut ctx = Ctx::new(5);
    assert_eq!(
        node.on_input_closed(&mut ctx, "tick").unwrap(),
        feelforce_node::Flow::Stop
    );
}

/// Object points not seen valid for longer than FF_POLICY_MAX_POINTS_AGE_S stop the policy
/// (it does not act on an object it has lost); seen again, it steps again. Bad ages are
/// refused at start.
#[test]
fn lost_object_points_expire() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = config(constant_policy(dir.path(), 0.8, 30.0, ActionSpace::Ftf));
    c.max_points_age_s = 1.0;
    c.trigger = "object_points".into();
    let mut node = PolicyNode::new(c.clone()).unwrap();
    let mut p = objects();
    p.header.stamp_ns = 1_000_000_000;
    node.on_robot_state(&state(1_000_000_000)).unwrap();
    assert!(node.on_object_points(&p).unwrap().is_some());
    // occluded: invalid points keep the last position, until it is too old
    let mut lost = objects();
    lost.points[0].valid = false;
    lost.header.stamp_ns = 1_500_000_000;
    node.on_robot_state(&state(1_500_000_000)).unwrap();
    assert!(node.on_object_points(&lost).unwrap().is_some());
    lost.header.stamp_ns = 2_100_000_000;
    node.on_robot_state(&state(2_100_000_000)).unwrap();
    let e = node.on_object_points(&lost).expect_err("expired");
    assert!(e.to_string().contains("FF_POLICY_MAX_POINTS_AGE_S"), "{e}");
    p.header.stamp_ns = 2_200_000_000;
    node.on_robot_state(&state(2_200_000_000)).unwrap();
    assert!(node.on_object_points(&p).unwrap().is_some(), "seen again");
    for bad in [0.0, -1.0, f64::NAN] {
        let mut c = c.clone();
        c.max_observation_age_s = bad;
        let e = PolicyNode::new(c).err().expect("refused").to_string();
        assert!(e.contains("FF_POLICY_MAX_OBSERVATION_AGE_S"), "{e}");
    }
}
