//! Where the converted MediaPipe models live and how they open.
//!
//! `scripts/setup.sh` (through `scripts/hand-models.sh`) converts the `.tflite` files of the
//! `mediapipe==0.10.21` wheel to ONNX and exports their folder as `FF_HAND_MODELS` in `.env.sh`.
//! Nothing is downloaded at run time.

use std::path::{Path, PathBuf};

use feelforce_ort::OrtError;
use feelforce_ort::ort::session::Session;

use crate::{HandsError, Result};

/// Environment variable naming the folder of the converted models.
pub const MODELS_VAR: &str = "FF_HAND_MODELS";
/// `FF_HAND_MODELS` when this crate was built (see [`ModelFiles::from_env`]).
pub const BUILT_MODELS: Option<&str> = option_env!("FF_HAND_MODELS");
/// What provides the models.
pub const SETUP_HINT: &str =
    "run `bash scripts/setup.sh` (it converts MediaPipe's hand models to ONNX) and `. ./.env.sh`";

/// MediaPipe's model complexity: 0 = lite, 1 = full (the Hands solution's default).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Complexity {
    /// `palm_detection_lite` + `hand_landmark_lite`.
    Lite,
    /// `palm_detection_full` + `hand_landmark_full`.
    #[default]
    Full,
}

impl Complexity {
    /// Parses `0`/`lite` or `1`/`full`.
    pub fn parse(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "0" | "lite" => Ok(Self::Lite),
            "1" | "full" => Ok(Self::Full),
            other => Err(HandsError::Config(format!(
                "model complexity {other:?}: use 0 (lite) or 1 (full)"
            ))),
        }
    }

    fn suffix(self) -> &'static str {
        match self {
            Self::Lite => "lite",
            Self::Full => "full",
        }
    }
}

/// The two model files of one complexity.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelFiles {
    /// Palm detection.
    pub palm: PathBuf,
    /// Hand landmarks.
    pub landmark: PathBuf,
}

impl ModelFiles {
    /// The files in `dir`.
    pub fn in_dir(dir: &Path, complexity: Complexity) -> Self {
        let s = complexity.suffix();
        Self {
            palm: dir.join(format!("palm_detection_{s}.onnx")),
            landmark: dir.join(format!("hand_landmark_{s}.onnx")),
        }
    }

    /// The files in `$FF_HAND_MODELS`, or without it in the folder it named when this crate
    /// was built (every build sources `.env.sh`: a node started from a fresh shell, or by a
    /// `dora up` daemon started from one, finds the set-up's models on its own).
    pub fn from_env(complexity: Complexity) -> Result<Self> {
        match std::env::var_os(MODELS_VAR) {
            Some(d) if !d.is_empty() => Ok(Self::in_dir(Path::new(&d), complexity)),
            _ => match BUILT_MODELS.filter(|d| !d.is_empty()) {
                Some(d) => Ok(Self::in_dir(Path::new(d), complexity)),
                None => Err(HandsError::ModelMissing {
                    path: PathBuf::from(format!("${MODELS_VAR}")),
                    hint: format!(
                        "{MODELS_VAR} is not set and this build has none built in; {SETUP_HINT}, then rebuild"
                    ),
                }),
            },
        }
    }
}

/// Opens a model file with ONNX Runtime, turning a missing or unreadable file into an error that
/// says how to make it.
pub(crate) fn open_session(path: &Path, threads: usize) -> Result<Session> {
    if !path.is_file() {
        return Err(HandsError::ModelMissing {
            path: path.to_path_buf(),
            hint: SETUP_HINT.into(),
        });
    }
    // two models run in turn: spinning workers of one would slow the other
    match feelforce_ort::session_with(path, threads, false, SETUP_HINT) {
        Ok(s) => Ok(s),
        Err(OrtError::Model { path, reason }) => Err(HandsError::Model {
            path,
            reason: format!("cannot be opened ({reason}); the file is damaged: {SETUP_HINT}"),
        }),
        Err(e) => Err(e.into()),
    }
}
