//! # feelforce-schemas: the one contract between feelforce operators
//!
//! Every message that crosses a dora edge in feelforce is an Arrow array plus a small metadata
//! map. This crate defines, for each message kind, the Arrow [`DataType`](arrow::datatypes::DataType),
//! the metadata keys, a typed Rust struct, and [`ArrowMessage::to_arrow`] /
//! [`ArrowMessage::from_arrow`]. Decoding never panics: a wrong type, a missing column or key,
//! a wrong shape or a non-finite value is a [`SchemaError`] that names the message kind and the
//! field. See `schemas/README.md` for the table of messages.
//!
//! Conventions: SI units (metres, seconds, newtons) with the unit in the field name (`x_m`);
//! raw sensor readings state their unit in the `unit` key. Frames are named (`base`,
//! `camera_1`, `ee`) and transforms are named `parent_from_child`. Time: `stamp_ns` is the
//! capture time on the host monotonic clock, in nanoseconds.
//!
//! ```
//! use feelforce_schemas::{ArrowMessage, ForceSample, ForceUnit, Header};
//!
//! let sample = ForceSample {
//!     header: Header::new(1_000, "glove"),
//!     force: 42.5,
//!     unit: ForceUnit::RawNorm,
//! };
//! let (array, meta) = sample.to_arrow()?;
//! let back = ForceSample::from_arrow(array.as_ref(), &meta)?;
//! assert_eq!(back, sample);
//! # Ok::<(), feelforce_schemas::SchemaError>(())
//! ```
#![warn(missing_docs)]

use arrow::array::{Array, ArrayRef};
use arrow::datatypes::DataType;

mod action;
mod anyskin;
mod calibration;
mod columns;
mod control;
mod error;
mod force;
mod image;
mod keypoints;
pub mod meta;
mod pose;
mod session;
mod tick;
pub mod untrusted;

pub use action::{ActionChunk, ActionStep};
pub use anyskin::{AnySkinFrame, Magnetometer};
pub use calibration::{CameraCalibration, isometry_from_row_major, isometry_to_row_major};
pub use control::{ControllerEvent, ControllerEventKind, GripperAction, GripperCommand};
pub use error::{Result, SchemaError};
pub use force::{ForceSample, ForceUnit};
pub use image::{Image, ImageEncoding, Pixels};
pub use keypoints::{Keypoint2d, Keypoints2d, Point3dObs, Points3d};
pub use meta::{Meta, MetaValue};
pub use pose::{EePose, RobotState};
pub use session::{EpisodeCommand, EpisodeControl, EpisodeReport, InputTally};
pub use tick::Tick;

/// The header every message carries in its metadata.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Header {
    /// Capture time, nanoseconds on the host monotonic clock (`stamp_ns` key).
    pub stamp_ns: i64,
    /// Frame or sensor id (`frame_id` key).
    pub frame_id: String,
    /// Per-source counter (`seq` key), when the source has one.
    pub seq: Option<i64>,
}

impl Header {
    /// A header without a sequence number.
    pub fn new(stamp_ns: i64, frame_id: impl Into<String>) -> Self {
        Self {
            stamp_ns,
            frame_id: frame_id.into(),
            seq: None,
        }
    }

    /// The same header with a sequence number.
    pub fn with_seq(mut self, seq: i64) -> Self {
        self.seq = Some(seq);
        self
    }
}

/// A message kind of the feelforce contract.
pub trait ArrowMessage: Sized {
    /// The kind's name, written to the `ff.kind` key.
    const KIND: &'static str;

    /// The Arrow type of the payload.
    fn data_type() -> DataType;

    /// Encodes the message; refuses values the schema forbids (NaN forces, wrong sizes).
    fn to_arrow(&self) -> Result<(ArrayRef, Meta)>;

    /// Decodes and validates a payload.
    fn from_arrow(array: &dyn Array, meta: &Meta) -> Result<Self>;

    /// Encodes the message, consuming it: large payloads (images) move into the Arrow buffer
    /// instead of being copied.
    fn into_arrow(self) -> Result<(ArrayRef, Meta)> {
        self.to_arrow()
    }
}

/// Returns the message kind declared in `meta` (`ff.kind`), if any.
pub fn declared_kind(meta: &Meta) -> Option<&str> {
    match meta.get(meta::keys::KIND) {
        Some(MetaValue::Str(s)) => Some(s),
        _ => None,
    }
}

/// The capture stamp declared in `meta` (`stamp_ns`), if any.
pub fn declared_stamp_ns(meta: &Meta) -> Option<i64> {
    match meta.get(meta::keys::STAMP_NS) {
        Some(MetaValue::Int(t)) => Some(*t),
        _ => None,
    }
}

/// The lockstep tick a command answers (`ff.answers_ns`), if it says.
pub fn declared_answers_ns(meta: &Meta) -> Option<i64> {
    match meta.get(meta::keys::ANSWERS_NS) {
        Some(MetaValue::Int(t)) => Some(*t),
        _ => None,
    }
}

#[cfg(test)]
mod tests;
