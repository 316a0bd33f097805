//! # feelforce-foxglove: feelforce messages as Foxglove sees them
//!
//! Foxglove cannot decode `arrow.ipc`, the encoding of feelforce's lossless channels. A
//! [`Translator`] turns each feelforce message (an Arrow payload and its metadata, any kind of
//! the `feelforce-schemas` contract) into Foxglove's well-known protobuf messages, or into
//! plottable JSON where Foxglove has no message for it. The recorder writes them next to the
//! Arrow channels (`FF_RECORDER_FOXGLOVE`, on by default) and `ff-foxglove` streams them live.
//!
//! | feelforce kind | Foxglove topic | schema |
//! |---|---|---|
//! | `image` | `foxglove/<input>/image` | `foxglove.RawImage` (`foxglove.CompressedImage` for JPEG) |
//! | calibration (file or `camera_calibration`) | `foxglove/<camera>/calibration` | `foxglove.CameraCalibration` |
//! | the same | `foxglove/tf_static` | `foxglove.FrameTransform` (`base` -> `<camera>`) |
//! | `robot_state` | `foxglove/tf` | `foxglove.FrameTransform` (`base` -> `ee`) |
//! | `robot_state`, `points_3d` | `foxglove/<input>/points` | `foxglove.SceneUpdate` |
//! | `ee_pose` (a target) | `foxglove/<input>/pose` | `foxglove.PoseInFrame`, and a `FrameTransform` to frame `<input>` |
//! | `keypoints_2d` | `foxglove/<camera>/<input>` | `foxglove.ImageAnnotations` (points; the hand's bones for `mediapipe21`) |
//! | `action_chunk` | `foxglove/<input>/tracks` | `foxglove.SceneUpdate` (one line per predicted point) |
//! | `controller_event`, `episode_control`, `episode_report` | `foxglove/<input>/log` | `foxglove.Log` |
//! | `force`, `anyskin_frame`, `gripper_command`, `controller_event`, `robot_state`, `action_chunk` | `foxglove/<input>/plot` | JSON with a JSON schema `feelforce.<kind>` |
//!
//! Foxglove's `timestamp` fields carry the message's capture stamp (`stamp_ns`, the clock every
//! feelforce node stamps with), so images, overlays and transforms line up; the static
//! transforms and calibrations are stamped with the first message's stamp.

#![warn(missing_docs)]

use std::collections::BTreeSet;

use arrow::array::Array;
use feelforce_geometry::{Calibration, PinholeCamera};
use feelforce_schemas::{
    ActionChunk, AnySkinFrame, ArrowMessage, CameraCalibration, ControllerEvent,
    ControllerEventKind, EePose, EpisodeControl, EpisodeReport, ForceSample, GripperCommand, Image,
    ImageEncoding, Keypoints2d, Meta, Points3d, RobotState, SchemaError, declared_kind,
};
use foxglove::Encode;
use foxglove::messages as fg;
use nalgebra::{Isometry3, Point3};
use serde_json::json;

/// The topic of the transforms that move (the end-effector, targets).
pub const TF_TOPIC: &str = "foxglove/tf";
/// The topic of the transforms that do not (the cameras' extrinsics), sent once.
pub const TF_STATIC_TOPIC: &str = "foxglove/tf_static";

/// One Foxglove message, ready for a channel: its topic, schema, encoding and bytes.
#[derive(Debug, Clone)]
pub struct Encoded {
    /// Channel topic (`foxglove/...`).
    pub topic: String,
    /// Its schema (name, encoding `protobuf` or `jsonschema`, data).
    pub schema: foxglove::Schema,
    /// Message encoding: `protobuf` or `json`.
    pub message_encoding: &'static str,
    /// The encoded message.
    pub data: Vec<u8>,
}

/// Errors of a translation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FoxgloveError {
    /// The message does not decode as the kind it declares.
    #[error("input `{input}`: not a valid `{kind}` message, no Foxglove view of it: {source}")]
    Decode {
        /// Input (dora id).
        input: String,
        /// Declared kind.
        kind: String,
        /// Why.
        source: Box<SchemaError>,
    },
    /// Protobuf encoding failed (cannot happen with a `Vec` buffer; kept as an error).
    #[error("encoding `{topic}`: {reason}")]
    Encode {
        /// Topic.
        topic: String,
        /// Why.
        reason: String,
    },
}

/// Result of this crate.
pub type Result<T> = std::result::Result<T, FoxgloveError>;

