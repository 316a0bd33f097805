use super::*;

const SEC: i64 = 1_000_000_000;

fn cfg(dir: &Path, episodes: u32) -> Config {
    Config::parse_from([
        "x",
        "--out",
        dir.to_str().unwrap(),
        "--task",
        "pick bread",
        "--episodes",
        &episodes.to_string(),
        "--episode-s",
        "2",
        "--reset-s",
        "1",
        "--countdown-s",
        "2",
        "--speak",
        "off",
    ])
}

fn controls(a: &[Action]) -> Vec<(EpisodeCommand, u32)> {
    a.iter()
        .filter_map(|a| match a {
            Action::Control(c) => Some((c.command, c.episode)),
            _ => None,
        })
        .collect()
}

/// Runs the session's clock from `from` to `to` in 10 ms steps; every action.
fn run(s: &mut Session, from: i64, to: i64) -> Vec<(i64, Action)> {
    let mut out = Vec::new();
    let mut t = from;
    while t <= to {
        out.extend(s.tick(t).into_iter().map(|a| (t, a)));
        t += SEC / 100;
    }
    out
}

fn report(ep: u32, status: &str, start: i64, end: i64) -> EpisodeReport {
    let mut inputs = BTreeMap::new();
    inputs.insert(
        "camera_1".into(),
        InputTally {
            received: 60,
            missing: 0,
            dropped: 0,
        },
    );
    EpisodeReport {
        header: Header::new(end, "recorder"),
        episode: ep,
        path: String::new(),
        status: status.into(),
        start_ns: start,
        end_ns: end,
        inputs,
    }
}

#[test]
fn a_timed_session_counts_down_records_resets_and_ends() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = Session::new(&cfg(dir.path(), 2), 0.0).unwrap();
    let acts = run(&mut s, 0, 12 * SEC);
    // the baseline is re-taken at each countdown's start, before its episode starts
    let rezero: Vec<i64> = acts
        .iter()
        .filter(|(_, a)| *a == Action::Rezero)
        .map(|(t, _)| *t)
        .collect();
    let ctl: Vec<(i64, EpisodeCommand, u32)> = acts
        .iter()
        .filter_map(|(t, a)| match a {
            Action::Control(c) => Some((*t, c.command, c.episode)),
            _ => None,
        })
        .collect();
    // countdown 2 s, episode 2 s, reset 1 s, countdown 2 s, episode 2 s, reset 1 s, end
    assert_eq!(rezero, [0, 5 * SEC]);
    assert_eq!(
        ctl,
        [
            (2 * SEC, EpisodeCommand::Start, 0),
            (4 * SEC, EpisodeCommand::Stop, 0),
            (7 * SEC, EpisodeCommand::Start, 1),
            (9 * SEC, EpisodeCommand::Stop, 1),
            (10 * SEC, EpisodeCommand::End, 2),
        ]
    );
    // a cue each second of the countdown
    let cues: Vec<(i64, String)> = acts
        .iter()
        .filter_map(|(t, a)| match a {
            Action::Say(s) if *t < 2 * SEC => Some((*t, s.clone())),
            _ => None,
        })
        .collect();
    assert_eq!(cues.len(), 2, "{cues:?}");
    assert_eq!(cues[1], (SEC, "1".into()));
    // the start names the file in the folder
    let start = acts
        .iter()
        .find_map(|(_, a)| match a {
            Action::Control(c) if c.command == EpisodeCommand::Start => Some(c.clone()),
            _ => None,
        })
        .unwrap();
    assert_eq!(Path::new(&start.path), s.out().join("pick_bread_0000.mcap"));
    assert!(!start.from_start);
    // the recorder's reports fill the rows; its end finishes the session
    let lines = s.report(&report(0, "recorded", 2 * SEC, 4 * SEC), 0);
    assert!(
        matches!(&lines[..], [Action::Line(l)] if l.contains("camera_1 60") && l.contains("2.0 s")),
        "{lines:?}"
    );
    let end = s.recorder_gone(12 * SEC);
    assert!(end.contains(&Action::Stop));
    assert!(s.is_done());
    s.save(1.0).unwrap();
    let file = SessionFile::load(s.out()).unwrap();
    let rows = &file.sessions[0].episodes;
    assert_eq!(
        rows.iter()
            .map(|e| (e.file.as_str(), e.status.as_str()))
            .collect::<Vec<_>>(),
        [
            ("pick_bread_0000.mcap", "kept"),
            ("pick_bread_0001.mcap", "kept")
        ]
    );
    assert_eq!(rows[0].ended_by, Some(EndedBy::Time));
    assert_eq!(rows[0].received["camera_1"], 60);
    assert_eq!(file.sessions[0].finished_unix_s, Some(1.0));
}

