//! Every node validates its whole configuration at start (#24, point 6): each node binary,
//! started outside dora with one value out of range, exits non-zero before it connects to
//! dora or opens a device, a file or a model, with a message on stderr that names the
//! variable and the value, and without a panic.
//!
//! The bad values are the ones that panicked or misbehaved later: a clamp with min > max
//! (`FF_FORCE_EPS=5 FF_FORCE_CEILING=8`, a negative `FF_POLICY_OPEN_WIDTH_M`), a Duration of NaN
//! (`FF_GLOVE_MAX_BACKOFF_S=nan`), a rate whose period overflows the stamps, a NaN threshold
//! that is never crossed. Required paths point at files that do not exist: the range check
//! must come first. (ff-recorder, ff-replay and ff-dataset-writer validate theirs in their own
//! crates' tests.)

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use feelforce_tests::node_bin;

/// One case: the binary, the variables it needs to get as far as validation (paths that do not
/// exist), the bad variables, and the text its error must contain.
struct Case {
    bin: &'static str,
    needs: &'static [(&'static str, &'static str)],
    bad: &'static [(&'static str, &'static str)],
    names: &'static str,
}

const CASES: &[Case] = &[
    Case {
        bin: "ff-camera-source",
        needs: &[("FF_CAMERA_SOURCE", "/nonexistent/video.avi")],
        bad: &[("FF_CAMERA_FPS", "1e-300")],
        names: "FF_CAMERA_FPS=",
    },
    Case {
        bin: "ff-estop",
        needs: &[("FF_ESTOP_BUTTON", "/nonexistent/button")],
        bad: &[("FF_ESTOP_REPEAT_MS", "0")],
        names: "FF_ESTOP_REPEAT_MS=0",
    },
    Case {
        bin: "ff-force-controller",
        needs: &[],
        bad: &[("FF_FORCE_EPS", "5"), ("FF_FORCE_CEILING", "8")],
        names: "FF_FORCE_CEILING=8",
    },
    Case {
        bin: "ff-force-controller",
        needs: &[],
        bad: &[("FF_FORCE_STALE_S", "nan")],
        names: "FF_FORCE_STALE_S=NaN",
    },
    Case {
        bin: "ff-franka-sink",
        needs: &[],
        bad: &[("FF_SINK_MAX_FORCE_N", "nan")],
        names: "FF_SINK_MAX_FORCE_N=NaN",
    },
    Case {
        bin: "ff-franka-sink",
        needs: &[],
        bad: &[("FF_SINK_WORKSPACE_MIN", "0.8,-0.4,0.05")],
        names: "FF_SINK_WORKSPACE_MIN (x)=0.8",
    },
    Case {
        bin: "ff-gap-filler",
        needs: &[],
        bad: &[("FF_GAPFILL_Z", "nan")],
        names: "FF_GAPFILL_Z=NaN",
    },
    Case {
        bin: "ff-glove-source",
        needs: &[
            ("FF_GLOVE_PORT", "/nonexistent/ttyACM9"),
            ("FF_GLOVE_CALIBRATION", "/nonexistent/force.yml"),
        ],
        bad: &[("FF_GLOVE_MAX_BACKOFF_S", "nan")],
        names: "FF_GLOVE_MAX_BACKOFF_S=NaN",
    },
    Case {
        bin: "ff-keypoint-detector",
        needs: &[("FF_DETECTOR_MODELS", "/nonexistent/models")],
        bad: &[("FF_DETECTOR_MIN_DETECTION", "nan")],
        names: "FF_DETECTOR_MIN_DETECTION=NaN",
    },
    Case {
        bin: "ff-point-tracker",
        needs: &[("FF_TRACKER_ANNOTATION", "/nonexistent/scene.yml")],
        bad: &[("FF_TRACKER_THREADS", "1000")],
        names: "FF_TRACKER_THREADS=1000",
    },
    Case {
        bin: "ff-policy",
        needs: &[("FF_POLICY_MODEL", "/nonexistent/policy.onnx")],
        bad: &[("FF_POLICY_OPEN_WIDTH_M", "-0.08")],
        names: "FF_POLICY_OPEN_WIDTH_M=-0.08",
    },
    Case {
        bin: "ff-policy",
        needs: &[("FF_POLICY_MODEL", "/nonexistent/policy.onnx")],
        bad: &[("FF_POLICY_MAX_FORCE", "nan")],
        names: "FF_POLICY_MAX_FORCE=NaN",
    },
    Case {
        bin: "ff-retargeter",
        needs: &[],
        bad: &[("FF_RETARGET_CLOSE_M", "nan")],
        names: "FF_RETARGET_CLOSE_M=NaN",
    },
    Case {
        bin: "ff-session",
        needs: &[("FF_SESSION_OUT", "/nonexistent/session")],
        bad: &[("FF_SESSION_COUNTDOWN_S", "1e300")],
        names: "FF_SESSION_COUNTDOWN_S=",
    },
    Case {
        bin: "ff-sim",
        needs: &[("FF_PANDA_ASSETS", "/nonexistent/panda")],
        bad: &[("FF_SIM_TICK_S", "nan")],
        names: "FF_SIM_TICK_S=NaN",
    },
    Case {
        bin: "ff-synthetic-source",
        needs: &[],
        bad: &[("FF_SYNTH_WIDTH", "0")],
        names: "FF_SYNTH_WIDTH=0",
    },
    Case {
        bin: "ff-triangulator",
        needs: &[("FF_TRIANGULATOR_CALIBRATION", "/nonexistent/cal.yml")],
        bad: &[("FF_TRIANGULATOR_SYNC_MS", "nan")],
        names: "FF_TRIANGULATOR_SYNC_MS=NaN",
    },
    Case {
        bin: "ff-view",
        needs: &[],
        bad: &[("FF_VIEW_FORCE_S", "-1")],
        names: "FF_VIEW_FORCE_S=-1",
    },
    Case {
        bin: "ff-foxglove",
        needs: &[("FF_FOXGLOVE_PORT", "0")],
        bad: &[("FF_FOXGLOVE_MAX_CLIENTS", "0")],
        names: "FF_FOXGLOVE_MAX_CLIENTS=0",
    },
];

