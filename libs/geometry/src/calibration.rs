//! The camera calibration file (YAML), the one place `serde_yaml` is used in this crate.
//!
//! ```yaml
//! # feelforce camera calibration
//! frame_id: base            # frame of the extrinsics
//! cameras:
//!   camera_1:
//!     width: 640
//!     height: 480
//!     k: [[615.0, 0.0, 320.0], [0.0, 612.0, 240.0], [0.0, 0.0, 1.0]]
//!     dist: [0.1, -0.2, 0.001, 0.0005, 0.05]      # OpenCV order: k1 k2 p1 p2 [k3 [k4 k5 k6]]
//!     base_from_camera:                            # 4x4, maps optical-frame points to base
//!       - [1.0, 0.0, 0.0, 0.5]
//!       - [0.0, 1.0, 0.0, 0.0]
//!       - [0.0, 0.0, 1.0, 0.8]
//!       - [0.0, 0.0, 0.0, 1.0]
//!     reprojection_error_px: 0.31                  # optional, from `feelforce calibrate`
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use feelforce_schemas::{isometry_from_row_major, isometry_to_row_major};
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use crate::{GeometryError, PinholeCamera, Result};

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraEntry {
    width: u32,
    height: u32,
    k: [[f64; 3]; 3],
    #[serde(default)]
    dist: Vec<f64>,
    base_from_camera: [[f64; 4]; 4],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    reprojection_error_px: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CalibrationFile {
    #[serde(default = "default_frame")]
    frame_id: String,
    cameras: BTreeMap<String, CameraEntry>,
}

/// Largest calibration file read: a camera takes about 400 bytes, so 1 MiB is thousands of
/// cameras; a bigger file is refused before it is read.
const MAX_YAML: u64 = 1 << 20;
/// Deepest nesting of a calibration file (it has 3 levels; libyaml is slow on deep ones).
const MAX_DEPTH: usize = 16;

fn default_frame() -> String {
    "base".into()
}

/// A set of calibrated cameras sharing one base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Frame of the extrinsics (`base`).
    pub frame_id: String,
    /// Cameras by id.
    pub cameras: BTreeMap<String, PinholeCamera>,
}

impl Calibration {
    /// Parses calibration YAML; `origin` names the source in errors.
    pub fn from_yaml(text: &str, origin: &str) -> Result<Self> {
        let bad = |reason: String| GeometryError::Calibration {
            path: origin.to_owned(),
            reason,
        };
        feelforce_schemas::untrusted::check_yaml_nesting(text, MAX_DEPTH)
            .map_err(|e| bad(format!("not a calibration file: {e}")))?;
        let file: CalibrationFile =
            serde_yaml::from_str(text).map_err(|e| bad(format!("not a calibration file: {e}")))?;
        if file.cameras.is_empty() {
            return Err(bad("no cameras listed under `cameras:`".into()));
        }
        let mut cameras = BTreeMap::new();
        for (id, e) in file.cameras {
            let k = Matrix3::from_fn(|r, c| e.k[r][c]);
            let iso = isometry_from_row_major(e.base_from_camera.as_flattened())
                .map_err(|r| bad(format!("camera `{id}`: base_from_camera: {r}")))?;
            let mut cam = PinholeCamera::new(id.clone(), e.width, e.height, k, &e.dist, iso)
                .map_err(|err| bad(err.to_string()))?;
            if let Some(err) = e.reprojection_error_px {
                if !(err.is_finite() && err >= 0.0) {
                    return Err(bad(format!("camera `{id}`: reprojection_error_px {err}")));
                }
                cam.reprojection_error_px = Some(err);
            }
            cameras.insert(id, cam);
        }
        Ok(Self {
            frame_id: file.frame_id,
            cameras,
        })
    }

    /// Reads a calibration YAML file (at most [`MAX_YAML`] bytes).
    pub fn load(path: &Path) -> Result<Self> {
        let bad = |reason: String| GeometryError::Calibration {
            path: path.display().to_string(),
            reason,
        };
        let text = feelforce_schemas::untrusted::read_text_capped(path, MAX_YAML).map_err(|e| {
            bad(format!(
                "{e} (write one with `feelforce calibrate` or by hand, see the docs)"
            ))
        })?;
        Self::from_yaml(&text, &path.display().to_string())
    }

    /// Serialises to YAML.
    pub fn to_yaml(&self) -> String {
        let cameras = self
            .cameras
            .iter()
            .map(|(id, c)| {
                let m = isometry_to_row_major(&c.base_from_camera);
                let nd = match c.dist.iter().rposition(|&v| v != 0.0) {
                    None => 0,
                    Some(i) if i < 4 => 4,
                    Some(4) => 5,
                    Some(_) => 8,
                };
                (
                    id.clone(),
                    CameraEntry {
                        width: c.width,
                        height: c.height,
                        k: [0, 1, 2].map(|r| [0, 1, 2].map(|col| c.k[(r, col)])),
                        dist: c.dist[..nd].to_vec(),
                        base_from_camera: [0, 1, 2, 3]
                            .map(|r| [0, 1, 2, 3].map(|col| m[r * 4 + col])),
                        reprojection_error_px: c.reprojection_error_px,
                    },
                )
            })
            .collect();
        let file = CalibrationFile {
            frame_id: self.frame_id.clone(),
            cameras,
        };
        format!(
            "# feelforce camera calibration\n{}",
            serde_yaml::to_string(&file).unwrap_or_default()
        )
    }

