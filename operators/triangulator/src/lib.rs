//! # triangulator: 2D keypoints of N cameras -> 3D points
//!
//! [`Triangulator::push`] takes `keypoints_2d` messages from any number of inputs; the camera
//! is the message's `frame_id`, looked up in the calibration file. Messages of the cameras are
//! matched by capture stamp (within `sync_ms`, never by arrival order). For each matched set,
//! every point seen (visible, confidence >= `min_confidence`) by at least two cameras is
//! triangulated (undistortion, DLT, optional weights and refinement); a point seen by fewer is
//! marked invalid, never invented. The output `points_3d` carries the per-point mean
//! reprojection error.
#![warn(missing_docs)]

use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;

use clap::Parser;
use feelforce_geometry::triangulate::{Observation, TriangulateOptions, triangulate};
use feelforce_geometry::{Calibration, GeometryError};
use feelforce_node::{Ctx, Flow, Message, Node, NodeDef, Port, PortKind};
use feelforce_schemas::ArrowMessage;
use feelforce_schemas::{Header, Keypoints2d, Point3dObs, Points3d};
use nalgebra::{Point2, Point3};

/// Configuration (env `FF_TRIANGULATOR_*`).
#[derive(Debug, Clone, Parser)]
#[command(name = "ff-triangulator")]
pub struct Config {
    /// Calibration YAML (see feelforce-geometry's calibration format).
    #[arg(long, env = "FF_TRIANGULATOR_CALIBRATION")]
    pub calibration: PathBuf,
    /// Cameras to combine (comma-separated); default: every camera of the calibration.
    #[arg(long, env = "FF_TRIANGULATOR_CAMERAS", value_delimiter = ',')]
    pub cameras: Option<Vec<String>>,
    /// Largest stamp difference between the views of one set, milliseconds.
    #[arg(long, env = "FF_TRIANGULATOR_SYNC_MS", default_value_t = 20.0)]
    pub sync_ms: f64,
    /// Ignore 2D points below this confidence.
    #[arg(long, env = "FF_TRIANGULATOR_MIN_CONFIDENCE", default_value_t = 0.5)]
    pub min_confidence: f32,
    /// Refine each point by minimising the reprojection error.
    #[arg(long, env = "FF_TRIANGULATOR_REFINE", default_value_t = true, action = clap::ArgAction::Set)]
    pub refine: bool,
    /// Weight views by detector confidence.
    #[arg(long, env = "FF_TRIANGULATOR_WEIGHTED", default_value_t = true, action = clap::ArgAction::Set)]
    pub weighted: bool,
}

impl Config {
    /// Checks every value before the calibration is read: an error names the variable, the
    /// value given and the allowed range (a NaN confidence ignored every point).
    pub fn validate(&self) -> Result<(), TriangulatorError> {
        use feelforce_node::check;
        check::in_range("FF_TRIANGULATOR_SYNC_MS", self.sync_ms, 0.0, 1000.0)
            .and(check::in_range(
                "FF_TRIANGULATOR_MIN_CONFIDENCE",
                self.min_confidence,
                0.0,
                1.0,
            ))
            .map_err(TriangulatorError::Config)?;
        if let Some(cams) = &self.cameras {
            let mut seen = std::collections::BTreeSet::new();
            for c in cams {
                if c.trim().is_empty() || !seen.insert(c.as_str()) {
                    return Err(TriangulatorError::Config(format!(
                        "FF_TRIANGULATOR_CAMERAS={}: each camera once, none empty",
                        cams.join(",")
                    )));
                }
            }
            if cams.len() < 2 {
                return Err(TriangulatorError::Config(format!(
                    "FF_TRIANGULATOR_CAMERAS={}: triangulation needs at least two cameras",
                    cams.join(",")
                )));
            }
        }
        Ok(())
    }
}