/// Runs `bin` with the process's environment less every `FF_*` variable (`.env.sh` sets
/// some), plus `env`; kills it after 60 s. Exit status (None: killed or by a signal), stderr.
fn run(bin: &str, env: &[(&str, &str)]) -> (Option<i32>, String) {
    let mut cmd = Command::new(node_bin(bin));
    for (k, _) in std::env::vars_os() {
        if k.to_string_lossy().starts_with("FF_") || k == "DORA_NODE_CONFIG" {
            cmd.env_remove(k);
        }
    }
    let mut child = cmd
        .envs(env.iter().copied())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("starting {bin}: {e}"));
    let mut stderr = child.stderr.take().expect("piped");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stderr.read_to_string(&mut s);
        s
    });
    let deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s.code();
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    (status, reader.join().expect("stderr reader"))
}

#[test]
fn every_node_refuses_a_value_out_of_range_at_start_naming_the_variable() {
    let mut problems = Vec::new();
    for case in CASES {
        let env: Vec<(&str, &str)> = case.needs.iter().chain(case.bad).copied().collect();
        let (code, stderr) = run(case.bin, &env);
        let ok = matches!(code, Some(c) if c != 0)
            && stderr.contains(case.names)
            && !stderr.contains("panicked")
            && !stderr.contains("/nonexistent/");
        if !ok {
            problems.push(format!(
                "{} with {:?}: exit {code:?}, stderr should name {:?} (before any path is opened, no panic):\n{stderr}",
                case.bin, case.bad, case.names
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n\n"));
}

/// Every registered node has a case here, but the three that test their validation in their
/// own crates: a node added later gets its row.
#[test]
fn the_table_covers_every_node() {
    let covered: std::collections::BTreeSet<&str> = CASES.iter().map(|c| c.bin).collect();
    for spec in feelforce_nodes::Nodes::specs() {
        if ["ff-recorder", "ff-replay", "ff-dataset-writer"].contains(&spec.name) {
            continue;
        }
        assert!(covered.contains(spec.name), "{} has no case", spec.name);
    }
}
