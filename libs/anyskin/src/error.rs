//! The one error type of the crate.

use std::path::PathBuf;

/// Errors of feelforce-anyskin.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AnySkinError {
    /// A configuration value is out of range.
    #[error("invalid AnySkin setting `{name}`: {why}")]
    Config {
        /// The setting.
        name: &'static str,
        /// What is wrong and what is allowed.
        why: String,
    },
    /// A force calibration cannot be fitted from the given pairs.
    #[error("cannot fit the force calibration: {0}")]
    Fit(String),
    /// A calibration file cannot be read or is invalid.
    #[error("force calibration {path}: {why}")]
    CalibrationFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// An operating-system call of the emulator failed.
    #[error("AnySkin emulator: {what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The OS error.
        source: std::io::Error,
    },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, AnySkinError>;