/// Turns feelforce messages into Foxglove messages. One per output (file or live stream): it
/// sends the calibration once, before the first message.
#[derive(Debug, Default)]
pub struct Translator {
    calibration: Option<Calibration>,
    calibration_sent: bool,
    cameras_sent: BTreeSet<String>,
    /// Inputs warned about by [`Translator::translate_or_warn`].
    warned: BTreeSet<String>,
}

/// The MediaPipe hand's bones (landmark pairs), drawn over `mediapipe21` keypoints.
pub const MEDIAPIPE_HAND_BONES: [(usize, usize); 21] = [
    (0, 1),
    (1, 2),
    (2, 3),
    (3, 4),
    (0, 5),
    (5, 6),
    (6, 7),
    (7, 8),
    (5, 9),
    (9, 10),
    (10, 11),
    (11, 12),
    (9, 13),
    (13, 14),
    (14, 15),
    (15, 16),
    (13, 17),
    (0, 17),
    (17, 18),
    (18, 19),
    (19, 20),
];

fn stamp(ns: i64) -> fg::Timestamp {
    let ns = ns.max(0) as u64;
    fg::Timestamp::new_checked(
        (ns / 1_000_000_000).min(u32::MAX as u64) as u32,
        (ns % 1_000_000_000) as u32,
    )
    .unwrap_or(fg::Timestamp::MAX)
}

fn proto<T: Encode>(topic: String, msg: &T) -> Result<Encoded> {
    let mut data = Vec::with_capacity(msg.encoded_len().unwrap_or(64));
    msg.encode(&mut data).map_err(|e| FoxgloveError::Encode {
        topic: topic.clone(),
        reason: e.to_string(),
    })?;
    Ok(Encoded {
        topic,
        schema: T::get_schema().expect("Foxglove's message types have schemas"),
        message_encoding: "protobuf",
        data,
    })
}

/// A JSON message on `topic` with a JSON schema named `feelforce.<kind>` whose properties are
/// the numbers, strings and arrays of `value` (so Foxglove's plot panel lists them).
fn plot(topic: String, kind: &str, value: serde_json::Value) -> Encoded {
    let mut props = serde_json::Map::new();
    if let serde_json::Value::Object(m) = &value {
        for (k, v) in m {
            let t = match v {
                serde_json::Value::Number(_) => json!({"type": "number"}),
                serde_json::Value::Bool(_) => json!({"type": "boolean"}),
                serde_json::Value::String(_) => json!({"type": "string"}),
                serde_json::Value::Array(_) => {
                    json!({"type": "array", "items": {"type": "number"}})
                }
                serde_json::Value::Null => json!({"type": ["number", "null"]}),
                serde_json::Value::Object(_) => json!({"type": "object"}),
            };
            props.insert(k.clone(), t);
        }
    }
    let schema = json!({
        "title": format!("feelforce.{kind}"),
        "type": "object",
        "properties": props,
    });
    Encoded {
        topic,
        schema: foxglove::Schema::new(
            format!("feelforce.{kind}"),
            "jsonschema",
            schema.to_string().into_bytes(),
        ),
        message_encoding: "json",
        data: value.to_string().into_bytes(),
    }
}

/// A name safe as a topic part: the name itself when it is short and plain, else `fallback`.
fn part<'a>(name: &'a str, fallback: &'a str) -> &'a str {
    let plain = !name.is_empty()
        && name.len() <= 64
        && !name.starts_with('.')
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"_-.".contains(&b));
    if plain { name } else { fallback }
}

fn vector3(x: f64, y: f64, z: f64) -> fg::Vector3 {
    fg::Vector3 { x, y, z }
}

fn pose(iso: &Isometry3<f64>) -> fg::Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    fg::Pose {
        position: Some(vector3(t.x, t.y, t.z)),
        orientation: Some(fg::Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }),
    }
}

fn transform(stamp_ns: i64, parent: &str, child: &str, iso: &Isometry3<f64>) -> fg::FrameTransform {
    let p = pose(iso);
    fg::FrameTransform {
        timestamp: Some(stamp(stamp_ns)),
        parent_frame_id: parent.to_owned(),
        child_frame_id: child.to_owned(),
        translation: p.position,
        rotation: p.orientation,
    }
}

