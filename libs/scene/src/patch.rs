//! Image patches: grey conversion, sub-pixel patches, normalised cross-correlation and template
//! search with sub-pixel peaks. Shared by tracking and propagation.

use nalgebra::Point2;
use opencv::core::{CV_8UC1, CV_8UC3, Mat, Point, Point2f, Rect, Size};
use opencv::prelude::*;

use crate::{Result, SceneError};

/// An 8-bit grey copy of `image` (BGR or grey).
pub fn to_gray(image: &Mat) -> Result<Mat> {
    if image.empty() || image.cols() <= 0 || image.rows() <= 0 {
        return Err(SceneError::Input("empty image".into()));
    }
    match image.typ() {
        t if t == CV_8UC1 => Ok(image.clone()),
        t if t == CV_8UC3 => {
            let mut g = Mat::default();
            opencv::imgproc::cvt_color_def(image, &mut g, opencv::imgproc::COLOR_BGR2GRAY)?;
            Ok(g)
        }
        t => Err(SceneError::Input(format!(
            "image of OpenCV type {t}: scene tracking takes 8-bit grey or BGR images"
        ))),
    }
}

/// A `side` x `side` float patch centred at `centre` (bilinear), or `None` when it does not lie
/// fully inside the image.
pub fn patch_at(gray: &Mat, centre: Point2<f64>, side: i32) -> Result<Option<Mat>> {
    let half = f64::from(side - 1) / 2.0;
    let (w, h) = (f64::from(gray.cols()), f64::from(gray.rows()));
    if !(centre.x - half >= 0.0
        && centre.y - half >= 0.0
        && centre.x + half <= w - 1.0
        && centre.y + half <= h - 1.0)
    {
        return Ok(None);
    }
    let mut p = Mat::default();
    opencv::imgproc::get_rect_sub_pix(
        gray,
        Size::new(side, side),
        Point2f::new(centre.x as f32, centre.y as f32),
        &mut p,
        opencv::core::CV_32F,
    )?;
    Ok(Some(p))
}

/// Standard deviation of a patch's values (grey levels).
pub fn contrast(patch: &Mat) -> Result<f64> {
    let mut mean = opencv::core::Scalar::default();
    let mut std = opencv::core::Scalar::default();
    opencv::core::mean_std_dev(patch, &mut mean, &mut std, &opencv::core::no_array())?;
    Ok(std[0])
}

/// Zero-mean normalised cross-correlation of two same-size float patches, in [-1, 1]; 0 when
/// either is flat.
pub fn ncc(a: &Mat, b: &Mat) -> Result<f64> {
    if contrast(a)? < 1e-3 || contrast(b)? < 1e-3 {
        return Ok(0.0);
    }
    let mut r = Mat::default();
    opencv::imgproc::match_template(
        a,
        b,
        &mut r,
        opencv::imgproc::TM_CCOEFF_NORMED,
        &opencv::core::no_array(),
    )?;
    Ok(f64::from(*r.at_2d::<f32>(0, 0)?))
}

/// Searches `template` (float, odd side) in `gray` within `radius` pixels of `guess`. Returns
/// the sub-pixel centre of the best match and its NCC score, or `None` when the search window
/// leaves the image entirely.
pub fn search(
    gray: &Mat,
    template: &Mat,
    guess: Point2<f64>,
    radius: i32,
) -> Result<Option<(Point2<f64>, f64)>> {
    let side = template.cols();
    let half = (side - 1) / 2;
    let (w, h) = (gray.cols(), gray.rows());
    let (gx, gy) = (guess.x.round() as i32, guess.y.round() as i32);
    let x0 = (gx - radius - half).max(0);
    let y0 = (gy - radius - half).max(0);
    let x1 = (gx + radius + half + 1).min(w);
    let y1 = (gy + radius + half + 1).min(h);
    if x1 - x0 < side + 2 || y1 - y0 < side + 2 {
        return Ok(None);
    }
    let roi = Mat::roi(gray, Rect::new(x0, y0, x1 - x0, y1 - y0))?;
    let mut roi_f = Mat::default();
    roi.convert_to(&mut roi_f, opencv::core::CV_32F, 1.0, 0.0)?;
    let mut r = Mat::default();
    opencv::imgproc::match_template(
        &roi_f,
        template,
        &mut r,
        opencv::imgproc::TM_CCOEFF_NORMED,
        &opencv::core::no_array(),
    )?;
    let mut best = 0.0;
    let mut at = Point::default();
    opencv::core::min_max_loc(
        &r,
        None,
        Some(&mut best),
        None,
        Some(&mut at),
        &opencv::core::no_array(),
    )?;
    let (dx, dy) = subpixel_peak(&r, at)?;
    let centre = Point2::new(
        f64::from(x0 + at.x + half) + dx,
        f64::from(y0 + at.y + half) + dy,
    );
    Ok(Some((centre, best)))
}

/// Parabola fit through the peak and its neighbours along each axis; offsets in (-0.5, 0.5).
fn subpixel_peak(r: &Mat, at: Point) -> Result<(f64, f64)> {
    let v = |x: i32, y: i32| -> Result<f64> { Ok(f64::from(*r.at_2d::<f32>(y, x)?)) };
    let fit = |a: f64, b: f64, c: f64| {
        let d = a - 2.0 * b + c;
        if d.abs() < 1e-12 {
            0.0
        } else {
            (0.5 * (a - c) / d).clamp(-0.5, 0.5)
        }
    };
    let c = v(at.x, at.y)?;
    let dx = if at.x > 0 && at.x + 1 < r.cols() {
        fit(v(at.x - 1, at.y)?, c, v(at.x + 1, at.y)?)
    } else {
        0.0
    };
    let dy = if at.y > 0 && at.y + 1 < r.rows() {
        fit(v(at.x, at.y - 1)?, c, v(at.x, at.y + 1)?)
    } else {
        0.0
    };
    Ok((dx, dy))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::noise_texture;

    #[test]
    fn search_finds_a_shifted_patch_to_a_third_of_a_pixel() {
        let tex = noise_texture(7, 200, 160, 1000.0).expect("texture");
        let gray = to_gray(&tex.image).expect("grey");
        let truth = Point2::new(97.3, 71.6);
        let t = patch_at(&gray, truth, 15).expect("patch").expect("inside");
        let (found, score) = search(&gray, &t, Point2::new(90.0, 78.0), 12)
            .expect("search")
            .expect("window inside");
        assert!(score > 0.95, "score {score}");
        assert!(
            (found - truth).norm() < 0.33,
            "found {found}, truth {truth}"
        );
    }

    #[test]
    fn flat_patches_correlate_to_zero_and_outside_patches_are_none() {
        let flat = Mat::new_rows_cols_with_default(
            40,
            40,
            opencv::core::CV_8UC1,
            opencv::core::Scalar::all(90.0),
        )
        .expect("mat");
        let p = patch_at(&flat, Point2::new(20.0, 20.0), 9)
            .expect("patch")
            .expect("inside");
        assert_eq!(ncc(&p, &p).expect("ncc"), 0.0);
        assert!(
            patch_at(&flat, Point2::new(2.0, 20.0), 9)
                .expect("patch")
                .is_none()
        );
    }
}
