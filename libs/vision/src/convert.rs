//! OpenCV `Mat` <-> feelforce `Image`.

use feelforce_schemas::{Header, Image, ImageEncoding};
use opencv::core::{CV_8UC1, CV_8UC3, Mat, Scalar};
use opencv::prelude::*;

use crate::{Result, VisionError};

/// A `Mat` (8-bit, 1 or 3 channels; 3 = BGR) -> an `Image` with `header`. `rgb` swaps the
/// channel order on the way (for consumers that want `rgb8`).
pub fn image_from_mat(mat: &Mat, header: Header, rgb: bool) -> Result<Image> {
    let (w, h) = (mat.cols(), mat.rows());
    if w <= 0 || h <= 0 {
        return Err(VisionError::Image("empty frame".into()));
    }
    let mat = if mat.is_continuous() {
        mat.clone()
    } else {
        mat.try_clone()?
    };
    let (encoding, data) = match mat.typ() {
        t if t == CV_8UC3 => {
            if rgb {
                let mut out = Mat::default();
                opencv::imgproc::cvt_color_def(&mat, &mut out, opencv::imgproc::COLOR_BGR2RGB)?;
                (ImageEncoding::Rgb8, out.data_bytes()?.to_vec())
            } else {
                (ImageEncoding::Bgr8, mat.data_bytes()?.to_vec())
            }
        }
        t if t == CV_8UC1 => (ImageEncoding::Mono8, mat.data_bytes()?.to_vec()),
        t => {
            return Err(VisionError::Image(format!(
                "frame of OpenCV type {t}: only 8-bit mono or BGR frames are supported"
            )));
        }
    };
    Ok(Image {
        header,
        encoding,
        width: w as u32,
        height: h as u32,
        data,
    })
}

/// An `Image` (bgr8, rgb8, mono8 or jpeg) -> a BGR (or mono) `Mat`.
pub fn mat_from_image(image: &Image) -> Result<Mat> {
    let (w, h) = (image.width as i32, image.height as i32);
    match image.encoding {
        ImageEncoding::Jpeg => {
            let buf = opencv::core::Vector::<u8>::from_slice(&image.data);
            let m = opencv::imgcodecs::imdecode(&buf, opencv::imgcodecs::IMREAD_COLOR)?;
            if m.empty() {
                return Err(VisionError::Image(
                    "a jpeg image that does not decode".into(),
                ));
            }
            Ok(m)
        }
        enc => {
            let (typ, bpp) = match enc {
                ImageEncoding::Mono8 => (CV_8UC1, 1),
                _ => (CV_8UC3, 3),
            };
            let want = w as usize * h as usize * bpp;
            if image.data.len() != want || w <= 0 || h <= 0 {
                return Err(VisionError::Image(format!(
                    "{}x{} {} image with {} bytes (expected {want})",
                    w,
                    h,
                    enc.as_str(),
                    image.data.len()
                )));
            }
            let mut m = Mat::new_rows_cols_with_default(h, w, typ, Scalar::all(0.0))?;
            m.data_bytes_mut()?.copy_from_slice(&image.data);
            if enc == ImageEncoding::Rgb8 {
                let mut out = Mat::default();
                opencv::imgproc::cvt_color_def(&m, &mut out, opencv::imgproc::COLOR_RGB2BGR)?;
                return Ok(out);
            }
            Ok(m)
        }
    }
}
