//! `feelforce dataset check|plot`: validate a LeRobot v3 dataset and draw its episodes.
//!
//! `check` reads the dataset with feelforce's reader (which already refuses a broken layout) and
//! then looks at the numbers: timestamps that do not increase or that skip frames, NaN or
//! infinite values, gripper flicker (a closed/open state held for fewer than `--min-hold`
//! frames). It prints a table per episode and exits 1 when it finds an error (warnings: gaps and
//! flicker, exit 0 unless `--strict`).
//!
//! `plot` writes `episode_NNN.png` per episode: force, gripper (state and width) and
//! end-effector height over time; with `--demo WORK_DIR` (a work folder of `feelforce
//! preprocess`) also a contact sheet per camera with the detected hand keypoints and the tracked
//! scene points drawn on the frames.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use feelforce_lerobot::Dataset;
use feelforce_mcap::{LogReader, LoggedMessage, ReadItem};
use feelforce_schemas::{ArrowMessage, Image, Keypoints2d};
use feelforce_vision::opencv::core::{Mat, Point, Rect, Scalar, Size};
use feelforce_vision::opencv::{imgcodecs, imgproc, prelude::*};
use plotters::style::RGBColor;

use crate::plot::{Panel, Series, panels};

#[derive(Debug, clap::Subcommand)]
pub enum DatasetCommand {
    /// Validate a dataset: layout, monotonic timestamps, gaps, NaN, gripper flicker; prints a
    /// summary per episode. Exit 1 on errors.
    Check {
        /// The dataset folder.
        dataset: PathBuf,
        /// A gripper state held for fewer frames than this is flicker.
        #[arg(long, default_value_t = 2)]
        min_hold: usize,
        /// Treat warnings (gaps, flicker) as errors.
        #[arg(long)]
        strict: bool,
    },
    /// PNG per episode (force, gripper, end-effector height over time); with `--demo`, contact
    /// sheets of a preprocessed demo with its keypoints drawn on the frames.
    Plot {
        /// The dataset folder.
        dataset: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Work folders of `feelforce preprocess` (`<out>.work/<demo>`): contact sheets.
        #[arg(long)]
        demo: Vec<PathBuf>,
        /// Frames per contact sheet.
        #[arg(long, default_value_t = 12)]
        frames: usize,
    },
}

/// Findings of `check` for one episode.
#[derive(Debug, Default)]
struct EpisodeReport {
    frames: usize,
    seconds: f64,
    errors: Vec<String>,
    warnings: Vec<String>,
    gripper_changes: usize,
    force_max: f64,
    z_range: (f64, f64),
}

