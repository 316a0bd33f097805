//! # point-tracker: images -> tracked scene points
//!
//! The annotation (`feelforce annotate`) names points on one frame of each camera. On the first
//! frame of each camera in the stream, [`SceneTracker`] moves them there (propagation: the
//! stream is usually another demo than the annotated one; the same demo gives the identity)
//! and then tracks them frame by frame. Output per image: `keypoints_2d` with point set
//! `scene`, the annotation's point names in order (`Annotation::point_names`), `visible` false
//! for lost points, for names this camera has not annotated, and (for the whole episode) for
//! points propagation flagged for review: their start is doubtful, so they are not reported. With the triangulator this gives
//! the 3D object points. A `reset` input (any payload) starts over on the next frames: send it
//! between episodes.
#![warn(missing_docs)]

use std::collections::BTreeMap;
use std::path::PathBuf;

use clap::Parser;
use feelforce_node::{Ctx, Flow, Message, Node, NodeDef, Port, PortKind};
use feelforce_scene::onnx::OnnxOnlineTracker;
use feelforce_scene::{
    Annotation, LkTracker, PointTracker, PropagateConfig, Propagator, SceneError, TrackerConfig,
};
use feelforce_schemas::ArrowMessage;
use feelforce_schemas::{Header, Image, Keypoint2d, Keypoints2d};
use nalgebra::Point2;

/// Which tracker follows the points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    /// Pyramidal Lucas-Kanade with forward-backward check and re-acquisition (OpenCV).
    Lk,
    /// An ONNX model with CoTracker's online interface (`--model`).
    Onnx,
}

/// Configuration (env `FF_TRACKER_*`).
#[derive(Debug, Clone, Parser)]
#[command(name = "ff-point-tracker")]
pub struct Config {
    /// Annotation YAML (`feelforce annotate`).
    #[arg(long, env = "FF_TRACKER_ANNOTATION")]
    pub annotation: PathBuf,
    /// Tracker backend.
    #[arg(long, env = "FF_TRACKER_BACKEND", value_enum, default_value_t = Backend::Lk)]
    pub backend: Backend,
    /// ONNX model of the `onnx` tracking backend.
    #[arg(long, env = "FF_TRACKER_MODEL")]
    pub model: Option<PathBuf>,
    /// ONNX feature extractor for propagation (default: SIFT features).
    #[arg(long, env = "FF_TRACKER_PROPAGATION_MODEL")]
    pub propagation_model: Option<PathBuf>,
    /// Move the annotated points to the first frame of the stream (turn off when the stream is
    /// the annotated recording itself and starts at the annotated frame).
    #[arg(long, env = "FF_TRACKER_PROPAGATE", default_value_t = true, action = clap::ArgAction::Set)]
    pub propagate: bool,
    /// ONNX Runtime threads.
    #[arg(long, env = "FF_TRACKER_THREADS", default_value_t = 1)]
    pub threads: usize,
    /// Point set name written into the output.
    #[arg(long, env = "FF_TRACKER_POINT_SET", default_value = "scene")]
    pub point_set: String,
}

impl Config {
    /// Checks every value before the annotation or a model is read: an error names the
    /// variable, the value given and the allowed range.
    pub fn validate(&self) -> Result<(), PointTrackerError> {
        use feelforce_node::check;
        if self.backend == Backend::Onnx && self.model.is_none() {
            return Err(PointTrackerError::Config(
                "FF_TRACKER_BACKEND=onnx needs a model: set FF_TRACKER_MODEL (or use backend lk)"
                    .into(),
            ));
        }
        check::int_in_range("FF_TRACKER_THREADS", self.threads, 0, 64)
            .and(check::non_empty("FF_TRACKER_POINT_SET", &self.point_set))
            .map_err(PointTrackerError::Config)
    }
}

/// Errors of the node.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PointTrackerError {
    /// The scene library failed (annotation, tracking, propagation, model).
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// An image could not be converted.
    #[error(transparent)]
    Vision(#[from] feelforce_vision::VisionError),
    /// An image from a camera the annotation does not know.
    #[error(
        "image from camera {camera:?}, but the annotation {annotation} has cameras {known:?}: annotate this camera or route only annotated cameras here"
    )]
    UnknownCamera {
        /// The image's camera.
        camera: String,
        /// The annotation file.
        annotation: String,
        /// Its cameras.
        known: Vec<String>,
    },
    /// The image size differs from the annotated one.
    #[error("camera {camera}: image {got} but the annotation was made on {want} images")]
    Size {
        /// The camera.
        camera: String,
        /// The image's size.
        got: String,
        /// The annotation's size.
        want: String,
    },
    /// A configuration value is unusable.
    #[error("{0}")]
    Config(String),
}

