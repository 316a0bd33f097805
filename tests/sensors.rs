//! Sensor operators in real dataflows: the AnySkin emulator writes real frames into a pty,
//! glove-source reads them over the serial API, the recorder writes MCAP.

use feelforce_anyskin::emulator::{Script, crlf_float, emulated_frame, press_depth};
use feelforce_anyskin::parser::WireFormat;
use feelforce_schemas::{AnySkinFrame, ForceSample, ForceUnit, MetaValue};
use feelforce_tests::{Flow, decode_all, read_recording, text};

fn glove_flow(format: &str, faults: &str, frames: u64, extra_env: &str) -> Flow {
    Flow::new(&format!(
        r#"
nodes:
  - id: board
    path: ff-anyskin-emulator
    env: {{ FF_EMULATOR_LINK: "{{dir}}/anyskin0", FF_EMULATOR_FRAMES: "{frames}", FF_EMULATOR_HZ: "200", FF_EMULATOR_FORMAT: {format}, FF_EMULATOR_FAULTS: "{faults}" }}
  - id: glove
    path: ff-glove-source
    env: {{ FF_GLOVE_PORT: "{{dir}}/anyskin0", FF_GLOVE_FORMAT: {format}, FF_GLOVE_END_AFTER_DISCONNECT_S: "2", FF_GLOVE_OPEN_TIMEOUT_S: "30" {extra_env} }}
    outputs: [raw, force]
  - id: recorder
    path: ff-recorder
    env: {{ FF_RECORDER_PATH: "{{dir}}/out.mcap" }}
    inputs:
      glove_raw: {{ source: glove/raw, queue_size: 1000, queue_policy: backpressure }}
      glove_force: {{ source: glove/force, queue_size: 1000, queue_policy: backpressure }}
"#
    ))
}

#[test]
fn glove_source_reads_the_emulated_board_through_a_pty_with_faults_and_a_replug() {
    for format in [WireFormat::Binary, WireFormat::Ascii] {
        let name = if format == WireFormat::Binary {
            "binary"
        } else {
            "ascii"
        };
        let faults = "garbage@40,truncated@60,crlf@70,nan@80,hot@90,disconnect@120:300";
        let flow = glove_flow(name, faults, 300, "");
        let out = flow.run(120);
        assert!(out.status.success(), "{}", text(&out));
        let (rec, problems) = read_recording(&flow.path("out.mcap"));
        assert!(problems.is_empty(), "{problems:?}");
        let raw: Vec<AnySkinFrame> = decode_all(&rec["glove_raw"]);
        let script = Script {
            frames: 300,
            hz: 200.0,
            format,
            magnetometers: 5,
            faults: feelforce_glove_source::parse_faults(faults).unwrap(),
            reader_timeout: std::time::Duration::ZERO,
        };
        let expected = script.expected_frames();
        let mut want: Vec<_> = expected.iter().map(|&i| emulated_frame(i, 5)).collect();
        let crlf_at = expected.iter().position(|&i| i == 70).unwrap();
        want[crlf_at][1].bx = crlf_float();
        assert_eq!(raw.len(), want.len(), "{name}: frames received");
        for (k, (got, want)) in raw.iter().zip(&want).enumerate() {
            assert_eq!(&got.magnetometers, want, "{name}: frame {k}");
            assert_eq!(got.header.seq, Some(k as i64));
            assert_eq!(got.header.frame_id, "glove");
        }
        // Stamps are host monotonic and never go back.
        assert!(
            raw.windows(2)
                .all(|w| w[0].header.stamp_ns <= w[1].header.stamp_ns)
        );
        // Counters ride along in the metadata of the last frame.
        let (_, meta) =
            feelforce_mcap::codec::decode("glove_raw", &rec["glove_raw"].last().unwrap().data)
                .unwrap();
        assert_eq!(meta.get("reconnects"), Some(&MetaValue::Int(1)), "{name}");
        // binary: nan + hot; ascii: also the garbage line, the line the garbage spoiled, the cut line.
        let want_rejected = if format == WireFormat::Binary { 2 } else { 5 };
        assert_eq!(
            meta.get("frames_rejected"),
            Some(&MetaValue::Int(want_rejected)),
            "{name}: {meta:?}"
        );

        // Force: one sample per frame after the 5-frame baseline, exactly the press depth.
        let force: Vec<ForceSample> = decode_all(&rec["glove_force"]);
        assert_eq!(force.len(), want.len() - 5);
        for (f, &i) in force.iter().zip(&expected[5..]) {
            assert_eq!(f.unit, ForceUnit::RawNorm);
            assert!(
                (f.force - f64::from(press_depth(i))).abs() < 1e-3,
                "{name}: frame {i}: {}",
                f.force
            );
        }
        assert!(
            force.iter().any(|f| f.force > 149.0),
            "the press reaches its peak"
        );
    }
}

