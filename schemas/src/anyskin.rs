//! Raw AnySkin frames: N magnetometers, each (temperature, bx, by, bz).
//!
//! Payload: struct array, one row per magnetometer, in the board's order (index 0 is the centre
//! magnetometer in the authors' ordering). Fields: `temperature_c` (Float32, degrees Celsius),
//! `bx`, `by`, `bz` (Float32, the board's raw magnetometer units, stated by the `unit` key,
//! default `raw`). Header `frame_id` names the sensor (`glove`, `robot_finger`).

use arrow::array::{Array, ArrayRef};
use arrow::datatypes::{DataType, Fields};

use crate::columns::{Columns, build_struct, f32_col, field};
use crate::meta::{MetaReader, MetaValue, header_meta, keys};
use crate::{ArrowMessage, Header, Meta, Result, SchemaError};

/// One magnetometer reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Magnetometer {
    /// Chip temperature in degrees Celsius.
    pub temperature_c: f32,
    /// Field along the chip's x axis (raw units).
    pub bx: f32,
    /// Field along y (raw units).
    pub by: f32,
    /// Field along z (raw units).
    pub bz: f32,
}

/// One AnySkin frame.
#[derive(Debug, Clone, PartialEq)]
pub struct AnySkinFrame {
    /// Host monotonic stamp of the frame's arrival, sensor id in `frame_id`.
    pub header: Header,
    /// Readings, one per magnetometer.
    pub magnetometers: Vec<Magnetometer>,
    /// Unit of `bx/by/bz` (`raw` unless the board says otherwise).
    pub unit: String,
}

fn fields() -> Fields {
    Fields::from(vec![
        field("temperature_c", DataType::Float32),
        field("bx", DataType::Float32),
        field("by", DataType::Float32),
        field("bz", DataType::Float32),
    ])
}

impl ArrowMessage for AnySkinFrame {
    const KIND: &'static str = "anyskin_frame";

    fn data_type() -> DataType {
        DataType::Struct(fields())
    }

    fn to_arrow(&self) -> Result<(ArrayRef, Meta)> {
        if self.magnetometers.is_empty() {
            return Err(SchemaError::WrongShape {
                kind: Self::KIND,
                field: "rows",
                expected: "at least one magnetometer".into(),
                actual: 0,
            });
        }
        let m = &self.magnetometers;
        let arr = build_struct(
            Self::KIND,
            fields(),
            vec![
                f32_col(m.iter().map(|m| m.temperature_c)),
                f32_col(m.iter().map(|m| m.bx)),
                f32_col(m.iter().map(|m| m.by)),
                f32_col(m.iter().map(|m| m.bz)),
            ],
        )?;
        let mut meta = header_meta(Self::KIND, &self.header);
        meta.insert(keys::UNIT.into(), MetaValue::Str(self.unit.clone()));
        Ok((arr, meta))
    }

    fn from_arrow(array: &dyn Array, meta: &Meta) -> Result<Self> {
        let r = MetaReader::new(Self::KIND, meta)?;
        let c = Columns::new(Self::KIND, array, &fields())?;
        if c.len() == 0 {
            return Err(SchemaError::WrongShape {
                kind: Self::KIND,
                field: "rows",
                expected: "at least one magnetometer".into(),
                actual: 0,
            });
        }
        let (t, x, y, z) = (
            c.f32("temperature_c")?,
            c.f32("bx")?,
            c.f32("by")?,
            c.f32("bz")?,
        );
        let magnetometers = (0..c.len())
            .map(|i| Magnetometer {
                temperature_c: t[i],
                bx: x[i],
                by: y[i],
                bz: z[i],
            })
            .collect();
        Ok(Self {
            header: r.header()?,
            magnetometers,
            unit: r.opt_str(keys::UNIT)?.unwrap_or("raw").to_owned(),
        })
    }
}
