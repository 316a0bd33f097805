//! Textured test scenes with known ground truth: planar objects with random texture moved by
//! known transforms in front of a textured background, seen through a known pinhole camera,
//! optional occluders. Used by the tests and the benchmark of this crate and by the dataflow
//! tests; the images are generated, never stored.
//!
//! Plane frame (as in feelforce-vision's renderer): origin at the texture's top-left corner, x
//! along its top edge, y along its left edge, z into the plane; texture pixel `(i, j)` covers
//! `[i, i + 1] / px_per_m` x `[j, j + 1] / px_per_m`.

use feelforce_geometry::PinholeCamera;
use feelforce_vision::render::PlaneTexture;
use nalgebra::{Isometry3, Point2, Point3};
use opencv::core::{CV_8UC3, Mat, Rect, Scalar, Size};
use opencv::prelude::*;

use crate::{Result, SceneError};

struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn random_layer(rng: &mut SplitMix, w: i32, h: i32, cell: i32) -> Result<Mat> {
    let (cw, ch) = ((w / cell).max(2), (h / cell).max(2));
    let mut small = Mat::new_rows_cols_with_default(ch, cw, CV_8UC3, Scalar::all(0.0))?;
    for b in small.data_bytes_mut()? {
        *b = (rng.unit() * 255.0) as u8;
    }
    let mut big = Mat::default();
    opencv::imgproc::resize(
        &small,
        &mut big,
        Size::new(w, h),
        0.0,
        0.0,
        opencv::imgproc::INTER_CUBIC,
    )?;
    Ok(big)
}

/// A `width_px` x `height_px` BGR texture of seeded multi-scale noise with blobs (rich in
/// corners at every scale, like printed packaging), `px_per_m` texture pixels per metre.
pub fn noise_texture(
    seed: u64,
    width_px: i32,
    height_px: i32,
    px_per_m: f64,
) -> Result<PlaneTexture> {
    if width_px < 8 || height_px < 8 || px_per_m.is_nan() || px_per_m <= 0.0 {
        return Err(SceneError::Config(format!(
            "texture of {width_px}x{height_px} px at {px_per_m} px/m"
        )));
    }
    let mut rng = SplitMix(seed ^ 0x05EE_D0F5_CE4E);
    let coarse = random_layer(&mut rng, width_px, height_px, 24)?;
    let fine = random_layer(&mut rng, width_px, height_px, 5)?;
    let mut img = Mat::default();
    opencv::core::add_weighted(&coarse, 0.55, &fine, 0.45, 0.0, &mut img, -1)?;
    let blobs = (width_px * height_px / 900).max(4);
    for _ in 0..blobs {
        let c = opencv::core::Point::new(
            (rng.unit() * f64::from(width_px)) as i32,
            (rng.unit() * f64::from(height_px)) as i32,
        );
        let r = 2 + (rng.unit() * 9.0) as i32;
        let colour = Scalar::new(
            rng.unit() * 255.0,
            rng.unit() * 255.0,
            rng.unit() * 255.0,
            0.0,
        );
        opencv::imgproc::circle(&mut img, c, r, colour, -1, opencv::imgproc::LINE_AA, 0)?;
    }
    Ok(PlaneTexture {
        image: img,
        px_per_m,
    })
}

/// A flat-coloured rectangle drawn over everything (a hand passing in front of the object).
#[derive(Debug, Clone, Copy)]
pub struct Occluder {
    /// Rectangle in pixels.
    pub rect: Rect,
    /// Its grey value.
    pub grey: f64,
}

/// Where the plane point `plane_m` (metres, plane frame, z = 0) projects, pinhole.
pub fn project(
    camera: &PinholeCamera,
    camera_from_plane: &Isometry3<f64>,
    plane_m: Point2<f64>,
) -> Option<Point2<f64>> {
    let p = camera_from_plane * Point3::new(plane_m.x, plane_m.y, 0.0);
    if p.z <= 1e-6 {
        return None;
    }
    let q = camera.k * p.coords;
    Some(Point2::new(q.x / q.z, q.y / q.z))
}

fn homography_2x(
    camera: &PinholeCamera,
    tex: &PlaneTexture,
    camera_from_plane: &Isometry3<f64>,
) -> Result<Mat> {
    let h =
        feelforce_vision::render::plane_homography_2x(&camera.k, tex.px_per_m, camera_from_plane);
    Ok(Mat::from_slice_2d(&[
        [h[(0, 0)], h[(0, 1)], h[(0, 2)]],
        [h[(1, 0)], h[(1, 1)], h[(1, 2)]],
        [h[(2, 0)], h[(2, 1)], h[(2, 2)]],
    ])?)
}

