//! The hand pipeline of MediaPipe's Hands solution (one hand): palm detection -> rotated ROI ->
//! landmarks, and the tracking mode that derives the next frame's ROI from the landmarks and
//! runs palm detection again only when the hand's presence drops.

use opencv::core::{CV_8UC1, CV_8UC3, Mat};
use opencv::prelude::*;

use crate::landmark::{HandLandmarks, Handedness, LandmarkModel, NUM_LANDMARKS};
use crate::models::{Complexity, ModelFiles};
use crate::palm::PalmDetector;
use crate::rect::{LANDMARKS_TO_ROI, NormRect, PALM_TO_ROI};
use crate::{HandsError, Result};

/// Smallest image side the detector accepts.
pub const MIN_SIDE_PX: i32 = 16;

/// How frames relate to each other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// Every frame on its own: palm detection each time (`static_image_mode=True`).
    Static,
    /// A video: the last landmarks give the next ROI; palm detection runs when there is no
    /// hand being tracked or its presence drops below `min_presence`.
    #[default]
    Tracking,
}

/// Detector settings (MediaPipe Hands' options).
#[derive(Debug, Clone)]
pub struct DetectorConfig {
    /// Lite or full models.
    pub complexity: Complexity,
    /// Static images or video.
    pub mode: Mode,
    /// `min_detection_confidence`: palm score threshold.
    pub min_detection: f32,
    /// `min_tracking_confidence`: hand presence threshold of the landmark model.
    pub min_presence: f32,
    /// ONNX Runtime intra-op threads per model (0: its choice).
    pub threads: usize,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            complexity: Complexity::Full,
            mode: Mode::Tracking,
            min_detection: 0.5,
            min_presence: 0.5,
            threads: 1,
        }
    }
}

impl DetectorConfig {
    /// Checks the thresholds.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("min_detection", self.min_detection),
            ("min_presence", self.min_presence),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(HandsError::Config(format!(
                    "{name} = {v}: a probability threshold must be in [0, 1]"
                )));
            }
        }
        Ok(())
    }
}

/// A detected hand.
#[derive(Debug, Clone, PartialEq)]
pub struct Hand {
    /// The 21 landmarks in MediaPipe's order: u, v in pixels (u = x * width), z relative depth
    /// in pixels of the same scale.
    pub landmarks_px: [[f32; 3]; NUM_LANDMARKS],
    /// Hand presence probability from the landmark model.
    pub presence: f32,
    /// MediaPipe's handedness label and its probability.
    pub handedness: (Handedness, f32),
    /// Score of the palm detection this hand came from; `None` when it was tracked from the
    /// previous frame's landmarks.
    pub palm_score: Option<f32>,
    /// The ROI the landmarks were read in.
    pub roi: NormRect,
}

/// MediaPipe-compatible single-hand detector for one camera (it keeps tracking state).
pub struct HandDetector {
    palm: PalmDetector,
    landmark: LandmarkModel,
    cfg: DetectorConfig,
    next_roi: Option<NormRect>,
    palm_runs: u64,
}

impl HandDetector {
    /// Opens the two models.
    pub fn open(files: &ModelFiles, cfg: DetectorConfig) -> Result<Self> {
        cfg.validate()?;
        let mut palm = PalmDetector::open(&files.palm, cfg.threads)?;
        palm.min_score = cfg.min_detection;
        let landmark = LandmarkModel::open(&files.landmark, cfg.threads)?;
        Ok(Self {
            palm,
            landmark,
            cfg,
            next_roi: None,
            palm_runs: 0,
        })
    }

    /// Opens the models of `$FF_HAND_MODELS`.
    pub fn from_env(cfg: DetectorConfig) -> Result<Self> {
        let files = ModelFiles::from_env(cfg.complexity)?;
        Self::open(&files, cfg)
    }

    /// Forgets the tracked hand (the next frame runs palm detection).
    pub fn reset(&mut self) {
        self.next_roi = None;
    }

