//! Message metadata: the typed key/value map that travels beside every payload.
//!
//! It mirrors dora's `MetadataParameters` (the `feelforce-dora` crate converts both ways) so
//! this crate stays free of dora and every message is testable without a daemon.

use std::collections::BTreeMap;

use crate::{Result, SchemaError};

/// One metadata value.
#[derive(Debug, Clone, PartialEq)]
pub enum MetaValue {
    /// Boolean.
    Bool(bool),
    /// Signed integer.
    Int(i64),
    /// Float.
    Float(f64),
    /// UTF-8 string.
    Str(String),
    /// List of integers.
    IntList(Vec<i64>),
    /// List of floats.
    FloatList(Vec<f64>),
    /// List of strings.
    StrList(Vec<String>),
}

/// Metadata of one message, keyed by the constants in [`keys`].
pub type Meta = BTreeMap<String, MetaValue>;

/// Metadata keys shared by every message kind.
pub mod keys {
    /// Message kind (`image`, `force`, ...), set by every feelforce encoder and checked by
    /// decoders when present. Foreign senders may omit it.
    pub const KIND: &str = "ff.kind";
    /// Capture time in nanoseconds on the host's monotonic clock (`CLOCK_MONOTONIC`), i64.
    /// This is the time the data was acquired, not the send time.
    pub const STAMP_NS: &str = "stamp_ns";
    /// Coordinate frame (for geometric messages) or sensor id (`camera_1`, `glove`).
    pub const FRAME_ID: &str = "frame_id";
    /// Monotonically increasing counter per source, i64.
    pub const SEQ: &str = "seq";
    /// Image encoding: `bgr8`, `rgb8`, `mono8` or `jpeg` (dora-hub's key name).
    pub const ENCODING: &str = "encoding";
    /// Image width in pixels (dora-hub's key name).
    pub const WIDTH: &str = "width";
    /// Image height in pixels (dora-hub's key name).
    pub const HEIGHT: &str = "height";
    /// Unit of a force value: `N` when calibrated, `raw_norm` for the AnySkin sensor norm.
    pub const UNIT: &str = "unit";
    /// Name of a keypoint set: `mediapipe21`, `ftf9`, `scene`, `robot`.
    pub const POINT_SET: &str = "point_set";
    /// Child frame of a pose (`ee`).
    pub const CHILD_FRAME_ID: &str = "child_frame_id";
    /// The stamp of the clock tick a command answers (ff-sim's lockstep), i64; the command's
    /// own `stamp_ns` is that of the observation it was computed from. Absent: the stamp.
    pub const ANSWERS_NS: &str = "ff.answers_ns";
}

/// Typed access to a [`Meta`] map, with errors naming the message kind and key.
pub(crate) struct MetaReader<'a> {
    pub kind: &'static str,
    pub meta: &'a Meta,
}

impl<'a> MetaReader<'a> {
    /// Checks `ff.kind` when the sender set it.
    pub fn new(kind: &'static str, meta: &'a Meta) -> Result<Self> {
        if let Some(v) = meta.get(keys::KIND) {
            match v {
                MetaValue::Str(s) if s == kind => {}
                MetaValue::Str(s) => {
                    return Err(SchemaError::WrongKind {
                        expected: kind,
                        actual: s.clone(),
                    });
                }
                other => {
                    return Err(SchemaError::BadMeta {
                        kind,
                        key: keys::KIND,
                        reason: format!("must be a string, got {other:?}"),
                    });
                }
            }
        }
        Ok(Self { kind, meta })
    }

    pub fn opt_i64(&self, key: &'static str) -> Result<Option<i64>> {
        match self.meta.get(key) {
            None => Ok(None),
            Some(MetaValue::Int(v)) => Ok(Some(*v)),
            Some(other) => Err(self.bad(key, format!("must be an integer, got {other:?}"))),
        }
    }

    pub fn i64(&self, key: &'static str) -> Result<i64> {
        self.opt_i64(key)?.ok_or(SchemaError::MissingMeta {
            kind: self.kind,
            key,
        })
    }

    /// A non-negative integer that fits `u32` (image sizes and the like).
    pub fn u32(&self, key: &'static str) -> Result<u32> {
        let v = self.i64(key)?;
        u32::try_from(v).map_err(|_| self.bad(key, format!("must be in 0..=4294967295, got {v}")))
    }

    pub fn opt_f64(&self, key: &'static str) -> Result<Option<f64>> {
        match self.meta.get(key) {
            None => Ok(None),
            Some(MetaValue::Float(v)) => Ok(Some(*v)),
            Some(MetaValue::Int(v)) => Ok(Some(*v as f64)),
            Some(other) => Err(self.bad(key, format!("must be a number, got {other:?}"))),
        }
    }

    pub fn opt_str(&self, key: &'static str) -> Result<Option<&'a str>> {
        match self.meta.get(key) {
            None => Ok(None),
            Some(MetaValue::Str(v)) => Ok(Some(v.as_str())),
            Some(other) => Err(self.bad(key, format!("must be a string, got {other:?}"))),
        }
    }

    pub fn str(&self, key: &'static str) -> Result<&'a str> {
        self.opt_str(key)?.ok_or(SchemaError::MissingMeta {
            kind: self.kind,
            key,
        })
    }

    pub fn bad(&self, key: &'static str, reason: String) -> SchemaError {
        SchemaError::BadMeta {
            kind: self.kind,
            key,
            reason,
        }
    }

    /// The common header: `stamp_ns` (required), `frame_id` (required), `seq` (optional).
    pub fn header(&self) -> Result<crate::Header> {
        Ok(crate::Header {
            stamp_ns: self.i64(keys::STAMP_NS)?,
            frame_id: self.str(keys::FRAME_ID)?.to_owned(),
            seq: self.opt_i64(keys::SEQ)?,
        })
    }
}

/// Builds a [`Meta`] for an outgoing message.
pub(crate) fn header_meta(kind: &'static str, header: &crate::Header) -> Meta {
    let mut m = Meta::new();
    m.insert(keys::KIND.into(), MetaValue::Str(kind.into()));
    m.insert(keys::STAMP_NS.into(), MetaValue::Int(header.stamp_ns));
    m.insert(
        keys::FRAME_ID.into(),
        MetaValue::Str(header.frame_id.clone()),
    );
    if let Some(seq) = header.seq {
        m.insert(keys::SEQ.into(), MetaValue::Int(seq));
    }
    m
}
