//! Regions of interest as MediaPipe computes them: normalised rotated rectangles, the
//! detection -> ROI and landmarks -> ROI rules, the rectangle transformation (shift, square,
//! scale), and the image -> tensor warp with letterboxing.
//!
//! Coordinates are MediaPipe's normalised image coordinates (x = u / width, y = v / height; the
//! image's left/top edge is 0). Rotations are radians, clockwise in the image (y down), the
//! convention of MediaPipe's `NormalizedRect.rotation`.

use std::f32::consts::PI;

use opencv::core::{
    BORDER_CONSTANT, BORDER_REPLICATE, Mat, Point2f, RotatedRect, Scalar, Size, Size2f,
};
use opencv::prelude::*;

use crate::{HandsError, Result};

/// A rotated rectangle in normalised image coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormRect {
    /// Centre, fraction of the image width.
    pub x_center: f32,
    /// Centre, fraction of the image height.
    pub y_center: f32,
    /// Width, fraction of the image width.
    pub width: f32,
    /// Height, fraction of the image height.
    pub height: f32,
    /// Rotation in radians (clockwise in the image).
    pub rotation: f32,
}

/// `RectTransformationCalculator`'s options.
#[derive(Debug, Clone, Copy)]
pub struct RectTransform {
    /// Scale of the width.
    pub scale_x: f32,
    /// Scale of the height.
    pub scale_y: f32,
    /// Shift along the rectangle's own x axis, in widths.
    pub shift_x: f32,
    /// Shift along the rectangle's own y axis, in heights.
    pub shift_y: f32,
    /// Make the rectangle square (in pixels) on its long side.
    pub square_long: bool,
}

/// Palm detection -> hand ROI (MediaPipe `PalmDetectionDetectionToRoi`).
pub const PALM_TO_ROI: RectTransform = RectTransform {
    scale_x: 2.6,
    scale_y: 2.6,
    shift_x: 0.0,
    shift_y: -0.5,
    square_long: true,
};

/// Hand landmarks -> the next frame's ROI (MediaPipe `HandLandmarkLandmarksToRoi`).
pub const LANDMARKS_TO_ROI: RectTransform = RectTransform {
    scale_x: 2.0,
    scale_y: 2.0,
    shift_x: 0.0,
    shift_y: -0.1,
    square_long: true,
};

/// Landmarks that bound the next frame's ROI: wrist, thumb CMC, MCP, IP, and the MCP and PIP
/// joints of index, middle, ring and little finger (no fingertips, which move the most).
pub const ROI_LANDMARKS: [usize; 12] = [0, 1, 2, 3, 5, 6, 9, 10, 13, 14, 17, 18];

/// MediaPipe's `NormalizeRadians`: the angle in [-pi, pi).
pub fn normalize_radians(angle: f32) -> f32 {
    angle - 2.0 * PI * ((angle + PI) / (2.0 * PI)).floor()
}

/// Rotation that turns the vector (x0, y0) -> (x1, y1) (pixels) to point up, as
/// `DetectionsToRectsCalculator` and `HandLandmarksToRectCalculator` compute it (target 90 deg).
fn rotation_up(x0: f32, y0: f32, x1: f32, y1: f32) -> f32 {
    normalize_radians(0.5 * PI - (-(y1 - y0)).atan2(x1 - x0))
}

impl NormRect {
    /// The ROI of a palm detection before transformation: the detection box, rotated so the
    /// wrist (keypoint 0) -> middle finger MCP (keypoint 2) vector points up.
    pub fn from_palm(bbox: [f32; 4], keypoints: &[[f32; 2]], image_w: u32, image_h: u32) -> Self {
        let (w, h) = (image_w as f32, image_h as f32);
        let [xmin, ymin, bw, bh] = bbox;
        let rotation = rotation_up(
            keypoints[0][0] * w,
            keypoints[0][1] * h,
            keypoints[2][0] * w,
            keypoints[2][1] * h,
        );
        Self {
            x_center: xmin + bw / 2.0,
            y_center: ymin + bh / 2.0,
            width: bw,
            height: bh,
            rotation,
        }
    }

