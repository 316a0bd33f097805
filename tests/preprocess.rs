//! `feelforce preprocess` end to end: two recorded demos (real hand photos from opencv-doc seen
//! by a calibrated stereo pair, force), the shipped dataflows/preprocess.yml run per demo (hand
//! detection, gap filling, triangulation, retargeting, scene point tracking), two at once, merged
//! into one LeRobot v3 dataset (with both cameras as H.264 videos, observation.state and
//! action) that both readers accept; a second run skips finished demos.
//!
//! Geometry: camera_2 sits 3 cm to the right of camera_1 with the same orientation, and sees
//! camera_1's image shifted 50 px to the left, i.e. a flat scene at depth f * B / d = 600 * 0.03
//! / 50 = 0.36 m; the base frame is camera_1's, so triangulated scene points must lie at z = 0.36.

use std::path::Path;
use std::process::Command;

use feelforce_hands::photos::{load_photo, moving_sequence, photo_dir};
use feelforce_lerobot::Dataset;
use feelforce_synth::stereo;
use feelforce_tests::{node_bin, text};

const FRAMES: usize = 36;

/// Two demos of the same scene (the second starts where the scene has moved a little, so the
/// tracker must propagate the annotation), the calibration and the annotation, in `dir`.
fn write_inputs(dir: &Path) {
    let photo = load_photo(&photo_dir().unwrap(), "Back_Projection_Theory2.jpg").unwrap();
    let motion = moving_sequence(&photo, FRAMES).unwrap();
    stereo::write_demo(&dir.join("demo_a.mcap"), &motion).unwrap();
    stereo::write_demo(&dir.join("demo_b.mcap"), &motion[4..]).unwrap();
    std::fs::write(dir.join("calibration.yml"), stereo::calibration().to_yaml()).unwrap();
    stereo::write_annotation(dir, &motion[0]).unwrap();
}

/// Runs `feelforce preprocess` in `dir` with relative paths (as a user in that folder would).
fn preprocess(dir: &Path, out: &str) -> std::process::Output {
    Command::new(node_bin("feelforce"))
        .current_dir(dir)
        .args(["preprocess", "demo_a.mcap", "demo_b.mcap"])
        .args([
            "--calibration",
            "calibration.yml",
            "--annotation",
            "scene.yml",
        ])
        .args(["--out", out, "--work", "work"])
        .args(["--jobs", "2", "--task", "wave at the camera"])
        .output()
        .expect("feelforce")
}

