//! Scalar contact force samples.
//!
//! Payload: struct array with one row, field `force` (Float64). The `unit` key says what it is:
//! `N` after a sensor-norm -> newton calibration, `raw_norm` for the baseline-subtracted L2 norm
//! of the AnySkin magnetometer. Non-finite values are rejected: a NaN force must never reach a
//! gripper.

use arrow::array::{Array, ArrayRef};
use arrow::datatypes::{DataType, Fields};

use crate::columns::{Columns, build_struct, f64_col, field};
use crate::meta::{MetaReader, MetaValue, header_meta, keys};
use crate::{ArrowMessage, Header, Meta, Result, SchemaError};

/// Unit of a force value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ForceUnit {
    /// Newtons (calibrated).
    Newton,
    /// Baseline-subtracted magnetometer norm (uncalibrated sensor units).
    RawNorm,
}

impl ForceUnit {
    /// The metadata string.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Newton => "N",
            Self::RawNorm => "raw_norm",
        }
    }

    /// Parses the metadata string.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "N" => Some(Self::Newton),
            "raw_norm" => Some(Self::RawNorm),
            _ => None,
        }
    }
}

/// One force sample.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceSample {
    /// Capture stamp (of the sensor frame the value came from); sensor id in `frame_id`.
    pub header: Header,
    /// The force value, in `unit`.
    pub force: f64,
    /// Unit of `force`.
    pub unit: ForceUnit,
}

fn fields() -> Fields {
    Fields::from(vec![field("force", DataType::Float64)])
}

pub(crate) fn parse_unit(r: &MetaReader<'_>) -> Result<ForceUnit> {
    let u = r.str(keys::UNIT)?;
    ForceUnit::parse(u).ok_or_else(|| {
        r.bad(
            keys::UNIT,
            format!("unknown unit `{u}` (expected N or raw_norm)"),
        )
    })
}

impl ArrowMessage for ForceSample {
    const KIND: &'static str = "force";

    fn data_type() -> DataType {
        DataType::Struct(fields())
    }

    fn to_arrow(&self) -> Result<(ArrayRef, Meta)> {
        if !self.force.is_finite() {
            return Err(SchemaError::BadValue {
                kind: Self::KIND,
                field: "force",
                row: 0,
                reason: format!("must be finite, got {}", self.force),
            });
        }
        let arr = build_struct(Self::KIND, fields(), vec![f64_col([self.force])])?;
        let mut meta = header_meta(Self::KIND, &self.header);
        meta.insert(keys::UNIT.into(), MetaValue::Str(self.unit.as_str().into()));
        Ok((arr, meta))
    }

    fn from_arrow(array: &dyn Array, meta: &Meta) -> Result<Self> {
        let r = MetaReader::new(Self::KIND, meta)?;
        let c = Columns::new(Self::KIND, array, &fields())?;
        c.expect_rows(1)?;
        Ok(Self {
            header: r.header()?,
            force: c.finite_f64("force")?[0],
            unit: parse_unit(&r)?,
        })
    }
}
