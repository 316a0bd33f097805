//! A stalled recorder does not hold up the e-stop (issue #24): `dataflows/deploy-sim.yml` as
//! shipped (edited as types: a small constant policy, the operator's e-stop on a pty, paths into
//! a temp dir) runs under dora while its recorder is stopped with SIGSTOP. While it is stopped, a
//! key on the e-stop's terminal latches the sink's e-stop within half a second. (The shipped
//! file's recorder inputs are `backpressure`, which keeps the lockstep's messages on dora's
//! reliable path; the simulator then waits for the stopped recorder: see docs/reliability.md.)
//! Resumed, the recorder writes a readable file with the e-stop in it and the arm still.

use std::io::{BufRead, BufReader, Write};
use std::process::Stdio;
use std::time::{Duration, Instant};

use feelforce_anyskin::emulator::Pty;
use feelforce_graph::{Dataflow, InputDecl, NodeDecl, Registry};
use feelforce_schemas::{ControllerEvent, ControllerEventKind, RobotState};
use feelforce_tests::{decode_all, pids_with_env, read_recording, signal};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

type Lines = std::sync::mpsc::Receiver<(Instant, String)>;

/// One deploy-sim at a time: two on 2 cores would time each other's e-stop.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// `dataflows/deploy-sim.yml` with a constant policy and the e-stop on a pty (its `recorder`
/// input wired to the recorder's report when `watch_recorder`), started under dora: the
/// process, its output lines, the pty, the recording's path.
fn start(
    dir: tempfile::TempDir,
    watch_recorder: bool,
) -> (
    feelforce_tests::Flow,
    std::process::Child,
    Lines,
    Pty,
    std::path::PathBuf,
) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let registry = feelforce_nodes::Nodes;
    let specs = |n: &str| registry.spec(n);
    let mut flow = Dataflow::load(&root.join("dataflows/deploy-sim.yml")).unwrap();
    flow.resolve_paths(&specs);
    let onnx = dir.path().join("policy.onnx");
    // always toward a point below home, the gripper open
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let target = Isometry3::from_parts(Translation3::new(0.45, 0.0, 0.3), down);
    feelforce_tests::constant_policy(&onnx, &target, 2, -0.95, 0.0);
    let rec = dir.path().join("deploy-sim.mcap");
    let rec_s = rec.display().to_string();
    flow.set_env("policy", "FF_POLICY_MODEL", onnx.display().to_string())
        .unwrap();
    flow.set_env("recorder", "FF_RECORDER_PATH", &rec_s)
        .unwrap();
    flow.set_env("sim", "FF_SIM_DURATION_S", "8").unwrap();
    flow.set_env(
        "sim",
        "FF_SIM_OUTCOME_FILE",
        dir.path().join("outcome.json").display().to_string(),
    )
    .unwrap();
    let pty = Pty::open(&dir.path().join("estop-tty")).unwrap();
    flow.nodes.push(
        NodeDecl::new("estop", "ff-estop", &["estop"])
            .with_env("FF_ESTOP_TERMINAL", pty.slave().display().to_string()),
    );
    flow.set_input("arm", "estop", InputDecl::Short("estop/estop".into()))
        .unwrap();
    flow.set_input("estop", "watch", InputDecl::Short("arm/event".into()))
        .unwrap();
    if watch_recorder {
        flow.set_input(
            "estop",
            "recorder",
            InputDecl::Short("recorder/report".into()),
        )
        .unwrap();
    }
    // this build's binaries, saved as flow.yml in the folder
    let flow = feelforce_tests::Flow::from_dataflow(dir, flow);

    let mut child = feelforce_tests::dora()
        .arg("run")
        .arg(&flow.yaml)
        .args(["--stop-after", "120s"])
        .current_dir(flow.path(""))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("dora run");
    // dora's output (the nodes' logs), each line with the instant it was read
    let (tx, rx) = std::sync::mpsc::channel::<(Instant, String)>();
    for stream in [
        Box::new(child.stdout.take().unwrap()) as Box<dyn std::io::Read + Send>,
        Box::new(child.stderr.take().unwrap()),
    ] {
        let tx = tx.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stream).lines().map_while(Result::ok) {
                let _ = tx.send((Instant::now(), line));
            }
        });
    }
    drop(tx);
    (flow, child, rx, pty, rec)
}

/// Collects lines until one contains `what` (or `until`): when it was read.
fn wait_for(
    rx: &Lines,
    what: &str,
    until: Instant,
    lines: &mut Vec<(Instant, String)>,
) -> Option<Instant> {
    loop {
        if let Some((t, _)) = lines.iter().find(|(_, l)| l.contains(what)) {
            return Some(*t);
        }
        let left = until.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left.min(Duration::from_millis(100))) {
            Ok(l) => lines.push(l),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) if Instant::now() < until => {}
            Err(_) => return None,
        }
    }
}

fn all(lines: &[(Instant, String)]) -> String {
    lines
        .iter()
        .map(|(_, l)| l.as_str())
        .collect::<Vec<_>>()
        .join("\n")
}

