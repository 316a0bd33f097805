//! The one error type of the crate.

/// Errors of feelforce-vision.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VisionError {
    /// A capture source cannot be opened or read.
    #[error("{0}")]
    Capture(String),
    /// Calibration input is unusable or the result fails its check.
    #[error("{0}")]
    Calibration(String),
    /// An image does not fit what is expected of it.
    #[error("{0}")]
    Image(String),
    /// A geometry value (camera, pose) is invalid.
    #[error(transparent)]
    Geometry(#[from] feelforce_geometry::GeometryError),
    /// OpenCV reported an error.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, VisionError>;