/// Errors of the triangulator.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TriangulatorError {
    /// The calibration file is missing or invalid, or lacks a camera.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// The views of one set disagree on the point set.
    #[error("views of one set disagree: {0}")]
    Mismatch(String),
    /// A configuration value is out of range.
    #[error("{0}")]
    Config(String),
}

/// Matches views by stamp and triangulates.
pub struct Triangulator {
    calibration: Calibration,
    cameras: Vec<String>,
    tolerance_ns: i64,
    options: TriangulateOptions,
    min_confidence: f32,
    pending: BTreeMap<String, VecDeque<Keypoints2d>>,
}

const PENDING_PER_CAMERA: usize = 64;

impl Triangulator {
    /// Checks the configuration and loads the calibration.
    pub fn new(cfg: &Config) -> Result<Self, TriangulatorError> {
        cfg.validate()?;
        let calibration = Calibration::load(&cfg.calibration)?;
        Self::with_calibration(calibration, cfg)
    }

    /// Like [`Self::new`] with a calibration already loaded.
    pub fn with_calibration(
        calibration: Calibration,
        cfg: &Config,
    ) -> Result<Self, TriangulatorError> {
        let cameras = match &cfg.cameras {
            Some(c) => c.clone(),
            None => calibration.cameras.keys().cloned().collect(),
        };
        for c in &cameras {
            calibration.camera(c)?;
        }
        if cameras.len() < 2 {
            return Err(TriangulatorError::Config(format!(
                "triangulation needs at least two cameras; FF_TRIANGULATOR_CAMERAS / the calibration give {cameras:?}"
            )));
        }
        cfg.validate()?;
        Ok(Self {
            calibration,
            cameras,
            tolerance_ns: (cfg.sync_ms * 1e6) as i64,
            options: TriangulateOptions {
                refine: cfg.refine,
                weighted: cfg.weighted,
            },
            min_confidence: cfg.min_confidence,
            pending: BTreeMap::new(),
        })
    }

    /// Adds one camera's keypoints; returns the 3D points when a full set of views matched.
    /// A message from a camera that is not configured is an error naming it.
    pub fn push(&mut self, kp: Keypoints2d) -> Result<Option<Points3d>, TriangulatorError> {
        let cam = kp.header.frame_id.clone();
        if !self.cameras.contains(&cam) {
            return Err(GeometryError::UnknownCamera {
                camera: cam,
                known: self.cameras.join(", "),
            }
            .into());
        }
        let stamp = kp.header.stamp_ns;
        let q = self.pending.entry(cam.clone()).or_default();
        q.push_back(kp);
        if q.len() > PENDING_PER_CAMERA {
            q.pop_front();
        }
        // For every other camera, the pending view nearest to `stamp` within the tolerance.
        let mut chosen: Vec<(String, usize)> = Vec::new();
        for c in &self.cameras {
            let Some(q) = self.pending.get(c) else {
                return Ok(None);
            };
            let best = q
                .iter()
                .enumerate()
                .map(|(i, k)| (i, k.header.stamp_ns.abs_diff(stamp)))
                .filter(|&(_, d)| d <= self.tolerance_ns.unsigned_abs())
                .min_by_key(|&(_, d)| d);
            match best {
                Some((i, _)) => chosen.push((c.clone(), i)),
                None => return Ok(None),
            }
        }
        let views: Vec<Keypoints2d> = chosen
            .iter()
            .map(|(c, i)| self.pending[c][*i].clone())
            .collect();
        // Drop everything up to the matched views: older views can no longer match.
        for (c, i) in &chosen {
            if let Some(q) = self.pending.get_mut(c) {
                q.drain(..=*i);
            }
        }
        self.triangulate_set(&views).map(Some)
    }

