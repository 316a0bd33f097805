use std::collections::BTreeMap;

use super::*;

fn features() -> Vec<(String, Feature)> {
    vec![
        (
            "observation.robot_points".into(),
            Feature::float32((0..6).map(|i| format!("v{i}")).collect()),
        ),
        (
            "observation.force".into(),
            Feature::float32(vec!["force".into()]),
        ),
    ]
}

fn episode(len: usize, task: &str, offset: f32) -> EpisodeFrames {
    let mut f = BTreeMap::new();
    f.insert(
        "observation.robot_points".into(),
        (0..len * 6).map(|i| offset + i as f32 * 0.5).collect(),
    );
    f.insert(
        "observation.force".into(),
        (0..len).map(|i| offset + i as f32).collect(),
    );
    EpisodeFrames {
        len,
        task: task.into(),
        features: f,
    }
}

#[test]
fn round_trip_with_rotation_tasks_and_stats() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("ds");
    let mut w = DatasetWriter::create(&root, 30, Some("franka"), features())
        .unwrap()
        .with_file_limit_bytes(2000);
    w.add_episode(&episode(20, "pick bread", 0.0)).unwrap();
    w.add_episode(&episode(15, "place egg", 100.0)).unwrap();
    w.add_episode(&episode(10, "pick bread", 200.0)).unwrap();
    w.finish().unwrap();

    let ds = Dataset::open(&root).unwrap();
    assert_eq!(ds.info.total_frames, 45);
    assert_eq!(ds.tasks, vec!["pick bread", "place egg"]);
    assert_eq!(ds.episodes[1].from, 20);
    assert_eq!(ds.episodes[2].tasks, vec!["pick bread"]);
    assert!(
        ds.episodes.iter().any(|e| e.data_file > 0),
        "file rotation at 2000 bytes"
    );
    assert_eq!(ds.episode_column(1, "observation.force").unwrap()[3], 103.0);
    assert_eq!(ds.episode_column(2, "task_index").unwrap(), vec![0.0; 10]);
    assert_eq!(ds.episode_column(1, "frame_index").unwrap()[14], 14.0);
    let ts = ds.episode_column(1, "timestamp").unwrap();
    assert!((ts[3] - 0.1).abs() < 1e-6);
    let (min, max) = ds.min_max("observation.force").unwrap();
    assert_eq!((min[0], max[0]), (0.0, 209.0));
    assert_eq!(ds.stats["index"]["max"][0].as_i64(), Some(44));
    assert_eq!(
        ds.stats["observation.robot_points"]["count"][0].as_u64(),
        Some(45)
    );
}

#[test]
fn bad_input_is_refused_with_names() {
    let dir = tempfile::tempdir().unwrap();
    let bad_name = vec![("a/b".to_string(), Feature::float32(vec!["x".into()]))];
    assert!(
        DatasetWriter::create(dir.path(), 30, None, bad_name)
            .unwrap_err()
            .to_string()
            .contains("a/b")
    );
    let mut w = DatasetWriter::create(dir.path(), 30, None, features()).unwrap();
    let mut e = episode(5, "t", 0.0);
    e.features.get_mut("observation.force").unwrap()[2] = f32::NAN;
    let err = w.add_episode(&e).unwrap_err().to_string();
    assert!(
        err.contains("observation.force") && err.contains("frame 2"),
        "{err}"
    );
    let mut e = episode(5, "t", 0.0);
    e.features.remove("observation.force");
    assert!(
        w.add_episode(&e)
            .unwrap_err()
            .to_string()
            .contains("missing")
    );
    assert!(w.finish().unwrap_err().to_string().contains("no episodes"));
    // a corrupt data file
    let root = dir.path().join("ok");
    let mut w = DatasetWriter::create(&root, 30, None, features()).unwrap();
    w.add_episode(&episode(5, "t", 0.0)).unwrap();
    w.finish().unwrap();
    std::fs::write(root.join(data_file(0, 0)), b"PAR1 garbage").unwrap();
    let err = Dataset::open(&root).unwrap_err().to_string();
    assert!(err.contains("file-000.parquet"), "{err}");
    assert!(
        DatasetWriter::create(&root, 30, None, features())
            .unwrap_err()
            .to_string()
            .contains("already exists")
    );
}
