//! OpenCV `Mat` <-> feelforce `Image`.
//!
//! Copies, frame by frame: [`mat_view`] shows an image's pixels to OpenCV without copying them
//! (for code that only reads them); [`image_from_mat`] copies a `Mat`'s pixels once into the
//! image (a `Mat` cannot give its buffer away); [`image_from_vec`] takes a buffer that OpenCV
//! has already written (see `Capture::read_image`) without a copy.

use feelforce_schemas::{Header, Image, ImageEncoding};
use opencv::boxed_ref::BoxedRef;
use opencv::core::{CV_8UC1, CV_8UC3, Mat, Scalar, Vec3b};
use opencv::prelude::*;

use crate::{Result, VisionError};

/// A `Mat` (8-bit, 1 or 3 channels; 3 = BGR) -> an `Image` with `header`. `rgb` swaps the
/// channel order on the way (for consumers that want `rgb8`).
pub fn image_from_mat(mat: &Mat, header: Header, rgb: bool) -> Result<Image> {
    let (w, h) = (mat.cols(), mat.rows());
    if w <= 0 || h <= 0 {
        return Err(VisionError::Image("empty frame".into()));
    }
    // a view into a larger Mat is not continuous: one copy makes it so
    let owned;
    let mat = if mat.is_continuous() {
        mat
    } else {
        owned = mat.try_clone()?;
        &owned
    };
    let (encoding, data) = match mat.typ() {
        t if t == CV_8UC3 => {
            if rgb {
                let mut out = Mat::default();
                opencv::imgproc::cvt_color_def(mat, &mut out, opencv::imgproc::COLOR_BGR2RGB)?;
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
        data: data.into(),
    })
}

/// A `bgr8` (3 bytes per pixel) or `mono8` image of `width` x `height` whose bytes are `data`,
/// moved in (no copy); an error if the length does not match.
pub fn image_from_vec(
    data: Vec<u8>,
    width: u32,
    height: u32,
    encoding: ImageEncoding,
    header: Header,
) -> Result<Image> {
    let bpp = encoding.bytes_per_pixel().ok_or_else(|| {
        VisionError::Image(format!("{} is not a raw pixel encoding", encoding.as_str()))
    })?;
    if data.len() != width as usize * height as usize * bpp || width == 0 || height == 0 {
        return Err(VisionError::Image(format!(
            "{width}x{height} {} frame with {} bytes",
            encoding.as_str(),
            data.len()
        )));
    }
    Ok(Image {
        header,
        encoding,
        width,
        height,
        data: data.into(),
    })
}

/// A `Mat` over an image's pixels, without copying them, for OpenCV code that only reads
/// its input: `bgr8` and `mono8` images are shown as they are (8UC3, 8UC1); `rgb8` and `jpeg`
/// ones need a conversion and get a new BGR `Mat` ([`mat_from_image`]).
pub fn mat_view(image: &Image) -> Result<MatView<'_>> {
    let (w, h) = (image.width as i32, image.height as i32);
    check_raw(image)?;
    Ok(match image.encoding {
        ImageEncoding::Bgr8 => {
            MatView::Borrowed(Mat::new_rows_cols_with_bytes::<Vec3b>(h, w, &image.data)?)
        }
        ImageEncoding::Mono8 => {
            MatView::Borrowed(Mat::new_rows_cols_with_bytes::<u8>(h, w, &image.data)?)
        }
        _ => MatView::Owned(mat_from_image(image)?),
    })
}

/// What [`mat_view`] gives: a `Mat` header over the image's bytes, or a converted `Mat`.
pub enum MatView<'a> {
    /// The image's own bytes.
    Borrowed(BoxedRef<'a, Mat>),
    /// A converted copy (rgb8 -> BGR, a decoded JPEG).
    Owned(Mat),
}

impl std::ops::Deref for MatView<'_> {
    type Target = Mat;
    fn deref(&self) -> &Mat {
        match self {
            // SAFETY: `BoxedRef<Mat>` is `#[repr(transparent)]` over the `Mat` header it holds
            // (opencv's boxed_ref.rs); the `&Mat` given out lives no longer than this borrow
            // of the view, so no longer than the image bytes the header points into. It is
            // shared, so the header cannot be swapped out (what `BoxedRef` guards against);
            // every way from a `&Mat` to an owned `Mat` in the opencv crate copies the pixels.
            Self::Borrowed(m) => unsafe { &*(m as *const BoxedRef<'_, Mat>).cast::<Mat>() },
            Self::Owned(m) => m,
        }
    }
}

/// A raw image's byte count matches its size (JPEG passes: its size is checked on decoding).
fn check_raw(image: &Image) -> Result<()> {
    let (w, h) = (image.width as i32, image.height as i32);
    if let Some(bpp) = image.encoding.bytes_per_pixel() {
        let want = w as usize * h as usize * bpp;
        if image.data.len() != want || w <= 0 || h <= 0 {
            return Err(VisionError::Image(format!(
                "{}x{} {} image with {} bytes (expected {want})",
                w,
                h,
                image.encoding.as_str(),
                image.data.len()
            )));
        }
    }
    Ok(())
}

/// An `Image` (bgr8, rgb8, mono8 or jpeg) -> a new BGR (or mono) `Mat` of its own (for code
/// that changes it; [`mat_view`] for code that only reads).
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
            let typ = match enc {
                ImageEncoding::Mono8 => CV_8UC1,
                _ => CV_8UC3,
            };
            check_raw(image)?;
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
