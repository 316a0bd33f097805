//! `feelforce preprocess`: many human demonstrations -> one LeRobot v3 dataset.
//!
//! Each recording gets a work folder (`<out>.work/<stem>/`) holding links to the recording and
//! the calibration, the annotation (image paths made absolute) and the shipped
//! `dataflows/preprocess.yml`, run there unchanged with `dora run`; its one-episode dataset lands
//! in `episode/`. Demos run `--jobs` at a time; a demo whose work folder is complete is skipped on
//! a re-run; a failed one keeps its `dora.log`. When every demo is done the episodes are merged,
//! in the order given, into `--out`.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use feelforce_graph::Dataflow;
use feelforce_lerobot::{DEFAULT_FEATURES, Dataset, DatasetWriter, EpisodeFrames, EpisodeVideo};
use feelforce_scene::Annotation;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

/// The dataflow each demo runs (the file users run by hand, shipped in the repository).
const DATAFLOW: &str = include_str!("../../dataflows/preprocess.yml");
/// The synthetic demos' graph (keypoints already projected by the simulator).
const DATAFLOW_SIM: &str = include_str!("../../dataflows/preprocess-sim.yml");
/// Nodes the dataflow needs on PATH.
const NODES: [&str; 8] = [
    "ff-recorder",
    "ff-replay",
    "ff-keypoint-detector",
    "ff-gap-filler",
    "ff-triangulator",
    "ff-point-tracker",
    "ff-retargeter",
    "ff-dataset-writer",
];
const DONE: &str = "done";

#[derive(Debug, clap::Args)]
pub struct PreprocessArgs {
    /// Recordings (MCAP) of human demonstrations (collect-human.yml's topics: camera_1,
    /// camera_2, force), or folders of them: a session folder of `feelforce collect` (its
    /// session.yml: the kept episodes, not those marked failed or discarded, each with its
    /// session's task), else every `*.mcap` inside, in name order.
    #[arg(required = true)]
    pub recordings: Vec<PathBuf>,
    /// Camera calibration YAML.
    #[arg(long)]
    pub calibration: PathBuf,
    /// Scene annotation YAML (`feelforce annotate`); propagated to each demo by the tracker.
    #[arg(long, required_unless_present = "synthetic")]
    pub annotation: Option<PathBuf>,
    /// The recordings are synthetic demos (`feelforce sim demos`): their hand and scene
    /// keypoints are already 2D, so dataflows/preprocess-sim.yml runs (no detector, no tracker,
    /// no annotation).
    #[arg(long)]
    pub synthetic: bool,
    /// Output dataset folder (must not hold a dataset).
    #[arg(long)]
    pub out: PathBuf,
    /// Demos preprocessed at once (each is a dataflow of its own).
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Task description stored in the dataset (default: a session's task, else
    /// "demonstration").
    #[arg(long)]
    pub task: Option<String>,
    /// Tasks of recordings from session folders (filled from their session.yml).
    #[arg(skip)]
    pub session_tasks: std::collections::BTreeMap<PathBuf, String>,
    /// Work folder (default: `<out>.work`); finished demos in it are not run again.
    #[arg(long)]
    pub work: Option<PathBuf>,
    /// Longest time one demo may take, seconds.
    #[arg(long, default_value_t = 3600)]
    pub timeout_s: u64,
    /// Run the demos on a dora cluster instead of `dora run` here: the coordinator's port on
    /// 127.0.0.1 (with `--machines`). The work folder must be on a file system every machine
    /// sees at the same path.
    #[arg(long, requires = "machines")]
    pub coordinator_port: Option<u16>,
    /// Machine ids of the cluster's daemons (comma separated); demo i runs wholly on machine
    /// i mod N.
    #[arg(long, value_delimiter = ',', requires = "coordinator_port")]
    pub machines: Vec<String>,
    /// Run demos again even when their work folder is complete.
    #[arg(long)]
    pub force: bool,
    /// The demonstrator's index-thumb tip distance read as the gripper closed and as fully
    /// open, "CLOSED,OPEN" metres (the retargeter's FF_RETARGET_WIDTH_CLOSED_M and _OPEN_M:
    /// the continuous gripper's opening, rescaled from the person's range to the gripper's as
    /// the authors do); default: the dataflow's.
    #[arg(long, value_parser = parse_width_map)]
    pub gripper_width_m: Option<(f64, f64)>,
}

fn parse_width_map(s: &str) -> Result<(f64, f64), String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("{s:?}: give CLOSED,OPEN in metres, e.g. 0.016,0.1"))?;
    match v[..] {
        [c, o] if c.is_finite() && o.is_finite() && 0.0 <= c && c < o && o <= 0.5 => Ok((c, o)),
        _ => Err(format!(
            "{s:?}: give CLOSED,OPEN in metres with 0 <= CLOSED < OPEN <= 0.5, e.g. 0.016,0.1"
        )),
    }
}

