//! `dataflows/deploy.yml` as shipped (less its `build:` lines), on a machine without a robot (and without cameras or a
//! fingertip sensor): `dora run` must fail fast with franka-sink's connection error naming the
//! address, never hang waiting for the arm.

use std::time::{Duration, Instant};

use feelforce_tests::text;

#[test]
fn deploy_with_the_fci_backend_and_no_robot_fails_fast_with_a_connection_error() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("repo root")
        .to_owned();
    std::fs::create_dir_all(root.join("dataflows/out")).expect("out dir");
    // `dora run` would first run every node's `build: cargo build --workspace --bins` (the
    // binaries are built already; a cargo run inside the test run can take minutes on a busy
    // machine): the same graph without its build lines, next to the shipped file so that its
    // relative paths mean the same.
    let mut graph =
        feelforce_graph::Dataflow::load(&root.join("dataflows/deploy.yml")).expect("deploy.yml");
    assert!(graph.nodes.iter().any(|n| n.extra.contains_key("build")));
    graph.strip_build();
    let copy = Copy(root.join(format!("dataflows/.deploy-test-{}.yml", std::process::id())));
    graph.save(&copy.0).expect("write the graph");
    let t = Instant::now();
    let out = feelforce_tests::dora()
        .arg("run")
        .arg(&copy.0)
        .args(["--stop-after", "120s"])
        .current_dir(&root)
        .output()
        .expect("dora run");
    let took = t.elapsed();
    let all = text(&out);
    assert!(
        !out.status.success(),
        "deploy without a robot must fail: {all}"
    );
    assert!(
        all.contains("cannot connect to the robot at 172.16.0.2:1337")
            && all.contains("FF_SINK_ROBOT_IP"),
        "the sink's error must name the address and the setting: {all}"
    );
    assert!(
        took < Duration::from_secs(60),
        "took {took:?}: a missing robot must not hang the dataflow"
    );
}

/// A file removed when dropped (also when an assertion fails).
struct Copy(std::path::PathBuf);

impl Drop for Copy {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}