#[test]
fn rerecord_fail_and_quit_do_what_the_operator_says() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = Session::new(&cfg(dir.path(), 2), 0.0).unwrap();
    run(&mut s, 0, 4 * SEC + SEC / 2); // episode 0 recorded (stopped at 4 s), in its reset
    // re-record during the reset: episode 0's file is discarded, the index is taken again
    let a = s.key(Key::Rerecord, 4 * SEC + SEC / 2);
    assert_eq!(controls(&a), [(EpisodeCommand::Discard, 0)]);
    let acts = run(&mut s, 4 * SEC + 6 * SEC / 10, 7 * SEC + SEC / 2);
    assert!(acts.iter().any(
        |(_, a)| matches!(a, Action::Control(c) if c.command == EpisodeCommand::Start && c.episode == 0)
    ));
    // next during the recording stops it early; fail in the reset marks it
    let a = s.key(Key::Next, 8 * SEC);
    assert_eq!(controls(&a), [(EpisodeCommand::Stop, 0)]);
    let a = s.key(Key::Fail, 8 * SEC + SEC / 10);
    assert!(
        matches!(&a[0], Action::Control(c) if c.command == EpisodeCommand::Mark && c.mark == "failed")
    );
    // a failed episode does not count: two more are needed; quit during the next one keeps it
    let a = s.key(Key::Next, 8 * SEC + 2 * SEC / 10); // skip the rest of the reset
    assert!(a.contains(&Action::Rezero));
    run(&mut s, 8 * SEC + 3 * SEC / 10, 10 * SEC + 5 * SEC / 10);
    let a = s.key(Key::Quit, 11 * SEC);
    assert_eq!(
        controls(&a),
        [(EpisodeCommand::Stop, 1), (EpisodeCommand::End, 2)]
    );
    s.recorder_gone(11 * SEC + SEC / 10);
    let rows = s.episodes();
    assert_eq!(
        rows.iter()
            .map(|e| (e.index, e.status.as_str(), e.ended_by))
            .collect::<Vec<_>>(),
        [
            (0, "discarded", Some(EndedBy::Time)),
            (0, "failed", Some(EndedBy::Key)),
            (1, "kept", Some(EndedBy::Quit)),
        ]
    );
    s.save(2.0).unwrap();
    assert_eq!(
        SessionFile::load(s.out()).unwrap().kept_files(s.out()),
        [s.out().join("pick_bread_0001.mcap")],
        "preprocessing takes the kept episodes, not the failed or discarded ones"
    );
}

