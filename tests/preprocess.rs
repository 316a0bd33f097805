//! `feelforce preprocess` end to end: two recorded demos (real hand photos from opencv-doc seen
//! by a calibrated stereo pair, force), the shipped dataflows/preprocess.yml run per demo (hand
//! detection, gap filling, triangulation, retargeting, scene point tracking), two at once, merged
//! into one LeRobot v3 dataset that both readers accept; a second run skips finished demos.
//!
//! Geometry: camera_2 sits 3 cm to the right of camera_1 with the same orientation, and sees
//! camera_1's image shifted 50 px to the left, i.e. a flat scene at depth f * B / d = 600 * 0.03
//! / 50 = 0.36 m; the base frame is camera_1's, so triangulated scene points must lie at z = 0.36.

use std::path::Path;
use std::process::Command;

use feelforce_geometry::{Calibration, PinholeCamera};
use feelforce_hands::photos::{load_photo, moving_sequence, photo_dir};
use feelforce_lerobot::Dataset;
use feelforce_mcap::{LogWriter, WriteOptions};
use feelforce_scene::{AnnotatedPoint, Annotation, CameraAnnotation};
use feelforce_schemas::{ArrowMessage, ForceSample, ForceUnit, Header};
use feelforce_tests::{node_bin, text};
use feelforce_vision::convert::image_from_mat;
use feelforce_vision::opencv::core::{BORDER_REFLECT, Mat, Point2f, Scalar, Size, Vector};
use feelforce_vision::opencv::{imgcodecs, imgproc};
use nalgebra::{Isometry3, Matrix3};

const FRAMES: usize = 36;
const SHIFT_PX: f64 = 50.0;
const DEPTH_M: f64 = 600.0 * 0.03 / SHIFT_PX;

fn shifted(img: &Mat) -> Mat {
    let m = Mat::from_slice_2d(&[[1.0f64, 0.0, -SHIFT_PX], [0.0, 1.0, 0.0]]).unwrap();
    let mut out = Mat::default();
    imgproc::warp_affine(
        img,
        &mut out,
        &m,
        Size::new(640, 480),
        imgproc::INTER_LINEAR,
        BORDER_REFLECT,
        Scalar::all(0.0),
    )
    .unwrap();
    out
}

fn calibration() -> Calibration {
    let k = Matrix3::new(600.0, 0.0, 319.5, 0.0, 600.0, 239.5, 0.0, 0.0, 1.0);
    let cams = [
        ("camera_1", Isometry3::identity()),
        ("camera_2", Isometry3::translation(0.03, 0.0, 0.0)),
    ];
    Calibration {
        frame_id: "base".into(),
        cameras: cams
            .iter()
            .map(|(id, pose)| {
                (
                    id.to_string(),
                    PinholeCamera::new(*id, 640, 480, k, &[], *pose).unwrap(),
                )
            })
            .collect(),
    }
}

fn write_demo(path: &Path, frames: &[Mat]) {
    let mut w = LogWriter::create(path, WriteOptions::default()).unwrap();
    for (i, f) in frames.iter().enumerate() {
        let stamp = 1_000_000_000 + i as i64 * 33_333_333;
        for (cam, img) in [("camera_1", f.clone()), ("camera_2", shifted(f))] {
            let msg =
                image_from_mat(&img, Header::new(stamp, cam).with_seq(i as i64), false).unwrap();
            let (a, m) = msg.to_arrow().unwrap();
            w.write(cam, &a, &m, stamp as u64, stamp as u64).unwrap();
        }
        let force = ForceSample {
            header: Header::new(stamp + 1_000_000, "glove"),
            force: if i > FRAMES / 2 { 3.0 } else { 0.0 },
            unit: ForceUnit::RawNorm,
        };
        let (a, m) = force.to_arrow().unwrap();
        w.write("force", &a, &m, stamp as u64, stamp as u64)
            .unwrap();
    }
    w.finish().unwrap();
}

