//! `feelforce eval`: seeded closed-loop trials of trained policies in the simulator's task
//! scenes, each one run of the deployment dataflow (`dataflows/deploy-sim.yml`, or the file of
//! `--dataflow`) with the trial's task, seed and policy set on it (feelforce-eval), in this
//! process on a simulated clock (`--runner in-process`, deterministic) or under dora
//! (`--runner dora`). Printed as the paper's Table 1 (successes / trials per task and method,
//! with the failure causes), written as `results.md` + `results.csv` (deterministic per
//! seed), `timings.csv` (measured), and a force / gripper plot per trial.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use feelforce_eval::{TrialResult, TrialSpec};
use feelforce_graph::{Dataflow, Registry};
use feelforce_sim::{Disturbance, Outcome, Task};
use plotters::style::RGBColor;

use crate::plot::{Panel, Series, panels};
use crate::sim::{bar, parallel};

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// Policies: a folder `<task>/<method>/policy.onnx` (as `feelforce demo` writes), or one
    /// policy folder (with `--tasks` naming its one task).
    pub policies: PathBuf,
    /// Tasks to evaluate (default: every task folder found).
    #[arg(long, value_delimiter = ',')]
    pub tasks: Vec<String>,
    /// Trials per task and method (the paper: 15).
    #[arg(long, default_value_t = 15)]
    pub trials: u64,
    /// Seed of the first trial (trial i uses first_seed + i: the same layouts for every method).
    #[arg(long, default_value_t = 1000)]
    pub first_seed: u64,
    /// Also run the disturbance test (hold, press, reorient; comma separated) on the chips task.
    #[arg(long, value_delimiter = ',')]
    pub disturb: Vec<String>,
    /// Simulated seconds per trial.
    #[arg(long, default_value_t = 15.0)]
    pub duration_s: f64,
    /// Output folder (default: `<policies>/eval`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Trials run at once.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// No per-trial plots.
    #[arg(long)]
    pub no_plots: bool,
    /// The dataflow each trial runs (default: the shipped dataflows/deploy-sim.yml). Any
    /// file a user edits, with one ff-sim and one ff-policy node.
    #[arg(long)]
    pub dataflow: Option<PathBuf>,
    /// Who runs it: in-process (one process, simulated clock, deterministic) or dora
    /// (`dora run` per trial, the node binaries next to this one; at most real time, the
    /// simulator in lockstep with the policy when the file wires ff-sim's `sync`, as shipped).
    #[arg(long, value_enum, default_value_t = Runner::InProcess)]
    pub runner: Runner,
    /// Also run each binary-gripper policy with these grasp forces, N (comma separated; the
    /// sweep beside the table's one fixed force): a column per force.
    #[arg(long, value_delimiter = ',')]
    pub binary_force_n: Vec<f64>,
    /// Keep each trial's folder (its outcome, physics trace and any recordings the dataflow
    /// makes) under `<out>/trials/`.
    #[arg(long)]
    pub keep_trials: bool,
    /// The point tracker's scene annotations: `DIR/<task>/scene.yml` per task (as `feelforce
    /// sim demos --rendered` writes them beside its demos; `feelforce demo` passes its
    /// `demos/`). Without it the dataflow's own annotation is used, which must be the task's.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// The ablation with oracle perception: the dataflow's point trackers taken out and their
    /// points replaced by the simulator's projected scene points (ff-sim's `scene_keypoints`,
    /// with its pixel noise), no cameras rendered. For policies trained on oracle demos
    /// (`feelforce demo --oracle`), or to see what the tracker costs.
    #[arg(long)]
    pub oracle_perception: bool,
}

