//! The one error type of the crate.

use std::path::PathBuf;

/// Errors of feelforce-scene.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    /// An annotation file is missing, malformed or inconsistent.
    #[error("annotation {path}: {reason}")]
    Annotation {
        /// The YAML file.
        path: PathBuf,
        /// What is wrong and what to do.
        reason: String,
    },
    /// An image or point list does not fit what the tracker or propagation expects.
    #[error("{0}")]
    Input(String),
    /// A configuration value is out of range.
    #[error("{0}")]
    Config(String),
    /// ONNX Runtime could not be loaded or a model could not be opened.
    #[error(transparent)]
    Ort(#[from] feelforce_ort::OrtError),
    /// An ONNX model does not have the interface the backend needs, or failed to run.
    #[error("ONNX model {path}: {reason}")]
    Model {
        /// The model file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Image conversion failed.
    #[error(transparent)]
    Vision(#[from] feelforce_vision::VisionError),
    /// OpenCV reported an error.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, SceneError>;