#[test]
fn a_session_without_countdown_begins_with_the_streams() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = cfg(dir.path(), 1);
    c.countdown_s = 0.0;
    c.episode_s = 0.0;
    let mut s = Session::new(&c, 0.0).unwrap();
    let a = s.tick(0);
    let start = a
        .iter()
        .find_map(|a| match a {
            Action::Control(c) => Some(c.clone()),
            _ => None,
        })
        .unwrap();
    assert!(start.from_start);
    assert!(
        !a.contains(&Action::Rezero),
        "the glove's first frames are the baseline"
    );
    assert_eq!(s.next_due(), None, "no time limit");
    // the dataflow stops: the episode is kept
    s.force(12.0, "raw_norm");
    s.force(30.0, "raw_norm");
    s.hand("camera_1", true);
    s.hand("camera_1", false);
    s.hand("camera_2", false);
    let a = s.stop(5 * SEC);
    assert_eq!(controls(&a), [(EpisodeCommand::Stop, 0)]);
    assert_eq!(s.episodes()[0].status, "kept");
    assert_eq!(s.episodes()[0].peak_force, Some(30.0));
    assert_eq!(s.episodes()[0].ended_by, Some(EndedBy::Stop));
    assert_eq!(s.episodes()[0].hand_frames["camera_1"], [2, 1]);
    assert_eq!(s.episodes()[0].hand_in_both(), Some(false));
    assert!(Session::line(&s.episodes()[0]).contains("NOT seen in both cameras"));
}

/// A serial foot pedal (here a pseudo-terminal) sends `s` then `q`: the countdown is skipped
/// and the session quits, as from the keyboard.
#[test]
fn a_pedal_s_bytes_are_keys() {
    use feelforce_node::{Ctx, Next, Node, NodeDef};
    let dir = tempfile::tempdir().unwrap();
    let mut pedal = feelforce_anyskin::emulator::Pty::open(&dir.path().join("pedal")).unwrap();
    let mut c = cfg(dir.path(), 3);
    c.countdown_s = 60.0;
    c.pedal = Some(pedal.slave().to_owned());
    c.pedal_baud = 12345;
    let e = crate::node::SessionNode::build(c.clone())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("FF_SESSION_PEDAL_BAUD=12345"), "{e}");
    c.pedal_baud = 9600;
    let mut node = crate::node::SessionNode::build(c).unwrap();
    let mut sent = Vec::new();
    let step = |node: &mut crate::node::SessionNode, sent: &mut Vec<EpisodeCommand>, t: i64| {
        let mut ctx = Ctx::new(t);
        let next = node.produce(&mut ctx).unwrap();
        for (id, m) in ctx.take() {
            if id == "control" {
                let c: EpisodeControl = m.decode("control").unwrap();
                sent.push(c.command);
            }
        }
        next
    };
    step(&mut node, &mut sent, 0);
    pedal.write_all(b"s").unwrap();
    let t0 = std::time::Instant::now();
    while !sent.contains(&EpisodeCommand::Start) {
        assert!(
            t0.elapsed().as_secs() < 10,
            "the pedal's s did not start the episode"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
        step(&mut node, &mut sent, SEC);
    }
    pedal.write_all(b"q").unwrap();
    let t0 = std::time::Instant::now();
    while !sent.contains(&EpisodeCommand::End) {
        assert!(
            t0.elapsed().as_secs() < 10,
            "the pedal's q did not end the session"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
        step(&mut node, &mut sent, 2 * SEC);
    }
    assert_eq!(
        sent,
        [
            EpisodeCommand::Start,
            EpisodeCommand::Stop,
            EpisodeCommand::End
        ]
    );
    assert!(
        matches!(step(&mut node, &mut sent, 6 * SEC), Next::Done),
        "done 3 s after the end without a recorder"
    );
}

#[test]
fn numbering_and_the_summary_go_on_across_sessions_in_one_folder() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("pick_bread_0007.mcap"), b"").unwrap();
    let mut s = Session::new(&cfg(dir.path(), 1), 0.0).unwrap();
    s.save(0.5).unwrap();
    let mut s2 = Session::new(&cfg(dir.path(), 1), 1.0).unwrap();
    let a = run(&mut s2, 0, 2 * SEC);
    assert!(
        a.iter()
            .any(|(_, a)| matches!(a, Action::Control(c) if c.episode == 8))
    );
    s2.save(1.5).unwrap();
    assert_eq!(SessionFile::load(dir.path()).unwrap().sessions.len(), 2);
}