/// [`EvalArgs::oracle_perception`] applied to `flow`: every ff-point-tracker removed, whoever
/// took its points takes the ff-sim node's `scene_keypoints` (same queue settings), and the
/// simulator renders no cameras.
pub fn oracle_perception(flow: &mut Dataflow) -> anyhow::Result<()> {
    use feelforce_graph::InputDecl;
    let sims = flow.nodes_running("ff-sim");
    let [sim] = &sims[..] else {
        bail!(
            "{}: oracle perception needs one ff-sim node, found {sims:?}",
            flow.file.display()
        );
    };
    for tracker in flow.nodes_running("ff-point-tracker") {
        let takers: Vec<(String, String, InputDecl)> = flow
            .nodes
            .iter()
            .flat_map(|n| {
                n.inputs
                    .iter()
                    .filter(|(_, d)| d.source().split('/').next() == Some(tracker.as_str()))
                    .map(|(k, d)| (n.id.clone(), k.clone(), d.clone()))
            })
            .collect();
        flow.remove_node(&tracker)?;
        let source = format!("{sim}/scene_keypoints");
        for (node, input, decl) in takers {
            let decl = match decl {
                InputDecl::Short(_) => InputDecl::Short(source.clone()),
                InputDecl::Long {
                    queue_size,
                    queue_policy,
                    extra,
                    ..
                } => InputDecl::Long {
                    source: source.clone(),
                    queue_size,
                    queue_policy,
                    extra,
                },
            };
            flow.set_input(&node, &input, decl)?;
        }
    }
    flow.set_env(sim, "FF_SIM_CAMERA_HZ", "0")?;
    Ok(())
}

/// The annotation each task's trials track with: `scene/<task>/scene.yml`, else the file's
/// FF_TRACKER_ANNOTATION; its points must be the task's object points, in order (what the
/// policy was trained on). None: the dataflow has no point tracker.
fn tracker_annotation(
    flow: &Dataflow,
    scene: Option<&Path>,
    task: Task,
) -> anyhow::Result<Option<PathBuf>> {
    let trackers = flow.nodes_running("ff-point-tracker");
    let Some(first) = trackers.first() else {
        return Ok(None);
    };
    let (path, given) = match scene {
        Some(dir) => (
            dir.join(task.name()).join(crate::sim::SCENE_ANNOTATION),
            true,
        ),
        None => {
            let env = flow
                .node(first)
                .map(|n| n.env_strings())
                .unwrap_or_default();
            let Some(p) = env.get("FF_TRACKER_ANNOTATION") else {
                bail!(
                    "{}: node `{first}` has no FF_TRACKER_ANNOTATION",
                    flow.file.display()
                );
            };
            (flow.base_dir().join(p), false)
        }
    };
    let ann = feelforce_scene::Annotation::load(&path).with_context(|| {
        format!(
            "the {task} task's scene annotation for the point tracker ({})",
            if given {
                "--scene DIR: DIR/<task>/scene.yml, as `feelforce sim demos --rendered` writes it"
            } else {
                "the dataflow's FF_TRACKER_ANNOTATION; give --scene DIR for other tasks"
            }
        )
    })?;
    let want: Vec<String> = feelforce_sim::TaskSetup::new(task, 1)
        .object_point_names()
        .iter()
        .map(|n| n.to_string())
        .collect();
    let have = ann.point_names();
    if have != want {
        bail!(
            "{}: its points are {have:?}, the {task} task's are {want:?}: give the task's \
             annotation (--scene DIR with DIR/{task}/scene.yml)",
            path.display()
        );
    }
    Ok(given.then_some(path))
}

/// Who runs a trial's dataflow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Runner {
    /// feelforce-graph's runner, in this process.
    InProcess,
    /// `dora run`.
    Dora,
}

/// The shipped deployment dataflow in the simulator.
pub fn default_dataflow() -> anyhow::Result<PathBuf> {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../dataflows/deploy-sim.yml");
    for p in [PathBuf::from("dataflows/deploy-sim.yml"), shipped] {
        if p.is_file() {
            return Ok(p);
        }
    }
    bail!("dataflows/deploy-sim.yml not found: run from the repository or pass --dataflow FILE")
}

/// The methods in the table's column order.
const METHODS: [(&str, &str); 5] = [
    ("ftf", "FTF"),
    ("binary_gripper", "Binary gripper"),
    ("continuous_gripper", "Continuous gripper"),
    ("ftf_masked", "FTF (force masked)"),
    ("ftf_robot", "FTF (robot demos)"),
];

