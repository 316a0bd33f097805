//! The simulator's whole loop, reduced for CI (the full table is `feelforce demo --demos 30
//! --trials 15 --steps 2000`, see README): `feelforce demo` on the chips task with 4 synthetic
//! human demos, both cameras rendered (collect-sim.yml through dora), preprocessing through
//! the shipped preprocess.yml (the hand detector, the point tracker, through dora), FTF, the
//! binary-gripper baseline and FTF on robot-teleoperation demos trained briefly, 2 seeded
//! trials each plus the hold-down disturbance, deployed through deploy-sim.yml (rendered
//! cameras, the point tracker); the table is printed and written, a plot per trial. `feelforce
//! eval` again gives the same results.csv, byte for byte; an edited copy of deploy-sim.yml (a
//! tighter arm step, an extra recorder) changes what eval runs, a misspelled variable is an
//! error; the shipped deploy-sim.yml then runs in-process and through dora (`--runner dora`,
//! nodes as separate processes, the simulator in lockstep with the policy): the same outcomes
//! and motion, the policy on the 10 Hz simulated clock, with oracle perception and as shipped
//! (slower than real time; there the tracker is not in the lockstep, so under dora the first
//! action comes later and the motion is compared from it).

use std::process::Command;

use feelforce_graph::{Dataflow, Registry};
use feelforce_lerobot::Dataset;
use feelforce_schemas::ArrowMessage;
use feelforce_tests::{node_bin, read_recording, text};

