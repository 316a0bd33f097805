//! ff-dataset-writer in a dataflow: a replayed demonstration (robot states at 30 Hz, object
//! points, fingertip force, a camera) becomes a LeRobot v3 dataset whose numbers are the known
//! trajectory subsampled by 3 and whose camera is an H.264 video with one frame per row,
//! checked with feelforce-lerobot's reader and with an independent pyarrow + PyAV reader
//! (scripts/check_lerobot.py: every frame decodes, its time matches the row's timestamp). A
//! camera whose frames change size mid-demo is an error naming the camera and both sizes.

use feelforce_lerobot::Dataset;
use feelforce_mcap::{LogWriter, WriteOptions};
use feelforce_schemas::{
    ArrowMessage, ForceSample, ForceUnit, Header, Image, ImageEncoding, Point3dObs, Points3d,
    RobotState,
};
use feelforce_tests::{Flow, text};
use nalgebra::{Isometry3, Point3};

fn pose(i: usize) -> Isometry3<f64> {
    Isometry3::translation(
        0.3 + 0.004 * i as f64,
        -0.1 + 0.002 * i as f64,
        0.4 - 0.003 * i as f64,
    )
}

/// A 64x48 camera frame (a gradient that moves with `i`); `wide` makes it 80x48.
fn frame(i: usize, stamp: i64, wide: bool) -> Image {
    let (w, h) = (if wide { 80 } else { 64 }, 48);
    let data = (0..w * h * 3)
        .map(|k| ((k / 3 % w) * 3 + i * 5) as u8)
        .collect();
    Image {
        header: Header::new(stamp, "camera_1"),
        encoding: ImageEncoding::Bgr8,
        width: w as u32,
        height: h as u32,
        data,
    }
}

const FLOW: &str = r#"
nodes:
  - id: replay
    path: ff-replay
    env: { FF_REPLAY_PATH: "{dir}/demo.mcap", FF_REPLAY_SPEED: "0" }
    outputs: [state, object_points, force, camera_1]
  - id: writer
    path: ff-dataset-writer
    env: { FF_WRITER_OUT: "{dir}/dataset", FF_WRITER_TASK: "pick up the bread" }
    inputs:
      state: { source: replay/state, queue_size: 1000, queue_policy: backpressure }
      object_points: { source: replay/object_points, queue_size: 1000, queue_policy: backpressure }
      force: { source: replay/force, queue_size: 1000, queue_policy: backpressure }
      camera_1: { source: replay/camera_1, queue_size: 64, queue_policy: backpressure }
"#;

/// The demo: 60 frames at 30 Hz; frame `wide_at` of the camera (if any) is wider.
fn write_demo(flow: &Flow, wide_at: Option<usize>) {
    let frames = 60;
    let mut w = LogWriter::create(flow.path("demo.mcap"), WriteOptions::default()).expect("mcap");
    for i in 0..frames {
        let stamp = 1_000_000_000 + i as i64 * 33_333_333;
        let p = pose(i);
        let t = p.translation.vector;
        let s = RobotState {
            header: Header::new(stamp, "base").with_seq(i as i64),
            base_from_ee: p,
            gripper_closed: i >= 40,
            gripper_width_m: if i >= 40 { 0.03 } else { 0.08 },
            force: 0.0,
            force_unit: ForceUnit::RawNorm,
            keypoints: vec![Point3::from(t), Point3::new(t.x, t.y + 0.04, t.z)],
        };
        let (a, m) = s.to_arrow().expect("arrow");
        w.write("state", &a, &m, stamp as u64, stamp as u64)
            .expect("write");
        let o = Points3d {
            header: Header::new(stamp + 3_000_000, "base"),
            point_set: "scene".into(),
            points: vec![Point3dObs {
                position_m: Point3::new(0.55, 0.02, 0.06),
                valid: true,
                reprojection_error_px: Some(0.3),
            }],
        };
        let (a, m) = o.to_arrow().expect("arrow");
        w.write("object_points", &a, &m, stamp as u64, stamp as u64)
            .expect("write");
        let f = ForceSample {
            header: Header::new(stamp + 1_000_000, "glove"),
            force: if i >= 40 { 2.0 * (i - 40) as f64 } else { 0.0 },
            unit: ForceUnit::RawNorm,
        };
        let (a, m) = f.to_arrow().expect("arrow");
        w.write("force", &a, &m, stamp as u64, stamp as u64)
            .expect("write");
        let (a, m) = frame(i, stamp + 2_000_000, wide_at == Some(i))
            .to_arrow()
            .expect("arrow");
        w.write("camera_1", &a, &m, stamp as u64, stamp as u64)
            .expect("write");
    }
    w.finish().expect("finish");
}

