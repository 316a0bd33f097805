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

impl MplModel {
    /// The hand for the cameras only, posed by the caller: no contacts (every geom of the
    /// model's `MPL` class neither collides nor is collided with), and none of the model's
    /// couplers, equality constraints or servos (they would fight the posed joints).
    pub fn for_cameras_only(&mut self) -> Result<()> {
        const COLLIDES: &str = "contype=\"2\" conaffinity=\"1\"";
        if !self.defaults.contains(COLLIDES) {
            return Err(SimError::Assets(format!(
                "the MPL hand's class MPL has no geom setting {COLLIDES}: another version of \
                 the model? (scripts/setup.sh fetches MyoSuite 3.0.0; run it again)"
            )));
        }
        self.defaults = self
            .defaults
            .replacen(COLLIDES, "contype=\"0\" conaffinity=\"0\"", 1);
        self.contact.clear();
        self.tendon.clear();
        self.equality.clear();
        self.actuator.clear();
        Ok(())
    }
}

/// The joints of a thumb-index pinch and their angles fully closed (radians): the thumb
/// abducted across the palm, the index bent toward it, the other fingers curled.
pub const PINCH_CLOSED: [(&str, f64); 16] = [
    ("prosthesis/thumb_ABD", 1.3),
    ("prosthesis/thumb_MCP", 0.45),
    ("prosthesis/thumb_PIP", 0.4),
    ("prosthesis/thumb_DIP", 0.3),
    ("prosthesis/index_MCP", 0.75),
    ("prosthesis/index_PIP", 0.8),
    ("prosthesis/index_DIP", 0.55),
    ("prosthesis/middle_MCP", 1.2),
    ("prosthesis/middle_PIP", 1.3),
    ("prosthesis/middle_DIP", 0.9),
    ("prosthesis/ring_MCP", 1.2),
    ("prosthesis/ring_PIP", 1.3),
    ("prosthesis/ring_DIP", 0.9),
    ("prosthesis/pinky_MCP", 1.2),
    ("prosthesis/pinky_PIP", 1.3),
    ("prosthesis/pinky_DIP", 0.9),
];

/// The pinch closed by `s` (0: the hand open, 1: [`PINCH_CLOSED`], the thumb and index tips
/// together): every joint at `s` of its closed angle.
pub fn pinch_posture(s: f64) -> Vec<(&'static str, f64)> {
    let s = s.clamp(0.0, 1.0);
    PINCH_CLOSED.iter().map(|(n, q)| (*n, q * s)).collect()
}

/// Index of the thumb tip and the index tip in [`LANDMARKS`].
pub const THUMB_TIP: usize = 4;
/// See [`THUMB_TIP`].
pub const INDEX_TIP: usize = 8;

/// The pinch frame of a posed hand, from its landmarks (any frame): the origin between the
/// thumb and index tips, y from the thumb tip to the index tip, z from the wrist toward the
/// tips (orthogonal to y), x = y cross z. The synthetic human hand's frame is the same (its
/// thumb at -y, its fingers along z), so one is put on the other by this frame.
pub fn pinch_frame(lm: &[Point3<f64>]) -> Option<nalgebra::Isometry3<f64>> {
    let (t, i, w) = (lm.get(THUMB_TIP)?, lm.get(INDEX_TIP)?, lm.first()?);
    let mid = nalgebra::center(t, i);
    let y = (i - t).try_normalize(1e-9)?;
    let toward = mid - w;
    let z = (toward - y * toward.dot(&y)).try_normalize(1e-9)?;
    let x = y.cross(&z);
    let r = nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]);
    Some(nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::from(mid.coords),
        nalgebra::UnitQuaternion::from_rotation_matrix(&r),
    ))
}

/// The pinch measured on the model: for closures `s` from 0 to 1, the tips' distance and the
/// pinch frame in the mount's frame. [`PinchTable::mount_for`] gives the closure and the
/// mount's pose that put the tips `distance_m` apart with the pinch frame at a pose.
#[derive(Debug, Clone, PartialEq)]
pub struct PinchTable {
    /// (closure, tip distance m, mount_from_pinch), closure increasing.
    pub rows: Vec<(f64, f64, nalgebra::Isometry3<f64>)>,
}