/// Renders `objects` (texture, `camera_from_plane`) in order over the `background` plane, then
/// the occluders, through the pinhole `camera` (distortion is ignored). Rendered at 2x and
/// area-averaged, so edges are anti-aliased and texture detail is sub-pixel accurate.
pub fn render_scene(
    camera: &PinholeCamera,
    background: (&PlaneTexture, &Isometry3<f64>),
    objects: &[(&PlaneTexture, Isometry3<f64>)],
    occluders: &[Occluder],
) -> Result<Mat> {
    let (w, h) = (camera.width as i32, camera.height as i32);
    if w <= 0 || h <= 0 {
        return Err(SceneError::Config("camera with an empty image size".into()));
    }
    let size2 = Size::new(2 * w, 2 * h);
    let mut canvas = Mat::new_rows_cols_with_default(2 * h, 2 * w, CV_8UC3, Scalar::all(128.0))?;
    let layers =
        std::iter::once((background.0, *background.1)).chain(objects.iter().map(|(t, p)| (*t, *p)));
    for (tex, pose) in layers {
        if tex.image.typ() != CV_8UC3 {
            return Err(SceneError::Input("textures must be 8-bit BGR".into()));
        }
        let hm = homography_2x(camera, tex, &pose)?;
        opencv::imgproc::warp_perspective(
            &tex.image,
            &mut canvas,
            &hm,
            size2,
            opencv::imgproc::INTER_LINEAR,
            opencv::core::BORDER_TRANSPARENT,
            Scalar::all(0.0),
        )?;
    }
    let mut out = Mat::default();
    opencv::imgproc::resize(
        &canvas,
        &mut out,
        Size::new(w, h),
        0.0,
        0.0,
        opencv::imgproc::INTER_AREA,
    )?;
    for o in occluders {
        opencv::imgproc::rectangle(
            &mut out,
            o.rect,
            Scalar::all(o.grey),
            -1,
            opencv::imgproc::LINE_8,
            0,
        )?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Translation3, UnitQuaternion, Vector3};

    fn cam() -> PinholeCamera {
        PinholeCamera::new(
            "camera_1",
            320,
            240,
            Matrix3::new(300.0, 0.0, 160.0, 0.0, 300.0, 120.0, 0.0, 0.0, 1.0),
            &[],
            Isometry3::identity(),
        )
        .expect("camera")
    }

    #[test]
    fn a_texture_pixel_lands_where_project_says() {
        // A single bright texel on a dark plane: its rendered centroid is its projection.
        let mut tex = noise_texture(1, 64, 64, 400.0).expect("texture");
        tex.image
            .set_to(&Scalar::all(0.0), &opencv::core::no_array())
            .expect("clear");
        opencv::imgproc::rectangle(
            &mut tex.image,
            Rect::new(30, 20, 4, 4),
            Scalar::all(255.0),
            -1,
            opencv::imgproc::LINE_8,
            0,
        )
        .expect("draw");
        let bg = noise_texture(2, 8, 8, 1.0).expect("bg");
        let bg_pose = Isometry3::translation(-4.0, -4.0, 50.0);
        let pose = Isometry3::from_parts(
            Translation3::new(-0.05, -0.04, 0.6),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.2),
        );
        let img = render_scene(&cam(), (&bg, &bg_pose), &[(&tex, pose)], &[]).expect("render");
        let gray = crate::patch::to_gray(&img).expect("grey");
        let truth =
            project(&cam(), &pose, Point2::new(32.0 / 400.0, 22.0 / 400.0)).expect("in front");
        let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
        for v in (truth.y as i32 - 8)..(truth.y as i32 + 8) {
            for u in (truth.x as i32 - 8)..(truth.x as i32 + 8) {
                let g = f64::from(*gray.at_2d::<u8>(v, u).expect("px"));
                let wgt = (g - 20.0).max(0.0);
                sx += wgt * f64::from(u);
                sy += wgt * f64::from(v);
                sw += wgt;
            }
        }
        let c = Point2::new(sx / sw, sy / sw);
        assert!((c - truth).norm() < 0.2, "centroid {c}, projection {truth}");
    }
}
