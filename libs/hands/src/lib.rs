//! MediaPipe-compatible hand keypoints for feelforce, in Rust on ONNX Runtime.
//!
//! The pipeline is MediaPipe 0.10.21's Hands solution for one hand, re-implemented step by step
//! with the options of its graphs: [`palm`] (SSD anchors, box/keypoint decoding, weighted NMS,
//! letterbox removal), [`rect`] (palm -> rotated ROI, landmarks -> next ROI, the warped crop),
//! [`landmark`] (the landmark model, projection back to the image, presence, handedness) and
//! [`pipeline`] (static and tracking modes). The models are MediaPipe's own `.tflite` files
//! converted to ONNX at set-up ([`models`]). [`gapfill`] fills missed frames offline, and
//! [`keypoints`] turns hands into the `keypoints_2d` schema (all 21 points or the authors' 9).

pub mod error;
pub mod gapfill;
pub mod keypoints;
pub mod landmark;
pub mod models;
pub mod palm;
pub mod photos;
pub mod pipeline;
pub mod rect;
pub mod speed;

pub use error::{HandsError, Result};
pub use feelforce_geometry::retarget::HandLayout;
pub use gapfill::{GapFill, fill_gaps};
pub use keypoints::hand_keypoints;
pub use landmark::{Handedness, NUM_LANDMARKS};
pub use models::{Complexity, ModelFiles};
pub use pipeline::{DetectorConfig, Hand, HandDetector, Mode};
