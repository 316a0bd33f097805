//! Hand keypoints through a real dataflow: two camera-source nodes play folders of frames made
//! from real hand photos (opencv-doc, see `feelforce_hands::photos`) into ff-keypoint-detector,
//! the recorder writes the keypoints to MCAP; they must be the detector library's own result on
//! the same frames (tracking mode, one state per camera), in the authors' 9-point order. And the
//! node fails before dora starts, naming the fix, when ONNX Runtime or the models are missing.

use std::process::Command;

use feelforce_geometry::retarget::FTF9_FROM_MEDIAPIPE;
use feelforce_hands::photos::{load_photo, moving_sequence, photo_dir};
use feelforce_hands::{DetectorConfig, HandDetector};
use feelforce_schemas::Keypoints2d;
use feelforce_tests::{Flow, decode_all, node_bin, read_recording, text};
use feelforce_vision::opencv::imgcodecs;

const FRAMES: usize = 24;

#[test]
fn detector_node_reports_the_library_result_per_camera() {
    let flow = Flow::new(
        r#"
nodes:
  - id: camera_1
    path: ff-camera-source
    env: { FF_CAMERA_SOURCE: "{dir}/cam_1/", FF_CAMERA_ID: camera_1, FF_CAMERA_PACE: unpaced }
    outputs: [image]
  - id: camera_2
    path: ff-camera-source
    env: { FF_CAMERA_SOURCE: "{dir}/cam_2/", FF_CAMERA_ID: camera_2, FF_CAMERA_PACE: unpaced }
    outputs: [image]
  - id: detector
    path: ff-keypoint-detector
    env: { FF_DETECTOR_POINT_SET: ftf9, FF_DETECTOR_CAMERAS: "camera_1,camera_2", FF_DETECTOR_IMAGE_SIZE: 640x480 }
    inputs:
      camera_1: { source: camera_1/image, queue_size: 1000, queue_policy: backpressure }
      camera_2: { source: camera_2/image, queue_size: 1000, queue_policy: backpressure }
    outputs: [keypoints]
  - id: recorder
    path: ff-recorder
    env: { FF_RECORDER_PATH: "{dir}/out.mcap" }
    inputs:
      keypoints: { source: detector/keypoints, queue_size: 1000, queue_policy: backpressure }
"#,
    );
    let photos = photo_dir().expect("photos");
    let mut videos = Vec::new();
    for (cam, photo) in [
        ("cam_1", "Back_Projection_Theory2.jpg"),
        ("cam_2", "handDst.jpg"),
    ] {
        let dir = flow.path(cam);
        std::fs::create_dir_all(&dir).unwrap();
        let frames = moving_sequence(&load_photo(&photos, photo).unwrap(), FRAMES).unwrap();
        for (i, f) in frames.iter().enumerate() {
            assert!(imgcodecs::imwrite_def(dir.join(format!("{i:03}.png")), f).unwrap());
        }
        videos.push(frames);
    }
    let out = flow.run(120);
    assert!(out.status.success(), "{}", text(&out));
    let (rec, problems) = read_recording(&flow.path("out.mcap"));
    assert!(problems.is_empty(), "{problems:?}");
    let kps: Vec<Keypoints2d> = decode_all(&rec["keypoints"]);
    assert_eq!(kps.len(), 2 * FRAMES, "one keypoint message per image");

    for (c, camera) in ["camera_1", "camera_2"].iter().enumerate() {
        let mine: Vec<&Keypoints2d> = kps
            .iter()
            .filter(|k| k.header.frame_id == *camera)
            .collect();
        assert_eq!(mine.len(), FRAMES, "{camera}");
        let mut det = HandDetector::from_env(DetectorConfig::default()).unwrap();
        for (i, (k, frame)) in mine.iter().zip(&videos[c]).enumerate() {
            assert_eq!(k.header.seq, Some(i as i64), "{camera}: frames in order");
            assert_eq!(
                (k.point_set.as_str(), k.width, k.height),
                ("ftf9", 640, 480)
            );
            let hand = det
                .detect(frame)
                .unwrap()
                .unwrap_or_else(|| panic!("{camera} frame {i}: no hand"));
            assert_eq!(k.points.len(), 9);
            for (p, &m) in k.points.iter().zip(&FTF9_FROM_MEDIAPIPE) {
                assert!(p.visible && !p.interpolated && p.confidence > 0.5);
                let want = hand.landmarks_px[m];
                assert!(
                    (p.u_px - want[0] as f64).abs() < 1e-3
                        && (p.v_px - want[1] as f64).abs() < 1e-3,
                    "{camera} frame {i} landmark {m}: node ({}, {}) vs library {want:?}",
                    p.u_px,
                    p.v_px
                );
            }
        }
    }
}

fn run_node(envs: &[(&str, &str)]) -> std::process::Output {
    let mut cmd = Command::new(node_bin("ff-keypoint-detector"));
    for (k, v) in envs {
        cmd.env(k, v);
    }
    cmd.output().expect("run ff-keypoint-detector")
}

#[test]
fn node_names_a_missing_runtime_or_model_before_starting() {
    let out = run_node(&[("ORT_DYLIB_PATH", "/nonexistent/libonnxruntime.so")]);
    let t = text(&out);
    assert!(!out.status.success());
    assert!(
        t.contains("ONNX Runtime library not found at /nonexistent/libonnxruntime.so")
            && t.contains("scripts/setup.sh"),
        "{t}"
    );

    let out = run_node(&[("FF_HAND_MODELS", "/nonexistent/models")]);
    let t = text(&out);
    assert!(!out.status.success());
    assert!(
        t.contains("/nonexistent/models/palm_detection_full.onnx not found")
            && t.contains("scripts/setup.sh"),
        "{t}"
    );

    let out = run_node(&[("FF_DETECTOR_POINT_SET", "hands42")]);
    let t = text(&out);
    assert!(
        !out.status.success() && t.contains("FF_DETECTOR_POINT_SET \"hands42\""),
        "{t}"
    );

    let out = run_node(&[("FF_DETECTOR_IMAGE_SIZE", "640by480")]);
    assert!(text(&out).contains("write WIDTHxHEIGHT"), "{}", text(&out));
}