    /// The camera with this id, or an error listing the known ones.
    pub fn camera(&self, id: &str) -> Result<&PinholeCamera> {
        self.cameras
            .get(id)
            .ok_or_else(|| GeometryError::UnknownCamera {
                camera: id.to_owned(),
                known: self.cameras.keys().cloned().collect::<Vec<_>>().join(", "),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const YAML: &str = "
cameras:
  camera_1:
    width: 640
    height: 480
    k: [[615.0, 0.0, 320.0], [0.0, 612.0, 240.0], [0.0, 0.0, 1.0]]
    dist: [0.1, -0.2, 0.001, 0.0005, 0.05]
    base_from_camera:
      - [1.0, 0.0, 0.0, 0.5]
      - [0.0, -1.0, 0.0, 0.0]
      - [0.0, 0.0, -1.0, 0.8]
      - [0.0, 0.0, 0.0, 1.0]
";

    #[test]
    fn yaml_roundtrips() {
        let cal = Calibration::from_yaml(YAML, "test").unwrap();
        let again = Calibration::from_yaml(&cal.to_yaml(), "again").unwrap();
        assert_eq!(cal, again);
        assert_eq!(cal.camera("camera_1").unwrap().dist[4], 0.05);
    }

    #[test]
    fn unknown_camera_lists_the_known_ones() {
        let cal = Calibration::from_yaml(YAML, "test").unwrap();
        let err = cal.camera("camera_9").unwrap_err().to_string();
        assert!(
            err.contains("camera_9") && err.contains("camera_1"),
            "{err}"
        );
    }

    #[test]
    fn non_rigid_extrinsics_and_typos_are_refused_with_the_file_named() {
        let bad = YAML.replace("[1.0, 0.0, 0.0, 0.5]", "[2.0, 0.0, 0.0, 0.5]");
        let err = Calibration::from_yaml(&bad, "cal.yml")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("cal.yml") && err.contains("camera_1") && err.contains("rotation"),
            "{err}"
        );
        let typo = YAML.replace("dist:", "distortion:");
        assert!(Calibration::from_yaml(&typo, "cal.yml").is_err());
        assert!(
            Calibration::from_yaml("{{{", "cal.yml")
                .unwrap_err()
                .to_string()
                .contains("cal.yml")
        );
    }

    /// Hostile YAML (issue #24): 100 000 nested sequences (serde_yaml stops at 128 levels), a
    /// "billion laughs" alias bomb (serde_yaml stops replaying aliases after 100 events per
    /// event of the document), a file of 64 MiB (refused before it is read): each an error
    /// naming the file, under a 2 GiB address-space limit.
    #[test]
    fn deep_nesting_alias_bombs_and_huge_files_are_errors() {
        crate::npy::tests::memory_limit();
        let t = std::time::Instant::now();
        // serde_yaml's own limits, on its generic value (what an unchecked field would be)
        let deep = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
        let e = serde_yaml::from_str::<serde_yaml::Value>(&deep).unwrap_err();
        assert!(e.to_string().contains("recursion limit"), "{e}");
        let bomb = crate::npy::tests::billion_laughs("cameras");
        let e = serde_yaml::from_str::<serde_yaml::Value>(&bomb).unwrap_err();
        assert!(e.to_string().contains("repetition limit"), "{e}");
        // and the calibration's (its fields are typed, unknown ones refused: it stops earlier)
        let nested_maps = format!(
            "cameras:\n  c: {}1{}",
            "{a: ".repeat(50_000),
            "}".repeat(50_000)
        );
        for (what, text) in [
            ("seqs", format!("cameras: {deep}")),
            ("maps", nested_maps),
            ("bomb", bomb),
        ] {
            let e = Calibration::from_yaml(&text, "cal.yml")
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("cal.yml") && e.contains("not a calibration file"),
                "{what}: {e}"
            );
        }
        let bomb_in_a_field = crate::npy::tests::billion_laughs("cameras:\n  c:\n    dist");
        assert!(Calibration::from_yaml(&bomb_in_a_field, "cal.yml").is_err());
        assert!(t.elapsed().as_secs() < 5, "{:?}", t.elapsed());
        let dir = std::env::temp_dir().join(format!("ff-cal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("cal.yml");
        let f = std::fs::File::create(&file).unwrap();
        f.set_len(64 << 20).unwrap();
        let e = Calibration::load(&file).unwrap_err().to_string();
        assert!(
            e.contains("cal.yml") && e.contains("over 1048576 bytes"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 3000, failure_persistence: None, ..Default::default() })]

        /// The valid calibration's text with bytes flipped, inserted, removed or cut, and
        /// random text: a calibration or an error, never a panic.
        #[test]
        fn mutated_calibration_yaml_never_panics(
            ms in proptest::collection::vec(crate::npy::tests::mutation(), 1..5),
            noise in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..300),
        ) {
            crate::npy::tests::memory_limit();
            let mut b = YAML.as_bytes().to_vec();
            for m in &ms {
                crate::npy::tests::apply(&mut b, m);
            }
            if let Ok(cal) = Calibration::from_yaml(&String::from_utf8_lossy(&b), "cal.yml") {
                let _ = Calibration::from_yaml(&cal.to_yaml(), "again").unwrap();
            }
            let _ = Calibration::from_yaml(&String::from_utf8_lossy(&noise), "cal.yml");
        }
    }
}