/// One demo's outcome.
enum Outcome {
    Done { frames: usize, seconds: f64 },
    Skipped { frames: usize },
    Failed(String),
}

pub(crate) fn absolute(p: &Path) -> anyhow::Result<PathBuf> {
    std::fs::canonicalize(p).with_context(|| format!("{} not found", p.display()))
}

/// The folder holding `feelforce` itself and PATH: where the node binaries are looked for.
pub(crate) fn node_path() -> anyhow::Result<std::ffi::OsString> {
    node_path_with(&NODES)
}

/// [`node_path`] for the binaries `flow` runs.
pub(crate) fn node_path_for(flow: &Dataflow) -> anyhow::Result<std::ffi::OsString> {
    let names: Vec<&str> = flow.nodes.iter().filter_map(|n| n.binary()).collect();
    node_path_with(&names)
}

fn node_path_with(names: &[&str]) -> anyhow::Result<std::ffi::OsString> {
    let mut dirs: Vec<PathBuf> = Vec::new();
    if let Some(d) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
    {
        dirs.push(d);
    }
    if let Some(p) = std::env::var_os("PATH") {
        dirs.extend(std::env::split_paths(&p));
    }
    let missing: Vec<&str> = names
        .iter()
        .copied()
        .filter(|n| !dirs.iter().any(|d| d.join(n).is_file()))
        .collect();
    if !missing.is_empty() {
        bail!(
            "node binaries not found: {}; build them with `cargo build --workspace --bins` and `. ./.env.sh` (it puts them on PATH)",
            missing.join(", ")
        );
    }
    Ok(std::env::join_paths(dirs)?)
}

/// Frames of a finished one-episode dataset.
fn episode_frames(episode: &Path) -> anyhow::Result<usize> {
    let ds = Dataset::open(episode)?;
    Ok(ds.info.total_frames as usize)
}

/// Files of the work folder the dataflow names by relative path.
const WORK_FILES: [&str; 5] = [
    "demo.mcap",
    "calibration.yml",
    "scene.yml",
    "episode",
    "keypoints.mcap",
];

/// The dataflow for a cluster: every node pinned to `machine` (`deploy: {machine: ..}`), and the
/// work folder's files named by absolute path (a daemon runs its nodes in its own folder).
fn for_machine(flow: &mut Dataflow, work: &Path, machine: &str) -> anyhow::Result<()> {
    for node in flow.nodes.clone() {
        flow.pin_machine(&node.id, machine)?;
        for (k, v) in node.env_strings() {
            if WORK_FILES.contains(&v.as_str()) {
                flow.set_env(&node.id, &k, work.join(&v).display().to_string())?;
            }
        }
    }
    Ok(())
}

