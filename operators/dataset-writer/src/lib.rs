//! # dataset-writer: one demonstration -> one LeRobot v3 episode
//!
//! [`Episode`] collects the streams of one demonstration (robot states from the retargeter,
//! object points from the triangulator, optionally a separate force stream) and
//! [`Episode::frames`] aligns them: the robot states are the reference (one per camera frame),
//! every `subsample`-th is kept (the authors subsample 30 fps by 3 to ~10 Hz; the paper runs the
//! policy at ~6 Hz), and each kept frame takes the object points and force sample nearest in
//! capture time within `sync_ms` (never by arrival order). Invalid object points keep the last
//! valid position; a frame with no object points seen yet is dropped from the start, and the
//! count is reported. Camera images on `camera_1` / `camera_2` (any input named `camera*`)
//! become the video features `observation.images.<input>`: each kept frame takes the image
//! nearest in capture time, so each video has one frame per data row (H.264 MP4 in LeRobot's
//! `videos/` layout). Raw images are held as JPEG (quality 95) until the episode is written,
//! to keep a long demonstration in memory. [`write_dataset`] writes the LeRobot v3 layout
//! with feelforce-lerobot (with `observation.state` and `action`).
#![warn(missing_docs)]

use std::path::PathBuf;

use clap::Parser;
use feelforce_lerobot::episode::EpisodeOptions;
use feelforce_node::{Ctx, Flow, Message, Node, NodeDef, Port};
use feelforce_schemas::{ForceSample, Image, Points3d, RobotState};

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
    /// Writing the dataset failed.
    #[error(transparent)]
    LeRobot(#[from] feelforce_lerobot::LeRobotError),
}

impl Config {
    /// Checks values clap cannot.
    pub fn validate(&self) -> Result<(), WriterError> {
        self.options()
            .validate()
            .map_err(|e| WriterError::Config(e.to_string()))
    }

    /// The dataset's frame rate: reference rate / subsample, rounded (LeRobot stores an integer).
    pub fn fps(&self) -> u32 {
        self.options().fps()
    }
}

pub use feelforce_lerobot::episode::{AlignReport, Episode};

impl Config {
    /// The episode options of this configuration.
    pub fn options(&self) -> EpisodeOptions {
        EpisodeOptions {
            out: self.out.clone(),
            reference_hz: self.reference_hz,
            subsample: self.subsample,
            sync_ms: self.sync_ms,
            task: self.task.clone(),
            robot_type: self.robot_type.clone(),
        }
    }
}

/// Writes `episode` as a one-episode dataset at `cfg.out` ([`feelforce_lerobot::episode::write_episode`]).
pub fn write_dataset(cfg: &Config, episode: &mut Episode) -> Result<AlignReport, WriterError> {
    cfg.validate()?;
    Ok(feelforce_lerobot::episode::write_episode(
        &cfg.options(),
        episode,
    )?)
}

/// The writer as a node: the episode is buffered and written when the inputs end.
pub struct WriterNode {
    cfg: Config,
    episode: Episode,
}

impl Node for WriterNode {
    fn on_input(
        &mut self,
        _ctx: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        match input {
            "state" => self.episode.states.push(msg.decode(input)?),
            "object_points" => self.episode.objects.push(msg.decode(input)?),
            camera if camera.starts_with("camera") => {
                let image: Image = msg.decode(input)?;
                let image = feelforce_lerobot::video::compact(image).map_err(|e| {
                    feelforce_node::NodeError::fatal(format!("input {camera}: {e}"))
                })?;
                self.episode
                    .images
                    .entry(camera.to_string())
                    .or_default()
                    .push(image);
            }
            _ => self.episode.forces.push(msg.decode(input)?),
        }
        Ok(Flow::Continue)
    }

    fn finish(&mut self, _ctx: &mut Ctx) -> feelforce_node::Result<()> {
        let report = write_dataset(&self.cfg, &mut self.episode)
            .map_err(feelforce_node::NodeError::fatal)?;
        tracing::info!(out = %self.cfg.out.display(), ?report, "dataset written");
        Ok(())
    }
}

impl NodeDef for WriterNode {
    type Config = Config;
    const NAME: &'static str = "ff-dataset-writer";
    const ABOUT: &'static str = "one demonstration's robot states, object points, force and camera images -> a LeRobot v3 episode (cameras as H.264 videos), written when the inputs end (give every input queue_policy: backpressure)";

    fn inputs() -> Vec<Port> {
        vec![
            Port::of::<RobotState>("state", "retargeted robot states"),
            Port::of::<Points3d>("object_points", "triangulated scene points"),
            Port::of::<ForceSample>("force", "a force stream (default: the states' force)"),
            Port::of::<Image>(
                "camera_1",
                "camera images -> video observation.images.camera_1 (optional)",
            ),
            Port::of::<Image>(
                "camera_2",
                "camera images -> video observation.images.camera_2 (optional)",
            ),
        ]
    }
    fn outputs() -> Vec<Port> {
        Vec::new()
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        cfg.validate()
            .map_err(|e| feelforce_node::NodeError::config(Self::NAME, e))?;
        Ok(WriterNode {
            cfg,
            episode: Episode::default(),
        })
    }
}

#[cfg(test)]
mod tests;
