//! Whole dataflows run with `dora run` from YAML files, asserting on what they write.

use std::time::{Duration, Instant};

use feelforce_mcap::{LogReader, ReadItem, WriteOptions};
use feelforce_synth::DemoSpec;
use feelforce_tests::{Flow, metadata_records, read_recording, seqs, text};

const REPLAY_TO_RECORDER: &str = r#"
nodes:
  - id: replay
    path: ff-replay
    env:
      FF_REPLAY_PATH: "{dir}/input.mcap"
      FF_REPLAY_SPEED: "0"
    outputs: [camera_1, camera_2, glove, force]
  - id: recorder
    path: ff-recorder
    env:
      FF_RECORDER_PATH: "{dir}/output.mcap"
    inputs:
      camera_1: { source: replay/camera_1, queue_size: 64, queue_policy: backpressure }
      camera_2: { source: replay/camera_2, queue_size: 64, queue_policy: backpressure }
      glove: { source: replay/glove, queue_size: 1000, queue_policy: backpressure }
      force: { source: replay/force, queue_size: 1000, queue_policy: backpressure }
"#;

fn small_demo() -> DemoSpec {
    DemoSpec {
        seconds: 2.0,
        ..Default::default()
    }
}

/// The recorded file holds exactly the replayed messages: count, order per channel, payload and
/// metadata bytes (each message is a self-contained Arrow IPC stream, so equal bytes mean equal
/// payload, type and metadata).
#[test]
fn replay_into_recorder_reproduces_every_message_exactly() {
    let flow = Flow::new(REPLAY_TO_RECORDER);
    let n = feelforce_synth::write_demo(
        &flow.path("input.mcap"),
        &small_demo(),
        WriteOptions::default(),
    )
    .unwrap();
    let out = flow.run(120);
    assert!(out.status.success(), "{}", text(&out));

    let (input, p_in) = read_recording(&flow.path("input.mcap"));
    let (output, p_out) = read_recording(&flow.path("output.mcap"));
    assert!(p_in.is_empty() && p_out.is_empty(), "{p_in:?} {p_out:?}");
    // (the recorder also writes each message's Foxglove view on `foxglove/...` channels)
    assert_eq!(
        input.keys().collect::<Vec<_>>(),
        output
            .keys()
            .filter(|k| !k.starts_with("foxglove/"))
            .collect::<Vec<_>>()
    );
    let mut total = 0;
    for (topic, msgs) in &input {
        let got = &output[topic];
        assert_eq!(got.len(), msgs.len(), "message count of {topic}");
        for (i, (a, b)) in msgs.iter().zip(got).enumerate() {
            assert!(a.data == b.data, "{topic} message {i} differs");
            assert_eq!(a.channel.schema_name, b.channel.schema_name);
        }
        total += msgs.len() as u64;
    }
    assert_eq!(total, n);
    let counters = &metadata_records(&flow.path("output.mcap"))["feelforce.recorder"];
    assert_eq!(counters["camera_1.received"], "60");
    assert_eq!(counters["glove.missing"], "0");
    assert_eq!(counters["glove.dropped"], "0");
}

/// 640x480x3 frames at 30 fps for 10 s plus a 200 Hz force stream: nothing is lost.
#[test]
fn recorder_keeps_every_frame_of_a_30fps_stream_and_a_200hz_stream() {
    let flow = Flow::new(
        r#"
nodes:
  - id: camera
    path: ff-synthetic-source
    env: { FF_SYNTH_KIND: image, FF_SYNTH_HZ: "30", FF_SYNTH_COUNT: "300", FF_SYNTH_FRAME_ID: camera_1 }
    outputs: [out]
  - id: glove
    path: ff-synthetic-source
    env: { FF_SYNTH_KIND: force, FF_SYNTH_HZ: "200", FF_SYNTH_COUNT: "2000", FF_SYNTH_FRAME_ID: glove }
    outputs: [out]
  - id: recorder
    path: ff-recorder
    env: { FF_RECORDER_PATH: "{dir}/out.mcap" }
    inputs:
      camera_1: { source: camera/out, queue_size: 64, queue_policy: backpressure }
      force: { source: glove/out, queue_size: 1000, queue_policy: backpressure }
"#,
    );
    let out = flow.run(120);
    assert!(out.status.success(), "{}", text(&out));
    let (rec, problems) = read_recording(&flow.path("out.mcap"));
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(seqs(&rec["camera_1"]), (0..300).collect::<Vec<_>>());
    assert_eq!(seqs(&rec["force"]), (0..2000).collect::<Vec<_>>());
    let first = &rec["camera_1"][0];
    assert!(first.data.len() > 640 * 480 * 3);
    let counters = &metadata_records(&flow.path("out.mcap"))["feelforce.recorder"];
    assert_eq!(counters["camera_1.missing"], "0");
    assert_eq!(counters["force.missing"], "0");
}