    /// The rectangle around 21 hand landmarks (normalised x, y), before transformation, as
    /// MediaPipe 0.10.21 computes it: only the wrist, the thumb's CMC..IP and the MCP and PIP
    /// joints of the four fingers ([`ROI_LANDMARKS`]) count, and the rotation points the wrist
    /// -> (mean of index and ring MCP, averaged with the middle MCP) vector up. (Checked against
    /// the rectangles MediaPipe's graph reports.)
    pub fn from_landmarks(all: &[[f32; 2]], image_w: u32, image_h: u32) -> Self {
        let (w, h) = (image_w as f32, image_h as f32);
        let landmarks: Vec<[f32; 2]> = ROI_LANDMARKS.iter().map(|&i| all[i]).collect();
        let (x0, y0) = (all[0][0] * w, all[0][1] * h);
        let x1 = ((all[5][0] + all[13][0]) / 2.0 + all[9][0]) / 2.0 * w;
        let y1 = ((all[5][1] + all[13][1]) / 2.0 + all[9][1]) / 2.0 * h;
        let rotation = rotation_up(x0, y0, x1, y1);
        let reverse = normalize_radians(-rotation);
        let (mut min_x, mut min_y, mut max_x, mut max_y) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
        for p in &landmarks {
            min_x = min_x.min(p[0]);
            min_y = min_y.min(p[1]);
            max_x = max_x.max(p[0]);
            max_y = max_y.max(p[1]);
        }
        let (cx, cy) = ((max_x + min_x) / 2.0, (max_y + min_y) / 2.0);
        let (mut min_x, mut min_y, mut max_x, mut max_y) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
        let (sr, cr) = reverse.sin_cos();
        for p in &landmarks {
            let ox = (p[0] - cx) * w;
            let oy = (p[1] - cy) * h;
            let px = ox * cr - oy * sr;
            let py = ox * sr + oy * cr;
            min_x = min_x.min(px);
            min_y = min_y.min(py);
            max_x = max_x.max(px);
            max_y = max_y.max(py);
        }
        let (pcx, pcy) = ((max_x + min_x) / 2.0, (max_y + min_y) / 2.0);
        let (s, c) = rotation.sin_cos();
        Self {
            x_center: (pcx * c - pcy * s + w * cx) / w,
            y_center: (pcx * s + pcy * c + h * cy) / h,
            width: (max_x - min_x) / w,
            height: (max_y - min_y) / h,
            rotation,
        }
    }

    /// `RectTransformationCalculator` on a normalised rectangle.
    pub fn transformed(self, t: &RectTransform, image_w: u32, image_h: u32) -> Self {
        let (iw, ih) = (image_w as f32, image_h as f32);
        let mut r = self;
        if r.rotation == 0.0 {
            r.x_center += r.width * t.shift_x;
            r.y_center += r.height * t.shift_y;
        } else {
            let (s, c) = r.rotation.sin_cos();
            let x_shift = (iw * r.width * t.shift_x * c - ih * r.height * t.shift_y * s) / iw;
            let y_shift = (iw * r.width * t.shift_x * s + ih * r.height * t.shift_y * c) / ih;
            r.x_center += x_shift;
            r.y_center += y_shift;
        }
        if t.square_long {
            let long = (r.width * iw).max(r.height * ih);
            r.width = long / iw;
            r.height = long / ih;
        }
        r.width *= t.scale_x;
        r.height *= t.scale_y;
        r
    }

    /// Maps a point of the ROI's unit square (0..1 across, 0..1 down, in the rectangle's own
    /// frame) to normalised image coordinates (`LandmarkProjectionCalculator`).
    pub fn project(&self, x: f32, y: f32) -> (f32, f32) {
        let (s, c) = self.rotation.sin_cos();
        let (dx, dy) = (x - 0.5, y - 0.5);
        (
            (c * dx - s * dy) * self.width + self.x_center,
            (s * dx + c * dy) * self.height + self.y_center,
        )
    }

    /// Whether every field is finite and the size positive.
    pub fn is_valid(&self) -> bool {
        [
            self.x_center,
            self.y_center,
            self.width,
            self.height,
            self.rotation,
        ]
        .iter()
        .all(|v| v.is_finite())
            && self.width > 0.0
            && self.height > 0.0
    }
}

/// Letterbox padding of a tensor, fractions of the tensor's width/height: left, top, right,
/// bottom.
pub type Padding = [f32; 4];

/// How the area outside the image is filled when a ROI reaches past it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Border {
    /// Zeros (palm detection).
    Zero,
    /// The nearest edge pixel (hand landmarks).
    Replicate,
}

/// A pixel-space ROI (centre, size, rotation) about to be warped into a tensor.
#[derive(Debug, Clone, Copy)]
struct PixelRoi {
    cx: f32,
    cy: f32,
    w: f32,
    h: f32,
    rotation: f32,
}