impl PointTrackerError {
    /// A model or annotation that cannot work ends the node; a bad frame does not.
    pub fn is_fatal(&self) -> bool {
        matches!(
            self,
            Self::Scene(SceneError::Ort(_) | SceneError::Annotation { .. })
        )
    }
}

struct CameraTrack {
    tracker: Box<dyn PointTracker>,
    /// Points propagation could not place: never reported visible in this episode (a person
    /// fixes them in the annotator; tracking a wrong start would report wrong points).
    suppressed: Vec<bool>,
    /// For each output name, the index among this camera's points.
    slots: Vec<Option<usize>>,
}

/// The tracking state of all cameras.
pub struct SceneTracker {
    cfg: Config,
    annotation: Annotation,
    names: Vec<String>,
    cameras: BTreeMap<String, CameraTrack>,
    propagator: Option<Propagator>,
    review: Vec<(String, String, String)>,
}

impl SceneTracker {
    /// Loads the annotation and checks the configuration.
    pub fn new(cfg: Config) -> Result<Self, PointTrackerError> {
        cfg.validate()?;
        let annotation = Annotation::load(&cfg.annotation)?;
        let names = annotation.point_names();
        if names.is_empty() {
            return Err(PointTrackerError::Config(format!(
                "the annotation {} has no points: add some with `feelforce annotate`",
                cfg.annotation.display()
            )));
        }
        Ok(Self {
            cfg,
            annotation,
            names,
            cameras: BTreeMap::new(),
            propagator: None,
            review: Vec::new(),
        })
    }

    /// The output point names, in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Points propagation flagged so far: (camera, name, reason).
    pub fn review(&self) -> &[(String, String, String)] {
        &self.review
    }

    /// Forgets all tracks: the next image of each camera starts over (new episode).
    pub fn reset(&mut self) {
        self.cameras.clear();
    }

    fn start(
        &mut self,
        camera: &str,
        frame: &feelforce_vision::opencv::core::Mat,
    ) -> Result<Vec<Keypoint2d>, PointTrackerError> {
        let ca = &self.annotation.cameras[camera];
        let annotated: Vec<Point2<f64>> = ca
            .points
            .iter()
            .map(|p| Point2::new(p.u_px, p.v_px))
            .collect();
        let reference = if self.cfg.propagate {
            self.annotation.load_image(&self.cfg.annotation, camera)?
        } else {
            None
        };
        let mut conf = vec![1.0f32; annotated.len()];
        let mut ok = vec![true; annotated.len()];
        let start = match reference {
            Some(reference) => {
                if self.propagator.is_none() {
                    self.propagator = Some(Propagator::new(PropagateConfig {
                        model: self.cfg.propagation_model.clone(),
                        threads: self.cfg.threads,
                        ..Default::default()
                    })?);
                }
                let prop = self.propagator.as_mut().expect("just set");
                let found = prop.propagate(&reference, &annotated, frame)?;
                for (k, f) in found.iter().enumerate() {
                    conf[k] = f.confidence;
                    if f.needs_review {
                        ok[k] = false;
                        let why = f.reason.clone().unwrap_or_default();
                        tracing::warn!(camera, point = %ca.points[k].name, "propagated point needs review: {why}");
                        self.review
                            .push((camera.to_string(), ca.points[k].name.clone(), why));
                    }
                }
                found.iter().map(|f| Point2::new(f.u_px, f.v_px)).collect()
            }
            None => annotated,
        };
        let tracker: Box<dyn PointTracker> = match self.cfg.backend {
            Backend::Lk => Box::new(LkTracker::new(TrackerConfig::default(), frame, &start)?),
            Backend::Onnx => {
                let model = self.cfg.model.as_ref().expect("checked in new");
                Box::new(OnnxOnlineTracker::new(
                    model,
                    self.cfg.threads,
                    frame,
                    &start,
                )?)
            }
        };
        let slots = self
            .names
            .iter()
            .map(|n| ca.points.iter().position(|p| &p.name == n))
            .collect();
        let suppressed = ok.iter().map(|o| !o).collect();
        self.cameras.insert(
            camera.to_string(),
            CameraTrack {
                tracker,
                suppressed,
                slots,
            },
        );
        Ok(start
            .iter()
            .zip(conf.iter().zip(&ok))
            .map(|(p, (c, ok))| Keypoint2d {
                u_px: p.x,
                v_px: p.y,
                confidence: if *ok { *c } else { 0.0 },
                visible: *ok,
                interpolated: false,
            })
            .collect())
    }

