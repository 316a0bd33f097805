//! `feelforce sim`: the simulator's calibration and synthetic demonstrations.
//!
//! Human demos run `dataflows/collect-sim.yml` once per seed (`dora run`, the task and seed set
//! in the graph's env, the recording named by the seed); robot-teleoperation demos run in this
//! process (feelforce-eval's `robot_demo`) and go through the dataset writer.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, bail};
use feelforce_sim::{PandaAssets, Task};
use indicatif::{ProgressBar, ProgressStyle};

use crate::preprocess::{absolute, merge, node_path};

const COLLECT_SIM: &str = include_str!("../../dataflows/collect-sim.yml");

#[derive(Debug, clap::Subcommand)]
pub enum SimCommand {
    /// Write the simulated cameras as a calibration YAML (robot base frame).
    Calibration {
        /// Output file.
        #[arg(long, default_value = "calibration.yml")]
        out: PathBuf,
    },
    /// Calibrate a simulated AnySkin as on the rig: press its pad onto a scale from 0 to 20 N
    /// and back (1 N levels), pair each frame's sensor norm (ff-glove-source's baseline rule)
    /// with the scale's reading, write the pairs as CSV and fit them with `feelforce
    /// force-calibration` (degree 3: the pads saturate).
    ForceCalibration {
        /// The sensor: glove (the human thumb's skin) or robot_finger (the Franka fingertip's).
        #[arg(long, value_parser = ["glove", "robot_finger"])]
        sensor: String,
        /// Output YAML (FF_GLOVE_CALIBRATION of ff-glove-source, FF_SIM_SKIN_CALIBRATION of
        /// ff-sim).
        #[arg(long)]
        out: PathBuf,
        /// Keep the pairs (CSV `sensor_norm,newtons`) in this file.
        #[arg(long)]
        pairs: Option<PathBuf>,
    },
    /// The MPL hand (the synthetic human's hand to come, issue #21) posed where the demos
    /// grasp, rendered by both cameras, through the hand detector: how often it is found and
    /// how far its landmarks are from the model's joints.
    HandCheck(crate::hand_check::HandCheckArgs),
    /// How the real perception did on rendered demos (`demos --rendered`, then `feelforce
    /// preprocess --annotation`): the hand detector's hit rate and keypoint error and the
    /// point tracker's error, against the simulator's truth recorded beside the images.
    Perception(crate::perception::PerceptionArgs),
    /// The scene annotation of a rendered demo (what `demos --rendered` writes beside its
    /// demos): the task's object points where the simulator's geometry puts them on the demo's
    /// first frame of each camera, standing in for a person's clicks in `feelforce annotate`;
    /// written with the frames (`<out stem>.camera_N.png`) beside it.
    Annotation {
        /// A rendered demo of the task (`demos --rendered`).
        demo: PathBuf,
        /// Its task.
        #[arg(long, value_parser = ["bread", "cups", "egg", "chips", "cap"])]
        task: String,
        /// Its seed (the layout of its scene).
        #[arg(long)]
        seed: u64,
        /// Output YAML.
        #[arg(long)]
        out: PathBuf,
    },
    /// Synthetic demonstrations of a task: human demos as recordings (collect-sim.yml, one
    /// `dora run` per seed) plus `calibration.yml`, or with `--robot` scripted robot
    /// teleoperation demos as one LeRobot v3 dataset.
    Demos(DemosArgs),
}

