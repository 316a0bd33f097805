//! `feelforce demo`: the whole loop in the simulator, one command. Per task: synthetic human
//! demos (collect-sim.yml: both cameras rendered, the glove through ff-glove-source),
//! preprocessing (the shipped preprocess.yml: the hand detector and the point tracker on the
//! images; `--oracle`: preprocess-sim.yml on the simulator's projected keypoints, the
//! ablation), a small policy per method (FTF and the paper's baselines), seeded closed-loop
//! trials, the paper's table. Every stage shows progress and keeps its results: a re-run skips
//! what is done.

use std::path::{Path, PathBuf};

use anyhow::Context;
use feelforce_sim::Task;

use crate::eval::{self, EvalArgs};
use crate::preprocess::{self, PreprocessArgs};
use crate::sim::{self, DemosArgs};
use crate::train::{self, TrainArgs};

/// The training recipe `feelforce demo` uses unless given `--config`.
const DEMO_CONFIG: &str = include_str!("../../examples/policy-sim.yml");

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Folder for everything (demos/, datasets/, policies/, policies/eval/).
    #[arg(long, default_value = "demo")]
    pub out: PathBuf,
    /// Tasks.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "bread,cups,egg,chips,cap"
    )]
    pub tasks: Vec<String>,
    /// Human demos per task (the paper: 30).
    #[arg(long, default_value_t = 10)]
    pub demos: u64,
    /// Methods: ftf, binary_gripper, continuous_gripper, ftf_masked (the paper's force-masked
    /// FTF: no force history in), ftf_robot (FTF trained on robot-teleoperation demos).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "ftf,binary_gripper,continuous_gripper"
    )]
    pub methods: Vec<String>,
    /// Training recipe (default: examples/policy-sim.yml, bundled).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Training steps (the recipe has 2000: the full table's length; the default here keeps
    /// the demo to minutes).
    #[arg(long, default_value_t = 600)]
    pub steps: u64,
    /// Trials per task and method (the paper: 15).
    #[arg(long, default_value_t = 5)]
    pub trials: u64,
    /// Disturbance tests on the chips task (hold, press, reorient).
    #[arg(long, value_delimiter = ',')]
    pub disturb: Vec<String>,
    /// Grasp force of the robot-teleoperation demos, N (default: the middle of each task's
    /// safe window, so the demos succeed and compare like with like with the human's).
    #[arg(long)]
    pub teleop_grasp_force_n: Option<f64>,
    /// The binary gripper's sweep of grasp forces beside its one fixed force, N (comma
    /// separated, e.g. 5,10,20,40,70).
    #[arg(long, value_delimiter = ',')]
    pub binary_force_n: Vec<f64>,
    /// The ablation without force calibration: the glove's and the fingertip's forces in their
    /// own raw sensor units (demos, policies and deploy-sim.yml's controller in the paper's
    /// sensor-unit settings; the dataflow is written to `<out>/deploy-sim-uncalibrated.yml`).
    #[arg(long)]
    pub no_force_calibration: bool,
    /// The ablation with oracle perception: the demos' hand keypoints and scene points are the
    /// simulator's own, projected into both cameras with 1 px noise and 2% misses, and
    /// preprocessed by preprocess-sim.yml (no images, no detector, no tracker), and the trials
    /// get the projected scene points too (`feelforce eval --oracle-perception`: no cameras,
    /// no tracker). Default: both cameras rendered, the shipped preprocess.yml as for a person's
    /// demos, and deploy-sim.yml's point tracker on the rendered cameras.
    #[arg(long)]
    pub oracle: bool,
    /// Parallel jobs (demos, preprocessing, trials).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
}

