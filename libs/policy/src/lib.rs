//! feelforce-policy: the FTF point-track transformer.
//!
//! - [`model`]: the network in candle (normalisation folded in, one chunk layout);
//! - [`train`]: AdamW training with validation, checkpoints and exact resume;
//! - [`onnx`]: export to ONNX opset 17 with candle-onnx's protobuf types;
//! - [`runtime`]: inference through ONNX Runtime (`ort`);
//! - [`aggregate`]: temporal aggregation of chunks and the gripper hysteresis.

pub mod aggregate;
pub mod config;
pub mod data;
pub mod dataset;
mod error;
pub mod model;
pub mod onnx;
pub mod optim;
pub mod rng;
pub mod runtime;
pub mod train;

pub use config::{ActionSpace, Normalization, PolicyCard, PolicyConfig, Range};
pub use error::{PolicyError, Result};
pub use model::{ChunkBatch, ObsBatch, PolicyModel};