/// Scene points on strong corners of the first frame (camera_2: the same points 50 px left).
fn write_annotation(dir: &Path, first: &Mat) {
    let mut grey = Mat::default();
    imgproc::cvt_color_def(first, &mut grey, imgproc::COLOR_BGR2GRAY).unwrap();
    let mut corners = Vector::<Point2f>::new();
    imgproc::good_features_to_track_def(&grey, &mut corners, 40, 0.05, 40.0).unwrap();
    let picked: Vec<Point2f> = corners
        .iter()
        .filter(|p| p.x > 120.0 && p.x < 600.0 && p.y > 40.0 && p.y < 440.0)
        .take(3)
        .collect();
    assert_eq!(picked.len(), 3, "corners in the first frame");
    let mut ann = Annotation {
        version: 1,
        source: Some("demo_a.mcap".into()),
        frame_index: 0,
        cameras: Default::default(),
    };
    for (cam, img, dx) in [
        ("camera_1", first.clone(), 0.0),
        ("camera_2", shifted(first), SHIFT_PX),
    ] {
        let file = format!("scene.{cam}.png");
        assert!(imgcodecs::imwrite_def(dir.join(&file), &img).unwrap());
        ann.cameras.insert(
            cam.to_string(),
            CameraAnnotation {
                width: 640,
                height: 480,
                image: Some(file),
                stamp_ns: Some(1_000_000_000),
                points: picked
                    .iter()
                    .enumerate()
                    .map(|(k, p)| AnnotatedPoint {
                        name: format!("corner_{k}"),
                        u_px: p.x as f64 - dx,
                        v_px: p.y as f64,
                        confidence: None,
                        needs_review: false,
                    })
                    .collect(),
            },
        );
    }
    ann.save(&dir.join("scene.yml")).unwrap();
}

fn preprocess(dir: &Path, out: &str) -> std::process::Output {
    Command::new(node_bin("feelforce"))
        .arg("preprocess")
        .arg(dir.join("demo_a.mcap"))
        .arg(dir.join("demo_b.mcap"))
        .arg("--calibration")
        .arg(dir.join("calibration.yml"))
        .arg("--annotation")
        .arg(dir.join("scene.yml"))
        .arg("--out")
        .arg(dir.join(out))
        .arg("--work")
        .arg(dir.join("work"))
        .args(["--jobs", "2", "--task", "wave at the camera"])
        .output()
        .expect("feelforce")
}

#[test]
fn demos_become_one_dataset_and_finished_demos_are_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let photo = load_photo(&photo_dir().unwrap(), "Back_Projection_Theory2.jpg").unwrap();
    let motion = moving_sequence(&photo, FRAMES).unwrap();
    write_demo(&dir.path().join("demo_a.mcap"), &motion);
    // the second demo starts where the scene has moved a little (the tracker must propagate)
    write_demo(&dir.path().join("demo_b.mcap"), &motion[4..]);
    std::fs::write(dir.path().join("calibration.yml"), calibration().to_yaml()).unwrap();
    write_annotation(dir.path(), &motion[0]);

    let out = preprocess(dir.path(), "dataset");
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(
        t.contains("[1/2]") && t.contains("[2/2]") && t.contains("2 episodes"),
        "{t}"
    );

    let ds = Dataset::open(&dir.path().join("dataset")).unwrap();
    assert_eq!(ds.episodes.len(), 2);
    for e in 0..2 {
        let len = ds.episodes[e].length as usize;
        // 36 (32) frames, every 3rd kept
        assert!((10..=12).contains(&len), "episode {e}: {len} frames");
        assert_eq!(ds.episodes[e].tasks, vec!["wave at the camera".to_string()]);
        let obj = ds.episode_column(e, "observation.object_points").unwrap();
        assert_eq!(obj.len(), len * 9, "3 scene points x 3");
        for p in obj.chunks(3) {
            assert!(
                (p[2] - DEPTH_M).abs() < 0.02,
                "episode {e}: scene point {p:?} should lie at z = {DEPTH_M} m"
            );
        }
        let robot = ds.episode_column(e, "observation.robot_points").unwrap();
        assert!(robot.iter().all(|v| v.is_finite()) && robot.len() == len * 27);
        let force = ds.episode_column(e, "observation.force").unwrap();
        assert!(force.iter().any(|&f| f > 2.0) && force.contains(&0.0));
    }

    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_owned();
    let py = Command::new(root.join(".venv/bin/python"))
        .arg(root.join("scripts/check_lerobot.py"))
        .arg(dir.path().join("dataset"))
        .output()
        .unwrap();
    assert!(py.status.success(), "{}", text(&py));

    // the same demos again: both were finished, nothing runs
    let again = preprocess(dir.path(), "dataset_again");
    let t = text(&again);
    assert!(again.status.success(), "{t}");
    assert_eq!(t.matches("skipped").count(), 2, "{t}");
    let ds2 = Dataset::open(&dir.path().join("dataset_again")).unwrap();
    assert_eq!(ds2.info.total_frames, ds.info.total_frames);

    // a damaged recording fails with its log named; the finished one is kept
    std::fs::write(dir.path().join("demo_b.mcap"), b"not an mcap file").unwrap();
    std::fs::remove_file(dir.path().join("work/demo_b/done")).unwrap();
    let bad = preprocess(dir.path(), "dataset_bad");
    let t = text(&bad);
    assert_eq!(bad.status.code(), Some(1), "{t}");
    assert!(
        t.contains("FAILED") && t.contains("dora.log") && t.contains("skipped"),
        "{t}"
    );
    assert!(!dir.path().join("dataset_bad/meta/info.json").exists());
}
