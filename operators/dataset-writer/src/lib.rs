//! # dataset-writer: one demonstration -> one LeRobot v3 episode
//!
//! [`Episode`] collects the streams of one demonstration (robot states from the retargeter,
//! object points from the triangulator, optionally a separate force stream) and
//! [`Episode::frames`] aligns them: the robot states are the reference (one per camera frame),
//! every `subsample`-th is kept (the authors subsample 30 fps by 3 to ~10 Hz; the paper runs the
//! policy at ~6 Hz), and each kept frame takes the object points and force sample nearest in
//! capture time within `sync_ms` (never by arrival order). Invalid object points keep the last
//! valid position; a frame with no object points seen yet is dropped from the start, and the
//! count is reported. [`write_dataset`] writes the LeRobot v3 layout with feelforce-lerobot.
#![warn(missing_docs)]

use std::path::PathBuf;

use clap::Parser;
use feelforce_lerobot::{DatasetWriter, EpisodeFrames, ftf_features};
use feelforce_schemas::{ForceSample, Points3d, RobotState};

/// Configuration (env `FF_WRITER_*`).
#[derive(Debug, Clone, Parser)]
#[command(name = "ff-dataset-writer")]
pub struct Config {
    /// Dataset folder to create (must not hold a dataset).
    #[arg(long, env = "FF_WRITER_OUT")]
    pub out: PathBuf,
    /// Rate of the reference stream (robot states, one per camera frame), Hz.
    #[arg(long, env = "FF_WRITER_REFERENCE_HZ", default_value_t = 30.0)]
    pub reference_hz: f64,
    /// Keep every N-th reference frame (the authors: 3).
    #[arg(long, env = "FF_WRITER_SUBSAMPLE", default_value_t = 3)]
    pub subsample: usize,
    /// Largest stamp difference when pairing streams, ms.
    #[arg(long, env = "FF_WRITER_SYNC_MS", default_value_t = 50.0)]
    pub sync_ms: f64,
    /// Task description stored with the episode.
    #[arg(long, env = "FF_WRITER_TASK", default_value = "demonstration")]
    pub task: String,
    /// Robot type in info.json.
    #[arg(long, env = "FF_WRITER_ROBOT_TYPE", default_value = "franka_panda")]
    pub robot_type: String,
}

/// Errors of the writer.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WriterError {
    /// A configuration value is out of range.
    #[error("dataset-writer: {0}")]
    Config(String),
    /// The streams cannot make an episode.
    #[error("dataset-writer: {0}")]
    Data(String),
    /// Writing the dataset failed.
    #[error(transparent)]
    LeRobot(#[from] feelforce_lerobot::LeRobotError),
}

impl Config {
    /// Checks values clap cannot.
    pub fn validate(&self) -> Result<(), WriterError> {
        if !(self.reference_hz.is_finite() && self.reference_hz > 0.0) {
            return Err(WriterError::Config(format!(
                "reference_hz {} must be > 0",
                self.reference_hz
            )));
        }
        if self.subsample == 0 {
            return Err(WriterError::Config("subsample must be at least 1".into()));
        }
        if !(self.sync_ms.is_finite() && self.sync_ms >= 0.0) {
            return Err(WriterError::Config(format!(
                "sync_ms {} must be >= 0",
                self.sync_ms
            )));
        }
        Ok(())
    }

    /// The dataset's frame rate: reference rate / subsample, rounded (LeRobot stores an integer).
    pub fn fps(&self) -> u32 {
        (self.reference_hz / self.subsample as f64).round().max(1.0) as u32
    }
}

/// The streams of one demonstration.
#[derive(Debug, Default, Clone)]
pub struct Episode {
    /// Robot states (reference).
    pub states: Vec<RobotState>,
    /// Object points.
    pub objects: Vec<Points3d>,
    /// Force samples (when the force is not taken from the robot state).
    pub forces: Vec<ForceSample>,
}

/// What aligning dropped.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct AlignReport {
    /// Kept frames.
    pub frames: usize,
    /// Leading frames dropped because no object point had been seen yet.
    pub dropped_leading: usize,
    /// Frames whose object points came from an earlier frame (no set within sync_ms).
    pub held_objects: usize,
    /// Frames whose force came from the robot state (no force sample within sync_ms).
    pub state_force: usize,
}

fn nearest<T>(items: &[T], stamp: i64, tol_ns: i64, key: impl Fn(&T) -> i64) -> Option<&T> {
    let i = items.partition_point(|x| key(x) < stamp);
    [i.checked_sub(1), Some(i)]
        .into_iter()
        .flatten()
        .filter_map(|j| items.get(j))
        .filter(|x| (key(x) - stamp).abs() <= tol_ns)
        .min_by_key(|x| (key(x) - stamp).abs())
}

