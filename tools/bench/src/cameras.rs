//! `ff-bench cameras`: the deploy loop from camera frames, as dora nodes. Video files stand in
//! for the cameras (`ff-camera-source` paces them at 30 fps and stamps each frame when it is
//! read, as it does a live camera); the scene points are tracked (`ff-point-tracker`),
//! triangulated (`ff-triangulator`) and fed to the paper-sized policy stepped on every new
//! observation (`FF_POLICY_TRIGGER=object_points`), whose arm and gripper commands go to the
//! force controller and the simulator-backed sink as in `dataflows/deploy-sim.yml` (ff-sim
//! supplies the robot state and the fingertip force). `ff-bench-probe` notes when each message
//! arrives; every latency is from the frame's capture stamp (the mean of a set's stamps for
//! triangulated points and commands).
//!
//! Runs with 1, 2 and 4 cameras. Cameras 3 and 4 replay cameras 1 and 2's videos under their
//! own ids, with their calibrations and annotations (the cost does not depend on the view).
//! One camera cannot be triangulated: that run measures capture -> tracked points only.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;
use feelforce_vision::opencv::core::{Mat, Size};
use feelforce_vision::opencv::prelude::*;
use feelforce_vision::opencv::videoio;

use crate::{Goal, bin, dora_run, p50_p99};

const FPS: f64 = 30.0;
/// Warm-up excluded from the statistics: the tracker's annotation propagation (SIFT on the
/// first frame of every camera), model loading, the simulator's first states.
const WARMUP_S: f64 = 1.5;

fn write_video(path: &Path, frames: &[Mat]) -> anyhow::Result<()> {
    let fourcc = videoio::VideoWriter::fourcc('M', 'J', 'P', 'G')?;
    let mut w = videoio::VideoWriter::new_def(
        path.to_str().context("utf-8 path")?,
        fourcc,
        FPS,
        Size::new(640, 480),
    )?;
    anyhow::ensure!(w.is_opened()?, "OpenCV cannot write {}", path.display());
    for f in frames {
        w.write(f)?;
    }
    w.release()?;
    Ok(())
}

/// The camera ids and the video each replays.
fn cameras(n: usize) -> Vec<(String, &'static str)> {
    (1..=n)
        .map(|i| {
            (
                format!("camera_{i}"),
                if i % 2 == 1 {
                    "camera_1.avi"
                } else {
                    "camera_2.avi"
                },
            )
        })
        .collect()
}

/// One run's probe record: input id -> (capture stamp, receive time) pairs, ns.
type Seen = BTreeMap<String, Vec<(i64, i64)>>;

