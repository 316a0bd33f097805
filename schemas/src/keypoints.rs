//! 2D keypoints in one camera image, and 3D points in a named frame.
//!
//! [`Keypoints2d`] payload: struct array, one row per keypoint, fields `u_px`, `v_px` (Float64,
//! pixel coordinates, origin at the top-left pixel's top-left corner, u right, v down),
//! `confidence` (Float32 in [0, 1]), `visible` (Boolean), `interpolated` (Boolean: filled by
//! gap filling, not observed). Keys: header (`frame_id` = camera id), `point_set`, `width`,
//! `height` (of the image the points refer to).
//!
//! [`Points3d`] payload: struct array, one row per point, fields `x_m`, `y_m`, `z_m` (Float64,
//! metres in the header's `frame_id`, e.g. `base`), `valid` (Boolean: false when fewer than two
//! views saw the point; coordinates are then NaN), `reprojection_error_px` (nullable Float64).

use arrow::array::{Array, ArrayRef};
use arrow::datatypes::{DataType, Field, Fields};
use nalgebra::Point3;

use crate::columns::{Columns, bool_col, build_struct, f32_col, f64_col, field, opt_f64_col};
use crate::meta::{MetaReader, MetaValue, header_meta, keys};
use crate::{ArrowMessage, Header, Meta, Result, SchemaError};

/// One 2D keypoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keypoint2d {
    /// Column coordinate in pixels.
    pub u_px: f64,
    /// Row coordinate in pixels.
    pub v_px: f64,
    /// Detector confidence in [0, 1].
    pub confidence: f32,
    /// Whether the point is considered visible/detected.
    pub visible: bool,
    /// Filled in by interpolation rather than observed.
    pub interpolated: bool,
}

impl Keypoint2d {
    /// A point not seen: NaN coordinates, confidence 0, not visible, not interpolated.
    pub const MISSING: Self = Self {
        u_px: f64::NAN,
        v_px: f64::NAN,
        confidence: 0.0,
        visible: false,
        interpolated: false,
    };
}

/// Keypoints detected in one image.
#[derive(Debug, Clone, PartialEq)]
pub struct Keypoints2d {
    /// Stamp of the image, camera id in `frame_id`.
    pub header: Header,
    /// Name of the keypoint set (`mediapipe21`, `ftf9`, `scene`).
    pub point_set: String,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// The points, in the set's order.
    pub points: Vec<Keypoint2d>,
}

fn fields_2d() -> Fields {
    Fields::from(vec![
        field("u_px", DataType::Float64),
        field("v_px", DataType::Float64),
        field("confidence", DataType::Float32),
        field("visible", DataType::Boolean),
        field("interpolated", DataType::Boolean),
    ])
}

impl ArrowMessage for Keypoints2d {
    const KIND: &'static str = "keypoints_2d";

    fn data_type() -> DataType {
        DataType::Struct(fields_2d())
    }

    fn to_arrow(&self) -> Result<(ArrayRef, Meta)> {
        let p = &self.points;
        for (row, k) in p.iter().enumerate() {
            if k.visible && !(k.u_px.is_finite() && k.v_px.is_finite()) {
                return Err(SchemaError::BadValue {
                    kind: Self::KIND,
                    field: "u_px",
                    row,
                    reason: "a visible keypoint must have finite coordinates".into(),
                });
            }
        }
        let arr = build_struct(
            Self::KIND,
            fields_2d(),
            vec![
                f64_col(p.iter().map(|k| k.u_px)),
                f64_col(p.iter().map(|k| k.v_px)),
                f32_col(p.iter().map(|k| k.confidence)),
                bool_col(p.iter().map(|k| k.visible)),
                bool_col(p.iter().map(|k| k.interpolated)),
            ],
        )?;
        let mut meta = header_meta(Self::KIND, &self.header);
        meta.insert(
            keys::POINT_SET.into(),
            MetaValue::Str(self.point_set.clone()),
        );
        meta.insert(keys::WIDTH.into(), MetaValue::Int(self.width.into()));
        meta.insert(keys::HEIGHT.into(), MetaValue::Int(self.height.into()));
        Ok((arr, meta))
    }