/// A recorder killed with SIGKILL leaves a file whose flushed chunks read back: a gap-free prefix
/// of the stream.
#[test]
fn a_recorder_killed_with_sigkill_leaves_a_readable_file() {
    let flow = Flow::new(
        r#"
nodes:
  - id: glove
    path: ff-synthetic-source
    env: { FF_SYNTH_KIND: force, FF_SYNTH_HZ: "200", FF_SYNTH_FRAME_ID: glove }
    outputs: [out]
  - id: recorder
    path: ff-recorder
    args: --path {dir}/killed.mcap --flush-ms 100
    inputs:
      force: { source: glove/out, queue_size: 1000, queue_policy: backpressure }
"#,
    );
    let mut child = feelforce_tests::dora()
        .arg("run")
        .arg(&flow.yaml)
        .arg("--stop-after")
        .arg("60s")
        .current_dir(flow.dir.path())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("dora on PATH");
    let file = flow.path("killed.mcap");
    let deadline = Instant::now() + Duration::from_secs(30);
    while std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0) < 4096 {
        assert!(Instant::now() < deadline, "recorder wrote nothing in 30 s");
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_millis(700));
    let pattern = format!("{}", file.display());
    let killed = std::process::Command::new("pkill")
        .args(["-KILL", "-f", &pattern])
        .status()
        .unwrap();
    assert!(killed.success(), "found no recorder process to kill");
    std::thread::sleep(Duration::from_millis(300));
    let _ = child.kill();
    let _ = child.wait();

    let (rec, problems) = read_recording(&file);
    let got = seqs(&rec["force"]);
    assert!(got.len() >= 50, "only {} messages survived", got.len());
    assert_eq!(
        got,
        (0..got.len() as i64).collect::<Vec<_>>(),
        "gap-free prefix"
    );
    assert!(
        problems.iter().all(|p| p.what.contains("without a footer")
            || p.what.contains("truncated")
            || p.what.contains("cut short")),
        "{problems:?}"
    );
    // The mcap crate's own streaming reader agrees on the complete chunks.
    let bytes = std::fs::read(&file).unwrap();
    let official = mcap::MessageStream::new(&bytes)
        .unwrap()
        .take_while(Result::is_ok)
        .count();
    assert!(
        official >= got.len(),
        "mcap reader read {official}, we read {}",
        got.len()
    );
}

/// A truncated recording replays everything readable, and the replay names the offset.
#[test]
fn a_truncated_recording_replays_what_is_readable_and_reports_the_offset() {
    let flow = Flow::new(REPLAY_TO_RECORDER);
    let input = flow.path("input.mcap");
    feelforce_synth::write_demo(
        &input,
        &small_demo(),
        WriteOptions {
            chunk_bytes: 1 << 20,
            ..Default::default()
        },
    )
    .unwrap();
    let bytes = std::fs::read(&input).unwrap();
    std::fs::write(&input, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let readable: usize = LogReader::new(&std::fs::read(&input).unwrap())
        .unwrap()
        .filter(|i| matches!(i, ReadItem::Message(_)))
        .count();
    assert!(readable > 100);

    let out = flow.run(120);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("at byte offset"), "{}", text(&out));
    let (output, _) = read_recording(&flow.path("output.mcap"));
    let arrow: usize = output
        .iter()
        .filter(|(k, _)| !k.starts_with("foxglove/"))
        .map(|(_, v)| v.len())
        .sum();
    assert_eq!(arrow, readable);
}