fn run_graph(inputs: &Path, n: usize, seconds: f64) -> anyhow::Result<Seen> {
    use feelforce_graph::{Dataflow, InputDecl, NodeDecl};
    let dir = tempfile::tempdir()?;
    let d = dir.path();
    let result = d.join("probe.json");
    let frames = (seconds * FPS).round() as u64;
    let here = |p: &Path| p.display().to_string();
    let mut flow = if n >= 2 {
        // the rest of dataflows/deploy-sim.yml as shipped (every limit and edge of the file),
        // edited as types: the scene points come from a tracker on the video cameras, the
        // policy steps on each observation, no recorder
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let registry = feelforce_nodes::Nodes;
        let specs = |name: &str| feelforce_graph::Registry::spec(&registry, name);
        let mut f = Dataflow::load(&root.join("dataflows/deploy-sim.yml"))?;
        f.resolve_paths(&specs);
        f.strip_build();
        f.remove_node("recorder")?;
        // the shipped tracker reads the simulator's rendered cameras: here the cameras are
        // video files (the bench's own tracker below), and the simulator renders none
        f.remove_node("tracker")?;
        f.set_env("sim", "FF_SIM_CAMERA_HZ", "0")?;
        f.set_env("sim", "FF_SIM_DURATION_S", (seconds + 1.0).to_string())?;
        // the cameras stamp their frames on the host's clock: the simulator's robot states
        // must be on it too (the policy and the sink compare the stamps' ages)
        f.set_env("sim", "FF_SIM_CLOCK", "host")?;
        f.set_env("arm", "FF_SINK_CLOCK", "host")?;
        f.set_env("sim", "FF_SIM_OUTCOME_FILE", here(&d.join("outcome.json")))?;
        f.set_env(
            "triangulator",
            "FF_TRIANGULATOR_CALIBRATION",
            here(&inputs.join(format!("calibration{n}.yml"))),
        )?;
        f.set_input(
            "triangulator",
            "scene",
            InputDecl::Long {
                source: "tracker/points".into(),
                queue_size: Some(8),
                queue_policy: Some("drop_oldest".into()),
                extra: BTreeMap::new(),
            },
        )?;
        f.set_env(
            "policy",
            "FF_POLICY_MODEL",
            here(&inputs.join("policy.onnx")),
        )?;
        f.set_env("policy", "FF_POLICY_TRIGGER", "object_points")?;
        f
    } else {
        Dataflow::parse("nodes: []\n", &d.join("flow.yml"))?
    };
    let mut tracker = NodeDecl::new("tracker", "ff-point-tracker", &["points"]).with_env(
        "FF_TRACKER_ANNOTATION",
        here(&inputs.join(format!("scene{n}.yml"))),
    );
    for (id, video) in cameras(n) {
        flow.nodes.push(
            NodeDecl::new(&id, "ff-camera-source", &["image"])
                .with_env("FF_CAMERA_SOURCE", here(&inputs.join(video)))
                .with_env("FF_CAMERA_ID", id.as_str())
                .with_env("FF_CAMERA_FPS", "30")
                .with_env("FF_CAMERA_PACE", "realtime")
                .with_env("FF_CAMERA_MAX_FRAMES", frames.to_string()),
        );
        tracker = tracker.with_queued_input(&id, &format!("{id}/image"), 2, "drop_oldest");
    }
    flow.nodes.push(tracker);
    let mut probe = NodeDecl::new("probe", "ff-bench-probe", &[])
        .with_env("FF_BENCH_RESULT", here(&result))
        .with_queued_input("tracked", "tracker/points", 10000, "backpressure");
    if n >= 2 {
        probe = probe
            .with_queued_input("triangulated", "triangulator/points", 10000, "backpressure")
            .with_queued_input("command", "policy/ee_pose", 10000, "backpressure");
    }
    flow.nodes.push(probe);
    // node binaries of this build, not whatever PATH has
    flow.use_binaries(bin("ff-camera-source")?.parent().context("bin dir")?);
    let y = flow.to_yaml();
    dora_run(d, &y)?;
    let v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&result).context("the probe wrote no result")?,
    )?;
    let mut seen = Seen::new();
    if let Some(map) = v["inputs"].as_object() {
        for (k, list) in map {
            let pairs = list
                .as_array()
                .map(|a| {
                    a.iter()
                        .filter_map(|p| Some((p[0].as_i64()?, p[1].as_i64()?)))
                        .collect()
                })
                .unwrap_or_default();
            seen.insert(k.clone(), pairs);
        }
    }
    Ok(seen)
}

/// Writes the videos, annotations, calibrations and the policy the runs share.
fn prepare(d: &Path, seconds: f64) -> anyhow::Result<()> {
    use feelforce_policy::config::{Normalization, PolicyConfig};
    use feelforce_synth::stereo;
    let frames = (seconds * FPS).round() as usize;
    let motion = crate::hand_motion(frames)?;
    let shifted = motion
        .iter()
        .map(|f| stereo::shifted(f).map_err(|e| anyhow::anyhow!("{e}")))
        .collect::<anyhow::Result<Vec<_>>>()?;
    write_video(&d.join("camera_1.avi"), &motion)?;
    write_video(&d.join("camera_2.avi"), &shifted)?;
    stereo::write_annotation(d, &motion[0]).map_err(|e| anyhow::anyhow!("{e}"))?;
    let ann = feelforce_scene::Annotation::load(&d.join("scene.yml"))?;
    let calib = stereo::calibration();
    for n in [1usize, 2, 4] {
        let mut a = ann.clone();
        let mut c = calib.clone();
        a.cameras.clear();
        c.cameras.clear();
        for (i, (id, _)) in cameras(n).into_iter().enumerate() {
            let like = if i % 2 == 0 { "camera_1" } else { "camera_2" };
            a.cameras.insert(id.clone(), ann.cameras[like].clone());
            let mut cam = calib.cameras[like].clone();
            cam.id = id.clone();
            c.cameras.insert(id, cam);
        }
        a.save(&d.join(format!("scene{n}.yml")))?;
        std::fs::write(d.join(format!("calibration{n}.yml")), c.to_yaml())?;
    }
    let points = ann.point_names().len();
    let cfg = PolicyConfig {
        object_points: points,
        ..PolicyConfig::default()
    };
    let model =
        feelforce_policy::model::PolicyModel::new(cfg.clone(), Normalization::unit(&cfg), 1)?;
    feelforce_policy::onnx::export(&model, 0, &d.join("policy.onnx"))?;
    Ok(())
}