    /// Tracks into one image; the camera is its `frame_id`.
    pub fn push(&mut self, image: &Image) -> Result<Keypoints2d, PointTrackerError> {
        let camera = image.header.frame_id.clone();
        let Some(ca) = self.annotation.cameras.get(&camera) else {
            return Err(PointTrackerError::UnknownCamera {
                camera,
                annotation: self.cfg.annotation.display().to_string(),
                known: self.annotation.cameras.keys().cloned().collect(),
            });
        };
        if (image.width, image.height) != (ca.width, ca.height) {
            return Err(PointTrackerError::Size {
                camera,
                got: format!("{}x{}", image.width, image.height),
                want: format!("{}x{}", ca.width, ca.height),
            });
        }
        let frame = feelforce_vision::convert::mat_view(image)?;
        let own: Vec<Keypoint2d> = match self.cameras.get_mut(&camera) {
            Some(t) => t
                .tracker
                .track(&frame)?
                .into_iter()
                .map(|p| Keypoint2d {
                    u_px: p.u_px,
                    v_px: p.v_px,
                    confidence: p.confidence,
                    visible: p.visible,
                    interpolated: false,
                })
                .collect(),
            None => self.start(&camera, &frame)?,
        };
        let track = &self.cameras[&camera];
        let points = track
            .slots
            .iter()
            .map(|s| match s {
                Some(i) if !track.suppressed[*i] => own[*i],
                _ => Keypoint2d {
                    u_px: 0.0,
                    v_px: 0.0,
                    confidence: 0.0,
                    visible: false,
                    interpolated: false,
                },
            })
            .collect();
        let mut header = Header::new(image.header.stamp_ns, camera);
        header.seq = image.header.seq;
        Ok(Keypoints2d {
            header,
            point_set: self.cfg.point_set.clone(),
            width: image.width,
            height: image.height,
            points,
        })
    }
}
/// The tracker as a node (the frames it sent, for the end's log).
pub struct TrackerNode {
    tracker: SceneTracker,
    frames: u64,
}

impl Node for TrackerNode {
    fn on_input(
        &mut self,
        ctx: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        if input == "reset" {
            self.tracker.reset();
            tracing::info!("reset: tracks start over on the next frames");
            return Ok(Flow::Continue);
        }
        let image: Image = msg.decode(input)?;
        match self.tracker.push(&image) {
            Ok(points) => {
                ctx.send("points", &points)?;
                self.frames += 1;
            }
            // a model or annotation that cannot work is fatal; a bad frame is not
            Err(e) if e.is_fatal() => return Err(feelforce_node::NodeError::fatal(e)),
            Err(e) => return Err(feelforce_node::NodeError::input(input, e)),
        }
        Ok(Flow::Continue)
    }

    fn finish(&mut self, _ctx: &mut Ctx) -> feelforce_node::Result<()> {
        let review = self.tracker.review();
        if !review.is_empty() {
            tracing::warn!(
                count = review.len(),
                "propagated points need review: fix them with `feelforce annotate --load`"
            );
        }
        tracing::info!(frames = self.frames, "point-tracker done");
        Ok(())
    }
}

impl NodeDef for TrackerNode {
    type Config = Config;
    const NAME: &'static str = "ff-point-tracker";
    const ABOUT: &'static str = "camera images (any input ids) -> 2D scene points per camera: propagated from the annotation, then tracked";

    fn inputs() -> Vec<Port> {
        vec![Port::any(
            "reset",
            "any message: tracks start over on the next frames",
        )]
    }
    fn any_inputs() -> Option<PortKind> {
        Some(PortKind::Message(Image::KIND))
    }
    fn outputs() -> Vec<Port> {
        vec![Port::of::<Keypoints2d>(
            "points",
            "the scene points per camera",
        )]
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        let tracker = SceneTracker::new(cfg.clone())
            .map_err(|e| feelforce_node::NodeError::config(Self::NAME, e))?;
        tracing::info!(annotation = %cfg.annotation.display(), points = ?tracker.names(), backend = ?cfg.backend, "tracking scene points");
        Ok(TrackerNode { tracker, frames: 0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`Config::validate`] refuses every value out of range, naming its variable, before
    /// the annotation is read.
    #[test]
    fn every_setting_out_of_range_is_an_error_naming_its_variable() {
        for (args, var) in [
            (&["--threads", "65"][..], "FF_TRACKER_THREADS=65"),
            (&["--point-set", ""][..], "FF_TRACKER_POINT_SET"),
            (&["--backend", "onnx"][..], "FF_TRACKER_MODEL"),
        ] {
            let c = Config::parse_from(
                ["x", "--annotation", "/nonexistent.yml"]
                    .into_iter()
                    .chain(args.iter().copied()),
            );
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(var), "{args:?}: {e}");
            let e = SceneTracker::new(c).err().unwrap().to_string();
            assert!(e.contains(var), "checked before the annotation: {e}");
        }
        let c = Config::parse_from(["x", "--annotation", "a.yml"]);
        assert!(c.validate().is_ok());
    }
}