#[test]
fn demos_become_one_dataset_and_finished_demos_are_skipped() {
    let dir = tempfile::tempdir().unwrap();
    write_inputs(dir.path());

    let out = preprocess(dir.path(), "dataset");
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(
        t.contains("[1/2]") && t.contains("[2/2]") && t.contains("2 episodes"),
        "{t}"
    );

    // the replay reported its progress (the per-demo progress bar on a terminal): at the end,
    // all of the recording's 35 frame intervals
    let progress = std::fs::read_to_string(dir.path().join("work/demo_a/progress")).unwrap();
    let v: Vec<f64> = progress
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    assert!(
        v.len() == 2 && v[0] == v[1] && (v[1] - 35.0 / 30.0).abs() < 0.01,
        "{progress}"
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
                (p[2] - stereo::DEPTH_M).abs() < 0.02,
                "episode {e}: scene point {p:?} should lie at z = {} m",
                stereo::DEPTH_M
            );
        }
        let robot = ds.episode_column(e, "observation.robot_points").unwrap();
        assert!(robot.iter().all(|v| v.is_finite()) && robot.len() == len * 27);
        let force = ds.episode_column(e, "observation.force").unwrap();
        assert!(force.iter().any(|&f| f > 2.0) && force.contains(&0.0));
        let state = ds.episode_column(e, "observation.state").unwrap();
        let action = ds.episode_column(e, "action").unwrap();
        assert_eq!(
            state.len(),
            len * 30,
            "27 robot point values, gripper, width, force"
        );
        assert_eq!(
            &action[..(len - 1) * 30],
            &state[30..],
            "action = the next state"
        );
        // both cameras as videos, the merged file holding the episodes one after another
        for key in ["observation.images.camera_1", "observation.images.camera_2"] {
            let span = ds.episodes[e].videos[key];
            let before: u64 = ds.episodes[..e].iter().map(|x| x.length).sum();
            assert!(
                (span.from_s - before as f64 / ds.info.fps as f64).abs() < 1e-9,
                "{key} episode {e}: {span:?}"
            );
        }
    }
    assert_eq!(
        ds.video_keys(),
        ["observation.images.camera_1", "observation.images.camera_2"]
    );
    for key in ds.video_keys() {
        let (file, _) = ds.episode_video(0, key).unwrap();
        assert_eq!(
            feelforce_lerobot::video::count_frames(&file).unwrap(),
            ds.info.total_frames,
            "{key}: every row's frame, in one file"
        );
    }

    // Ground truth of the hand: the photo is a plane at z = 0.36 m in the base (= camera_1)
    // frame, so every triangulated hand keypoint seen inside both images lies at that depth
    // (MediaPipe's landmarks move by 1-4 px when the picture shifts by 50 px: 0.7-3 cm).
    let (rec, problems) =
        feelforce_tests::read_recording(&dir.path().join("work/demo_a/keypoints.mcap"));
    assert!(problems.is_empty(), "{problems:?}");
    let hand_3d: Vec<feelforce_schemas::Points3d> = feelforce_tests::decode_all(&rec["hand_3d"]);
    assert_eq!(hand_3d.len(), FRAMES, "one 3D hand per frame pair");
    // Foxglove's view of the preprocessing (issue #22; opened with the demo's recording): the
    // hand over each camera, the cameras from the calibration, the retargeted robot in 3D
    let fox = feelforce_tests::foxglove_topics(&dir.path().join("work/demo_a/keypoints.mcap"));
    for cam in ["camera_1", "camera_2"] {
        let hands = &fox[&format!("foxglove/{cam}/hands")];
        assert_eq!(hands["schema"], "foxglove.ImageAnnotations");
        assert!(hands["points"].as_u64().unwrap() > 0, "{hands}");
    }
    assert_eq!(
        fox["foxglove/tf_static"]["children"],
        serde_json::json!(["camera_1", "camera_2"])
    );
    assert_eq!(fox["foxglove/tf"]["children"], serde_json::json!(["ee"]));
    assert_eq!(fox["foxglove/state/points"]["count"], rec["state"].len());
    assert!(fox.contains_key("foxglove/hand_3d/points"));
    let cams = stereo::calibration();
    let inside = |p: &nalgebra::Point3<f64>| {
        cams.cameras.values().all(|c| {
            c.project(p)
                .is_some_and(|px| (0.0..640.0).contains(&px.x) && (0.0..480.0).contains(&px.y))
        })
    };
    let mut dz: Vec<f64> = hand_3d
        .iter()
        .flat_map(|h| h.points.iter())
        .filter(|p| p.valid && inside(&p.position_m))
        .map(|p| (p.position_m.z - stereo::DEPTH_M).abs())
        .collect();
    dz.sort_by(f64::total_cmp);
    assert!(
        dz.len() > FRAMES * 6,
        "{} hand points seen by both cameras",
        dz.len()
    );
    let (median, p90) = (dz[dz.len() / 2], dz[dz.len() * 9 / 10]);
    assert!(
        median < 0.01 && p90 < 0.04,
        "hand depth error median {median:.4} m, 90% {p90:.4} m"
    );
    // Retargeting on the first frame: the end effector at the midpoint of index tip and thumb
    // tip (ftf9 rows 4 and 8) plus the tool offset (0, 0, -0.127) in the ee frame, whose
    // orientation on the first frame is R_0 = rotvec (pi, 0, 0), i.e. +0.127 m along base z.
    let first = &hand_3d[0];
    let mid = nalgebra::center(&first.points[4].position_m, &first.points[8].position_m);
    let want = [mid.x, mid.y, mid.z + 0.127];
    let pose = ds.episode_column(0, "observation.ee_pose").unwrap();
    let err = (0..3)
        .map(|k| (pose[k] - want[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(
        err < 1e-3,
        "first end-effector position {:?}, expected {want:?}",
        &pose[..3]
    );
    // R_0 = rotvec (pi, 0, 0): quaternion (0, 1, 0, 0) up to sign
    assert!(
        (pose[4].abs() - 1.0).abs() < 1e-3,
        "first orientation {:?}",
        &pose[3..7]
    );

    let check = Command::new(node_bin("feelforce"))
        .args(["dataset", "check"])
        .arg(dir.path().join("dataset"))
        .output()
        .unwrap();
    let t = text(&check);
    assert!(
        check.status.success() && t.contains("2 episodes") && t.contains("0 error(s)"),
        "{t}"
    );
    let plots = dir.path().join("plots");
    let plot = Command::new(node_bin("feelforce"))
        .args(["dataset", "plot"])
        .arg(dir.path().join("dataset"))
        .arg("--out")
        .arg(&plots)
        .arg("--demo")
        .arg(dir.path().join("work/demo_a"))
        .output()
        .unwrap();
    assert!(plot.status.success(), "{}", text(&plot));
    for f in [
        "episode_000.png",
        "episode_001.png",
        "contact_demo_a_camera_1.png",
        "contact_demo_a_camera_2.png",
    ] {
        let len = std::fs::metadata(plots.join(f))
            .map(|m| m.len())
            .unwrap_or(0);
        assert!(len > 10_000, "{f}: {len} bytes");
    }
    let not_a_dataset = Command::new(node_bin("feelforce"))
        .args(["dataset", "check"])
        .arg(dir.path().join("work"))
        .output()
        .unwrap();
    assert!(
        !not_a_dataset.status.success() && text(&not_a_dataset).contains("info.json"),
        "{}",
        text(&not_a_dataset)
    );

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

/// Child processes killed when the test ends (however it ends).
struct Cluster {
    port: u16,
    children: Vec<std::process::Child>,
    dirs: Vec<tempfile::TempDir>,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = feelforce_tests::dora()
            .args(["down", "--coordinator-port", &self.port.to_string()])
            .output();
        for c in &mut self.children {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A dora coordinator and two daemons (machines A and B) on loopback, each daemon in its own
/// folder.
fn cluster() -> Cluster {
    let port = free_port();
    let peer = free_port();
    let mut c = Cluster {
        port,
        children: Vec::new(),
        dirs: Vec::new(),
    };
    let quiet = || std::process::Stdio::null();
    c.children.push(
        feelforce_tests::dora()
            .args([
                "coordinator",
                "--port",
                &port.to_string(),
                "--store",
                "memory",
            ])
            .stdout(quiet())
            .stderr(quiet())
            .spawn()
            .expect("dora coordinator"),
    );
    for m in ["A", "B"] {
        let dir = tempfile::tempdir().unwrap();
        c.children.push(
            feelforce_tests::dora()
                .args([
                    "daemon",
                    "--machine-id",
                    m,
                    "--coordinator-port",
                    &port.to_string(),
                ])
                .args([
                    "--local-listen-port",
                    &free_port().to_string(),
                    "--zenoh-no-multicast",
                ])
                .args(["--zenoh-peer", &format!("tcp/127.0.0.1:{peer}")])
                .current_dir(dir.path())
                .stdout(quiet())
                .stderr(quiet())
                .spawn()
                .expect("dora daemon"),
        );
        c.dirs.push(dir);
    }
    let t0 = std::time::Instant::now();
    loop {
        let st = feelforce_tests::dora()
            .args(["cluster", "status", "--coordinator-port", &port.to_string()])
            .output()
            .unwrap();
        let s = String::from_utf8_lossy(&st.stdout);
        if s.contains("A-") && s.contains("B-") {
            break;
        }
        assert!(
            t0.elapsed().as_secs() < 30,
            "daemons did not register: {}",
            text(&st)
        );
        std::thread::sleep(std::time::Duration::from_millis(300));
    }
    c
}

/// Scale-out with dora's own multi-machine deployment: a coordinator and two daemons on this
/// machine over loopback, `feelforce preprocess --machines A,B` runs one demo wholly on each.
#[test]
fn demos_spread_over_two_dora_daemons() {
    let dir = tempfile::tempdir().unwrap();
    write_inputs(dir.path());
    let c = cluster();
    let out = Command::new(node_bin("feelforce"))
        .arg("preprocess")
        // a folder: its .mcap files in name order
        .arg(dir.path())
        .arg("--calibration")
        .arg(dir.path().join("calibration.yml"))
        .arg("--annotation")
        .arg(dir.path().join("scene.yml"))
        .arg("--out")
        .arg(dir.path().join("dataset"))
        .args([
            "--jobs",
            "2",
            "--machines",
            "A,B",
            "--coordinator-port",
            &c.port.to_string(),
        ])
        .output()
        .expect("feelforce");
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(
        t.contains("demo_a.mcap (machine A)") && t.contains("demo_b.mcap (machine B)"),
        "{t}"
    );
    let ds = Dataset::open(&dir.path().join("dataset")).unwrap();
    assert_eq!(ds.episodes.len(), 2);
    // each daemon ran its nodes in its own folder
    for d in &c.dirs {
        assert!(
            d.path().join("_work").is_dir(),
            "no nodes ran under {}",
            d.path().display()
        );
    }
}
