//! Calibration on images rendered through a known camera: the known intrinsics, distortion and
//! extrinsics come back.

use feelforce_geometry::PinholeCamera;
use feelforce_vision::calibrate::{
    Board, MarkerView, base_from_camera_looking_at, calibrate_extrinsics, calibrate_intrinsics,
};
use feelforce_vision::render::{aruco_marker, charuco_texture, checkerboard, render_plane};
use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};

fn true_camera() -> PinholeCamera {
    let k = Matrix3::new(612.0, 0.0, 318.5, 0.0, 608.0, 243.0, 0.0, 0.0, 1.0);
    let base_from_camera = base_from_camera_looking_at(
        Point3::new(1.1, 0.35, 0.75),
        Point3::new(0.45, 0.0, 0.1),
        Vector3::z(),
    );
    PinholeCamera::new(
        "camera_1",
        640,
        480,
        k,
        &[0.08, -0.15, 0.0008, -0.0005, 0.0],
        base_from_camera,
    )
    .unwrap()
}

/// Board poses in the camera frame: 0.35-0.6 m away, tilted up to ~35 degrees, filling
/// different parts of the image.
fn board_poses(board_w: f64, board_h: f64) -> Vec<Isometry3<f64>> {
    let mut out = Vec::new();
    let tilts = [
        (0.0, 0.0),
        (0.5, 0.0),
        (-0.5, 0.0),
        (0.0, 0.5),
        (0.0, -0.5),
        (0.4, 0.4),
        (-0.4, 0.35),
        (0.35, -0.45),
        (-0.3, -0.3),
        (0.2, 0.1),
        (-0.1, 0.55),
        (0.55, -0.2),
    ];
    for (n, (ax, ay)) in tilts.iter().enumerate() {
        let z = 0.38 + 0.04 * (n % 5) as f64;
        let off = [
            (-0.06, -0.04),
            (0.05, 0.03),
            (0.0, 0.05),
            (-0.05, 0.04),
            (0.06, -0.05),
        ][n % 5];
        let rot = UnitQuaternion::from_euler_angles(*ax, *ay, 0.1 * (n as f64 - 5.0) * 0.3);
        // Centre the board at (off, z): plane origin is its top-left corner.
        let centre = Vector3::new(off.0, off.1, z);
        let t = centre - rot * Vector3::new(board_w / 2.0, board_h / 2.0, 0.0);
        out.push(Isometry3::from_parts(Translation3::from(t), rot));
    }
    out
}

#[test]
fn checkerboard_calibration_recovers_the_rendering_camera() {
    let cam = true_camera();
    let tex = checkerboard(9, 7, 0.025, 40).unwrap();
    let views: Vec<_> = board_poses(tex.width_m(), tex.height_m())
        .iter()
        .map(|p| render_plane(&cam, &tex, p, 128.0).unwrap())
        .collect();
    let r = calibrate_intrinsics(
        &views,
        Board::Checkerboard {
            squares_x: 9,
            squares_y: 7,
            square_m: 0.025,
        },
    )
    .unwrap();
    assert!(r.skipped.is_empty(), "board not found in {:?}", r.skipped);
    assert!(r.rms_px < 0.15, "rms {}", r.rms_px);
    let k = r.k;
    for (got, want, what) in [
        (k[(0, 0)], 612.0, "fx"),
        (k[(1, 1)], 608.0, "fy"),
        (k[(0, 2)], 318.5, "cx"),
        (k[(1, 2)], 243.0, "cy"),
    ] {
        assert!((got - want).abs() < 2.0, "{what}: {got} vs {want}");
    }
    // Distortion: compare the effect (pixel displacement) rather than coefficients, which trade off.
    let est = PinholeCamera::new("est", 640, 480, r.k, &r.dist, cam.base_from_camera).unwrap();
    let mut worst: f64 = 0.0;
    for (x, y) in [
        (0.0, 0.0),
        (0.4, 0.3),
        (-0.45, 0.3),
        (0.45, -0.32),
        (-0.3, -0.3),
    ] {
        let xn = nalgebra::Vector2::new(x, y);
        let a = cam.normalized_to_pixel(xn);
        let b = est.normalized_to_pixel(xn);
        worst = worst.max((a - b).norm());
    }
    assert!(worst < 1.0, "distortion model differs by {worst} px");
    assert_eq!((r.width, r.height), (640, 480));
}

