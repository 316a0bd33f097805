//! The parity set: real photographs of hands (and of scenes without hands) from Debian's
//! `opencv-doc` package, OpenCV's tutorial images (BSD/Apache), turned into 640x480 frames with
//! a few deterministic variations (mirror, rotation, zoom, exposure) so detection agreement is
//! measured on more than a dozen pictures. `scripts/hand-models.sh` unpacks the package and
//! checks these files against `tests/data/hand_photos.sha256`; `FF_HAND_PHOTOS` names the folder.

use std::path::{Path, PathBuf};

use opencv::core::{BORDER_CONSTANT, Mat, Point2f, Scalar, Size};
use opencv::prelude::*;

use crate::{HandsError, Result};

/// Environment variable naming the folder of the photos.
pub const PHOTOS_VAR: &str = "FF_HAND_PHOTOS";

/// Photos with a real hand in them (OpenCV's histogram, back-projection, hull and calibration
/// tutorials).
pub const HAND_PHOTOS: &[&str] = &[
    "Back_Projection1_Source_Image.jpg",
    "Back_Projection_Theory0.jpg",
    "Back_Projection_Theory2.jpg",
    "Histogram_Comparison_Source_1.jpg",
    "Histogram_Comparison_Source_2.jpg",
    "fileListImage.jpg",
    "fileListImageUnDist.jpg",
    "handDst.jpg",
    "handSrc.jpg",
    "screen_charuco.jpg",
    "grabcut_rect.jpg",
    "ab-1.jpg",
];

/// Photos of scenes without hands (buildings, people at a distance, animals, landscapes).
pub const OTHER_PHOTOS: &[&str] = &[
    "feature_building.jpg",
    "corridor_fld.jpg",
    "fusion_mertens.jpg",
    "person_multi_det.jpg",
    "Background_Subtraction_Tutorial_frame.jpg",
    "squirrel_cls.jpg",
    "budapest.jpg",
    "ambush_5_left.jpg",
    "messipyr.jpg",
    "HDRtoneMapping_memorialSample.jpg",
    "choriginal.jpg",
    "motion_original.jpg",
];

/// A variation applied to a photo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Variation {
    /// The photo resized to the frame.
    Original,
    /// Mirrored left-right.
    Mirror,
    /// Rotated about the centre, degrees (counter-clockwise), corners black.
    Rotate(f64),
    /// Shrunk about the centre by the factor, black around.
    Zoom(f64),
    /// Pixel values times the factor.
    Exposure(f64),
}

impl Variation {
    fn tag(&self) -> String {
        match self {
            Self::Original => "orig".into(),
            Self::Mirror => "mirror".into(),
            Self::Rotate(d) => format!("rot{d:+.0}"),
            Self::Zoom(z) => format!("zoom{:.0}", z * 100.0),
            Self::Exposure(e) => format!("exp{:.0}", e * 100.0),
        }
    }
}

/// Variations of hand photos.
pub const HAND_VARIATIONS: &[Variation] = &[
    Variation::Original,
    Variation::Mirror,
    Variation::Rotate(25.0),
    Variation::Rotate(-25.0),
    Variation::Zoom(0.7),
    Variation::Exposure(0.6),
];

/// Variations of photos without hands.
pub const OTHER_VARIATIONS: &[Variation] = &[Variation::Original, Variation::Mirror];

/// Frame size of the parity set.
pub const FRAME: (i32, i32) = (640, 480);

/// One frame of the parity set.
pub struct ParityFrame {
    /// File-name-safe id: `<photo stem>_<variation>`.
    pub name: String,
    /// Whether the photo has a hand (what a person sees, not what a detector says).
    pub has_hand: bool,
    /// 640x480 BGR.
    pub image: Mat,
}

/// The photo folder from `$FF_HAND_PHOTOS`.
pub fn photo_dir() -> Result<PathBuf> {
    match std::env::var_os(PHOTOS_VAR) {
        Some(d) if !d.is_empty() => Ok(PathBuf::from(d)),
        _ => Err(HandsError::Config(format!(
            "{PHOTOS_VAR} is not set: run `bash scripts/setup.sh` (it unpacks Debian's opencv-doc photos) and `. ./.env.sh`"
        ))),
    }
}