/// Sets up the work folder of one demo.
fn prepare(
    work: &Path,
    rec: &Path,
    args: &PreprocessArgs,
    machine: Option<&str>,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(work).with_context(|| format!("creating {}", work.display()))?;
    for (name, target) in [("demo.mcap", rec), ("calibration.yml", &args.calibration)] {
        let link = work.join(name);
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink(absolute(target)?, &link)
            .with_context(|| format!("linking {}", link.display()))?;
    }
    if let (Some(annotation), false) = (&args.annotation, args.synthetic) {
        let mut ann = Annotation::load(annotation)?;
        let cams: Vec<String> = ann.cameras.keys().cloned().collect();
        for cam in cams {
            if let Some(p) = ann.image_path(annotation, &cam) {
                let abs = absolute(&p)?;
                if let Some(c) = ann.cameras.get_mut(&cam) {
                    c.image = Some(abs.display().to_string());
                }
            }
        }
        ann.save(&work.join("scene.yml"))?;
    }
    let (graph, name) = if args.synthetic {
        (DATAFLOW_SIM, "dataflows/preprocess-sim.yml")
    } else {
        (DATAFLOW, "dataflows/preprocess.yml")
    };
    let mut flow = Dataflow::parse(graph, Path::new(name))?;
    for writer in flow.nodes_running("ff-dataset-writer") {
        let task = args
            .task
            .clone()
            .or_else(|| args.session_tasks.get(rec).cloned())
            .unwrap_or_else(|| "demonstration".into());
        flow.set_env(&writer, "FF_WRITER_TASK", task)?;
    }
    if let Some((closed, open)) = args.gripper_width_m {
        for r in flow.nodes_running("ff-retargeter") {
            flow.set_env(&r, "FF_RETARGET_WIDTH_CLOSED_M", closed.to_string())?;
            flow.set_env(&r, "FF_RETARGET_WIDTH_OPEN_M", open.to_string())?;
        }
    }
    if let Some(m) = machine {
        for_machine(&mut flow, &absolute(work)?, m)?;
    }
    flow.save(&work.join("preprocess.yml"))?;
    Ok(())
}

/// Runs one demo's dataflow.
/// Reads the replay's progress file: (replayed s, total s).
fn read_progress(file: &Path) -> Option<(f64, f64)> {
    let text = std::fs::read_to_string(file).ok()?;
    let mut it = text.split_whitespace().map(|v| v.parse::<f64>().ok());
    Some((it.next()??, it.next()??))
}

fn run_one(
    work: &Path,
    rec: &Path,
    args: &PreprocessArgs,
    path: &std::ffi::OsStr,
    machine: Option<&str>,
    bar: Option<&ProgressBar>,
) -> Outcome {
    let episode = work.join("episode");
    if !args.force
        && work.join(DONE).is_file()
        && let Ok(frames) = episode_frames(&episode)
    {
        return Outcome::Skipped { frames };
    }
    let t0 = Instant::now();
    let go = || -> anyhow::Result<usize> {
        if episode.exists() {
            std::fs::remove_dir_all(&episode)
                .with_context(|| format!("removing the unfinished {}", episode.display()))?;
        }
        let _ = std::fs::remove_file(work.join(DONE));
        prepare(work, rec, args, machine)?;
        let log = work.join("dora.log");
        let out = std::fs::File::create(&log)?;
        let mut cmd = std::process::Command::new("dora");
        match (machine, args.coordinator_port) {
            (Some(_), Some(port)) => {
                let name = work
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "demo".into());
                cmd.args(["start", "preprocess.yml", "--attach", "--name"])
                    .arg(format!("preprocess-{name}"))
                    .arg("--coordinator-port")
                    .arg(port.to_string());
            }
            _ => {
                cmd.args(["run", "preprocess.yml", "--stop-after"])
                    .arg(format!("{}s", args.timeout_s));
            }
        }
        // absolute: the replay runs in the work folder, this process may not
        let progress = absolute(work)?.join("progress");
        let _ = std::fs::remove_file(&progress);
        let mut child = cmd
            .current_dir(work)
            .env("PATH", path)
            .env("FF_REPLAY_PROGRESS_FILE", &progress)
            .stdout(out.try_clone()?)
            .stderr(out)
            .spawn()
            .context("running dora (is it on PATH? `. ./.env.sh`)")?;
        let status = loop {
            if let Some(status) = child.try_wait()? {
                break status;
            }
            if let (Some(bar), Some((done, total))) = (bar, read_progress(&progress))
                && total > 0.0
            {
                bar.set_position((done / total * 1000.0).round() as u64);
                bar.set_message(format!("{done:.1} / {total:.1} s of recording"));
            }
            std::thread::sleep(Duration::from_millis(200));
        };
        if !status.success() {
            bail!(
                "the dataflow failed ({status}); see {}{}",
                log.display(),
                log_errors(&log)
            );
        }
        let frames = episode_frames(&episode).with_context(|| {
            format!(
                "the dataflow wrote no readable episode; see {}",
                log.display()
            )
        })?;
        std::fs::write(work.join(DONE), format!("{frames}\n"))?;
        Ok(frames)
    };
    match go() {
        Ok(frames) => Outcome::Done {
            frames,
            seconds: t0.elapsed().as_secs_f64(),
        },
        Err(e) => Outcome::Failed(format!("{e:#}")),
    }
}

