//! Camera calibration with OpenCV, as the authors do it.
//!
//! - [`calibrate_intrinsics`]: K and distortion from views of a checkerboard (inner corners
//!   found with `findChessboardCorners` + `cornerSubPix`) or a ChArUco board (markers, then
//!   interpolated chessboard corners), then `calibrateCamera`. Views where the board is not found
//!   are listed, not silently used.
//! - [`calibrate_extrinsics`]: `base_from_camera` from an ArUco marker fixed on the gripper,
//!   seen at known robot poses: every detected marker corner is a 3D point in the base frame
//!   (`base_from_ee * ee_from_marker * corner`), and one `solvePnP` (SQPnP, then
//!   Levenberg-Marquardt refinement) over all of them gives `camera_from_base`.
//!
//! Both report the RMS reprojection error in pixels and refuse (an error that says what to do)
//! a result above the caller's threshold.
//!
//! Marker frame (what `ee_from_marker` maps from): origin at the marker's top-left corner as
//! printed, x along its top edge, y down its left edge, z into the marker; metres. Corners in
//! this frame: (0,0,0), (s,0,0), (s,s,0), (0,s,0) for a marker of side s.

use feelforce_geometry::PinholeCamera;
use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use opencv::core::{Mat, Point2f, Point3f, Ptr, Size, TermCriteria, Vector};
use opencv::prelude::*;

use crate::{Result, VisionError};

/// The ArUco dictionary feelforce uses (4x4, 50 ids; what the authors' marker is printed from).
pub fn dictionary() -> Result<Ptr<opencv::aruco::Dictionary>> {
    Ok(opencv::aruco::get_predefined_dictionary(
        opencv::aruco::PREDEFINED_DICTIONARY_NAME::DICT_4X4_50,
    )?)
}

/// A calibration target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Board {
    /// A checkerboard of `squares_x` x `squares_y` squares (inner corners: one fewer each way).
    Checkerboard {
        /// Squares along the width.
        squares_x: u32,
        /// Squares along the height.
        squares_y: u32,
        /// Side of a square, metres.
        square_m: f64,
    },
    /// A ChArUco board (OpenCV's layout, dictionary 4x4_50).
    Charuco {
        /// Squares along the width.
        squares_x: u32,
        /// Squares along the height.
        squares_y: u32,
        /// Side of a square, metres.
        square_m: f64,
        /// Side of a marker, metres.
        marker_m: f64,
    },
}

/// Result of an intrinsic calibration.
#[derive(Debug, Clone)]
pub struct Intrinsics {
    /// Intrinsic matrix.
    pub k: Matrix3<f64>,
    /// Distortion `k1 k2 p1 p2 k3`.
    pub dist: [f64; 5],
    /// Image size.
    pub width: u32,
    /// Image size.
    pub height: u32,
    /// RMS reprojection error over all views, pixels.
    pub rms_px: f64,
    /// Per used view: its index in the input and its RMS error.
    pub per_view_px: Vec<(usize, f64)>,
    /// Views where the board was not found.
    pub skipped: Vec<usize>,
}

fn gray(image: &Mat) -> Result<Mat> {
    if image.channels() == 1 {
        return Ok(image.clone());
    }
    let mut g = Mat::default();
    opencv::imgproc::cvt_color_def(image, &mut g, opencv::imgproc::COLOR_BGR2GRAY)?;
    Ok(g)
}

fn criteria(iters: i32, eps: f64) -> Result<TermCriteria> {
    Ok(TermCriteria::new(
        opencv::core::TermCriteria_Type::COUNT as i32 + opencv::core::TermCriteria_Type::EPS as i32,
        iters,
        eps,
    )?)
}

/// Inner checkerboard corners of one view, sub-pixel refined.
pub fn find_checkerboard(
    image: &Mat,
    squares_x: u32,
    squares_y: u32,
) -> Result<Option<Vector<Point2f>>> {
    let g = gray(image)?;
    let pattern = Size::new(squares_x as i32 - 1, squares_y as i32 - 1);
    let mut corners = Vector::<Point2f>::new();
    let flags =
        opencv::calib3d::CALIB_CB_ADAPTIVE_THRESH + opencv::calib3d::CALIB_CB_NORMALIZE_IMAGE;
    if !opencv::calib3d::find_chessboard_corners(&g, pattern, &mut corners, flags)? {
        return Ok(None);
    }
    opencv::imgproc::corner_sub_pix(
        &g,
        &mut corners,
        Size::new(5, 5),
        Size::new(-1, -1),
        criteria(50, 1e-4)?,
    )?;
    Ok(Some(corners))
}

