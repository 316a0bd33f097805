//! # feelforce-eval: closed-loop trials in the simulator, through the deployment dataflow
//!
//! A trial is a dataflow file (`dataflows/deploy-sim.yml`, or any file a user edits) with the
//! trial set on top ([`overlay`]): the simulator node's task, seed, duration, disturbance and
//! the files it writes (outcome, physics trace), the policy node's model, and every
//! recorder's file moved into the trial's folder. Nothing else of the file changes: the
//! nodes, their wiring and every other setting are what the user wrote.
//!
//! [`run_trial`] runs it in this process (feelforce-graph's runner: the simulated clock,
//! deterministic per seed); [`run_trial_dora`] runs the same overlaid file with `dora run`
//! (the shipped file keeps the simulator in lockstep with the policy, so a trial is valid at
//! any speed).
//! The task's success rule (feelforce-sim's `Monitor`, inside ff-sim) decides the outcome.

use std::path::{Path, PathBuf};

use feelforce_graph::{Dataflow, Registry, RunOptions};
use feelforce_node::Message;
use feelforce_schemas::{
    ArrowMessage, ControllerEvent, ControllerEventKind, GripperAction, GripperCommand,
};
use feelforce_sim::{Disturbance, Outcome, Task};

/// Errors of an evaluation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// The dataflow does not fit a trial, or a part of it failed to set up.
    #[error("setting up the trial: {0}")]
    Setup(String),
    /// The run failed.
    #[error("during the trial: {0}")]
    Step(String),
}

/// One trial.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialSpec {
    /// The task.
    pub task: Task,
    /// Layout, sensor noise.
    pub seed: u64,
    /// Simulated seconds the policy has.
    pub duration_s: f64,
    /// A disturbance, if any.
    pub disturbance: Option<Disturbance>,
    /// The binary-gripper baseline's grasp force, N (ff-policy's FF_POLICY_BINARY_FORCE_N);
    /// `None`: the file's.
    pub binary_force_n: Option<f64>,
    /// The task's scene annotation for every ff-point-tracker node (FF_TRACKER_ANNOTATION);
    /// `None`: the file's.
    pub annotation: Option<PathBuf>,
}

impl TrialSpec {
    /// A trial with the defaults: 15 s, undisturbed.
    pub fn new(task: Task, seed: u64) -> Self {
        Self {
            task,
            seed,
            duration_s: 15.0,
            disturbance: None,
            binary_force_n: None,
            annotation: None,
        }
    }
}

/// One row of a trial's trace (every simulator tick).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    /// Simulated time, s.
    pub t_s: f64,
    /// The force the policy asks for (sensor units; FTF's grasps only, else NaN).
    pub force_target: f64,
    /// The fingertip AnySkin's force (sensor units).
    pub force_measured: f64,
    /// The finger force on the object, N (the physics).
    pub object_force_n: f64,
    /// Whether the policy says closed.
    pub grasping: bool,
    /// Gripper opening, m.
    pub width_m: f64,
    /// TCP height above the table, m.
    pub tcp_z_m: f64,
    /// TCP rotation about the vertical from where it started, rad.
    pub tcp_yaw_rad: f64,
}

/// What a trial gave.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialResult {
    /// The trial.
    pub spec: TrialSpec,
    /// The outcome the physics says.
    pub outcome: Outcome,
    /// Largest finger force on the object, N.
    pub max_force_n: f64,
    /// Trace, every simulator tick.
    pub trace: Vec<TraceRow>,
    /// Compute time of each policy step that sent an action, ms (in-process runs only).
    pub step_ms: Vec<f64>,
    /// Arm targets and gripper commands the arm limits clamped or refused (in-process only).
    pub limited: usize,
}

fn setup(e: impl std::fmt::Display) -> EvalError {
    EvalError::Setup(e.to_string())
}

fn one(flow: &Dataflow, binary: &str) -> Result<String, EvalError> {
    match flow.nodes_running(binary).as_slice() {
        [id] => Ok(id.clone()),
        [] => Err(EvalError::Setup(format!(
            "{}: no node runs {binary}: a trial needs one",
            flow.file.display()
        ))),
        many => Err(EvalError::Setup(format!(
            "{}: nodes {} all run {binary}: a trial needs exactly one",
            flow.file.display(),
            many.join(", ")
        ))),
    }
}

/// The trial's files in its folder.
pub fn outcome_file(dir: &Path) -> PathBuf {
    dir.join("outcome.json")
}
/// The physics trace's file in the trial's folder.
pub fn trace_file(dir: &Path) -> PathBuf {
    dir.join("trace.csv")
}

