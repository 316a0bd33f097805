//! `feelforce`: the command-line tool. Binary glue over the library crates, not a library.
//!
//! ```text
//! feelforce example-data --out examples/data/demo.mcap   # synthesise a demo recording
//! feelforce inspect out/replayed.mcap                      # channels, counts, rates, damage
//! ```

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use feelforce_mcap::{LogReader, ReadItem, WriteOptions, codec};

mod annotate;
mod calibrate;
mod collect;
mod dataset;
mod demo;
mod eval;
mod hand_check;
mod perception;
mod plot;
mod preprocess;
mod robot_demo;
mod sim;
mod train;

#[derive(Debug, Parser)]
#[command(
    name = "feelforce",
    version,
    about = "Force-aware robot manipulation from human demonstrations"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Synthesise a demonstration recording (two cameras, AnySkin glove, force) as MCAP.
    ExampleData {
        /// Output file.
        #[arg(long, default_value = "examples/data/demo.mcap")]
        out: PathBuf,
        /// Length in seconds.
        #[arg(long, default_value_t = 4.0)]
        seconds: f64,
        /// Noise seed.
        #[arg(long, default_value_t = 7)]
        seed: u64,
    },
    /// Write a synthetic training dataset (LeRobot v3: reach-and-grasp demos in the robot frame,
    /// 9 robot keypoints, one object point, gripper and force) to try `feelforce train` on.
    ExampleDataset {
        /// Output folder (must not hold a dataset).
        #[arg(long, default_value = "examples/data/dataset")]
        out: PathBuf,
        /// Number of demonstrations (episodes).
        #[arg(long, default_value_t = 24)]
        episodes: usize,
        /// Frames per episode (at the dataset's 10 fps).
        #[arg(long, default_value_t = 40)]
        frames: usize,
        /// Seed of the synthetic demonstrations.
        #[arg(long, default_value_t = 5)]
        seed: u64,
    },
    /// Convert the authors' `calib.npy` ({camera: {int, dist_coeff, ext}}) to feelforce's
    /// calibration YAML.
    ImportCalibNpy {
        /// The .npy file.
        file: PathBuf,
        /// Output YAML.
        #[arg(long, default_value = "calibration.yml")]
        out: PathBuf,
        /// Image width the intrinsics refer to (not stored in the .npy).
        #[arg(long, default_value_t = 640)]
        width: u32,
        /// Image height.
        #[arg(long, default_value_t = 480)]
        height: u32,
    },
    /// Camera calibration with OpenCV: intrinsics from board views, extrinsics from an ArUco
    /// marker on the gripper. Prints the reprojection error; refuses (exit 1) above the limit.
    Calibrate {
        #[command(subcommand)]
        command: calibrate::CalibrateCommand,
    },
    /// Fit the AnySkin sensor-norm -> newton calibration from a CSV of `sensor_norm,newtons`
    /// pairs (press the skin on a scale at several forces) and write it as YAML.
    ForceCalibration {
        /// CSV with one `sensor_norm,newtons` pair per line (a header line is allowed).
        pairs: PathBuf,
        /// Polynomial degree (1-3).
        #[arg(long, default_value_t = 1)]
        degree: usize,
        /// Output YAML (give it to glove-source as FF_GLOVE_CALIBRATION).
        #[arg(long, default_value = "force_calibration.yml")]
        out: PathBuf,
    },
    /// Import the authors' demonstration folders (cam_<n>_rgb_video.avi + .metadata,
    /// reskin_sensor_values.h5) as feelforce MCAP recordings, one file per folder. A folder
    /// holding `demonstration_*` folders imports each of them.
    ImportAuthors {
        /// Demonstration folders, or folders of them.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where the recordings go (`<folder name>.mcap`).
        #[arg(long, default_value = "imported")]
        out_dir: PathBuf,
        /// Magnetometers per AnySkin frame.
        #[arg(long, default_value_t = 5)]
        magnetometers: usize,
    },
    /// Train the FTF policy on a LeRobot v3 dataset; writes a checkpoint folder with the ONNX
    /// export and the training curves.
    Train(train::TrainArgs),
    /// Export `policy.onnx` (opset 17) from a checkpoint folder.
    ExportPolicy {
        /// Checkpoint folder written by `feelforce train`.
        checkpoint: PathBuf,
        /// Output file (default: <checkpoint>/policy.onnx).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Name task-relevant scene points on the first frame of each camera of a recording, in a
    /// local web page (http://127.0.0.1:PORT/); saves the annotation YAML and the frames.
    Annotate(annotate::AnnotateArgs),
    /// Move an annotation to the first frame of other recordings (SIFT/ORB + RANSAC + patch
    /// refinement); lists the points that need a person's review (exit 1 if any).
    PropagatePoints(annotate::PropagateArgs),
    /// Record a session of human demonstrations: one dataflow start (the cameras and the glove
    /// stay open), episodes with a countdown and a reset, keys in this terminal (space = next,
    /// r = re-record, f = failed, p = pause, q = quit), one MCAP file per episode and
    /// session.yml in --out.
    Collect(collect::CollectArgs),
    /// Preprocess human demonstrations into one LeRobot v3 dataset: hand keypoints, gap
    /// filling, triangulation, retargeting, scene points, force (dataflows/preprocess.yml per
    /// demo, several at once, finished demos skipped on a re-run). Exit 1 if any demo failed.
    Preprocess(preprocess::PreprocessArgs),
    /// The whole loop in the simulator: synthetic human demos, preprocessing, a small policy
    /// per task and method (FTF, binary and continuous gripper), closed-loop trials, the
    /// paper's table. Re-runs skip finished stages.
    Demo(demo::DemoArgs),
    /// Closed-loop trials of trained policies in the simulator's task scenes, printed as the
    /// paper's Table 1 (successes per task and method, failure causes); results.md, results.csv
    /// and a force/gripper plot per trial.
    Eval(eval::EvalArgs),
    /// The simulator: its cameras' calibration, synthetic demonstrations.
    Sim {
        #[command(subcommand)]
        command: sim::SimCommand,
    },
    /// Check or plot a LeRobot v3 dataset.
    Dataset {
        #[command(subcommand)]
        command: dataset::DatasetCommand,
    },
    /// Print the shell completion script for `shell`. Bash:
    /// `feelforce completions bash > ~/.local/share/bash-completion/completions/feelforce`;
    /// zsh: `_feelforce` in a folder on $fpath; fish:
    /// `~/.config/fish/completions/feelforce.fish`.
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
    /// Summarise a recording: channels, message counts, rates, and any damage (exit 1 if damaged).
    Inspect {
        /// The MCAP file.
        file: PathBuf,
        /// Also print each message's metadata (first N per channel).
        #[arg(long, default_value_t = 0)]
        show_meta: usize,
    },
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(code) => code,
        // 1: the command failed (clap's usage errors exit 2, before this)
        Err(e) => {
            eprintln!("feelforce: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::ExampleData { out, seconds, seed } => {
            if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
            }
            let spec = feelforce_synth::DemoSpec {
                seconds,
                seed,
                ..Default::default()
            };
            let n = feelforce_synth::write_demo(&out, &spec, WriteOptions::default())?;
            println!("wrote {} ({n} messages, {seconds} s)", out.display());
            // The same camera views as video files, for the file-sourced collection dataflow.
            let dir = out
                .parent()
                .filter(|d| !d.as_os_str().is_empty())
                .unwrap_or(std::path::Path::new("."));
            let frames = (seconds * 30.0).round() as u64;
            for cam in 1..=2usize {
                let path = dir.join(format!("cam_{cam}.avi"));
                write_video(&path, cam, frames)?;
                println!(
                    "wrote {} ({frames} frames, 640x480 MJPG, 30 fps)",
                    path.display()
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Inspect { file, show_meta } => inspect(&file, show_meta),
        Command::Completions { shell } => {
            use clap::CommandFactory;
            clap_complete::generate(
                shell,
                &mut Cli::command(),
                "feelforce",
                &mut std::io::stdout(),
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::ExampleDataset {
            out,
            episodes,
            frames,
            seed,
        } => {
            let spec = feelforce_synth::dataset::ReachGraspSpec {
                episodes,
                frames,
                seed,
                ..Default::default()
            };
            let n = feelforce_synth::dataset::write_reach_grasp(&out, &spec)?;
            println!(
                "wrote {} ({episodes} episodes, {n} frames at {} fps, LeRobot v3.0)",
                out.display(),
                spec.fps
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Annotate(args) => {
            annotate::annotate(args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::PropagatePoints(args) => Ok(if annotate::propagate(args)? == 0 {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        }),
        Command::Demo(args) => {
            demo::run(&args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Collect(args) => {
            collect::run(&args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Eval(args) => {
            eval::run(&args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Sim { command } => {
            sim::run(command)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Preprocess(args) => Ok(if preprocess::run(args)? == 0 {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        }),
        Command::Dataset { command } => Ok(if dataset::run(command)? {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        }),
        Command::Train(args) => {
            train::run(args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::ExportPolicy { checkpoint, out } => {
            train::export(&checkpoint, out)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Calibrate { command } => Ok(if calibrate::run(command)? {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        }),
        Command::ImportAuthors {
            dirs,
            out_dir,
            magnetometers,
        } => import_authors(&dirs, &out_dir, magnetometers),
        Command::ForceCalibration { pairs, degree, out } => {
            calibrate::force_calibration(&pairs, degree, &out)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::ImportCalibNpy {
            file,
            out,
            width,
            height,
        } => {
            let cal = feelforce_geometry::import_calib_npy(&file, width, height)?;
            std::fs::write(&out, cal.to_yaml())
                .with_context(|| format!("writing {}", out.display()))?;
            println!(
                "wrote {} ({} cameras: {})",
                out.display(),
                cal.cameras.len(),
                cal.cameras.keys().cloned().collect::<Vec<_>>().join(", ")
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn import_authors(
    dirs: &[PathBuf],
    out_dir: &std::path::Path,
    magnetometers: usize,
) -> anyhow::Result<ExitCode> {
    let mut demos = Vec::new();
    for d in dirs {
        let has_video = std::fs::read_dir(d)
            .with_context(|| format!("reading {}", d.display()))?
            .flatten()
            .any(|e| e.file_name().to_string_lossy().ends_with("_rgb_video.avi"));
        if has_video {
            demos.push(d.clone());
        } else {
            let mut sub: Vec<PathBuf> = std::fs::read_dir(d)?
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.is_dir())
                .collect();
            sub.sort();
            if sub.is_empty() {
                anyhow::bail!(
                    "{}: neither a demonstration folder nor a folder of them",
                    d.display()
                );
            }
            demos.extend(sub);
        }
    }
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let opts = feelforce_import::ImportOptions {
        magnetometers,
        ..Default::default()
    };
    let mut failed = 0;
    for (i, demo) in demos.iter().enumerate() {
        let name = demo
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| format!("demo_{i}"));
        let out = out_dir.join(format!("{name}.mcap"));
        match feelforce_import::import_demo(demo, &out, &opts) {
            Ok(r) => {
                let cams: Vec<String> = r.frames.iter().map(|(t, n)| format!("{t} {n}")).collect();
                println!(
                    "[{}/{}] {} -> {}: {}, glove {}, force {}",
                    i + 1,
                    demos.len(),
                    demo.display(),
                    out.display(),
                    cams.join(", "),
                    r.glove_frames,
                    r.force_samples
                );
                for (t, n) in r.unmatched.iter().filter(|(_, n)| **n != 0) {
                    println!(
                        "    warning: {t}: {n} frames without a timestamp (negative: timestamps without a frame); not imported"
                    );
                }
            }
            Err(e) => {
                failed += 1;
                eprintln!(
                    "[{}/{}] {}: FAILED: {e}",
                    i + 1,
                    demos.len(),
                    demo.display()
                );
            }
        }
    }
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn write_video(path: &std::path::Path, cam: usize, frames: u64) -> anyhow::Result<()> {
    use feelforce_vision::opencv::core::{CV_8UC3, Mat, Scalar};
    use feelforce_vision::opencv::prelude::*;
    let mut sink = feelforce_vision::capture::VideoSink::create(path, 640, 480, 30.0, *b"MJPG")?;
    let mut m = Mat::new_rows_cols_with_default(480, 640, CV_8UC3, Scalar::all(0.0))?;
    for i in 0..frames {
        m.data_bytes_mut()?
            .copy_from_slice(&feelforce_synth::camera_frame(cam - 1, i, 640, 480));
        sink.write(&m)?;
    }
    sink.finish()?;
    Ok(())
}

#[derive(Default)]
struct ChannelSummary {
    encoding: String,
    schema: String,
    count: u64,
    bytes: u64,
    first: Option<u64>,
    last: u64,
}

fn inspect(file: &PathBuf, show_meta: usize) -> anyhow::Result<ExitCode> {
    let mut channels: BTreeMap<String, ChannelSummary> = BTreeMap::new();
    let mut problems = Vec::new();
    // read from disk record by record: never mapped (a recording truncated under a map
    // faults the process)
    for item in LogReader::open(file)? {
        match item {
            ReadItem::Problem(p) => problems.push(p),
            ReadItem::Message(m) => {
                let c = channels.entry(m.channel.topic.clone()).or_default();
                c.encoding.clone_from(&m.channel.message_encoding);
                c.schema.clone_from(&m.channel.schema_name);
                if (c.count as usize) < show_meta
                    && m.channel.message_encoding == codec::MESSAGE_ENCODING
                {
                    let (arr, meta) = codec::decode(&m.channel.topic, &m.data)?;
                    println!(
                        "{} #{}: {} rows {:?}",
                        m.channel.topic,
                        c.count,
                        arr.len(),
                        meta
                    );
                }
                c.count += 1;
                c.bytes += m.data.len() as u64;
                c.first.get_or_insert(m.log_time);
                c.last = m.log_time;
            }
        }
    }
    println!(
        "{}: {} bytes, {} channels",
        file.display(),
        std::fs::metadata(file).map_or(0, |m| m.len()),
        channels.len()
    );
    println!("| topic | encoding | type | messages | MB | rate (Hz) |");
    println!("|---|---|---|---:|---:|---:|");
    for (topic, c) in &channels {
        let span = (c.last - c.first.unwrap_or(c.last)) as f64 / 1e9;
        let rate = if span > 0.0 {
            (c.count - 1) as f64 / span
        } else {
            0.0
        };
        println!(
            "| {topic} | {} | {} | {} | {:.2} | {rate:.1} |",
            c.encoding,
            c.schema,
            c.count,
            c.bytes as f64 / 1e6
        );
    }
    for p in &problems {
        eprintln!("damage {p}");
    }
    Ok(if problems.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
