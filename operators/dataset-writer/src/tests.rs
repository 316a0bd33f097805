//! Alignment and the written dataset, against known streams.

use super::*;
use feelforce_schemas::{ForceUnit, Header, Point3dObs};
use nalgebra::{Isometry3, Point3};

fn cfg(out: PathBuf) -> Config {
    Config::parse_from(["ff-dataset-writer", "--out", out.to_str().expect("utf8")])
}

fn state(i: i64) -> RobotState {
    let x = 0.3 + 0.01 * i as f64;
    RobotState {
        header: Header::new(i * 33_333_333, "base"),
        base_from_ee: Isometry3::translation(x, 0.0, 0.4),
        gripper_closed: i >= 30,
        gripper_width_m: if i >= 30 { 0.04 } else { 0.08 },
        force: 0.5 * i as f64,
        force_unit: ForceUnit::RawNorm,
        keypoints: vec![Point3::new(x, 0.0, 0.4), Point3::new(x, 0.05, 0.4)],
    }
}

fn objects(i: i64, valid: bool) -> Points3d {
    Points3d {
        header: Header::new(i * 33_333_333 + 2_000_000, "base"),
        point_set: "scene".into(),
        points: vec![Point3dObs {
            position_m: if valid {
                Point3::new(0.5, 0.01 * i as f64, 0.05)
            } else {
                Point3::new(f64::NAN, f64::NAN, f64::NAN)
            },
            valid,
            reprojection_error_px: None,
        }],
    }
}

#[test]
fn streams_align_by_stamp_subsample_and_hold_invalid_points() {
    let dir = tempfile::tempdir().expect("tmp");
    let c = cfg(dir.path().join("ds"));
    let mut ep = Episode::default();
    // Arrival order shuffled: the writer sorts by capture stamp.
    for i in (0..45).rev() {
        ep.states.push(state(i));
    }
    for i in 2..45 {
        ep.objects.push(objects(i, i != 12));
    }
    let report = write_dataset(&c, &mut ep).expect("write");
    // Frames 0, 3, ..., 42 (15); frame 0 has no object points yet (they start at 2): dropped.
    assert_eq!(report.frames, 14);
    assert_eq!(report.dropped_leading, 1);
    let ds = feelforce_lerobot::Dataset::open(&dir.path().join("ds")).expect("dataset");
    let rp = ds.column("observation.robot_points").expect("robot points");
    assert_eq!(rp.len(), 14 * 6);
    assert!(
        (rp[0] - 0.33).abs() < 1e-6,
        "first kept frame is frame 3: {}",
        rp[0]
    );
    let op = ds
        .column("observation.object_points")
        .expect("object points");
    // Frame 12's set is invalid: frame 12 keeps frame 9's position.
    let k12 = (12 / 3 - 1) * 3;
    assert!(
        (op[k12 + 1] - 0.09).abs() < 1e-6,
        "held position {}",
        op[k12 + 1]
    );
    let g = ds.column("observation.gripper").expect("gripper");
    assert_eq!(
        g.iter().filter(|v| **v > 0.0).count(),
        5,
        "closed from frame 30: 30, 33, 36, 39, 42"
    );
    let force = ds.column("observation.force").expect("force");
    assert!(
        (force[0] - 1.5).abs() < 1e-6,
        "the state's force without a force stream"
    );
    assert_eq!(c.fps(), 10);
}

#[test]
fn a_separate_force_stream_wins_and_empty_streams_are_errors() {
    let dir = tempfile::tempdir().expect("tmp");
    let c = cfg(dir.path().join("ds"));
    let mut ep = Episode::default();
    for i in 0..9 {
        ep.states.push(state(i));
        ep.objects.push(objects(i, true));
        ep.forces.push(ForceSample {
            header: Header::new(i * 33_333_333 + 1_000_000, "robot_finger"),
            force: 100.0 + i as f64,
            unit: ForceUnit::RawNorm,
        });
    }
    let (frames, report) = ep.frames(&c.options()).expect("frames");
    assert_eq!(
        frames.features["observation.force"],
        vec![100.0, 103.0, 106.0]
    );
    assert_eq!(report.state_force, 0);
    let e = Episode::default()
        .frames(&c.options())
        .expect_err("empty")
        .to_string();
    assert!(e.contains("no robot states"), "{e}");
    let mut no_objects = Episode::default();
    no_objects.states.push(state(0));
    // No object stream at all: a dataset without object points is fine.
    assert_eq!(
        no_objects.frames(&c.options()).expect("robot only").0.len,
        1
    );
    let bad = Config::parse_from(["ff-dataset-writer", "--out", "x", "--subsample", "0"]);
    assert!(bad.validate().is_err());
}
