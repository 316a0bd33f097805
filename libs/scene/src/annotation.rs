//! The annotation file: named scene points per camera on one frame of one recording.
//!
//! ```yaml
//! version: 1
//! source: demos/demo_000.mcap     # the recording the frame came from
//! frame_index: 0                  # which frame of each camera
//! cameras:
//!   camera_1:
//!     width: 640
//!     height: 480
//!     image: scene.camera_1.png   # the annotated frame, beside this file
//!     stamp_ns: 1200000000
//!     points:
//!       - {name: cup_rim, u_px: 312.5, v_px: 201.0}
//!       - {name: plate, u_px: 410.0, v_px: 330.2, confidence: 0.42, needs_review: true}
//! ```
//!
//! `confidence` and `needs_review` are written by propagation; the annotator shows points that
//! need review in red. Names are unique within a camera; a name seen by two or more cameras is
//! one 3D point for the triangulator.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use opencv::core::Mat;
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

use crate::{Result, SceneError};

/// The format version this crate writes and reads.
pub const VERSION: u32 = 1;

/// One named point in one camera image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnnotatedPoint {
    /// Point name (`cup_rim`), shared across cameras.
    pub name: String,
    /// Column, pixels.
    pub u_px: f64,
    /// Row, pixels.
    pub v_px: f64,
    /// Confidence of an automatic placement (propagation), in [0, 1].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confidence: Option<f32>,
    /// Set when an automatic placement is doubtful: a person should check it.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub needs_review: bool,
}

/// The points of one camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraAnnotation {
    /// Image width the points refer to.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// The annotated frame as an image file, relative to the YAML's folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image: Option<String>,
    /// Capture stamp of the annotated frame, ns.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stamp_ns: Option<i64>,
    /// The points.
    #[serde(default)]
    pub points: Vec<AnnotatedPoint>,
}

/// A whole annotation file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Annotation {
    /// Format version (1).
    pub version: u32,
    /// The recording the frame came from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// Frame index within each camera stream.
    #[serde(default)]
    pub frame_index: u64,
    /// Points per camera id.
    pub cameras: BTreeMap<String, CameraAnnotation>,
}

/// The largest annotation file read.
pub const MAX_FILE_BYTES: u64 = 16 << 20;
/// The most cameras an annotation may name.
pub const MAX_CAMERAS: usize = 64;
/// The most points per camera.
pub const MAX_POINTS: usize = 4096;
/// The longest point name.
pub const MAX_NAME_CHARS: usize = 128;
/// The deepest nesting of an annotation file.
pub const MAX_DEPTH: usize = 16;
/// The longest side of an annotated frame.
pub const MAX_SIDE_PX: u32 = 16384;

/// A camera id is used in file names (`<stem>.<camera>.png`) and on web pages: 1 to 64 of
/// `A-Z a-z 0-9 _ - .`, not starting with a dot.
pub fn check_camera_name(cam: &str) -> std::result::Result<(), String> {
    let ok = !cam.is_empty()
        && cam.len() <= 64
        && !cam.starts_with('.')
        && cam
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'));
    if ok {
        Ok(())
    } else {
        Err(format!(
            "camera id {cam:?}: must be 1 to 64 of A-Z a-z 0-9 _ - . and not start with a dot (it names files)"
        ))
    }
}

impl Annotation {
    /// Parses and validates YAML; `origin` names the text in errors.
    pub fn from_yaml(text: &str, origin: &Path) -> Result<Self> {
        // libyaml is slow on deep flow nesting: refuse it first (an annotation nests 5 deep)
        feelforce_schemas::untrusted::check_yaml_nesting(text, MAX_DEPTH).map_err(|reason| {
            SceneError::Annotation {
                path: origin.to_path_buf(),
                reason,
            }
        })?;
        let a: Self = serde_yaml::from_str(text).map_err(|e| SceneError::Annotation {
            path: origin.to_path_buf(),
            reason: format!(
                "{e} (see feelforce-scene's annotation format; `feelforce annotate` writes it)"
            ),
        })?;
        a.validate().map_err(|reason| SceneError::Annotation {
            path: origin.to_path_buf(),
            reason,
        })?;
        Ok(a)
    }

