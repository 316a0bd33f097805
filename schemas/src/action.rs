//! Policy action chunks.
//!
//! Payload: struct array, one row per future step (row 0 = the step right after the
//! observation), fields `robot_points_m` (List<Float64>, 3P values: the P robot keypoints x, y, z
//! in the header frame), `gripper` (Float64, the policy's gripper value; the hysteresis that
//! turns it into open/closed lives in the policy operator), `force` (Float64 in `unit`). This is
//! the single chunk layout used everywhere: step-major, then point, then xyz.
//! Keys: header (`frame_id` = `base`, `stamp_ns` = stamp of the newest observation used),
//! `unit`.

use arrow::array::{Array, ArrayRef};
use arrow::datatypes::{DataType, Fields};
use nalgebra::Point3;

use crate::columns::{Columns, build_struct, f64_col, field, list_f64_col, list_f64_type};
use crate::force::{ForceUnit, parse_unit};
use crate::meta::{MetaReader, MetaValue, header_meta, keys};
use crate::{ArrowMessage, Header, Meta, Result, SchemaError};

/// One predicted future step.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionStep {
    /// Predicted robot keypoints.
    pub robot_points: Vec<Point3<f64>>,
    /// Predicted gripper value.
    pub gripper: f64,
    /// Predicted force.
    pub force: f64,
}

/// A chunk of predicted steps.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionChunk {
    /// Stamp of the observation; frame of the points.
    pub header: Header,
    /// Unit of the force predictions.
    pub force_unit: ForceUnit,
    /// The steps, nearest first. All steps have the same number of points.
    pub steps: Vec<ActionStep>,
}

fn fields() -> Fields {
    Fields::from(vec![
        field("robot_points_m", list_f64_type()),
        field("gripper", DataType::Float64),
        field("force", DataType::Float64),
    ])
}

impl ArrowMessage for ActionChunk {
    const KIND: &'static str = "action_chunk";

    fn data_type() -> DataType {
        DataType::Struct(fields())
    }

    fn to_arrow(&self) -> Result<(ArrayRef, Meta)> {
        let n = self.steps.first().map_or(0, |s| s.robot_points.len());
        let mut flat = Vec::with_capacity(self.steps.len());
        for (row, s) in self.steps.iter().enumerate() {
            if s.robot_points.len() != n {
                return Err(SchemaError::WrongShape {
                    kind: Self::KIND,
                    field: "robot_points_m",
                    expected: format!("{n} points in every step (as step 0)"),
                    actual: s.robot_points.len(),
                });
            }
            let pts: Vec<f64> = s
                .robot_points
                .iter()
                .flat_map(|p| [p.x, p.y, p.z])
                .collect();
            if let Some(bad) = pts
                .iter()
                .chain([&s.gripper, &s.force])
                .find(|v| !v.is_finite())
            {
                return Err(SchemaError::BadValue {
                    kind: Self::KIND,
                    field: "robot_points_m",
                    row,
                    reason: format!("every value must be finite, got {bad}"),
                });
            }
            flat.push(pts);
        }
        let arr = build_struct(
            Self::KIND,
            fields(),
            vec![
                list_f64_col(Self::KIND, &flat)?,
                f64_col(self.steps.iter().map(|s| s.gripper)),
                f64_col(self.steps.iter().map(|s| s.force)),
            ],
        )?;
        let mut meta = header_meta(Self::KIND, &self.header);
        meta.insert(
            keys::UNIT.into(),
            MetaValue::Str(self.force_unit.as_str().into()),
        );
        Ok((arr, meta))
    }

    fn from_arrow(array: &dyn Array, meta: &Meta) -> Result<Self> {
        let r = MetaReader::new(Self::KIND, meta)?;
        let c = Columns::new(Self::KIND, array, &fields())?;
        let pts = c.list_f64("robot_points_m")?;
        let gripper = c.finite_f64("gripper")?;
        let force = c.finite_f64("force")?;
        let n = pts.first().map_or(0, Vec::len);
        let mut steps = Vec::with_capacity(pts.len());
        for (row, p) in pts.into_iter().enumerate() {
            if p.len() != n || n % 3 != 0 {
                return Err(SchemaError::WrongShape {
                    kind: Self::KIND,
                    field: "robot_points_m",
                    expected: format!("3P values in every step (step 0 has {n})"),
                    actual: p.len(),
                });
            }
            c.check_finite("robot_points_m", p.iter().copied())?;
            steps.push(ActionStep {
                robot_points: p.chunks(3).map(|q| Point3::new(q[0], q[1], q[2])).collect(),
                gripper: gripper[row],
                force: force[row],
            });
        }
        Ok(Self {
            header: r.header()?,
            force_unit: parse_unit(&r)?,
            steps,
        })
    }
}