#[test]
fn bad_settings_and_a_bad_summary_are_errors_that_name_them() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = cfg(dir.path(), 1);
    c.reset_s = f64::NAN;
    let e = Session::new(&c, 0.0).err().unwrap().to_string();
    assert!(e.contains("FF_SESSION_RESET_S"), "{e}");
    let mut c = cfg(dir.path(), 0);
    c.episodes = 0;
    let e = Session::new(&c, 0.0).err().unwrap().to_string();
    assert!(e.contains("FF_SESSION_EPISODES"), "{e}");
    std::fs::write(dir.path().join(SESSION_FILE), "sessions: 7\n").unwrap();
    let e = Session::new(&cfg(dir.path(), 1), 0.0)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("session.yml") && e.contains("not a session summary"),
        "{e}"
    );
    let mut c = cfg(dir.path(), 1);
    c.calibration = Some(dir.path().join("nope.yml"));
    std::fs::remove_file(dir.path().join(SESSION_FILE)).unwrap();
    let e = Session::new(&c, 0.0).err().unwrap().to_string();
    assert!(
        e.contains("FF_SESSION_CALIBRATION") && e.contains("nope.yml"),
        "{e}"
    );
}

#[test]
fn spoken_cues_asked_for_without_espeak_are_an_error_that_says_how() {
    use feelforce_node::NodeDef;
    let dir = tempfile::tempdir().unwrap();
    let mut c = cfg(dir.path(), 1);
    c.speak = Speak::On;
    let on_path = std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join("espeak-ng").is_file()));
    match crate::node::SessionNode::build(c) {
        Ok(_) => assert!(
            on_path,
            "espeak-ng is not installed, yet FF_SESSION_SPEAK=on built"
        ),
        Err(e) => {
            assert!(!on_path);
            let e = e.to_string();
            assert!(
                e.contains("FF_SESSION_SPEAK=on") && e.contains("apt-get install espeak-ng"),
                "{e}"
            );
        }
    }
}

#[test]
fn keys_from_bytes_arrows_included() {
    let mut p = KeyParser::default();
    assert_eq!(
        p.push(b"s r\x1b[Cxf\x1b[Dpq"),
        [
            Key::Next,
            Key::Next,
            Key::Rerecord,
            Key::Next,
            Key::Fail,
            Key::Rerecord,
            Key::Pause,
            Key::Quit
        ]
    );
    // an escape sequence split across reads
    assert!(p.push(b"\x1b[").is_empty());
    assert_eq!(p.push(b"C"), [Key::Next]);
    assert_eq!(Key::parse("rerecord"), Some(Key::Rerecord));
    assert_eq!(Key::parse("explode"), None);
}

/// [`Config::validate`] refuses every value out of range, naming its variable, before the
/// session folder is created.
#[test]
fn every_setting_out_of_range_is_an_error_naming_its_variable() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never-created");
    for (set, var) in [
        (
            (|c: &mut Config| c.task = " ".into()) as fn(&mut Config),
            "FF_SESSION_TASK",
        ),
        (|c: &mut Config| c.episodes = 0, "FF_SESSION_EPISODES=0"),
        (
            |c: &mut Config| c.episode_s = -1.0,
            "FF_SESSION_EPISODE_S=-1",
        ),
        (
            |c: &mut Config| c.reset_s = f64::NAN,
            "FF_SESSION_RESET_S=NaN",
        ),
        (
            |c: &mut Config| c.countdown_s = 1e300,
            "FF_SESSION_COUNTDOWN_S",
        ),
        (
            |c: &mut Config| c.pedal_baud = 1234,
            "FF_SESSION_PEDAL_BAUD=1234",
        ),
    ] {
        let mut c = cfg(&out, 1);
        set(&mut c);
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains(var), "{e}");
        let e = Session::new(&c, 0.0).err().unwrap().to_string();
        assert!(e.contains(var), "{e}");
        assert!(!out.exists(), "checked before the folder is made");
    }
    assert!(cfg(&out, 1).validate().is_ok());
}
