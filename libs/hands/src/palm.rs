//! Palm detection: MediaPipe's SSD palm detector (`palm_detection_{lite,full}`), its anchors,
//! box and keypoint decoding, weighted non-max suppression and letterbox removal, with the
//! options of MediaPipe 0.10.21's `PalmDetectionCpu` graph.

use std::path::{Path, PathBuf};

use feelforce_ort::ort::session::Session;
use feelforce_ort::ort::value::TensorRef;
use opencv::core::Mat;

use crate::rect::{Border, Padding, image_to_tensor, unpad};
use crate::{HandsError, Result};

/// Input side of the palm model (pixels, square).
pub const PALM_INPUT: i32 = 192;
/// Anchors of the palm model.
pub const NUM_ANCHORS: usize = 2016;
const NUM_COORDS: usize = 18;
/// Keypoints of a palm detection (0 wrist centre, 2 middle finger MCP, ...).
pub const PALM_KEYPOINTS: usize = 7;
const SCORE_CLIP: f32 = 100.0;
const NMS_IOU: f32 = 0.3;

/// One palm, in normalised image coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct PalmDetection {
    /// Sigmoid score in [0, 1].
    pub score: f32,
    /// xmin, ymin, width, height.
    pub bbox: [f32; 4],
    /// The 7 palm keypoints.
    pub keypoints: [[f32; 2]; PALM_KEYPOINTS],
}

/// An SSD anchor centre (the palm model uses fixed anchor sizes of 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Anchor {
    /// Centre x in [0, 1].
    pub x: f32,
    /// Centre y in [0, 1].
    pub y: f32,
}

