//! `feelforce calibrate` end to end on PNG files rendered through a known camera.

use std::process::Command;

use feelforce_geometry::{Calibration, PinholeCamera};
use feelforce_tests::{node_bin, text};
use feelforce_vision::calibrate::base_from_camera_looking_at;
use feelforce_vision::opencv::core::Vector;
use feelforce_vision::render::{aruco_marker, checkerboard, render_plane};
use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};

fn camera() -> PinholeCamera {
    let k = Matrix3::new(605.0, 0.0, 322.0, 0.0, 603.0, 238.0, 0.0, 0.0, 1.0);
    let pose = base_from_camera_looking_at(
        Point3::new(0.2, -0.9, 0.7),
        Point3::new(0.5, 0.0, 0.1),
        Vector3::z(),
    );
    PinholeCamera::new("camera_2", 640, 480, k, &[0.05, -0.1, 0.0, 0.0, 0.0], pose).unwrap()
}

fn save(path: &std::path::Path, m: &feelforce_vision::opencv::core::Mat) {
    assert!(
        feelforce_vision::opencv::imgcodecs::imwrite(path.to_str().unwrap(), m, &Vector::new())
            .unwrap()
    );
}

fn row_major(iso: &Isometry3<f64>) -> String {
    let m = iso.to_homogeneous();
    let rows: Vec<String> = (0..4)
        .map(|r| {
            format!(
                "[{}]",
                (0..4)
                    .map(|c| format!("{:.12}", m[(r, c)]))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
        .collect();
    format!("[{}]", rows.join(", "))
}

#[test]
fn calibrate_intrinsics_then_extrinsics_writes_the_known_camera_and_refuses_bad_fits() {
    let cam = camera();
    let dir = tempfile::tempdir().unwrap();
    let views = dir.path().join("intrinsics");
    std::fs::create_dir(&views).unwrap();
    let tex = checkerboard(8, 6, 0.03, 40).unwrap();
    for n in 0..10 {
        let rot = UnitQuaternion::from_euler_angles(
            0.45 * ((n % 3) as f64 - 1.0),
            0.4 * ((n % 4) as f64 / 1.5 - 1.0),
            0.05 * n as f64,
        );
        let centre = Vector3::new(
            0.03 * ((n % 5) as f64 - 2.0),
            0.025 * ((n % 3) as f64 - 1.0),
            0.45 + 0.03 * (n % 4) as f64,
        );
        let t = centre - rot * Vector3::new(tex.width_m() / 2.0, tex.height_m() / 2.0, 0.0);
        save(
            &views.join(format!("view_{n:02}.png")),
            &render_plane(
                &cam,
                &tex,
                &Isometry3::from_parts(Translation3::from(t), rot),
                120.0,
            )
            .unwrap(),
        );
    }
    let feelforce = node_bin("feelforce");
    let out_yml = dir.path().join("calibration.yml");
    let run = |extra: &[&str]| {
        Command::new(&feelforce)
            .args([
                "calibrate",
                "intrinsics",
                "--camera",
                "camera_2",
                "--squares",
                "8x6",
                "--square-mm",
                "30",
                "--out",
            ])
            .arg(&out_yml)
            .args(extra)
            .arg(&views)
            .output()
            .unwrap()
    };
    // An impossible threshold: refused, nothing written.
    let out = run(&["--max-rms-px", "0.0001"]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        text(&out).contains("refusing this calibration"),
        "{}",
        text(&out)
    );
    assert!(!out_yml.exists());
    let out = run(&[]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("RMS reprojection error"));
    let cal = Calibration::load(&out_yml).unwrap();
    let got = cal.camera("camera_2").unwrap();
    assert!(
        (got.k[(0, 0)] - 605.0).abs() < 2.5 && (got.k[(1, 2)] - 238.0).abs() < 2.5,
        "{}",
        got.k
    );
    assert!(got.reprojection_error_px.unwrap() < 0.2);

    // Extrinsics: marker 4 on the gripper, eight robot poses, session file with relative paths.
    let ee_from_marker = Isometry3::translation(-0.025, -0.025, 0.07);
    let tex = aruco_marker(4, 0.05, 0.012, 4000.0).unwrap();
    let mut session = format!(
        "marker_id: 4\nmarker_side_m: 0.05\nee_from_marker: {}\nviews:\n",
        row_major(&ee_from_marker)
    );
    for (n, (x, y, z)) in [
        (0.4, -0.1, 0.2),
        (0.55, 0.12, 0.25),
        (0.45, 0.0, 0.35),
        (0.6, -0.15, 0.15),
        (0.35, 0.1, 0.3),
        (0.5, 0.2, 0.12),
    ]
    .into_iter()
    .enumerate()
    {
        let p = Point3::new(x, y, z);
        let to: Vector3<f64> = (p.coords - cam.base_from_camera.translation.vector).normalize();
        let facing =
            base_from_camera_looking_at(Point3::origin(), Point3::from(to), Vector3::z()).rotation;
        let base_from_marker = Isometry3::from_parts(
            Translation3::from(p.coords),
            facing * UnitQuaternion::from_euler_angles(0.1 * n as f64 - 0.2, 0.1, 0.3 * n as f64),
        );
        let base_from_ee = base_from_marker * ee_from_marker.inverse();
        let camera_from_texture = cam.base_from_camera.inverse()
            * base_from_ee
            * ee_from_marker
            * Isometry3::translation(-0.012, -0.012, 0.0);
        let name = format!("pose_{n}.png");
        save(
            &dir.path().join(&name),
            &render_plane(&cam, &tex, &camera_from_texture, 100.0).unwrap(),
        );
        session.push_str(&format!(
            "  - image: {name}\n    base_from_ee: {}\n",
            row_major(&base_from_ee)
        ));
    }
    let session_path = dir.path().join("session.yml");
    std::fs::write(&session_path, session).unwrap();
    let out = Command::new(&feelforce)
        .args([
            "calibrate",
            "extrinsics",
            "--camera",
            "camera_2",
            "--calibration",
        ])
        .arg(&out_yml)
        .arg("--session")
        .arg(&session_path)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let cal = Calibration::load(&out_yml).unwrap();
    let got = cal.camera("camera_2").unwrap();
    let dt =
        (got.base_from_camera.translation.vector - cam.base_from_camera.translation.vector).norm();
    assert!(dt < 0.005, "{dt} m\n{}", text(&out));
    assert!(
        got.base_from_camera
            .rotation
            .angle_to(&cam.base_from_camera.rotation)
            .to_degrees()
            < 0.4
    );

    // Missing camera in the calibration: a clear error naming it.
    let out = Command::new(&feelforce)
        .args([
            "calibrate",
            "extrinsics",
            "--camera",
            "camera_9",
            "--calibration",
        ])
        .arg(&out_yml)
        .arg("--session")
        .arg(&session_path)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(text(&out).contains("camera_9"), "{}", text(&out));
}

#[test]
fn force_calibration_fits_a_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("pairs.csv");
    let mut body = String::from("sensor_norm,newtons\n");
    for i in 0..12 {
        body.push_str(&format!("{},{}\n", i as f64 * 50.0, i as f64 * 0.4 + 0.1));
    }
    std::fs::write(&csv, body).unwrap();
    let out_yml = dir.path().join("force.yml");
    let out = Command::new(node_bin("feelforce"))
        .arg("force-calibration")
        .arg(&csv)
        .arg("--out")
        .arg(&out_yml)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let cal = feelforce_anyskin::calibration::ForceCalibration::load(&out_yml).unwrap();
    assert!((cal.apply(250.0).unwrap() - 2.1).abs() < 1e-9);
    std::fs::write(&csv, "1,2\nthree,4\n").unwrap();
    let out = Command::new(node_bin("feelforce"))
        .arg("force-calibration")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        !out.status.success() && text(&out).contains("pairs.csv:2"),
        "{}",
        text(&out)
    );
}