#[test]
fn glove_source_resamples_to_30_hz_and_applies_a_newton_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let cal = feelforce_anyskin::calibration::ForceCalibration::fit(
        &(0..20)
            .map(|i| (i as f64 * 10.0, i as f64 * 0.05))
            .collect::<Vec<_>>(),
        1,
    )
    .unwrap();
    let cal_path = dir.path().join("force.yml");
    cal.save(&cal_path).unwrap();
    let extra = format!(
        r#", FF_GLOVE_RATE_HZ: "30", FF_GLOVE_AGGREGATE: average, FF_GLOVE_CALIBRATION: "{}""#,
        cal_path.display()
    );
    let flow = glove_flow("binary", "", 400, &extra);
    let out = flow.run(120);
    assert!(out.status.success(), "{}", text(&out));
    let (rec, _) = read_recording(&flow.path("out.mcap"));
    let raw: Vec<AnySkinFrame> = decode_all(&rec["glove_raw"]);
    assert_eq!(raw.len(), 400);
    let force: Vec<ForceSample> = decode_all(&rec["glove_force"]);
    // 395 frames over ~2 s at 200 Hz -> ~59 ticks at 30 Hz.
    assert!((50..=66).contains(&force.len()), "{} samples", force.len());
    let period = 1_000_000_000 / 30;
    for f in &force {
        assert_eq!(f.unit, ForceUnit::Newton);
        assert!(f.header.stamp_ns % period < 2, "on the 30 Hz grid");
        // Each sample is the mean of the frames in its window, mapped by N = 0.005 * norm.
        let lo = f.header.stamp_ns - period;
        let inside: Vec<f64> = raw[5..]
            .iter()
            .filter(|r| r.header.stamp_ns >= lo && r.header.stamp_ns < f.header.stamp_ns)
            .map(|r| f64::from(r.magnetometers[0].bz) - 200.0)
            .collect();
        assert!(!inside.is_empty());
        let mean = inside.iter().sum::<f64>() / inside.len() as f64;
        assert!(
            (f.force - (0.005 * mean).max(0.0)).abs() < 1e-4,
            "{} vs {}",
            f.force,
            0.005 * mean
        );
    }
}

#[test]
fn a_missing_glove_port_is_a_clear_error_naming_it() {
    let flow = Flow::new(
        r#"
nodes:
  - id: glove
    path: ff-glove-source
    env: { FF_GLOVE_PORT: "/dev/ttyNOPE42", FF_GLOVE_OPEN_TIMEOUT_S: "0.5" }
    outputs: [raw, force]
"#,
    );
    let out = flow.run(60);
    assert!(!out.status.success());
    let t = text(&out);
    assert!(
        t.contains("/dev/ttyNOPE42") && t.contains("plugged in"),
        "{t}"
    );
}