    /// Triangulates one matched set of views.
    pub fn triangulate_set(&self, views: &[Keypoints2d]) -> Result<Points3d, TriangulatorError> {
        let n = views[0].points.len();
        let set = &views[0].point_set;
        for v in views {
            if v.points.len() != n || &v.point_set != set {
                return Err(TriangulatorError::Mismatch(format!(
                    "{} has {} `{}` points, {} has {n} `{set}`",
                    v.header.frame_id,
                    v.points.len(),
                    v.point_set,
                    views[0].header.frame_id
                )));
            }
        }
        let cams: Vec<_> = views
            .iter()
            .map(|v| self.calibration.camera(&v.header.frame_id))
            .collect::<Result<_, _>>()?;
        let mut points = Vec::with_capacity(n);
        for i in 0..n {
            let obs: Vec<Observation<'_>> = views
                .iter()
                .zip(&cams)
                .filter_map(|(v, cam)| {
                    let k = &v.points[i];
                    (k.visible
                        && k.confidence >= self.min_confidence
                        && k.u_px.is_finite()
                        && k.v_px.is_finite())
                    .then(|| Observation {
                        camera: cam,
                        pixel: Point2::new(k.u_px, k.v_px),
                        weight: f64::from(k.confidence.max(1e-3)),
                    })
                })
                .collect();
            let p = match triangulate(&obs, self.options) {
                Ok(t) => Point3dObs {
                    position_m: t.point,
                    valid: true,
                    reprojection_error_px: Some(t.reprojection_error_px),
                },
                Err(_) => Point3dObs {
                    position_m: Point3::new(f64::NAN, f64::NAN, f64::NAN),
                    valid: false,
                    reprojection_error_px: None,
                },
            };
            points.push(p);
        }
        let stamp = views
            .iter()
            .map(|v| v.header.stamp_ns as i128)
            .sum::<i128>()
            / views.len() as i128;
        Ok(Points3d {
            header: Header {
                stamp_ns: stamp as i64,
                frame_id: self.calibration.frame_id.clone(),
                seq: views[0].header.seq,
            },
            point_set: set.clone(),
            points,
        })
    }
}

impl Node for Triangulator {
    fn on_input(
        &mut self,
        ctx: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        let kp: Keypoints2d = msg.decode(input)?;
        // a set the views disagree on is reported and skipped
        if let Some(points) = self
            .push(kp)
            .map_err(|e| feelforce_node::NodeError::input(input, e))?
        {
            ctx.send("points", &points)?;
        }
        Ok(Flow::Continue)
    }
}

impl NodeDef for Triangulator {
    type Config = Config;
    const NAME: &'static str = "ff-triangulator";
    const ABOUT: &'static str = "2D keypoints from several calibrated cameras (any input ids; the camera is the frame_id) -> 3D points in the base frame";

