//! `feelforce sim hand-check`: the MPL hand (feelforce-sim's `mpl`) posed where the demos
//! grasp, in three postures and turned about its pointing axis, rendered by both simulated
//! cameras and run through the hand detector (MediaPipe's models on ONNX Runtime, every frame
//! on its own): how often it finds the hand, and how far its 21 landmarks are from the model's
//! own joints projected into the image.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use feelforce_hands::{Complexity, DetectorConfig, HandDetector, Mode};
use feelforce_schemas::{Header, Image, ImageEncoding};
use feelforce_sim::{PandaAssets, SceneSpec, Sim};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

#[derive(Debug, clap::Args)]
pub struct HandCheckArgs {
    /// Hand models: full or lite.
    #[arg(long, default_value = "full", value_parser = ["full", "lite"])]
    pub complexity: String,
    /// Turns of the palm about the fingers' direction, degrees (comma separated; 0: the palm
    /// up for a level hand, toward the cameras' side for a hand pointing down).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0,45,90,135,180,225,270,315"
    )]
    pub roll_deg: Vec<f64>,
    /// Which ways the fingers point: robot (-x), down (-z), across (+y) (comma separated).
    #[arg(long, value_delimiter = ',', default_value = "robot,down,across", value_parser = ["robot", "down", "across"])]
    pub pointing: Vec<String>,
    /// Move both cameras toward the point they look at by this factor (1: the simulator's
    /// calibrated cameras, about 1.9 m from it; 0.5: half that).
    #[arg(long, default_value_t = 1.0)]
    pub camera_distance: f64,
    /// Also write the CSV of every view here.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Also write every view as a PNG into this folder, and a copy (`.marked.png`) with the
    /// model's landmarks in green and the detector's in red.
    #[arg(long)]
    pub images: Option<PathBuf>,
}

/// A hand posture: the MPL's joint angles, radians.
pub struct Posture {
    /// Its name.
    pub name: &'static str,
    /// Joint angles.
    pub joints: Vec<(String, f64)>,
}

/// Open; a half-closed pinch; a pinch (thumb and index tips together, the other fingers
/// curled): the postures of a grasp (feelforce-sim's `mpl::pinch_posture`).
pub fn postures() -> Vec<Posture> {
    let pinch = |s: f64| -> Vec<(String, f64)> {
        feelforce_sim::mpl::pinch_posture(s)
            .into_iter()
            .map(|(n, q)| (n.to_string(), q))
            .collect()
    };
    vec![
        Posture {
            name: "open",
            joints: pinch(0.0),
        },
        Posture {
            name: "half pinch",
            joints: pinch(0.5),
        },
        Posture {
            name: "pinch",
            joints: pinch(1.0),
        },
    ]
}

/// Which way the fingers point (world frame): at the robot (-x), down at the table (-z), or
/// across the table (+y).
pub fn pointing(name: &str) -> Option<Vector3<f64>> {
    match name {
        "robot" => Some(-Vector3::x()),
        "down" => Some(-Vector3::z()),
        "across" => Some(Vector3::y()),
        _ => None,
    }
}

/// The hand's own axes in its mount's frame (the model posed open, wrist straight): the palm
/// centre, the pointing direction (palm to the middle finger's knuckle) and a normal of the
/// palm (pointing x index-to-pinky).
pub struct HandAxes {
    pub palm: Vector3<f64>,
    pub point: Vector3<f64>,
    pub normal: Vector3<f64>,
}

impl HandAxes {
    /// Measured on `sim` with the mount at the identity.
    pub fn measure(sim: &Sim) -> anyhow::Result<Self> {
        let p =
            |b: &str| -> anyhow::Result<Vector3<f64>> { Ok(sim.body_pose(b)?.translation.vector) };
        let palm = p("prosthesis/palm")?;
        let point = (p("prosthesis/middle1")? - palm).normalize();
        let across = p("prosthesis/index1")? - p("prosthesis/pinky1")?;
        let normal = point.cross(&across).normalize();
        Ok(Self {
            palm,
            point,
            normal,
        })
    }