/// The end of a dora log (colour codes removed, indented) for the failure message: where the
/// failing node says why.
fn log_errors(log: &Path) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let mut clean = String::with_capacity(text.len());
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            // ESC [ ... letter
            for d in chars.by_ref() {
                if d.is_ascii_alphabetic() {
                    break;
                }
            }
        } else {
            clean.push(c);
        }
    }
    let lines: Vec<&str> = clean.lines().filter(|l| !l.trim().is_empty()).collect();
    let from = lines
        .iter()
        .position(|l| l.contains("stderr output"))
        .unwrap_or(lines.len().saturating_sub(8));
    lines[from..lines.len().min(from + 12)]
        .iter()
        .map(|l| format!("\n    {}", l.trim_end()))
        .collect()
}

/// Merges the one-episode datasets, in order, into `out`; their videos are decoded and
/// encoded again into the merged dataset's files.
pub(crate) fn merge(episodes: &[PathBuf], out: &Path) -> anyhow::Result<usize> {
    let first = Dataset::open(&episodes[0])?;
    let features: Vec<_> = first
        .info
        .features
        .0
        .iter()
        .filter(|(n, _)| !DEFAULT_FEATURES.contains(&n.as_str()))
        .cloned()
        .collect();
    let mut writer = DatasetWriter::create(
        out,
        first.info.fps,
        first.info.robot_type.as_deref(),
        features.clone(),
    )?;
    let mut total = 0;
    for path in episodes {
        let ds = Dataset::open(path)?;
        if ds.info.fps != first.info.fps {
            bail!(
                "{}: {} fps, the first demo has {}",
                path.display(),
                ds.info.fps,
                first.info.fps
            );
        }
        if let Some(extra) = ds
            .video_keys()
            .into_iter()
            .find(|k| !features.iter().any(|(n, _)| n == k))
        {
            bail!(
                "{}: has camera {extra}, the first demo ({}) has not (every episode of a LeRobot dataset needs every camera)",
                path.display(),
                episodes[0].display()
            );
        }
        for e in 0..ds.episodes.len() {
            let mut frames = EpisodeFrames {
                len: ds.episodes[e].length as usize,
                task: ds.episodes[e].tasks.first().cloned().unwrap_or_default(),
                ..Default::default()
            };
            for (name, f) in &features {
                let have = ds.info.features.get(name);
                if f.dtype == "video" {
                    match have {
                        Some(h) if h.shape == f.shape => {}
                        Some(h) => bail!(
                            "{}: camera {name} is {}x{}, the first demo's is {}x{} (were they recorded with the same cameras?)",
                            path.display(),
                            h.shape.get(1).unwrap_or(&0),
                            h.shape.first().unwrap_or(&0),
                            f.shape[1],
                            f.shape[0]
                        ),
                        None => bail!(
                            "{}: has no camera {name}, the first demo has (every episode of a LeRobot dataset needs every camera)",
                            path.display()
                        ),
                    }
                    let (file, from) = ds.episode_video(e, name)?;
                    frames
                        .videos
                        .insert(name.clone(), EpisodeVideo::File { path: file, from });
                    continue;
                }
                if have.map(|h| h.shape != f.shape).unwrap_or(true) {
                    bail!(
                        "{}: feature {name} is {:?}, the first demo's is {:?} (were they preprocessed with the same annotation?)",
                        path.display(),
                        have.map(|h| &h.shape),
                        f.shape
                    );
                }
                let col = ds.episode_column(e, name)?;
                frames
                    .features
                    .insert(name.clone(), col.iter().map(|&v| v as f32).collect());
            }
            total += frames.len;
            writer.add_episode(&frames)?;
        }
    }
    writer.finish()?;
    Ok(total)
}