/// `--binary-force-n`'s values are grasp forces the Franka Hand can make.
pub fn check_binary_forces(forces: &[f64]) -> anyhow::Result<()> {
    match forces
        .iter()
        .find(|n| !(n.is_finite() && **n > 0.0 && **n <= 70.0))
    {
        Some(n) => {
            bail!("--binary-force-n {n}: the Franka Hand grasps with more than 0 and at most 70 N")
        }
        None => Ok(()),
    }
}

/// The method name of the binary gripper run with grasp force `n` N.
fn binary_at(n: f64) -> String {
    format!("binary_gripper@{n}N")
}

/// The grasp force of a method named by [`binary_at`].
fn binary_force(m: &str) -> Option<f64> {
    m.strip_prefix("binary_gripper@")?
        .strip_suffix('N')?
        .parse()
        .ok()
}

/// Where a method's column goes: the paper's order, the binary sweep after its baseline.
fn method_order(m: &str) -> (usize, u64) {
    match binary_force(m) {
        Some(n) => (1, (n * 1000.0) as u64 + 1),
        None => (METHODS.iter().position(|(k, _)| *k == m).unwrap_or(99), 0),
    }
}

fn method_title(m: &str) -> String {
    if let Some(n) = binary_force(m) {
        return format!("Binary gripper ({n} N)");
    }
    METHODS
        .iter()
        .find(|(k, _)| *k == m)
        .map_or_else(|| m.to_string(), |(_, t)| t.to_string())
}

/// (task, method, policy.onnx) found under `root`.
pub fn discover(root: &Path, tasks: &[String]) -> anyhow::Result<Vec<(Task, String, PathBuf)>> {
    let wanted: Vec<Task> = tasks
        .iter()
        .map(|t| Task::parse(t))
        .collect::<Result<_, _>>()?;
    if root.join("policy.onnx").is_file() {
        let [task] = wanted.as_slice() else {
            bail!(
                "{} is one policy: name its task with --tasks (one of bread, cups, egg, chips, cap)",
                root.display()
            );
        };
        let card = feelforce_policy::runtime::OrtPolicy::load(&root.join("policy.onnx"), 1)?;
        let method = card.card().model.action_space.name().to_string();
        return Ok(vec![(*task, method, root.join("policy.onnx"))]);
    }
    let mut found = Vec::new();
    for task in Task::ALL {
        if !wanted.is_empty() && !wanted.contains(&task) {
            continue;
        }
        let dir = root.join(task.name());
        let Ok(rd) = std::fs::read_dir(&dir) else {
            continue;
        };
        let mut methods: Vec<(String, PathBuf)> = rd
            .flatten()
            .filter(|e| e.path().join("policy.onnx").is_file())
            .map(|e| {
                (
                    e.file_name().to_string_lossy().into_owned(),
                    e.path().join("policy.onnx"),
                )
            })
            .collect();
        methods.sort();
        found.extend(methods.into_iter().map(|(m, p)| (task, m, p)));
    }
    if found.is_empty() {
        bail!(
            "no policies under {}: expected <task>/<method>/policy.onnx (feelforce demo writes them) or a policy folder",
            root.display()
        );
    }
    Ok(found)
}

/// One row of the table: a task, or a task under a disturbance.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Row {
    task: Task,
    disturbance: Option<&'static str>,
}

/// A finished trial.
pub struct Done {
    row_task: Task,
    disturbance: Option<&'static str>,
    method: String,
    result: TrialResult,
}

fn cell(results: &[&Done]) -> String {
    let n = results.len();
    let ok = results
        .iter()
        .filter(|d| d.result.outcome == Outcome::Success)
        .count();
    let mut causes: BTreeMap<Outcome, usize> = BTreeMap::new();
    for d in results {
        if d.result.outcome != Outcome::Success {
            *causes.entry(d.result.outcome).or_default() += 1;
        }
    }
    let why: Vec<String> = causes
        .iter()
        .map(|(o, c)| format!("{} {c}", o.name()))
        .collect();
    if why.is_empty() {
        format!("{ok}/{n}")
    } else {
        format!("{ok}/{n} ({})", why.join(", "))
    }
}