    /// The mount's pose that puts the palm centre at `at_m` (world), the fingers along
    /// `point_w`, and the palm's normal (pointing x index-to-pinky) turned by `roll` about them
    /// from the reference (up for a level hand, toward +x, the cameras' side, for a hand
    /// pointing down).
    pub fn mount(
        &self,
        at_m: Vector3<f64>,
        point_w: Vector3<f64>,
        roll_rad: f64,
    ) -> Isometry3<f64> {
        let d = point_w.normalize();
        let reference = if d.z.abs() > 0.9 {
            Vector3::x()
        } else {
            Vector3::z()
        };
        let n0 = (reference - d * reference.dot(&d)).normalize();
        let n = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(d), roll_rad) * n0;
        let hand = nalgebra::Matrix3::from_columns(&[
            self.point,
            self.normal,
            self.point.cross(&self.normal),
        ]);
        let world = nalgebra::Matrix3::from_columns(&[d, n, d.cross(&n)]);
        let r = UnitQuaternion::from_matrix(&(world * hand.transpose()));
        Isometry3::from_parts(Translation3::from(at_m - r * self.palm), r)
    }
}

/// Where the palm is put: 20 cm above the table in front of the robot, where it grasps.
pub const PALM_AT_M: [f64; 3] = [0.55, 0.0, 0.6];

/// One view's result.
pub struct View {
    pub posture: &'static str,
    pub roll_deg: f64,
    pub pointing: String,
    pub camera: String,
    /// The landmarks' mean distance to the truth, px, when the hand was found.
    pub error_px: Option<f64>,
    /// How many of the true landmarks lie inside the image.
    pub in_view: usize,
}

pub fn run(a: &HandCheckArgs) -> anyhow::Result<Vec<View>> {
    if !(a.camera_distance.is_finite() && a.camera_distance > 0.1 && a.camera_distance <= 2.0) {
        anyhow::bail!(
            "--camera-distance {}: a factor from 0.1 to 2",
            a.camera_distance
        );
    }
    if let Some(r) = a.roll_deg.iter().find(|r| !r.is_finite()) {
        anyhow::bail!("--roll-deg {r}: angles must be finite numbers of degrees");
    }
    let assets = PandaAssets::from_env()?;
    let complexity = if a.complexity == "lite" {
        Complexity::Lite
    } else {
        Complexity::Full
    };
    let mut det = HandDetector::from_env(DetectorConfig {
        complexity,
        mode: Mode::Static,
        ..DetectorConfig::default()
    })?;
    let axes = {
        let spec = SceneSpec {
            boxes: vec![],
            mpl_hand: Some(Isometry3::identity()),
            ..SceneSpec::default()
        };
        HandAxes::measure(&Sim::new(&assets, &spec).context("the scene with the MPL hand")?)?
    };
    let mut views = Vec::new();
    for pointing_name in &a.pointing {
        let dir = pointing(pointing_name)
            .with_context(|| format!("--pointing {pointing_name}: robot, down or across"))?;
        for &roll in &a.roll_deg {
            let mut spec = SceneSpec {
                boxes: vec![],
                mpl_hand: Some(axes.mount(Vector3::from(PALM_AT_M), dir, roll.to_radians())),
                ..SceneSpec::default()
            };
            for c in &mut spec.cameras {
                for k in 0..3 {
                    c.pos_m[k] = c.target_m[k] + a.camera_distance * (c.pos_m[k] - c.target_m[k]);
                }
            }
            let calib = feelforce_sim::observe::calibration(&spec)?;
            let base_from_world = feelforce_sim::observe::world_from_base(&spec).inverse();
            let mut sim = Sim::new(&assets, &spec).context("the scene with the MPL hand")?;
            for p in postures() {
                let joints: Vec<(&str, f64)> =
                    p.joints.iter().map(|(n, q)| (n.as_str(), *q)).collect();
                sim.set_joint_positions(&joints)?;
                let truth = feelforce_sim::mpl::landmarks(|b| sim.body_pose(b))?;
                let frames = sim.render_all(feelforce_sim::Channels::Bgr)?;
                let (w, h) = spec.image_px;
                for (cam, data) in sim.camera_names().into_iter().zip(frames) {
                    let camera = calib
                        .cameras
                        .get(&cam)
                        .with_context(|| format!("no calibration of {cam}"))?;
                    let px: Vec<Option<nalgebra::Point2<f64>>> = truth
                        .iter()
                        .map(|t| camera.project(&(base_from_world * t)))
                        .collect();
                    let in_view = px
                        .iter()
                        .flatten()
                        .filter(|p| p.x >= 0.0 && p.y >= 0.0 && p.x < w as f64 && p.y < h as f64)
                        .count();
                    let image = Image {
                        header: Header::new(0, cam.clone()),
                        encoding: ImageEncoding::Bgr8,
                        width: w,
                        height: h,
                        data,
                    };
                    let mat = feelforce_vision::convert::mat_view(&image)?;
                    let found = det.detect(&mat)?;
                    if let Some(dir) = &a.images {
                        let name = format!(
                            "{}_{pointing_name}_{roll}_{cam}.png",
                            p.name.replace(' ', "-")
                        );
                        write_view(&dir.join(name), &mat, &px, found.as_ref())?;
                    }
                    let error_px = found.map(|hand| {
                        let d: Vec<f64> = hand
                            .landmarks_px
                            .iter()
                            .zip(&px)
                            .filter_map(|(l, t)| {
                                t.map(|t| {
                                    ((f64::from(l[0]) - t.x).powi(2)
                                        + (f64::from(l[1]) - t.y).powi(2))
                                    .sqrt()
                                })
                            })
                            .collect();
                        d.iter().sum::<f64>() / d.len().max(1) as f64
                    });
                    views.push(View {
                        posture: p.name,
                        roll_deg: roll,
                        pointing: pointing_name.clone(),
                        camera: cam,
                        error_px,
                        in_view,
                    });
                }
            }
        }
    }
    print!("{}", table(&views));
    if let Some(path) = &a.csv {
        let mut s = String::from("posture,pointing,roll_deg,camera,found,error_px,in_view\n");
        for v in &views {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{}",
                v.posture,
                v.pointing,
                v.roll_deg,
                v.camera,
                v.error_px.is_some(),
                v.error_px.map(|e| format!("{e:.2}")).unwrap_or_default(),
                v.in_view
            );
        }
        std::fs::write(path, s).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(views)
}

