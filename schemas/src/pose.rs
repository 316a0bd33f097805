//! End-effector poses and full robot state.
//!
//! Conventions: right-handed frames; a pose `base_from_ee` maps points in the end-effector frame
//! to the base frame (`p_base = base_from_ee * p_ee`). Quaternions are Hamilton, stored as
//! `qw, qx, qy, qz` (scalar first), unit norm (re-normalised on decode when within 1e-3 of 1,
//! rejected otherwise). Positions in metres.
//!
//! [`EePose`] payload: struct, one row: `x_m, y_m, z_m, qw, qx, qy, qz` (Float64). Keys:
//! header (`frame_id` = parent, `base`), `child_frame_id` (`ee`).
//!
//! [`RobotState`] payload: struct, one row: the pose columns, `gripper_closed` (Boolean),
//! `gripper_width_m` (Float64, opening of the fingers, continuous), `force` (Float64 in `unit`),
//! `keypoints_m` (List<Float64>, 3N values: the N robot keypoints x, y, z in the header frame).

use arrow::array::{Array, ArrayRef};
use arrow::datatypes::{DataType, Field, Fields};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion};

use crate::columns::{
    Columns, bool_col, build_struct, f64_col, field, list_f64_col, list_f64_type,
};
use crate::force::{ForceUnit, parse_unit};
use crate::meta::{MetaReader, MetaValue, header_meta, keys};
use crate::{ArrowMessage, Header, Meta, Result, SchemaError};

const POSE_COLS: [&str; 7] = ["x_m", "y_m", "z_m", "qw", "qx", "qy", "qz"];

fn pose_fields() -> Vec<Field> {
    POSE_COLS
        .iter()
        .map(|n| field(n, DataType::Float64))
        .collect()
}

fn pose_columns(pose: &Isometry3<f64>) -> Vec<ArrayRef> {
    let t = pose.translation.vector;
    let q = pose.rotation.quaternion();
    [t.x, t.y, t.z, q.w, q.i, q.j, q.k]
        .into_iter()
        .map(|v| f64_col([v]))
        .collect()
}

fn check_pose(kind: &'static str, pose: &Isometry3<f64>) -> Result<()> {
    let t = pose.translation.vector;
    let q = pose.rotation.quaternion();
    for (name, v) in POSE_COLS.iter().zip([t.x, t.y, t.z, q.w, q.i, q.j, q.k]) {
        if !v.is_finite() {
            return Err(SchemaError::BadValue {
                kind,
                field: name,
                row: 0,
                reason: format!("must be finite, got {v}"),
            });
        }
    }
    Ok(())
}

fn read_pose(kind: &'static str, c: &Columns<'_>) -> Result<Isometry3<f64>> {
    let mut v = [0.0; 7];
    for (slot, name) in v.iter_mut().zip(POSE_COLS) {
        *slot = c.finite_f64(name)?[0];
    }
    let q = Quaternion::new(v[3], v[4], v[5], v[6]);
    let norm = q.norm();
    if (norm - 1.0).abs() > 1e-3 {
        return Err(SchemaError::BadValue {
            kind,
            field: "qw",
            row: 0,
            reason: format!("quaternion (w, x, y, z) must have unit norm, got norm {norm}"),
        });
    }
    Ok(Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}

/// An end-effector pose.
#[derive(Debug, Clone, PartialEq)]
pub struct EePose {
    /// Stamp; `frame_id` is the parent frame (`base`).
    pub header: Header,
    /// Child frame (`ee`).
    pub child_frame_id: String,
    /// The pose: maps end-effector points into the parent frame.
    pub base_from_ee: Isometry3<f64>,
}

fn ee_fields() -> Fields {
    Fields::from(pose_fields())
}

impl ArrowMessage for EePose {
    const KIND: &'static str = "ee_pose";

    fn data_type() -> DataType {
        DataType::Struct(ee_fields())
    }

    fn to_arrow(&self) -> Result<(ArrayRef, Meta)> {
        check_pose(Self::KIND, &self.base_from_ee)?;
        let arr = build_struct(Self::KIND, ee_fields(), pose_columns(&self.base_from_ee))?;
        let mut meta = header_meta(Self::KIND, &self.header);
        meta.insert(
            keys::CHILD_FRAME_ID.into(),
            MetaValue::Str(self.child_frame_id.clone()),
        );
        Ok((arr, meta))
    }

    fn from_arrow(array: &dyn Array, meta: &Meta) -> Result<Self> {
        let r = MetaReader::new(Self::KIND, meta)?;
        let c = Columns::new(Self::KIND, array, &ee_fields())?;
        c.expect_rows(1)?;
        Ok(Self {
            header: r.header()?,
            child_frame_id: r.opt_str(keys::CHILD_FRAME_ID)?.unwrap_or("ee").to_owned(),
            base_from_ee: read_pose(Self::KIND, &c)?,
        })
    }
}

/// Robot (or retargeted human) state at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotState {
    /// Stamp; `frame_id` is the frame of pose and keypoints (`base`).
    pub header: Header,
    /// End-effector pose.
    pub base_from_ee: Isometry3<f64>,
    /// Binary gripper state (true = closed).
    pub gripper_closed: bool,
    /// Continuous gripper opening in metres.
    pub gripper_width_m: f64,
    /// Contact force in `force_unit`.
    pub force: f64,
    /// Unit of `force`.
    pub force_unit: ForceUnit,
    /// Robot keypoints in the header frame.
    pub keypoints: Vec<Point3<f64>>,
}

