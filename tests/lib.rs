//! Helpers for the workspace tests: find the node binaries, write a dataflow (parsed and
//! edited as types) with this build's binaries into a fresh temp dir, run it with `dora run`,
//! read recordings back.
//!
//! The node binaries must be built first (`cargo build --workspace --bins`, which the README's
//! test command does); `dora` must be on PATH (`. ./.env.sh`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use feelforce_graph::Dataflow;
use feelforce_mcap::{LogReader, LoggedMessage, Problem, ReadItem};

/// The folder holding this build's binaries (`target/debug`).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/debug/deps/<test> -> target/debug
    exe.parent()
        .and_then(Path::parent)
        .expect("test binary lives in target/<profile>/deps")
        .to_path_buf()
}

/// Absolute path of a node binary, or a panic that says how to build it.
pub fn node_bin(name: &str) -> PathBuf {
    let p = bin_dir().join(name);
    assert!(
        p.is_file(),
        "{} is missing: build the nodes first with `cargo build --workspace --bins`",
        p.display()
    );
    p
}

/// A temp dir holding one dataflow.
pub struct Flow {
    /// The directory (dora's working dir: `out/` lands here).
    pub dir: tempfile::TempDir,
    /// The YAML file.
    pub yaml: PathBuf,
}

impl Flow {
    /// Parses `yaml` and writes it to `flow.yml` in a new temp dir: each node whose `path` is a
    /// bare binary name (`ff-recorder`) runs this build's binary, and `{dir}` in an env value or
    /// in `args` is the temp dir (resolved on the parsed file, not in the text).
    pub fn new(yaml: &str) -> Self {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("flow.yml");
        let flow = Dataflow::parse(yaml, &path).expect("a dataflow");
        Self::from_dataflow(dir, flow)
    }

    /// [`Flow::new`] for a file already parsed (and edited as types).
    pub fn from_dataflow(dir: tempfile::TempDir, mut flow: Dataflow) -> Self {
        let here = dir.path().display().to_string();
        for n in &mut flow.nodes {
            if let Some(b) = n.binary().map(str::to_owned)
                && n.path.as_deref() == Some(b.as_str())
                && (b.starts_with("ff-") || b.starts_with("feelforce"))
            {
                n.path = Some(node_bin(&b).display().to_string());
            }
            for v in n.env.values_mut() {
                if let serde_yaml::Value::String(s) = v {
                    *s = s.replace("{dir}", &here);
                }
            }
            if let Some(serde_yaml::Value::String(a)) = n.extra.get_mut("args") {
                *a = a.replace("{dir}", &here);
            }
        }
        let path = dir.path().join("flow.yml");
        flow.save(&path).expect("write yaml");
        Self { dir, yaml: path }
    }

    /// A path inside the flow's dir.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// `dora run flow.yml --stop-after <secs>s`, returning its output.
    pub fn run(&self, stop_after_s: u64) -> Output {
        dora()
            .arg("run")
            .arg(&self.yaml)
            .arg("--stop-after")
            .arg(format!("{stop_after_s}s"))
            .current_dir(self.dir.path())
            .output()
            .expect("running dora: is it on PATH? source ./.env.sh")
    }
}

/// A `dora` command (from PATH; `. ./.env.sh` puts the venv's dora there).
///
/// The `CARGO_*` variables `cargo test` gives the test process are removed: a dataflow's
/// `build: cargo build ...` line would otherwise see them, and build scripts that watch the
/// environment would rebuild (and invalidate the outer build) every run.
pub fn dora() -> Command {
    let mut cmd = Command::new("dora");
    strip_cargo_env(&mut cmd);
    cmd
}

/// Removes the `CARGO_*` variables `cargo test` sets from `cmd`'s environment (see [`dora`]):
/// for programs that run dora themselves (`feelforce collect`).
pub fn strip_cargo_env(cmd: &mut Command) {
    for (key, _) in std::env::vars_os() {
        let k = key.to_string_lossy();
        if (k.starts_with("CARGO_") && k != "CARGO_TARGET_DIR" && k != "CARGO_HOME")
            || k == "CARGO"
            || k == "OUT_DIR"
            || k.starts_with("RUSTC")
        {
            cmd.env_remove(&key);
        }
    }
}

