//! # keypoint-detector: images -> 2D hand keypoints
//!
//! One [`HandDetector`] (MediaPipe's palm detection and hand landmark models, shared by all
//! cameras) and one tracking state per camera (the image's `frame_id`). Output per image:
//! `keypoints_2d` with point set `mediapipe21` (all landmarks) or `ftf9` (the authors' 9), the
//! camera in `frame_id`, the image's stamp; a frame without a hand gives the same rows with
//! `visible` false, so downstream nodes see every frame. A `reset` input (any payload) drops
//! the tracked hands (between episodes).
#![warn(missing_docs)]

use std::collections::BTreeMap;
use std::path::PathBuf;

use clap::Parser;
use feelforce_hands::rect::NormRect;
use feelforce_hands::{
    Complexity, DetectorConfig, HandDetector, HandLayout, HandsError, Mode, ModelFiles,
    hand_keypoints,
};
use feelforce_schemas::{Image, Keypoints2d};

/// Configuration (env `FF_DETECTOR_*`).
#[derive(Debug, Clone, Parser)]
#[command(name = "ff-keypoint-detector")]
pub struct Config {
    /// Keypoints to emit: `mediapipe21` (all) or `ftf9` (wrist, index MCP..tip, thumb CMC..tip).
    #[arg(long, env = "FF_DETECTOR_POINT_SET", default_value = "mediapipe21")]
    pub point_set: String,
    /// MediaPipe model complexity: 0 (lite) or 1 (full).
    #[arg(long, env = "FF_DETECTOR_COMPLEXITY", default_value = "1")]
    pub complexity: String,
    /// `tracking` (video: the last landmarks give the next ROI) or `static` (palm detection on
    /// every frame).
    #[arg(long, env = "FF_DETECTOR_MODE", default_value = "tracking")]
    pub mode: String,
    /// Palm detection score threshold (MediaPipe's `min_detection_confidence`).
    #[arg(long, env = "FF_DETECTOR_MIN_DETECTION", default_value_t = 0.5)]
    pub min_detection: f32,
    /// Hand presence threshold (MediaPipe's `min_tracking_confidence`).
    #[arg(long, env = "FF_DETECTOR_MIN_PRESENCE", default_value_t = 0.5)]
    pub min_presence: f32,
    /// Folder of the converted models (default: FF_HAND_MODELS).
    #[arg(long, env = "FF_DETECTOR_MODELS")]
    pub models: Option<PathBuf>,
    /// The set-up's folder of converted models (.env.sh sets it); FF_DETECTOR_MODELS wins.
    #[arg(long, env = "FF_HAND_MODELS")]
    pub hand_models: Option<PathBuf>,
    /// Cameras this node accepts (comma separated; empty: any).
    #[arg(
        long,
        env = "FF_DETECTOR_CAMERAS",
        default_value = "",
        value_delimiter = ','
    )]
    pub cameras: Vec<String>,
    /// Frame size every image must have, `WIDTHxHEIGHT` (empty: any size).
    #[arg(long, env = "FF_DETECTOR_IMAGE_SIZE", default_value = "")]
    pub image_size: String,
    /// ONNX Runtime threads per model.
    #[arg(long, env = "FF_DETECTOR_THREADS", default_value_t = 1)]
    pub threads: usize,
    /// Worker threads, each with its own models; cameras are spread over them (the first
    /// camera to the first worker, ...), so two cameras run in parallel on two cores.
    #[arg(long, env = "FF_DETECTOR_WORKERS", default_value_t = 2)]
    pub workers: usize,
}

impl Config {
    /// Checks every value before a model is opened: an error names the variable, the value
    /// given and the allowed range.
    pub fn validate(&self) -> Result<()> {
        use feelforce_node::check;
        HandLayout::parse(&self.point_set).ok_or_else(|| {
            KeypointDetectorError::Config(format!(
                "FF_DETECTOR_POINT_SET {:?}: use mediapipe21 or ftf9",
                self.point_set
            ))
        })?;
        parse_mode(&self.mode)?;
        Complexity::parse(&self.complexity).map_err(|_| {
            KeypointDetectorError::Config(format!(
                "FF_DETECTOR_COMPLEXITY {:?}: use 0 (lite) or 1 (full)",
                self.complexity
            ))
        })?;
        parse_size(&self.image_size)?;
        check::in_range("FF_DETECTOR_MIN_DETECTION", self.min_detection, 0.0, 1.0)
            .and(check::in_range(
                "FF_DETECTOR_MIN_PRESENCE",
                self.min_presence,
                0.0,
                1.0,
            ))
            .and(check::int_in_range(
                "FF_DETECTOR_THREADS",
                self.threads,
                0,
                64,
            ))
            .and(check::int_in_range(
                "FF_DETECTOR_WORKERS",
                self.workers,
                1,
                16,
            ))
            .map_err(KeypointDetectorError::Config)
    }
}