/// `ImageToTensorCalculator` with `keep_aspect_ratio`: grows the ROI to the tensor's aspect
/// ratio and returns the padding that adds.
fn pad_roi(tensor_w: i32, tensor_h: i32, roi: &mut PixelRoi) -> Padding {
    let tensor_aspect = tensor_h as f32 / tensor_w as f32;
    let roi_aspect = roi.h / roi.w;
    let (mut hp, mut vp) = (0.0, 0.0);
    if tensor_aspect > roi_aspect {
        roi.h = roi.w * tensor_aspect;
        vp = (1.0 - roi_aspect / tensor_aspect) / 2.0;
    } else {
        roi.w = roi.h / tensor_aspect;
        hp = (1.0 - tensor_aspect / roi_aspect) / 2.0;
    }
    [hp, vp, hp, vp]
}

/// Warps the ROI `rect` (None: the whole image) of an 8-bit BGR image into an NHWC RGB float
/// tensor of `tensor_w` x `tensor_h` with values in [0, 1], keeping the aspect ratio.
/// Returns the tensor data and the letterbox padding.
pub fn image_to_tensor(
    bgr: &Mat,
    rect: Option<&NormRect>,
    tensor_w: i32,
    tensor_h: i32,
    border: Border,
) -> Result<(Vec<f32>, Padding)> {
    let (iw, ih) = (bgr.cols() as f32, bgr.rows() as f32);
    let mut roi = match rect {
        None => PixelRoi {
            cx: 0.5 * iw,
            cy: 0.5 * ih,
            w: iw,
            h: ih,
            rotation: 0.0,
        },
        Some(r) => PixelRoi {
            cx: r.x_center * iw,
            cy: r.y_center * ih,
            w: r.width * iw,
            h: r.height * ih,
            rotation: r.rotation,
        },
    };
    if !(roi.w > 0.0 && roi.h > 0.0 && roi.cx.is_finite() && roi.cy.is_finite()) {
        return Err(HandsError::Input(format!(
            "region of interest {roi:?} is empty or not finite"
        )));
    }
    let padding = pad_roi(tensor_w, tensor_h, &mut roi);
    let rr = RotatedRect::new(
        Point2f::new(roi.cx, roi.cy),
        Size2f::new(roi.w, roi.h),
        roi.rotation.to_degrees(),
    )?;
    let mut corners = [Point2f::default(); 4];
    rr.points(&mut corners)?;
    let src = Mat::from_slice_2d(&corners.map(|p| [p.x, p.y]))?;
    let (tw, th) = (tensor_w as f32, tensor_h as f32);
    let dst = Mat::from_slice_2d(&[[0.0f32, th], [0.0, 0.0], [tw, 0.0], [tw, th]])?;
    let m = opencv::imgproc::get_perspective_transform(&src, &dst, opencv::core::DECOMP_LU)?;
    let mut warped = Mat::default();
    let border_mode = match border {
        Border::Zero => BORDER_CONSTANT,
        Border::Replicate => BORDER_REPLICATE,
    };
    opencv::imgproc::warp_perspective(
        bgr,
        &mut warped,
        &m,
        Size::new(tensor_w, tensor_h),
        opencv::imgproc::INTER_LINEAR,
        border_mode,
        Scalar::all(0.0),
    )?;
    // BGR -> RGB and u8 -> [0, 1] in OpenCV's vectorised kernels: a per-pixel Rust loop cost
    // more than both networks in the dev profile (docs/performance.md, "Profile and fix").
    let mut rgb = Mat::default();
    opencv::imgproc::cvt_color_def(&warped, &mut rgb, opencv::imgproc::COLOR_BGR2RGB)?;
    let mut unit = Mat::default();
    rgb.convert_to(&mut unit, opencv::core::CV_32FC3, 1.0 / 255.0, 0.0)?;
    let out = unit.reshape(1, 0)?.data_typed::<f32>()?.to_vec();
    Ok((out, padding))
}