#[derive(Debug, clap::Args)]
pub struct DemosArgs {
    /// Task: bread, cups, egg, chips or cap.
    #[arg(long, value_parser = ["bread", "cups", "egg", "chips", "cap"])]
    pub task: String,
    /// Number of demos (seeds first-seed, first-seed + 1, ...).
    #[arg(long, default_value_t = 30)]
    pub count: u64,
    /// First seed.
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Output folder (human: recordings + calibration.yml; robot: the dataset).
    #[arg(long)]
    pub out: PathBuf,
    /// Robot teleoperation instead of a human hand.
    #[arg(long)]
    pub robot: bool,
    /// Grasp force of the robot's gripper in teleoperation, N per finger (default: the middle
    /// of the task's safe window, as an operator sets the Franka Hand's force for the object:
    /// demos that succeed).
    #[arg(long)]
    pub grasp_force_n: Option<f64>,
    /// No force calibration: the glove's (human) or the fingertip's (robot) force stays in
    /// raw sensor units (the ablation of README's "Two AnySkins").
    #[arg(long)]
    pub no_force_calibration: bool,
    /// Demos recorded at once.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Render both cameras at 30 Hz into the recordings (human demos; the MPL hand), and write
    /// the scene annotation `scene.yml` (with its frames) on the first demo's first frames,
    /// for `feelforce preprocess --annotation` through dataflows/preprocess.yml.
    #[arg(long)]
    pub rendered: bool,
}

pub fn run(cmd: SimCommand) -> anyhow::Result<()> {
    match cmd {
        SimCommand::Calibration { out } => {
            write_calibration(&out)?;
            println!("wrote {}", out.display());
            Ok(())
        }
        SimCommand::ForceCalibration { sensor, out, pairs } => {
            let keep = pairs.is_some();
            let pairs = pairs.unwrap_or_else(|| {
                std::env::temp_dir().join(format!("ff-{sensor}-pairs-{}.csv", std::process::id()))
            });
            let r = skin_calibration(&sensor, &out, &pairs);
            if !keep {
                std::fs::remove_file(&pairs).ok();
            }
            r
        }
        SimCommand::Annotation {
            demo,
            task,
            seed,
            out,
        } => {
            scene_annotation(Task::parse(&task)?, seed, &demo, &out)?;
            println!("wrote {} (and its frames beside it)", out.display());
            Ok(())
        }
        SimCommand::HandCheck(a) => crate::hand_check::run(&a).map(|_| ()),
        SimCommand::Perception(a) => crate::perception::run(&a).map(|_| ()),
        SimCommand::Demos(a) => {
            let task = Task::parse(&a.task)?;
            if a.robot && a.rendered {
                bail!("--rendered is for human demos (the robot demos are written as a dataset)");
            }
            if a.robot {
                robot_demos(task, &a).map(|_| ())
            } else {
                human_demos(task, &a).map(|_| ())
            }
        }
    }
}

/// The scene annotation beside rendered human demos.
pub const SCENE_ANNOTATION: &str = "scene.yml";

/// The simulated person's width map for the continuous gripper ("CLOSED,OPEN" tip distances,
/// as `feelforce preprocess --gripper-width-m` takes them): closed with the pads touching
/// (the tips' keypoints sit on the finger axes, one finger radius inside each pad), open at
/// the drawn MPL hand's widest pinch (its measured pinch table).
pub fn human_width_map_m(task: Task) -> anyhow::Result<(f64, f64)> {
    let mut spec = feelforce_sim::TaskSetup::new(task, 1).scene(true);
    spec.human_hand_mpl = true;
    let sim = feelforce_sim::Sim::new(&PandaAssets::from_env()?, &spec)?;
    let (_, open) = sim
        .human_pinch_table()
        .and_then(|t| t.tip_distance_range_m())
        .context("the MPL hand's pinch table is empty")?;
    let closed = 2.0 * feelforce_sim::scene::HUMAN_FINGER_RADIUS_M;
    anyhow::ensure!(
        open > closed,
        "the MPL hand opens its tips {open} m apart, not more than the closed {closed} m"
    );
    Ok((closed, open))
}

