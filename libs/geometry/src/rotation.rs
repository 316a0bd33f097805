//! Rotations and rigid fits.
//!
//! * [`kabsch`]: the rotation `R` minimising `sum |R (a_i - a_bar) - (b_i - b_bar)|^2`, via SVD
//!   with the reflection fix (det = +1).
//! * [`rigid_fit`]: the rigid transform `b_from_a` (rotation + translation, no scale) that maps
//!   points `a_i` onto `b_i` (Kabsch/Umeyama without scale).
//! * Conversions: rotation matrix <-> quaternion (nalgebra), rotation vector (axis * angle,
//!   radians), and the continuous 6D representation of Zhou et al. (2019): the first two
//!   columns of the rotation matrix, `[r11 r21 r31 r12 r22 r32]`, decoded by Gram-Schmidt.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::{GeometryError, Result};

fn centroid(points: &[Point3<f64>]) -> Point3<f64> {
    let sum = points
        .iter()
        .fold(Vector3::zeros(), |acc, p| acc + p.coords);
    Point3::from(sum / points.len() as f64)
}

fn check(a: &[Point3<f64>], b: &[Point3<f64>]) -> Result<()> {
    if a.len() != b.len() {
        return Err(GeometryError::SizeMismatch(a.len(), b.len()));
    }
    if a.len() < 3 {
        return Err(GeometryError::DegeneratePoints(format!(
            "{} points; a rotation needs at least 3 non-collinear points",
            a.len()
        )));
    }
    if a.iter()
        .chain(b)
        .any(|p| !p.coords.iter().all(|v| v.is_finite()))
    {
        return Err(GeometryError::NonFinite("rigid-fit point"));
    }
    Ok(())
}

/// Spread of a centred point set along its second principal axis (0 for collinear points).
fn second_spread(points: &[Point3<f64>], c: &Point3<f64>) -> f64 {
    let cov = points.iter().fold(Matrix3::zeros(), |acc, p| {
        let d = p - c;
        acc + d * d.transpose()
    });
    let mut eig: Vec<f64> = cov.symmetric_eigenvalues().iter().copied().collect();
    eig.sort_by(|x, y| y.total_cmp(x));
    eig[1].max(0.0).sqrt()
}

/// Rotation taking the centred set `a` onto the centred set `b`.
///
/// Errors when the sets differ in size, have fewer than 3 points, hold NaN, or are collinear
/// (spread along the second principal axis below 1e-9 of the first), where the rotation about
/// the line is undetermined.
pub fn kabsch(a: &[Point3<f64>], b: &[Point3<f64>]) -> Result<Rotation3<f64>> {
    check(a, b)?;
    let (ca, cb) = (centroid(a), centroid(b));
    for (set, c, name) in [(a, &ca, "source"), (b, &cb, "target")] {
        let scale = set.iter().map(|p| (p - c).norm()).fold(0.0, f64::max);
        if second_spread(set, c) <= 1e-9 * scale.max(1e-12) {
            return Err(GeometryError::DegeneratePoints(format!(
                "the {name} points are collinear (or coincide)"
            )));
        }
    }
    let h = a.iter().zip(b).fold(Matrix3::zeros(), |acc, (p, q)| {
        acc + (p - ca) * (q - cb).transpose()
    });
    let svd = h.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(GeometryError::DegeneratePoints(
            "SVD did not converge".into(),
        ));
    };
    let v = v_t.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let fix = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, if d == 0.0 { 1.0 } else { d }));
    let r = v * fix * u.transpose();
    Ok(Rotation3::from_matrix_unchecked(r))
}

/// The rigid transform `b_from_a` with `b_i ~= b_from_a * a_i` in least squares.
pub fn rigid_fit(a: &[Point3<f64>], b: &[Point3<f64>]) -> Result<Isometry3<f64>> {
    let r = kabsch(a, b)?;
    let (ca, cb) = (centroid(a), centroid(b));
    let t = cb.coords - r * ca.coords;
    Ok(Isometry3::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&r),
    ))
}

/// Rotation vector (axis * angle in radians, angle in [0, pi]) of a rotation.
pub fn to_rotvec(r: &UnitQuaternion<f64>) -> Vector3<f64> {
    r.scaled_axis()
}

/// Rotation from a rotation vector (axis * angle in radians).
pub fn from_rotvec(v: &Vector3<f64>) -> Result<UnitQuaternion<f64>> {
    if !v.iter().all(|x| x.is_finite()) {
        return Err(GeometryError::NonFinite("rotation vector"));
    }
    Ok(UnitQuaternion::from_scaled_axis(*v))
}

/// The 6D representation: the first two columns of the rotation matrix,
/// `[r11, r21, r31, r12, r22, r32]`.
pub fn to_6d(r: &Rotation3<f64>) -> [f64; 6] {
    let m = r.matrix();
    [
        m[(0, 0)],
        m[(1, 0)],
        m[(2, 0)],
        m[(0, 1)],
        m[(1, 1)],
        m[(2, 1)],
    ]
}

