//! Calibrated pinhole cameras with OpenCV's distortion model.
//!
//! Frames: the camera optical frame has x right, y down, z forward (OpenCV). `base_from_camera`
//! maps optical-frame points to the robot base frame; `camera_from_base` is its inverse.
//! Distortion coefficients follow OpenCV's order `k1 k2 p1 p2 [k3 [k4 k5 k6]]` (radial,
//! tangential, rational); thin-prism and tilt terms (12/14 coefficients) are refused.

use nalgebra::{
    Isometry3, Matrix3, Matrix3x4, Point2, Point3, Translation3, UnitQuaternion, Vector2, Vector3,
};

use crate::{GeometryError, Result};

/// A camera pose (`base_from_camera`, optical frame: z forward, x right, y down) at `eye`
/// looking at `target`, with the image's "up" as close as possible to `up` (base frame).
pub fn base_from_camera_looking_at(
    eye: Point3<f64>,
    target: Point3<f64>,
    up: Vector3<f64>,
) -> Isometry3<f64> {
    // face_towards puts z along the view and y along its `up` argument: image y points down.
    let rot = UnitQuaternion::face_towards(&(target - eye), &(-up));
    Isometry3::from_parts(Translation3::from(eye.coords), rot)
}

/// A calibrated camera.
#[derive(Debug, Clone, PartialEq)]
pub struct PinholeCamera {
    /// Camera id (`camera_1`).
    pub id: String,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Intrinsic matrix.
    pub k: Matrix3<f64>,
    /// Distortion, padded to 8 coefficients `k1 k2 p1 p2 k3 k4 k5 k6`.
    pub dist: [f64; 8],
    /// Optical frame -> base frame.
    pub base_from_camera: Isometry3<f64>,
    /// RMS reprojection error of the calibration that produced this camera, if known.
    pub reprojection_error_px: Option<f64>,
}

impl PinholeCamera {
    /// Builds a camera, checking the intrinsics and the distortion length.
    pub fn new(
        id: impl Into<String>,
        width: u32,
        height: u32,
        k: Matrix3<f64>,
        dist: &[f64],
        base_from_camera: Isometry3<f64>,
    ) -> Result<Self> {
        let id = id.into();
        if !matches!(dist.len(), 0 | 4 | 5 | 8) {
            return Err(GeometryError::Config(format!(
                "camera {id}: {} distortion coefficients; supported are 0, 4, 5 or 8 (k1 k2 p1 p2 [k3 [k4 k5 k6]])",
                dist.len()
            )));
        }
        if k.iter().chain(dist).any(|v| !v.is_finite()) {
            return Err(GeometryError::NonFinite("camera intrinsics or distortion"));
        }
        if k[(0, 0)] <= 0.0 || k[(1, 1)] <= 0.0 || k[(2, 2)] != 1.0 || k[(1, 0)] != 0.0 {
            return Err(GeometryError::Config(format!(
                "camera {id}: K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0"
            )));
        }
        let mut d = [0.0; 8];
        d[..dist.len()].copy_from_slice(dist);
        Ok(Self {
            id,
            width,
            height,
            k,
            dist: d,
            base_from_camera,
            reprojection_error_px: None,
        })
    }

    /// Base frame -> optical frame.
    pub fn camera_from_base(&self) -> Isometry3<f64> {
        self.base_from_camera.inverse()
    }

    /// `[R | t]` of `camera_from_base` (the normalised projection matrix).
    pub fn extrinsic_matrix(&self) -> Matrix3x4<f64> {
        let m = self.camera_from_base().to_homogeneous();
        m.fixed_view::<3, 4>(0, 0).into_owned()
    }

    /// `K [R | t]`, the pixel projection matrix of an undistorted image.
    pub fn projection_matrix(&self) -> Matrix3x4<f64> {
        self.k * self.extrinsic_matrix()
    }

