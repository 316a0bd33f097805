//! N-view linear triangulation (DLT via SVD), optional weights and non-linear refinement.
//!
//! Each observation is undistorted to normalised coordinates `(x, y)` first; with
//! `P = [R | t]` (camera_from_base) every view adds the rows `w (x P3 - P1)` and
//! `w (y P3 - P2)`; the point is the right singular vector of the smallest singular value.
//! Working in normalised coordinates keeps the system well conditioned. Refinement minimises
//! the pixel reprojection error through the full distortion model (Gauss-Newton, numeric
//! Jacobian, at most 10 steps, kept only when it lowers the error).

use nalgebra::{DMatrix, Matrix3, Point2, Point3, Vector3};

use crate::{GeometryError, PinholeCamera, Result};

/// One view of a point.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// The camera that saw it.
    pub camera: &'a PinholeCamera,
    /// Distorted pixel coordinates, as detected.
    pub pixel: Point2<f64>,
    /// Weight (e.g. detector confidence), > 0.
    pub weight: f64,
}

/// A triangulated point and its quality.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triangulated {
    /// Position in the base frame, metres.
    pub point: Point3<f64>,
    /// Mean pixel reprojection error over the views.
    pub reprojection_error_px: f64,
}

/// Options of [`triangulate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriangulateOptions {
    /// Refine the DLT estimate non-linearly.
    pub refine: bool,
    /// Use the observation weights (else all 1).
    pub weighted: bool,
}

impl Default for TriangulateOptions {
    fn default() -> Self {
        Self {
            refine: true,
            weighted: true,
        }
    }
}