/// A colour per input, stable across runs (FNV-1a of the name onto a few distinct hues).
fn colour(name: &str) -> fg::Color {
    const HUES: [(f64, f64, f64); 6] = [
        (0.12, 0.47, 0.71),
        (1.0, 0.5, 0.05),
        (0.17, 0.63, 0.17),
        (0.84, 0.15, 0.16),
        (0.58, 0.4, 0.74),
        (0.09, 0.75, 0.81),
    ];
    let h = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    });
    let (r, g, b) = HUES[(h % HUES.len() as u64) as usize];
    fg::Color { r, g, b, a: 1.0 }
}

fn spheres(points: impl Iterator<Item = Point3<f64>>, c: &fg::Color) -> Vec<fg::SpherePrimitive> {
    points
        .map(|p| fg::SpherePrimitive {
            pose: Some(fg::Pose {
                position: Some(vector3(p.x, p.y, p.z)),
                orientation: Some(fg::Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                    w: 1.0,
                }),
            }),
            size: Some(vector3(0.015, 0.015, 0.015)),
            color: Some(*c),
        })
        .collect()
}

fn entity(stamp_ns: i64, frame: &str, id: &str) -> fg::SceneEntity {
    fg::SceneEntity {
        timestamp: Some(stamp(stamp_ns)),
        frame_id: frame.to_owned(),
        id: id.to_owned(),
        ..Default::default()
    }
}

fn finite_or_null(x: f64) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        serde_json::Value::Null
    }
}

fn log(
    stamp_ns: i64,
    topic: String,
    level: fg::log::Level,
    name: &str,
    message: String,
) -> Result<Encoded> {
    proto(
        topic,
        &fg::Log {
            timestamp: Some(stamp(stamp_ns)),
            level: level as i32,
            message,
            name: name.to_owned(),
            file: String::new(),
            line: 0,
        },
    )
}

/// `foxglove.CameraCalibration` of a calibrated camera (OpenCV's model: `plumb_bob` with 5
/// coefficients, `rational_polynomial` with 8; the image is not rectified, so R = I and
/// P = [K | 0]).
pub fn camera_calibration(stamp_ns: i64, camera: &PinholeCamera) -> fg::CameraCalibration {
    let k = camera.k;
    let rational = camera.dist[5..].iter().any(|d| *d != 0.0);
    let (model, d) = if rational {
        ("rational_polynomial", camera.dist.to_vec())
    } else {
        ("plumb_bob", camera.dist[..5].to_vec())
    };
    let kk: Vec<f64> = (0..3)
        .flat_map(|r| (0..3).map(move |c| k[(r, c)]))
        .collect();
    fg::CameraCalibration {
        timestamp: Some(stamp(stamp_ns)),
        frame_id: camera.id.clone(),
        width: camera.width,
        height: camera.height,
        distortion_model: model.to_owned(),
        d,
        k: kk.clone(),
        r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: vec![
            kk[0], kk[1], kk[2], 0.0, kk[3], kk[4], kk[5], 0.0, kk[6], kk[7], kk[8], 0.0,
        ],
    }
}

impl Translator {
    /// A translator; `calibration` (the cameras' file) is sent once, before the first message.
    pub fn new(calibration: Option<Calibration>) -> Self {
        Self {
            calibration,
            calibration_sent: false,
            cameras_sent: BTreeSet::new(),
            warned: BTreeSet::new(),
        }
    }

    fn camera(
        &mut self,
        stamp_ns: i64,
        parent: &str,
        camera: &PinholeCamera,
        out: &mut Vec<Encoded>,
    ) -> Result<()> {
        let id = part(&camera.id, "camera");
        out.push(proto(
            format!("foxglove/{id}/calibration"),
            &camera_calibration(stamp_ns, camera),
        )?);
        out.push(proto(
            TF_STATIC_TOPIC.to_owned(),
            &transform(stamp_ns, parent, &camera.id, &camera.base_from_camera),
        )?);
        self.cameras_sent.insert(camera.id.clone());
        Ok(())
    }

