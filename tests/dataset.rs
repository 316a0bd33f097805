//! ff-dataset-writer in a dataflow: a replayed demonstration (robot states at 30 Hz, object
//! points, fingertip force) becomes a LeRobot v3 dataset whose numbers are the known trajectory
//! subsampled by 3, checked with feelforce-lerobot's reader and with an independent pyarrow-only
//! reader (scripts/check_lerobot.py).

use feelforce_lerobot::Dataset;
use feelforce_mcap::{LogWriter, WriteOptions};
use feelforce_schemas::{
    ArrowMessage, ForceSample, ForceUnit, Header, Point3dObs, Points3d, RobotState,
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

#[test]
fn a_replayed_demo_becomes_a_dataset_with_the_known_numbers() {
    let flow = Flow::new(
        r#"
nodes:
  - id: replay
    path: ff-replay
    env: { FF_REPLAY_PATH: "{dir}/demo.mcap", FF_REPLAY_SPEED: "0" }
    outputs: [state, object_points, force]
  - id: writer
    path: ff-dataset-writer
    env: { FF_WRITER_OUT: "{dir}/dataset", FF_WRITER_TASK: "pick up the bread" }
    inputs:
      state: { source: replay/state, queue_size: 1000, queue_policy: backpressure }
      object_points: { source: replay/object_points, queue_size: 1000, queue_policy: backpressure }
      force: { source: replay/force, queue_size: 1000, queue_policy: backpressure }
"#,
    );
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
    }
    w.finish().expect("finish");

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
        summary.contains("\"frames\": 20") && summary.contains("pick up the bread"),
        "{summary}"
    );
}