#[test]
fn demo_runs_the_whole_loop_and_the_policy_deploys_in_the_dataflow() {
    // FF_KEEP_TEST_DIR=1 keeps the folder to look at (its path is printed)
    let dir = tempfile::Builder::new()
        .disable_cleanup(std::env::var_os("FF_KEEP_TEST_DIR").is_some())
        .tempdir()
        .unwrap();
    eprintln!("test folder {}", dir.path().display());
    let out = dir.path().join("demo");
    let run = Command::new(node_bin("feelforce"))
        .args(["demo", "--out"])
        .arg(&out)
        .args([
            "--tasks", "chips", "--demos", "4", "--steps", "120", "--trials", "2",
        ])
        .args([
            "--methods",
            "ftf,binary_gripper,ftf_robot",
            "--disturb",
            "hold",
        ])
        .output()
        .expect("feelforce");
    let t = text(&run);
    assert!(run.status.success(), "{t}");
    for stage in ["[1/4]", "[2/4]", "[3/4]", "[4/4]"] {
        assert!(t.contains(stage), "stage {stage} missing:\n{t}");
    }
    // the stages' wall times, printed and kept
    assert!(t.contains("| stage | wall s | share |"), "{t}");
    let timings: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("timings.json")).unwrap()).unwrap();
    let stages = timings["stages"].as_array().unwrap();
    assert_eq!(stages.len(), 4, "{timings}");
    let sum: f64 = stages.iter().map(|s| s["wall_s"].as_f64().unwrap()).sum();
    let total = timings["total_s"].as_f64().unwrap();
    assert!(
        stages.iter().all(|s| s["wall_s"].as_f64().unwrap() > 0.0) && (sum - total).abs() < 1.0,
        "{timings}"
    );
    // the real perception measured against the simulator's truth, per task
    let perception: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("perception-vs-truth/chips.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(perception["demos"], 4, "{perception}");
    assert!(
        perception["hand"]["found"].as_f64().unwrap() > 0.0
            && perception["scene"]["found"].as_f64().unwrap() > 0.0,
        "{perception}"
    );
    // demos and dataset
    let demos = out.join("demos/chips");
    assert_eq!(
        std::fs::read_dir(&demos)
            .unwrap()
            .flatten()
            .filter(|e| e.path().extension().is_some_and(|x| x == "mcap"))
            .count(),
        4
    );
    let (channels, problems) = read_recording(&demos.join("chips_0001.mcap"));
    assert!(problems.is_empty(), "{problems:?}");
    for topic in ["hand_keypoints", "scene_keypoints", "glove", "force"] {
        assert!(
            channels.get(topic).is_some_and(|m| m.len() > 50),
            "{topic} in the demo: {:?}",
            channels.keys().collect::<Vec<_>>()
        );
    }
    let ds = Dataset::open(&out.join("datasets/chips")).unwrap();
    assert_eq!(ds.info.total_episodes, 4);
    assert!(ds.info.total_frames > 4 * 60, "{}", ds.info.total_frames);
    // the table: both methods, the disturbance row, the overall row
    for needle in [
        "| Task | FTF | Binary gripper | FTF (robot demos) |",
        "| Place bag of chips on plate |",
        "(disturbance: hold)",
        "| **Overall** (undisturbed) |",
    ] {
        assert!(t.contains(needle), "{needle:?} not in:\n{t}");
    }
    let eval = out.join("policies/eval");
    let csv = std::fs::read_to_string(eval.join("results.csv")).unwrap();
    // 3 methods x (2 trials + 2 disturbed trials)
    assert_eq!(csv.lines().count(), 1 + 12, "{csv}");
    let plots = std::fs::read_dir(eval.join("plots")).unwrap().count();
    assert_eq!(plots, 12);
    // the robot-teleoperation dataset went through the same writer
    let robot = Dataset::open(&out.join("datasets/chips_robot")).unwrap();
    assert_eq!(robot.info.total_episodes, 4);
    // seeded: the same trials again give the same results
    let again = Command::new(node_bin("feelforce"))
        .arg("eval")
        .arg(out.join("policies"))
        .arg("--scene")
        .arg(out.join("demos"))
        .args([
            "--trials",
            "2",
            "--disturb",
            "hold",
            "--no-plots",
            "--keep-trials",
            "--out",
        ])
        .arg(dir.path().join("again"))
        .output()
        .unwrap();
    assert!(again.status.success(), "{}", text(&again));
    let csv2 = std::fs::read_to_string(dir.path().join("again/results.csv")).unwrap();
    // deterministic: the same dataflow and seeds give the same results, byte for byte
    assert_eq!(csv, csv2);

    // a user's edit of deploy-sim.yml changes what eval runs: a tighter step limit on the arm
    // and an extra recorder node (the file edited as types, its paths made absolute first)
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let registry = feelforce_nodes::Nodes;
    let specs = |n: &str| registry.spec(n);
    let mut flow = Dataflow::load(&root.join("dataflows/deploy-sim.yml")).unwrap();
    flow.resolve_paths(&specs);
    flow.set_env("arm", "FF_SINK_MAX_STEP_M", "0.002").unwrap();
    let mut forces = flow.node("recorder").unwrap().clone();
    forces.id = "forces".into();
    forces.inputs.retain(|k, _| k == "force");
    forces.env.insert(
        "FF_RECORDER_PATH".into(),
        serde_yaml::Value::String("forces.mcap".into()),
    );
    flow.nodes.push(forces);
    let edited = dir.path().join("edited.yml");
    flow.save(&edited).unwrap();
    let ftf = out.join("policies/chips/ftf");
    let eval = |flow: &std::path::Path, out_dir: &str, extra: &[&str]| {
        Command::new(node_bin("feelforce"))
            .arg("eval")
            .arg(&ftf)
            .args(["--tasks", "chips", "--no-plots", "--keep-trials"])
            .arg("--scene")
            .arg(out.join("demos"))
            .arg("--dataflow")
            .arg(flow)
            .args(extra)
            .arg("--out")
            .arg(dir.path().join(out_dir))
            .output()
            .unwrap()
    };
    let run = eval(&edited, "edited", &["--trials", "2"]);
    assert!(run.status.success(), "{}", text(&run));
    let limited = |c: &str| -> u64 {
        c.lines()
            .skip(1)
            .filter(|l| l.contains(",ftf,") && l.split(',').nth(1) == Some(""))
            .map(|l| l.rsplit(',').next().unwrap().parse::<u64>().unwrap())
            .sum()
    };
    let edited_csv = std::fs::read_to_string(dir.path().join("edited/results.csv")).unwrap();
    assert!(
        limited(&edited_csv) > limited(&csv) + 10,
        "a 2 mm step limit clamps many more targets:\n{edited_csv}\nvs\n{csv}"
    );
    let (channels, problems) =
        read_recording(&dir.path().join("edited/trials/chips_ftf_1000/forces.mcap"));
    assert!(problems.is_empty(), "{problems:?}");
    assert!(
        channels["force"].len() > 1000,
        "{}",
        channels["force"].len()
    );
    // a misspelled variable is an error naming the file, the node and the key
    flow.set_env("arm", "FF_SINK_MAX_STEPM", "0.01").unwrap();
    flow.save(&edited).unwrap();
    let run = eval(&edited, "typo", &["--trials", "2"]);
    assert!(!run.status.success());
    let t = text(&run);
    assert!(
        t.contains("edited.yml") && t.contains("`arm`") && t.contains("env.FF_SINK_MAX_STEPM"),
        "{t}"
    );

    // The two runners: the shipped file in this process and through dora (nodes as
    // processes, the simulator in lockstep with the policy) give the same outcomes and the
    // same motion on the same seeds (until the hand first closes, see below), and the policy
    // steps every 100 ms of simulated time in both: with oracle perception (no cameras, the
    // simulator's projected points) to the millimetre, and as shipped (both cameras rendered,
    // slower than real time, the point tracker on them) within a camera frame's lag.
    let shipped = root.join("dataflows/deploy-sim.yml");
    let short = ["--trials", "2", "--duration-s", "4", "--oracle-perception"];
    let run = eval(&shipped, "inproc", &short);
    assert!(run.status.success(), "{}", text(&run));
    let run = eval(
        &shipped,
        "dora",
        &[&short[..], &["--runner", "dora"]].concat(),
    );
    assert!(run.status.success(), "{}", text(&run));
    let cams = ["--trials", "1", "--duration-s", "4"];
    let run = eval(&shipped, "inproc_cams", &cams);
    assert!(run.status.success(), "{}", text(&run));
    let run = eval(
        &shipped,
        "dora_cams",
        &[&cams[..], &["--runner", "dora"]].concat(),
    );
    assert!(run.status.success(), "{}", text(&run));
    let outcomes = |name: &str| -> Vec<String> {
        std::fs::read_to_string(dir.path().join(name).join("results.csv"))
            .unwrap()
            .lines()
            .skip(1)
            // task, disturbance, method, seed, outcome
            .map(|l| l.split(',').take(5).collect::<Vec<_>>().join(","))
            .collect()
    };
    let inproc = outcomes("inproc");
    assert_eq!(inproc.len(), 2);
    assert_eq!(outcomes("dora"), inproc, "dora vs in-process outcomes");
    assert_eq!(
        outcomes("dora_cams"),
        outcomes("inproc_cams"),
        "dora with cameras and the tracker"
    );
    // (t_s, opening, TCP height) of every simulator tick
    let trace = |name: &str, seed: u64| -> Vec<[f64; 3]> {
        let path = dir
            .path()
            .join(format!("{name}/trials/chips_ftf_{seed}/trace.csv"));
        std::fs::read_to_string(&path)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| {
                let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
                [v[0], v[3], v[4]]
            })
            .collect()
    };
    // The gripper-state bug on the simulator's backend (issue #20): after each grasp decision
    // of the policy the force controller squeezes with move commands, the simulator reports
    // the hand open, and the policy's next steps see it closed (its own command). In recording
    // order (in-process: deterministic), in the 15 s trials of the shipped file (the 4 s ones
    // end while the first grasp holds the policy).
    let (mut seen_closed, mut robot_said_open) = (0, 0);
    for seed in [1000, 1001] {
        let path = dir
            .path()
            .join(format!("again/trials/chips_ftf_{seed}/deploy-sim.mcap"));
        let bytes = std::fs::read(&path).unwrap();
        // the policy's decisions so far; a step's chunk (recorded after its decision) carries
        // what it saw, the decision of the step before
        let mut decisions: Vec<bool> = Vec::new();
        for item in feelforce_mcap::LogReader::new(&bytes).unwrap() {
            let feelforce_mcap::ReadItem::Message(m) = item else {
                panic!("{}: damaged", path.display())
            };
            if m.channel.message_encoding != feelforce_mcap::codec::MESSAGE_ENCODING {
                continue; // the Foxglove view of the same messages
            }
            let (data, meta) = feelforce_mcap::codec::decode(&m.channel.topic, &m.data).unwrap();
            match m.channel.topic.as_str() {
                "decision" => {
                    let g = feelforce_schemas::GripperCommand::from_arrow(data.as_ref(), &meta)
                        .unwrap();
                    decisions.push(g.action == feelforce_schemas::GripperAction::Grasp);
                }
                "chunk" if decisions.len() >= 2 && decisions[decisions.len() - 2] => {
                    let observed = match meta.get("ff.gripper_observed") {
                        Some(feelforce_schemas::MetaValue::Float(g)) => *g,
                        other => panic!("a chunk without ff.gripper_observed: {other:?}"),
                    };
                    assert_eq!(observed, 1.0, "the policy saw its grasp as open");
                    seen_closed += 1;
                }
                "robot_state" if decisions.last() == Some(&true) => {
                    let s =
                        feelforce_schemas::RobotState::from_arrow(data.as_ref(), &meta).unwrap();
                    robot_said_open += usize::from(!s.gripper_closed);
                }
                _ => {}
            }
        }
    }
    assert!(
        seen_closed > 0 && robot_said_open > 0,
        "no grasp to look at: {seen_closed} steps, {robot_said_open} states"
    );
    // the policy's targets: their stamps (simulated ns from the first robot state) are the
    // clock ticks that stepped it
    let steps = |name: &str, seed: u64| -> Vec<i64> {
        let path = dir
            .path()
            .join(format!("{name}/trials/chips_ftf_{seed}/deploy-sim.mcap"));
        let (channels, problems) = read_recording(&path);
        assert!(problems.is_empty(), "{problems:?}");
        let t0 = feelforce_tests::decode_all::<feelforce_schemas::RobotState>(
            &channels["robot_state"][..1],
        )[0]
        .header
        .stamp_ns;
        // the clock tick each target answers (ff.answers_ns); its own stamp is that of the
        // robot state it started from: at the tick, or a 10 ms step before it under dora
        channels["ee_pose"]
            .iter()
            .map(|m| {
                let (array, meta) =
                    feelforce_mcap::codec::decode(&m.channel.topic, &m.data).expect("decode");
                let pose = feelforce_schemas::EePose::from_arrow(array.as_ref(), &meta)
                    .expect("a pose");
                let Some(feelforce_schemas::MetaValue::Int(tick)) =
                    meta.get(feelforce_schemas::meta::keys::ANSWERS_NS)
                else {
                    panic!("{name}: a target without ff.answers_ns: {meta:?}");
                };
                let age = tick - pose.header.stamp_ns;
                assert!(
                    (0..=50_000_000).contains(&age),
                    "{name} {seed}: a target answering the tick at {tick} from a state {age} ns older"
                );
                tick - t0
            })
            .collect()
    };
    // Foxglove's view of a trial (issue #22), decoded without feelforce code: the arm's and
    // the target's transforms, the cameras' poses and calibration (sim-calibration.yml), the
    // robot and object points and the predicted tracks in 3D, force, gripper and the force
    // controller's events as plots and log lines.
    let fox = feelforce_tests::foxglove_topics(
        &dir.path()
            .join("again/trials/chips_ftf_1000/deploy-sim.mcap"),
    );
    let (channels, _) = read_recording(
        &dir.path()
            .join("again/trials/chips_ftf_1000/deploy-sim.mcap"),
    );
    let tf = &fox["foxglove/tf"];
    assert_eq!(tf["schema"], "foxglove.FrameTransform");
    assert_eq!(tf["children"], serde_json::json!(["ee", "ee_pose"]));
    let tf_static = &fox["foxglove/tf_static"];
    assert_eq!(
        tf_static["children"],
        serde_json::json!(["camera_1", "camera_2"])
    );
    assert_eq!(tf_static["count"], 2);
    for (topic, schema, arrow) in [
        ("foxglove/ee_pose/pose", "foxglove.PoseInFrame", "ee_pose"),
        (
            "foxglove/robot_state/points",
            "foxglove.SceneUpdate",
            "robot_state",
        ),
        (
            "foxglove/object_points/points",
            "foxglove.SceneUpdate",
            "object_points",
        ),
        ("foxglove/chunk/tracks", "foxglove.SceneUpdate", "chunk"),
        (
            "foxglove/robot_state/plot",
            "feelforce.robot_state",
            "robot_state",
        ),
        ("foxglove/force/plot", "feelforce.force", "force"),
        (
            "foxglove/gripper/plot",
            "feelforce.gripper_command",
            "gripper",
        ),
        ("foxglove/force_events/log", "foxglove.Log", "force_events"),
    ] {
        let t = fox
            .get(topic)
            .unwrap_or_else(|| panic!("{topic} missing: {:?}", fox.keys()));
        assert_eq!(t["schema"], schema, "{topic}");
        assert_eq!(
            t["count"].as_u64().unwrap() as usize,
            channels[arrow].len(),
            "{topic}"
        );
    }
    assert!(
        fox["foxglove/object_points/points"]["primitives"]
            .as_u64()
            .unwrap()
            > 0
    );
    for cam in ["camera_1", "camera_2"] {
        assert_eq!(fox[&format!("foxglove/{cam}/calibration")]["count"], 1);
    }

    // when the force controller first starts closing, simulated s (the trace's clock: its
    // first row, 10 ms, is the first robot state's stamp)
    let closing = |name: &str, seed: u64| -> f64 {
        let path = dir
            .path()
            .join(format!("{name}/trials/chips_ftf_{seed}/deploy-sim.mcap"));
        let (channels, _) = read_recording(&path);
        let t0 = feelforce_tests::decode_all::<feelforce_schemas::RobotState>(
            &channels["robot_state"][..1],
        )[0]
        .header
        .stamp_ns;
        feelforce_tests::decode_all::<feelforce_schemas::ControllerEvent>(
            channels.get("force_events").map_or(&[][..], |v| &v[..]),
        )
        .iter()
        .find(|e| e.event == feelforce_schemas::ControllerEventKind::Closing)
        .map_or(f64::INFINITY, |e| {
            (e.header.stamp_ns - t0) as f64 * 1e-9 + 0.01
        })
    };
    // With oracle perception both runners give the same motion to millimetres, from the same
    // first action on. With the cameras rendered the tracker is not in the lockstep: under
    // dora the simulator goes on while the tracker starts (the annotation's propagation to
    // the first frame), so the policy's first action comes later in simulated time (a finding,
    // README), and a clock tick can overtake the tracked and triangulated points of the step
    // before it (points a camera frame, 33 ms, older than in-process). The cameras' pair is
    // compared from each run's first action on, to a couple of centimetres, with that start's
    // delay bounded.
    let runs = [
        ("inproc", "dora", &[1000u64, 1001][..], 0.003, 0.0),
        ("inproc_cams", "dora_cams", &[1000][..], 0.02, 1.5),
    ];
    for (base, name, seeds, tolerance_m, max_delay_s) in runs {
        for &seed in seeds {
            let (a, b) = (trace(base, seed), trace(name, seed));
            assert_eq!(a.len(), b.len(), "{name} {seed}: simulated ticks");
            assert_eq!(a.len(), 400, "4 s of 10 ms ticks");
            let (sa, sb) = (steps(base, seed), steps(name, seed));
            // every 100 ms of simulated time (the policy holds while the gripper closes)
            for s in [&sa, &sb] {
                assert!(s.len() > 20, "{name} {seed}: {} policy steps", s.len());
                assert!(
                    s.windows(2)
                        .all(|w| (w[1] - w[0]) % 100_000_000 == 0 && w[1] > w[0]),
                    "{name} {seed}: steps not on the 10 Hz simulated clock: {s:?}"
                );
            }
            // the first action (its tick, simulated ns) and how much later it came under dora
            let delay_ns = sb[0] - sa[0];
            eprintln!(
                "{name} seed {seed}: first action at {} s, in-process {} s",
                sb[0] as f64 * 1e-9,
                sa[0] as f64 * 1e-9
            );
            assert!(
                delay_ns >= 0 && delay_ns as f64 * 1e-9 <= max_delay_s,
                "{name} seed {seed}: the first action at {} s, in-process at {} s",
                sb[0] as f64 * 1e-9,
                sa[0] as f64 * 1e-9
            );
            let shift = (delay_ns / 10_000_000) as usize;
            // the same motion from the first action until the force controller first closes;
            // from then on a force sample that races the next 10 ms tick under dora can flip a
            // discrete event of this briefly trained policy (a `converged` one sample
            // earlier), and the paths may part
            let closing_a = closing(base, seed);
            let closing_b = closing(name, seed) - delay_ns as f64 * 1e-9;
            let until = ((closing_a.min(closing_b) / 0.01).round() as usize).min(a.len() - shift);
            let (worst, at) = a[..until]
                .iter()
                .zip(&b[shift..shift + until])
                .map(|(x, y)| (x[1] - y[1]).abs().max((x[2] - y[2]).abs()))
                .zip(0..)
                .fold((0.0, 0), |m, (d, i)| if d > m.0 { (d, i) } else { m });
            assert!(
                until > 100 && worst < tolerance_m,
                "{name} seed {seed}: opening or TCP height apart by {worst} m at t = {} s \
                 in-process (dora {} ticks later; compared until the first closing, tick \
                 {until}): in-process (opening, height) {:?}, {name} {:?}",
                a[at][0],
                shift,
                &a[at][1..],
                &b[at + shift][1..]
            );
            // and the very same steps (from the first action) until the first closing
            let first = (closing_a.min(closing_b) * 1e9) as i64;
            let before = |s: &[i64], d: i64| {
                s.iter()
                    .map(|&t| t - d)
                    .filter(|&t| t < first)
                    .collect::<Vec<_>>()
            };
            // (the delayed run has that many fewer steps in its 4 s: up to the last step
            // both have, shifted)
            let end = sa[sa.len() - 1].min(sb[sb.len() - 1] - delay_ns);
            let upto = |x: Vec<i64>| x.into_iter().filter(|&t| t <= end).collect::<Vec<_>>();
            assert_eq!(
                upto(before(&sa, 0)),
                upto(before(&sb, delay_ns)),
                "{name} {seed}: policy steps"
            );
        }
    }
}