/// Mean pixel reprojection error of `p` over the observations (`inf` if behind a camera).
pub fn reprojection_error(p: &Point3<f64>, obs: &[Observation<'_>]) -> f64 {
    let mut sum = 0.0;
    for o in obs {
        match o.camera.project(p) {
            Some(px) => sum += (px - o.pixel).norm(),
            None => return f64::INFINITY,
        }
    }
    sum / obs.len() as f64
}

fn residuals(p: &Point3<f64>, obs: &[Observation<'_>]) -> Option<Vec<f64>> {
    let mut r = Vec::with_capacity(obs.len() * 2);
    for o in obs {
        let px = o.camera.project(p)?;
        r.push(px.x - o.pixel.x);
        r.push(px.y - o.pixel.y);
    }
    Some(r)
}

fn refine(mut p: Point3<f64>, obs: &[Observation<'_>]) -> Point3<f64> {
    let mut err = reprojection_error(&p, obs);
    for _ in 0..10 {
        let Some(r0) = residuals(&p, obs) else { break };
        let h = 1e-7 * (1.0 + p.coords.norm());
        // Jacobian of the residuals by forward differences, one column per coordinate.
        let mut jac = DMatrix::<f64>::zeros(r0.len(), 3);
        for a in 0..3 {
            let mut q = p;
            q[a] += h;
            let Some(r1) = residuals(&q, obs) else {
                return p;
            };
            for (i, (x, y)) in r1.iter().zip(&r0).enumerate() {
                jac[(i, a)] = (x - y) / h;
            }
        }
        let r = nalgebra::DVector::from_column_slice(&r0);
        let jtj: Matrix3<f64> = (jac.transpose() * &jac)
            .fixed_view::<3, 3>(0, 0)
            .into_owned();
        let jtr: Vector3<f64> = (jac.transpose() * r).fixed_rows::<3>(0).into_owned();
        let Some(inv) = (jtj + Matrix3::identity() * 1e-12).try_inverse() else {
            break;
        };
        let cand = p - inv * jtr;
        let e = reprojection_error(&cand, obs);
        if e.partial_cmp(&err) != Some(std::cmp::Ordering::Less) {
            break;
        }
        let converged = err - e < 1e-12;
        p = cand;
        err = e;
        if converged {
            break;
        }
    }
    p
}

/// Triangulates one point from two or more views.
///
/// Errors: fewer than two views, NaN input, non-positive weights, a degenerate geometry
/// (rays from one centre, the point at infinity) or a solution behind a camera.
pub fn triangulate(obs: &[Observation<'_>], opts: TriangulateOptions) -> Result<Triangulated> {
    if obs.len() < 2 {
        return Err(GeometryError::TooFewViews(obs.len()));
    }
    let mut a = DMatrix::<f64>::zeros(obs.len() * 2, 4);
    for (i, o) in obs.iter().enumerate() {
        if !(o.weight.is_finite() && o.weight > 0.0) {
            return Err(GeometryError::Config(format!(
                "observation weight must be finite and > 0, got {}",
                o.weight
            )));
        }
        let xn = o.camera.undistort_to_normalized(o.pixel)?;
        let p = o.camera.extrinsic_matrix();
        let w = if opts.weighted { o.weight } else { 1.0 };
        for c in 0..4 {
            a[(2 * i, c)] = w * (xn.x * p[(2, c)] - p[(0, c)]);
            a[(2 * i + 1, c)] = w * (xn.y * p[(2, c)] - p[(1, c)]);
        }
    }
    let svd = a.svd(false, true);
    let Some(v_t) = svd.v_t else {
        return Err(GeometryError::Degenerate("SVD did not converge".into()));
    };
    let sv = &svd.singular_values;
    let mut order: Vec<usize> = (0..sv.len()).collect();
    order.sort_by(|&x, &y| sv[x].total_cmp(&sv[y]));
    let (imin, imin2) = (order[0], order[1]);
    // Two (near) zero singular values: the views do not pin the point down.
    if sv[imin2] <= 1e-10 * sv[order[order.len() - 1]].max(1e-300) {
        return Err(GeometryError::Degenerate(
            "the rays do not determine a point (same camera centre or a single direction)".into(),
        ));
    }
    let x = v_t.row(imin);
    if x[3].abs() < 1e-12 * x.iter().map(|v| v.abs()).fold(0.0, f64::max) {
        return Err(GeometryError::Degenerate(
            "the point is at infinity (parallel rays)".into(),
        ));
    }
    let mut p = Point3::new(x[0] / x[3], x[1] / x[3], x[2] / x[3]);
    if !p.coords.iter().all(|v| v.is_finite()) {
        return Err(GeometryError::Degenerate("non-finite solution".into()));
    }
    for o in obs {
        let depth = (o.camera.camera_from_base() * p).z;
        if depth <= 0.0 {
            return Err(GeometryError::Degenerate(format!(
                "the solution lies behind camera {} (depth {depth:.3} m)",
                o.camera.id
            )));
        }
    }
    if opts.refine {
        p = refine(p, obs);
    }
    Ok(Triangulated {
        point: p,
        reprojection_error_px: reprojection_error(&p, obs),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn looking_at(eye: Point3<f64>, target: Point3<f64>, dist: &[f64], id: &str) -> PinholeCamera {
        PinholeCamera::new(
            id,
            640,
            480,
            Matrix3::new(615.0, 0.0, 320.0, 0.0, 612.0, 240.0, 0.0, 0.0, 1.0),
            dist,
            crate::base_from_camera_looking_at(eye, target, Vector3::z()),
        )
        .unwrap()
    }

    fn rig() -> Vec<PinholeCamera> {
        let target = Point3::new(0.45, 0.0, 0.1);
        vec![
            looking_at(
                Point3::new(0.45, -0.7, 0.55),
                target,
                &[0.1, -0.2, 0.001, 0.0005, 0.05],
                "camera_1",
            ),
            looking_at(
                Point3::new(1.1, 0.35, 0.5),
                target,
                &[-0.05, 0.02, 0.0, 0.0],
                "camera_2",
            ),
        ]
    }

    fn noise(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed | 1;
        move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        /// Random points in the workspace, projected with uniform pixel noise of amplitude
        /// `sigma`, triangulate back within a bound proportional to the noise.
        #[test]
        fn noisy_projections_triangulate_within_a_noise_scaled_bound(
            x in 0.25f64..0.7, y in -0.3f64..0.3, z in 0.0f64..0.4,
            sigma in 0.0f64..2.0, seed in any::<u64>(),
        ) {
            let cams = rig();
            let truth = Point3::new(x, y, z);
            let mut n = noise(seed);
            let obs: Vec<_> = cams.iter().map(|c| {
                let px = c.project(&truth).unwrap();
                Observation { camera: c, pixel: Point2::new(px.x + sigma * n(), px.y + sigma * n()), weight: 1.0 }
            }).collect();
            let t = triangulate(&obs, TriangulateOptions::default()).unwrap();
            // ~1 px at ~0.8 m with f ~ 600 px is ~1.3 mm per camera; allow 5 mm per px + 1e-9.
            let bound = 5e-3 * sigma + 1e-9;
            prop_assert!((t.point - truth).norm() <= bound, "err {} > {bound}", (t.point - truth).norm());
            prop_assert!(t.reprojection_error_px <= 2.0 * sigma + 1e-6);
        }
    }

    #[test]
    fn exact_projections_triangulate_exactly_without_refinement() {
        let cams = rig();
        let truth = Point3::new(0.5, 0.1, 0.2);
        let obs: Vec<_> = cams
            .iter()
            .map(|c| Observation {
                camera: c,
                pixel: c.project(&truth).unwrap(),
                weight: 1.0,
            })
            .collect();
        let t = triangulate(
            &obs,
            TriangulateOptions {
                refine: false,
                weighted: false,
            },
        )
        .unwrap();
        assert!((t.point - truth).norm() < 1e-9);
    }

    #[test]
    fn one_view_is_an_error() {
        let cams = rig();
        let obs = [Observation {
            camera: &cams[0],
            pixel: Point2::new(320.0, 240.0),
            weight: 1.0,
        }];
        assert!(matches!(
            triangulate(&obs, Default::default()),
            Err(GeometryError::TooFewViews(1))
        ));
    }

    #[test]
    fn the_same_camera_twice_is_degenerate() {
        let cams = rig();
        let o = Observation {
            camera: &cams[0],
            pixel: Point2::new(300.0, 200.0),
            weight: 1.0,
        };
        assert!(matches!(
            triangulate(&[o, o], Default::default()),
            Err(GeometryError::Degenerate(_))
        ));
    }

    #[test]
    fn nan_pixels_and_bad_weights_are_errors() {
        let cams = rig();
        let good = Observation {
            camera: &cams[1],
            pixel: Point2::new(300.0, 200.0),
            weight: 1.0,
        };
        let nan = Observation {
            camera: &cams[0],
            pixel: Point2::new(f64::NAN, 200.0),
            weight: 1.0,
        };
        assert!(matches!(
            triangulate(&[nan, good], Default::default()),
            Err(GeometryError::NonFinite(_))
        ));
        let zero = Observation {
            weight: 0.0,
            ..good
        };
        assert!(triangulate(&[zero, good], Default::default()).is_err());
    }
}