/// The paper's Table 1 layout as markdown.
pub fn table(done: &[Done]) -> String {
    let mut methods: Vec<String> = Vec::new();
    for d in done {
        if !methods.contains(&d.method) {
            methods.push(d.method.clone());
        }
    }
    methods.sort_by_key(|m| method_order(m));
    let mut rows: Vec<Row> = done
        .iter()
        .map(|d| Row {
            task: d.row_task,
            disturbance: d.disturbance,
        })
        .collect();
    rows.sort();
    rows.dedup();
    let mut s = String::from("| Task |");
    for m in &methods {
        s.push_str(&format!(" {} |", method_title(m)));
    }
    s.push_str("\n|---|");
    s.push_str(&"---|".repeat(methods.len()));
    s.push('\n');
    for r in &rows {
        let name = match r.disturbance {
            Some(d) => format!("{} (disturbance: {d})", r.task.title()),
            None => r.task.title().to_string(),
        };
        s.push_str(&format!("| {name} |"));
        for m in &methods {
            let here: Vec<&Done> = done
                .iter()
                .filter(|d| {
                    d.row_task == r.task && d.disturbance == r.disturbance && &d.method == m
                })
                .collect();
            s.push_str(&format!(
                " {} |",
                if here.is_empty() {
                    "-".into()
                } else {
                    cell(&here)
                }
            ));
        }
        s.push('\n');
    }
    s.push_str("| **Overall** (undisturbed) |");
    for m in &methods {
        let here: Vec<&Done> = done
            .iter()
            .filter(|d| d.disturbance.is_none() && &d.method == m)
            .collect();
        let ok = here
            .iter()
            .filter(|d| d.result.outcome == Outcome::Success)
            .count();
        let pct = if here.is_empty() {
            0.0
        } else {
            100.0 * ok as f64 / here.len() as f64
        };
        s.push_str(&format!(" {ok}/{} ({pct:.0}%) |", here.len()));
    }
    s.push('\n');
    s
}

/// The results, one row per trial: deterministic per seed with the in-process runner.
fn csv(done: &[Done]) -> String {
    let mut s =
        String::from("task,disturbance,method,seed,outcome,success,max_force_n,limited_targets\n");
    for d in done {
        s.push_str(&format!(
            "{},{},{},{},{},{},{:.3},{}\n",
            d.row_task,
            d.disturbance.unwrap_or(""),
            d.method,
            d.result.spec.seed,
            d.result.outcome.name(),
            d.result.outcome == Outcome::Success,
            d.result.max_force_n,
            d.result.limited
        ));
    }
    s
}

/// Measured compute times (they vary run to run): the policy node's step, median and worst.
fn timings(done: &[Done]) -> String {
    let mut s = String::from(
        "task,disturbance,method,seed,policy_steps,policy_step_p50_ms,policy_step_max_ms\n",
    );
    for d in done {
        let mut ms = d.result.step_ms.clone();
        ms.sort_by(f64::total_cmp);
        let p50 = ms.get(ms.len() / 2).copied().unwrap_or(f64::NAN);
        let max = ms.last().copied().unwrap_or(f64::NAN);
        s.push_str(&format!(
            "{},{},{},{},{},{p50:.3},{max:.3}\n",
            d.row_task,
            d.disturbance.unwrap_or(""),
            d.method,
            d.result.spec.seed,
            ms.len()
        ));
    }
    s
}