    /// Applies the distortion model to normalised coordinates.
    pub fn distort(&self, xn: Vector2<f64>) -> Vector2<f64> {
        let [k1, k2, p1, p2, k3, k4, k5, k6] = self.dist;
        let (x, y) = (xn.x, xn.y);
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let radial = (1.0 + k1 * r2 + k2 * r4 + k3 * r6) / (1.0 + k4 * r2 + k5 * r4 + k6 * r6);
        Vector2::new(
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// Normalised -> pixel coordinates (no distortion).
    pub fn normalized_to_pixel(&self, xn: Vector2<f64>) -> Point2<f64> {
        let k = &self.k;
        Point2::new(
            k[(0, 0)] * xn.x + k[(0, 1)] * xn.y + k[(0, 2)],
            k[(1, 1)] * xn.y + k[(1, 2)],
        )
    }

    /// Pixel -> normalised coordinates (no distortion).
    pub fn pixel_to_normalized(&self, px: Point2<f64>) -> Vector2<f64> {
        let k = &self.k;
        let y = (px.y - k[(1, 2)]) / k[(1, 1)];
        let x = (px.x - k[(0, 2)] - k[(0, 1)] * y) / k[(0, 0)];
        Vector2::new(x, y)
    }

    /// Projects a base-frame point to distorted pixel coordinates; `None` behind the camera.
    pub fn project(&self, p_base: &Point3<f64>) -> Option<Point2<f64>> {
        let p = self.camera_from_base() * p_base;
        if p.z <= 1e-9 {
            return None;
        }
        let xn = Vector2::new(p.x / p.z, p.y / p.z);
        Some(self.normalized_to_pixel(self.distort(xn)))
    }

    /// Removes distortion: a distorted pixel -> ideal normalised coordinates, by the same
    /// fixed-point iteration as OpenCV's `undistortPoints` (converged to 1e-12 or 50 steps).
    pub fn undistort_to_normalized(&self, px: Point2<f64>) -> Result<Vector2<f64>> {
        if !(px.x.is_finite() && px.y.is_finite()) {
            return Err(GeometryError::NonFinite("pixel coordinate"));
        }
        let d = self.pixel_to_normalized(px);
        if self.dist.iter().all(|&c| c == 0.0) {
            return Ok(d);
        }
        let [k1, k2, p1, p2, k3, k4, k5, k6] = self.dist;
        let mut x = d;
        for _ in 0..50 {
            let r2 = x.norm_squared();
            let r4 = r2 * r2;
            let r6 = r4 * r2;
            let icdist = (1.0 + k4 * r2 + k5 * r4 + k6 * r6) / (1.0 + k1 * r2 + k2 * r4 + k3 * r6);
            if !icdist.is_finite() || icdist <= 0.0 {
                return Err(GeometryError::Degenerate(format!(
                    "pixel ({:.1}, {:.1}) is outside the distortion model's valid region of {}",
                    px.x, px.y, self.id
                )));
            }
            let dx = 2.0 * p1 * x.x * x.y + p2 * (r2 + 2.0 * x.x * x.x);
            let dy = p1 * (r2 + 2.0 * x.y * x.y) + 2.0 * p2 * x.x * x.y;
            let next = Vector2::new((d.x - dx) * icdist, (d.y - dy) * icdist);
            let step = (next - x).norm();
            x = next;
            if step < 1e-12 {
                break;
            }
        }
        Ok(x)
    }

    /// Camera centre in the base frame.
    pub fn centre(&self) -> Point3<f64> {
        self.base_from_camera * Point3::origin()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    pub(crate) fn camera(dist: &[f64]) -> PinholeCamera {
        let base_from_camera = Isometry3::from_parts(
            Translation3::new(0.5, -0.6, 0.5),
            UnitQuaternion::face_towards(
                &Vector3::new(0.0, 0.8, -0.5),
                &Vector3::new(0.0, 0.0, -1.0),
            ),
        );
        PinholeCamera::new(
            "camera_1",
            640,
            480,
            Matrix3::new(615.0, 0.0, 320.0, 0.0, 612.0, 240.0, 0.0, 0.0, 1.0),
            dist,
            base_from_camera,
        )
        .unwrap()
    }

    #[test]
    fn undistortion_inverts_distortion() {
        let cam = camera(&[0.12, -0.25, 0.001, -0.0015, 0.08]);
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.4, 0.35), (0.1, 0.45)] {
            let xn = Vector2::new(x, y);
            let px = cam.normalized_to_pixel(cam.distort(xn));
            let back = cam.undistort_to_normalized(px).unwrap();
            assert!((back - xn).norm() < 1e-9, "{back:?} vs {xn:?}");
        }
    }

    #[test]
    fn projection_matrix_agrees_with_project_without_distortion() {
        let cam = camera(&[]);
        let p = Point3::new(0.5, 0.1, 0.05);
        let px = cam.project(&p).unwrap();
        let h = cam.projection_matrix() * p.to_homogeneous();
        assert!((Point2::new(h.x / h.z, h.y / h.z) - px).norm() < 1e-9);
    }

    #[test]
    fn points_behind_the_camera_do_not_project() {
        let cam = camera(&[]);
        let behind = cam.base_from_camera * Point3::new(0.0, 0.0, -1.0);
        assert!(cam.project(&behind).is_none());
    }

    #[test]
    fn unsupported_distortion_lengths_are_refused() {
        let err = PinholeCamera::new(
            "c",
            1,
            1,
            Matrix3::identity(),
            &[0.0; 12],
            Isometry3::identity(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("12 distortion"), "{err}");
    }
}