/// `flow` with the trial on top: the ff-sim node's task, seed, duration, disturbance,
/// outcome and trace files (in `dir`), the ff-policy node's model, and each ff-recorder's
/// file moved into `dir` (its file name kept), so trials run side by side.
pub fn overlay(
    flow: &Dataflow,
    policy: &Path,
    spec: &TrialSpec,
    dir: &Path,
) -> Result<Dataflow, EvalError> {
    if !(spec.duration_s.is_finite() && spec.duration_s > 0.0) {
        return Err(EvalError::Setup(format!(
            "duration {} s: must be > 0",
            spec.duration_s
        )));
    }
    let mut f = flow.clone();
    let sim = one(&f, "ff-sim")?;
    let pol = one(&f, "ff-policy")?;
    let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let dir = abs(dir);
    f.set_env(&sim, "FF_SIM_TASK", spec.task.name())
        .map_err(setup)?;
    f.set_env(&sim, "FF_SIM_SEED", spec.seed.to_string())
        .map_err(setup)?;
    f.set_env(&sim, "FF_SIM_DURATION_S", spec.duration_s.to_string())
        .map_err(setup)?;
    f.set_env(&sim, "FF_SIM_MODE", "robot").map_err(setup)?;
    match spec.disturbance {
        Some(d) => f.set_env(&sim, "FF_SIM_DISTURBANCE", d.name()),
        None => f.remove_env(&sim, "FF_SIM_DISTURBANCE"),
    }
    .map_err(setup)?;
    f.set_env(
        &sim,
        "FF_SIM_OUTCOME_FILE",
        outcome_file(&dir).display().to_string(),
    )
    .map_err(setup)?;
    f.set_env(
        &sim,
        "FF_SIM_TRACE_FILE",
        trace_file(&dir).display().to_string(),
    )
    .map_err(setup)?;
    f.set_env(&pol, "FF_POLICY_MODEL", abs(policy).display().to_string())
        .map_err(setup)?;
    if let Some(n) = spec.binary_force_n {
        if !(n.is_finite() && n > 0.0 && n <= 70.0) {
            return Err(EvalError::Setup(format!(
                "binary grasp force {n} N: the Franka Hand grasps with more than 0 and at most 70 N"
            )));
        }
        f.set_env(&pol, "FF_POLICY_BINARY_FORCE_N", n.to_string())
            .map_err(setup)?;
    }
    if let Some(a) = &spec.annotation {
        for t in f.nodes_running("ff-point-tracker") {
            f.set_env(&t, "FF_TRACKER_ANNOTATION", abs(a).display().to_string())
                .map_err(setup)?;
        }
    }
    for rec in f.nodes_running("ff-recorder") {
        let name = f
            .node(&rec)
            .and_then(|n| n.env_strings().get("FF_RECORDER_PATH").cloned())
            .map(|p| {
                Path::new(&p)
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_else(|| format!("{rec}.mcap"))
            })
            .unwrap_or_else(|| format!("{rec}.mcap"));
        f.set_env(
            &rec,
            "FF_RECORDER_PATH",
            dir.join(name).display().to_string(),
        )
        .map_err(setup)?;
    }
    Ok(f)
}

/// The policy's gripper decisions and the arm's limit events, seen on the edges.
#[derive(Debug, Default)]
struct Seen {
    /// (simulated s, grasp, force target)
    decisions: Vec<(f64, bool, f64)>,
    limited: usize,
}

/// Runs one trial of `policy` through `flow` in this process; the trial's files go to `dir`.
pub fn run_trial(
    flow: &Dataflow,
    registry: &dyn Registry,
    policy: &Path,
    spec: &TrialSpec,
    dir: &Path,
) -> Result<TrialResult, EvalError> {
    let f = overlay(flow, policy, spec, dir)?;
    let pol = one(&f, "ff-policy")?;
    let sinks = f.nodes_running("ff-franka-sink");
    let mut seen = Seen::default();
    let mut tap = |node: &str, output: &str, t_ns: u64, msg: &Message| {
        if node == pol && output == "gripper_command" {
            if let Ok(g) = GripperCommand::from_arrow(msg.data.as_ref(), &msg.meta) {
                let grasp = g.action == GripperAction::Grasp;
                seen.decisions.push((
                    t_ns as f64 * 1e-9,
                    grasp,
                    g.target_force.unwrap_or(f64::NAN),
                ));
            }
        } else if sinks.iter().any(|s| s == node)
            && output == "event"
            && let Ok(e) = ControllerEvent::from_arrow(msg.data.as_ref(), &msg.meta)
            && matches!(
                e.event,
                ControllerEventKind::Clamped | ControllerEventKind::Refused
            )
        {
            seen.limited += 1;
        }
    };
    let report = feelforce_graph::run(
        &f,
        registry,
        RunOptions {
            // the simulator ends the trial; this only bounds a file that never ends
            max_time_ns: ((spec.duration_s + 30.0) * 1e9) as u64,
            tap: Some(&mut tap),
        },
    )
    .map_err(|e| EvalError::Step(e.to_string()))?;
    let step_ms = report
        .busy_s
        .get(&pol)
        .map(|v| v.iter().map(|s| s * 1e3).collect())
        .unwrap_or_default();
    let mut r = read_trial(dir, spec, &seen.decisions)?;
    r.step_ms = step_ms;
    r.limited = seen.limited;
    Ok(r)
}