/// A file that is not MCAP at all fails the replay node with a message naming the file.
#[test]
fn a_garbage_recording_fails_with_a_clear_error() {
    let flow = Flow::new(REPLAY_TO_RECORDER);
    std::fs::write(flow.path("input.mcap"), b"this is not a recording").unwrap();
    let out = flow.run(60);
    assert!(!out.status.success());
    let t = text(&out);
    assert!(t.contains("input.mcap") && t.contains("MCAP magic"), "{t}");
}

/// The reference Python MCAP reader and pyarrow (no feelforce code) read a recorded file and
/// decode every feelforce message, with its metadata.
#[test]
fn python_mcap_and_pyarrow_read_a_recording() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf();
    let python = root.join(".venv/bin/python");
    assert!(
        python.is_file(),
        "{} missing: run scripts/setup.sh",
        python.display()
    );
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("demo.mcap");
    let spec = DemoSpec {
        seconds: 1.0,
        ..Default::default()
    };
    let n = feelforce_synth::write_demo(&file, &spec, WriteOptions::default()).unwrap();
    let out = std::process::Command::new(python)
        .arg(root.join("scripts/check_mcap.py"))
        .arg(&file)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let topic = |t: &str| {
        lines
            .iter()
            .find(|l| l["topic"] == t)
            .unwrap_or_else(|| panic!("{t} missing: {lines:?}"))
    };
    assert_eq!(topic("camera_1")["count"], 30);
    assert_eq!(topic("camera_1")["rows"], 30 * 640 * 480 * 3);
    assert_eq!(topic("camera_1")["arrow_type"], "uint8");
    assert_eq!(topic("glove")["rows"], 100 * 5);
    assert!(
        topic("force")["meta_keys"]
            .as_array()
            .unwrap()
            .iter()
            .any(|k| k == "stamp_ns")
    );
    let summary = lines.last().unwrap();
    assert_eq!(summary["summary"], true);
    assert_eq!(summary["message_count"], n);
}

mod geometry_pipeline {
    use super::*;
    use feelforce_geometry::Calibration;
    use feelforce_mcap::LogWriter;
    use feelforce_schemas::{
        ArrowMessage, ForceSample, ForceUnit, Header, Keypoint2d, Keypoints2d, RobotState,
    };
    use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

    /// The two-camera example rig (also used by the triangulator's unit tests).
    const CAL: &str = include_str!("../examples/calibration/two_cameras.yml");

    /// A 21-point hand at `pose`, index and thumb tips `gap` apart.
    fn hand(pose: &Isometry3<f64>, gap: f64) -> Vec<Point3<f64>> {
        let mut pts: Vec<Point3<f64>> = (0..21)
            .map(|i| {
                let i = i as f64;
                Point3::new(0.008 * i, 0.02 * (i * 0.7).sin(), 0.01 * (i * 0.3).cos())
            })
            .collect();
        pts[4] = pts[8] + Vector3::new(0.0, gap, 0.0);
        pts.iter().map(|p| pose * p).collect()
    }

