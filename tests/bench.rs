//! The performance harness runs on a fresh machine and prints its tables (docs/performance.md
//! holds a full run). Short runs; nothing here asserts a speed: the rows must be there, and
//! the measured pipelines must have carried their messages end to end.

use std::process::Command;

use feelforce_tests::{node_bin, text};

fn bench(args: &[&str]) -> String {
    let out = Command::new(node_bin("ff-bench"))
        .args(args)
        .output()
        .expect("ff-bench");
    let t = text(&out);
    assert!(out.status.success(), "ff-bench {args:?}:\n{t}");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The cells of the table row whose first cell is `first`.
fn row(table: &str, first: &str) -> Vec<String> {
    table
        .lines()
        .map(|l| {
            l.trim()
                .trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect::<Vec<_>>()
        })
        .find(|cells| cells.first().is_some_and(|c| c == first))
        .unwrap_or_else(|| panic!("no row {first:?} in\n{table}"))
}

fn leading_number(cell: &str) -> f64 {
    cell.split_whitespace()
        .next()
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no number in {cell:?}"))
}

#[test]
fn the_camera_deploy_bench_carries_frames_to_arm_commands_with_1_2_and_4_cameras() {
    let t = bench(&["cameras", "--seconds", "4"]);
    // columns: cameras, tracked views, tracked latency, triangulated sets, its latency,
    // arm commands, command latency, command rate, p50 vs 2 cameras
    let one = row(&t, "1");
    assert!(leading_number(&one[1]) > 0.0, "{one:?}");
    assert!(one[5] == "-", "one camera cannot be triangulated: {one:?}");
    for n in ["2", "4"] {
        let r = row(&t, n);
        assert!(leading_number(&r[1]) > 0.0, "{r:?}");
        assert!(leading_number(&r[3]) > 0.0, "{r:?}");
        let commands = leading_number(&r[5]);
        assert!(commands > 0.0, "{n} cameras: no arm commands: {r:?}");
        // every command answers one triangulated set (the policy steps on each)
        assert!(commands <= leading_number(&r[3]), "{r:?}");
        let latency = leading_number(&r[6]);
        assert!(latency > 0.0 && latency.is_finite(), "{r:?}");
    }
}

#[test]
fn the_transport_bench_compares_every_path_with_raw_dora() {
    let t = bench(&[
        "transport",
        "--messages",
        "20",
        "--hz",
        "200",
        "--runs",
        "1",
    ]);
    for path in [
        "raw dora (bytes)",
        "feelforce `Image`: send + decode",
        "feelforce `Image`: send_owned (moved) + decode",
        "feelforce `ForceSample`: send + decode",
    ] {
        assert!(t.contains(path), "{path} missing:\n{t}");
    }
    // the raw rows are the baseline of their payload: ratio 1.00, in the one round too
    assert_eq!(t.matches("| 1.00 | 1.00 | 1.00 | 1.00 |").count(), 2, "{t}");
    assert!(t.contains("| p50 vs raw, each round |"), "{t}");
}

#[test]
fn the_render_bench_compares_simplified_meshes_with_the_models_own() {
    let t = bench(&["render", "--frames", "3"]);
    let full = row(
        &t,
        "full (the model's meshes, 133 000 triangles for the Panda; baseline)",
    );
    let small = row(&t, "simplified to 10% of the triangles");
    // frame pairs/s, and the baseline's ratio to itself
    assert!(leading_number(&full[4]) > 0.0 && full[5] == "1.00x", "{t}");
    assert!(leading_number(&small[4]) > 0.0, "{t}");
    assert!(t.contains("mean absolute difference"), "{t}");
}

#[test]
fn the_force_bench_compares_the_controller_with_the_papers_loop() {
    let out = bench(&["force", "--cases", "200", "--seed", "5"]);
    let ours = row(&out, "feelforce controller");
    let paper = row(&out, "paper's bare loop");
    // "converged/reachable (rate)": the same reachable cases for both
    let reachable = |cells: &[String]| cells[1].split(['/', ' ']).nth(1).map(str::to_string);
    assert_eq!(reachable(&ours), reachable(&paper), "{out}");
    assert!(leading_number(&ours[3]) <= 5.0, "over the ceiling: {out}");
    assert!(
        leading_number(&paper[3]) > 5.0,
        "the bare loop passes the ceiling: {out}"
    );
    assert!(
        out.contains("the controller did not (in 10 s): 0."),
        "missed where the bare loop converged: {out}"
    );
}