/// What a re-run into `out` reuses must have been made the same way: `file` in `out` holds
/// `value` (written on the first run); `old` is what a folder made before the file existed
/// holds, if it may be reused.
fn same_setting(
    out: &Path,
    file: &str,
    value: &str,
    old: Option<&str>,
    flag: &str,
) -> anyhow::Result<()> {
    let path = out.join(file);
    let had = match std::fs::read_to_string(&path) {
        Ok(had) => had.trim().to_string(),
        Err(_) if out.join("demos").exists() => match old {
            Some(o) => o.to_string(),
            None => anyhow::bail!(
                "{} holds demos of an earlier version ({file} not recorded; since issue #21 \
                 both skins are calibrated to newtons): use another --out",
                out.display()
            ),
        },
        Err(_) => value.to_string(),
    };
    if had != value {
        anyhow::bail!(
            "{} holds demos, datasets and policies made with {file} {had}, this run's are \
             {value} ({flag} changes them): use another --out",
            out.display()
        );
    }
    std::fs::write(&path, format!("{value}\n"))
        .with_context(|| format!("writing {}", path.display()))
}

fn stage(n: usize, of: usize, what: &str) {
    println!("\n== [{n}/{of}] {what}");
}

fn mcaps(dir: &Path) -> usize {
    std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten()
                .filter(|e| e.path().extension().is_some_and(|x| x == "mcap"))
                .count()
        })
        .unwrap_or(0)
}

