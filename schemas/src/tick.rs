//! A tick of the graph's clock.
//!
//! Payload: a `Null` array of one row (dora's timer ticks are null arrays too); the time is the
//! header's `stamp_ns`. ff-sim sends one per policy period of simulated time (`clock`), so a
//! policy ticks on the simulator's clock instead of a wall-clock timer; ff-policy answers each
//! with a `step` tick once its actions are out (the simulator's lockstep).

use arrow::array::{Array, ArrayRef, NullArray};
use arrow::datatypes::DataType;

use crate::meta::{MetaReader, header_meta};
use crate::{ArrowMessage, Header, Meta, Result, SchemaError};

/// One tick: its time is `header.stamp_ns`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tick {
    /// When (the graph's clock) and whose (`frame_id`: the clock, e.g. `sim`).
    pub header: Header,
}

impl ArrowMessage for Tick {
    const KIND: &'static str = "tick";

    fn data_type() -> DataType {
        DataType::Null
    }

    fn to_arrow(&self) -> Result<(ArrayRef, Meta)> {
        Ok((
            std::sync::Arc::new(NullArray::new(1)),
            header_meta(Self::KIND, &self.header),
        ))
    }

    fn from_arrow(array: &dyn Array, meta: &Meta) -> Result<Self> {
        let r = MetaReader::new(Self::KIND, meta)?;
        if array.data_type() != &DataType::Null {
            return Err(SchemaError::WrongType {
                kind: Self::KIND,
                expected: "Null".into(),
                actual: array.data_type().clone(),
            });
        }
        Ok(Self {
            header: r.header()?,
        })
    }
}