fn state_fields() -> Fields {
    let mut f = pose_fields();
    f.push(field("gripper_closed", DataType::Boolean));
    f.push(field("gripper_width_m", DataType::Float64));
    f.push(field("force", DataType::Float64));
    f.push(field("keypoints_m", list_f64_type()));
    Fields::from(f)
}

impl ArrowMessage for RobotState {
    const KIND: &'static str = "robot_state";

    fn data_type() -> DataType {
        DataType::Struct(state_fields())
    }

    fn to_arrow(&self) -> Result<(ArrayRef, Meta)> {
        check_pose(Self::KIND, &self.base_from_ee)?;
        let flat: Vec<f64> = self
            .keypoints
            .iter()
            .flat_map(|p| [p.x, p.y, p.z])
            .collect();
        for (name, v) in [
            ("gripper_width_m", self.gripper_width_m),
            ("force", self.force),
        ]
        .into_iter()
        .chain(flat.iter().map(|v| ("keypoints_m", *v)))
        {
            if !v.is_finite() {
                return Err(SchemaError::BadValue {
                    kind: Self::KIND,
                    field: name,
                    row: 0,
                    reason: format!("must be finite, got {v}"),
                });
            }
        }
        let mut cols = pose_columns(&self.base_from_ee);
        cols.push(bool_col([self.gripper_closed]));
        cols.push(f64_col([self.gripper_width_m]));
        cols.push(f64_col([self.force]));
        cols.push(list_f64_col(Self::KIND, &[flat])?);
        let arr = build_struct(Self::KIND, state_fields(), cols)?;
        let mut meta = header_meta(Self::KIND, &self.header);
        meta.insert(
            keys::UNIT.into(),
            MetaValue::Str(self.force_unit.as_str().into()),
        );
        Ok((arr, meta))
    }

    fn from_arrow(array: &dyn Array, meta: &Meta) -> Result<Self> {
        let r = MetaReader::new(Self::KIND, meta)?;
        let c = Columns::new(Self::KIND, array, &state_fields())?;
        c.expect_rows(1)?;
        let flat = c.list_f64("keypoints_m")?.remove(0);
        if flat.len() % 3 != 0 {
            return Err(SchemaError::WrongShape {
                kind: Self::KIND,
                field: "keypoints_m",
                expected: "a multiple of 3 values (x, y, z per keypoint)".into(),
                actual: flat.len(),
            });
        }
        c.check_finite("keypoints_m", flat.iter().copied())?;
        Ok(Self {
            header: r.header()?,
            base_from_ee: read_pose(Self::KIND, &c)?,
            gripper_closed: c.bool("gripper_closed")?[0],
            gripper_width_m: c.finite_f64("gripper_width_m")?[0],
            force: c.finite_f64("force")?[0],
            force_unit: parse_unit(&r)?,
            keypoints: flat
                .chunks(3)
                .map(|p| Point3::new(p[0], p[1], p[2]))
                .collect(),
        })
    }
}