fn plot_trial(path: &Path, d: &Done) -> anyhow::Result<()> {
    let tr = &d.result.trace;
    let pts = |f: &dyn Fn(&feelforce_eval::TraceRow) -> f64| -> Vec<(f64, f64)> {
        tr.iter().map(|r| (r.t_s, f(r))).collect()
    };
    let target = pts(&|r| r.force_target);
    let measured = pts(&|r| r.force_measured);
    let grasp = pts(&|r| if r.grasping { 1.0 } else { 0.0 });
    let width = pts(&|r| r.width_m * 100.0);
    let z = pts(&|r| r.tcp_z_m * 100.0);
    let yaw = pts(&|r| r.tcp_yaw_rad * 10.0);
    // the fingertip's force is in newtons (deploy-sim.yml calibrates its AnySkin)
    let object = pts(&|r| r.object_force_n);
    let limit: Vec<(f64, f64)> = d
        .row_task
        .crush_n()
        .map(|c| tr.iter().map(|r| (r.t_s, c)).collect())
        .unwrap_or_default();
    let title = format!(
        "{} / {} / seed {}: {} (max {:.1} N on the object)",
        d.row_task,
        method_title(&d.method),
        d.result.spec.seed,
        d.result.outcome.name(),
        d.result.max_force_n
    );
    panels(
        path,
        &title,
        "simulated time (s)",
        &[
            Panel {
                y_label: "fingertip force (N; sensor units without FF_SIM_SKIN_CALIBRATION)",
                series: vec![
                    Series {
                        name: "measured",
                        points: &measured,
                        color: RGBColor(200, 60, 40),
                        markers: false,
                    },
                    Series {
                        name: "policy's target",
                        points: &target,
                        color: RGBColor(40, 90, 200),
                        markers: false,
                    },
                    Series {
                        name: "on the object (physics)",
                        points: &object,
                        color: RGBColor(240, 160, 40),
                        markers: false,
                    },
                    Series {
                        name: "crush limit",
                        points: &limit,
                        color: RGBColor(0, 0, 0),
                        markers: false,
                    },
                ],
            },
            Panel {
                y_label: "gripper",
                series: vec![
                    Series {
                        name: "grasp (policy)",
                        points: &grasp,
                        color: RGBColor(30, 150, 60),
                        markers: false,
                    },
                    Series {
                        name: "opening (cm)",
                        points: &width,
                        color: RGBColor(120, 60, 160),
                        markers: false,
                    },
                    Series {
                        name: "TCP height (cm)",
                        points: &z,
                        color: RGBColor(90, 90, 90),
                        markers: false,
                    },
                    Series {
                        name: "TCP turn about the vertical (rad x 10)",
                        points: &yaw,
                        color: RGBColor(200, 120, 0),
                        markers: false,
                    },
                ],
            },
        ],
    )
}