/// `dataflows/collect-human-files.yml` as shipped: two (looped) video files and the emulated
/// glove into a one-episode session (4 s from the streams' start), which then replays through
/// the recorder intact; the session's stop ends the sources and the dataflow.
#[test]
fn the_file_sourced_collection_dataflow_records_everything_and_the_file_replays() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_owned();
    let data = root.join("examples/data");
    if !data.join("cam_1.avi").exists() || !data.join("cam_2.avi").exists() {
        let out = std::process::Command::new(feelforce_tests::node_bin("feelforce"))
            .args(["example-data", "--out"])
            .arg(data.join("demo.mcap"))
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", text(&out));
    }
    std::fs::create_dir_all(root.join("dataflows/out")).unwrap();
    let _ = std::fs::remove_dir_all(root.join("dataflows/out/human-files"));
    let out = feelforce_tests::dora()
        .args([
            "run",
            "dataflows/collect-human-files.yml",
            "--stop-after",
            "120s",
        ])
        .current_dir(&root)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let file = root.join("dataflows/out/human-files/demo_0000.mcap");
    let (rec, problems) = read_recording(&file);
    assert!(problems.is_empty(), "{problems:?}");
    let md = feelforce_tests::metadata_records(&file);
    assert_eq!(md["feelforce.episode"]["from_start"], "true");
    // Every frame from the streams' first (a `from_start` episode keeps the pre-roll before the
    // session's start, however long the nodes took to start) to the session's stop 4 s after
    // its start, numbered, stamped at capture, decoded exactly as OpenCV does.
    let span_ns = md["feelforce.episode"]["end_ns"].parse::<i64>().unwrap()
        - md["feelforce.episode"]["start_ns"].parse::<i64>().unwrap();
    assert!(span_ns >= 3_900_000_000, "episode of {span_ns} ns");
    let at_30_hz = (span_ns as f64 / 1e9 * 30.0).floor() as usize + 2;
    for cam in ["camera_1", "camera_2"] {
        let images: Vec<feelforce_schemas::Image> = decode_all(&rec[cam]);
        assert!(
            (110..=at_30_hz).contains(&images.len()),
            "{cam}: {} frames in an episode of {span_ns} ns",
            images.len()
        );
        let images = &images[..110];
        assert!(
            images
                .iter()
                .enumerate()
                .all(|(i, im)| im.header.seq == Some(i as i64) && im.header.frame_id == cam)
        );
        assert!(
            images
                .windows(2)
                .all(|w| w[0].header.stamp_ns < w[1].header.stamp_ns)
        );
        let video = data.join(format!("cam_{}.avi", &cam[7..]));
        let mut cap = feelforce_vision::capture::Capture::open(
            &feelforce_vision::capture::SourceSpec::Video(video),
            Default::default(),
        )
        .unwrap();
        let first = cap.read().unwrap().unwrap();
        use feelforce_vision::opencv::prelude::*;
        assert_eq!(
            images[0].data,
            first.data_bytes().unwrap().into(),
            "{cam}: frame 0 bytes"
        );
        // Paced at the file's 30 fps: 110 frames take about 3.6 s.
        let span = (images[109].header.stamp_ns - images[0].header.stamp_ns) as f64 / 1e9;
        assert!((3.2..4.5).contains(&span), "{cam}: {span} s");
    }
    let raw: Vec<AnySkinFrame> = decode_all(&rec["glove"]);
    let at_200_hz = (span_ns as f64 / 1e9 * 200.0).ceil() as usize + 10;
    assert!(
        (700..=at_200_hz).contains(&raw.len()),
        "{} glove frames in an episode of {span_ns} ns at 200 Hz",
        raw.len()
    );
    assert!(
        raw.iter()
            .enumerate()
            .all(|(i, f)| f.magnetometers == emulated_frame(i as u64, 5))
    );
    // the first five frames are the baseline
    assert_eq!(rec["force"].len(), raw.len() - 5);

    // Foxglove's view of the same episode (issue #22), decoded without feelforce code: both
    // cameras' images (every frame), their calibration and poses from the calibration file,
    // the glove's field and the force as plots.
    let fox = feelforce_tests::foxglove_topics(&file);
    for cam in ["camera_1", "camera_2"] {
        let img = &fox[&format!("foxglove/{cam}/image")];
        assert_eq!(img["schema"], "foxglove.RawImage");
        assert_eq!(img["count"].as_u64().unwrap() as usize, rec[cam].len());
        assert_eq!(
            (img["width"].as_u64(), img["height"].as_u64()),
            (Some(640), Some(480))
        );
        assert_eq!(img["frames"], serde_json::json!([cam]));
        let cal = &fox[&format!("foxglove/{cam}/calibration")];
        assert_eq!(
            (cal["schema"].as_str(), cal["count"].as_u64()),
            (Some("foxglove.CameraCalibration"), Some(1))
        );
    }
    let tf = &fox["foxglove/tf_static"];
    assert_eq!(tf["children"], serde_json::json!(["camera_1", "camera_2"]));
    assert_eq!(tf["parents"], serde_json::json!(["base"]));
    let force = &fox["foxglove/force/plot"];
    assert_eq!(
        force["count"].as_u64().unwrap() as usize,
        rec["force"].len()
    );
    assert!(force["last"]["force"].is_number(), "{force}");
    assert_eq!(
        fox["foxglove/glove/plot"]["last"]["bx"]
            .as_array()
            .unwrap()
            .len(),
        5
    );

    // The recording replays: replay -> recorder keeps every message.
    let flow = Flow::new(&format!(
        r#"
nodes:
  - id: replay
    path: ff-replay
    env: {{ FF_REPLAY_PATH: "{}", FF_REPLAY_SPEED: "0" }}
    outputs: [camera_1, camera_2, glove, force]
  - id: recorder
    path: ff-recorder
    env: {{ FF_RECORDER_PATH: "{{dir}}/again.mcap" }}
    inputs:
      camera_1: {{ source: replay/camera_1, queue_size: 200, queue_policy: backpressure }}
      camera_2: {{ source: replay/camera_2, queue_size: 200, queue_policy: backpressure }}
      glove: {{ source: replay/glove, queue_size: 1000, queue_policy: backpressure }}
      force: {{ source: replay/force, queue_size: 1000, queue_policy: backpressure }}
"#,
        file.display()
    ));
    let out = flow.run(120);
    assert!(out.status.success(), "{}", text(&out));
    let (again, problems) = read_recording(&flow.path("again.mcap"));
    assert!(problems.is_empty());
    for topic in ["camera_1", "camera_2", "glove", "force"] {
        assert_eq!(again[topic].len(), rec[topic].len(), "{topic}");
        assert!(
            again[topic]
                .iter()
                .zip(&rec[topic])
                .all(|(a, b)| a.data == b.data),
            "{topic}: payloads differ"
        );
    }
}