/// The recordings named: files as given, session folders to their kept episodes (with their
/// tasks), other folders to their `*.mcap` files.
fn expand(
    paths: &[PathBuf],
    tasks: &mut std::collections::BTreeMap<PathBuf, String>,
) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if p.join(feelforce_session::SESSION_FILE).is_file() {
            let file = feelforce_session::SessionFile::load(p)?;
            let mut found = Vec::new();
            for s in &file.sessions {
                for e in s.episodes.iter().filter(|e| e.status == "kept") {
                    let f = p.join(&e.file);
                    if !f.is_file() {
                        bail!(
                            "{}: episode {} is kept but {} is missing",
                            p.join(feelforce_session::SESSION_FILE).display(),
                            e.index,
                            f.display()
                        );
                    }
                    tasks.insert(f.clone(), s.task.clone());
                    found.push(f);
                }
            }
            if found.is_empty() {
                bail!(
                    "{}: no kept episodes (failed and discarded ones are not preprocessed)",
                    p.join(feelforce_session::SESSION_FILE).display()
                );
            }
            out.extend(found);
        } else if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("reading {}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|x| x == "mcap"))
                .collect();
            if found.is_empty() {
                bail!("{} holds no .mcap recordings", p.display());
            }
            found.sort();
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// Runs the command; returns the number of demos that failed.
pub fn run(mut args: PreprocessArgs) -> anyhow::Result<usize> {
    args.recordings = expand(&args.recordings, &mut args.session_tasks)?;
    if args.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    if args.out.join("meta/info.json").exists() {
        bail!(
            "{} already holds a dataset: remove it or choose another --out",
            args.out.display()
        );
    }
    for r in &args.recordings {
        absolute(r)?;
    }
    absolute(&args.calibration)?;
    match (&args.annotation, args.synthetic) {
        (Some(a), false) => {
            Annotation::load(a)?;
        }
        (None, false) => bail!("--annotation is needed (or --synthetic for simulated demos)"),
        _ => {}
    }
    let path = node_path()?;
    let work_root = args
        .work
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{}.work", args.out.display())));
    // distinct work folders even for recordings with the same file name
    let mut names: Vec<String> = Vec::new();
    for r in &args.recordings {
        let stem = r
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "demo".into());
        let mut name = stem.clone();
        let mut k = 2;
        while names.contains(&name) {
            name = format!("{stem}_{k}");
            k += 1;
        }
        names.push(name);
    }
    let n = args.recordings.len();
    println!(
        "preprocessing {n} demo(s), {} at a time (work folder {})",
        args.jobs.min(n),
        work_root.display()
    );
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let outcomes: Mutex<Vec<Option<Outcome>>> = Mutex::new((0..n).map(|_| None).collect());
    let t0 = Instant::now();
    // bars on a terminal; plain lines (below) always, for logs and pipes
    let bars = std::io::IsTerminal::is_terminal(&std::io::stderr()).then(MultiProgress::new);
    let overall = bars.as_ref().map(|m| {
        let b = m.add(ProgressBar::new(n as u64));
        b.set_style(
            ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} demos, {elapsed}")
                .expect("template")
                .progress_chars("=> "),
        );
        b.set_prefix("preprocess");
        b
    });
    std::thread::scope(|s| {
        for _ in 0..args.jobs.min(n) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= n {
                        break;
                    }
                    let work = work_root.join(&names[i]);
                    let machine = (!args.machines.is_empty())
                        .then(|| args.machines[i % args.machines.len()].as_str());
                    let bar = bars.as_ref().map(|m| {
                        let b = m.insert_before(
                            overall.as_ref().expect("overall bar"),
                            ProgressBar::new(1000),
                        );
                        b.set_style(
                            ProgressStyle::with_template(
                                "{prefix:>12} [{bar:30}] {percent:>3}% {msg}",
                            )
                            .expect("template")
                            .progress_chars("=> "),
                        );
                        b.set_prefix(names[i].clone());
                        b
                    });
                    let o = run_one(
                        &work,
                        &args.recordings[i],
                        &args,
                        &path,
                        machine,
                        bar.as_ref(),
                    );
                    if let Some(b) = &bar {
                        b.finish_and_clear();
                    }
                    if let Some(o) = &overall {
                        o.inc(1);
                    }
                    let k = finished.fetch_add(1, Ordering::SeqCst) + 1;
                    let what = match &o {
                        Outcome::Done { frames, seconds } => {
                            format!("{frames} frames in {seconds:.1} s")
                        }
                        Outcome::Skipped { frames } => {
                            format!("{frames} frames (done before, skipped)")
                        }
                        Outcome::Failed(e) => format!("FAILED: {e}"),
                    };
                    let on = machine
                        .map(|m| format!(" (machine {m})"))
                        .unwrap_or_default();
                    let line = format!("[{k}/{n}] {}{on}: {what}", args.recordings[i].display());
                    match &bars {
                        Some(m) => {
                            let _ = m.println(&line);
                        }
                        None => println!("{line}"),
                    }
                    outcomes.lock().expect("outcomes")[i] = Some(o);
                }
            });
        }
    });
    if let Some(o) = &overall {
        o.finish_and_clear();
    }
    let outcomes = outcomes.into_inner().expect("outcomes");
    let failed: Vec<String> = outcomes
        .iter()
        .zip(&args.recordings)
        .filter(|(o, _)| matches!(o, Some(Outcome::Failed(_)) | None))
        .map(|(_, r)| r.display().to_string())
        .collect();
    if !failed.is_empty() {
        eprintln!(
            "{} of {n} demos failed ({}); finished demos are kept in {}: fix the cause and run the same command again",
            failed.len(),
            failed.join(", "),
            work_root.display()
        );
        return Ok(failed.len());
    }
    let episodes: Vec<PathBuf> = names
        .iter()
        .map(|s| work_root.join(s).join("episode"))
        .collect();
    let frames = merge(&episodes, &args.out)?;
    println!(
        "wrote {} ({n} episodes, {frames} frames) in {:.1} s",
        args.out.display(),
        Duration::from_secs_f64(t0.elapsed().as_secs_f64()).as_secs_f64()
    );
    Ok(0)
}