/// The scene annotation of a task, as a person makes it in `feelforce annotate` on the first
/// frame of one demo: each scene point (the task's object points, named by their bodies)
/// where the simulator's geometry puts it in that frame of each camera (projected, no
/// noise), written with the frames beside it. `recording` is the demo of `seed`.
pub fn scene_annotation(task: Task, seed: u64, recording: &Path, out: &Path) -> anyhow::Result<()> {
    use feelforce_scene::annotation::{AnnotatedPoint, Annotation, CameraAnnotation};
    let frames = crate::annotate::frames_of(recording, 0)?;
    let setup = feelforce_sim::TaskSetup::new(task, seed);
    let mut spec = setup.scene(true);
    spec.human_hand_mpl = true;
    let sim = feelforce_sim::Sim::new(&PandaAssets::from_env()?, &spec)?;
    let calib = feelforce_sim::observe::calibration(&spec)?;
    let base_from_world = feelforce_sim::observe::world_from_base(&spec).inverse();
    let names = setup.object_point_names();
    let points = setup.object_points(&sim)?;
    let mut cameras = std::collections::BTreeMap::new();
    for (cam, c) in &calib.cameras {
        if !frames.contains_key(cam) {
            bail!("{}: no frame of camera {cam}", recording.display());
        }
        let mut pts = Vec::new();
        for (name, p) in names.iter().zip(&points) {
            let px = c
                .project(&(base_from_world * p))
                .with_context(|| format!("{name} is behind camera {cam}"))?;
            pts.push(AnnotatedPoint {
                name: (*name).to_string(),
                u_px: px.x,
                v_px: px.y,
                confidence: None,
                needs_review: false,
            });
        }
        cameras.insert(
            cam.clone(),
            CameraAnnotation {
                width: c.width,
                height: c.height,
                image: None,
                stamp_ns: None,
                points: pts,
            },
        );
    }
    let mut ann = Annotation {
        version: feelforce_scene::annotation::VERSION,
        // the demo's file name: the annotation is shipped and moved with its demos
        source: recording
            .file_name()
            .map(|n| n.to_string_lossy().into_owned()),
        frame_index: 0,
        cameras,
    };
    let encoded = crate::annotate::encode_frames(&frames)?;
    crate::annotate::write_with_frames(&mut ann, out, &encoded)
}

/// The glove's force calibration beside the human demos.
pub const GLOVE_CALIBRATION: &str = "glove-force.yml";

/// Seed of the simulated scale presses (the shipped calibrations are reproducible).
const SCALE_SEED: u64 = 20;

/// The calibration press of simulated sensor `sensor` (glove, robot_finger):
/// `(sensor_norm, newtons)` per frame after the baseline, the norm taken as ff-glove-source
/// does (magnetometer 0, baseline of the first 5 frames) and rounded to the 4 decimals the CSV
/// holds, so a fit of these pairs is the fit of the file.
pub fn scale_pairs(sensor: &str) -> anyhow::Result<Vec<(f64, f64)>> {
    let model = feelforce_sim::SkinModel::preset(sensor)
        .with_context(|| format!("sensor {sensor:?}: glove or robot_finger"))?;
    let levels = feelforce_sim::skin::scale_levels(20.0, 20);
    let frames = feelforce_sim::skin::scale_press(&model, &levels, 5, 20, 100.0, SCALE_SEED);
    let mut est = feelforce_anyskin::force::ForceEstimator::new(0, 5)?;
    let mut pairs = Vec::new();
    for (newtons, frame) in &frames {
        if let Some(norm) = est.push(frame)? {
            pairs.push((format!("{norm:.4}").parse().unwrap_or(norm), *newtons));
        }
    }
    Ok(pairs)
}

/// The force calibration of simulated sensor `sensor` (glove, robot_finger), in memory: the
/// same fit as [`skin_calibration`] writes.
pub fn calibrate_skin(
    sensor: &str,
) -> anyhow::Result<feelforce_anyskin::calibration::ForceCalibration> {
    Ok(feelforce_anyskin::calibration::ForceCalibration::fit(
        &scale_pairs(sensor)?,
        3,
    )?)
}

