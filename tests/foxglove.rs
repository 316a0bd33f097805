//! `ff-foxglove` under dora (issue #22): a running dataflow watched live through Foxglove's
//! WebSocket protocol by an independent client (Python `websockets` and Foxglove's published
//! protobuf classes, `scripts/foxglove_client.py`).

use std::time::{Duration, Instant};

use feelforce_tests::{Flow, text};

#[test]
fn a_running_dataflow_is_watched_live_through_the_foxglove_bridge() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let flow = Flow::new(&format!(
        r#"
nodes:
  - id: camera_1
    path: ff-synthetic-source
    env: {{ FF_SYNTH_KIND: image, FF_SYNTH_HZ: "30", FF_SYNTH_COUNT: "450", FF_SYNTH_WIDTH: "64", FF_SYNTH_HEIGHT: "48", FF_SYNTH_FRAME_ID: camera_1 }}
    outputs: [out]
  - id: glove
    path: ff-synthetic-source
    env: {{ FF_SYNTH_KIND: force, FF_SYNTH_HZ: "100", FF_SYNTH_COUNT: "1500" }}
    outputs: [out]
  - id: foxglove
    path: ff-foxglove
    env: {{ FF_FOXGLOVE_PORT: "{port}", FF_FOXGLOVE_URL_FILE: "{{dir}}/url" }}
    inputs:
      camera_1: {{ source: camera_1/out, queue_size: 2 }}
      force: {{ source: glove/out, queue_size: 10 }}
"#
    ));
    let yaml = flow.yaml.clone();
    let dir = flow.path("");
    let run = std::thread::spawn(move || {
        feelforce_tests::dora()
            .arg("run")
            .arg(&yaml)
            .arg("--stop-after")
            .arg("60s")
            .current_dir(dir)
            .output()
            .unwrap()
    });
    let t0 = Instant::now();
    let url = loop {
        if let Ok(u) = std::fs::read_to_string(flow.path("url")) {
            break u.trim().to_owned();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the bridge never listened"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(url, format!("ws://127.0.0.1:{port}"));
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap();
    let client = |topic: &str, n: &str| {
        let out = std::process::Command::new(root.join(".venv/bin/python"))
            .arg(root.join("scripts/foxglove_client.py"))
            .args([&url, topic, n])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", text(&out));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v
    };
    let img = client("foxglove/camera_1/image", "20");
    assert_eq!(img["schema"], "foxglove.RawImage");
    assert_eq!(
        (img["width"].as_u64(), img["height"].as_u64()),
        (Some(64), Some(48))
    );
    assert_eq!(img["encoding"], "bgr8");
    assert_eq!(img["log_times_increase"], true);
    assert_eq!(img["other_origin"], 403);
    let force = client("foxglove/force/plot", "50");
    assert_eq!(force["schema"], "feelforce.force");
    let out = run.join().unwrap();
    assert!(out.status.success(), "{}", text(&out));
}