fn check_episode(ds: &Dataset, e: usize, min_hold: usize) -> anyhow::Result<EpisodeReport> {
    let mut r = EpisodeReport {
        frames: ds.episodes[e].length as usize,
        ..Default::default()
    };
    let dt = 1.0 / ds.info.fps as f64;
    if let Ok(ts) = ds.episode_column(e, "timestamp") {
        r.seconds = ts.last().copied().unwrap_or(0.0) - ts.first().copied().unwrap_or(0.0);
        for (i, w) in ts.windows(2).enumerate() {
            let step = w[1] - w[0];
            if step <= 0.0 {
                r.errors.push(format!(
                    "timestamp does not increase at frame {} ({} -> {})",
                    i + 1,
                    w[0],
                    w[1]
                ));
            } else if step > 1.5 * dt {
                r.warnings.push(format!(
                    "gap of {:.0} ms at frame {} (the dataset is {} fps)",
                    step * 1e3,
                    i + 1,
                    ds.info.fps
                ));
            }
        }
    } else {
        r.errors.push("no timestamp column".into());
    }
    for (name, _) in &ds.info.features.0 {
        let Ok(col) = ds.episode_column(e, name) else {
            continue;
        };
        let bad = col.iter().filter(|v| !v.is_finite()).count();
        if bad > 0 {
            r.errors
                .push(format!("{name}: {bad} NaN or infinite values"));
        }
    }
    if let Ok(g) = ds.episode_column(e, "observation.gripper") {
        let closed: Vec<bool> = g.iter().map(|&v| v > 0.0).collect();
        let mut runs = Vec::new();
        let mut len = 1;
        for w in closed.windows(2) {
            if w[0] == w[1] {
                len += 1;
            } else {
                runs.push(len);
                len = 1;
            }
        }
        runs.push(len);
        r.gripper_changes = runs.len() - 1;
        // the first and last runs may be cut by the episode's ends
        let inner = if runs.len() > 2 {
            &runs[1..runs.len() - 1]
        } else {
            &[][..]
        };
        let flicker = inner.iter().filter(|&&n| n < min_hold).count();
        if flicker > 0 {
            r.warnings.push(format!(
                "gripper flicker: {flicker} state(s) held for fewer than {min_hold} frames"
            ));
        }
    }
    if let Ok(f) = ds.episode_column(e, "observation.force") {
        r.force_max = f
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
    }
    if let Ok(p) = ds.episode_column(e, "observation.ee_pose") {
        let z: Vec<f64> = p
            .chunks(7)
            .map(|c| c[2])
            .filter(|v| v.is_finite())
            .collect();
        r.z_range = (
            z.iter().copied().fold(f64::INFINITY, f64::min),
            z.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
    }
    Ok(r)
}

/// `feelforce dataset check`; returns whether the dataset passed.
fn check(dataset: &Path, min_hold: usize, strict: bool) -> anyhow::Result<bool> {
    let ds = Dataset::open(dataset)?;
    println!(
        "{}: LeRobot {}, {} episodes, {} frames at {} fps, {} features, tasks {:?}",
        dataset.display(),
        ds.info.codebase_version,
        ds.episodes.len(),
        ds.info.total_frames,
        ds.info.fps,
        ds.info.features.0.len(),
        ds.tasks
    );
    println!(
        "| episode | frames | seconds | gripper changes | max force | ee z range (m) | findings |"
    );
    println!("|---|---|---|---|---|---|---|");
    let (mut errors, mut warnings) = (0, 0);
    for e in 0..ds.episodes.len() {
        let r = check_episode(&ds, e, min_hold)?;
        errors += r.errors.len();
        warnings += r.warnings.len();
        let findings: Vec<String> = r
            .errors
            .iter()
            .map(|s| format!("ERROR {s}"))
            .chain(r.warnings.iter().map(|s| format!("warning {s}")))
            .collect();
        println!(
            "| {e} | {} | {:.2} | {} | {:.3} | {:.3} .. {:.3} | {} |",
            r.frames,
            r.seconds,
            r.gripper_changes,
            r.force_max,
            r.z_range.0,
            r.z_range.1,
            if findings.is_empty() {
                "ok".into()
            } else {
                findings.join("; ")
            }
        );
    }
    println!("{errors} error(s), {warnings} warning(s)");
    Ok(errors == 0 && (!strict || warnings == 0))
}

fn series_of(ts: &[f64], col: &[f64], width: usize, k: usize) -> Vec<(f64, f64)> {
    ts.iter()
        .zip(col.chunks(width))
        .map(|(&t, c)| (t, c[k]))
        .collect()
}

const BLUE: RGBColor = RGBColor(31, 119, 180);
const ORANGE: RGBColor = RGBColor(255, 127, 14);
const GREEN: RGBColor = RGBColor(44, 160, 44);

fn plot_episodes(ds: &Dataset, out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for e in 0..ds.episodes.len() {
        let ts = ds.episode_column(e, "timestamp")?;
        let force = series_of(ts, ds.episode_column(e, "observation.force")?, 1, 0);
        let grip = series_of(ts, ds.episode_column(e, "observation.gripper")?, 1, 0);
        let width = series_of(ts, ds.episode_column(e, "observation.gripper_width")?, 1, 0);
        let z = series_of(ts, ds.episode_column(e, "observation.ee_pose")?, 7, 2);
        let path = out.join(format!("episode_{e:03}.png"));
        let task = ds.episodes[e].tasks.first().cloned().unwrap_or_default();
        panels(
            &path,
            &format!("episode {e}: {task}"),
            "time (s)",
            &[
                Panel {
                    y_label: "force",
                    series: vec![Series {
                        name: "force",
                        points: &force,
                        color: BLUE,
                        markers: false,
                    }],
                },
                Panel {
                    y_label: "gripper",
                    series: vec![
                        Series {
                            name: "closed (1) / open (-1)",
                            points: &grip,
                            color: ORANGE,
                            markers: false,
                        },
                        Series {
                            name: "width (m) x 10",
                            points: &width.iter().map(|p| (p.0, p.1 * 10.0)).collect::<Vec<_>>(),
                            color: GREEN,
                            markers: false,
                        },
                    ],
                },
                Panel {
                    y_label: "ee height z (m)",
                    series: vec![Series {
                        name: "z",
                        points: &z,
                        color: BLUE,
                        markers: false,
                    }],
                },
            ],
        )?;
        written.push(path);
    }
    Ok(written)
}

fn read_topics(path: &Path) -> anyhow::Result<BTreeMap<String, Vec<LoggedMessage>>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let mut by_topic: BTreeMap<String, Vec<_>> = BTreeMap::new();
    for item in LogReader::new(&bytes)? {
        if let ReadItem::Message(m) = item {
            by_topic.entry(m.channel.topic.clone()).or_default().push(m);
        }
    }
    Ok(by_topic)
}

