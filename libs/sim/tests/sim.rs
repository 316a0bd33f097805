//! The simulator on the real Panda model: it loads, holds still, follows a TCP target within a
//! few millimetres, the hand opens, closes on the cube and squeezes it with the asked force
//! (the fingertip pad feels it), the cube lifts with the hand, and both cameras render the
//! scene offscreen.

use feelforce_sim::{Channels, HandCommand, MAX_WIDTH_M, PandaAssets, SceneSpec, Sim};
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
fn all_cameras_render_in_one_call_bgr_or_rgb_and_a_still_scene_is_not_drawn_again() {
    let mut s = sim();
    let rgb = s.render_all(Channels::Rgb).unwrap();
    let bgr = s.render_all(Channels::Bgr).unwrap();
    assert_eq!(rgb.len(), 2);
    for (a, b) in rgb.iter().zip(&bgr) {
        assert_eq!(a.len(), 640 * 480 * 3);
        let swapped: Vec<u8> = a.chunks(3).flat_map(|p| [p[2], p[1], p[0]]).collect();
        assert_eq!(&swapped, &**b, "bgr is rgb with red and blue swapped");
    }
    assert_eq!(s.render_counts(), (4, 0));
    // nothing moved: the same frames, the same buffers
    let again = s.render_all(Channels::Bgr).unwrap();
    assert!(
        again
            .iter()
            .zip(&bgr)
            .all(|(a, b)| a.as_ptr() == b.as_ptr())
    );
    assert_eq!(s.render_counts(), (4, 2));
    // the arm moves: drawn again, and the image changes
    s.set_tcp_target(&down_at(Vector3::new(0.45, 0.15, 0.55)));
    s.advance(1.0);
    let moved = s.render_all(Channels::Bgr).unwrap();
    assert_eq!(s.render_counts(), (6, 2));
    let diff = moved[0]
        .iter()
        .zip(bgr[0].iter())
        .filter(|(a, b)| a != b)
        .count();
    assert!(diff > 1000, "{diff} bytes changed after the arm moved");
}

#[test]
fn simplified_render_meshes_draw_nearly_the_same_image_as_the_models_own() {
    let assets = PandaAssets::from_env().unwrap();
    let mut frames = Vec::new();
    for ratio in [1.0, feelforce_sim::DEFAULT_RENDER_MESH_RATIO] {
        let spec = SceneSpec {
            render_mesh_ratio: ratio,
            ..SceneSpec::default()
        };
        let mut s = Sim::new(&assets, &spec).unwrap();
        s.set_tcp_target(&down_at(Vector3::new(0.5, -0.1, 0.6)));
        s.advance(0.5);
        frames.push(s.render("camera_1").unwrap());
    }
    let (a, b) = (&frames[0], &frames[1]);
    let mean = a
        .iter()
        .zip(b)
        .map(|(x, y)| x.abs_diff(*y) as f64)
        .sum::<f64>()
        / a.len() as f64;
    let changed = a
        .chunks(3)
        .zip(b.chunks(3))
        .filter(|(p, q)| (0..3).any(|k| p[k].abs_diff(q[k]) > 40))
        .count() as f64
        / (640.0 * 480.0);
    assert!(a != b, "the simplified meshes are drawn");
    assert!(
        mean < 2.0 && changed < 0.01,
        "mean difference {mean} levels, {:.2}% of pixels changed by > 40",
        changed * 100.0
    );
}

#[test]
fn a_render_mesh_ratio_outside_0_1_is_refused() {
    for ratio in [0.0, -0.5, 1.5, f32::NAN] {
        let spec = SceneSpec {
            render_mesh_ratio: ratio,
            ..SceneSpec::default()
        };
        let e = Sim::new(&PandaAssets::from_env().unwrap(), &spec)
            .err()
            .unwrap_or_else(|| panic!("ratio {ratio} accepted"));
        assert!(e.to_string().contains("render_mesh_ratio"), "{e}");
    }
}

#[test]
fn missing_assets_are_named() {
    let e = PandaAssets::new(std::path::Path::new("/nonexistent")).unwrap_err();
    assert!(
        e.to_string().contains("panda.xml") && e.to_string().contains("scripts/setup.sh"),
        "{e}"
    );
}