/// Latencies (ms) of the messages captured after the warm-up, and their rate (Hz).
fn stats(pairs: &[(i64, i64)]) -> Option<(f64, f64, f64, usize)> {
    let first = pairs.iter().map(|p| p.0).min()?;
    let kept: Vec<&(i64, i64)> = pairs
        .iter()
        .filter(|p| (p.0 - first) as f64 / 1e9 >= WARMUP_S)
        .collect();
    if kept.len() < 2 {
        return None;
    }
    let (t0, t1) = kept
        .iter()
        .fold((i64::MAX, i64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let rate = (kept.len() - 1) as f64 / ((t1 - t0) as f64 / 1e9).max(1e-9);
    let (p50, p99) = p50_p99(kept.iter().map(|p| (p.1 - p.0) as f64 / 1e6).collect());
    Some((p50, p99, rate, pairs.len()))
}

pub fn cameras_bench(seconds: f64) -> anyhow::Result<Vec<Goal>> {
    anyhow::ensure!(seconds >= 4.0, "--seconds must be at least 4");
    let inputs = tempfile::tempdir()?;
    prepare(inputs.path(), seconds)?;
    println!(
        "deploy loop from camera frames: {seconds} s of 640x480 MJPG video per camera at 30 fps -> ff-point-tracker (3 scene points) -> ff-triangulator -> ff-policy (paper-sized, stepped on each observation) -> force controller + arm (simulator); first {WARMUP_S} s excluded\n"
    );
    println!(
        "| cameras | tracked views (of {} sent) | capture -> tracked p50 / p99 (ms) | triangulated sets | capture -> triangulated p50 / p99 (ms) | arm commands | capture -> arm command p50 / p99 (ms) | command rate (Hz) | command p50 vs 2 cameras |",
        (seconds * FPS).round()
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut goals = Vec::new();
    let mut two = None;
    for n in [1usize, 2, 4] {
        eprintln!("cameras: {n}");
        let seen = run_graph(inputs.path(), n, seconds)?;
        let get = |k: &str| stats(seen.get(k).map(Vec::as_slice).unwrap_or(&[]));
        let cell = |s: Option<(f64, f64, f64, usize)>| match s {
            Some((a, b, _, _)) => format!("{a:.1} / {b:.1}"),
            None => "-".into(),
        };
        let count = |k: &str| seen.get(k).map_or(0, Vec::len);
        let (tracked, tri, cmd) = (get("tracked"), get("triangulated"), get("command"));
        let rate = cmd.map(|c| c.2);
        if n == 2 {
            two = cmd.map(|c| c.0);
        }
        let rel = match (cmd, two) {
            (Some(c), Some(b)) => format!("{:.2}", c.0 / b),
            _ => "-".into(),
        };
        println!(
            "| {n} | {} / {} | {} | {} | {} | {} | {} | {} | {rel} |",
            count("tracked"),
            (seconds * FPS).round() as usize * n,
            cell(tracked),
            if n >= 2 {
                count("triangulated").to_string()
            } else {
                "- (one view)".into()
            },
            cell(tri),
            if n >= 2 {
                count("command").to_string()
            } else {
                "-".into()
            },
            cell(cmd),
            rate.map_or("-".into(), |r| format!("{r:.1}")),
        );
        if n == 2 {
            let (p50, p99, r, _) = cmd.context("2 cameras: the policy sent no arm commands")?;
            goals.push(Goal {
                figure: "deploy loop from camera frames, 2 cameras (tracker + triangulation + policy + controller)".into(),
                measured: format!("{r:.1} Hz (capture -> arm command p50 {p50:.1} ms, p99 {p99:.1} ms)"),
                goal: ">= 30 Hz (the cameras' rate; 3% for their pacing)",
                met: r >= 29.1,
            });
        }
    }
    Ok(goals)
}