pub(crate) fn charuco_board(
    squares_x: u32,
    squares_y: u32,
    square_m: f64,
    marker_m: f64,
) -> Result<Ptr<opencv::aruco::CharucoBoard>> {
    Ok(opencv::aruco::CharucoBoard::create(
        squares_x as i32,
        squares_y as i32,
        square_m as f32,
        marker_m as f32,
        &dictionary()?,
    )?)
}

fn mat3(m: &Mat) -> Result<Matrix3<f64>> {
    let mut out = Matrix3::zeros();
    for r in 0..3 {
        for c in 0..3 {
            out[(r, c)] = *m.at_2d::<f64>(r as i32, c as i32)?;
        }
    }
    Ok(out)
}

fn dist5(m: &Mat) -> Result<[f64; 5]> {
    let v: Vec<f64> = (0..m.total() as i32)
        .map(|i| m.at::<f64>(i).copied())
        .collect::<opencv::Result<_>>()?;
    let mut d = [0.0; 5];
    for (o, x) in d.iter_mut().zip(v) {
        *o = x;
    }
    Ok(d)
}

/// Calibrate K and distortion from `images` of `board`. Needs the board in at least 3 views.
pub fn calibrate_intrinsics(images: &[Mat], board: Board) -> Result<Intrinsics> {
    let Some(first) = images.first() else {
        return Err(VisionError::Calibration(
            "no calibration images given".into(),
        ));
    };
    let size = first.size()?;
    let mut object_points = Vector::<Vector<Point3f>>::new();
    let mut image_points = Vector::<Vector<Point2f>>::new();
    let mut charuco_corners = Vector::<Mat>::new();
    let mut charuco_ids = Vector::<Mat>::new();
    let mut used = Vec::new();
    let mut skipped = Vec::new();
    // The ChArUco board (and its corner layout), built once for detection, calibration and errors.
    let charuco = match board {
        Board::Charuco {
            squares_x,
            squares_y,
            square_m,
            marker_m,
        } => Some(charuco_board(squares_x, squares_y, square_m, marker_m)?),
        Board::Checkerboard { .. } => None,
    };
    for (i, img) in images.iter().enumerate() {
        if img.size()? != size {
            return Err(VisionError::Calibration(format!(
                "image {i} is {}x{}, the first is {}x{}: all views must come from one camera mode",
                img.cols(),
                img.rows(),
                size.width,
                size.height
            )));
        }
        match board {
            Board::Checkerboard {
                squares_x,
                squares_y,
                square_m,
            } => {
                if squares_x < 3 || squares_y < 3 {
                    return Err(VisionError::Calibration(
                        "a checkerboard needs at least 3x3 squares".into(),
                    ));
                }
                match find_checkerboard(img, squares_x, squares_y)? {
                    Some(c) => {
                        let mut obj = Vector::<Point3f>::new();
                        for j in 0..squares_y - 1 {
                            for i in 0..squares_x - 1 {
                                obj.push(Point3f::new(
                                    (f64::from(i) * square_m) as f32,
                                    (f64::from(j) * square_m) as f32,
                                    0.0,
                                ));
                            }
                        }
                        object_points.push(obj);
                        image_points.push(c);
                        used.push(i);
                    }
                    None => skipped.push(i),
                }
            }
            Board::Charuco { .. } => {
                let b = charuco.as_ref().expect("built above for a ChArUco board");
                let g = gray(img)?;
                let mut corners = Vector::<Vector<Point2f>>::new();
                let mut ids = Vector::<i32>::new();
                opencv::aruco::detect_markers_def(&g, &dictionary()?, &mut corners, &mut ids)?;
                if ids.len() < 4 {
                    skipped.push(i);
                    continue;
                }
                let mut cc = Mat::default();
                let mut ci = Mat::default();
                let n = opencv::aruco::interpolate_corners_charuco_def(
                    &corners, &ids, &g, b, &mut cc, &mut ci,
                )?;
                if n < 6 {
                    skipped.push(i);
                    continue;
                }
                charuco_corners.push(cc);
                charuco_ids.push(ci);
                used.push(i);
            }
        }
    }
    if used.len() < 3 {
        return Err(VisionError::Calibration(format!(
            "the board was found in {} of {} images (need at least 3; 10-20 views at varied angles are better). \
             Check the board size options: they count squares, not inner corners.",
            used.len(),
            images.len()
        )));
    }
    let mut k = Mat::default();
    let mut d = Mat::default();
    let mut rvecs = Vector::<Mat>::new();
    let mut tvecs = Vector::<Mat>::new();
    let crit = criteria(100, 1e-10)?;
    let rms = match board {
        Board::Checkerboard { .. } => opencv::calib3d::calibrate_camera(
            &object_points,
            &image_points,
            size,
            &mut k,
            &mut d,
            &mut rvecs,
            &mut tvecs,
            0,
            crit,
        )?,
        Board::Charuco { .. } => {
            let b = charuco.as_ref().expect("built above for a ChArUco board");
            opencv::aruco::calibrate_camera_charuco(
                &charuco_corners,
                &charuco_ids,
                b,
                size,
                &mut k,
                &mut d,
                &mut rvecs,
                &mut tvecs,
                0,
                crit,
            )?
        }
    };
    let k = mat3(&k)?;
    let dist = dist5(&d)?;
    // Per-view errors by reprojection.
    let kcv = k_mat(&k)?;
    let dcv = Mat::from_slice(&dist)?.try_clone()?;
    let all_corners = charuco.as_ref().map(|b| b.chessboard_corners());
    let mut per_view_px = Vec::new();
    for (n, &view) in used.iter().enumerate() {
        let (obj, img): (Vector<Point3f>, Vector<Point2f>) = match &all_corners {
            None => (object_points.get(n)?, image_points.get(n)?),
            Some(all) => {
                let ids = charuco_ids.get(n)?;
                let corners = charuco_corners.get(n)?;
                let mut obj = Vector::new();
                let mut img = Vector::new();
                for r in 0..ids.rows() {
                    let id = *ids.at::<i32>(r)?;
                    obj.push(all.get(id as usize)?);
                    img.push(*corners.at::<Point2f>(r)?);
                }
                (obj, img)
            }
        };
        let rms = reprojection_rms_px(&obj, &img, &rvecs.get(n)?, &tvecs.get(n)?, &kcv, &dcv)?;
        per_view_px.push((view, rms));
    }
    Ok(Intrinsics {
        k,
        dist,
        width: size.width as u32,
        height: size.height as u32,
        rms_px: rms,
        per_view_px,
        skipped,
    })
}