    /// Reads and validates a file.
    pub fn load(path: &Path) -> Result<Self> {
        // at most MAX_FILE_BYTES are read, whatever the file's size says (a pipe, /dev/zero)
        let text =
            feelforce_schemas::untrusted::read_text_capped(path, MAX_FILE_BYTES).map_err(|e| {
                SceneError::Annotation {
                    path: path.to_path_buf(),
                    reason: format!(
                        "cannot read: {e} (make one with `feelforce annotate RECORDING --out FILE`)"
                    ),
                }
            })?;
        Self::from_yaml(&text, path)
    }

    /// The YAML text.
    pub fn to_yaml(&self) -> String {
        serde_yaml::to_string(self).unwrap_or_default()
    }

    /// Validates, then writes the file.
    pub fn save(&self, path: &Path) -> Result<()> {
        self.validate().map_err(|reason| SceneError::Annotation {
            path: path.to_path_buf(),
            reason,
        })?;
        let tmp = path.with_extension("yml.tmp");
        let err = |e: std::io::Error| SceneError::Annotation {
            path: path.to_path_buf(),
            reason: format!("cannot write: {e}"),
        };
        std::fs::write(&tmp, self.to_yaml()).map_err(err)?;
        std::fs::rename(&tmp, path).map_err(err)
    }