/// Applies a variation to a frame-sized BGR image.
pub fn vary(image: &Mat, v: Variation) -> Result<Mat> {
    let mut out = Mat::default();
    let (w, h) = (image.cols(), image.rows());
    let centre = Point2f::new(w as f32 / 2.0, h as f32 / 2.0);
    match v {
        Variation::Original => out = image.clone(),
        Variation::Mirror => opencv::core::flip(image, &mut out, 1)?,
        Variation::Rotate(_) | Variation::Zoom(_) => {
            let (angle, scale) = match v {
                Variation::Rotate(d) => (d, 1.0),
                Variation::Zoom(z) => (0.0, z),
                _ => unreachable!(),
            };
            let m = opencv::imgproc::get_rotation_matrix_2d(centre, angle, scale)?;
            opencv::imgproc::warp_affine(
                image,
                &mut out,
                &m,
                Size::new(w, h),
                opencv::imgproc::INTER_LINEAR,
                BORDER_CONSTANT,
                Scalar::all(0.0),
            )?;
        }
        Variation::Exposure(e) => image.convert_to(&mut out, -1, e, 0.0)?,
    }
    Ok(out)
}

/// Reads one photo and resizes it to the frame size.
pub fn load_photo(dir: &Path, file: &str) -> Result<Mat> {
    let path = dir.join(file);
    let img = opencv::imgcodecs::imread(&path, opencv::imgcodecs::IMREAD_COLOR)?;
    if img.empty() {
        return Err(HandsError::Input(format!(
            "cannot read the photo {}: run `bash scripts/setup.sh` to unpack opencv-doc again",
            path.display()
        )));
    }
    let mut out = Mat::default();
    opencv::imgproc::resize(
        &img,
        &mut out,
        Size::new(FRAME.0, FRAME.1),
        0.0,
        0.0,
        opencv::imgproc::INTER_AREA,
    )?;
    Ok(out)
}

/// Every frame of the parity set, in a fixed order.
pub fn parity_frames(dir: &Path) -> Result<Vec<ParityFrame>> {
    let mut out = Vec::new();
    for (files, vars, has_hand) in [
        (HAND_PHOTOS, HAND_VARIATIONS, true),
        (OTHER_PHOTOS, OTHER_VARIATIONS, false),
    ] {
        for file in files {
            let base = load_photo(dir, file)?;
            let stem = file.trim_end_matches(".jpg");
            for v in vars {
                out.push(ParityFrame {
                    name: format!("{stem}_{}", v.tag()),
                    has_hand,
                    image: vary(&base, *v)?,
                });
            }
        }
    }
    Ok(out)
}

/// A video made from one photo: `n` frames of the photo moving smoothly (shift, a 24 deg turn,
/// a zoom), edges reflected; for tracking-mode tests.
pub fn moving_sequence(photo: &Mat, n: usize) -> Result<Vec<Mat>> {
    let (w, h) = (photo.cols(), photo.rows());
    (0..n)
        .map(|i| {
            let s = if n > 1 {
                i as f64 / (n - 1) as f64
            } else {
                0.0
            };
            let mut m = opencv::imgproc::get_rotation_matrix_2d(
                Point2f::new(w as f32 / 2.0, h as f32 / 2.0),
                -12.0 + 24.0 * s,
                0.85 + 0.15 * s,
            )?;
            *m.at_2d_mut::<f64>(0, 2)? += -40.0 + 80.0 * s;
            *m.at_2d_mut::<f64>(1, 2)? += 20.0 - 30.0 * s;
            let mut frame = Mat::default();
            opencv::imgproc::warp_affine(
                photo,
                &mut frame,
                &m,
                Size::new(w, h),
                opencv::imgproc::INTER_LINEAR,
                opencv::core::BORDER_REFLECT,
                Scalar::all(0.0),
            )?;
            Ok(frame)
        })
        .collect()
}