/// The recorder's pid, once it runs.
fn recorder_pid(rec: &std::path::Path) -> i32 {
    let rec_s = rec.display().to_string();
    let t = Instant::now();
    loop {
        if let Some(&p) = pids_with_env("FF_RECORDER_PATH", &rec_s).first() {
            return p;
        }
        assert!(t.elapsed() < Duration::from_secs(30), "no recorder process");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn a_stalled_recorder_holds_up_neither_the_estop_nor_the_simulator() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (_flow, mut child, rx, pty, rec) = start(tempfile::tempdir().unwrap(), false);
    let mut lines: Vec<(Instant, String)> = Vec::new();
    // the e-stop armed, the recorder running: stop it
    wait_for(
        &rx,
        "e-stop armed",
        Instant::now() + Duration::from_secs(60),
        &mut lines,
    )
    .unwrap_or_else(|| panic!("ff-estop did not start:\n{}", all(&lines)));
    let recorder = recorder_pid(&rec);
    std::thread::sleep(Duration::from_millis(1500));
    signal(recorder, libc::SIGSTOP);
    let stopped_at = Instant::now();
    std::thread::sleep(Duration::from_millis(1000));
    // the key, while the recorder is stopped
    let pressed = Instant::now();
    pty.try_clone_master().unwrap().write_all(b" ").unwrap();
    let latched = wait_for(
        &rx,
        "e-stop: arm and gripper stopped",
        pressed + Duration::from_secs(5),
        &mut lines,
    );
    let resumed_at = Instant::now();
    signal(recorder, libc::SIGCONT);
    // the trial runs on to its end
    let over = wait_for(
        &rx,
        "the trial is over",
        Instant::now() + Duration::from_secs(90),
        &mut lines,
    );
    let status = child.wait().expect("dora run");
    while let Ok(l) = rx.recv_timeout(Duration::from_secs(2)) {
        lines.push(l);
    }
    let log = all(&lines);
    let latched = latched.unwrap_or_else(|| panic!("the sink never latched the e-stop:\n{log}"));
    assert!(
        latched.duration_since(pressed) < Duration::from_millis(500),
        "the e-stop took {:?} with the recorder stopped:\n{log}",
        latched.duration_since(pressed)
    );
    eprintln!(
        "e-stop latched {:?} after the key, the recorder stopped for {:?}",
        latched.duration_since(pressed),
        resumed_at.duration_since(stopped_at)
    );
    over.unwrap_or_else(|| panic!("the simulator did not finish its trial:\n{log}"));
    assert!(
        stopped_at < latched && latched < resumed_at,
        "the e-stop latched while the recorder was stopped"
    );
    assert!(status.success(), "{log}");

    // the recording: readable, the e-stop in it, the arm still after it, drops counted
    let (channels, problems) = read_recording(&rec);
    assert!(problems.is_empty(), "{problems:?}");
    let events: Vec<ControllerEvent> = decode_all(&channels["arm_events"]);
    assert!(
        events.iter().any(|e| e.event == ControllerEventKind::EStop),
        "{events:?}"
    );
    let states: Vec<RobotState> = decode_all(&channels["robot_state"]);
    assert!(states.len() > 100, "{} states", states.len());
    let last = states.len() - 1;
    let tail = &states[last.saturating_sub(50)..];
    let moved = (tail[tail.len() - 1].base_from_ee.translation.vector
        - tail[0].base_from_ee.translation.vector)
        .norm();
    assert!(moved < 0.005, "the arm moved {moved} m after the e-stop");
}

/// A recorder that dies (SIGKILL: nothing closes its file) trips the e-stop through its
/// `report` (deploy.yml's wiring): the sink latches its stop, naming the recorder; the file it
/// left reads back up to its last sync. A recorder that ends normally (the trial's end, `kept`)
/// trips nothing: the first test's run, where `recorder` is not wired, and this one's reason.
#[test]
fn a_recorder_that_dies_trips_the_estop() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (_flow, mut child, rx, _pty, rec) = start(tempfile::tempdir().unwrap(), true);
    let mut lines: Vec<(Instant, String)> = Vec::new();
    wait_for(
        &rx,
        "e-stop armed",
        Instant::now() + Duration::from_secs(60),
        &mut lines,
    )
    .unwrap_or_else(|| panic!("ff-estop did not start:\n{}", all(&lines)));
    let recorder = recorder_pid(&rec);
    // past its first sync (2 s of log time)
    std::thread::sleep(Duration::from_millis(3000));
    signal(recorder, libc::SIGKILL);
    let killed = Instant::now();
    let latched = wait_for(
        &rx,
        "e-stop: arm and gripper stopped",
        killed + Duration::from_secs(10),
        &mut lines,
    );
    let _ = child.wait();
    while let Ok(l) = rx.recv_timeout(Duration::from_secs(2)) {
        lines.push(l);
    }
    let log = all(&lines);
    let latched = latched.unwrap_or_else(|| panic!("the sink never latched the e-stop:\n{log}"));
    assert!(
        log.contains("the recorder ended without closing"),
        "the e-stop's reason:\n{log}"
    );
    eprintln!(
        "e-stop latched {:?} after the recorder was killed",
        latched.duration_since(killed)
    );
    // the file it left: readable, cut short (no footer), with what came before the kill
    let (channels, problems) = read_recording(&rec);
    assert!(
        problems
            .iter()
            .any(|p| p.what.contains("without a footer") || p.what.contains("cut short")),
        "{problems:?}"
    );
    let states: Vec<RobotState> = decode_all(&channels["robot_state"]);
    assert!(states.len() > 20, "{} states before the kill", states.len());
}
