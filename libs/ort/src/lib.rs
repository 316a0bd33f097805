//! ONNX Runtime, loaded at run time (`ort` with `load-dynamic`).
//!
//! `ort` panics when it cannot find the library on first use; every feelforce entry point goes
//! through [`environment`] first, which resolves `ORT_DYLIB_PATH` (written to `.env.sh` by
//! `scripts/setup.sh`, pointing into the `onnxruntime` wheel) and reports what is missing and which
//! command provides it. Without the variable (a fresh shell, or a `dora up` daemon started
//! from one) the value it had when this crate was built is used: every build sources `.env.sh`
//! (mujoco-rs needs it), so binaries find the set-up's library on their own.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

pub use ort;
use ort::environment::Environment;
use ort::session::Session;
use ort::session::builder::GraphOptimizationLevel;

/// Variable that names the ONNX Runtime shared library.
pub const DYLIB_VAR: &str = "ORT_DYLIB_PATH";
const SETUP: &str = "run `bash scripts/setup.sh` and `. ./.env.sh`";
/// `ORT_DYLIB_PATH` when this crate was built (see the crate's docs).
pub const BUILT_DYLIB: Option<&str> = option_env!("ORT_DYLIB_PATH");

#[derive(Debug, Clone, thiserror::Error)]
pub enum OrtError {
    #[error(
        "ONNX Runtime library not found: {DYLIB_VAR} is not set and this build has none built in ({SETUP}, then rebuild)"
    )]
    NotConfigured,
    #[error("ONNX Runtime library not found at {0} ({DYLIB_VAR}); {SETUP}")]
    Missing(PathBuf),
    #[error("cannot load the ONNX Runtime library {path}: {reason}")]
    Load { path: PathBuf, reason: String },
    #[error("model file {path} not found{hint}")]
    ModelMissing { path: PathBuf, hint: String },
    #[error("cannot open the ONNX model {path}: {reason} (is the file complete? re-create it)")]
    Model { path: PathBuf, reason: String },
    #[error("ONNX Runtime: {0}")]
    Run(String),
}

static ENV: OnceLock<Result<Environment, OrtError>> = OnceLock::new();

fn load() -> Result<Environment, OrtError> {
    let path = match std::env::var_os(DYLIB_VAR) {
        Some(p) if !p.is_empty() => PathBuf::from(p),
        _ => match BUILT_DYLIB.filter(|p| !p.is_empty()) {
            Some(p) => PathBuf::from(p),
            None => return Err(OrtError::NotConfigured),
        },
    };
    if !path.is_file() {
        return Err(OrtError::Missing(path));
    }
    let builder = ort::init_from(&path).map_err(|e| OrtError::Load {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    builder
        .with_name("feelforce")
        .build()
        .map_err(|e| OrtError::Load {
            path,
            reason: e.to_string(),
        })
}

/// The process-wide ONNX Runtime environment (loaded once).
pub fn environment() -> Result<&'static Environment, OrtError> {
    ENV.get_or_init(load).as_ref().map_err(Clone::clone)
}

/// The declared shape of a model's input (`input = true`) or output number `idx`, when the model
/// declares a tensor shape there (-1 for a dynamic dimension).
pub fn tensor_dims(session: &Session, input: bool, idx: usize) -> Option<Vec<i64>> {
    let outlets = if input {
        session.inputs()
    } else {
        session.outputs()
    };
    outlets
        .get(idx)?
        .dtype()
        .tensor_shape()
        .map(|s| s.iter().copied().collect())
}

/// Opens a model with `threads` intra-op threads (0: ONNX Runtime's choice). `hint` is added to
/// the error when the file is missing (say which command makes it).
pub fn session(model: &Path, threads: usize, hint: &str) -> Result<Session, OrtError> {
    session_with(model, threads, true, hint)
}

/// [`session`] with the intra-op threads' spinning chosen: idle workers of a session that spin
/// take a core from the next session when several models run one after the other (a pipeline
/// of models on few cores wants `spinning = false`).
pub fn session_with(
    model: &Path,
    threads: usize,
    spinning: bool,
    hint: &str,
) -> Result<Session, OrtError> {
    let env = environment()?;
    if !model.is_file() {
        return Err(OrtError::ModelMissing {
            path: model.to_path_buf(),
            hint: if hint.is_empty() {
                String::new()
            } else {
                format!(": {hint}")
            },
        });
    }
    let err = |e: ort::Error| OrtError::Model {
        path: model.to_path_buf(),
        reason: e.to_string(),
    };
    let mut b = Session::builder(env)
        .map_err(err)?
        .with_optimization_level(GraphOptimizationLevel::Level3)
        .map_err(|e| err(e.into()))?;
    if threads > 0 {
        b = b.with_intra_threads(threads).map_err(|e| err(e.into()))?;
    }
    if !spinning {
        b = b.with_intra_op_spinning(false).map_err(|e| err(e.into()))?;
    }
    b.commit_from_file(model).map_err(err)
}
