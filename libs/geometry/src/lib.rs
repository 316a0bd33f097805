//! # feelforce-geometry: cameras, triangulation, rotations, retargeting
//!
//! Frame-named transforms throughout (`base_from_camera`, `base_from_ee`: `p_base =
//! base_from_camera * p_camera`), positions as `Point3`, offsets as `Vector3`, orientations as
//! `UnitQuaternion`/`Rotation3`, metres and radians.
//!
//! ```
//! use feelforce_geometry::rotation::{from_6d, to_6d};
//! use nalgebra::{Rotation3, Vector3};
//!
//! let r = Rotation3::from_scaled_axis(Vector3::new(0.1, -0.4, 2.0));
//! let back = from_6d(&to_6d(&r))?;
//! assert!((back.matrix() - r.matrix()).abs().max() < 1e-12);
//! # Ok::<(), feelforce_geometry::GeometryError>(())
//! ```
#![warn(missing_docs)]

mod calibration;
mod camera;
mod error;
mod npy;
pub mod retarget;
pub mod rotation;
pub mod triangulate;

pub use calibration::Calibration;
pub use camera::{PinholeCamera, base_from_camera_looking_at};
pub use error::{GeometryError, Result};
pub use npy::import_calib_npy;