    /// Checks version, sizes, names and coordinates; the message says what to fix.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if self.version != VERSION {
            return Err(format!(
                "version {} is not supported (this feelforce reads version {VERSION})",
                self.version
            ));
        }
        if self.cameras.is_empty() {
            return Err("no cameras".into());
        }
        if self.cameras.len() > MAX_CAMERAS {
            return Err(format!(
                "{} cameras (at most {MAX_CAMERAS})",
                self.cameras.len()
            ));
        }
        for (cam, c) in &self.cameras {
            check_camera_name(cam)?;
            if c.width == 0 || c.height == 0 || c.width > MAX_SIDE_PX || c.height > MAX_SIDE_PX {
                return Err(format!(
                    "camera {cam}: image size {}x{} (each side 1 to {MAX_SIDE_PX} px)",
                    c.width, c.height
                ));
            }
            if c.points.len() > MAX_POINTS {
                return Err(format!(
                    "camera {cam}: {} points (at most {MAX_POINTS})",
                    c.points.len()
                ));
            }
            let mut seen = std::collections::BTreeSet::new();
            for p in &c.points {
                if p.name.trim().is_empty() {
                    return Err(format!("camera {cam}: a point without a name"));
                }
                if p.name.chars().count() > MAX_NAME_CHARS || p.name.chars().any(char::is_control) {
                    return Err(format!(
                        "camera {cam}: point name {:?} is longer than {MAX_NAME_CHARS} characters or holds control characters",
                        p.name
                    ));
                }
                if !seen.insert(p.name.as_str()) {
                    return Err(format!(
                        "camera {cam}: point name {:?} is used twice",
                        p.name
                    ));
                }
                let inside = p.u_px.is_finite()
                    && p.v_px.is_finite()
                    && p.u_px >= -0.5
                    && p.v_px >= -0.5
                    && p.u_px <= f64::from(c.width) - 0.5
                    && p.v_px <= f64::from(c.height) - 0.5;
                if !inside {
                    return Err(format!(
                        "camera {cam}: point {:?} at ({}, {}) lies outside the {}x{} image",
                        p.name, p.u_px, p.v_px, c.width, c.height
                    ));
                }
                if let Some(conf) = p.confidence
                    && !(0.0..=1.0).contains(&conf)
                {
                    return Err(format!(
                        "camera {cam}: point {:?} has confidence {conf}",
                        p.name
                    ));
                }
            }
        }
        Ok(())
    }

    /// Every point name, in order of first appearance (cameras in id order): the order of the
    /// tracker's output and of the 3D object points.
    pub fn point_names(&self) -> Vec<String> {
        let mut names: Vec<String> = Vec::new();
        for c in self.cameras.values() {
            for p in &c.points {
                if !names.contains(&p.name) {
                    names.push(p.name.clone());
                }
            }
        }
        names
    }

    /// Points that need review, as `(camera, name)`.
    pub fn needs_review(&self) -> Vec<(String, String)> {
        self.cameras
            .iter()
            .flat_map(|(cam, c)| {
                c.points
                    .iter()
                    .filter(|p| p.needs_review)
                    .map(move |p| (cam.clone(), p.name.clone()))
            })
            .collect()
    }

    /// The path of camera `camera`'s annotated frame, resolved against the YAML at `yaml`.
    pub fn image_path(&self, yaml: &Path, camera: &str) -> Option<PathBuf> {
        let file = self.cameras.get(camera)?.image.as_ref()?;
        Some(yaml.parent().unwrap_or(Path::new(".")).join(file))
    }

    /// Loads camera `camera`'s annotated frame (BGR), checking its size.
    pub fn load_image(&self, yaml: &Path, camera: &str) -> Result<Option<Mat>> {
        let Some(path) = self.image_path(yaml, camera) else {
            return Ok(None);
        };
        let c = &self.cameras[camera];
        let img = opencv::imgcodecs::imread(&path, opencv::imgcodecs::IMREAD_COLOR)?;
        if img.empty() {
            return Err(SceneError::Annotation {
                path: yaml.to_path_buf(),
                reason: format!(
                    "the annotated frame {} of camera {camera} cannot be read",
                    path.display()
                ),
            });
        }
        if img.cols() as u32 != c.width || img.rows() as u32 != c.height {
            return Err(SceneError::Annotation {
                path: yaml.to_path_buf(),
                reason: format!(
                    "the annotated frame {} is {}x{}, the annotation says {}x{}",
                    path.display(),
                    img.cols(),
                    img.rows(),
                    c.width,
                    c.height
                ),
            });
        }
        Ok(Some(img))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "version: 1\nsource: d.mcap\ncameras:\n  camera_1:\n    width: 640\n    height: 480\n    points:\n      - {name: a, u_px: 10, v_px: 20}\n      - {name: b, u_px: 30.5, v_px: 40, confidence: 0.3, needs_review: true}\n  camera_2:\n    width: 640\n    height: 480\n    points:\n      - {name: c, u_px: 1, v_px: 2}\n      - {name: a, u_px: 11, v_px: 21}\n";

    #[test]
    fn round_trips_and_orders_names_by_first_appearance() {
        let a = Annotation::from_yaml(GOOD, Path::new("x.yml")).expect("valid");
        assert_eq!(a.point_names(), ["a", "b", "c"]);
        assert_eq!(
            a.needs_review(),
            [("camera_1".to_string(), "b".to_string())]
        );
        let back = Annotation::from_yaml(&a.to_yaml(), Path::new("y.yml")).expect("round trip");
        assert_eq!(a, back);
    }

    #[test]
    fn bad_files_name_the_problem() {
        let cases = [
            (GOOD.replace("version: 1", "version: 7"), "version 7"),
            (
                GOOD.replace("u_px: 30.5", "u_px: 900"),
                "outside the 640x480",
            ),
            (GOOD.replace("name: c", "name: a"), "used twice"),
            (GOOD.replace("name: c", "name: ''"), "without a name"),
            (
                GOOD.replace(
                    "width: 640\n    height: 480\n    points:\n      - {name: c",
                    "widht: 640\n    height: 480\n    points:\n      - {name: c",
                ),
                "widht",
            ),
            ("cameras: [".to_string(), "x.yml"),
            // camera ids name files (`<stem>.<camera>.png`): no path in them
            (GOOD.replace("camera_2:", "../../etc:"), "camera id"),
            (GOOD.replace("camera_2:", "'a/b':"), "camera id"),
            (GOOD.replace("camera_2:", "'.hidden':"), "camera id"),
            (GOOD.replace("width: 640", "width: 4000000"), "each side"),
            (
                GOOD.replace("name: c", &format!("name: {}", "n".repeat(200))),
                "longer than",
            ),
        ];
        for (text, want) in cases {
            let e = Annotation::from_yaml(&text, Path::new("x.yml"))
                .expect_err(want)
                .to_string();
            assert!(e.contains(want) && e.contains("x.yml"), "{e} lacks {want}");
        }
    }
}