    fn inputs() -> Vec<Port> {
        Vec::new()
    }
    fn any_inputs() -> Option<PortKind> {
        Some(PortKind::Message(Keypoints2d::KIND))
    }
    fn outputs() -> Vec<Port> {
        vec![Port::of::<Points3d>(
            "points",
            "triangulated points (points_3d)",
        )]
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        Triangulator::new(&cfg).map_err(|e| feelforce_node::NodeError::config(Self::NAME, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use feelforce_schemas::Keypoint2d;

    const CAL: &str = include_str!("../../../examples/calibration/two_cameras.yml");

    fn tri() -> Triangulator {
        let cal = Calibration::from_yaml(CAL, "test").unwrap();
        let cfg = Config::parse_from(["x", "--calibration", "unused.yml"]);
        Triangulator::with_calibration(cal, &cfg).unwrap()
    }

    fn view(
        t: &Triangulator,
        cam: &str,
        stamp: i64,
        pts: &[Point3<f64>],
        visible: &[bool],
    ) -> Keypoints2d {
        let c = t.calibration.camera(cam).unwrap();
        Keypoints2d {
            header: Header::new(stamp, cam),
            point_set: "scene".into(),
            width: 640,
            height: 480,
            points: pts
                .iter()
                .zip(visible)
                .map(|(p, &v)| {
                    let px = c.project(p).unwrap();
                    Keypoint2d {
                        u_px: px.x,
                        v_px: px.y,
                        confidence: 0.9,
                        visible: v,
                        interpolated: false,
                    }
                })
                .collect(),
        }
    }

    #[test]
    fn views_matched_by_stamp_triangulate_and_single_views_are_marked_missing() {
        let mut t = tri();
        let pts = [Point3::new(0.45, 0.05, 0.1), Point3::new(0.5, -0.1, 0.2)];
        let v1 = view(&t, "camera_1", 1_000_000, &pts, &[true, true]);
        let v2 = view(&t, "camera_2", 1_005_000, &pts, &[true, false]);
        assert!(t.push(v1).unwrap().is_none(), "one view is not a set");
        let out = t.push(v2).unwrap().expect("matched within 20 ms");
        assert_eq!(out.header.frame_id, "base");
        assert!(out.points[0].valid);
        assert!((out.points[0].position_m - pts[0]).norm() < 1e-6);
        assert!(out.points[0].reprojection_error_px.unwrap() < 1e-3);
        assert!(!out.points[1].valid && out.points[1].position_m.x.is_nan());
    }

    #[test]
    fn views_too_far_apart_in_time_do_not_match() {
        let mut t = tri();
        let pts = [Point3::new(0.45, 0.05, 0.1)];
        t.push(view(&t, "camera_1", 0, &pts, &[true])).unwrap();
        assert!(
            t.push(view(&t, "camera_2", 50_000_000, &pts, &[true]))
                .unwrap()
                .is_none()
        );
        // ... but the camera_1 view that arrives later with a matching stamp does.
        assert!(
            t.push(view(&t, "camera_1", 49_000_000, &pts, &[true]))
                .unwrap()
                .is_some()
        );
    }

    #[test]
    fn an_unknown_camera_is_named() {
        let mut t = tri();
        let mut v = view(&t, "camera_1", 0, &[Point3::new(0.45, 0.0, 0.1)], &[true]);
        v.header.frame_id = "camera_7".into();
        let err = t.push(v).unwrap_err().to_string();
        assert!(
            err.contains("camera_7") && err.contains("camera_1, camera_2"),
            "{err}"
        );
    }

    #[test]
    fn a_missing_calibration_file_is_a_clear_error() {
        let cfg = Config::parse_from(["x", "--calibration", "/nonexistent/cal.yml"]);
        let err = Triangulator::new(&cfg).err().unwrap().to_string();
        assert!(err.contains("/nonexistent/cal.yml"), "{err}");
    }

    /// [`Config::validate`] refuses every value out of range, naming its variable, before
    /// the calibration is read.
    #[test]
    fn every_setting_out_of_range_is_an_error_naming_its_variable() {
        for (args, var) in [
            (&["--sync-ms", "nan"][..], "FF_TRIANGULATOR_SYNC_MS=NaN"),
            (&["--sync-ms=-1"][..], "FF_TRIANGULATOR_SYNC_MS=-1"),
            (&["--sync-ms", "1e300"][..], "FF_TRIANGULATOR_SYNC_MS"),
            (
                &["--min-confidence", "nan"][..],
                "FF_TRIANGULATOR_MIN_CONFIDENCE=NaN",
            ),
            (
                &["--min-confidence", "2"][..],
                "FF_TRIANGULATOR_MIN_CONFIDENCE=2",
            ),
            (
                &["--cameras", "camera_1"][..],
                "FF_TRIANGULATOR_CAMERAS=camera_1",
            ),
            (
                &["--cameras", "camera_1,camera_1"][..],
                "FF_TRIANGULATOR_CAMERAS",
            ),
        ] {
            let c = Config::parse_from(
                ["x", "--calibration", "/nonexistent/cal.yml"]
                    .into_iter()
                    .chain(args.iter().copied()),
            );
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(var), "{args:?}: {e}");
            let e = Triangulator::new(&c).err().unwrap().to_string();
            assert!(e.contains(var), "checked before the calibration: {e}");
        }
    }
}
