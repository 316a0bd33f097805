//! Camera calibration.
//!
//! Payload: struct, one row: `camera_id` (Utf8), `width`, `height` (UInt32, pixels), `k`
//! (FixedSizeList<Float64, 9>, the 3x3 intrinsic matrix row-major), `dist` (List<Float64>,
//! OpenCV distortion coefficients k1 k2 p1 p2 [k3 ...]: 0, 4, 5, 8, 12 or 14 values),
//! `base_from_camera` (FixedSizeList<Float64, 16>, the 4x4 rigid transform row-major that maps
//! points in the camera's optical frame, x right, y down, z forward, into the robot base frame).
//! Keys: header (`frame_id` = `base`).

use arrow::array::{Array, ArrayRef};
use arrow::datatypes::{DataType, Fields};
use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion};

use crate::columns::{
    Columns, build_struct, field, fixed_f64_col, fixed_f64_type, list_f64_col, list_f64_type,
    u32_col, utf8_col,
};
use crate::meta::{MetaReader, header_meta};
use crate::{ArrowMessage, Header, Meta, Result, SchemaError};

/// Intrinsics, distortion and extrinsics of one camera.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraCalibration {
    /// Stamp of the calibration; `frame_id` = the frame of the extrinsics (`base`).
    pub header: Header,
    /// Camera id (`camera_1`).
    pub camera_id: String,
    /// Image width the intrinsics refer to.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Intrinsic matrix K.
    pub k: Matrix3<f64>,
    /// Distortion coefficients (OpenCV order).
    pub dist: Vec<f64>,
    /// Camera optical frame -> base frame.
    pub base_from_camera: Isometry3<f64>,
}

fn fields() -> Fields {
    Fields::from(vec![
        field("camera_id", DataType::Utf8),
        field("width", DataType::UInt32),
        field("height", DataType::UInt32),
        field("k", fixed_f64_type(9)),
        field("dist", list_f64_type()),
        field("base_from_camera", fixed_f64_type(16)),
    ])
}

fn bad(field: &'static str, reason: String) -> SchemaError {
    SchemaError::BadValue {
        kind: CameraCalibration::KIND,
        field,
        row: 0,
        reason,
    }
}

/// Converts a row-major 4x4 into a rigid transform, refusing non-rigid matrices.
pub fn isometry_from_row_major(m: &[f64]) -> std::result::Result<Isometry3<f64>, String> {
    if m.len() != 16 || m.iter().any(|v| !v.is_finite()) {
        return Err("needs 16 finite values".into());
    }
    let m = Matrix4::from_row_slice(m);
    let r = m.fixed_view::<3, 3>(0, 0).into_owned();
    let ortho = (r.transpose() * r - Matrix3::identity()).abs().max();
    if ortho > 1e-4 || (r.determinant() - 1.0).abs() > 1e-4 {
        return Err(format!(
            "rotation block is not a proper rotation (|R^T R - I| = {ortho:.2e}, det = {:.4})",
            r.determinant()
        ));
    }
    let bottom = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
    if bottom != [0.0, 0.0, 0.0, 1.0] {
        return Err(format!("last row must be 0 0 0 1, got {bottom:?}"));
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Isometry3::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        rot,
    ))
}

/// Row-major 4x4 of a rigid transform.
pub fn isometry_to_row_major(iso: &Isometry3<f64>) -> [f64; 16] {
    let m = iso.to_homogeneous();
    let mut out = [0.0; 16];
    for r in 0..4 {
        for c in 0..4 {
            out[r * 4 + c] = m[(r, c)];
        }
    }
    out
}

impl CameraCalibration {
    fn validate(&self) -> Result<()> {
        if self.width == 0 || self.height == 0 {
            return Err(bad("width", "image size must be non-zero".into()));
        }
        if self.k.iter().any(|v| !v.is_finite()) || self.k[(0, 0)] <= 0.0 || self.k[(1, 1)] <= 0.0 {
            return Err(bad("k", "focal lengths must be finite and positive".into()));
        }
        if !matches!(self.dist.len(), 0 | 4 | 5 | 8 | 12 | 14) {
            return Err(SchemaError::WrongShape {
                kind: Self::KIND,
                field: "dist",
                expected: "0, 4, 5, 8, 12 or 14 coefficients (OpenCV)".into(),
                actual: self.dist.len(),
            });
        }
        if self.dist.iter().any(|v| !v.is_finite()) {
            return Err(bad("dist", "coefficients must be finite".into()));
        }
        Ok(())
    }
}

impl ArrowMessage for CameraCalibration {
    const KIND: &'static str = "camera_calibration";

    fn data_type() -> DataType {
        DataType::Struct(fields())
    }

    fn to_arrow(&self) -> Result<(ArrayRef, Meta)> {
        self.validate()?;
        let k: Vec<f64> = (0..3)
            .flat_map(|r| (0..3).map(move |c| (r, c)))
            .map(|(r, c)| self.k[(r, c)])
            .collect();
        let arr = build_struct(
            Self::KIND,
            fields(),
            vec![
                utf8_col([self.camera_id.as_str()]),
                u32_col([self.width]),
                u32_col([self.height]),
                fixed_f64_col(Self::KIND, 9, &k)?,
                list_f64_col(Self::KIND, std::slice::from_ref(&self.dist))?,
                fixed_f64_col(
                    Self::KIND,
                    16,
                    &isometry_to_row_major(&self.base_from_camera),
                )?,
            ],
        )?;
        Ok((arr, header_meta(Self::KIND, &self.header)))
    }

    fn from_arrow(array: &dyn Array, meta: &Meta) -> Result<Self> {
        let r = MetaReader::new(Self::KIND, meta)?;
        let c = Columns::new(Self::KIND, array, &fields())?;
        c.expect_rows(1)?;
        let k = c.fixed_f64("k", 9)?.remove(0);
        let ext = c.fixed_f64("base_from_camera", 16)?.remove(0);
        let cal = Self {
            header: r.header()?,
            camera_id: c.utf8("camera_id")?.remove(0),
            width: c.u32("width")?[0],
            height: c.u32("height")?[0],
            k: Matrix3::from_row_slice(&k),
            dist: c.list_f64("dist")?.remove(0),
            base_from_camera: isometry_from_row_major(&ext)
                .map_err(|e| bad("base_from_camera", e))?,
        };
        cal.validate()?;
        Ok(cal)
    }
}