fn parse_mode(mode: &str) -> Result<Mode> {
    match mode.trim() {
        "tracking" => Ok(Mode::Tracking),
        "static" => Ok(Mode::Static),
        m => Err(KeypointDetectorError::Config(format!(
            "FF_DETECTOR_MODE {m:?}: use tracking or static"
        ))),
    }
}

/// Errors of the node.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum KeypointDetectorError {
    /// The hand pipeline failed (models, runtime, a bad frame).
    #[error(transparent)]
    Hands(#[from] HandsError),
    /// An image could not be converted.
    #[error(transparent)]
    Vision(#[from] feelforce_vision::VisionError),
    /// A configuration value is wrong.
    #[error("{0}")]
    Config(String),
    /// An image from a camera this node was not told about.
    #[error(
        "image from camera {camera:?}, but FF_DETECTOR_CAMERAS lists {known:?}: add it or route only those cameras here"
    )]
    UnknownCamera {
        /// The image's camera.
        camera: String,
        /// The configured cameras.
        known: Vec<String>,
    },
    /// An image of another size than configured.
    #[error(
        "image from camera {camera:?} is {got_w}x{got_h}, FF_DETECTOR_IMAGE_SIZE is {want_w}x{want_h}: fix the camera's resolution or the setting"
    )]
    WrongSize {
        /// The image's camera.
        camera: String,
        /// Width received.
        got_w: u32,
        /// Height received.
        got_h: u32,
        /// Width configured.
        want_w: u32,
        /// Height configured.
        want_h: u32,
    },
}

impl KeypointDetectorError {
    /// Whether the node cannot go on (as opposed to one frame it has to skip).
    pub fn is_fatal(&self) -> bool {
        match self {
            Self::Hands(e) => e.is_fatal(),
            Self::Config(_) => true,
            _ => false,
        }
    }
}

/// Result alias of the node.
pub type Result<T> = std::result::Result<T, KeypointDetectorError>;

/// Parsed settings.
#[derive(Debug, Clone)]
struct Settings {
    layout: HandLayout,
    size: Option<(u32, u32)>,
}

fn parse_size(s: &str) -> Result<Option<(u32, u32)>> {
    if s.trim().is_empty() {
        return Ok(None);
    }
    let bad = || {
        KeypointDetectorError::Config(format!(
            "FF_DETECTOR_IMAGE_SIZE {s:?}: write WIDTHxHEIGHT, e.g. 640x480"
        ))
    };
    let (w, h) = s.trim().split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if w == 0 || h == 0 {
        return Err(bad());
    }
    Ok(Some((w, h)))
}

/// Per-camera hand detection.
pub struct KeypointDetector {
    detector: HandDetector,
    settings: Settings,
    cameras: Vec<String>,
    tracks: BTreeMap<String, Option<NormRect>>,
    /// Frames processed and frames with a hand, per camera.
    counts: BTreeMap<String, (u64, u64)>,
}

impl KeypointDetector {
    /// Checks the configuration and opens the models.
    pub fn new(cfg: &Config) -> Result<Self> {
        cfg.validate()?;
        let layout = HandLayout::parse(&cfg.point_set)
            .ok_or_else(|| KeypointDetectorError::Config("FF_DETECTOR_POINT_SET".into()))?;
        let mode = parse_mode(&cfg.mode)?;
        let complexity = Complexity::parse(&cfg.complexity)?;
        let settings = Settings {
            layout,
            size: parse_size(&cfg.image_size)?,
        };
        let dcfg = DetectorConfig {
            complexity,
            mode,
            min_detection: cfg.min_detection,
            min_presence: cfg.min_presence,
            threads: cfg.threads,
        };
        let files = match cfg.models.as_ref().or(cfg.hand_models.as_ref()) {
            Some(dir) => ModelFiles::in_dir(dir, complexity),
            // in-process runs see the YAML's env only: the process's (.env.sh) then
            None => ModelFiles::from_env(complexity)?,
        };
        let detector = HandDetector::open(&files, dcfg)?;
        Ok(Self {
            detector,
            settings,
            cameras: cfg
                .cameras
                .iter()
                .filter(|c| !c.is_empty())
                .cloned()
                .collect(),
            tracks: BTreeMap::new(),
            counts: BTreeMap::new(),
        })
    }