/// Stdout and stderr of a finished command as one string, for assertion messages.
pub fn text(out: &Output) -> String {
    format!(
        "status {:?}\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// All messages of a recording grouped by topic, in file order, plus the damage found.
pub fn read_recording(path: &Path) -> (BTreeMap<String, Vec<LoggedMessage>>, Vec<Problem>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut by_topic: BTreeMap<String, Vec<LoggedMessage>> = BTreeMap::new();
    let mut problems = Vec::new();
    for item in LogReader::new(&bytes).expect("an MCAP file") {
        match item {
            ReadItem::Message(m) => by_topic.entry(m.channel.topic.clone()).or_default().push(m),
            ReadItem::Problem(p) => problems.push(p),
        }
    }
    (by_topic, problems)
}

/// The MCAP metadata records of a finished file, by name.
pub fn metadata_records(path: &Path) -> BTreeMap<String, BTreeMap<String, String>> {
    let bytes = std::fs::read(path).expect("read");
    let mut out = BTreeMap::new();
    for rec in mcap::read::LinearReader::new(&bytes)
        .expect("mcap")
        .flatten()
    {
        if let mcap::records::Record::Metadata(m) = rec {
            out.insert(m.name.clone(), m.metadata.clone());
        }
    }
    out
}

/// The `seq` metadata of each feelforce message of a topic.
pub fn seqs(messages: &[LoggedMessage]) -> Vec<i64> {
    messages
        .iter()
        .map(|m| {
            let (_, meta) =
                feelforce_mcap::codec::decode(&m.channel.topic, &m.data).expect("decode");
            match meta.get("seq") {
                Some(feelforce_schemas::MetaValue::Int(s)) => *s,
                other => panic!("message without seq: {other:?}"),
            }
        })
        .collect()
}

/// Decode every message of a topic as `M`.
pub fn decode_all<M: feelforce_schemas::ArrowMessage>(messages: &[LoggedMessage]) -> Vec<M> {
    messages
        .iter()
        .map(|m| {
            let (array, meta) =
                feelforce_mcap::codec::decode(&m.channel.topic, &m.data).expect("decode");
            M::from_arrow(array.as_ref(), &meta)
                .unwrap_or_else(|e| panic!("{}: {e}", m.channel.topic))
        })
        .collect()
}

/// Exports to `path` a small FTF policy whose every prediction is `target` (the robot keypoints
/// of that end-effector pose), with its gripper and force heads set to `gripper_01` and
/// `force_01` (the model's normalised outputs; the force's range is 0-50), for
/// `object_points` object points.
pub fn constant_policy(
    path: &Path,
    target: &nalgebra::Isometry3<f64>,
    object_points: usize,
    gripper_01: f64,
    force_01: f64,
) {
    use feelforce_geometry::retarget::{default_keypoint_offsets, keypoints_from_pose};
    use feelforce_policy::config::{Normalization, PolicyConfig, Range};
    let offsets = default_keypoint_offsets();
    let kp: Vec<f64> = keypoints_from_pose(target, &offsets)
        .iter()
        .flat_map(|p| [p.x, p.y, p.z])
        .collect();
    let cfg = PolicyConfig {
        history: 2,
        chunk: 3,
        robot_points: offsets.len(),
        object_points,
        width: 16,
        layers: 1,
        heads: 2,
        projector_hidden: 16,
        head_hidden: 8,
        ..PolicyConfig::default()
    };
    let norm = Normalization {
        robot_points: Range::new(kp.clone(), kp.iter().map(|v| v + 1.0).collect()),
        object_points: Range::new(vec![0.0; 3 * object_points], vec![1.0; 3 * object_points]),
        gripper: Range::new(vec![-1.0], vec![1.0]),
        force: Range::new(vec![0.0], vec![50.0]),
    };
    let model =
        feelforce_policy::model::PolicyModel::with_constant_heads(cfg, norm, gripper_01, force_01)
            .expect("a constant policy");
    feelforce_policy::onnx::export(&model, 0, path).expect("exported");
}

/// The pids of the processes whose environment has `key=value` (a node of one test's dataflow:
/// dora gives each node its `env:`).
pub fn pids_with_env(key: &str, value: &str) -> Vec<i32> {
    let want = format!("{key}={value}").into_bytes();
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        if let Ok(env) = std::fs::read(e.path().join("environ"))
            && env.split(|b| *b == 0).any(|kv| kv == want.as_slice())
        {
            out.push(pid);
        }
    }
    out
}

/// Sends `sig` to `pid` (a node process a test found), asserting it was delivered.
pub fn signal(pid: i32, sig: libc::c_int) {
    // SAFETY: kill(2) on a pid; no memory involved.
    let r = unsafe { libc::kill(pid, sig) };
    assert_eq!(r, 0, "kill({pid}, {sig})");
}

/// The Foxglove channels of a recording as `scripts/check_foxglove.py` reads them (the
/// reference MCAP reader, the protobuf schemas stored in the file and Foxglove's published
/// classes, no feelforce code), by topic; panics with the script's output when a message does
/// not decode.
pub fn foxglove_topics(path: &Path) -> BTreeMap<String, serde_json::Value> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let python = root.join(".venv/bin/python");
    assert!(
        python.is_file(),
        "{} missing: run scripts/setup.sh",
        python.display()
    );
    let out = Command::new(python)
        .arg(root.join("scripts/check_foxglove.py"))
        .arg(path)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}: {}", path.display(), text(&out));
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            (v["topic"].as_str().unwrap().to_owned(), v)
        })
        .collect()
}
