//! The simulator's whole loop, reduced for CI (the full table is `feelforce demo --demos 30
//! --trials 15 --steps 2000`, see README): `feelforce demo` on the chips task with 4 synthetic
//! human demos (collect-sim.yml through dora), preprocessing (preprocess-sim.yml through dora),
//! FTF, the binary-gripper baseline and FTF on robot-teleoperation demos trained briefly, 2 seeded trials each plus the hold-down
//! disturbance; the table is printed and written, a plot per trial. `feelforce eval` again gives
//! the same results (seeded). The trained policy then runs in dataflows/deploy-sim.yml, the
//! nodes as separate processes, until the simulator ends the trial.

use std::process::Command;

use feelforce_lerobot::Dataset;
use feelforce_tests::{dora, node_bin, read_recording, text};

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
    let outcomes = |c: &str| -> Vec<String> {
        c.lines()
            .map(|l| l.split(',').take(7).collect::<Vec<_>>().join(","))
            .collect()
    };
    assert_eq!(outcomes(&csv), outcomes(&csv2));

    // the same policy in dataflows/deploy-sim.yml, nodes as processes
    let flow = dir.path().join("deploy");
    std::fs::create_dir_all(&flow).unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let yaml = std::fs::read_to_string(root.join("dataflows/deploy-sim.yml"))
        .unwrap()
        .replace("FF_SIM_TASK: bread", "FF_SIM_TASK: chips")
        .replace("FF_SIM_DURATION_S: \"15\"", "FF_SIM_DURATION_S: \"4\"")
        .replace(
            "path: ff-",
            &format!(
                "path: {}/ff-",
                node_bin("ff-sim").parent().unwrap().display()
            ),
        );
    std::fs::write(flow.join("deploy-sim.yml"), yaml).unwrap();
    std::fs::copy(
        root.join("dataflows/sim-calibration.yml"),
        flow.join("sim-calibration.yml"),
    )
    .unwrap();
    std::fs::create_dir_all(flow.join("policy")).unwrap();
    std::fs::copy(
        out.join("policies/chips/ftf/policy.onnx"),
        flow.join("policy/policy.onnx"),
    )
    .unwrap();
    let run = dora()
        .args(["run", "deploy-sim.yml", "--stop-after", "60s"])
        .current_dir(&flow)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", text(&run));
    let outcome = std::fs::read_to_string(flow.join("out/outcome.json")).unwrap();
    assert!(outcome.contains("\"task\": \"chips\""), "{outcome}");
    let (channels, _) = read_recording(&flow.join("out/deploy-sim.mcap"));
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
