//! The MPL (Modular Prosthetic Limb) left hand as a human hand for the cameras: MyoSuite's
//! MuJoCo model (MyoHub/MPL_sim v0.2.1, Apache-2.0; `scripts/setup.sh` unpacks its
//! `assets/handL_chain.xml`, `assets/handL_assets.xml` and `meshes/mplL/*.stl` into `mpl/`
//! beside the Panda model). Five fingers of four links, the thumb and index with their own joint
//! ranges; drawn in a skin colour, so that a hand detector trained on people (MediaPipe) finds
//! it.
//!
//! [`MplModel::load`] reads the two files and keeps their sections as MJCF text for the scene
//! (mesh files made absolute, the model's `compiler` dropped); [`MplModel::landmarks`] gives
//! MediaPipe's 21 hand landmarks of a posed hand from its links' frames (the truth a detector's
//! keypoints are measured against).

use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};

use crate::{Result, SimError};

/// The folder under the Panda assets where the set-up unpacks the MPL hand.
pub const MPL_DIR: &str = "mpl";

/// The body the hand's forearm hangs from in the scene.
pub const MOUNT: &str = "mpl_mount";

/// Skin colour of the hand's geoms (rgba).
pub const SKIN_RGBA: &str = "0.86 0.64 0.52 1";

/// The MPL hand's MJCF sections.
#[derive(Debug, Clone, PartialEq)]
pub struct MplModel {
    /// `<default>` children (the model's classes, `MPL` in skin colour).
    pub defaults: String,
    /// `<asset>` children (meshes by absolute path, materials).
    pub assets: String,
    /// `<contact>` children.
    pub contact: String,
    /// `<tendon>` children (the finger joints' couplers).
    pub tendon: String,
    /// `<equality>` children.
    pub equality: String,
    /// `<actuator>` children (position servos on the wrist, thumb and fingers).
    pub actuator: String,
    /// The body tree, from `prosthesis/forearm`.
    pub body: String,
}

fn parse_err(path: &Path, why: impl std::fmt::Display) -> SimError {
    SimError::Assets(format!(
        "{}: {why} (the MPL hand of scripts/setup.sh; run it again)",
        path.display()
    ))
}

fn section(src: &str, root: roxmltree::Node<'_, '_>, tag: &str) -> Vec<String> {
    root.children()
        .filter(|c| c.has_tag_name(tag))
        .flat_map(|p| p.children().filter(|c| c.is_element()))
        .map(|c| src[c.range()].to_string())
        .collect()
}

impl MplModel {
    /// The model in `dir` (`<panda assets>/mpl`).
    pub fn load(dir: &Path) -> Result<Self> {
        let assets_path = dir.join("assets/handL_assets.xml");
        let chain_path = dir.join("assets/handL_chain.xml");
        let read = |p: &PathBuf| {
            std::fs::read_to_string(p).map_err(|e| parse_err(p, format!("not readable: {e}")))
        };
        let (asrc, csrc) = (read(&assets_path)?, read(&chain_path)?);
        let adoc = roxmltree::Document::parse(&asrc).map_err(|e| parse_err(&assets_path, e))?;
        let cdoc = roxmltree::Document::parse(&csrc).map_err(|e| parse_err(&chain_path, e))?;
        let (ar, cr) = (adoc.root_element(), cdoc.root_element());
        let meshes = dir.join("meshes/mplL");
        let mut assets = Vec::new();
        for a in ar
            .children()
            .filter(|c| c.has_tag_name("asset"))
            .flat_map(|p| p.children().filter(|c| c.is_element()))
        {
            let text = &asrc[a.range()];
            match (a.tag_name().name(), a.attribute("file")) {
                ("mesh", Some(f)) => {
                    let name = Path::new(f)
                        .file_name()
                        .ok_or_else(|| parse_err(&assets_path, format!("mesh file {f:?}")))?;
                    let file = meshes.join(name);
                    if !file.is_file() {
                        return Err(parse_err(&file, "missing"));
                    }
                    assets.push(text.replacen(
                        &format!("file=\"{f}\""),
                        &format!("file=\"{}\"", file.display()),
                        1,
                    ));
                }
                _ => assets.push(text.to_string()),
            }
        }
        let defaults: Vec<String> = section(&asrc, ar, "default")
            .into_iter()
            .map(|d| {
                if d.contains("class=\"MPL\"") {
                    d.replacen("rgba=\".9 .9 2 1\"", &format!("rgba=\"{SKIN_RGBA}\""), 1)
                } else {
                    d
                }
            })
            .collect();
        let body = cr
            .children()
            .find(|c| c.has_tag_name("body"))
            .ok_or_else(|| parse_err(&chain_path, "no body"))?;
        if body.attribute("name") != Some("prosthesis/forearm") {
            return Err(parse_err(&chain_path, "the body is not prosthesis/forearm"));
        }
        let join = |v: Vec<String>| v.join("\n    ");
        Ok(Self {
            defaults: join(defaults),
            assets: join(assets),
            contact: join(section(&asrc, ar, "contact")),
            tendon: join(section(&asrc, ar, "tendon")),
            equality: join(section(&asrc, ar, "equality")),
            actuator: join(section(&asrc, ar, "actuator")),
            body: csrc[body.range()].to_string(),
        })
    }
}