/// Hit rate and mean landmark error per posture and pointing (markdown).
pub fn table(views: &[View]) -> String {
    let mut rows: Vec<(&str, &str)> = Vec::new();
    for v in views {
        if !rows.contains(&(v.posture, v.pointing.as_str())) {
            rows.push((v.posture, v.pointing.as_str()));
        }
    }
    let mut s = String::from(
        "| posture | fingers point | found (views) | landmark error when found (px, mean) |\n|---|---|---:|---:|\n",
    );
    for (p, t) in rows {
        let here: Vec<&View> = views
            .iter()
            .filter(|v| v.posture == p && v.pointing == t)
            .collect();
        let errs: Vec<f64> = here.iter().filter_map(|v| v.error_px).collect();
        let mean = if errs.is_empty() {
            "-".to_string()
        } else {
            format!("{:.1}", errs.iter().sum::<f64>() / errs.len() as f64)
        };
        let _ = writeln!(s, "| {p} | {t} | {}/{} | {mean} |", errs.len(), here.len());
    }
    let found = views.iter().filter(|v| v.error_px.is_some()).count();
    let _ = writeln!(s, "| **all** | | {found}/{} | |", views.len());
    s
}

/// The view as it is, and a copy (`.marked.png`) with the true landmarks (green) and the
/// detected ones (red).
fn write_view(
    path: &std::path::Path,
    image: &feelforce_vision::opencv::core::Mat,
    truth: &[Option<nalgebra::Point2<f64>>],
    found: Option<&feelforce_hands::Hand>,
) -> anyhow::Result<()> {
    use feelforce_vision::opencv::{core, imgcodecs, imgproc, prelude::*};
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let write = |p: &std::path::Path, m: &core::Mat| -> anyhow::Result<()> {
        if !imgcodecs::imwrite_def(p.display().to_string().as_str(), m)? {
            anyhow::bail!("writing {}", p.display());
        }
        Ok(())
    };
    write(path, image)?;
    let mut out = image.try_clone()?;
    let dot = |out: &mut core::Mat, x: f64, y: f64, c: core::Scalar| {
        imgproc::circle(
            out,
            core::Point::new(x.round() as i32, y.round() as i32),
            3,
            c,
            -1,
            imgproc::LINE_AA,
            0,
        )
    };
    for t in truth.iter().flatten() {
        dot(&mut out, t.x, t.y, core::Scalar::new(0.0, 200.0, 0.0, 0.0))?;
    }
    if let Some(h) = found {
        for l in &h.landmarks_px {
            dot(
                &mut out,
                f64::from(l[0]),
                f64::from(l[1]),
                core::Scalar::new(0.0, 0.0, 230.0, 0.0),
            )?;
        }
    }
    write(&path.with_extension("marked.png"), &out)
}
