//! A recorded human demonstration made from a real photograph: two cameras of a rectified stereo
//! pair (camera_2 3 cm right of camera_1, the same orientation) looking at the photo as a flat
//! scene at 0.36 m, so every 3D point of it is known; the photo moves over the frames (shift,
//! turn, zoom; `feelforce_hands::photos::moving_sequence`). With a photo of a hand (opencv-doc,
//! `feelforce_hands::photos`) the recording drives the whole preprocessing pipeline with real
//! hand detection: tests and the preprocessing benchmark use it.
//!
//! camera_2 sees camera_1's image shifted left by [`SHIFT_PX`]: disparity 50 px at f = 600 px
//! and B = 0.03 m is depth f * B / d = [`DEPTH_M`]. The base frame is camera_1's.

use std::path::Path;

use feelforce_geometry::{Calibration, PinholeCamera};
use feelforce_mcap::{LogWriter, WriteOptions};
use feelforce_scene::{AnnotatedPoint, Annotation, CameraAnnotation};
use feelforce_schemas::{ArrowMessage, ForceSample, ForceUnit, Header};
use feelforce_vision::convert::image_from_mat;
use feelforce_vision::opencv::core::{BORDER_REFLECT, Mat, Point2f, Scalar, Size, Vector};
use feelforce_vision::opencv::{imgcodecs, imgproc};
use nalgebra::{Isometry3, Matrix3};

/// Focal length of both cameras, pixels.
pub const FOCAL_PX: f64 = 600.0;
/// camera_2's offset along camera_1's x axis, metres.
pub const BASELINE_M: f64 = 0.03;
/// Disparity of the scene, pixels.
pub const SHIFT_PX: f64 = 50.0;
/// Depth of the scene in camera_1 (= base) coordinates, metres.
pub const DEPTH_M: f64 = FOCAL_PX * BASELINE_M / SHIFT_PX;
/// Principal point.
pub const CENTRE_PX: (f64, f64) = (319.5, 239.5);
/// Frame interval (30 fps), ns.
pub const FRAME_NS: i64 = 33_333_333;
/// Stamp of the first frame, ns.
pub const START_NS: i64 = 1_000_000_000;

type Result<T> = std::result::Result<T, Box<dyn std::error::Error + Send + Sync>>;

/// The stereo pair's calibration (base = camera_1).
pub fn calibration() -> Calibration {
    let k = Matrix3::new(
        FOCAL_PX,
        0.0,
        CENTRE_PX.0,
        0.0,
        FOCAL_PX,
        CENTRE_PX.1,
        0.0,
        0.0,
        1.0,
    );
    let cams = [
        ("camera_1", Isometry3::identity()),
        ("camera_2", Isometry3::translation(BASELINE_M, 0.0, 0.0)),
    ];
    Calibration {
        frame_id: "base".into(),
        cameras: cams
            .iter()
            .map(|(id, pose)| {
                let cam = PinholeCamera::new(*id, 640, 480, k, &[], *pose)
                    .expect("a valid pinhole camera");
                (id.to_string(), cam)
            })
            .collect(),
    }
}

/// What camera_2 sees of camera_1's image.
pub fn shifted(img: &Mat) -> Result<Mat> {
    let m = Mat::from_slice_2d(&[[1.0f64, 0.0, -SHIFT_PX], [0.0, 1.0, 0.0]])?;
    let mut out = Mat::default();
    imgproc::warp_affine(
        img,
        &mut out,
        &m,
        Size::new(640, 480),
        imgproc::INTER_LINEAR,
        BORDER_REFLECT,
        Scalar::all(0.0),
    )?;
    Ok(out)
}

/// The force of frame `i` of `n`: zero for the first half, then 3 (raw norm).
pub fn force_at(i: usize, n: usize) -> f64 {
    if i > n / 2 { 3.0 } else { 0.0 }
}

/// Writes a recording with collect-human.yml's topics: `camera_1`, `camera_2` (bgr8, 30 fps)
/// and `force` (one sample per frame, 1 ms after it).
pub fn write_demo(path: &Path, frames: &[Mat]) -> Result<()> {
    let mut w = LogWriter::create(path, WriteOptions::default())?;
    for (i, f) in frames.iter().enumerate() {
        let stamp = START_NS + i as i64 * FRAME_NS;
        for (cam, img) in [("camera_1", f.clone()), ("camera_2", shifted(f)?)] {
            let msg = image_from_mat(&img, Header::new(stamp, cam).with_seq(i as i64), false)?;
            let (a, m) = msg.to_arrow()?;
            w.write(cam, &a, &m, stamp as u64, stamp as u64)?;
        }
        let force = ForceSample {
            header: Header::new(stamp + 1_000_000, "glove"),
            force: force_at(i, frames.len()),
            unit: ForceUnit::RawNorm,
        };
        let (a, m) = force.to_arrow()?;
        w.write("force", &a, &m, stamp as u64, stamp as u64)?;
    }
    w.finish()?;
    Ok(())
}

/// Writes `scene.yml` (+ the two frames as PNG) in `dir`: three scene points on strong corners
/// of `first` (camera_1), the same points 50 px left in camera_2.
pub fn write_annotation(dir: &Path, first: &Mat) -> Result<()> {
    let mut grey = Mat::default();
    imgproc::cvt_color_def(first, &mut grey, imgproc::COLOR_BGR2GRAY)?;
    let mut corners = Vector::<Point2f>::new();
    imgproc::good_features_to_track_def(&grey, &mut corners, 40, 0.05, 40.0)?;
    let picked: Vec<Point2f> = corners
        .iter()
        .filter(|p| p.x > 120.0 && p.x < 600.0 && p.y > 40.0 && p.y < 440.0)
        .take(3)
        .collect();
    if picked.len() < 3 {
        return Err("fewer than 3 strong corners in the first frame".into());
    }
    let mut ann = Annotation {
        version: 1,
        source: Some("demo.mcap".into()),
        frame_index: 0,
        cameras: Default::default(),
    };
    for (cam, img, dx) in [
        ("camera_1", first.clone(), 0.0),
        ("camera_2", shifted(first)?, SHIFT_PX),
    ] {
        let file = format!("scene.{cam}.png");
        if !imgcodecs::imwrite_def(dir.join(&file), &img)? {
            return Err(format!("cannot write {file}").into());
        }
        ann.cameras.insert(
            cam.to_string(),
            CameraAnnotation {
                width: 640,
                height: 480,
                image: Some(file),
                stamp_ns: Some(START_NS),
                points: picked
                    .iter()
                    .enumerate()
                    .map(|(k, p)| AnnotatedPoint {
                        name: format!("corner_{k}"),
                        u_px: p.x as f64 - dx,
                        v_px: p.y as f64,
                        confidence: None,
                        needs_review: false,
                    })
                    .collect(),
            },
        );
    }
    ann.save(&dir.join("scene.yml"))?;
    Ok(())
}