#[test]
fn a_missing_camera_is_a_clear_error_naming_it() {
    let flow = Flow::new(
        r#"
nodes:
  - id: cam
    path: ff-camera-source
    env: { FF_CAMERA_SOURCE: "/dev/video93" }
    outputs: [image]
"#,
    );
    let out = flow.run(60);
    assert!(!out.status.success());
    let t = text(&out);
    assert!(
        t.contains("/dev/video93") && t.contains("missing or busy"),
        "{t}"
    );
}

/// The `rezero` input re-takes the baseline: a re-zero that lands mid-stream costs
/// `FF_GLOVE_BASELINE_FRAMES` force samples (the frames that go into the new baseline); one that
/// lands while a baseline is being taken restarts it (costing the frames already in it).
#[test]
fn the_rezero_input_retakes_the_force_baseline() {
    let flow = Flow::new(
        r#"
nodes:
  - id: board
    path: ff-anyskin-emulator
    env: { FF_EMULATOR_LINK: "{dir}/anyskin0", FF_EMULATOR_FRAMES: "600", FF_EMULATOR_HZ: "200" }
  - id: button
    path: ff-synthetic-source
    env: { FF_SYNTH_KIND: force, FF_SYNTH_HZ: "2", FF_SYNTH_COUNT: "4" }
    outputs: [out]
  - id: glove
    path: ff-glove-source
    env: { FF_GLOVE_PORT: "{dir}/anyskin0", FF_GLOVE_END_AFTER_DISCONNECT_S: "2" }
    inputs:
      rezero: button/out
    outputs: [raw, force]
  - id: recorder
    path: ff-recorder
    env: { FF_RECORDER_PATH: "{dir}/out.mcap" }
    inputs:
      raw: { source: glove/raw, queue_size: 1000, queue_policy: backpressure }
      force: { source: glove/force, queue_size: 1000, queue_policy: backpressure }
"#,
    );
    let out = flow.run(120);
    assert!(out.status.success(), "{}", text(&out));
    let (rec, _) = read_recording(&flow.path("out.mcap"));
    let raw = rec["raw"].len();
    let force = rec["force"].len();
    assert_eq!(raw, 600);
    let lost = raw - 5 - force;
    // Four presses, at least one mid-stream; at most 5 frames each plus the first baseline.
    assert!(
        (5..=25).contains(&lost),
        "{force} force samples for {raw} frames"
    );
}