#[cfg(test)]
mod tests {
    use feelforce_session::{EpisodeRow, SessionFile, SessionRow};

    use super::*;

    fn row(index: u32, status: &str) -> EpisodeRow {
        EpisodeRow {
            index,
            file: format!("pick_{index:04}.mcap"),
            status: status.into(),
            marks: Vec::new(),
            ended_by: None,
            duration_s: 1.0,
            received: Default::default(),
            missing: Default::default(),
            dropped: Default::default(),
            glove_rejected: None,
            peak_force: None,
            force_unit: None,
            hand_frames: Default::default(),
        }
    }

    /// A session folder gives its kept episodes with their sessions' tasks; failed and
    /// discarded ones stay out; a kept episode whose file is gone is an error naming it.
    #[test]
    fn a_session_folder_is_its_kept_episodes() {
        let dir = tempfile::tempdir().unwrap();
        let session = |task: &str, episodes| SessionRow {
            task: task.into(),
            started_unix_s: 0.0,
            finished_unix_s: Some(1.0),
            episodes_wanted: 2,
            calibration: None,
            calibration_sha256: None,
            episodes,
        };
        let file = SessionFile {
            sessions: vec![
                session(
                    "pick",
                    vec![row(0, "discarded"), row(0, "kept"), row(1, "failed")],
                ),
                session("place", vec![row(2, "kept")]),
            ],
        };
        file.save(dir.path()).unwrap();
        for i in 0..3 {
            std::fs::write(dir.path().join(format!("pick_{i:04}.mcap")), b"x").unwrap();
        }
        let mut tasks = Default::default();
        let found = expand(&[dir.path().to_owned()], &mut tasks).unwrap();
        assert_eq!(
            found,
            [
                dir.path().join("pick_0000.mcap"),
                dir.path().join("pick_0002.mcap")
            ]
        );
        assert_eq!(tasks[&found[1]], "place");
        std::fs::remove_file(dir.path().join("pick_0002.mcap")).unwrap();
        let e = expand(&[dir.path().to_owned()], &mut tasks)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("episode 2 is kept") && e.contains("pick_0002.mcap"),
            "{e}"
        );
    }

    /// `--gripper-width-m` takes CLOSED,OPEN metres (refusing the rest with an example) and
    /// sets the retargeter's width map in the graph the demo runs, the YAML's otherwise.
    #[test]
    fn the_width_map_goes_to_the_retargeter_of_the_graph_that_runs() {
        assert_eq!(parse_width_map("0.016, 0.1"), Ok((0.016, 0.1)));
        for bad in [
            "",
            "0.1",
            "0.1,0.05",
            "-0.01,0.1",
            "0,nan",
            "0,1",
            "0,0.1,0.2",
        ] {
            let e = parse_width_map(bad).unwrap_err();
            assert!(e.contains("CLOSED,OPEN"), "{bad:?}: {e}");
        }
        let dir = tempfile::tempdir().unwrap();
        for f in ["demo.mcap", "calibration.yml"] {
            std::fs::write(dir.path().join(f), b"x").unwrap();
        }
        for (synthetic, map, want) in [
            (true, None, Some(("0.016", "0.116"))),
            (true, Some((0.02, 0.09)), Some(("0.02", "0.09"))),
            (false, None, None),
            (false, Some((0.02, 0.09)), Some(("0.02", "0.09"))),
        ] {
            let args = PreprocessArgs {
                recordings: vec![],
                calibration: dir.path().join("calibration.yml"),
                annotation: None,
                synthetic,
                out: dir.path().join("ds"),
                jobs: 1,
                task: None,
                session_tasks: Default::default(),
                work: None,
                timeout_s: 10,
                coordinator_port: None,
                machines: vec![],
                force: false,
                gripper_width_m: map,
            };
            let work = dir.path().join("work");
            prepare(&work, &dir.path().join("demo.mcap"), &args, None).unwrap();
            let flow = Dataflow::load(&work.join("preprocess.yml")).unwrap();
            let r = flow.nodes_running("ff-retargeter");
            let env = flow.node(&r[0]).unwrap().env_strings();
            let got = env
                .get("FF_RETARGET_WIDTH_CLOSED_M")
                .zip(env.get("FF_RETARGET_WIDTH_OPEN_M"));
            assert_eq!(
                got.map(|(c, o)| (c.as_str(), o.as_str())),
                want,
                "synthetic {synthetic}, {map:?}"
            );
        }
    }
}