    fn from_arrow(array: &dyn Array, meta: &Meta) -> Result<Self> {
        let r = MetaReader::new(Self::KIND, meta)?;
        let c = Columns::new(Self::KIND, array, &fields_2d())?;
        let (u, v, conf, vis, interp) = (
            c.f64("u_px")?,
            c.f64("v_px")?,
            c.f32("confidence")?,
            c.bool("visible")?,
            c.bool("interpolated")?,
        );
        let points: Vec<Keypoint2d> = (0..c.len())
            .map(|i| Keypoint2d {
                u_px: u[i],
                v_px: v[i],
                confidence: conf[i],
                visible: vis[i],
                interpolated: interp[i],
            })
            .collect();
        c.check_finite(
            "u_px",
            points
                .iter()
                .map(|k| if k.visible { k.u_px + k.v_px } else { 0.0 }),
        )?;
        Ok(Self {
            header: r.header()?,
            point_set: r.str(keys::POINT_SET)?.to_owned(),
            width: r.u32(keys::WIDTH)?,
            height: r.u32(keys::HEIGHT)?,
            points,
        })
    }
}

/// One 3D point with its quality.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point3dObs {
    /// Position in metres in the message frame (NaN when not `valid`).
    pub position_m: Point3<f64>,
    /// False when the point could not be measured (seen by fewer than two views).
    pub valid: bool,
    /// Mean reprojection error over the views that saw it, pixels.
    pub reprojection_error_px: Option<f64>,
}

/// A set of 3D points in a named frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Points3d {
    /// Stamp, frame of the coordinates in `frame_id`.
    pub header: Header,
    /// Name of the point set (`mediapipe21`, `ftf9`, `scene`, `robot`).
    pub point_set: String,
    /// The points.
    pub points: Vec<Point3dObs>,
}

fn fields_3d() -> Fields {
    Fields::from(vec![
        field("x_m", DataType::Float64),
        field("y_m", DataType::Float64),
        field("z_m", DataType::Float64),
        field("valid", DataType::Boolean),
        Field::new("reprojection_error_px", DataType::Float64, true),
    ])
}

impl ArrowMessage for Points3d {
    const KIND: &'static str = "points_3d";

    fn data_type() -> DataType {
        DataType::Struct(fields_3d())
    }

    fn to_arrow(&self) -> Result<(ArrayRef, Meta)> {
        let p = &self.points;
        for (row, q) in p.iter().enumerate() {
            if q.valid && !q.position_m.coords.iter().all(|x| x.is_finite()) {
                return Err(SchemaError::BadValue {
                    kind: Self::KIND,
                    field: "x_m",
                    row,
                    reason: "a valid point must have finite coordinates".into(),
                });
            }
        }
        let arr = build_struct(
            Self::KIND,
            fields_3d(),
            vec![
                f64_col(p.iter().map(|q| q.position_m.x)),
                f64_col(p.iter().map(|q| q.position_m.y)),
                f64_col(p.iter().map(|q| q.position_m.z)),
                bool_col(p.iter().map(|q| q.valid)),
                opt_f64_col(p.iter().map(|q| q.reprojection_error_px)),
            ],
        )?;
        let mut meta = header_meta(Self::KIND, &self.header);
        meta.insert(
            keys::POINT_SET.into(),
            MetaValue::Str(self.point_set.clone()),
        );
        Ok((arr, meta))
    }

    fn from_arrow(array: &dyn Array, meta: &Meta) -> Result<Self> {
        let r = MetaReader::new(Self::KIND, meta)?;
        let c = Columns::new(Self::KIND, array, &fields_3d())?;
        let (x, y, z, valid, err) = (
            c.f64("x_m")?,
            c.f64("y_m")?,
            c.f64("z_m")?,
            c.bool("valid")?,
            c.opt_f64("reprojection_error_px")?,
        );
        let points: Vec<Point3dObs> = (0..c.len())
            .map(|i| Point3dObs {
                position_m: Point3::new(x[i], y[i], z[i]),
                valid: valid[i],
                reprojection_error_px: err[i],
            })
            .collect();
        c.check_finite(
            "x_m",
            points.iter().map(|q| {
                if q.valid {
                    q.position_m.coords.sum()
                } else {
                    0.0
                }
            }),
        )?;
        Ok(Self {
            header: r.header()?,
            point_set: r.str(keys::POINT_SET)?.to_owned(),
            points,
        })
    }
}
