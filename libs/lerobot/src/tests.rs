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
        ..Default::default()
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

fn image(w: u32, h: u32, seed: u64, noise: bool) -> feelforce_schemas::Image {
    let mut x = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    let data = (0..w * h * 3)
        .map(|i| {
            if noise {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 24) as u8
            } else {
                ((i / 3 % w) as u64 * 4 + seed * 9) as u8
            }
        })
        .collect();
    feelforce_schemas::Image {
        header: feelforce_schemas::Header::new(seed as i64, "cam"),
        encoding: feelforce_schemas::ImageEncoding::Bgr8,
        width: w,
        height: h,
        data,
    }
}

fn video_features() -> Vec<(String, Feature)> {
    let mut f = features();
    f.push(("observation.images.a".into(), Feature::video(32, 24)));
    f.push(("observation.images.b".into(), Feature::video(16, 12)));
    f
}

fn video_episode(len: usize, offset: f32, noise: bool) -> EpisodeFrames {
    let mut ep = episode(len, "t", offset);
    for (key, w, h) in [
        ("observation.images.a", 32, 24),
        ("observation.images.b", 16, 12),
    ] {
        ep.videos.insert(
            key.into(),
            EpisodeVideo::Images(
                (0..len)
                    .map(|i| image(w, h, offset as u64 * 100 + i as u64, noise))
                    .collect(),
            ),
        );
    }
    ep
}

/// Cameras become H.264 files in LeRobot's layout: every episode's frames are in its file from
/// its from_timestamp, the files rotate at the size limit, info.json and stats.json describe
/// them, the card is written; a merged copy (EpisodeVideo::File) has the same frames.
#[test]
fn videos_round_trip_with_rotation_and_card() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("ds");
    let lens = [5, 7, 4];
    let mut w = DatasetWriter::create(&root, 10, Some("franka"), video_features()).unwrap();
    for (k, len) in lens.iter().enumerate() {
        w.add_episode(&video_episode(*len, k as f32, false))
            .unwrap();
    }
    w.finish().unwrap();
    let ds = Dataset::open(&root).unwrap();
    assert_eq!(
        ds.video_keys(),
        ["observation.images.a", "observation.images.b"]
    );
    let mut start = 0;
    for (e, len) in lens.iter().enumerate() {
        for key in ds.video_keys() {
            let span = ds.episodes[e].videos[key];
            assert_eq!((span.chunk, span.file), (0, 0), "one file per camera");
            assert!((span.from_s - start as f64 / 10.0).abs() < 1e-9, "{span:?}");
            assert!(
                (span.to_s - (start + len) as f64 / 10.0).abs() < 1e-9,
                "{span:?}"
            );
            let (path, from) = ds.episode_video(e, key).unwrap();
            assert_eq!(from, start as u64);
            assert!(path.ends_with(format!("videos/{key}/chunk-000/file-000.mp4")));
        }
        start += len;
    }
    for key in ds.video_keys() {
        let (path, _) = ds.episode_video(0, key).unwrap();
        assert_eq!(video::count_frames(&path).unwrap(), 16);
    }
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("meta/info.json")).unwrap())
            .unwrap();
    let a = &info["features"]["observation.images.a"];
    assert_eq!(a["shape"], serde_json::json!([24, 32, 3]));
    assert_eq!(a["info"]["video.codec"], "h264");
    assert_eq!(a["info"]["video.fps"], 10);
    assert_eq!(info["video_path"], VIDEO_PATH);
    assert_eq!(
        ds.stats["observation.images.a"]["mean"]
            .as_array()
            .unwrap()
            .len(),
        3
    );
    assert_eq!(
        ds.stats["observation.images.a"]["count"],
        serde_json::json!([16])
    );
    let card = std::fs::read_to_string(root.join("README.md")).unwrap();
    assert!(
        card.starts_with(
            "---\nlicense: \"apache-2.0\"\ntask_categories:\n- robotics\ntags:\n- \"LeRobot\""
        ),
        "{card}"
    );
    assert!(
        card.contains("`observation.images.a` | video | [24, 32, 3]"),
        "{card}"
    );

    // rotation: every episode in a file of its own
    let rot = dir.path().join("rot");
    let mut w = DatasetWriter::create(&rot, 10, None, video_features())
        .unwrap()
        .with_video_limit_bytes(1);
    for (k, len) in lens.iter().enumerate() {
        w.add_episode(&video_episode(*len, k as f32, false))
            .unwrap();
    }
    w.finish().unwrap();
    let r = Dataset::open(&rot).unwrap();
    for (e, len) in lens.iter().enumerate() {
        let span = r.episodes[e].videos["observation.images.b"];
        assert_eq!((span.file, span.from_s), (e as u64, 0.0));
        let (path, _) = r.episode_video(e, "observation.images.b").unwrap();
        assert_eq!(video::count_frames(&path).unwrap(), *len as u64);
    }

    // merging: the frames are read from the files (decoded, encoded again)
    let merged = dir.path().join("merged");
    let mut w = DatasetWriter::create(&merged, 10, None, video_features()).unwrap();
    for (e, len) in lens.iter().enumerate() {
        let mut ep = episode(*len, "t", e as f32);
        for key in r.video_keys() {
            let (path, from) = r.episode_video(e, key).unwrap();
            ep.videos
                .insert(key.into(), EpisodeVideo::File { path, from });
        }
        w.add_episode(&ep).unwrap();
    }
    w.finish().unwrap();
    let m = Dataset::open(&merged).unwrap();
    let (path, _) = m.episode_video(2, "observation.images.a").unwrap();
    assert_eq!(video::count_frames(&path).unwrap(), 16);
    assert!((m.episodes[2].videos["observation.images.a"].from_s - 1.2).abs() < 1e-9);
}