/// Where each of MediaPipe's 21 landmarks sits on the MPL hand: a link (body) and a point in
/// its frame. The wrist is the palm's root; each finger's MCP, PIP and DIP are its links' joint
/// origins; a tip lies past the distal pad's site, at the end of the distal link. The MPL thumb
/// has one joint more than a person's: CMC, MCP and IP are taken as thumb0-thumb2 (thumb1-thumb3
/// gave a larger mean distance to the detector's landmarks in `feelforce sim hand-check`: 8.4
/// against 7.9 px over the same 20 views).
pub const LANDMARKS: [(&str, [f64; 3]); 21] = [
    ("prosthesis/palm", [0.0, 0.0, 0.0]),
    ("prosthesis/thumb0", [0.0, 0.0, 0.0]),
    ("prosthesis/thumb1", [0.0, 0.0, 0.0]),
    ("prosthesis/thumb2", [0.0, 0.0, 0.0]),
    ("prosthesis/thumb3", [-0.027, -0.004, 0.0]),
    ("prosthesis/index1", [0.0, 0.0, 0.0]),
    ("prosthesis/index2", [0.0, 0.0, 0.0]),
    ("prosthesis/index3", [0.0, 0.0, 0.0]),
    ("prosthesis/index3", [0.0, -0.022, -0.002]),
    ("prosthesis/middle1", [0.0, 0.0, 0.0]),
    ("prosthesis/middle2", [0.0, 0.0, 0.0]),
    ("prosthesis/middle3", [0.0, 0.0, 0.0]),
    ("prosthesis/middle3", [0.0, -0.022, -0.002]),
    ("prosthesis/ring1", [0.0, 0.0, 0.0]),
    ("prosthesis/ring2", [0.0, 0.0, 0.0]),
    ("prosthesis/ring3", [0.0, 0.0, 0.0]),
    ("prosthesis/ring3", [0.0, -0.020, -0.002]),
    ("prosthesis/pinky1", [0.0, 0.0, 0.0]),
    ("prosthesis/pinky2", [0.0, 0.0, 0.0]),
    ("prosthesis/pinky3", [0.0, 0.0, 0.0]),
    ("prosthesis/pinky3", [0.0, -0.020, -0.002]),
];

/// MediaPipe's landmarks (world frame) from the links' poses, looked up by `pose(body)`.
pub fn landmarks(
    pose: impl Fn(&str) -> Result<nalgebra::Isometry3<f64>>,
) -> Result<Vec<Point3<f64>>> {
    LANDMARKS
        .iter()
        .map(|(b, p)| Ok(pose(b)? * Point3::from(Vector3::from(*p))))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("ff-mpl-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("assets")).unwrap();
        std::fs::create_dir_all(d.join("meshes/mplL")).unwrap();
        d
    }

    const ASSETS: &str = r#"<mujocoinclude><compiler meshdir=".."/>
  <default><default class="MPL"><geom rgba=".9 .9 2 1"/></default></default>
  <asset><mesh name="prosthesis/palm" file="../MPL_sim/meshes/mplL/palm_left.stl"/>
    <material name="m" rgba="1 1 1 1"/></asset>
  <actuator><position name="a" joint="j"/></actuator></mujocoinclude>"#;

    #[test]
    fn the_model_is_read_with_absolute_meshes_and_skin() {
        let d = folder("ok");
        std::fs::write(d.join("assets/handL_assets.xml"), ASSETS).unwrap();
        std::fs::write(
            d.join("assets/handL_chain.xml"),
            r#"<mujocoinclude><body name="prosthesis/forearm"><geom type="sphere" size="0.01"/></body></mujocoinclude>"#,
        )
        .unwrap();
        std::fs::write(d.join("meshes/mplL/palm_left.stl"), b"solid").unwrap();
        let m = MplModel::load(&d).unwrap();
        assert!(
            m.assets.contains(&format!(
                "file=\"{}\"",
                d.join("meshes/mplL/palm_left.stl").display()
            )),
            "{}",
            m.assets
        );
        assert!(m.defaults.contains(SKIN_RGBA), "{}", m.defaults);
        assert!(!m.defaults.contains("compiler") && !m.assets.contains("compiler"));
        assert!(m.body.starts_with("<body name=\"prosthesis/forearm\""));
        assert!(m.actuator.contains("position"));
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn a_missing_or_damaged_model_names_the_file_and_the_set_up() {
        let d = folder("bad");
        let e = MplModel::load(&d).unwrap_err().to_string();
        assert!(
            e.contains("handL_assets.xml") && e.contains("setup.sh"),
            "{e}"
        );
        std::fs::write(d.join("assets/handL_assets.xml"), ASSETS).unwrap();
        std::fs::write(d.join("assets/handL_chain.xml"), "<mujocoinclude><body").unwrap();
        let e = MplModel::load(&d).unwrap_err().to_string();
        assert!(e.contains("handL_chain.xml"), "{e}");
        // a mesh the model names but the folder lacks
        std::fs::write(
            d.join("assets/handL_chain.xml"),
            r#"<mujocoinclude><body name="prosthesis/forearm"/></mujocoinclude>"#,
        )
        .unwrap();
        let e = MplModel::load(&d).unwrap_err().to_string();
        assert!(e.contains("palm_left.stl") && e.contains("missing"), "{e}");
        std::fs::write(d.join("meshes/mplL/palm_left.stl"), b"solid").unwrap();
        std::fs::write(
            d.join("assets/handL_chain.xml"),
            r#"<mujocoinclude><body name="other"/></mujocoinclude>"#,
        )
        .unwrap();
        let e = MplModel::load(&d).unwrap_err().to_string();
        assert!(e.contains("prosthesis/forearm"), "{e}");
        std::fs::remove_dir_all(&d).ok();
    }
}