impl PinchTable {
    /// The tips' closest and farthest distance over the pinch, metres (None: no rows).
    pub fn tip_distance_range_m(&self) -> Option<(f64, f64)> {
        let d = self.rows.iter().map(|r| r.1);
        let lo = d.clone().fold(f64::INFINITY, f64::min);
        let hi = d.fold(f64::NEG_INFINITY, f64::max);
        (lo <= hi).then_some((lo, hi))
    }

    /// The closure whose tip distance is nearest `distance_m` (linear between rows, the
    /// ends clamped; the distance falls as the pinch closes), with its mount_from_pinch.
    pub fn closure_for(&self, distance_m: f64) -> (f64, nalgebra::Isometry3<f64>) {
        let r = &self.rows;
        let Some(&first) = r.first() else {
            // no rows: the hand open at the mount (a table is measured with 41)
            return (0.0, nalgebra::Isometry3::identity());
        };
        if !distance_m.is_finite() || distance_m >= first.1 {
            return (first.0, first.2);
        }
        for w in r.windows(2) {
            let (a, b) = (w[0], w[1]);
            if distance_m <= a.1 && distance_m >= b.1 {
                let f = if (a.1 - b.1).abs() < 1e-12 {
                    0.0
                } else {
                    (a.1 - distance_m) / (a.1 - b.1)
                };
                let t = a.2.translation.vector.lerp(&b.2.translation.vector, f);
                let q = a.2.rotation.slerp(&b.2.rotation, f);
                return (
                    a.0 + f * (b.0 - a.0),
                    nalgebra::Isometry3::from_parts(nalgebra::Translation3::from(t), q),
                );
            }
        }
        let last = r[r.len() - 1];
        (last.0, last.2)
    }

    /// The closure and the world pose of the mount that put the pinch frame at
    /// `world_from_pinch` with the tips `distance_m` apart.
    pub fn mount_for(
        &self,
        world_from_pinch: &nalgebra::Isometry3<f64>,
        distance_m: f64,
    ) -> (f64, nalgebra::Isometry3<f64>) {
        let (s, mount_from_pinch) = self.closure_for(distance_m);
        (s, world_from_pinch * mount_from_pinch.inverse())
    }
}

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
    fn the_pinch_table_interpolates_and_clamps() {
        let at = |x: f64| {
            nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::new(x, 0.0, 0.0),
                nalgebra::UnitQuaternion::identity(),
            )
        };
        let t = PinchTable {
            rows: vec![
                (0.0, 0.10, at(0.0)),
                (0.5, 0.06, at(1.0)),
                (1.0, 0.02, at(2.0)),
            ],
        };
        let (s, m) = t.closure_for(0.08);
        assert!((s - 0.25).abs() < 1e-12 && (m.translation.x - 0.5).abs() < 1e-12);
        assert_eq!(t.closure_for(0.5).0, 0.0);
        assert_eq!(t.closure_for(0.0).0, 1.0);
        assert_eq!(t.closure_for(f64::NAN).0, 0.0);
        // the mount goes where the pinch frame lands
        let w = nalgebra::Isometry3::translation(1.0, 2.0, 3.0);
        let (_, mount) = t.mount_for(&w, 0.06);
        assert!(((mount * at(1.0)).translation.vector - w.translation.vector).norm() < 1e-12);
    }

    #[test]
    fn the_pinch_frame_has_the_thumb_at_minus_y_and_the_fingers_along_z() {
        let mut lm = vec![Point3::origin(); 21];
        lm[0] = Point3::new(0.0, 0.0, -0.1);
        lm[THUMB_TIP] = Point3::new(0.0, -0.02, 0.0);
        lm[INDEX_TIP] = Point3::new(0.0, 0.02, 0.0);
        let f = pinch_frame(&lm).unwrap();
        assert!(f.translation.vector.norm() < 1e-12);
        assert!(f.rotation.angle() < 1e-9, "{:?}", f.rotation);
        lm[INDEX_TIP] = lm[THUMB_TIP];
        assert!(pinch_frame(&lm).is_none());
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