pub fn run(a: &DemoArgs) -> anyhow::Result<()> {
    feelforce_sim::PandaAssets::from_env()?;
    let tasks: Vec<Task> = a
        .tasks
        .iter()
        .map(|t| Task::parse(t))
        .collect::<Result<_, _>>()?;
    for m in &a.methods {
        if ![
            "ftf",
            "binary_gripper",
            "continuous_gripper",
            "ftf_masked",
            "ftf_robot",
        ]
        .contains(&m.as_str())
        {
            anyhow::bail!(
                "method {m:?}: use ftf, binary_gripper, continuous_gripper, ftf_masked or ftf_robot"
            );
        }
    }
    // before the hours of demos and training, not at the trials
    eval::check_binary_forces(&a.binary_force_n)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    // what a re-run into this folder reuses must be in the same force units, with the same
    // perception (a folder made before the rendered path had the oracle's)
    let unit = if a.no_force_calibration {
        "raw_norm"
    } else {
        "N"
    };
    same_setting(&a.out, "force-units", unit, None, "--no-force-calibration")?;
    let perception = if a.oracle { "oracle" } else { "rendered" };
    same_setting(&a.out, "perception", perception, Some("oracle"), "--oracle")?;
    let config = match &a.config {
        Some(c) => c.clone(),
        None => {
            let c = a.out.join("policy-sim.yml");
            std::fs::write(&c, DEMO_CONFIG)?;
            c
        }
    };
    let robot = a.methods.iter().any(|m| m == "ftf_robot");
    let t0 = std::time::Instant::now();
    let mut times = StageTimes::start();
    stage(
        1,
        4,
        &format!(
            "{} synthetic human demos per task ({})",
            a.demos,
            if a.oracle {
                "oracle perception: projected keypoints"
            } else {
                "both cameras rendered"
            }
        ),
    );
    for &task in &tasks {
        let dir = a.out.join("demos").join(task.name());
        if mcaps(&dir) as u64 >= a.demos
            && dir.join("calibration.yml").is_file()
            && (a.oracle || dir.join(sim::SCENE_ANNOTATION).is_file())
        {
            println!("{task}: {} demos already in {}", a.demos, dir.display());
            continue;
        }
        sim::human_demos(
            task,
            &DemosArgs {
                task: task.name().into(),
                count: a.demos,
                first_seed: 1,
                out: dir,
                robot: false,
                grasp_force_n: a.teleop_grasp_force_n,
                no_force_calibration: a.no_force_calibration,
                jobs: a.jobs,
                rendered: !a.oracle,
            },
        )?;
    }
    times.end("demos (collect-sim.yml)");
    let graph = if a.oracle {
        "preprocess-sim.yml"
    } else {
        "preprocess.yml"
    };
    stage(2, 4, &format!("preprocessing (dataflows/{graph} per demo)"));
    for &task in &tasks {
        let dir = a.out.join("demos").join(task.name());
        let ds = a.out.join("datasets").join(task.name());
        if ds.join("meta/info.json").is_file() {
            println!("{task}: dataset already in {}", ds.display());
        } else {
            let failed = preprocess::run(PreprocessArgs {
                recordings: vec![dir.clone()],
                calibration: dir.join("calibration.yml"),
                annotation: (!a.oracle).then(|| dir.join(sim::SCENE_ANNOTATION)),
                synthetic: a.oracle,
                out: ds.clone(),
                jobs: a.jobs,
                task: Some(task.title().into()),
                session_tasks: Default::default(),
                work: None,
                timeout_s: 600,
                coordinator_port: None,
                machines: vec![],
                force: false,
                // the continuous gripper: the simulated person's range onto the gripper's
                gripper_width_m: Some(sim::human_width_map_m(task)?),
            })?;
            anyhow::ensure!(failed == 0, "{failed} {task} demo(s) failed to preprocess");
        }
        if !a.oracle {
            // the real perception against the simulator's truth, per task
            // (`<out>/perception` is the file that records the setting)
            let folder = a.out.join("perception-vs-truth");
            let json = folder.join(format!("{task}.json"));
            if !json.is_file() {
                std::fs::create_dir_all(&folder)
                    .with_context(|| format!("creating {}", folder.display()))?;
                let mut demos: Vec<PathBuf> = std::fs::read_dir(&dir)?
                    .flatten()
                    .map(|e| e.path())
                    .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
                    .collect();
                demos.sort();
                println!("{task}:");
                crate::perception::run(&crate::perception::PerceptionArgs {
                    demos,
                    work: PathBuf::from(format!("{}.work", ds.display())),
                    json: Some(json),
                })?;
            }
        }
        if robot {
            let rds = a
                .out
                .join("datasets")
                .join(format!("{}_robot", task.name()));
            if !rds.join("meta/info.json").is_file() {
                sim::robot_demos(
                    task,
                    &DemosArgs {
                        task: task.name().into(),
                        count: a.demos,
                        first_seed: 1,
                        out: rds,
                        robot: true,
                        grasp_force_n: a.teleop_grasp_force_n,
                        no_force_calibration: a.no_force_calibration,
                        jobs: 1,
                        rendered: false,
                    },
                )?;
            }
        }
    }
    times.end(match (robot, a.oracle) {
        (true, _) => "preprocessing, and robot demos",
        (false, true) => "preprocessing (preprocess-sim.yml)",
        (false, false) => "preprocessing (preprocess.yml)",
    });
    stage(3, 4, "training (one policy per task and method)");
    for &task in &tasks {
        for m in &a.methods {
            let out = a.out.join("policies").join(task.name()).join(m);
            if out.join("policy.onnx").is_file() {
                println!("{task} {m}: policy already in {}", out.display());
                continue;
            }
            let (dataset, space) = match m.as_str() {
                "ftf_masked" => (a.out.join("datasets").join(task.name()), "ftf"),
                "ftf_robot" => (
                    a.out
                        .join("datasets")
                        .join(format!("{}_robot", task.name())),
                    "ftf",
                ),
                other => (a.out.join("datasets").join(task.name()), other),
            };
            println!("{task} {m}:");
            train::run(TrainArgs {
                dataset,
                out,
                config: Some(config.clone()),
                action_space: space.into(),
                steps: Some(a.steps),
                batch: None,
                lr: None,
                seed: None,
                val_fraction: 0.1,
                // the paper's force-masked variant: FTF without the force history
                mask_force: m == "ftf_masked",
                resume: false,
            })?;
        }
    }
    times.end("training");
    stage(
        4,
        4,
        &format!("{} closed-loop trials per task and method", a.trials),
    );
    eval::run(&EvalArgs {
        policies: a.out.join("policies"),
        tasks: tasks.iter().map(|t| t.name().to_string()).collect(),
        trials: a.trials,
        first_seed: 1000,
        disturb: a.disturb.clone(),
        duration_s: 15.0,
        out: None,
        jobs: a.jobs,
        no_plots: false,
        dataflow: if a.no_force_calibration {
            Some(uncalibrated_dataflow(&a.out)?)
        } else {
            None
        },
        oracle_perception: a.oracle,
        runner: eval::Runner::InProcess,
        keep_trials: false,
        binary_force_n: a.binary_force_n.clone(),
        // the tracker's annotation of each task: the one its demos were preprocessed with
        scene: (!a.oracle).then(|| a.out.join("demos")),
    })?;
    times.end("trials (deploy-sim.yml)");
    let path = a.out.join("timings.json");
    println!("\n{}", times.table());
    std::fs::write(&path, times.json(t0.elapsed().as_secs_f64()) + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    println!(
        "feelforce demo: done in {:.0} s (stage times in {}); everything is in {}",
        t0.elapsed().as_secs_f64(),
        path.display(),
        a.out.display()
    );
    Ok(())
}

/// `dataflows/deploy-sim.yml` as it runs without force calibrations: the fingertip's force
/// in raw units and the force controller in the paper's sensor-unit settings (its node's
/// defaults; the stiffness bound in units, as before the calibration); its paths made absolute,
/// written to `<out>/deploy-sim-uncalibrated.yml`.
fn uncalibrated_dataflow(out: &Path) -> anyhow::Result<PathBuf> {
    let registry = feelforce_nodes::Nodes;
    let mut f = feelforce_graph::Dataflow::load(&eval::default_dataflow()?)?;
    f.resolve_paths(&|n| feelforce_graph::Registry::spec(&registry, n));
    for sim in f.nodes_running("ff-sim") {
        f.remove_env(&sim, "FF_SIM_SKIN_CALIBRATION")?;
    }
    for fc in f.nodes_running("ff-force-controller") {
        for k in ["FF_FORCE_KP", "FF_FORCE_EPS", "FF_FORCE_CEILING"] {
            f.remove_env(&fc, k)?;
        }
        f.set_env(&fc, "FF_FORCE_MAX_STIFFNESS", "1500")?;
    }
    let path = out.join("deploy-sim-uncalibrated.yml");
    f.save(&path)?;
    Ok(path)
}

/// Wall time of each stage of a run (a stage a re-run found done costs next to nothing).
struct StageTimes {
    since: std::time::Instant,
    stages: Vec<(&'static str, f64)>,
}

impl StageTimes {
    fn start() -> Self {
        Self {
            since: std::time::Instant::now(),
            stages: Vec::new(),
        }
    }

    /// Ends the stage running since the last call (or since the start).
    fn end(&mut self, name: &'static str) {
        let now = std::time::Instant::now();
        self.stages.push((name, (now - self.since).as_secs_f64()));
        self.since = now;
    }

    fn table(&self) -> String {
        let total: f64 = self.stages.iter().map(|s| s.1).sum();
        let mut t = String::from("| stage | wall s | share |\n|---|---:|---:|\n");
        for (name, s) in &self.stages {
            t += &format!(
                "| {name} | {s:.1} | {:.0}% |\n",
                100.0 * s / total.max(1e-9)
            );
        }
        t + &format!("| all | {total:.1} | 100% |")
    }

    fn json(&self, total_s: f64) -> String {
        let stages: Vec<serde_json::Value> = self
            .stages
            .iter()
            .map(|(n, s)| serde_json::json!({"stage": n, "wall_s": s}))
            .collect();
        serde_json::json!({"stages": stages, "total_s": total_s}).to_string()
    }
}
