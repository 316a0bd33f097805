//! The one error type of feelforce-lerobot.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum LeRobotError {
    #[error("{path}: {what}")]
    File { path: PathBuf, what: String },
    #[error("dataset: {0}")]
    Invalid(String),
    #[error("parquet {path}: {source}")]
    Parquet {
        path: PathBuf,
        #[source]
        source: parquet::errors::ParquetError,
    },
    #[error("arrow: {0}")]
    Arrow(#[from] arrow::error::ArrowError),
}

pub type Result<T, E = LeRobotError> = std::result::Result<T, E>;

impl LeRobotError {
    pub(crate) fn file(path: impl Into<PathBuf>, what: impl std::fmt::Display) -> Self {
        LeRobotError::File {
            path: path.into(),
            what: what.to_string(),
        }
    }
}