/// Runs one trial of `policy` through `flow` with `dora run`: the overlaid file, its paths
/// made absolute and its nodes' `path`s pointed at `bin_dir` (where the node binaries are),
/// goes to `dir/flow.yml`. The policy's decisions are not seen, so the trace has no target.
pub fn run_trial_dora(
    flow: &Dataflow,
    registry: &dyn Registry,
    policy: &Path,
    spec: &TrialSpec,
    dir: &Path,
    bin_dir: &Path,
) -> Result<TrialResult, EvalError> {
    let mut f = overlay(flow, policy, spec, dir)?;
    f.check(&|n| registry.spec(n)).map_err(setup)?;
    f.resolve_paths(&|n| registry.spec(n));
    f.strip_build();
    for n in f.nodes.clone() {
        if let Some(b) = n.binary()
            && bin_dir.join(b).is_file()
        {
            f.set_path(&n.id, bin_dir.join(b).display().to_string())
                .map_err(setup)?;
        }
    }
    let yml = dir.join("flow.yml");
    f.save(&yml).map_err(setup)?;
    let out = std::process::Command::new("dora")
        .arg("run")
        .arg(&yml)
        .arg("--stop-after")
        // a simulator in lockstep may run far slower than real time (cameras rendered on
        // the CPU: ~5x here); this only ends a run that hangs
        .arg(format!("{}s", (spec.duration_s * 20.0 + 60.0).ceil()))
        .current_dir(dir)
        .output()
        .map_err(|e| {
            EvalError::Setup(format!(
                "running `dora run`: {e} (is dora on PATH? `. ./.env.sh`)"
            ))
        })?;
    if !out.status.success() {
        return Err(EvalError::Step(format!(
            "dora run {}: {}\n{}",
            yml.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr)
        )));
    }
    read_trial(dir, spec, &[])
}

/// Reads the outcome and the physics trace ff-sim wrote to `dir`, with the policy's
/// `decisions` (simulated s, grasp, target) laid over the trace.
pub fn read_trial(
    dir: &Path,
    spec: &TrialSpec,
    decisions: &[(f64, bool, f64)],
) -> Result<TrialResult, EvalError> {
    let path = outcome_file(dir);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        EvalError::Step(format!(
            "{}: {e} (the simulator node did not finish the trial)",
            path.display()
        ))
    })?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| EvalError::Step(format!("{}: {e}", path.display())))?;
    let outcome = v["outcome"]
        .as_str()
        .and_then(Outcome::parse)
        .ok_or_else(|| EvalError::Step(format!("{}: no known outcome", path.display())))?;
    let max_force_n = v["max_force_n"].as_f64().unwrap_or(f64::NAN);
    let tpath = trace_file(dir);
    let ttext = std::fs::read_to_string(&tpath)
        .map_err(|e| EvalError::Step(format!("{}: {e}", tpath.display())))?;
    let mut k = 0;
    let (mut grasping, mut target) = (false, f64::NAN);
    let trace = ttext
        .lines()
        .skip(1)
        .filter_map(feelforce_sim::TraceRow::parse)
        .map(|r| {
            while k < decisions.len() && decisions[k].0 <= r.t_s + 1e-9 {
                grasping = decisions[k].1;
                target = if grasping { decisions[k].2 } else { f64::NAN };
                k += 1;
            }
            TraceRow {
                t_s: r.t_s,
                force_target: target,
                force_measured: r.force_measured,
                object_force_n: r.object_force_n,
                grasping,
                width_m: r.width_m,
                tcp_z_m: r.tcp_z_m,
                tcp_yaw_rad: r.tcp_yaw_rad,
            }
        })
        .collect();
    Ok(TrialResult {
        spec: spec.clone(),
        outcome,
        max_force_n,
        trace,
        step_ms: Vec::new(),
        limited: 0,
    })
}
