//! # feelforce-vision: OpenCV where feelforce needs pixels
//!
//! - [`capture`]: frames from a camera (index or `/dev/video*`), a video file or a folder of
//!   images; dropped-frame counting; writing video files.
//! - [`convert`]: OpenCV `Mat` <-> feelforce `Image`.
//! - [`calibrate`]: intrinsics from checkerboard or ChArUco views, extrinsics from an ArUco
//!   marker on the gripper at known robot poses (solvePnP), with reprojection errors.
//! - [`render`]: synthetic views of planar targets through a known camera, distortion included.
//!
//! OpenCV comes from Debian (`libopencv-dev`, 4.6) through the `opencv` crate.
#![warn(missing_docs)]

pub mod calibrate;
pub mod capture;
pub mod convert;
mod error;
pub mod render;

pub use error::{Result, VisionError};
pub use opencv;