    fn pose_at(i: usize) -> Isometry3<f64> {
        let s = i as f64 / 30.0;
        Isometry3::from_parts(
            Translation3::new(0.4 + 0.1 * s, -0.05 + 0.05 * s, 0.15),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 0.6 * s)),
        )
    }

    /// replay (2D hand keypoints of two cameras + force) -> triangulator -> retargeter -> recorder:
    /// the recorded robot states match the poses the synthetic hand made.
    #[test]
    fn recorded_hand_keypoints_become_robot_states_through_the_geometry_operators() {
        let flow = Flow::new(
            r#"
nodes:
  - id: replay
    path: ff-replay
    env: { FF_REPLAY_PATH: "{dir}/hand.mcap", FF_REPLAY_SPEED: "0" }
    outputs: [camera_1, camera_2, force]
  - id: triangulator
    path: ff-triangulator
    env: { FF_TRIANGULATOR_CALIBRATION: "{dir}/calibration.yml" }
    inputs:
      camera_1: { source: replay/camera_1, queue_size: 1000, queue_policy: backpressure }
      camera_2: { source: replay/camera_2, queue_size: 1000, queue_policy: backpressure }
    outputs: [points]
  - id: retargeter
    path: ff-retargeter
    inputs:
      hand: { source: triangulator/points, queue_size: 1000, queue_policy: backpressure }
      force: { source: replay/force, queue_size: 1000, queue_policy: backpressure }
    outputs: [state]
  - id: recorder
    path: ff-recorder
    env: { FF_RECORDER_PATH: "{dir}/out.mcap" }
    inputs:
      state: { source: retargeter/state, queue_size: 1000, queue_policy: backpressure }
      points: { source: triangulator/points, queue_size: 1000, queue_policy: backpressure }
"#,
        );
        std::fs::write(flow.path("calibration.yml"), CAL).unwrap();
        let cal = Calibration::from_yaml(CAL, "test").unwrap();
        let frames = 30;
        let mut w = LogWriter::create(flow.path("hand.mcap"), WriteOptions::default()).unwrap();
        for i in 0..frames {
            let stamp = 1_000_000_000 + i as i64 * 33_333_333;
            let gap = if i < 15 { 0.10 } else { 0.04 };
            let pts = hand(&pose_at(i), gap);
            for (cam_id, skew) in [("camera_1", 0), ("camera_2", 2_000_000)] {
                let cam = cal.camera(cam_id).unwrap();
                let kp = Keypoints2d {
                    header: Header::new(stamp + skew, cam_id).with_seq(i as i64),
                    point_set: "mediapipe21".into(),
                    width: 640,
                    height: 480,
                    points: pts
                        .iter()
                        .map(|p| {
                            let px = cam.project(p).unwrap();
                            Keypoint2d {
                                u_px: px.x,
                                v_px: px.y,
                                confidence: 0.95,
                                visible: true,
                                interpolated: false,
                            }
                        })
                        .collect(),
                };
                let (a, m) = kp.to_arrow().unwrap();
                w.write(cam_id, &a, &m, stamp as u64, stamp as u64).unwrap();
            }
            for k in 0..3 {
                let t = stamp + k * 11_111_111;
                let f = ForceSample {
                    header: Header::new(t, "glove"),
                    force: 10.0 * i as f64,
                    unit: ForceUnit::RawNorm,
                };
                let (a, m) = f.to_arrow().unwrap();
                w.write("force", &a, &m, t as u64, t as u64).unwrap();
            }
        }
        w.finish().unwrap();

        let out = flow.run(120);
        assert!(out.status.success(), "{}", text(&out));
        let (rec, problems) = read_recording(&flow.path("out.mcap"));
        assert!(problems.is_empty(), "{problems:?}");
        assert_eq!(rec["points"].len(), frames);
        let states: Vec<RobotState> = rec["state"]
            .iter()
            .map(|m| {
                let (a, meta) = feelforce_mcap::codec::decode("state", &m.data).unwrap();
                RobotState::from_arrow(a.as_ref(), &meta).unwrap()
            })
            .collect();
        // Every frame but possibly the last (its force may end first) becomes a state.
        assert!(states.len() >= frames - 1, "{} states", states.len());
        let r0 = UnitQuaternion::from_scaled_axis(Vector3::new(std::f64::consts::PI, 0.0, 0.0));
        for s in &states {
            let i = ((s.header.stamp_ns - 1_000_000_000) as f64 / 33_333_333.0).round() as usize;
            let delta = pose_at(i).rotation * pose_at(0).rotation.inverse();
            // Exact while the hand is rigid; once the thumb closes (frame 15 on) the hand points
            // are no longer a rigid copy of frame 0 and Kabsch absorbs a little of that motion.
            let tol = if i < 15 { 1e-6 } else { 0.1 };
            let err = s.base_from_ee.rotation.angle_to(&(delta * r0));
            assert!(err < tol, "frame {i} orientation error {err}");
            assert_eq!(s.gripper_closed, i >= 15, "frame {i} gripper");
            let pts = hand(&pose_at(i), if i < 15 { 0.10 } else { 0.04 });
            let mid = nalgebra::center(&pts[8], &pts[4]);
            let expected = mid + s.base_from_ee.rotation * Vector3::new(0.0, 0.0, -0.127);
            assert!(
                (s.base_from_ee.translation.vector - expected.coords).norm() < 1e-6,
                "frame {i} position"
            );
            // The mean of the samples since the previous frame: two of frame i-1 (10 (i-1)) and
            // one of frame i (10 i).
            let expected = if i == 0 {
                0.0
            } else {
                (20.0 * (i - 1) as f64 + 10.0 * i as f64) / 3.0
            };
            assert!(
                (s.force - expected).abs() < 1e-9,
                "frame {i} force {} vs {expected}",
                s.force
            );
        }
    }
}