/// The force calibration of simulated sensor `sensor` (glove, robot_finger): its scale press's
/// pairs to `pairs`, fitted by `feelforce force-calibration` (degree 3) into `out`.
pub fn skin_calibration(sensor: &str, out: &Path, pairs: &Path) -> anyhow::Result<()> {
    let mut csv = String::from("sensor_norm,newtons\n");
    for (x, n) in scale_pairs(sensor)? {
        csv.push_str(&format!("{x:.4},{n}\n"));
    }
    for p in [out, pairs] {
        if let Some(d) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
        }
    }
    std::fs::write(pairs, csv).with_context(|| format!("writing {}", pairs.display()))?;
    crate::calibrate::force_calibration(pairs, 3, out)
}

/// Writes the simulated cameras' calibration.
pub fn write_calibration(out: &Path) -> anyhow::Result<()> {
    let spec = feelforce_sim::SceneSpec::default();
    let calib = feelforce_sim::observe::calibration(&spec)?;
    if let Some(d) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d)?;
    }
    std::fs::write(out, calib.to_yaml()).with_context(|| format!("writing {}", out.display()))
}

pub fn bar(n: u64, prefix: &str) -> ProgressBar {
    let b = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        ProgressBar::new(n)
    } else {
        ProgressBar::hidden()
    };
    b.set_style(
        ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} {msg} {elapsed}")
            .expect("template")
            .progress_chars("=> "),
    );
    b.set_prefix(prefix.to_string());
    b
}

/// Runs `work` on every item, `jobs` at a time, advancing `bar` after each; the results in
/// the items' order.
pub fn parallel<T: Sync, R: Send>(
    items: &[T],
    jobs: usize,
    bar: &ProgressBar,
    work: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<(usize, R)>> = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..jobs.min(items.len()) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(item) = items.get(i) else { break };
                    let r = work(item);
                    out.lock().expect("lock").push((i, r));
                    bar.inc(1);
                }
            });
        }
    });
    let mut v = out.into_inner().expect("lock");
    v.sort_by_key(|(i, _)| *i);
    v.into_iter().map(|(_, r)| r).collect()
}

/// The collection graph for one demo: task, seed, the recording's path and the cameras'
/// calibration (the copy beside the demos: the graph runs in a work folder) filled in.
fn collect_yaml(
    task: Task,
    seed: u64,
    recording: &Path,
    calibration: &Path,
    glove_calibration: Option<&Path>,
    rendered: bool,
) -> anyhow::Result<String> {
    let mut doc: serde_yaml::Value = serde_yaml::from_str(COLLECT_SIM)?;
    let nodes = doc
        .get_mut("nodes")
        .and_then(|n| n.as_sequence_mut())
        .context("collect-sim.yml has no nodes")?;
    for node in nodes {
        let id = node
            .get("id")
            .and_then(|i| i.as_str())
            .unwrap_or("")
            .to_string();
        let env = node
            .get_mut("env")
            .and_then(|e| e.as_mapping_mut())
            .with_context(|| format!("collect-sim.yml: node {id} has no env"))?;
        match id.as_str() {
            "sim" => {
                env.insert("FF_SIM_TASK".into(), task.name().into());
                env.insert("FF_SIM_SEED".into(), seed.to_string().into());
                if !rendered {
                    // the oracle-perception ablation: no images; the projected keypoints are
                    // the input, with a detector's noise and misses
                    env.insert("FF_SIM_CAMERA_HZ".into(), "0".into());
                    env.insert("FF_SIM_KEYPOINT_NOISE_PX".into(), "1".into());
                    env.insert("FF_SIM_KEYPOINT_DROPOUT".into(), "0.02".into());
                }
            }
            "glove" => match glove_calibration {
                Some(c) => {
                    env.insert(
                        "FF_GLOVE_CALIBRATION".into(),
                        c.display().to_string().into(),
                    );
                }
                None => {
                    env.remove("FF_GLOVE_CALIBRATION");
                }
            },
            "recorder" => {
                env.insert(
                    "FF_RECORDER_PATH".into(),
                    recording.display().to_string().into(),
                );
                env.insert(
                    "FF_RECORDER_CALIBRATION".into(),
                    calibration.display().to_string().into(),
                );
            }
            _ => {}
        }
    }
    Ok(serde_yaml::to_string(&doc)?)
}