fn decode<M: ArrowMessage>(m: &LoggedMessage) -> anyhow::Result<M> {
    let (a, meta) = feelforce_mcap::codec::decode(&m.channel.topic, &m.data)?;
    Ok(M::from_arrow(a.as_ref(), &meta)?)
}

/// Contact sheets of one preprocessed demo: per camera, `frames` evenly spaced frames with the
/// hand keypoints (green; orange where interpolated) and scene points (blue) drawn.
fn contact_sheets(demo: &Path, out: &Path, frames: usize) -> anyhow::Result<Vec<PathBuf>> {
    let rec = read_topics(&demo.join("demo.mcap"))?;
    let kps_path = demo.join("keypoints.mcap");
    if !kps_path.is_file() {
        bail!(
            "{} not found: is {} a work folder of `feelforce preprocess`?",
            kps_path.display(),
            demo.display()
        );
    }
    let kps = read_topics(&kps_path)?;
    let mut points: BTreeMap<(String, i64), Vec<Keypoints2d>> = BTreeMap::new();
    for topic in ["hands", "scene"] {
        for m in kps.get(topic).into_iter().flatten() {
            let k: Keypoints2d = decode(m)?;
            points
                .entry((k.header.frame_id.clone(), k.header.stamp_ns))
                .or_default()
                .push(k);
        }
    }
    let name = demo
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut written = Vec::new();
    for camera in ["camera_1", "camera_2"] {
        let Some(msgs) = rec.get(camera) else {
            continue;
        };
        if msgs.is_empty() {
            continue;
        }
        let n = frames.clamp(1, msgs.len());
        let (tw, th, cols) = (320, 240, 4);
        let rows = n.div_ceil(cols);
        let mut sheet = Mat::new_rows_cols_with_default(
            (rows * th) as i32,
            (cols * tw) as i32,
            feelforce_vision::opencv::core::CV_8UC3,
            Scalar::all(0.0),
        )?;
        for j in 0..n {
            let i = if n > 1 {
                j * (msgs.len() - 1) / (n - 1)
            } else {
                0
            };
            let img: Image = decode(&msgs[i])?;
            let mut bgr = feelforce_vision::convert::mat_from_image(&img)?;
            for k in points
                .get(&(camera.to_string(), img.header.stamp_ns))
                .into_iter()
                .flatten()
            {
                for p in k.points.iter().filter(|p| p.visible && p.u_px.is_finite()) {
                    let colour = match (k.point_set.as_str(), p.interpolated) {
                        ("scene", _) => Scalar::new(255.0, 120.0, 30.0, 0.0),
                        (_, true) => Scalar::new(0.0, 140.0, 255.0, 0.0),
                        _ => Scalar::new(40.0, 220.0, 40.0, 0.0),
                    };
                    let c = Point::new(p.u_px.round() as i32, p.v_px.round() as i32);
                    imgproc::circle(&mut bgr, c, 5, colour, 2, imgproc::LINE_AA, 0)?;
                }
            }
            let mut small = Mat::default();
            imgproc::resize(
                &bgr,
                &mut small,
                Size::new(tw as i32, th as i32),
                0.0,
                0.0,
                imgproc::INTER_AREA,
            )?;
            imgproc::put_text(
                &mut small,
                &format!("frame {i}"),
                Point::new(6, 18),
                imgproc::FONT_HERSHEY_SIMPLEX,
                0.5,
                Scalar::new(255.0, 255.0, 255.0, 0.0),
                1,
                imgproc::LINE_AA,
                false,
            )?;
            let roi = Rect::new(
                ((j % cols) * tw) as i32,
                ((j / cols) * th) as i32,
                tw as i32,
                th as i32,
            );
            let mut dst = Mat::roi_mut(&mut sheet, roi)?;
            small.copy_to(&mut dst)?;
        }
        let path = out.join(format!("contact_{name}_{camera}.png"));
        if !imgcodecs::imwrite_def(&path, &sheet)? {
            bail!("cannot write {}", path.display());
        }
        written.push(path);
    }
    Ok(written)
}

/// Runs a `dataset` subcommand; returns whether it passed.
pub fn run(cmd: DatasetCommand) -> anyhow::Result<bool> {
    match cmd {
        DatasetCommand::Check {
            dataset,
            min_hold,
            strict,
        } => check(&dataset, min_hold, strict),
        DatasetCommand::Plot {
            dataset,
            out,
            demo,
            frames,
        } => {
            let ds = Dataset::open(&dataset)?;
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let mut files = plot_episodes(&ds, &out)?;
            for d in &demo {
                files.extend(contact_sheets(d, &out, frames)?);
            }
            for f in &files {
                println!("wrote {}", f.display());
            }
            Ok(true)
        }
    }
}
