//! The simulator's whole loop, reduced for CI (the full table is `feelforce demo --demos 30
//! --trials 15 --steps 2000`, see README): `feelforce demo` on the chips task with 4 synthetic
//! human demos (collect-sim.yml through dora), preprocessing (preprocess-sim.yml through dora),
//! FTF, the binary-gripper baseline and FTF on robot-teleoperation demos trained briefly, 2 seeded trials each plus the hold-down
//! disturbance; the table is printed and written, a plot per trial. `feelforce eval` again gives
//! the same results.csv, byte for byte; an edited copy of deploy-sim.yml (a tighter arm step,
//! an extra recorder) changes what eval runs, a misspelled variable is an error; the shipped
//! deploy-sim.yml then runs through dora (`--runner dora`), nodes as separate processes.

use std::process::Command;

use feelforce_graph::{Dataflow, Registry};
use feelforce_lerobot::Dataset;
use feelforce_tests::{node_bin, read_recording, text};

#[test]
fn demo_runs_the_whole_loop_and_the_policy_deploys_in_the_dataflow() {
    let dir = tempfile::tempdir().unwrap();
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
        .args(["--trials", "2", "--disturb", "hold", "--no-plots", "--out"])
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

    // the same shipped file through dora (nodes as processes, real time) until the simulator
    // ends the trial
    let run = eval(
        &root.join("dataflows/deploy-sim.yml"),
        "dora",
        &["--runner", "dora", "--duration-s", "4", "--trials", "1"],
    );
    assert!(run.status.success(), "{}", text(&run));
    let trial = dir.path().join("dora/trials/chips_ftf_1000");
    let outcome = std::fs::read_to_string(trial.join("outcome.json")).unwrap();
    assert!(outcome.contains("\"task\": \"chips\""), "{outcome}");
    let (channels, _) = read_recording(&trial.join("deploy-sim.mcap"));
    // 4 simulated s in real time: ~400 states, ~40 policy steps, gripper commands
    assert!(
        channels["robot_state"].len() > 300,
        "{}",
        channels["robot_state"].len()
    );
    assert!(
        channels["ee_pose"].len() > 20,
        "{}",
        channels["ee_pose"].len()
    );
    assert!(!channels["gripper"].is_empty());
}

#[test]
fn the_shipped_sim_calibration_is_the_simulators() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let shipped = std::fs::read_to_string(root.join("dataflows/sim-calibration.yml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let fresh = dir.path().join("c.yml");
    let out = Command::new(node_bin("feelforce"))
        .args(["sim", "calibration", "--out"])
        .arg(&fresh)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(
        shipped,
        std::fs::read_to_string(&fresh).unwrap(),
        "dataflows/sim-calibration.yml is stale: `feelforce sim calibration --out dataflows/sim-calibration.yml`"
    );
}