#[test]
fn charuco_calibration_recovers_the_rendering_camera() {
    let cam = true_camera();
    let tex = charuco_texture(7, 5, 0.035, 0.026, 60).unwrap();
    let views: Vec<_> = board_poses(tex.width_m(), tex.height_m())
        .iter()
        .map(|p| render_plane(&cam, &tex, p, 128.0).unwrap())
        .collect();
    let r = calibrate_intrinsics(
        &views,
        Board::Charuco {
            squares_x: 7,
            squares_y: 5,
            square_m: 0.035,
            marker_m: 0.026,
        },
    )
    .unwrap();
    assert!(
        r.per_view_px.len() >= 8,
        "used {} views",
        r.per_view_px.len()
    );
    assert!(r.rms_px < 0.3, "rms {}", r.rms_px);
    assert!(
        (r.k[(0, 0)] - 612.0).abs() < 4.0 && (r.k[(1, 1)] - 608.0).abs() < 4.0,
        "{}",
        r.k
    );
}

#[test]
fn too_few_views_and_blank_images_are_clear_errors() {
    let cam = true_camera();
    let blank = render_plane(
        &cam,
        &checkerboard(9, 7, 0.025, 10).unwrap(),
        &Isometry3::translation(5.0, 5.0, 0.5),
        128.0,
    )
    .unwrap();
    let e = calibrate_intrinsics(
        &[blank.clone(), blank.clone(), blank],
        Board::Checkerboard {
            squares_x: 9,
            squares_y: 7,
            square_m: 0.025,
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("found in 0 of 3"), "{e}");
    assert!(
        calibrate_intrinsics(
            &[],
            Board::Checkerboard {
                squares_x: 9,
                squares_y: 7,
                square_m: 0.025
            }
        )
        .is_err()
    );
}

/// The marker on the gripper: 60 mm, 8 cm in front of the flange, facing the camera side.
fn ee_from_marker() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(-0.03, -0.03, 0.08),
        UnitQuaternion::identity(),
    )
}

fn robot_poses(cam: &PinholeCamera) -> Vec<Isometry3<f64>> {
    // Gripper positions over the workspace; orientation chosen so the marker faces the camera
    // (marker z, into the marker, points away from the camera), with some variation.
    let positions = [
        (0.4, -0.15, 0.2),
        (0.55, 0.1, 0.25),
        (0.45, 0.0, 0.35),
        (0.6, -0.1, 0.15),
        (0.35, 0.15, 0.3),
        (0.5, -0.2, 0.3),
        (0.65, 0.05, 0.22),
        (0.42, 0.08, 0.12),
    ];
    positions
        .iter()
        .enumerate()
        .map(|(n, &(x, y, z))| {
            let p = Point3::new(x, y, z);
            let to_marker: Vector3<f64> =
                (p.coords - cam.base_from_camera.translation.vector).normalize();
            let facing = base_from_camera_looking_at(
                Point3::origin(),
                Point3::from(to_marker),
                Vector3::z(),
            )
            .rotation;
            let wobble = UnitQuaternion::from_euler_angles(
                0.15 * ((n % 3) as f64 - 1.0),
                0.12 * ((n % 2) as f64 - 0.5),
                0.2 * n as f64,
            );
            // base_from_marker rotation = facing * wobble; base_from_ee = base_from_marker * marker_from_ee.
            let base_from_marker =
                Isometry3::from_parts(Translation3::from(p.coords), facing * wobble);
            base_from_marker * ee_from_marker().inverse()
        })
        .collect()
}

#[test]
fn aruco_extrinsics_recover_base_from_camera() {
    let cam = true_camera();
    let tex = aruco_marker(7, 0.06, 0.015, 4000.0).unwrap();
    // The texture's plane frame has its origin at the quiet zone's corner: shift to the marker's.
    let marker_from_texture = Isometry3::translation(-0.015, -0.015, 0.0);
    let views: Vec<MarkerView> = robot_poses(&cam)
        .into_iter()
        .map(|base_from_ee| {
            let camera_from_texture = cam.base_from_camera.inverse()
                * base_from_ee
                * ee_from_marker()
                * marker_from_texture;
            MarkerView {
                image: render_plane(&cam, &tex, &camera_from_texture, 110.0).unwrap(),
                base_from_ee,
            }
        })
        .collect();
    let r = calibrate_extrinsics(&cam, &views, 7, 0.06, &ee_from_marker()).unwrap();
    assert!(r.skipped.is_empty(), "marker missed in {:?}", r.skipped);
    assert!(r.rms_px < 0.5, "rms {}", r.rms_px);
    let dt =
        (r.base_from_camera.translation.vector - cam.base_from_camera.translation.vector).norm();
    let dr = r
        .base_from_camera
        .rotation
        .angle_to(&cam.base_from_camera.rotation)
        .to_degrees();
    assert!(dt < 0.004, "translation off by {dt} m");
    assert!(dr < 0.3, "rotation off by {dr} deg");
    // A wrong marker id finds nothing and says so.
    let e = calibrate_extrinsics(&cam, &views, 3, 0.06, &ee_from_marker()).unwrap_err();
    assert!(
        e.to_string().contains("marker 3 was found in 0 of 8"),
        "{e}"
    );
}