/// Removes letterbox padding from a normalised tensor coordinate.
pub fn unpad(x: f32, y: f32, p: &Padding) -> (f32, f32) {
    (
        (x - p[0]) / (1.0 - p[0] - p[2]),
        (y - p[1]) / (1.0 - p[1] - p[3]),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalize_radians_range() {
        for a in [-7.0f32, -PI, -1.0, 0.0, 1.0, PI, 7.0] {
            let n = normalize_radians(a);
            assert!((-PI..PI + 1e-6).contains(&n), "{a} -> {n}");
            assert!(
                ((n - a) / (2.0 * PI)).fract().abs() < 1e-5
                    || ((n - a) / (2.0 * PI)).fract().abs() > 1.0 - 1e-5
            );
        }
    }

    #[test]
    fn upright_hand_has_no_rotation() {
        // wrist below the middle finger: already upright
        let r = NormRect::from_palm(
            [0.4, 0.4, 0.2, 0.2],
            &[[0.5, 0.6], [0.0, 0.0], [0.5, 0.4]],
            640,
            480,
        );
        assert!(r.rotation.abs() < 1e-6);
        // fingers pointing right: the ROI turns by +90 deg (clockwise in the image)
        let r = NormRect::from_palm(
            [0.4, 0.4, 0.2, 0.2],
            &[[0.4, 0.5], [0.0, 0.0], [0.6, 0.5]],
            640,
            480,
        );
        assert!((r.rotation - PI / 2.0).abs() < 1e-6, "{}", r.rotation);
    }

    #[test]
    fn transform_squares_in_pixels_and_shifts_along_the_rect() {
        let r = NormRect {
            x_center: 0.5,
            y_center: 0.5,
            width: 0.1,
            height: 0.2,
            rotation: PI / 2.0,
        };
        let t = r.transformed(&PALM_TO_ROI, 640, 480);
        // long side 0.2 * 480 = 96 px -> 96 px square, times 2.6
        assert!((t.width * 640.0 - 96.0 * 2.6).abs() < 1e-3);
        assert!((t.height * 480.0 - 96.0 * 2.6).abs() < 1e-3);
        // rotated by +90 deg, the rect's "up" (-y) points to +x in the image
        let shift_px = 0.5 * 0.2 * 480.0;
        assert!(((t.x_center - 0.5) * 640.0 - shift_px).abs() < 1e-3);
        assert!((t.y_center - 0.5).abs() < 1e-6);
    }

    #[test]
    fn projection_inverts_the_warp() {
        // a pixel-square ROI rotated by 30 deg; the tensor pixel that samples an image point maps
        // back to that point
        let rect = NormRect {
            x_center: 0.4,
            y_center: 0.55,
            width: 200.0 / 640.0,
            height: 200.0 / 480.0,
            rotation: 30f32.to_radians(),
        };
        let (u, v) = rect.project(0.5, 0.0); // top middle of the crop
        let (s, c) = rect.rotation.sin_cos();
        // in pixels: centre + R * (0, -100)
        let want = (0.4 * 640.0 + s * 100.0, 0.55 * 480.0 - c * 100.0);
        assert!((u * 640.0 - want.0).abs() < 1e-3 && (v * 480.0 - want.1).abs() < 1e-3);
    }

    #[test]
    fn whole_image_letterbox() {
        let img =
            Mat::new_rows_cols_with_default(480, 640, opencv::core::CV_8UC3, Scalar::all(255.0))
                .unwrap();
        let (t, pad) = image_to_tensor(&img, None, 192, 192, Border::Zero).unwrap();
        assert_eq!(t.len(), 192 * 192 * 3);
        assert!((pad[1] - 0.125).abs() < 1e-6 && pad[0] == 0.0);
        // top rows are padding (zero), the middle is the white image
        assert_eq!(t[0], 0.0);
        assert!((t[(96 * 192 + 96) * 3] - 1.0).abs() < 1e-6);
        assert_eq!(unpad(0.5, 0.125, &pad), (0.5, 0.0));
    }

    #[test]
    fn the_tensor_is_rgb_in_unit_range() {
        // BGR (10, 128, 250): the tensor holds R, G, B = 250, 128, 10 over 255
        let img = Mat::new_rows_cols_with_default(
            64,
            64,
            opencv::core::CV_8UC3,
            Scalar::new(10.0, 128.0, 250.0, 0.0),
        )
        .unwrap();
        let (t, _) = image_to_tensor(&img, None, 32, 32, Border::Replicate).unwrap();
        assert_eq!(t.len(), 32 * 32 * 3);
        for px in t.chunks_exact(3) {
            for (got, want) in px.iter().zip([250.0f32, 128.0, 10.0]) {
                assert!((got - want / 255.0).abs() < 1e-6, "{px:?}");
            }
        }
    }
}