    /// How many times palm detection ran.
    pub fn palm_runs(&self) -> u64 {
        self.palm_runs
    }

    /// The settings.
    pub fn config(&self) -> &DetectorConfig {
        &self.cfg
    }

    /// The hand in an 8-bit BGR (or grey) image, if there is one (tracking state kept in the
    /// detector: one camera).
    pub fn detect(&mut self, image: &Mat) -> Result<Option<Hand>> {
        let mut track = self.next_roi.take();
        let out = self.detect_tracked(image, &mut track);
        self.next_roi = track;
        out
    }

    /// [`Self::detect`] with the tracking state held by the caller (one state per camera, one
    /// detector for all cameras: the models are shared).
    pub fn detect_tracked(
        &mut self,
        image: &Mat,
        track: &mut Option<NormRect>,
    ) -> Result<Option<Hand>> {
        let converted = checked_bgr(image)?;
        let bgr = converted.as_ref().unwrap_or(image);
        let (w, h) = (bgr.cols() as u32, bgr.rows() as u32);
        if self.cfg.mode == Mode::Tracking
            && let Some(roi) = track.take()
        {
            let lm = self.landmark.run(bgr, &roi)?;
            if lm.presence >= self.cfg.min_presence {
                return Ok(Some(self.accept(lm, roi, None, w, h, track)));
            }
        }
        self.palm_runs += 1;
        let palms = self.palm.detect(bgr)?;
        let Some(best) = palms.first() else {
            return Ok(None);
        };
        let roi =
            NormRect::from_palm(best.bbox, &best.keypoints, w, h).transformed(&PALM_TO_ROI, w, h);
        if !roi.is_valid() {
            return Ok(None);
        }
        let lm = self.landmark.run(bgr, &roi)?;
        if lm.presence < self.cfg.min_presence {
            return Ok(None);
        }
        Ok(Some(self.accept(lm, roi, Some(best.score), w, h, track)))
    }

    fn accept(
        &self,
        lm: HandLandmarks,
        roi: NormRect,
        palm_score: Option<f32>,
        w: u32,
        h: u32,
        track: &mut Option<NormRect>,
    ) -> Hand {
        if self.cfg.mode == Mode::Tracking {
            let xy: Vec<[f32; 2]> = lm.points.iter().map(|p| [p[0], p[1]]).collect();
            let next = NormRect::from_landmarks(&xy, w, h).transformed(&LANDMARKS_TO_ROI, w, h);
            *track = next.is_valid().then_some(next);
        }
        let (fw, fh) = (w as f32, h as f32);
        Hand {
            landmarks_px: lm.points.map(|p| [p[0] * fw, p[1] * fh, p[2] * fw]),
            presence: lm.presence,
            handedness: lm.handedness,
            palm_score,
            roi,
        }
    }
}

/// Checks the image: 8-bit BGR frames are used as they are (`None`: no copy; the networks'
/// inputs are warped out of them), grey ones come back converted to BGR; anything else is an
/// error that says what is wrong with it.
fn checked_bgr(image: &Mat) -> Result<Option<Mat>> {
    let (w, h) = (image.cols(), image.rows());
    if image.empty() || w <= 0 || h <= 0 {
        return Err(HandsError::Input(
            "empty image: the hand detector needs a frame with pixels".into(),
        ));
    }
    if w < MIN_SIDE_PX || h < MIN_SIDE_PX {
        return Err(HandsError::Input(format!(
            "image of {w}x{h} pixels is too small for hand detection (at least {MIN_SIDE_PX}x{MIN_SIDE_PX})"
        )));
    }
    let t = image.typ();
    if t == CV_8UC3 {
        Ok(None)
    } else if t == CV_8UC1 {
        let mut out = Mat::default();
        opencv::imgproc::cvt_color_def(image, &mut out, opencv::imgproc::COLOR_GRAY2BGR)?;
        Ok(Some(out))
    } else {
        Err(HandsError::Input(format!(
            "image of OpenCV type {t}: the hand detector takes 8-bit BGR or grey frames"
        )))
    }
}