/// Decodes a 6D representation by Gram-Schmidt. Errors when the two vectors are (nearly)
/// parallel or zero, or hold NaN.
pub fn from_6d(v: &[f64; 6]) -> Result<Rotation3<f64>> {
    if !v.iter().all(|x| x.is_finite()) {
        return Err(GeometryError::NonFinite("6D rotation"));
    }
    let a1 = Vector3::new(v[0], v[1], v[2]);
    let a2 = Vector3::new(v[3], v[4], v[5]);
    let n1 = a1.norm();
    if n1 < 1e-12 {
        return Err(GeometryError::DegeneratePoints(
            "6D rotation: first column is zero".into(),
        ));
    }
    let b1 = a1 / n1;
    let u2 = a2 - b1 * b1.dot(&a2);
    let n2 = u2.norm();
    if n2 < 1e-9 * a2.norm().max(1e-12) || n2 < 1e-12 {
        return Err(GeometryError::DegeneratePoints(
            "6D rotation: the two columns are parallel".into(),
        ));
    }
    let b2 = u2 / n2;
    let b3 = b1.cross(&b2);
    Ok(Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
        b1, b2, b3,
    ])))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn rot_strategy() -> impl Strategy<Value = UnitQuaternion<f64>> {
        (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)
            .prop_filter("non-zero", |(a, b, c, d)| {
                a * a + b * b + c * c + d * d > 1e-3
            })
            .prop_map(|(w, i, j, k)| {
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, i, j, k))
            })
    }

    fn cloud() -> Vec<Point3<f64>> {
        vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(0.05, 0.01, 0.0),
            Point3::new(0.02, 0.07, 0.01),
            Point3::new(-0.03, 0.02, 0.04),
            Point3::new(0.01, -0.05, 0.02),
        ]
    }

    proptest! {
        #[test]
        fn kabsch_recovers_random_rotations_exactly(q in rot_strategy(), t in prop::array::uniform3(-1.0f64..1.0)) {
            let iso = Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), q);
            let a = cloud();
            let b: Vec<_> = a.iter().map(|p| iso * p).collect();
            let fit = rigid_fit(&a, &b).unwrap();
            prop_assert!(fit.rotation.angle_to(&q) < 1e-9);
            prop_assert!((fit.translation.vector - iso.translation.vector).norm() < 1e-9);
        }

        #[test]
        fn six_d_roundtrips(q in rot_strategy()) {
            let r = q.to_rotation_matrix();
            let back = from_6d(&to_6d(&r)).unwrap();
            prop_assert!((back.matrix() - r.matrix()).abs().max() < 1e-12);
        }

        #[test]
        fn rotvec_roundtrips(q in rot_strategy()) {
            let back = from_rotvec(&to_rotvec(&q)).unwrap();
            prop_assert!(back.angle_to(&q) < 1e-9);
        }

        #[test]
        fn six_d_decodes_any_non_degenerate_pair_to_a_rotation(v in prop::array::uniform6(-2.0f64..2.0)) {
            if let Ok(r) = from_6d(&v) {
                let m = r.matrix();
                prop_assert!((m.transpose() * m - Matrix3::identity()).abs().max() < 1e-9);
                prop_assert!((m.determinant() - 1.0).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn collinear_points_are_an_error_not_a_nan() {
        let a: Vec<_> = (0..5)
            .map(|i| Point3::new(i as f64 * 0.01, 0.0, 0.0))
            .collect();
        assert!(matches!(
            kabsch(&a, &a),
            Err(GeometryError::DegeneratePoints(_))
        ));
        let two = &cloud()[..2];
        assert!(kabsch(two, two).is_err());
        let mut nan = cloud();
        nan[2].x = f64::NAN;
        assert!(matches!(
            kabsch(&nan, &cloud()),
            Err(GeometryError::NonFinite(_))
        ));
        assert!(matches!(
            kabsch(&cloud(), &cloud()[..4]),
            Err(GeometryError::SizeMismatch(5, 4))
        ));
    }

    #[test]
    fn kabsch_never_returns_a_reflection() {
        let a = cloud();
        let mirrored: Vec<_> = a.iter().map(|p| Point3::new(-p.x, p.y, p.z)).collect();
        let r = kabsch(&a, &mirrored).unwrap();
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn parallel_6d_columns_are_refused() {
        assert!(from_6d(&[1.0, 0.0, 0.0, 2.0, 0.0, 0.0]).is_err());
        assert!(from_6d(&[0.0; 6]).is_err());
        assert!(from_6d(&[f64::NAN, 0.0, 0.0, 0.0, 1.0, 0.0]).is_err());
    }
}
