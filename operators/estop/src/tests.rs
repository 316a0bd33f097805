use std::io::Write;
use std::time::{Duration, Instant};

use feelforce_anyskin::emulator::Pty;

use super::*;

fn cfg(args: &[&str]) -> Config {
    Config::parse_from(std::iter::once("ff-estop").chain(args.iter().copied()))
}

/// Runs `produce` at 10 ms steps of a simulated clock until `estop` goes out (or 5 s of
/// wall time): the graph time it went out.
fn until_sent(n: &mut EStopNode, from_ns: i64) -> Option<i64> {
    let t0 = Instant::now();
    let mut now = from_ns;
    while t0.elapsed() < Duration::from_secs(5) {
        let mut ctx = Ctx::new(now);
        n.produce(&mut ctx).unwrap();
        if ctx.take().iter().any(|(id, _)| id.as_ref() == "estop") {
            return Some(now);
        }
        std::thread::sleep(Duration::from_millis(5));
        now += 10_000_000;
    }
    None
}

/// A key on the operator's terminal (a pty here) trips it: `estop` goes out, then again every
/// FF_ESTOP_REPEAT_MS, latched; the terminal was told it is armed.
#[test]
fn a_key_on_the_terminal_trips_it_and_it_stays_tripped() {
    let dir = std::env::temp_dir().join(format!("ff-estop-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let pty = Pty::open(&dir.join("tty")).unwrap();
    let mut n = EStopNode::build(cfg(&[
        "--terminal",
        pty.slave().to_str().unwrap(),
        "--repeat-ms",
        "100",
    ]))
    .unwrap();
    n.declared_inputs(&[]).unwrap();
    // armed, not pressed: nothing for 200 ms
    for k in 0..20 {
        let mut ctx = Ctx::new(k * 10_000_000);
        n.produce(&mut ctx).unwrap();
        assert!(ctx.take().is_empty());
    }
    assert!(n.tripped().is_none());
    let mut master = pty.try_clone_master().unwrap();
    master.write_all(b" ").unwrap();
    let at = until_sent(&mut n, 200_000_000).expect("tripped by a key");
    assert!(
        n.tripped().unwrap().contains("terminal"),
        "{:?}",
        n.tripped()
    );
    // repeats: at +100 ms of graph time, not before
    let mut ctx = Ctx::new(at + 50_000_000);
    n.produce(&mut ctx).unwrap();
    assert!(ctx.take().is_empty());
    let mut ctx = Ctx::new(at + 100_000_000);
    n.produce(&mut ctx).unwrap();
    let sent = ctx.take();
    assert_eq!(sent.len(), 1);
    assert_eq!(sent[0].0.as_ref(), "estop");
    let mut said = Vec::new();
    std::thread::sleep(Duration::from_millis(50));
    let mut buf = [0u8; 512];
    while let Ok(k) = std::io::Read::read(&mut master, &mut buf) {
        if k == 0 {
            break;
        }
        said.extend_from_slice(&buf[..k]);
    }
    let said = String::from_utf8_lossy(&said);
    assert!(
        said.contains("e-stop armed") && said.contains("E-STOP"),
        "{said}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Fail-safe: the button's device going away (the pty's other side closed: an unplugged
/// adapter) trips it; a message on `trigger` trips it; nothing to trip it is an error; a
/// missing device is an error naming the variable.
#[test]
fn a_button_that_goes_away_trips_it_and_bad_settings_are_errors() {
    let dir = std::env::temp_dir().join(format!("ff-estop-test2-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let pty = Pty::open(&dir.join("button")).unwrap();
    let mut n = EStopNode::build(cfg(&["--button", pty.slave().to_str().unwrap()])).unwrap();
    n.declared_inputs(&[]).unwrap();
    let mut ctx = Ctx::new(0);
    n.produce(&mut ctx).unwrap();
    assert!(ctx.take().is_empty());
    drop(pty);
    until_sent(&mut n, 10_000_000).expect("tripped by the unplugged button");
    assert!(
        n.tripped().unwrap().contains("went away"),
        "{:?}",
        n.tripped()
    );

    let mut n = EStopNode::build(cfg(&[])).unwrap();
    let e = n.declared_inputs(&[]).unwrap_err().to_string();
    assert!(
        e.contains("FF_ESTOP_TERMINAL") && e.contains("trigger"),
        "{e}"
    );
    n.declared_inputs(&["trigger".into()]).unwrap();
    let mut ctx = Ctx::new(5);
    let msg = Message::tick(5);
    n.on_input(&mut ctx, "trigger", &msg).unwrap();
    assert_eq!(ctx.take().len(), 1);
    assert!(n.tripped().unwrap().contains("trigger"));

    let e = EStopNode::build(cfg(&["--button", "/dev/no-such-button"]))
        .err()
        .expect("missing device")
        .to_string();
    assert!(
        e.contains("FF_ESTOP_BUTTON") && e.contains("/dev/no-such-button"),
        "{e}"
    );
    let e = EStopNode::build(cfg(&["--button", "/dev/null", "--button-baud", "1234"]))
        .err()
        .expect("bad baud")
        .to_string();
    assert!(e.contains("1234"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// [`Config::validate`] refuses every value out of range, naming its variable, before a
/// device is opened.
#[test]
fn every_setting_out_of_range_is_an_error_naming_its_variable() {
    for (flag, value, var) in [
        ("--repeat-ms", "0", "FF_ESTOP_REPEAT_MS"),
        ("--repeat-ms", "10000", "FF_ESTOP_REPEAT_MS"),
        ("--button-baud", "1234", "FF_ESTOP_BUTTON_BAUD"),
    ] {
        let c = cfg(&[
            "--button",
            "/dev/no-such-button",
            &format!("{flag}={value}"),
        ]);
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains(&format!("{var}={value}")), "{e}");
        let e = EStopNode::build(c).err().unwrap().to_string();
        assert!(
            e.contains(var) && !e.contains("no-such"),
            "checked first: {e}"
        );
    }
    assert!(cfg(&[]).validate().is_ok());
}

fn report(status: &str) -> Message {
    let r = EpisodeReport {
        header: Header::new(0, "recorder"),
        episode: 0,
        path: "out/deploy.mcap".into(),
        status: status.into(),
        start_ns: 0,
        end_ns: 0,
        inputs: Default::default(),
    };
    Message::encode("recorder", &r, 0).unwrap()
}

/// The recorder's `report`: closing after `kept` (the file closed) is the run's end, closing
/// without it (the recorder failed or was killed) trips the stop, naming the file.
#[test]
fn a_recorder_that_ends_without_closing_its_file_trips_it() {
    let build = || {
        let mut n = EStopNode::build(cfg(&[])).unwrap();
        n.declared_inputs(&["trigger".into(), "recorder".into()])
            .unwrap();
        n
    };
    let mut n = build();
    let mut ctx = Ctx::new(0);
    n.on_input(&mut ctx, "recorder", &report("recording"))
        .unwrap();
    n.on_input(&mut ctx, "recorder", &report("kept")).unwrap();
    n.on_input_closed(&mut ctx, "recorder").unwrap();
    assert!(n.tripped().is_none(), "{:?}", n.tripped());
    assert!(ctx.take().is_empty());

    let mut n = build();
    let mut ctx = Ctx::new(0);
    n.on_input(&mut ctx, "recorder", &report("recording"))
        .unwrap();
    n.on_input_closed(&mut ctx, "recorder").unwrap();
    let why = n.tripped().expect("tripped").to_owned();
    assert!(
        why.contains("recorder") && why.contains("out/deploy.mcap"),
        "{why}"
    );
    assert!(ctx.take().iter().any(|(id, _)| id.as_ref() == "estop"));
}
