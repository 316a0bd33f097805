//! The one error type of the crate.

use std::path::PathBuf;

/// Errors of feelforce-hands.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum HandsError {
    /// A model file is missing (the set-up converts them).
    #[error("hand model {path} not found: {hint}")]
    ModelMissing {
        /// The expected file.
        path: PathBuf,
        /// What provides it.
        hint: String,
    },
    /// A model opened but does not have the interface of the MediaPipe model it stands for, or
    /// failed to run.
    #[error("hand model {path}: {reason}")]
    Model {
        /// The model file.
        path: PathBuf,
        /// What is wrong and what to do.
        reason: String,
    },
    /// ONNX Runtime could not be loaded or a model file could not be parsed.
    #[error(transparent)]
    Ort(#[from] feelforce_ort::OrtError),
    /// An image the detector cannot use (empty, too small, wrong channel count).
    #[error("{0}")]
    Input(String),
    /// A configuration value is out of range.
    #[error("{0}")]
    Config(String),
    /// Image conversion failed.
    #[error(transparent)]
    Vision(#[from] feelforce_vision::VisionError),
    /// MediaPipe's reference pipeline (Python) could not be run.
    #[error("MediaPipe reference: {0}")]
    Reference(String),
    /// OpenCV reported an error.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

impl HandsError {
    /// Whether the detector cannot work at all (models, runtime, configuration), as opposed to
    /// one bad frame.
    pub fn is_fatal(&self) -> bool {
        matches!(
            self,
            Self::ModelMissing { .. } | Self::Model { .. } | Self::Ort(_) | Self::Config(_)
        )
    }
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, HandsError>;
