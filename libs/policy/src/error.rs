//! The one error type of feelforce-policy.

use std::path::PathBuf;

/// Everything that can go wrong in building, training, exporting or running a policy.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error("policy config: {0}")]
    Config(String),
    #[error("tensor computation failed: {0}")]
    Candle(#[from] candle_core::Error),
    #[error("dataset: {0}")]
    Dataset(String),
    #[error("{path}: {what}")]
    File { path: PathBuf, what: String },
    #[error(
        "ONNX Runtime: {0} (set ORT_DYLIB_PATH to libonnxruntime.so; `bash scripts/setup.sh` installs it and writes .env.sh)"
    )]
    Runtime(String),
    #[error("policy input: {0}")]
    Input(String),
}

pub type Result<T, E = PolicyError> = std::result::Result<T, E>;

impl PolicyError {
    pub(crate) fn file(path: impl Into<PathBuf>, what: impl std::fmt::Display) -> Self {
        PolicyError::File {
            path: path.into(),
            what: what.to_string(),
        }
    }
}