/// A camera missing in an episode, frames of another size, too few frames, a zero-frame
/// episode and a video file that ends early are errors naming the camera (or file) and the
/// sizes; a writer that failed leaves no dataset.
#[test]
fn odd_videos_are_refused_with_names() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("ds");
    let mut w = DatasetWriter::create(&root, 10, None, video_features()).unwrap();
    let mut ep = video_episode(4, 0.0, false);
    ep.videos.remove("observation.images.b");
    let e = w.add_episode(&ep).unwrap_err().to_string();
    assert!(
        e.contains("episode 0: camera observation.images.b has no frames"),
        "{e}"
    );
    let mut ep = video_episode(4, 0.0, false);
    if let Some(EpisodeVideo::Images(v)) = ep.videos.get_mut("observation.images.a") {
        v[2] = image(40, 30, 1, false);
    }
    let e = w.add_episode(&ep).unwrap_err().to_string();
    assert!(
        e.contains("camera observation.images.a frame 2 is 40x30, the dataset's observation.images.a is 32x24"),
        "{e}"
    );
    let mut ep = video_episode(4, 0.0, false);
    if let Some(EpisodeVideo::Images(v)) = ep.videos.get_mut("observation.images.a") {
        v.pop();
    }
    let e = w.add_episode(&ep).unwrap_err().to_string();
    assert!(
        e.contains("camera observation.images.a has 3 frames, the episode 4"),
        "{e}"
    );
    let e = w
        .add_episode(&video_episode(0, 0.0, false))
        .unwrap_err()
        .to_string();
    assert!(e.contains("has no frames"), "{e}");
    // the refusals wrote nothing: a good episode still goes in
    w.add_episode(&video_episode(3, 0.0, false)).unwrap();
    w.finish().unwrap();
    let ds = Dataset::open(&root).unwrap();
    assert_eq!(ds.episodes.len(), 1);
    let (path, _) = ds.episode_video(0, "observation.images.a").unwrap();
    assert_eq!(video::count_frames(&path).unwrap(), 3);

    // a source video shorter than the episode: an error naming the file, nothing left
    let other = dir.path().join("short");
    let mut w = DatasetWriter::create(&other, 10, None, video_features()).unwrap();
    let mut ep = episode(5, "t", 0.0);
    for key in ["observation.images.a", "observation.images.b"] {
        ep.videos.insert(
            key.into(),
            EpisodeVideo::File {
                path: ds.episode_video(0, key).unwrap().0,
                from: 0,
            },
        );
    }
    let e = w.add_episode(&ep).unwrap_err().to_string();
    assert!(
        e.contains("file-000.mp4") && e.contains("ends at frame 3"),
        "{e}"
    );
    let e = w
        .add_episode(&video_episode(3, 0.0, false))
        .unwrap_err()
        .to_string();
    assert!(e.contains("nothing more is written"), "{e}");
    drop(w);
    assert!(!other.exists() && !dir.path().join(".short.partial").exists());

    // odd sizes are refused up front (yuv420p)
    let mut f = features();
    f.push(("observation.images.odd".into(), Feature::video(33, 24)));
    let e = DatasetWriter::create(&dir.path().join("odd"), 10, None, f)
        .unwrap_err()
        .to_string();
    assert!(e.contains("observation.images.odd: 33x24 frames"), "{e}");
}

/// A full disk while a video is written (the child's files limited by RLIMIT_FSIZE, writes
/// fail with EFBIG): the error names the video file, and no dataset or staging folder is left.
#[test]
fn a_full_disk_mid_video_is_an_error_naming_the_file() {
    if let Ok(root) = std::env::var("FF_TEST_FULL_ROOT") {
        // SAFETY: setrlimit and signal with valid arguments, before any other thread writes
        unsafe {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            let lim = libc::rlimit {
                rlim_cur: 150_000,
                rlim_max: 150_000,
            };
            libc::setrlimit(libc::RLIMIT_FSIZE, &lim);
        }
        let r = (|| -> Result<()> {
            let mut w =
                DatasetWriter::create(std::path::Path::new(&root), 10, None, video_features())?;
            w.add_episode(&video_episode(600, 1.0, true))?;
            w.finish()?;
            Ok(())
        })();
        match r {
            Ok(()) => println!("RESULT ok"),
            Err(e) => println!("RESULT error: {e}"),
        }
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("ds");
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "tests::a_full_disk_mid_video_is_an_error_naming_the_file",
            "--exact",
            "--test-threads=1",
            "--nocapture",
        ])
        .env("FF_TEST_FULL_ROOT", &root)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find_map(|l| l.find("RESULT").map(|i| &l[i..]))
        .unwrap_or_else(|| panic!("no result: {text} {}", String::from_utf8_lossy(&out.stderr)));
    assert!(
        line.contains("videos/observation.images.a/chunk-000/file-000.mp4")
            && line.contains("is the disk full?"),
        "{line}"
    );
    assert!(!root.exists() && !dir.path().join(".ds.partial").exists());
}