/// One extrinsics view: an image and the robot's pose when it was taken.
pub struct MarkerView {
    /// The camera image.
    pub image: Mat,
    /// Gripper pose in the base frame.
    pub base_from_ee: Isometry3<f64>,
}

/// Result of an extrinsic calibration.
#[derive(Debug, Clone)]
pub struct Extrinsics {
    /// Optical frame -> base frame.
    pub base_from_camera: Isometry3<f64>,
    /// RMS reprojection error over all corners, pixels.
    pub rms_px: f64,
    /// Views where the marker was found.
    pub used: Vec<usize>,
    /// Views where it was not.
    pub skipped: Vec<usize>,
}

/// Corners of the marker `id` in an image, in the marker's corner order (top-left clockwise).
pub fn find_marker(image: &Mat, id: i32) -> Result<Option<[Point2f; 4]>> {
    let g = gray(image)?;
    let mut corners = Vector::<Vector<Point2f>>::new();
    let mut ids = Vector::<i32>::new();
    let mut params = opencv::aruco::DetectorParameters::create()?;
    params.set_corner_refinement_method(
        opencv::aruco::CornerRefineMethod::CORNER_REFINE_SUBPIX as i32,
    );
    let mut rejected = Vector::<Vector<Point2f>>::new();
    opencv::aruco::detect_markers(
        &g,
        &dictionary()?,
        &mut corners,
        &mut ids,
        &params,
        &mut rejected,
    )?;
    for (n, found) in ids.iter().enumerate() {
        if found == id {
            let c = corners.get(n)?;
            return Ok(Some([c.get(0)?, c.get(1)?, c.get(2)?, c.get(3)?]));
        }
    }
    Ok(None)
}

