//! The simulator on the real Panda model: it loads, holds still, follows a TCP target within a
//! few millimetres, the hand opens, closes on the cube and squeezes it with the asked force
//! (the fingertip pad feels it), the cube lifts with the hand, and both cameras render the
//! scene offscreen.

use feelforce_sim::{HandCommand, MAX_WIDTH_M, PandaAssets, SceneSpec, Sim};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

fn sim() -> Sim {
    Sim::new(&PandaAssets::from_env().unwrap(), &SceneSpec::default()).unwrap()
}

/// The TCP pointing down at `p`.
fn down_at(p: Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(p),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    )
}

#[test]
fn the_arm_holds_still_then_follows_a_target() {
    let mut s = sim();
    let start = s.tcp_pose();
    s.advance(1.0);
    let drift = (s.tcp_pose().translation.vector - start.translation.vector).norm();
    assert!(
        drift < 0.005,
        "the arm drifted {drift} m with a fixed target"
    );
    assert!(
        (s.gripper_width_m() - MAX_WIDTH_M).abs() < 0.005,
        "open: {}",
        s.gripper_width_m()
    );

    let goal = down_at(Vector3::new(0.5, 0.1, 0.6));
    s.set_tcp_target(&goal);
    s.advance(2.0);
    let err = (s.tcp_pose().translation.vector - goal.translation.vector).norm();
    let ang = s.tcp_pose().rotation.angle_to(&goal.rotation);
    assert!(
        err < 0.01 && ang < 0.05,
        "TCP {err} m, {ang} rad from the target"
    );
}

#[test]
fn the_hand_squeezes_the_cube_with_the_asked_force_and_lifts_it() {
    let mut s = sim();
    let cube = s.body_position("cube").unwrap();
    s.set_tcp_target(&down_at(cube + Vector3::new(0.0, 0.0, 0.12)));
    s.advance(1.5);
    s.set_tcp_target(&down_at(cube + Vector3::new(0.0, 0.0, 0.005)));
    s.advance(1.5);
    assert!(s.fingertip_force_n() < 0.05, "open fingers touch nothing");
    s.set_hand(HandCommand::Squeeze(20.0));
    s.advance(1.0);
    let width = s.gripper_width_m();
    assert!(
        (width - 0.05).abs() < 0.006,
        "closed on the 5 cm cube: {width}"
    );
    let f20 = s.fingertip_force_n();
    s.set_hand(HandCommand::Squeeze(40.0));
    s.advance(0.5);
    let f40 = s.fingertip_force_n();
    assert!(
        (f20 - 20.0).abs() < 3.0 && (f40 - 40.0).abs() < 6.0,
        "pad force {f20} N when squeezing with 20 N, {f40} N with 40 N"
    );
    s.set_tcp_target(&down_at(cube + Vector3::new(0.0, 0.0, 0.15)));
    s.advance(1.5);
    let lifted = s.body_position("cube").unwrap().z - cube.z;
    assert!(lifted > 0.1, "the cube rose {lifted} m with the hand");
}

#[test]
fn both_cameras_render_the_scene() {
    let mut s = sim();
    for cam in s.camera_names() {
        let rgb = s.render(&cam).unwrap();
        assert_eq!(rgb.len(), 640 * 480 * 3);
        // not a blank frame: the table, the robot and the floor give many distinct colours
        let distinct: std::collections::BTreeSet<&[u8]> = rgb.chunks(3).step_by(97).collect();
        assert!(
            distinct.len() > 100,
            "{cam}: {} distinct colours",
            distinct.len()
        );
    }
    assert!(s.render("camera_9").is_err());
}

#[test]
fn missing_assets_are_named() {
    let e = PandaAssets::new(std::path::Path::new("/nonexistent")).unwrap_err();
    assert!(
        e.to_string().contains("panda.xml") && e.to_string().contains("scripts/setup.sh"),
        "{e}"
    );
}