    /// Appends the Foxglove messages of one feelforce message on `input` to `out`. Kinds
    /// without a Foxglove view (ticks, unknown kinds) add nothing; a message that does not
    /// decode as its declared kind is an error (the caller's Arrow record keeps it).
    pub fn translate(
        &mut self,
        input: &str,
        array: &dyn Array,
        meta: &Meta,
        out: &mut Vec<Encoded>,
    ) -> Result<()> {
        let Some(kind) = declared_kind(meta).map(str::to_owned) else {
            return Ok(());
        };
        let input = part(input, "input");
        let bad = |source| FoxgloveError::Decode {
            input: input.to_owned(),
            kind: kind.clone(),
            source: Box::new(source),
        };
        let first_stamp = feelforce_schemas::declared_stamp_ns(meta).unwrap_or(0);
        if !self.calibration_sent {
            self.calibration_sent = true;
            if let Some(cal) = self.calibration.take() {
                for cam in cal.cameras.values() {
                    self.camera(first_stamp, &cal.frame_id, cam, out)?;
                }
                self.calibration = Some(cal);
            }
        }
        match kind.as_str() {
            Image::KIND => {
                let img = Image::from_arrow(array, meta).map_err(bad)?;
                let topic = format!("foxglove/{input}/image");
                let ts = Some(stamp(img.header.stamp_ns));
                match img.encoding.bytes_per_pixel() {
                    Some(bpp) => out.push(proto(
                        topic,
                        &fg::RawImage {
                            timestamp: ts,
                            frame_id: img.header.frame_id,
                            width: img.width,
                            height: img.height,
                            encoding: img.encoding.as_str().to_owned(),
                            step: img.width * bpp as u32,
                            data: bytes::Bytes::from_owner(img.data),
                        },
                    )?),
                    None => {
                        debug_assert_eq!(img.encoding, ImageEncoding::Jpeg);
                        out.push(proto(
                            topic,
                            &fg::CompressedImage {
                                timestamp: ts,
                                frame_id: img.header.frame_id,
                                data: bytes::Bytes::from_owner(img.data),
                                format: "jpeg".to_owned(),
                            },
                        )?)
                    }
                }
            }
            CameraCalibration::KIND => {
                let c = CameraCalibration::from_arrow(array, meta).map_err(bad)?;
                let mut dist = [0.0; 8];
                for (d, v) in dist.iter_mut().zip(&c.dist) {
                    *d = *v;
                }
                let cam = PinholeCamera {
                    id: c.camera_id.clone(),
                    width: c.width,
                    height: c.height,
                    k: c.k,
                    dist,
                    base_from_camera: c.base_from_camera,
                    reprojection_error_px: None,
                };
                self.camera(c.header.stamp_ns, &c.header.frame_id, &cam, out)?;
            }
            Keypoints2d::KIND => {
                let k = Keypoints2d::from_arrow(array, meta).map_err(bad)?;
                out.push(proto(
                    format!("foxglove/{}/{input}", part(&k.header.frame_id, "camera")),
                    &annotations(&k, input),
                )?);
            }
            Points3d::KIND => {
                let p = Points3d::from_arrow(array, meta).map_err(bad)?;
                let mut e = entity(p.header.stamp_ns, &p.header.frame_id, input);
                e.spheres = spheres(
                    p.points.iter().filter(|q| q.valid).map(|q| q.position_m),
                    &colour(input),
                );
                out.push(proto(
                    format!("foxglove/{input}/points"),
                    &fg::SceneUpdate {
                        deletions: vec![],
                        entities: vec![e],
                    },
                )?);
            }
            RobotState::KIND => {
                let s = RobotState::from_arrow(array, meta).map_err(bad)?;
                let t = s.header.stamp_ns;
                out.push(proto(
                    TF_TOPIC.to_owned(),
                    &transform(t, &s.header.frame_id, "ee", &s.base_from_ee),
                )?);
                let mut e = entity(t, &s.header.frame_id, input);
                e.spheres = spheres(s.keypoints.iter().copied(), &colour(input));
                out.push(proto(
                    format!("foxglove/{input}/points"),
                    &fg::SceneUpdate {
                        deletions: vec![],
                        entities: vec![e],
                    },
                )?);
                let p = s.base_from_ee.translation.vector;
                out.push(plot(
                    format!("foxglove/{input}/plot"),
                    "robot_state",
                    json!({
                        "stamp_s": t as f64 * 1e-9,
                        "x_m": p.x, "y_m": p.y, "z_m": p.z,
                        "gripper_width_m": s.gripper_width_m,
                        "gripper_closed": u8::from(s.gripper_closed),
                        "force": finite_or_null(s.force),
                        "force_unit": s.force_unit.as_str(),
                    }),
                ));
            }
            EePose::KIND => {
                let p = EePose::from_arrow(array, meta).map_err(bad)?;
                let t = p.header.stamp_ns;
                out.push(proto(
                    format!("foxglove/{input}/pose"),
                    &fg::PoseInFrame {
                        timestamp: Some(stamp(t)),
                        frame_id: p.header.frame_id.clone(),
                        pose: Some(pose(&p.base_from_ee)),
                    },
                )?);
                out.push(proto(
                    TF_TOPIC.to_owned(),
                    &transform(t, &p.header.frame_id, input, &p.base_from_ee),
                )?);
            }
            ActionChunk::KIND => {
                let c = ActionChunk::from_arrow(array, meta).map_err(bad)?;
                let n = c.steps.first().map_or(0, |s| s.robot_points.len());
                let mut e = entity(c.header.stamp_ns, &c.header.frame_id, input);
                let col = colour(input);
                e.lines = (0..n)
                    .map(|i| fg::LinePrimitive {
                        r#type: fg::line_primitive::Type::LineStrip as i32,
                        pose: Some(pose(&Isometry3::identity())),
                        thickness: 0.004,
                        scale_invariant: false,
                        points: c
                            .steps
                            .iter()
                            .map(|s| {
                                let p = s.robot_points[i];
                                fg::Point3 {
                                    x: p.x,
                                    y: p.y,
                                    z: p.z,
                                }
                            })
                            .collect(),
                        color: Some(col),
                        colors: vec![],
                        indices: vec![],
                    })
                    .collect();
                out.push(proto(
                    format!("foxglove/{input}/tracks"),
                    &fg::SceneUpdate {
                        deletions: vec![],
                        entities: vec![e],
                    },
                )?);
                if let Some(s) = c.steps.first() {
                    out.push(plot(
                        format!("foxglove/{input}/plot"),
                        "action_chunk",
                        json!({
                            "stamp_s": c.header.stamp_ns as f64 * 1e-9,
                            "gripper_next": finite_or_null(s.gripper),
                            "force_next": finite_or_null(s.force),
                            "force_unit": c.force_unit.as_str(),
                            "steps": c.steps.len(),
                        }),
                    ));
                }
            }
            ForceSample::KIND => {
                let f = ForceSample::from_arrow(array, meta).map_err(bad)?;
                out.push(plot(
                    format!("foxglove/{input}/plot"),
                    "force",
                    json!({
                        "stamp_s": f.header.stamp_ns as f64 * 1e-9,
                        "force": finite_or_null(f.force),
                        "unit": f.unit.as_str(),
                    }),
                ));
            }
            AnySkinFrame::KIND => {
                let f = AnySkinFrame::from_arrow(array, meta).map_err(bad)?;
                let m = &f.magnetometers;
                let col = |g: fn(&feelforce_schemas::Magnetometer) -> f32| {
                    m.iter()
                        .map(|x| finite_or_null(g(x) as f64))
                        .collect::<Vec<_>>()
                };
                out.push(plot(
                    format!("foxglove/{input}/plot"),
                    "anyskin_frame",
                    json!({
                        "stamp_s": f.header.stamp_ns as f64 * 1e-9,
                        "bx": col(|x| x.bx), "by": col(|x| x.by), "bz": col(|x| x.bz),
                        "temperature_c": col(|x| x.temperature_c),
                        "unit": f.unit,
                    }),
                ));
            }
            GripperCommand::KIND => {
                let g = GripperCommand::from_arrow(array, meta).map_err(bad)?;
                out.push(plot(
                    format!("foxglove/{input}/plot"),
                    "gripper_command",
                    json!({
                        "stamp_s": g.header.stamp_ns as f64 * 1e-9,
                        "action": g.action.as_str(),
                        "width_m": g.width_m,
                        "speed_m_s": g.speed_m_s,
                        "force_n": g.force_n,
                        "target_force": g.target_force,
                    }),
                ));
            }
            ControllerEvent::KIND => {
                let e = ControllerEvent::from_arrow(array, meta).map_err(bad)?;
                let t = e.header.stamp_ns;
                out.push(plot(
                    format!("foxglove/{input}/plot"),
                    "controller_event",
                    json!({
                        "stamp_s": t as f64 * 1e-9,
                        "event": e.event.as_str(),
                        "target_force": finite_or_null(e.target_force),
                        "measured_force": finite_or_null(e.measured_force),
                        "gripper_width_m": finite_or_null(e.gripper_width_m),
                        "iteration": e.iteration,
                        "force_unit": e.force_unit.as_str(),
                    }),
                ));
                let level = match e.event {
                    ControllerEventKind::Ceiling
                    | ControllerEventKind::Timeout
                    | ControllerEventKind::Saturated
                    | ControllerEventKind::IterationCap => fg::log::Level::Warning,
                    _ => fg::log::Level::Info,
                };
                out.push(log(
                    t,
                    format!("foxglove/{input}/log"),
                    level,
                    input,
                    format!(
                        "{}: target {:.3} measured {:.3} {} width {:.4} m, iteration {}{}{}",
                        e.event.as_str(),
                        e.target_force,
                        e.measured_force,
                        e.force_unit.as_str(),
                        e.gripper_width_m,
                        e.iteration,
                        if e.detail.is_empty() { "" } else { ": " },
                        e.detail
                    ),
                )?);
            }
            EpisodeControl::KIND => {
                let c = EpisodeControl::from_arrow(array, meta).map_err(bad)?;
                out.push(log(
                    c.header.stamp_ns,
                    format!("foxglove/{input}/log"),
                    fg::log::Level::Info,
                    input,
                    format!(
                        "episode {} {} (task {}){}{}",
                        c.episode,
                        c.command.as_str(),
                        c.task,
                        if c.path.is_empty() { "" } else { ": " },
                        c.path
                    ),
                )?);
            }
            EpisodeReport::KIND => {
                let r = EpisodeReport::from_arrow(array, meta).map_err(bad)?;
                out.push(log(
                    r.header.stamp_ns,
                    format!("foxglove/{input}/log"),
                    fg::log::Level::Info,
                    input,
                    format!("episode {} {}: {}", r.episode, r.status, r.path),
                )?);
            }
            _ => {}
        }
        Ok(())
    }

