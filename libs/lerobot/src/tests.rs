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

/// The child of [`a_writer_killed_at_any_point_leaves_a_dataset_or_none`]: writes a dataset of
/// many episodes at `FF_TEST_DATASET_ROOT`.
fn write_many(root: &std::path::Path) {
    let mut w = DatasetWriter::create(root, 30, None, features())
        .unwrap()
        .with_file_limit_bytes(20_000);
    for k in 0..40 {
        w.add_episode(&episode(200, "t", k as f32)).unwrap();
    }
    w.finish().unwrap();
}

/// SIGKILL at 20 points of a write (a child process; times spread over one unkilled run):
/// the root holds a complete dataset or none, and the next writer starts over (the lock went
/// with the process, the staging folder is cleaned).
#[test]
fn a_writer_killed_at_any_point_leaves_a_dataset_or_none() {
    if let Ok(root) = std::env::var("FF_TEST_DATASET_ROOT") {
        write_many(std::path::Path::new(&root));
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let child = |root: &std::path::Path| {
        std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "tests::a_writer_killed_at_any_point_leaves_a_dataset_or_none",
                "--exact",
                "--test-threads=1",
            ])
            .env("FF_TEST_DATASET_ROOT", root)
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap()
    };
    let t0 = std::time::Instant::now();
    let whole = dir.path().join("whole");
    assert!(child(&whole).wait().unwrap().success());
    let run = t0.elapsed();
    assert_eq!(Dataset::open(&whole).unwrap().episodes.len(), 40);
    let (mut complete, mut none) = (0, 0);
    let mut x = 0x9e37_79b9_u64;
    for k in 0..20 {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let at = run.mul_f64((x >> 11) as f64 / (1u64 << 53) as f64 * 1.2);
        let root = dir.path().join(format!("ds{k}"));
        let mut c = child(&root);
        std::thread::sleep(at);
        let _ = c.kill();
        c.wait().unwrap();
        if root.join("meta/info.json").exists() {
            let ds = Dataset::open(&root).unwrap();
            assert_eq!(ds.episodes.len(), 40, "kill {k} at {at:?}");
            assert!(ds.episode_column(39, "observation.force").is_ok());
            complete += 1;
        } else {
            assert!(
                !root.exists() || std::fs::read_dir(&root).unwrap().next().is_none(),
                "kill {k} at {at:?}: a root without info.json holds files"
            );
            none += 1;
            // the next writer starts over where the killed one left its staging folder
            write_many(&root);
            assert_eq!(Dataset::open(&root).unwrap().episodes.len(), 40);
        }
        assert!(!dir.path().join(format!(".ds{k}.partial")).exists());
    }
    eprintln!("20 kills over {run:?}: {complete} complete, {none} none");
    assert!(none > 0, "no kill landed during the write ({run:?})");
}

/// A second writer on the same root while the first writes is refused (the lock), and the
/// first's files are not visible at the root until it finishes.
#[test]
fn two_writers_on_one_root_are_refused_and_nothing_shows_before_finish() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("ds");
    let mut w = DatasetWriter::create(&root, 30, None, features())
        .unwrap()
        .with_file_limit_bytes(200);
    w.add_episode(&episode(50, "t", 0.0)).unwrap();
    w.add_episode(&episode(50, "t", 1.0)).unwrap();
    assert!(!root.exists(), "files at the root before finish");
    let e = DatasetWriter::create(&root, 30, None, features())
        .unwrap_err()
        .to_string();
    assert!(e.contains("another writer"), "{e}");
    w.finish().unwrap();
    assert_eq!(Dataset::open(&root).unwrap().episodes.len(), 2);
    assert!(!dir.path().join(".ds.lock").exists());
    assert!(!dir.path().join(".ds.partial").exists());
    // an unfinished writer that is dropped leaves nothing
    let other = dir.path().join("dropped");
    let mut w = DatasetWriter::create(&other, 30, None, features()).unwrap();
    w.add_episode(&episode(5, "t", 0.0)).unwrap();
    drop(w);
    assert!(!other.exists() && !dir.path().join(".dropped.partial").exists());
    // a folder with other files is not a dataset root
    let busy = dir.path().join("busy");
    std::fs::create_dir_all(&busy).unwrap();
    std::fs::write(busy.join("notes.txt"), b"mine").unwrap();
    let e = DatasetWriter::create(&busy, 30, None, features())
        .unwrap_err()
        .to_string();
    assert!(e.contains("not empty"), "{e}");
}