    /// The keypoints of one image.
    pub fn push(&mut self, image: &Image) -> Result<Keypoints2d> {
        let camera = image.header.frame_id.clone();
        if !self.cameras.is_empty() && !self.cameras.contains(&camera) {
            return Err(KeypointDetectorError::UnknownCamera {
                camera,
                known: self.cameras.clone(),
            });
        }
        if let Some((w, h)) = self.settings.size
            && (image.width, image.height) != (w, h)
        {
            return Err(KeypointDetectorError::WrongSize {
                camera,
                got_w: image.width,
                got_h: image.height,
                want_w: w,
                want_h: h,
            });
        }
        let mat = feelforce_vision::convert::mat_view(image)?;
        let track = self.tracks.entry(camera.clone()).or_default();
        let hand = self.detector.detect_tracked(&mat, track)?;
        let c = self.counts.entry(camera).or_default();
        c.0 += 1;
        c.1 += hand.is_some() as u64;
        Ok(hand_keypoints(
            hand.as_ref(),
            image.header.clone(),
            self.settings.layout,
            image.width,
            image.height,
        ))
    }

    /// Drops every tracked hand.
    pub fn reset(&mut self) {
        self.tracks.clear();
    }

    /// (frames, frames with a hand) per camera.
    pub fn counts(&self) -> &BTreeMap<String, (u64, u64)> {
        &self.counts
    }

    /// The counts, to take them (the node adds them up at a reset).
    pub fn counts_mut(&mut self) -> &mut BTreeMap<String, (u64, u64)> {
        &mut self.counts
    }

    /// Palm detection runs so far (all cameras).
    pub fn palm_runs(&self) -> u64 {
        self.detector.palm_runs()
    }
}

/// (frames, frames with a hand) per camera, and palm detection runs, of a finished worker.
pub type WorkerTotals = (BTreeMap<String, (u64, u64)>, u64);

/// A detection result from a worker: the input id and the keypoints (or the error).
pub type WorkerResult = (String, Result<Keypoints2d>);

/// Detectors on worker threads, one per camera up to `workers` (cameras beyond share them);
/// results come back on the channel given to [`Workers::new`], in each camera's frame order.
pub struct Workers {
    cfg: Config,
    first: Option<KeypointDetector>,
    senders: Vec<std::sync::mpsc::Sender<(String, Image)>>,
    handles: Vec<std::thread::JoinHandle<WorkerTotals>>,
    route: BTreeMap<String, usize>,
    results: std::sync::mpsc::Sender<WorkerResult>,
}

impl Workers {
    /// Checks the configuration and opens the first worker's models (so a missing model fails
    /// at start); the others open when their first camera appears.
    pub fn new(cfg: &Config, results: std::sync::mpsc::Sender<WorkerResult>) -> Result<Self> {
        Ok(Self {
            first: Some(KeypointDetector::new(cfg)?),
            cfg: cfg.clone(),
            senders: Vec::new(),
            handles: Vec::new(),
            route: BTreeMap::new(),
            results,
        })
    }

    /// Hands one image (from input `id`) to its camera's worker.
    pub fn push(&mut self, id: String, image: Image) -> Result<()> {
        let camera = image.header.frame_id.clone();
        let idx = match self.route.get(&camera) {
            Some(&i) => i,
            None => {
                let i = if self.senders.len() < self.cfg.workers {
                    let det = match self.first.take() {
                        Some(d) => d,
                        None => KeypointDetector::new(&self.cfg)?,
                    };
                    let (tx, rx) = std::sync::mpsc::channel::<(String, Image)>();
                    let results = self.results.clone();
                    self.handles.push(std::thread::spawn(move || {
                        let mut det = det;
                        for (id, image) in rx {
                            let r = det.push(&image);
                            if results.send((id, r)).is_err() {
                                break;
                            }
                        }
                        (det.counts().clone(), det.palm_runs())
                    }));
                    self.senders.push(tx);
                    self.senders.len() - 1
                } else {
                    self.route.len() % self.senders.len()
                };
                self.route.insert(camera, i);
                i
            }
        };
        // a worker only stops when its channel closes; a send error means it panicked
        self.senders[idx].send((id, image)).map_err(|_| {
            KeypointDetectorError::Config("a detector worker thread ended unexpectedly".into())
        })
    }

    /// Tells every worker to drop its tracked hands (after the frames already queued).
    pub fn reset(&mut self) {
        // workers keep state per camera; starting them afresh is the simplest exact reset
        let _ = self.finish();
    }

    /// Waits for queued frames to be processed; returns (frames, frames with a hand) per camera
    /// and the palm detection runs. Workers start afresh on the next image.
    pub fn finish(&mut self) -> WorkerTotals {
        self.senders.clear();
        self.route.clear();
        let mut counts = BTreeMap::new();
        let mut palm = 0;
        for h in self.handles.drain(..) {
            if let Ok((c, p)) = h.join() {
                counts.extend(c);
                palm += p;
            }
        }
        (counts, palm)
    }
}

mod node;
pub use node::DetectorNode;

#[cfg(test)]
mod tests;
