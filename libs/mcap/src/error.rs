//! The one error type of `feelforce-mcap`.

use std::path::PathBuf;

/// Why a recording could not be written or a message decoded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// The output file could not be created or written.
    #[error("{path}: {source} (check that the folder exists and is writable)")]
    Io {
        /// File being written.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Writing into the file failed (a full disk, an I/O error).
    #[error("{path}: writing failed: {source} (is the disk full, or the folder not writable?)")]
    Write {
        /// File being written.
        path: PathBuf,
        /// The writer's error.
        source: mcap::McapError,
    },
    /// The MCAP writer refused a record.
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A payload could not be encoded or decoded as Arrow IPC.
    #[error("arrow ipc ({context}): {source}")]
    Arrow {
        /// What was being done.
        context: &'static str,
        /// The Arrow error.
        source: arrow::error::ArrowError,
    },
    /// A message's bytes are not a feelforce Arrow IPC message.
    #[error("bad message on channel `{topic}`: {reason}")]
    BadMessage {
        /// Channel topic.
        topic: String,
        /// What is wrong.
        reason: String,
    },
    /// The file is not an MCAP file at all.
    #[error("not an MCAP file: {0}")]
    NotMcap(String),
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, LogError>;
