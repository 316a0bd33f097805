//! # feelforce-mcap: feelforce recordings as MCAP files
//!
//! One channel per recorded dora input (topic = input id), one MCAP schema per Arrow type
//! (encoding `arrow.ipc.schema`), and each message a self-contained Arrow IPC stream
//! (encoding `arrow.ipc`) whose schema metadata carries the dora metadata as JSON
//! (see [`codec`]). Writing is crash-safe ([`LogWriter`]), reading recovers from truncation and
//! damaged chunks ([`LogReader`]).
//!
//! ```
//! use std::sync::Arc;
//! use arrow::array::{ArrayRef, Float64Array};
//! use feelforce_mcap::{LogReader, LogWriter, ReadItem, WriteOptions, codec};
//! use feelforce_schemas::Meta;
//!
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("demo.mcap");
//! let mut w = LogWriter::create(&path, WriteOptions::default())?;
//! let arr: ArrayRef = Arc::new(Float64Array::from(vec![1.5]));
//! w.write("force", &arr, &Meta::new(), 10, 10)?;
//! w.finish()?;
//!
//! let bytes = std::fs::read(&path)?;
//! let mut messages = LogReader::new(&bytes)?.filter_map(|i| match i {
//!     ReadItem::Message(m) => Some(m),
//!     ReadItem::Problem(_) => None,
//! });
//! let m = messages.next().unwrap();
//! let (back, _meta) = codec::decode(&m.channel.topic, &m.data)?;
//! assert_eq!(back.to_data(), arr.to_data());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod codec;
mod error;
mod read;
mod write;

pub use error::{LogError, Result};
pub use read::{ChannelInfo, LogReader, LoggedMessage, MAGIC, Problem, ReadItem};
pub use write::{Encoded, LogWriter, TopicStats, WriteOptions};

#[cfg(test)]
mod tests;
