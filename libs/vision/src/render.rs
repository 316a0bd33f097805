//! Synthetic views of planar targets through a known camera, for calibration tests and
//! examples: a checkerboard, a ChArUco board or an ArUco marker at a known pose, rendered with
//! the camera's intrinsics *and* distortion (OpenCV's model, the same as feelforce-geometry's).
//!
//! The plane is rendered pinhole at 2x (homography `K [r1 r2 t] A` from texture pixels, `A`
//! placing texture pixel centres on the plane), softened, then resampled through the distortion
//! model: each output pixel is undistorted to a normalised ray and looked up in the pinhole
//! image. Plane frame: origin at the texture's top-left corner, x to the right along its top
//! edge, y down along its left edge, z into the target (right-handed), metres.

use feelforce_geometry::PinholeCamera;
use nalgebra::{Isometry3, Matrix3, Point2, Vector2};
use opencv::core::{CV_8UC1, CV_8UC3, CV_32FC1, Mat, Scalar, Size};
use opencv::prelude::*;

use crate::{Result, VisionError};

/// A planar target: an 8-bit image and its physical size.
pub struct PlaneTexture {
    /// Grey or BGR texture.
    pub image: Mat,
    /// Texture pixels per metre.
    pub px_per_m: f64,
}

impl PlaneTexture {
    /// Width of the target, metres.
    pub fn width_m(&self) -> f64 {
        f64::from(self.image.cols()) / self.px_per_m
    }

    /// Height of the target, metres.
    pub fn height_m(&self) -> f64 {
        f64::from(self.image.rows()) / self.px_per_m
    }
}

/// A checkerboard of `squares_x` x `squares_y` squares of `square_m`, with a white margin of
/// one square; the top-left square is black. Its inner corners, in the plane frame, are at
/// `((1 + i) * square_m, (1 + j) * square_m)` for `i < squares_x - 1`, `j < squares_y - 1`.
pub fn checkerboard(
    squares_x: u32,
    squares_y: u32,
    square_m: f64,
    px_per_square: u32,
) -> Result<PlaneTexture> {
    let s = px_per_square as i32;
    let (w, h) = ((squares_x as i32 + 2) * s, (squares_y as i32 + 2) * s);
    let mut img = Mat::new_rows_cols_with_default(h, w, CV_8UC1, Scalar::all(255.0))?;
    for j in 0..squares_y as i32 {
        for i in 0..squares_x as i32 {
            if (i + j) % 2 == 0 {
                let roi = opencv::core::Rect::new((i + 1) * s, (j + 1) * s, s, s);
                opencv::imgproc::rectangle(
                    &mut img,
                    roi,
                    Scalar::all(0.0),
                    -1,
                    opencv::imgproc::LINE_8,
                    0,
                )?;
            }
        }
    }
    Ok(PlaneTexture {
        image: img,
        px_per_m: f64::from(px_per_square) / square_m,
    })
}

/// Render a ChArUco board image (for printing or tests), `px_per_square` pixels per square,
/// plus a margin of one square.
pub fn charuco_texture(
    squares_x: u32,
    squares_y: u32,
    square_m: f64,
    marker_m: f64,
    px_per_square: u32,
) -> Result<PlaneTexture> {
    let mut board = crate::calibrate::charuco_board(squares_x, squares_y, square_m, marker_m)?;
    let s = px_per_square as i32;
    let inner = Size::new(squares_x as i32 * s, squares_y as i32 * s);
    let mut img = Mat::default();
    board.draw(inner, &mut img, 0, 1)?;
    let mut padded = Mat::default();
    opencv::core::copy_make_border(
        &img,
        &mut padded,
        s,
        s,
        s,
        s,
        opencv::core::BORDER_CONSTANT,
        opencv::core::Scalar::all(255.0),
    )?;
    Ok(PlaneTexture {
        image: padded,
        px_per_m: f64::from(px_per_square) / square_m,
    })
}

/// An ArUco marker (dictionary 4x4_50) of side `side_m` with a white quiet zone of `margin_m`
/// around it. Its corners in the plane frame: top-left `(margin, margin)`, then clockwise.
pub fn aruco_marker(id: i32, side_m: f64, margin_m: f64, px_per_m: f64) -> Result<PlaneTexture> {
    let dict = crate::calibrate::dictionary()?;
    let side_px = (side_m * px_per_m).round() as i32;
    let margin_px = (margin_m * px_per_m).round() as i32;
    let mut marker = Mat::default();
    opencv::aruco::draw_marker(&dict, id, side_px, &mut marker, 1)?;
    let total = side_px + 2 * margin_px;
    let mut img = Mat::new_rows_cols_with_default(total, total, CV_8UC1, Scalar::all(255.0))?;
    let mut roi = Mat::roi_mut(
        &mut img,
        opencv::core::Rect::new(margin_px, margin_px, side_px, side_px),
    )?;
    marker.copy_to(&mut roi)?;
    Ok(PlaneTexture {
        image: img,
        px_per_m: f64::from(side_px) / side_m,
    })
}