/// Runs the trials; returns them (for `feelforce demo`) after printing and writing the table.
pub fn run(a: &EvalArgs) -> anyhow::Result<Vec<Done>> {
    if a.trials == 0 || a.jobs == 0 {
        bail!("--trials and --jobs must be at least 1");
    }
    feelforce_sim::PandaAssets::from_env()?;
    let found = discover(&a.policies, &a.tasks)?;
    let disturbances: Vec<Disturbance> = a
        .disturb
        .iter()
        .map(|d| Disturbance::parse(d))
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("--disturb: {e}"))?;
    let dataflow = match &a.dataflow {
        Some(p) => p.clone(),
        None => default_dataflow()?,
    };
    let registry = feelforce_nodes::Nodes;
    let mut flow = Dataflow::load(&dataflow)?;
    if a.oracle_perception {
        oracle_perception(&mut flow)?;
    }
    flow.check(&|n| registry.spec(n))?;
    let bin_dir = std::env::current_exe()?
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    check_binary_forces(&a.binary_force_n)?;
    // the binary gripper's sweep: its policies again, once per grasp force
    let mut found = found;
    let sweep: Vec<_> = found
        .iter()
        .filter(|(_, m, _)| m == "binary_gripper")
        .flat_map(|(t, _, p)| {
            a.binary_force_n
                .iter()
                .map(move |n| (*t, binary_at(*n), p.clone()))
        })
        .collect();
    found.extend(sweep);
    // the tracker's annotation per task, checked before any trial
    let mut annotations = std::collections::BTreeMap::new();
    for (task, _, _) in &found {
        if !annotations.contains_key(task) {
            annotations.insert(*task, tracker_annotation(&flow, a.scene.as_deref(), *task)?);
        }
    }
    // (task, disturbance, method, policy, seed)
    let mut jobs = Vec::new();
    for (task, method, policy) in &found {
        for i in 0..a.trials {
            jobs.push((
                *task,
                None,
                method.clone(),
                policy.clone(),
                a.first_seed + i,
            ));
        }
        if *task == Task::Chips {
            for d in &disturbances {
                for i in 0..a.trials {
                    jobs.push((
                        *task,
                        Some(*d),
                        method.clone(),
                        policy.clone(),
                        a.first_seed + i,
                    ));
                }
            }
        }
    }
    let out = a.out.clone().unwrap_or_else(|| a.policies.join("eval"));
    let plots = out.join("plots");
    std::fs::create_dir_all(&plots).with_context(|| format!("creating {}", plots.display()))?;
    // Two in-process trials rendering their cameras at once crashed the process once (SIGSEGV
    // in the CI rehearsal of tests/demo.rs, 2026-12-18; the cause is not found): trials that
    // render run one at a time in one process (under dora each node is its own process)
    let renders = flow.nodes_running("ff-sim").iter().any(|id| {
        flow.node(id).is_some_and(|n| {
            n.env_strings()
                .get("FF_SIM_CAMERA_HZ")
                .is_none_or(|hz| hz.trim().parse::<f64>().map_or(true, |v| v > 0.0))
        })
    });
    let parallel_jobs = if renders && a.jobs > 1 && matches!(a.runner, Runner::InProcess) {
        println!("(the simulator renders its cameras: in-process trials run one at a time)");
        1
    } else {
        a.jobs
    };
    println!(
        "evaluating {} policies: {} trials ({} per task and method), {} at a time",
        found.len(),
        jobs.len(),
        a.trials,
        parallel_jobs
    );
    let b = bar(jobs.len() as u64, "trials");
    // each trial: its result (or why it failed to run) and any plot error
    let results = parallel(
        &jobs,
        parallel_jobs,
        &b,
        |(task, dist, method, policy, seed)| {
            let spec = TrialSpec {
                duration_s: a.duration_s,
                disturbance: *dist,
                binary_force_n: binary_force(method),
                annotation: annotations.get(task).cloned().flatten(),
                ..TrialSpec::new(*task, *seed)
            };
            let name = format!(
                "{task}{}_{method}_{seed:04}",
                dist.map(|d| format!("_{}", d.name())).unwrap_or_default()
            );
            let trial_dir = out.join("trials").join(&name);
            let run = || -> anyhow::Result<TrialResult> {
                if trial_dir.exists() {
                    std::fs::remove_dir_all(&trial_dir)?;
                }
                std::fs::create_dir_all(&trial_dir)?;
                let r = match a.runner {
                    Runner::InProcess => {
                        feelforce_eval::run_trial(&flow, &registry, policy, &spec, &trial_dir)?
                    }
                    Runner::Dora => feelforce_eval::run_trial_dora(
                        &flow, &registry, policy, &spec, &trial_dir, &bin_dir,
                    )?,
                };
                if !a.keep_trials {
                    std::fs::remove_dir_all(&trial_dir).ok();
                }
                Ok(r)
            };
            let result = match run() {
                Ok(r) => r,
                Err(e) => return (None, vec![format!("{task} {method} seed {seed}: {e:#}")]),
            };
            let d = Done {
                row_task: *task,
                disturbance: dist.map(Disturbance::name),
                method: method.clone(),
                result,
            };
            let mut errors = Vec::new();
            if !a.no_plots
                && let Err(e) = plot_trial(&plots.join(format!("{name}.png")), &d)
            {
                errors.push(format!("plot: {e:#}"));
            }
            b.set_message(format!(
                "{task} {method} seed {seed}: {}",
                d.result.outcome.name()
            ));
            (Some(d), errors)
        },
    );
    b.finish_and_clear();
    let mut done: Vec<Done> = Vec::new();
    let mut errors: Vec<String> = Vec::new();
    for (d, e) in results {
        done.extend(d);
        errors.extend(e);
    }
    if !errors.is_empty() {
        bail!(
            "{} trial(s) failed to run:\n  {}",
            errors.len(),
            errors.join("\n  ")
        );
    }
    done.sort_by(|x, y| {
        (x.row_task, x.disturbance, &x.method, x.result.spec.seed).cmp(&(
            y.row_task,
            y.disturbance,
            &y.method,
            y.result.spec.seed,
        ))
    });
    let t = table(&done);
    println!("\n{t}");
    let header = format!(
        "# feelforce eval\n\n`feelforce eval {}` ({} trials per task and method, seeds {}..{}, {} s each; dataflow {}, {} runner)\n\n",
        a.policies.display(),
        a.trials,
        a.first_seed,
        a.first_seed + a.trials - 1,
        a.duration_s,
        dataflow.display(),
        match a.runner {
            Runner::InProcess => "in-process",
            Runner::Dora => "dora",
        }
    );
    std::fs::write(out.join("results.md"), header + &t)?;
    std::fs::write(out.join("results.csv"), csv(&done))?;
    std::fs::write(out.join("timings.csv"), timings(&done))?;
    if !a.keep_trials {
        std::fs::remove_dir(out.join("trials")).ok();
    }
    println!(
        "wrote {}/results.md, results.csv{}",
        out.display(),
        if a.no_plots {
            ""
        } else {
            " and plots/ (force and gripper per trial)"
        }
    );
    Ok(done)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The oracle ablation of the shipped deploy-sim.yml: no tracker, the triangulator on the
    /// simulator's projected points with its queue settings, no cameras rendered; the rest
    /// as shipped, and the graph still checks.
    #[test]
    fn oracle_perception_takes_the_tracker_out_of_the_shipped_graph() {
        let shipped = default_dataflow().unwrap();
        let mut flow = Dataflow::load(&shipped).unwrap();
        let before = flow.clone();
        assert_eq!(flow.nodes_running("ff-point-tracker").len(), 1);
        oracle_perception(&mut flow).unwrap();
        assert!(flow.nodes_running("ff-point-tracker").is_empty());
        let tri = &flow.nodes_running("ff-triangulator")[0];
        let input = &flow.node(tri).unwrap().inputs["scene"];
        assert_eq!(input.source(), "sim/scene_keypoints");
        assert_eq!(input, &{
            let mut d = before.node(tri).unwrap().inputs["scene"].clone();
            if let feelforce_graph::InputDecl::Long { source, .. } = &mut d {
                *source = "sim/scene_keypoints".into();
            }
            d
        });
        assert_eq!(
            flow.node("sim").unwrap().env_strings()["FF_SIM_CAMERA_HZ"],
            "0"
        );
        assert_eq!(flow.nodes.len() + 1, before.nodes.len());
        let registry = feelforce_nodes::Nodes;
        flow.check(&|n| registry.spec(n)).unwrap();
        // a graph without a simulator is named
        let mut none = flow.clone();
        none.remove_node("sim").unwrap();
        let e = oracle_perception(&mut none).unwrap_err().to_string();
        assert!(e.contains("one ff-sim node"), "{e}");
    }

    /// A tracker's annotation must be the task's: the shipped one (bread's) is refused for
    /// another task, naming both point lists and --scene.
    #[test]
    fn the_trackers_annotation_must_be_the_tasks() {
        let flow = Dataflow::load(&default_dataflow().unwrap()).unwrap();
        assert_eq!(tracker_annotation(&flow, None, Task::Bread).unwrap(), None);
        let e = format!(
            "{:#}",
            tracker_annotation(&flow, None, Task::Chips).unwrap_err()
        );
        assert!(e.contains("sim-scene.yml") && e.contains("--scene"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let e = format!(
            "{:#}",
            tracker_annotation(&flow, Some(dir.path()), Task::Egg).unwrap_err()
        );
        assert!(
            e.contains("egg/scene.yml") && e.contains("--scene DIR"),
            "{e}"
        );
    }
}
