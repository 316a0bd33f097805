//! `feelforce collect` as a person uses it: in a terminal (a pseudo-terminal here), on the
//! shipped file-sourced collection graph (two looped videos, the emulated AnySkin board through
//! its own pty), keys typed as the cues come: three episodes recorded, one re-recorded, one
//! marked failed, quit during the last. The files, their metadata, the summary, and the frames
//! at the episodes' boundaries are checked against the sources' sequence numbers.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use feelforce_session::{EndedBy, SessionFile};
use feelforce_tests::{metadata_records, node_bin, read_recording, seqs};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_owned()
}

/// What the program printed so far, collected by a thread.
struct Screen {
    text: Arc<Mutex<String>>,
}

impl Screen {
    fn new(mut master: std::fs::File) -> Self {
        let text = Arc::new(Mutex::new(String::new()));
        let t = text.clone();
        std::thread::spawn(move || {
            // the master is non-blocking, and reads fail (EIO) while no one holds the slave:
            // poll it until the program's side, once there, is gone
            let mut buf = [0u8; 4096];
            let mut seen = false;
            loop {
                match master.read(&mut buf) {
                    Ok(0) => break,
                    Ok(n) => {
                        seen = true;
                        t.lock()
                            .unwrap()
                            .push_str(&String::from_utf8_lossy(&buf[..n]));
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock || !seen => {
                        std::thread::sleep(Duration::from_millis(10))
                    }
                    Err(_) => break,
                }
            }
        });
        Screen { text }
    }

    fn count(&self, what: &str) -> usize {
        self.text.lock().unwrap().matches(what).count()
    }

    /// Waits until `what` has been printed `n` times.
    fn wait_for(&self, what: &str, n: usize, timeout_s: u64) {
        let t0 = Instant::now();
        while self.count(what) < n {
            assert!(
                t0.elapsed() < Duration::from_secs(timeout_s),
                "waited {timeout_s} s for {what:?} x{n}; the screen:\n{}",
                self.text.lock().unwrap()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

#[test]
fn a_session_in_a_terminal_records_rerecords_marks_and_quits() {
    let root = repo();
    let data = root.join("examples/data");
    if !data.join("cam_1.avi").exists() || !data.join("cam_2.avi").exists() {
        let out = std::process::Command::new(node_bin("feelforce"))
            .args(["example-data", "--out"])
            .arg(data.join("demo.mcap"))
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", feelforce_tests::text(&out));
    }
    std::fs::create_dir_all(root.join("dataflows/out")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("session");
    let calibration = dir.path().join("cameras.yml");
    std::fs::copy(
        root.join("examples/calibration/two_cameras.yml"),
        &calibration,
    )
    .unwrap();

    // a raw pty (the emulator's), its slave the program's terminal
    let mut pty = feelforce_anyskin::emulator::Pty::open(&dir.path().join("tty")).unwrap();
    let slave = pty.slave().to_owned();
    let screen = Screen::new(pty.try_clone_master().unwrap());
    let tty = || {
        std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&slave)
            .unwrap()
    };
    let mut cmd = std::process::Command::new(node_bin("feelforce"));
    feelforce_tests::strip_cargo_env(&mut cmd);
    cmd.args([
        "collect",
        "--dataflow",
        "dataflows/collect-human-files.yml",
        "--episodes",
        "2",
        "--episode-s",
        "1.5",
        "--reset-s",
        "3",
        "--countdown-s",
        "1",
        "--task",
        "pick",
        "--quiet",
        "--timeout-s",
        "300",
        "--out",
    ])
    .arg(&out)
    .arg("--calibration")
    .arg(&calibration)
    .current_dir(&root)
    .stdin(tty())
    .stdout(tty())
    .stderr(tty());
    // its own session, as a terminal's job: the test's signals do not reach it
    // SAFETY: setsid is async-signal-safe.
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(|| {
            libc::setsid();
            Ok(())
        });
    }
    let mut child = cmd.spawn().unwrap();
    let mut key = |k: &[u8]| pty.write_all(k).unwrap();

    // episode 0: recorded by time; re-recorded from its reset
    screen.wait_for("Go: episode 1", 1, 120);
    // the live page: both cameras, a frame of each, the session's lines
    screen.wait_for("live view: http://127.0.0.1:", 1, 10);
    let url = {
        let t = screen.text.lock().unwrap();
        let at = t.find("live view: ").unwrap() + "live view: ".len();
        t[at..].split_whitespace().next().unwrap().to_owned()
    };
    let get = |path: &str| -> (String, Vec<u8>) {
        let base = url.split('?').next().unwrap().trim_end_matches('/');
        let query = url.split_once('?').unwrap().1;
        let r = ureq::get(&format!("{base}{path}?{query}")).call().unwrap();
        let kind = r.content_type().to_owned();
        let mut body = Vec::new();
        r.into_reader().read_to_end(&mut body).unwrap();
        (kind, body)
    };
    let t0 = Instant::now();
    loop {
        let (kind, body) = get("/state.json");
        assert_eq!(kind, "application/json");
        let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
        // the session's line comes on its own input, maybe after the cameras
        let going = v["status"].as_array().is_some_and(|lines| {
            lines
                .iter()
                .any(|l| l.as_str().is_some_and(|l| l.contains("Go: episode 1")))
        });
        if v["cameras"].as_array().is_some_and(|c| c.len() == 2)
            && !v["force"].as_array().unwrap().is_empty()
            && going
        {
            break;
        }
        assert!(
            t0.elapsed().as_secs() < 10,
            "the live page has not both cameras, the force and the session's start: {v}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    for cam in ["camera_1", "camera_2"] {
        let (head, body) = get(&format!("/frame/{cam}.jpg"));
        assert!(
            head.contains("image/jpeg") && body.starts_with(&[0xff, 0xd8]),
            "{cam}: {head}"
        );
    }
    screen.wait_for("episode 0000 recorded", 1, 30);
    key(b"r");
    screen.wait_for("Discarded", 1, 10);
    // the re-take: marked failed in its reset
    screen.wait_for("Go: episode 1", 2, 30);
    screen.wait_for("episode 0000 recorded", 2, 30);
    key(b"f");
    screen.wait_for("Marked failed", 1, 10);
    // a failed episode does not count: the next is still "episode 1"; quit during it
    screen.wait_for("Go: episode 1", 3, 30);
    std::thread::sleep(Duration::from_millis(800));
    key(b"q");
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "feelforce collect did not end after q; the screen:\n{}",
            screen.text.lock().unwrap()
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    std::thread::sleep(Duration::from_millis(200));
    let shown = screen.text.lock().unwrap().clone();
    assert!(status.success(), "{status}; the screen:\n{shown}");
    // the glove re-took its baseline at each of the three countdowns (hand off the object)
    let log = {
        let at = shown.find("dora's log: ").unwrap() + "dora's log: ".len();
        shown[at..].split(')').next().unwrap().trim().to_owned()
    };
    let log = std::fs::read_to_string(&log).unwrap_or_else(|e| panic!("{log}: {e}"));
    assert_eq!(
        log.matches("re-zeroing the force baseline").count(),
        3,
        "the glove's rezero per countdown"
    );
    // each episode's line and the summary table were printed
    assert!(shown.contains("1 kept, 1 failed, 1 discarded"), "{shown}");
    assert!(shown.contains("glove rejected 0 · peak force"), "{shown}");
    assert!(
        !root
            .join("dataflows")
            .read_dir()
            .unwrap()
            .flatten()
            .any(|e| e.file_name().to_string_lossy().contains(".session-")),
        "the session's copy of the dataflow is removed"
    );

    // session.yml: the three takes, in order
    let file = SessionFile::load(&out).unwrap();
    assert_eq!(file.sessions.len(), 1);
    let s = &file.sessions[0];
    assert!(s.finished_unix_s.is_some());
    assert_eq!(s.task, "pick");
    let rows: Vec<(u32, &str, Option<EndedBy>)> = s
        .episodes
        .iter()
        .map(|e| (e.index, e.status.as_str(), e.ended_by))
        .collect();
    assert_eq!(
        rows,
        [
            (0, "discarded", Some(EndedBy::Time)),
            (0, "failed", Some(EndedBy::Time)),
            (1, "kept", Some(EndedBy::Quit)),
        ]
    );
    let mut files: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".mcap"))
        .collect();
    files.sort();
    assert_eq!(files, ["pick_0000.mcap", "pick_0001.mcap"]);
    assert_eq!(file.kept_files(&out), [out.join("pick_0001.mcap")]);

    let hash = s
        .calibration_sha256
        .clone()
        .expect("the calibration's hash");
    for (e, marks) in [(&s.episodes[1], "failed"), (&s.episodes[2], "")] {
        let path = out.join(&e.file);
        let md = metadata_records(&path);
        let ep = &md["feelforce.episode"];
        assert_eq!(ep["task"], "pick");
        assert_eq!(ep["episode"], e.index.to_string());
        assert_eq!(ep["marks"], marks);
        assert_eq!(ep["calibration_sha256"], hash);
        let (start, end): (i64, i64) = (
            ep["start_ns"].parse().unwrap(),
            ep["end_ns"].parse().unwrap(),
        );
        let (rec, problems) = read_recording(&path);
        assert!(problems.is_empty(), "{}: {problems:?}", path.display());
        // no frame lost inside the episode or at its boundaries: consecutive sequence numbers
        // from the first frame captured at its start to the last before its stop
        for cam in ["camera_1", "camera_2", "glove"] {
            let s = seqs(&rec[cam]);
            assert!(
                s.windows(2).all(|w| w[1] == w[0] + 1),
                "{}: {cam}: a gap in {s:?}",
                e.file
            );
            assert_eq!(md["feelforce.recorder"][&format!("{cam}.missing")], "0");
            let stamps: Vec<i64> = rec[cam]
                .iter()
                .map(|m| {
                    let (_, meta) = feelforce_mcap::codec::decode(cam, &m.data).unwrap();
                    match meta["stamp_ns"] {
                        feelforce_schemas::MetaValue::Int(t) => t,
                        _ => panic!("no stamp"),
                    }
                })
                .collect();
            let period_ns = if cam == "glove" {
                5_000_000
            } else {
                33_333_333
            };
            // every message captured inside the bounds; the first within a period (and
            // scheduling slack) of the start, the last of the stop
            let slack = 150_000_000;
            let outside: Vec<i64> = stamps
                .iter()
                .filter(|t| !(start..end).contains(*t))
                .map(|t| if *t < start { t - start } else { t - end })
                .collect();
            assert!(
                outside.is_empty(),
                "{}: {cam}: {} of {} captured outside the episode (ns from its bounds: {outside:?})",
                e.file,
                outside.len(),
                stamps.len()
            );
            assert!(
                stamps[0] - start < period_ns + slack,
                "{}: {cam}: starts {} ms late",
                e.file,
                (stamps[0] - start) / 1_000_000
            );
            assert!(
                end - stamps.last().unwrap() < period_ns + slack,
                "{}: {cam}: ends {} ms early",
                e.file,
                (end - stamps.last().unwrap()) / 1_000_000
            );
            assert_eq!(
                e.received[cam] as usize,
                s.len(),
                "{}: session.yml's count",
                e.file
            );
            assert_eq!(e.missing[cam], 0);
        }
        // about 30 frames a second for the episode's length
        let n = rec["camera_1"].len();
        let expect = e.duration_s * 30.0;
        assert!(
            (n as f64 - expect).abs() <= 0.25 * expect + 2.0,
            "{}: {n} frames for {} s",
            e.file,
            e.duration_s
        );
        assert!(
            e.peak_force.is_some() && e.glove_rejected == Some(0),
            "{e:?}"
        );
    }
    // the re-take ran its full length; the last was cut by the quit
    assert!(
        (s.episodes[1].duration_s - 1.5).abs() < 0.2,
        "{:?}",
        s.episodes[1]
    );
    assert!(s.episodes[2].duration_s < 1.5, "{:?}", s.episodes[2]);
}