/// Records the human demos; returns their paths.
pub fn human_demos(task: Task, a: &DemosArgs) -> anyhow::Result<Vec<PathBuf>> {
    PandaAssets::from_env()?;
    if a.jobs == 0 || a.count == 0 {
        bail!("--jobs and --count must be at least 1");
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let out = absolute(&a.out)?;
    write_calibration(&out.join("calibration.yml"))?;
    // the glove's force calibration, as on the rig: a press on a scale, fitted
    skin_calibration(
        "glove",
        &out.join(GLOVE_CALIBRATION),
        &out.join("glove-force-pairs.csv"),
    )?;
    let path = node_path()?;
    let seeds: Vec<u64> = (a.first_seed..a.first_seed + a.count).collect();
    let b = bar(seeds.len() as u64, &format!("{task} demos"));
    let results = parallel(&seeds, a.jobs, &b, |&seed| {
        let rec = out.join(format!("{task}_{seed:04}.mcap"));
        record_one(
            task,
            seed,
            &rec,
            &out,
            &path,
            !a.no_force_calibration,
            a.rendered,
        )
        .map(|()| rec)
        .map_err(|e| format!("seed {seed}: {e:#}"))
    });
    b.finish_and_clear();
    let (files, failures): (Vec<_>, Vec<_>) = results.into_iter().partition(Result::is_ok);
    let failures: Vec<String> = failures.into_iter().filter_map(Result::err).collect();
    if !failures.is_empty() {
        bail!(
            "{} demo(s) failed:\n  {}",
            failures.len(),
            failures.join("\n  ")
        );
    }
    let files: Vec<PathBuf> = files.into_iter().filter_map(Result::ok).collect();
    if a.rendered {
        let ann = out.join(SCENE_ANNOTATION);
        scene_annotation(task, a.first_seed, &files[0], &ann)?;
        println!("{task}: the scene annotation {}", ann.display());
    }
    println!(
        "{task}: {} human demos in {} (+ calibration.yml, {GLOVE_CALIBRATION})",
        files.len(),
        out.display()
    );
    Ok(files)
}

fn record_one(
    task: Task,
    seed: u64,
    rec: &Path,
    out: &Path,
    path: &std::ffi::OsStr,
    calibrated: bool,
    rendered: bool,
) -> anyhow::Result<()> {
    let work = out.join(".work").join(format!("{task}_{seed:04}"));
    // a failed run's folder: its glove port link may name a pty another job has now
    if work.exists() {
        std::fs::remove_dir_all(&work)?;
    }
    std::fs::create_dir_all(&work)?;
    std::fs::write(
        work.join("collect-sim.yml"),
        collect_yaml(
            task,
            seed,
            rec,
            &out.join("calibration.yml"),
            calibrated.then(|| out.join(GLOVE_CALIBRATION)).as_deref(),
            rendered,
        )?,
    )?;
    let log = work.join("dora.log");
    let status = std::process::Command::new("dora")
        .args(["run", "collect-sim.yml", "--stop-after", "300s"])
        .current_dir(&work)
        .env("PATH", path)
        .stdout(std::fs::File::create(&log)?)
        .stderr(std::fs::File::create(work.join("dora.err"))?)
        .status()
        .context("running dora (is it on PATH? `. ./.env.sh`)")?;
    if !status.success() || !rec.is_file() {
        let err = std::fs::read_to_string(work.join("dora.err")).unwrap_or_default();
        let tail: Vec<&str> = err.lines().rev().take(5).collect();
        bail!(
            "collect-sim.yml failed ({status}); log in {}: {}",
            work.display(),
            tail.into_iter().rev().collect::<Vec<_>>().join(" | ")
        );
    }
    std::fs::remove_dir_all(&work).ok();
    Ok(())
}

/// Records robot-teleoperation demos into one dataset; returns how many went well.
pub fn robot_demos(task: Task, a: &DemosArgs) -> anyhow::Result<usize> {
    PandaAssets::from_env()?;
    if a.out.join("meta/info.json").exists() {
        bail!("{} already holds a dataset", a.out.display());
    }
    let work = PathBuf::from(format!("{}.work", a.out.display()));
    std::fs::create_dir_all(&work)?;
    let b = bar(a.count, &format!("{task} robot"));
    let mut episodes = Vec::new();
    let mut good = 0;
    let grasp_force_n = a.grasp_force_n.unwrap_or_else(|| {
        let (lo, hi) = task.safe_force_n();
        0.5 * (lo + hi)
    });
    for seed in a.first_seed..a.first_seed + a.count {
        let (mut ep, outcome) =
            crate::robot_demo::robot_demo(task, seed, grasp_force_n, !a.no_force_calibration)?;
        good += usize::from(outcome == feelforce_sim::Outcome::Success);
        let dir = work.join(format!("{task}_{seed:04}"));
        if dir.exists() {
            std::fs::remove_dir_all(&dir)?;
        }
        let opts = feelforce_lerobot::episode::EpisodeOptions::new(dir.clone(), task.title());
        feelforce_lerobot::episode::write_episode(&opts, &mut ep)?;
        episodes.push(dir);
        b.inc(1);
    }
    b.finish_and_clear();
    let frames = merge(&episodes, &a.out)?;
    std::fs::remove_dir_all(&work).ok();
    println!(
        "{task}: {} robot-teleoperation demos ({good} of them succeeded at {} N), {frames} frames in {}",
        a.count,
        grasp_force_n,
        a.out.display()
    );
    Ok(good)
}

#[cfg(test)]
mod tests {
    use feelforce_node::NodeDef;
    use feelforce_sim_node::SimNode;

    /// A demonstration starts with the person's hand at rest where both cameras see all of
    /// it: the retargeter's orientation reference is its first frame, so a hand entering the
    /// images (some points outside, or still moving to its start) would skew every frame.
    #[test]
    fn the_persons_hand_is_in_both_cameras_from_the_first_frame() {
        for task in ["bread", "cups", "egg", "chips", "cap"] {
            let mut env = feelforce_node::Env::new();
            for (k, v) in [
                ("FF_SIM_MODE", "human"),
                ("FF_SIM_TASK", task),
                ("FF_SIM_CAMERA_HZ", "0"),
                ("FF_SIM_CLOCK", "sim"),
                ("FF_SIM_KEYPOINT_NOISE_PX", "0"),
                ("FF_SIM_KEYPOINT_DROPOUT", "0"),
            ] {
                env.insert(k.into(), v.into());
            }
            let mut node = SimNode::from_env(&env, std::path::Path::new(".")).unwrap();
            let mut first = None;
            let mut later = None;
            for k in 0..30 {
                let out = node.tick(10_000_000 * (k + 1), k).unwrap();
                if !out.hand_keypoints.is_empty() {
                    if first.is_none() {
                        first = Some(out.hand_keypoints);
                    } else if k > 20 {
                        later = Some(out.hand_keypoints);
                    }
                }
            }
            let (first, later) = (first.unwrap(), later.unwrap());
            assert_eq!(first.len(), 2, "{task}: both cameras");
            for (f, l) in first.iter().zip(&later) {
                for (i, p) in f.points.iter().enumerate() {
                    assert!(
                        p.visible
                            && (10.0..630.0).contains(&p.u_px)
                            && (10.0..470.0).contains(&p.v_px),
                        "{task} {}: point {i} at ({}, {}) on the first frame",
                        f.header.frame_id,
                        p.u_px,
                        p.v_px
                    );
                    // at rest: the start's points hardly move in the next 0.2 s
                    let q = &l.points[i];
                    let moved = (p.u_px - q.u_px).hypot(p.v_px - q.v_px);
                    assert!(moved < 15.0, "{task}: point {i} moved {moved} px");
                }
            }
        }
    }
}
