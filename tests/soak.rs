//! A soak with faults (issue #24, point 7), the CI variant: `dataflows/deploy-sim.yml` as
//! shipped (edited as types: a constant policy that pulls the arm toward a point outside the
//! workspace box, dora's `restart_policy: on-failure` on the policy, paths into a temp dir) runs
//! under dora for `FF_SOAK_S` simulated seconds (40 by default; docs/reliability.md has the
//! 10-minute run) while faults are injected on a schedule: the recorder stopped (SIGSTOP) and
//! resumed, the policy killed (SIGKILL: dora restarts it; the simulator sends its unanswered
//! clock tick again), the policy stopped and resumed, the triangulator stopped (no object points:
//! the policy refuses to act on stale points, the sink's watchdog stops the arm); a cycle of
//! them every 30 s. Checked: the trial reaches its end; the
//! arm never leaves the box; while the policy is stopped the arm does not move; the recording
//! holds every message the recorder counted, with nothing dropped.

use std::io::{BufRead, BufReader};
use std::process::Stdio;
use std::time::{Duration, Instant};

use feelforce_graph::{Dataflow, Registry};
use feelforce_schemas::RobotState;
use feelforce_tests::{decode_all, metadata_records, pids_with_env, read_recording, signal};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// The one process of this test with `key=value` in its environment (waits up to 30 s).
fn one_pid(key: &str, value: &str) -> i32 {
    let t = Instant::now();
    loop {
        let pids = pids_with_env(key, value);
        // the policy's command line is its binary: a shell around it would share its env
        if let Some(p) = pids.iter().copied().find(|p| {
            std::fs::read_link(format!("/proc/{p}/exe"))
                .is_ok_and(|e| e.to_string_lossy().contains("ff-"))
        }) {
            return p;
        }
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "no process with {key}={value}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

/// The process running `binary` in the folder `cwd` (dora starts nodes in the dataflow's).
fn pid_in(binary: &str, cwd: &std::path::Path) -> i32 {
    let t = Instant::now();
    let cwd = cwd.canonicalize().unwrap();
    loop {
        for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
            let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
                continue;
            };
            let exe = std::fs::read_link(e.path().join("exe")).ok();
            let dir = std::fs::read_link(e.path().join("cwd")).ok();
            if exe.is_some_and(|x| x.file_name().is_some_and(|n| n == binary))
                && dir.is_some_and(|d| d == cwd)
            {
                return pid;
            }
        }
        assert!(t.elapsed() < Duration::from_secs(30), "no {binary} process");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn deploy_sim_survives_stalls_and_a_killed_policy_within_its_limits() {
    let soak_s: f64 = std::env::var("FF_SOAK_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(40.0);
    let dir = tempfile::tempdir().unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let registry = feelforce_nodes::Nodes;
    let specs = |n: &str| registry.spec(n);
    let mut flow = Dataflow::load(&root.join("dataflows/deploy-sim.yml")).unwrap();
    flow.resolve_paths(&specs);
    // The stalls are timed on the wall clock and the limits read the simulator's: the
    // simulator must run near real time, so no cameras are rendered and the scene points are
    // the simulator's projected ones (as `feelforce eval --oracle-perception`), triangulated
    // by the shipped triangulator (the node the perception stall stops)
    let tracker = flow.remove_node("tracker").unwrap();
    assert_eq!(tracker.binary(), Some("ff-point-tracker"));
    flow.set_env("sim", "FF_SIM_CAMERA_HZ", "0").unwrap();
    flow.set_input(
        "triangulator",
        "scene",
        feelforce_graph::InputDecl::Long {
            source: "sim/scene_keypoints".into(),
            queue_size: Some(4),
            queue_policy: Some("drop_oldest".into()),
            extra: Default::default(),
        },
    )
    .unwrap();
    // toward a point outside the box (beyond x 0.75, below z 0.01): the sink must clamp
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let outside = Isometry3::from_parts(Translation3::new(0.95, 0.1, -0.2), down);
    let onnx = dir.path().join("policy.onnx");
    feelforce_tests::constant_policy(&onnx, &outside, 2, -0.95, 0.0);
    let rec = dir.path().join("soak.mcap");
    let rec_s = rec.display().to_string();
    let onnx_s = onnx.display().to_string();
    flow.set_env("policy", "FF_POLICY_MODEL", &onnx_s).unwrap();
    flow.set_env("recorder", "FF_RECORDER_PATH", &rec_s)
        .unwrap();
    flow.set_env("sim", "FF_SIM_DURATION_S", soak_s.to_string())
        .unwrap();
    flow.set_env(
        "sim",
        "FF_SIM_OUTCOME_FILE",
        dir.path().join("outcome.json").display().to_string(),
    )
    .unwrap();
    let policy = flow
        .nodes
        .iter_mut()
        .find(|n| n.id == "policy")
        .expect("deploy-sim.yml has a policy");
    policy
        .extra
        .insert("restart_policy".into(), "on-failure".into());
    // dora doubles the delay at each restart: capped, so the tenth kill is restarted as fast
    policy
        .extra
        .insert("restart_delay".into(), serde_yaml::Value::from(0.2));
    policy
        .extra
        .insert("max_restart_delay".into(), serde_yaml::Value::from(1.0));
    let (lo, hi) = {
        let arm = flow.nodes.iter().find(|n| n.id == "arm").unwrap();
        let v = |k: &str| -> Vec<f64> {
            arm.env[k]
                .as_str()
                .unwrap()
                .split(',')
                .map(|x| x.parse().unwrap())
                .collect()
        };
        (v("FF_SINK_WORKSPACE_MIN"), v("FF_SINK_WORKSPACE_MAX"))
    };
    let flow = feelforce_tests::Flow::from_dataflow(dir, flow);

    let mut child = feelforce_tests::dora()
        .arg("run")
        .arg(&flow.yaml)
        .args(["--stop-after", &format!("{}s", soak_s as u64 * 3 + 120)])
        .current_dir(flow.path(""))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("dora run");
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    for stream in [
        Box::new(child.stdout.take().unwrap()) as Box<dyn std::io::Read + Send>,
        Box::new(child.stderr.take().unwrap()),
    ] {
        let tx = tx.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stream).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
    }
    drop(tx);

    // the schedule, a cycle of faults every 30 s from the recorder's start (one in the CI
    // variant's 40 s): recorder stopped 4-6 s, policy killed at 10 s, stopped 20-23 s
    let recorder = one_pid("FF_RECORDER_PATH", &rec_s);
    let triangulator = pid_in("ff-triangulator", &flow.path(""));
    let t0 = Instant::now();
    let sleep_until = |t: Instant| std::thread::sleep(t.saturating_duration_since(Instant::now()));
    let mut pauses = Vec::new();
    let mut blind = Vec::new();
    let mut cycles = 0;
    while cycles == 0 || t0.elapsed().as_secs_f64() + 30.0 < soak_s {
        let c0 = t0 + Duration::from_secs(30 * cycles);
        let at = |s: f64| c0 + Duration::from_secs_f64(s);
        sleep_until(at(4.0));
        signal(recorder, libc::SIGSTOP);
        sleep_until(at(6.0));
        signal(recorder, libc::SIGCONT);
        sleep_until(at(10.0));
        let first_policy = one_pid("FF_POLICY_MODEL", &onnx_s);
        signal(first_policy, libc::SIGKILL);
        // restarted by dora
        let t = Instant::now();
        let second_policy = loop {
            let p = one_pid("FF_POLICY_MODEL", &onnx_s);
            if p != first_policy {
                break p;
            }
            assert!(
                t.elapsed() < Duration::from_secs(30),
                "dora did not restart the policy"
            );
            std::thread::sleep(Duration::from_millis(100));
        };
        sleep_until(at(20.0));
        signal(second_policy, libc::SIGSTOP);
        let paused_unix = unix_ns();
        sleep_until(at(23.0));
        let resumed_unix = unix_ns();
        signal(second_policy, libc::SIGCONT);
        pauses.push((paused_unix, resumed_unix));
        // perception stalls: no object points, so the policy refuses to act (its points are
        // older than FF_POLICY_MAX_POINTS_AGE_S, 2 s) and the sink's watchdog (1 s) stops the arm
        sleep_until(at(24.0));
        signal(triangulator, libc::SIGSTOP);
        blind.push(unix_ns());
        sleep_until(at(28.5));
        signal(triangulator, libc::SIGCONT);
        cycles += 1;
    }

    let status = child.wait().expect("dora run");
    let mut log = Vec::new();
    while let Ok(l) = rx.recv_timeout(Duration::from_secs(2)) {
        log.push(l);
    }
    let log = log.join("\n");
    assert!(
        log.contains("the trial is over"),
        "the simulator did not reach the trial's end:\n{log}"
    );
    assert!(
        log.contains("sent again"),
        "the simulator never re-sent its clock tick after the policy was killed:\n{log}"
    );
    // the policy's SIGKILL is a node failure in dora's account of the run
    eprintln!("dora run: {status}");

    let (channels, problems) = read_recording(&rec);
    assert!(problems.is_empty(), "{problems:?}");
    let states: Vec<RobotState> = decode_all(&channels["robot_state"]);
    assert!(
        states.len() as f64 > soak_s * 50.0,
        "{} states in {soak_s} s",
        states.len()
    );
    // never outside the box (5 mm for the physics' tracking)
    for s in &states {
        let p = s.base_from_ee.translation.vector;
        for k in 0..3 {
            assert!(
                p[k] >= lo[k] - 0.005 && p[k] <= hi[k] + 0.005,
                "the arm left the box: {p:?} at {}",
                s.header.stamp_ns
            );
        }
    }
    // while the policy was stopped (its commands stopped), the arm stood still: the
    // simulator waited for its answer (lockstep); what was received in that window (by log
    // time, after 0.5 s for what was under way) is one pose
    for (paused_unix, resumed_unix) in &pauses {
        let held: Vec<Vector3<f64>> = channels["robot_state"]
            .iter()
            .zip(&states)
            .filter(|(m, _)| m.log_time > paused_unix + 500_000_000 && m.log_time < *resumed_unix)
            .map(|(_, s)| s.base_from_ee.translation.vector)
            .collect();
        if let (Some(a), Some(b)) = (held.first(), held.last()) {
            assert!(
                (a - b).norm() < 0.001,
                "the arm moved {} m while the policy was stopped",
                (a - b).norm()
            );
        }
    }
    // each perception stall ended in the watchdog's stop, within the points' age limit and the
    // watchdog's time (3 s, 1.5 s for the simulator's pace)
    let events: Vec<feelforce_schemas::ControllerEvent> = decode_all(&channels["arm_events"]);
    for t in &blind {
        let stop = channels["arm_events"]
            .iter()
            .zip(&events)
            .find(|(m, e)| {
                m.log_time > *t && e.event == feelforce_schemas::ControllerEventKind::Watchdog
            })
            .map(|(m, _)| m.log_time);
        let Some(stop) = stop else {
            panic!("no watchdog stop after the triangulator stopped at {t}")
        };
        let after = (stop - t) as f64 / 1e9;
        assert!(
            after < 4.5,
            "the watchdog stopped the arm {after} s after the points stopped"
        );
        eprintln!("points stopped: the watchdog stopped the arm {after:.2} s later");
    }
    // it was pulled to the box's faces it aims past
    let last = states.last().unwrap().base_from_ee.translation.vector;
    assert!(last.x > hi[0] - 0.05 && last.z < lo[2] + 0.05, "{last:?}");
    // every message the recorder counted is in the file, nothing dropped or missing
    let md = metadata_records(&rec);
    let counters = &md["feelforce.recorder"];
    assert_eq!(counters["final"], "true");
    // (per input: its Foxglove views on `foxglove/...` channels are not inputs)
    for (topic, msgs) in channels.iter().filter(|(t, _)| !t.starts_with("foxglove/")) {
        assert_eq!(
            counters[&format!("{topic}.received")],
            msgs.len().to_string(),
            "{topic}"
        );
        assert_eq!(counters[&format!("{topic}.dropped")], "0", "{topic}");
    }
    eprintln!(
        "soak of {soak_s} s: {cycles} fault cycles, {} states, recorder counters {counters:?}",
        states.len()
    );
}