/// The authors' `calib.npy`, written by NumPy itself (the venv's numpy), imports exactly.
mod calib_npy_import {
    use super::*;

    #[test]
    fn a_calib_npy_written_by_numpy_imports_with_the_same_numbers() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .parent()
            .unwrap()
            .to_path_buf();
        let python = root.join(".venv/bin/python");
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("calib.npy");
        let script = format!(
            r#"
import numpy as np
ext = np.array([[0., 0., -1., 1.2], [1., 0., 0., 0.], [0., -1., 0., 0.2], [0., 0., 0., 1.]])
np.save({path:?}, {{
    1: {{"int": np.array([[615.5, 0., 321.25], [0., 612.75, 239.5], [0., 0., 1.]]),
         "dist_coeff": np.array([0.11, -0.25, 0.001, -0.002, 0.07]),
         "ext": ext}},
    "cam_2": {{"int": np.array([[600., 0., 320.], [0., 600., 240.], [0., 0., 1.]], dtype=np.float32),
              "dist_coeff": np.zeros((1, 5)),
              "ext": np.asfortranarray(ext)}},
}}, allow_pickle=True)
"#,
            path = file.display().to_string()
        );
        let out = std::process::Command::new(&python)
            .arg("-c")
            .arg(script)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", text(&out));
        let cal = feelforce_geometry::import_calib_npy(&file, 640, 480).unwrap();
        let c1 = cal.camera("camera_1").unwrap();
        assert_eq!(c1.k[(0, 0)], 615.5);
        assert_eq!(c1.k[(0, 2)], 321.25);
        assert_eq!(&c1.dist[..5], &[0.11, -0.25, 0.001, -0.002, 0.07]);
        assert!(
            (c1.base_from_camera.translation.vector - nalgebra::Vector3::new(1.2, 0.0, 0.2)).norm()
                < 1e-12
        );
        let c2 = cal.camera("cam_2").unwrap();
        assert_eq!(c2.k[(1, 1)], 600.0);
        // Fortran-ordered ext reads the same matrix.
        assert!(
            (c2.base_from_camera.to_homogeneous() - c1.base_from_camera.to_homogeneous())
                .abs()
                .max()
                < 1e-12
        );
        // And it round-trips through our YAML.
        let yaml = cal.to_yaml();
        assert_eq!(
            feelforce_geometry::Calibration::from_yaml(&yaml, "x").unwrap(),
            cal
        );
    }

    #[test]
    fn a_npy_that_is_not_a_calibration_is_a_clear_error() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .parent()
            .unwrap()
            .to_path_buf();
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("calib.npy");
        let out = std::process::Command::new(root.join(".venv/bin/python"))
            .arg("-c")
            .arg(format!(
                "import numpy as np; np.save({:?}, np.zeros(3))",
                file.display().to_string()
            ))
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", text(&out));
        let err = feelforce_geometry::import_calib_npy(&file, 640, 480)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("calib.npy") && err.contains("pickled object"),
            "{err}"
        );
    }
}
