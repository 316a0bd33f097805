//! The one error type of `feelforce-geometry`.

/// Why a geometric computation or a calibration file failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GeometryError {
    /// Fewer views than a triangulation needs.
    #[error("triangulation needs at least 2 views, got {0}")]
    TooFewViews(usize),
    /// The views do not determine the point (parallel rays, identical centres, point at infinity).
    #[error("degenerate triangulation: {0}")]
    Degenerate(String),
    /// A value is NaN or infinite.
    #[error("non-finite input: {0}")]
    NonFinite(&'static str),
    /// A point set cannot define a rotation (fewer than 3 points, or collinear).
    #[error("degenerate point set for a rigid fit: {0}")]
    DegeneratePoints(String),
    /// Two point sets that must correspond have different sizes.
    #[error("point sets differ in size: {0} vs {1}")]
    SizeMismatch(usize, usize),
    /// A calibration file could not be read or is invalid.
    #[error("calibration {path}: {reason}")]
    Calibration {
        /// The file.
        path: String,
        /// What is wrong, and what to do.
        reason: String,
    },
    /// A camera id is not in the calibration.
    #[error("camera `{camera}` is not in the calibration (it has: {known})")]
    UnknownCamera {
        /// The requested id.
        camera: String,
        /// The ids the calibration has.
        known: String,
    },
    /// A configuration value is out of range.
    #[error("{0}")]
    Config(String),
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, GeometryError>;
