//! Hand landmarks: MediaPipe's landmark model (`hand_landmark_{lite,full}`) on the rotated
//! crop of a hand ROI, projected back to the image (`HandLandmarkCpu`).

use std::path::{Path, PathBuf};

use feelforce_ort::ort::session::Session;
use opencv::core::Mat;

use crate::Result;
use crate::palm::check_interface;
use crate::rect::{Border, NormRect, image_to_tensor, unpad};

/// Input side of the landmark model (pixels, square).
pub const LANDMARK_INPUT: i32 = 224;
/// Landmarks per hand.
pub const NUM_LANDMARKS: usize = 21;
/// `TensorsToLandmarksCalculator`'s `normalize_z` for the hand model.
const NORMALIZE_Z: f32 = 0.4;

/// Handedness as MediaPipe reports it (it assumes a mirrored, selfie-view image).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handedness {
    /// MediaPipe's "Left".
    Left,
    /// MediaPipe's "Right".
    Right,
}

/// The landmark model's result on one ROI.
#[derive(Debug, Clone, PartialEq)]
pub struct HandLandmarks {
    /// x, y normalised to the image; z relative depth in image-width units (wrist near 0,
    /// smaller is closer), as MediaPipe's `NormalizedLandmark`.
    pub points: [[f32; 3]; NUM_LANDMARKS],
    /// Hand presence probability in [0, 1].
    pub presence: f32,
    /// The more likely handedness and its probability.
    pub handedness: (Handedness, f32),
}

/// The landmark model session.
pub struct LandmarkModel {
    session: Session,
    input: String,
    path: PathBuf,
}

impl LandmarkModel {
    /// Opens `hand_landmark_{lite,full}.onnx` and checks its interface.
    pub fn open(path: &Path, threads: usize) -> Result<Self> {
        let session = crate::models::open_session(path, threads)?;
        let n = LANDMARK_INPUT as i64;
        check_interface(
            &session,
            path,
            "hand landmark model",
            [1, n, n, 3],
            &[&[1, 63], &[1, 1], &[1, 1], &[1, 63]],
        )?;
        Ok(Self {
            input: session.inputs()[0].name().to_string(),
            session,
            path: path.to_path_buf(),
        })
    }

    /// Runs the model on the ROI `rect` of an 8-bit BGR image.
    pub fn run(&mut self, bgr: &Mat, rect: &NormRect) -> Result<HandLandmarks> {
        let (tensor, pad) = image_to_tensor(
            bgr,
            Some(rect),
            LANDMARK_INPUT,
            LANDMARK_INPUT,
            Border::Replicate,
        )?;
        let side = LANDMARK_INPUT as usize;
        let (points, presence, handedness) = crate::palm::run_square(
            &mut self.session,
            &self.input,
            &self.path,
            side,
            &tensor,
            3,
            |o| {
                let (raw, presence, hand) = (o[0], o[1], o[2]);
                let s = LANDMARK_INPUT as f32;
                let mut points = [[0.0f32; 3]; NUM_LANDMARKS];
                for (i, p) in points.iter_mut().enumerate() {
                    let (x, y) = unpad(raw[3 * i] / s, raw[3 * i + 1] / s, &pad);
                    let z = raw[3 * i + 2] / s / NORMALIZE_Z / (1.0 - pad[0] - pad[2]);
                    let (u, v) = rect.project(x, y);
                    *p = [u, v, z * rect.width];
                }
                // binary classification: the output is the probability of MediaPipe's label 0
                // ("Left")
                let left = hand[0];
                let handedness = if left >= 0.5 {
                    (Handedness::Left, left)
                } else {
                    (Handedness::Right, 1.0 - left)
                };
                (points, presence[0], handedness)
            },
        )?;
        Ok(HandLandmarks {
            points,
            presence,
            handedness,
        })
    }
}