    /// [`Translator::translate`] for a stream (the recorder, the live bridge): a message that
    /// does not decode as its kind gets no view and is logged as a warning, once per input.
    pub fn translate_or_warn(
        &mut self,
        input: &str,
        array: &dyn Array,
        meta: &Meta,
        out: &mut Vec<Encoded>,
    ) {
        if let Err(e) = self.translate(input, array, meta, out)
            && self.warned.insert(input.to_owned())
        {
            tracing::warn!(input, "{e} (warned once for this input)");
        }
    }

    /// The cameras whose calibration was sent.
    pub fn calibrated_cameras(&self) -> impl Iterator<Item = &str> {
        self.cameras_sent.iter().map(String::as_str)
    }
}

/// `foxglove.ImageAnnotations` of 2D keypoints: seen points filled, interpolated ones hollow,
/// and the hand's bones between seen points of a `mediapipe21` hand.
pub fn annotations(k: &Keypoints2d, input: &str) -> fg::ImageAnnotations {
    let ts = Some(stamp(k.header.stamp_ns));
    let c = colour(input);
    let seen = |i: usize| {
        k.points
            .get(i)
            .filter(|p| p.visible && p.u_px.is_finite() && p.v_px.is_finite())
    };
    let pt = |p: &feelforce_schemas::Keypoint2d| fg::Point2 {
        x: p.u_px,
        y: p.v_px,
    };
    let mut points = Vec::new();
    let observed: Vec<_> = (0..k.points.len())
        .filter_map(seen)
        .filter(|p| !p.interpolated)
        .map(pt)
        .collect();
    let filled: Vec<_> = (0..k.points.len())
        .filter_map(seen)
        .filter(|p| p.interpolated)
        .map(pt)
        .collect();
    for (pts, fill) in [(observed, true), (filled, false)] {
        if pts.is_empty() {
            continue;
        }
        points.push(fg::PointsAnnotation {
            timestamp: ts,
            r#type: fg::points_annotation::Type::Points as i32,
            points: pts,
            outline_color: Some(c),
            outline_colors: vec![],
            fill_color: fill.then_some(c),
            thickness: 6.0,
            metadata: vec![],
        });
    }
    if k.point_set == "mediapipe21" && k.points.len() == 21 {
        let bones: Vec<_> = MEDIAPIPE_HAND_BONES
            .iter()
            .filter_map(|&(a, b)| Some([pt(seen(a)?), pt(seen(b)?)]))
            .flatten()
            .collect();
        if !bones.is_empty() {
            points.push(fg::PointsAnnotation {
                timestamp: ts,
                r#type: fg::points_annotation::Type::LineList as i32,
                points: bones,
                outline_color: Some(c),
                outline_colors: vec![],
                fill_color: None,
                thickness: 2.0,
                metadata: vec![],
            });
        }
    }
    fg::ImageAnnotations {
        timestamp: ts,
        circles: vec![],
        points,
        texts: vec![],
        metadata: vec![],
    }
}

#[cfg(test)]
mod tests;