/// The homography from texture pixels to the pixels of a 2x pinhole rendering through `k`
/// (2x pixel centres at `2u + 0.5`; texture pixel centres on the plane at `(i + 0.5) / px_per_m`).
pub fn plane_homography_2x(
    k: &Matrix3<f64>,
    px_per_m: f64,
    camera_from_plane: &Isometry3<f64>,
) -> Matrix3<f64> {
    let s2 = Matrix3::new(2.0, 0.0, 0.5, 0.0, 2.0, 0.5, 0.0, 0.0, 1.0);
    let r = camera_from_plane.rotation.to_rotation_matrix();
    let t = camera_from_plane.translation.vector;
    let rt = Matrix3::from_columns(&[r.matrix().column(0).into(), r.matrix().column(1).into(), t]);
    let inv = 1.0 / px_per_m;
    let a = Matrix3::new(inv, 0.0, 0.5 * inv, 0.0, inv, 0.5 * inv, 0.0, 0.0, 1.0);
    s2 * k * rt * a
}

/// Render `texture` at `camera_from_plane` through `camera` onto a grey background (value
/// `background`, 0-255). Returns a BGR image of the camera's size.
pub fn render_plane(
    camera: &PinholeCamera,
    texture: &PlaneTexture,
    camera_from_plane: &Isometry3<f64>,
    background: f64,
) -> Result<Mat> {
    let (w, h) = (camera.width as i32, camera.height as i32);
    if w <= 0 || h <= 0 {
        return Err(VisionError::Image("camera with an empty image size".into()));
    }
    let hmat = plane_homography_2x(&camera.k, texture.px_per_m, camera_from_plane);
    let hcv = Mat::from_slice_2d(&[
        [hmat[(0, 0)], hmat[(0, 1)], hmat[(0, 2)]],
        [hmat[(1, 0)], hmat[(1, 1)], hmat[(1, 2)]],
        [hmat[(2, 0)], hmat[(2, 1)], hmat[(2, 2)]],
    ])?;
    let mut ideal = Mat::new_rows_cols_with_default(
        2 * h,
        2 * w,
        texture.image.typ(),
        Scalar::all(background),
    )?;
    opencv::imgproc::warp_perspective(
        &texture.image,
        &mut ideal,
        &hcv,
        Size::new(2 * w, 2 * h),
        opencv::imgproc::INTER_AREA,
        opencv::core::BORDER_TRANSPARENT,
        Scalar::all(0.0),
    )?;
    let mut soft = Mat::default();
    opencv::imgproc::gaussian_blur_def(&ideal, &mut soft, Size::new(5, 5), 0.8)?;
    // Distortion: output pixel -> undistorted ray -> pinhole 2x pixel.
    let mut mx = Mat::new_rows_cols_with_default(h, w, CV_32FC1, Scalar::all(0.0))?;
    let mut my = Mat::new_rows_cols_with_default(h, w, CV_32FC1, Scalar::all(0.0))?;
    let pinhole = PinholeCamera::new(
        camera.id.clone(),
        camera.width,
        camera.height,
        camera.k,
        &[],
        camera.base_from_camera,
    )?;
    for v in 0..h {
        for u in 0..w {
            let xn = camera
                .undistort_to_normalized(Point2::new(f64::from(u), f64::from(v)))
                .unwrap_or(Vector2::new(f64::NAN, f64::NAN));
            let p = pinhole.normalized_to_pixel(xn);
            let (x2, y2) = if p.x.is_finite() && p.y.is_finite() {
                (2.0 * p.x + 0.5, 2.0 * p.y + 0.5)
            } else {
                (-1e6, -1e6)
            };
            *mx.at_2d_mut::<f32>(v, u)? = x2 as f32;
            *my.at_2d_mut::<f32>(v, u)? = y2 as f32;
        }
    }
    let mut out = Mat::default();
    opencv::imgproc::remap(
        &soft,
        &mut out,
        &mx,
        &my,
        opencv::imgproc::INTER_LINEAR,
        opencv::core::BORDER_CONSTANT,
        Scalar::all(background),
    )?;
    if out.typ() == CV_8UC3 {
        return Ok(out);
    }
    let mut bgr = Mat::default();
    opencv::imgproc::cvt_color_def(&out, &mut bgr, opencv::imgproc::COLOR_GRAY2BGR)?;
    Ok(bgr)
}