impl Episode {
    /// Aligns and subsamples into LeRobot frames (feature layout `ftf_features`).
    pub fn frames(&mut self, cfg: &Config) -> Result<(EpisodeFrames, AlignReport), WriterError> {
        self.states.sort_by_key(|s| s.header.stamp_ns);
        self.objects.sort_by_key(|o| o.header.stamp_ns);
        self.forces.sort_by_key(|f| f.header.stamp_ns);
        let Some(first) = self.states.first() else {
            return Err(WriterError::Data(
                "no robot states arrived: nothing to write".into(),
            ));
        };
        let nr = first.keypoints.len();
        if nr == 0 {
            return Err(WriterError::Data("robot states carry no keypoints".into()));
        }
        let no = self.objects.first().map_or(0, |o| o.points.len());
        let tol = (cfg.sync_ms * 1e6) as i64;
        let mut f: std::collections::BTreeMap<String, Vec<f32>> = Default::default();
        let mut report = AlignReport::default();
        let mut last_objects: Option<Vec<[f32; 3]>> = None;
        let mut len = 0;
        for (k, s) in self.states.iter().enumerate() {
            if k % cfg.subsample != 0 {
                continue;
            }
            if s.keypoints.len() != nr {
                return Err(WriterError::Data(format!(
                    "robot state at {} ns has {} keypoints, the first had {nr}",
                    s.header.stamp_ns,
                    s.keypoints.len()
                )));
            }
            let stamp = s.header.stamp_ns;
            if no > 0 {
                let found = nearest(&self.objects, stamp, tol, |o| o.header.stamp_ns);
                match found {
                    Some(set) => {
                        if set.points.len() != no {
                            return Err(WriterError::Data(format!(
                                "object points at {} ns: {} points, the first set had {no}",
                                set.header.stamp_ns,
                                set.points.len()
                            )));
                        }
                        let prev = last_objects.clone();
                        let now: Vec<[f32; 3]> = set
                            .points
                            .iter()
                            .enumerate()
                            .map(|(i, p)| {
                                if p.valid {
                                    Some([
                                        p.position_m.x as f32,
                                        p.position_m.y as f32,
                                        p.position_m.z as f32,
                                    ])
                                } else {
                                    prev.as_ref().map(|v| v[i])
                                }
                            })
                            .collect::<Option<Vec<_>>>()
                            .unwrap_or_default();
                        if now.len() == no {
                            last_objects = Some(now);
                        }
                    }
                    None => report.held_objects += usize::from(last_objects.is_some()),
                }
                let Some(objs) = &last_objects else {
                    report.dropped_leading += 1;
                    continue;
                };
                f.entry("observation.object_points".into())
                    .or_default()
                    .extend(objs.iter().flatten());
            }
            f.entry("observation.robot_points".into())
                .or_default()
                .extend(
                    s.keypoints
                        .iter()
                        .flat_map(|p| [p.x as f32, p.y as f32, p.z as f32]),
                );
            f.entry("observation.gripper".into())
                .or_default()
                .push(if s.gripper_closed { 1.0 } else { -1.0 });
            f.entry("observation.gripper_width".into())
                .or_default()
                .push(s.gripper_width_m as f32);
            let force = match nearest(&self.forces, stamp, tol, |x| x.header.stamp_ns) {
                Some(x) => x.force,
                None => {
                    report.state_force += 1;
                    s.force
                }
            };
            f.entry("observation.force".into())
                .or_default()
                .push(force as f32);
            let p = s.base_from_ee.translation.vector;
            let q = s.base_from_ee.rotation.quaternion();
            f.entry("observation.ee_pose".into())
                .or_default()
                .extend([p.x, p.y, p.z, q.w, q.i, q.j, q.k].map(|v| v as f32));
            len += 1;
        }
        if len == 0 {
            return Err(WriterError::Data(format!(
                "no frame has object points ({} robot states, {} object point sets): is the point tracker wired?",
                self.states.len(),
                self.objects.len()
            )));
        }
        report.frames = len;
        Ok((
            EpisodeFrames {
                len,
                task: cfg.task.clone(),
                features: f,
            },
            report,
        ))
    }

    /// Robot keypoints and object points per frame (for the feature table).
    pub fn sizes(&self) -> (usize, usize) {
        (
            self.states.first().map_or(0, |s| s.keypoints.len()),
            self.objects.first().map_or(0, |o| o.points.len()),
        )
    }
}

/// Writes `episode` as a one-episode dataset at `cfg.out`.
pub fn write_dataset(cfg: &Config, episode: &mut Episode) -> Result<AlignReport, WriterError> {
    cfg.validate()?;
    let (frames, report) = episode.frames(cfg)?;
    let (nr, no) = episode.sizes();
    let mut w = DatasetWriter::create(
        &cfg.out,
        cfg.fps(),
        Some(&cfg.robot_type),
        ftf_features(nr, no),
    )?;
    w.add_episode(&frames)?;
    w.finish()?;
    Ok(report)
}

#[cfg(test)]
mod tests;
