//! # feelforce-scene: task-relevant scene points
//!
//! The paper's "Scene Key Point Representation": a person marks points on one frame of one demo
//! ([`annotation`], written by `feelforce annotate`), the points are moved to the first frame of
//! every other demo ([`propagate`]: SIFT/ORB matches, a local RANSAC similarity as the prior,
//! then patch refinement, with a confidence; weak points are flagged for review), and tracked
//! through each video ([`track`]: pyramidal Lucas-Kanade with a forward-backward check, an
//! appearance check, and re-acquisition of lost points by template search). The learned models
//! of the paper (DIFT, CoTracker) are optional ONNX backends ([`onnx`]). [`render`] makes the
//! textured test sequences with known ground truth.
//!
//! Pixel convention: OpenCV's (the centre of pixel `(i, j)` is at `(i, j)`), the same as the
//! cameras of feelforce-geometry.
#![warn(missing_docs)]

pub mod annotation;
mod error;
pub mod onnx;
pub mod patch;
pub mod propagate;
pub mod render;
pub mod track;

pub use annotation::{AnnotatedPoint, Annotation, CameraAnnotation};
pub use error::{Result, SceneError};
pub use propagate::{PropagateConfig, Propagated, Propagator};
pub use track::{LkTracker, PointTracker, TrackedPoint, TrackerConfig};