/// K as an OpenCV matrix (the last row forced to 0 0 1).
fn k_mat(k: &Matrix3<f64>) -> Result<Mat> {
    Ok(Mat::from_slice_2d(&[
        [k[(0, 0)], k[(0, 1)], k[(0, 2)]],
        [k[(1, 0)], k[(1, 1)], k[(1, 2)]],
        [0.0, 0.0, 1.0],
    ])?)
}

/// RMS distance, pixels, between `img` and `obj` projected with the pose and the camera.
fn reprojection_rms_px(
    obj: &Vector<Point3f>,
    img: &Vector<Point2f>,
    rvec: &Mat,
    tvec: &Mat,
    k: &Mat,
    dist: &Mat,
) -> Result<f64> {
    let mut proj = Vector::<Point2f>::new();
    opencv::calib3d::project_points_def(obj, rvec, tvec, k, dist, &mut proj)?;
    let se: f64 = proj
        .iter()
        .zip(img.iter())
        .map(|(a, b)| f64::from((a.x - b.x).powi(2) + (a.y - b.y).powi(2)))
        .sum();
    Ok((se / proj.len().max(1) as f64).sqrt())
}

fn iso_from(rvec: &Mat, tvec: &Mat) -> Result<Isometry3<f64>> {
    let r = Vector3::new(
        *rvec.at::<f64>(0)?,
        *rvec.at::<f64>(1)?,
        *rvec.at::<f64>(2)?,
    );
    let t = Vector3::new(
        *tvec.at::<f64>(0)?,
        *tvec.at::<f64>(1)?,
        *tvec.at::<f64>(2)?,
    );
    Ok(Isometry3::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_scaled_axis(r),
    ))
}

/// `base_from_camera` from `views` of ArUco marker `marker_id` (side `marker_m`) mounted at
/// `ee_from_marker` on the gripper, with the camera's intrinsics from `camera`.
pub fn calibrate_extrinsics(
    camera: &PinholeCamera,
    views: &[MarkerView],
    marker_id: i32,
    marker_m: f64,
    ee_from_marker: &Isometry3<f64>,
) -> Result<Extrinsics> {
    let s = marker_m;
    let local = [
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(s, 0.0, 0.0),
        Point3::new(s, s, 0.0),
        Point3::new(0.0, s, 0.0),
    ];
    let mut obj = Vector::<Point3f>::new();
    let mut img = Vector::<Point2f>::new();
    let (mut used, mut skipped) = (Vec::new(), Vec::new());
    for (i, v) in views.iter().enumerate() {
        match find_marker(&v.image, marker_id)? {
            Some(c) => {
                for (p, q) in local.iter().zip(c) {
                    let pb = v.base_from_ee * ee_from_marker * p;
                    obj.push(Point3f::new(pb.x as f32, pb.y as f32, pb.z as f32));
                    img.push(q);
                }
                used.push(i);
            }
            None => skipped.push(i),
        }
    }
    if used.len() < 3 {
        return Err(VisionError::Calibration(format!(
            "marker {marker_id} was found in {} of {} images (need at least 3 robot poses, spread over the workspace). \
             Check the marker id and that it is printed from the 4x4_50 dictionary.",
            used.len(),
            views.len()
        )));
    }
    let kcv = k_mat(&camera.k)?;
    let dcv = Mat::from_slice(&camera.dist)?.try_clone()?;
    let mut rvec = Mat::default();
    let mut tvec = Mat::default();
    let ok = opencv::calib3d::solve_pnp(
        &obj,
        &img,
        &kcv,
        &dcv,
        &mut rvec,
        &mut tvec,
        false,
        opencv::calib3d::SOLVEPNP_SQPNP,
    )?;
    if !ok {
        return Err(VisionError::Calibration("solvePnP found no pose: the robot poses may be degenerate (all coplanar and in a line?)".into()));
    }
    opencv::calib3d::solve_pnp_refine_lm(
        &obj,
        &img,
        &kcv,
        &dcv,
        &mut rvec,
        &mut tvec,
        criteria(100, 1e-12)?,
    )?;
    let camera_from_base = iso_from(&rvec, &tvec)?;
    let rms_px = reprojection_rms_px(&obj, &img, &rvec, &tvec, &kcv, &dcv)?;
    Ok(Extrinsics {
        base_from_camera: camera_from_base.inverse(),
        rms_px,
        used,
        skipped,
    })
}

pub use feelforce_geometry::base_from_camera_looking_at;