/// MediaPipe's `SsdAnchorsCalculator` with the palm options: 4 layers, scales 0.1484375..0.75,
/// strides 8, 16, 16, 16, aspect ratio 1 plus one interpolated anchor per scale, fixed size.
/// Only the centres matter with fixed sizes: 2 anchors per cell at stride 8 (24x24) and 6 per
/// cell at stride 16 (3 layers sharing the 12x12 grid), 2016 in all.
pub fn palm_anchors() -> Vec<Anchor> {
    let strides = [8usize, 16, 16, 16];
    let mut anchors = Vec::with_capacity(NUM_ANCHORS);
    let mut layer = 0;
    while layer < strides.len() {
        let mut per_cell = 0;
        let mut last = layer;
        while last < strides.len() && strides[last] == strides[layer] {
            // one anchor for aspect ratio 1, one interpolated
            per_cell += 2;
            last += 1;
        }
        let fm = (PALM_INPUT as usize).div_ceil(strides[layer]);
        for y in 0..fm {
            for x in 0..fm {
                for _ in 0..per_cell {
                    anchors.push(Anchor {
                        x: (x as f32 + 0.5) / fm as f32,
                        y: (y as f32 + 0.5) / fm as f32,
                    });
                }
            }
        }
        layer = last;
    }
    anchors
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// `TensorsToDetectionsCalculator`: raw boxes [2016 x 18] (x, y, w, h, 7 keypoints, in input
/// pixels relative to the anchor) and raw scores [2016] -> detections above `min_score`, in the
/// letterboxed tensor's normalised coordinates.
pub fn decode(
    boxes: &[f32],
    scores: &[f32],
    anchors: &[Anchor],
    min_score: f32,
) -> Vec<PalmDetection> {
    let scale = PALM_INPUT as f32;
    let mut out = Vec::new();
    for (i, a) in anchors.iter().enumerate() {
        let Some(&raw) = scores.get(i) else { break };
        let score = sigmoid(raw.clamp(-SCORE_CLIP, SCORE_CLIP));
        // NaN scores fail too
        if score.is_nan() || score < min_score {
            continue;
        }
        let b = &boxes[i * NUM_COORDS..(i + 1) * NUM_COORDS];
        let xc = b[0] / scale + a.x;
        let yc = b[1] / scale + a.y;
        let w = b[2] / scale;
        let h = b[3] / scale;
        if !(w >= 0.0 && h >= 0.0 && xc.is_finite() && yc.is_finite()) {
            continue;
        }
        let mut keypoints = [[0.0; 2]; PALM_KEYPOINTS];
        for (k, kp) in keypoints.iter_mut().enumerate() {
            *kp = [b[4 + 2 * k] / scale + a.x, b[5 + 2 * k] / scale + a.y];
        }
        out.push(PalmDetection {
            score,
            bbox: [xc - w / 2.0, yc - h / 2.0, w, h],
            keypoints,
        });
    }
    out
}

fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let (ax1, ay1) = (a[0] + a[2], a[1] + a[3]);
    let (bx1, by1) = (b[0] + b[2], b[1] + b[3]);
    let iw = ax1.min(bx1) - a[0].max(b[0]);
    let ih = ay1.min(by1) - a[1].max(b[1]);
    if iw < 0.0 || ih < 0.0 {
        return 0.0;
    }
    let inter = iw * ih;
    let union = a[2] * a[3] + b[2] * b[3] - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// MediaPipe's weighted non-max suppression (IoU 0.3): detections in falling score order; each
/// unclaimed one takes every remaining detection overlapping it by more than the threshold
/// (itself included) and becomes their score-weighted mean box and keypoints, keeping its own
/// score.
pub fn weighted_nms(mut dets: Vec<PalmDetection>) -> Vec<PalmDetection> {
    // stable sort: equal scores keep anchor order
    dets.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut remaining: Vec<usize> = (0..dets.len()).collect();
    let mut out = Vec::new();
    while let Some(&top) = remaining.first() {
        let before = remaining.len();
        let (cands, rest): (Vec<usize>, Vec<usize>) = remaining
            .iter()
            .partition(|&&i| iou(&dets[i].bbox, &dets[top].bbox) > NMS_IOU);
        let mut merged = dets[top].clone();
        if !cands.is_empty() {
            let (mut x0, mut y0, mut x1, mut y1, mut total) = (0.0, 0.0, 0.0, 0.0, 0.0);
            let mut kps = [[0.0f32; 2]; PALM_KEYPOINTS];
            for &c in &cands {
                let d = &dets[c];
                let s = d.score;
                total += s;
                x0 += d.bbox[0] * s;
                y0 += d.bbox[1] * s;
                x1 += (d.bbox[0] + d.bbox[2]) * s;
                y1 += (d.bbox[1] + d.bbox[3]) * s;
                for (k, kp) in kps.iter_mut().enumerate() {
                    kp[0] += d.keypoints[k][0] * s;
                    kp[1] += d.keypoints[k][1] * s;
                }
            }
            let (xmin, ymin) = (x0 / total, y0 / total);
            merged.bbox = [xmin, ymin, x1 / total - xmin, y1 / total - ymin];
            for (k, kp) in kps.iter().enumerate() {
                merged.keypoints[k] = [kp[0] / total, kp[1] / total];
            }
        }
        out.push(merged);
        if rest.len() == before {
            break;
        }
        remaining = rest;
    }
    out
}

/// Moves a detection from the letterboxed tensor to the image (`DetectionLetterboxRemoval`).
fn remove_letterbox(d: &mut PalmDetection, p: &Padding) {
    let sx = 1.0 - p[0] - p[2];
    let sy = 1.0 - p[1] - p[3];
    let (x, y) = unpad(d.bbox[0], d.bbox[1], p);
    d.bbox = [x, y, d.bbox[2] / sx, d.bbox[3] / sy];
    for kp in &mut d.keypoints {
        let (x, y) = unpad(kp[0], kp[1], p);
        *kp = [x, y];
    }
}

/// Runs a model whose one input is a `[1, side, side, 3]` tensor and hands its first `n`
/// outputs (as f32 slices, no copy) to `f`; any ONNX Runtime failure names the model file.
pub(crate) fn run_square<T>(
    session: &mut Session,
    input: &str,
    path: &Path,
    side: usize,
    tensor: &[f32],
    n: usize,
    f: impl FnOnce(&[&[f32]]) -> T,
) -> Result<T> {
    let rt = |e: feelforce_ort::ort::Error| HandsError::Model {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let t = TensorRef::from_array_view(([1usize, side, side, 3], tensor)).map_err(rt)?;
    let outputs = session
        .run(feelforce_ort::ort::inputs![input => t])
        .map_err(rt)?;
    let mut views = Vec::with_capacity(n);
    for i in 0..n {
        views.push(outputs[i].try_extract_tensor::<f32>().map_err(rt)?.1);
    }
    Ok(f(&views))
}

/// Checks a model's single NHWC input and its outputs' shapes against the MediaPipe model's.
pub(crate) fn check_interface(
    session: &Session,
    path: &Path,
    what: &str,
    input: [i64; 4],
    outputs: &[&[i64]],
) -> Result<()> {
    let bad = |reason: String| HandsError::Model {
        path: path.to_path_buf(),
        reason: format!(
            "{reason}; this is not MediaPipe's {what} (re-run `bash scripts/setup.sh` to convert it again)"
        ),
    };
    if session.inputs().len() != 1 {
        return Err(bad(format!(
            "{} inputs, expected 1",
            session.inputs().len()
        )));
    }
    let got = feelforce_ort::tensor_dims(session, true, 0).unwrap_or_default();
    if got != input {
        return Err(bad(format!("input of shape {got:?}, expected {input:?}")));
    }
    if session.outputs().len() != outputs.len() {
        return Err(bad(format!(
            "{} outputs, expected {}",
            session.outputs().len(),
            outputs.len()
        )));
    }
    for (i, want) in outputs.iter().enumerate() {
        let got = feelforce_ort::tensor_dims(session, false, i).unwrap_or_default();
        if got != *want {
            return Err(bad(format!(
                "output {i} of shape {got:?}, expected {want:?}"
            )));
        }
    }
    Ok(())
}

/// The palm detector: model session + anchors.
pub struct PalmDetector {
    session: Session,
    input: String,
    path: PathBuf,
    anchors: Vec<Anchor>,
    /// Minimum detection score (MediaPipe's `min_detection_confidence`, 0.5).
    pub min_score: f32,
}

impl PalmDetector {
    /// Opens `palm_detection_{lite,full}.onnx` and checks its interface.
    pub fn open(path: &Path, threads: usize) -> Result<Self> {
        let session = crate::models::open_session(path, threads)?;
        let n = NUM_ANCHORS as i64;
        check_interface(
            &session,
            path,
            "palm detection model",
            [1, PALM_INPUT as i64, PALM_INPUT as i64, 3],
            &[&[1, n, NUM_COORDS as i64], &[1, n, 1]],
        )?;
        Ok(Self {
            input: session.inputs()[0].name().to_string(),
            session,
            path: path.to_path_buf(),
            anchors: palm_anchors(),
            min_score: 0.5,
        })
    }

    /// Palms in an 8-bit BGR image, best first, in normalised image coordinates.
    pub fn detect(&mut self, bgr: &Mat) -> Result<Vec<PalmDetection>> {
        let (tensor, pad) = image_to_tensor(bgr, None, PALM_INPUT, PALM_INPUT, Border::Zero)?;
        let side = PALM_INPUT as usize;
        let (anchors, min_score) = (&self.anchors, self.min_score);
        let mut dets = run_square(
            &mut self.session,
            &self.input,
            &self.path,
            side,
            &tensor,
            2,
            |o| weighted_nms(decode(o[0], o[1], anchors, min_score)),
        )?;
        for d in &mut dets {
            remove_letterbox(d, &pad);
        }
        Ok(dets)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anchors_match_mediapipe_layout() {
        let a = palm_anchors();
        assert_eq!(a.len(), NUM_ANCHORS);
        // first cell of the stride-8 grid, twice
        assert_eq!(
            a[0],
            Anchor {
                x: 0.5 / 24.0,
                y: 0.5 / 24.0
            }
        );
        assert_eq!(a[1], a[0]);
        assert_eq!(a[2].x, 1.5 / 24.0);
        // the stride-16 grid starts after 24*24*2 anchors, 6 per cell
        assert_eq!(
            a[1152],
            Anchor {
                x: 0.5 / 12.0,
                y: 0.5 / 12.0
            }
        );
        assert_eq!(a[1157], a[1152]);
        assert_eq!(a[1158].x, 1.5 / 12.0);
        assert_eq!(
            a[2015],
            Anchor {
                x: 11.5 / 12.0,
                y: 11.5 / 12.0
            }
        );
    }

    fn det(score: f32, x: f32) -> PalmDetection {
        PalmDetection {
            score,
            bbox: [x, 0.1, 0.2, 0.2],
            keypoints: [[x + 0.1, 0.2]; PALM_KEYPOINTS],
        }
    }

    #[test]
    fn weighted_nms_merges_overlaps_by_score() {
        let out = weighted_nms(vec![det(0.6, 0.12), det(0.9, 0.1), det(0.8, 0.6)]);
        assert_eq!(out.len(), 2);
        // the first cluster is the 0.9 box merged with the 0.6 box, weights 0.9 and 0.6
        let want = (0.1 * 0.9 + 0.12 * 0.6) / 1.5;
        assert!((out[0].bbox[0] - want).abs() < 1e-6, "{:?}", out[0].bbox);
        assert!((out[0].bbox[2] - 0.2).abs() < 1e-6);
        assert!((out[0].keypoints[3][0] - (want + 0.1)).abs() < 1e-6);
        assert_eq!(out[0].score, 0.9);
        assert_eq!(out[1].bbox[0], 0.6);
    }

    #[test]
    fn decode_applies_anchor_scale_and_threshold() {
        let anchors = palm_anchors();
        let mut boxes = vec![0.0f32; NUM_ANCHORS * NUM_COORDS];
        let mut scores = vec![-10.0f32; NUM_ANCHORS];
        scores[5] = 2.0;
        scores[7] = f32::NAN;
        boxes[5 * NUM_COORDS..5 * NUM_COORDS + 6]
            .copy_from_slice(&[19.2, -9.6, 38.4, 19.2, 1.92, 0.0]);
        let d = decode(&boxes, &scores, &anchors, 0.5);
        assert_eq!(d.len(), 1);
        let a = anchors[5];
        let d = &d[0];
        assert!((d.score - sigmoid(2.0)).abs() < 1e-6);
        assert!((d.bbox[2] - 0.2).abs() < 1e-6 && (d.bbox[3] - 0.1).abs() < 1e-6);
        assert!((d.bbox[0] - (a.x + 0.1 - 0.1)).abs() < 1e-6);
        assert!((d.bbox[1] - (a.y - 0.05 - 0.05)).abs() < 1e-6);
        assert!((d.keypoints[0][0] - (a.x + 0.01)).abs() < 1e-6);
    }
}