#[test]
fn the_shipped_sim_calibration_is_the_simulators() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let shipped = std::fs::read_to_string(root.join("dataflows/sim-calibration.yml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let fresh = dir.path().join("c.yml");
    assert_regenerates(
        "dataflows/sim-calibration.yml",
        &shipped,
        &fresh,
        &["sim", "calibration", "--out", fresh.to_str().unwrap()],
    );
}

/// `feelforce ARGS` writes `fresh`, which must be `shipped` (the file at `name`).
fn assert_regenerates(name: &str, shipped: &str, fresh: &std::path::Path, args: &[&str]) {
    let out = Command::new(node_bin("feelforce"))
        .args(args)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(
        shipped,
        std::fs::read_to_string(fresh).unwrap(),
        "{name} is stale: `feelforce {}`",
        args.join(" ")
    );
}

/// The two skins' shipped force calibrations are what the project's calibration step gives
/// for the simulator's sensors; the two differ (two sensors, not one), and each maps its own
/// scale press to newtons.
#[test]
fn the_shipped_skin_calibrations_are_the_simulators() {
    use feelforce_anyskin::calibration::ForceCalibration;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = tempfile::tempdir().unwrap();
    let mut cals = Vec::new();
    for (sensor, file) in [
        ("glove", "sim-glove-force.yml"),
        ("robot_finger", "sim-finger-force.yml"),
    ] {
        let shipped = std::fs::read_to_string(root.join("dataflows").join(file)).unwrap();
        let fresh = dir.path().join(file);
        let pairs = dir.path().join(format!("{sensor}.csv"));
        assert_regenerates(
            &format!("dataflows/{file}"),
            &shipped,
            &fresh,
            &[
                "sim",
                "force-calibration",
                "--sensor",
                sensor,
                "--out",
                fresh.to_str().unwrap(),
                "--pairs",
                pairs.to_str().unwrap(),
            ],
        );
        // the pairs are the scale's readings against the sensor norm, and the fit maps them
        let csv = std::fs::read_to_string(&pairs).unwrap();
        let cal = ForceCalibration::from_yaml(&shipped, &fresh).unwrap();
        let mut worst: f64 = 0.0;
        for line in csv.lines().skip(1) {
            let (x, n) = line.split_once(',').unwrap();
            let (x, n): (f64, f64) = (x.parse().unwrap(), n.parse().unwrap());
            if n > 0.5 {
                worst = worst.max((cal.apply(x).unwrap() - n).abs());
            }
        }
        assert!(worst < 1.5, "{sensor}: worst residual {worst} N");
        assert!(cal.rms_residual_n < 0.3, "{sensor}: {}", cal.rms_residual_n);
        cals.push(cal);
    }
    // the same sensor norm is not the same force on the two skins
    let (g, r) = (&cals[0], &cals[1]);
    let (fg, fr) = (g.apply(40.0).unwrap(), r.apply(40.0).unwrap());
    assert!(fr > 1.3 * fg, "40 units: glove {fg} N, robot finger {fr} N");
}

/// Issue #21's reduced end-to-end run of the real perception: rendered human demos (the MPL
/// hand seen by both cameras at 30 Hz, the glove through ff-glove-source), one scene
/// annotation made on the first frame of the first demo, and the shipped
/// dataflows/preprocess.yml (detector, gap filler, triangulator, retargeter; propagation and
/// the point tracker) into a dataset with videos; `feelforce sim perception` then measures the
/// detector and the tracker against the simulator's truth.
#[test]
fn rendered_demos_go_through_preprocess_yml_with_the_detector_and_the_tracker() {
    let dir = tempfile::Builder::new()
        .disable_cleanup(std::env::var_os("FF_KEEP_TEST_DIR").is_some())
        .tempdir()
        .unwrap();
    eprintln!("test folder {}", dir.path().display());
    let demos = dir.path().join("demos");
    let run = Command::new(node_bin("feelforce"))
        .args([
            "sim",
            "demos",
            "--task",
            "bread",
            "--count",
            "2",
            "--rendered",
            "--out",
        ])
        .arg(&demos)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", text(&run));
    let recs = [demos.join("bread_0001.mcap"), demos.join("bread_0002.mcap")];
    let (channels, problems) = read_recording(&recs[0]);
    assert!(problems.is_empty(), "{problems:?}");
    for topic in [
        "camera_1",
        "camera_2",
        "glove",
        "force",
        "hand_keypoints",
        "scene_keypoints",
    ] {
        assert!(
            channels.get(topic).is_some_and(|m| m.len() > 100),
            "{topic} in the demo: {:?}",
            channels
                .iter()
                .map(|(k, v)| (k, v.len()))
                .collect::<Vec<_>>()
        );
    }
    // the glove's raw frames as ff-glove-source emitted them
    let glove = &channels["glove"][0];
    let (array, meta) = feelforce_mcap::codec::decode("glove", &glove.data).unwrap();
    feelforce_schemas::AnySkinFrame::from_arrow(array.as_ref(), &meta).unwrap();
    // the annotation: both cameras, the task's two points, the frames beside it
    let ann = feelforce_scene::Annotation::load(&demos.join("scene.yml")).unwrap();
    assert_eq!(ann.cameras.len(), 2);
    for (cam, c) in &ann.cameras {
        assert_eq!(c.points.len(), 2, "{cam}");
        assert!(
            ann.image_path(&demos.join("scene.yml"), cam)
                .unwrap()
                .is_file()
        );
    }
    // deploy-sim.yml's shipped annotation (dataflows/sim-scene.yml) is this one: the bread
    // task's on its demo of seed 1 (`feelforce sim annotation`), its frames beside it
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let shipped_path = root.join("dataflows/sim-scene.yml");
    let shipped = feelforce_scene::Annotation::load(&shipped_path).unwrap();
    assert_eq!(shipped.point_names(), ann.point_names());
    for (cam, c) in &ann.cameras {
        let s = &shipped.cameras[cam];
        assert!(shipped.image_path(&shipped_path, cam).unwrap().is_file());
        for (a, b) in c.points.iter().zip(&s.points) {
            assert!(
                (a.u_px - b.u_px).abs() < 1e-6 && (a.v_px - b.v_px).abs() < 1e-6,
                "dataflows/sim-scene.yml {cam}/{}: regenerate it with `feelforce sim annotation \
                 DEMOS/bread_0001.mcap --task bread --seed 1 --out dataflows/sim-scene.yml`",
                a.name
            );
        }
    }
    let ds = dir.path().join("dataset");
    let run = Command::new(node_bin("feelforce"))
        .arg("preprocess")
        .args(&recs)
        .arg("--calibration")
        .arg(demos.join("calibration.yml"))
        .arg("--annotation")
        .arg(demos.join("scene.yml"))
        .args(["--task", "bread", "--out"])
        .arg(&ds)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", text(&run));
    let d = Dataset::open(&ds).unwrap();
    assert_eq!(d.info.total_episodes, 2);
    // 30 Hz subsampled by 3: about 10 frames per second of demo
    assert!(d.info.total_frames > 2 * 60, "{}", d.info.total_frames);
    assert!(
        d.info.features.get("observation.images.camera_1").is_some(),
        "{:?}",
        d.info.features.names().collect::<Vec<_>>()
    );
    let json = dir.path().join("perception.json");
    let run = Command::new(node_bin("feelforce"))
        .args(["sim", "perception"])
        .args(&recs)
        .arg("--work")
        .arg(dir.path().join("dataset.work"))
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    let t = text(&run);
    assert!(run.status.success(), "{t}");
    eprintln!("{t}");
    let p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let share = |k: &str| p[k]["found"].as_f64().unwrap() / p[k]["frames"].as_f64().unwrap();
    assert_eq!(p["demos"], 2);
    // gates against a broken path, not the figures (README has those): the detector finds
    // the hand in most frames within a few pixels, the tracker keeps its points
    assert!(share("hand") > 0.5, "{t}");
    // a NaN (nothing compared) is written as null: it fails the gate with the table shown
    let error = |k: &str| p[k]["mean_error_px"].as_f64().unwrap_or(f64::NAN);
    assert!(error("hand") < 15.0, "{t}");
    assert!(share("scene") > 0.5, "{t}");
    assert!(error("scene") < 15.0, "{t}");
}