#[test]
fn a_replayed_demo_becomes_a_dataset_with_the_known_numbers() {
    let flow = Flow::new(FLOW);
    write_demo(&flow, None);

    let out = flow.run(60);
    assert!(out.status.success(), "{}", text(&out));
    let ds = Dataset::open(&flow.path("dataset")).expect("dataset");
    let ee = ds.column("observation.ee_pose").expect("ee_pose");
    assert_eq!(ee.len(), 20 * 7, "60 frames at 30 Hz subsampled by 3");
    for k in 0..20 {
        let t = pose(3 * k).translation.vector;
        for a in 0..3 {
            assert!(
                (ee[7 * k + a] - t[a]).abs() < 1e-6,
                "frame {k} axis {a}: {} vs {}",
                ee[7 * k + a],
                t[a]
            );
        }
    }
    let force = ds.column("observation.force").expect("force");
    assert_eq!(
        force[15],
        2.0 * 5.0,
        "frame 45: the fingertip force stream, not the state's"
    );
    let grip = ds.column("observation.gripper").expect("gripper");
    assert_eq!(
        grip.iter().filter(|g| **g > 0.0).count(),
        6,
        "closed from frame 40: kept 42, 45, .., 57"
    );

    // observation.state: the 2 robot points, gripper, width, force; action: the next row's
    let state = ds.column("observation.state").expect("state");
    let action = ds.column("action").expect("action");
    assert_eq!(state.len(), 20 * 9);
    assert_eq!(
        &action[..19 * 9],
        &state[9..],
        "action = the next frame's state"
    );
    assert_eq!(&action[19 * 9..], &state[19 * 9..], "the last frame holds");
    assert_eq!(state[15 * 9 + 8], 10.0, "frame 45's force");
    // the camera: one frame per row, in order
    assert_eq!(ds.video_keys(), ["observation.images.camera_1"]);
    let (video, from) = ds
        .episode_video(0, "observation.images.camera_1")
        .expect("video");
    assert_eq!(from, 0);
    assert_eq!(
        feelforce_lerobot::video::count_frames(&video).expect("decodes"),
        20
    );
    let mut r = feelforce_lerobot::video::FrameReader::open(&video, 0).expect("video");
    for k in 0..20 {
        let (w, h, bgr) = r.next_bgr().expect("frame");
        assert_eq!((w, h), (64, 48));
        // the gradient's blue at x is 3 x + 5 i (mod 256) for source frame i = 3 k: the mean
        // over x = 0..8 of the middle row is 10.5 + 15 k (H.264 keeps it within a few levels)
        let row = 24 * 64 * 3;
        let mean = (0..8).map(|x| bgr[row + 3 * x] as f64).sum::<f64>() / 8.0;
        let want = 10.5 + 15.0 * k as f64;
        if want < 240.0 {
            assert!(
                (mean - want).abs() <= 6.0,
                "video frame {k}: blue {mean}, source frame {} has {want}",
                3 * k
            );
        }
    }
    assert!(flow.path("dataset/README.md").exists(), "the dataset card");

    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("root")
        .to_owned();
    let py = std::process::Command::new(root.join(".venv/bin/python"))
        .arg(root.join("scripts/check_lerobot.py"))
        .arg(flow.path("dataset"))
        .output()
        .expect("python: run scripts/setup.sh for the venv");
    assert!(py.status.success(), "{}", text(&py));
    let summary = String::from_utf8_lossy(&py.stdout);
    assert!(
        summary.contains("\"frames\": 20")
            && summary.contains("pick up the bread")
            && summary.contains("\"video_frames\": {\"observation.images.camera_1\": 20}"),
        "{summary}"
    );
}

#[test]
fn a_camera_that_changes_size_is_an_error_naming_it() {
    let flow = Flow::new(FLOW);
    write_demo(&flow, Some(30));
    let out = flow.run(60);
    let t = text(&out);
    assert!(!out.status.success(), "{t}");
    assert!(
        t.contains("camera observation.images.camera_1 frame 10 is 80x48, the dataset's observation.images.camera_1 is 64x48"),
        "{t}"
    );
    assert!(!flow.path("dataset").exists(), "no dataset: {t}");
}
