use super::*;

use feelforce_schemas::{
    ActionStep, ControllerEventKind, ForceUnit, Header, Keypoint2d, Point3dObs,
};
use foxglove::messages as fg;
use nalgebra::{Matrix3, Translation3, UnitQuaternion, Vector3};
use prost::Message as _;

fn run<M: ArrowMessage>(t: &mut Translator, input: &str, m: &M) -> Vec<Encoded> {
    let (a, meta) = m.to_arrow().unwrap();
    let mut out = Vec::new();
    t.translate(input, a.as_ref(), &meta, &mut out).unwrap();
    out
}

fn one<'a>(out: &'a [Encoded], topic: &str) -> &'a Encoded {
    let hits: Vec<_> = out.iter().filter(|e| e.topic == topic).collect();
    assert_eq!(
        hits.len(),
        1,
        "{topic} in {:?}",
        out.iter().map(|e| &e.topic).collect::<Vec<_>>()
    );
    hits[0]
}

fn calibration() -> Calibration {
    Calibration::from_yaml(
        r#"
frame_id: base
cameras:
  camera_1:
    width: 640
    height: 480
    k: [[615.0, 0.0, 320.0], [0.0, 612.0, 240.0], [0.0, 0.0, 1.0]]
    dist: [0.1, -0.2, 0.001, 0.0005, 0.05]
    base_from_camera:
      - [1.0, 0.0, 0.0, 0.5]
      - [0.0, 1.0, 0.0, 0.0]
      - [0.0, 0.0, 1.0, 0.8]
      - [0.0, 0.0, 0.0, 1.0]
"#,
        "test",
    )
    .unwrap()
}

#[test]
fn an_image_becomes_a_raw_image_and_the_calibration_comes_first_once() {
    let mut t = Translator::new(Some(calibration()));
    let img = Image {
        header: Header::new(3_500_000_000, "camera_1").with_seq(7),
        encoding: ImageEncoding::Bgr8,
        width: 4,
        height: 2,
        data: (0..24).collect(),
    };
    let out = run(&mut t, "camera_1", &img);
    assert_eq!(out.len(), 3);
    let cal = one(&out, "foxglove/camera_1/calibration");
    assert_eq!(cal.schema.name, "foxglove.CameraCalibration");
    assert_eq!(cal.schema.encoding, "protobuf");
    let c = fg::CameraCalibration::decode(cal.data.as_slice()).unwrap();
    assert_eq!(
        (c.width, c.height, c.frame_id.as_str()),
        (640, 480, "camera_1")
    );
    assert_eq!(c.distortion_model, "plumb_bob");
    assert_eq!(c.d, vec![0.1, -0.2, 0.001, 0.0005, 0.05]);
    assert_eq!(
        c.k,
        vec![615.0, 0.0, 320.0, 0.0, 612.0, 240.0, 0.0, 0.0, 1.0]
    );
    assert_eq!(c.p[..4], [615.0, 0.0, 320.0, 0.0]);
    let tf = fg::FrameTransform::decode(one(&out, TF_STATIC_TOPIC).data.as_slice()).unwrap();
    assert_eq!(
        (tf.parent_frame_id.as_str(), tf.child_frame_id.as_str()),
        ("base", "camera_1")
    );
    let v = tf.translation.unwrap();
    assert_eq!((v.x, v.y, v.z), (0.5, 0.0, 0.8));
    let raw = one(&out, "foxglove/camera_1/image");
    assert_eq!(raw.schema.name, "foxglove.RawImage");
    let r = fg::RawImage::decode(raw.data.as_slice()).unwrap();
    assert_eq!(
        (r.width, r.height, r.step, r.encoding.as_str()),
        (4, 2, 12, "bgr8")
    );
    assert_eq!(&r.data[..], &(0..24).collect::<Vec<u8>>()[..]);
    let ts = r.timestamp.unwrap();
    assert_eq!((ts.sec(), ts.nsec()), (3, 500_000_000));
    // the calibration is sent once per translator
    let again = run(&mut t, "camera_1", &img);
    assert_eq!(again.len(), 1);
    assert_eq!(t.calibrated_cameras().collect::<Vec<_>>(), ["camera_1"]);
}

#[test]
fn a_jpeg_image_becomes_a_compressed_image() {
    let mut t = Translator::new(None);
    let img = Image {
        header: Header::new(1, "camera_2"),
        encoding: ImageEncoding::Jpeg,
        width: 8,
        height: 8,
        data: vec![0xff, 0xd8, 0xff, 0xd9].into(),
    };
    let out = run(&mut t, "camera_2", &img);
    let c =
        fg::CompressedImage::decode(one(&out, "foxglove/camera_2/image").data.as_slice()).unwrap();
    assert_eq!(c.format, "jpeg");
    assert_eq!(&c.data[..], &[0xff, 0xd8, 0xff, 0xd9]);
}

#[test]
fn hand_keypoints_become_points_and_bones_on_their_camera() {
    let mut t = Translator::new(None);
    let mut points: Vec<Keypoint2d> = (0..21)
        .map(|i| Keypoint2d {
            u_px: 10.0 + i as f64,
            v_px: 20.0,
            confidence: 0.9,
            visible: true,
            interpolated: false,
        })
        .collect();
    points[4] = Keypoint2d::MISSING;
    points[8].interpolated = true;
    let k = Keypoints2d {
        header: Header::new(5, "camera_2"),
        point_set: "mediapipe21".into(),
        width: 640,
        height: 480,
        points,
    };
    let out = run(&mut t, "hands", &k);
    let a =
        fg::ImageAnnotations::decode(one(&out, "foxglove/camera_2/hands").data.as_slice()).unwrap();
    assert_eq!(a.points.len(), 3);
    assert_eq!(a.points[0].points.len(), 19, "seen, observed");
    assert_eq!(a.points[1].points.len(), 1, "interpolated");
    assert!(a.points[1].fill_color.is_none());
    // 21 bones; the only one with point 4 (3-4) is not drawn
    assert_eq!(a.points[2].points.len(), 2 * 20);
    assert_eq!(
        a.points[2].r#type,
        fg::points_annotation::Type::LineList as i32
    );
}

#[test]
fn robot_state_gives_the_ee_transform_its_keypoints_and_a_plot() {
    let mut t = Translator::new(None);
    let s = RobotState {
        header: Header::new(2_000_000_000, "base"),
        base_from_ee: Isometry3::from_parts(
            Translation3::new(0.4, 0.1, 0.3),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5),
        ),
        gripper_closed: true,
        gripper_width_m: 0.02,
        force: 1.5,
        force_unit: ForceUnit::RawNorm,
        keypoints: vec![Point3::new(0.4, 0.1, 0.3); 3],
    };
    let out = run(&mut t, "robot_state", &s);
    let tf = fg::FrameTransform::decode(one(&out, TF_TOPIC).data.as_slice()).unwrap();
    assert_eq!(tf.child_frame_id, "ee");
    let q = tf.rotation.unwrap();
    assert!((q.z - (0.25f64).sin()).abs() < 1e-12 && (q.w - (0.25f64).cos()).abs() < 1e-12);
    let u =
        fg::SceneUpdate::decode(one(&out, "foxglove/robot_state/points").data.as_slice()).unwrap();
    assert_eq!(u.entities[0].spheres.len(), 3);
    assert_eq!(u.entities[0].frame_id, "base");
    let p = one(&out, "foxglove/robot_state/plot");
    assert_eq!(
        (p.schema.encoding.as_str(), p.message_encoding),
        ("jsonschema", "json")
    );
    let v: serde_json::Value = serde_json::from_slice(&p.data).unwrap();
    assert_eq!(v["gripper_width_m"], 0.02);
    assert_eq!(v["gripper_closed"], 1);
    let schema: serde_json::Value = serde_json::from_slice(&p.schema.data).unwrap();
    assert_eq!(schema["properties"]["force"]["type"], "number");
}

#[test]
fn points_chunks_forces_and_events_have_views() {
    let mut t = Translator::new(None);
    let p = Points3d {
        header: Header::new(1, "base"),
        point_set: "scene".into(),
        points: vec![
            Point3dObs {
                position_m: Point3::new(0.1, 0.2, 0.3),
                valid: true,
                reprojection_error_px: Some(0.5),
            },
            Point3dObs {
                position_m: Point3::new(f64::NAN, f64::NAN, f64::NAN),
                valid: false,
                reprojection_error_px: None,
            },
        ],
    };
    let out = run(&mut t, "object_points", &p);
    let u = fg::SceneUpdate::decode(one(&out, "foxglove/object_points/points").data.as_slice())
        .unwrap();
    assert_eq!(
        u.entities[0].spheres.len(),
        1,
        "the invalid point is not drawn"
    );

    let c = ActionChunk {
        header: Header::new(1, "base"),
        force_unit: ForceUnit::RawNorm,
        steps: (0..4)
            .map(|i| ActionStep {
                robot_points: vec![Point3::new(i as f64, 0.0, 0.0); 2],
                gripper: 1.0,
                force: 3.0,
            })
            .collect(),
    };
    let out = run(&mut t, "chunk", &c);
    let u = fg::SceneUpdate::decode(one(&out, "foxglove/chunk/tracks").data.as_slice()).unwrap();
    assert_eq!(u.entities[0].lines.len(), 2);
    assert_eq!(u.entities[0].lines[0].points.len(), 4);
    let v: serde_json::Value =
        serde_json::from_slice(&one(&out, "foxglove/chunk/plot").data).unwrap();
    assert_eq!(v["force_next"], 3.0);

    let f = ForceSample {
        header: Header::new(1, "glove"),
        force: 42.5,
        unit: ForceUnit::RawNorm,
    };
    let out = run(&mut t, "force", &f);
    let v: serde_json::Value =
        serde_json::from_slice(&one(&out, "foxglove/force/plot").data).unwrap();
    assert_eq!(
        (v["force"].as_f64(), v["unit"].as_str()),
        (Some(42.5), Some("raw_norm"))
    );

    let e = ControllerEvent {
        header: Header::new(1, "force_controller"),
        event: ControllerEventKind::Ceiling,
        target_force: 5.0,
        measured_force: 9.0,
        gripper_width_m: 0.01,
        iteration: 3,
        force_unit: ForceUnit::RawNorm,
        detail: "backed off".into(),
    };
    let out = run(&mut t, "force_events", &e);
    let l = fg::Log::decode(one(&out, "foxglove/force_events/log").data.as_slice()).unwrap();
    assert_eq!(l.level, fg::log::Level::Warning as i32);
    assert!(
        l.message.contains("ceiling") && l.message.contains("backed off"),
        "{}",
        l.message
    );
    one(&out, "foxglove/force_events/plot");
}

#[test]
fn a_camera_calibration_message_gives_calibration_and_transform() {
    let mut t = Translator::new(None);
    let c = CameraCalibration {
        header: Header::new(1, "base"),
        camera_id: "cam_left".into(),
        width: 320,
        height: 240,
        k: Matrix3::new(300.0, 0.0, 160.0, 0.0, 300.0, 120.0, 0.0, 0.0, 1.0),
        dist: vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0],
        base_from_camera: Isometry3::identity(),
    };
    let out = run(&mut t, "calibration", &c);
    let cal =
        fg::CameraCalibration::decode(one(&out, "foxglove/cam_left/calibration").data.as_slice())
            .unwrap();
    assert_eq!(cal.distortion_model, "rational_polynomial");
    assert_eq!(cal.d.len(), 8);
    one(&out, TF_STATIC_TOPIC);
}

#[test]
fn a_message_that_lies_about_its_kind_is_an_error_and_odd_names_are_not_topics() {
    let mut t = Translator::new(None);
    let f = ForceSample {
        header: Header::new(1, "glove"),
        force: 1.0,
        unit: ForceUnit::Newton,
    };
    let (a, mut meta) = f.to_arrow().unwrap();
    meta.insert(
        feelforce_schemas::meta::keys::KIND.into(),
        feelforce_schemas::MetaValue::Str("image".into()),
    );
    let mut out = Vec::new();
    let e = t
        .translate("force", a.as_ref(), &meta, &mut out)
        .unwrap_err();
    assert!(
        e.to_string().contains("input `force`") && e.to_string().contains("image"),
        "{e}"
    );
    // no declared kind: no view, no error
    out.clear();
    t.translate("x", a.as_ref(), &Meta::new(), &mut out)
        .unwrap();
    assert!(out.is_empty());
    // a frame id that is not a plain name does not become a topic
    let k = Keypoints2d {
        header: Header::new(1, "../../etc"),
        point_set: "scene".into(),
        width: 1,
        height: 1,
        points: vec![],
    };
    let out = run(&mut t, "hands", &k);
    one(&out, "foxglove/camera/hands");
}

/// Every topic the shipped Foxglove layout (`examples/foxglove/feelforce-layout.json`) shows is
/// one the translator writes for the inputs the shipped dataflows record.
#[test]
fn the_shipped_layout_names_topics_the_translator_writes() {
    let layout: serde_json::Value = serde_json::from_str(include_str!(
        "../../../examples/foxglove/feelforce-layout.json"
    ))
    .unwrap();
    fn strings(v: &serde_json::Value, out: &mut Vec<String>) {
        match v {
            serde_json::Value::String(s) => out.push(s.clone()),
            serde_json::Value::Array(a) => a.iter().for_each(|x| strings(x, out)),
            serde_json::Value::Object(m) => m.iter().for_each(|(k, x)| {
                out.push(k.clone());
                strings(x, out)
            }),
            _ => {}
        }
    }
    let mut all = Vec::new();
    strings(&layout, &mut all);
    let topics: BTreeSet<String> = all
        .iter()
        .filter_map(|s| {
            let s = s.trim_start_matches('"');
            s.starts_with("foxglove/")
                .then(|| s.split('"').next().unwrap().to_owned())
        })
        .collect();
    assert!(topics.len() >= 10, "{topics:?}");
    let mut t = Translator::new(Some(calibration()));
    let mut made = BTreeSet::new();
    let mut add = |out: Vec<Encoded>| made.extend(out.into_iter().map(|e| e.topic));
    for cam in ["camera_1", "camera_2"] {
        let img = Image {
            header: Header::new(1, cam),
            encoding: ImageEncoding::Bgr8,
            width: 1,
            height: 1,
            data: vec![0; 3].into(),
        };
        add(run(&mut t, cam, &img));
        for input in ["hands", "scene_keypoints"] {
            let k = Keypoints2d {
                header: Header::new(1, cam),
                point_set: "scene".into(),
                width: 1,
                height: 1,
                points: vec![],
            };
            add(run(&mut t, input, &k));
        }
        let mut c = calibration();
        let mut cam1 = c.cameras.remove("camera_1").unwrap();
        cam1.id = cam.into();
        let msg = CameraCalibration {
            header: Header::new(1, "base"),
            camera_id: cam.into(),
            width: cam1.width,
            height: cam1.height,
            k: cam1.k,
            dist: cam1.dist.to_vec(),
            base_from_camera: cam1.base_from_camera,
        };
        add(run(&mut t, "calibration", &msg));
    }
    let f = ForceSample {
        header: Header::new(1, "glove"),
        force: 1.0,
        unit: ForceUnit::RawNorm,
    };
    add(run(&mut t, "force", &f));
    let glove = AnySkinFrame {
        header: Header::new(1, "glove"),
        magnetometers: vec![
            feelforce_schemas::Magnetometer {
                temperature_c: 20.0,
                bx: 1.0,
                by: 2.0,
                bz: 3.0
            };
            5
        ],
        unit: "raw".into(),
    };
    add(run(&mut t, "glove", &glove));
    let s = RobotState {
        header: Header::new(1, "base"),
        base_from_ee: Isometry3::identity(),
        gripper_closed: false,
        gripper_width_m: 0.08,
        force: 0.0,
        force_unit: ForceUnit::RawNorm,
        keypoints: vec![Point3::origin()],
    };
    add(run(&mut t, "robot_state", &s));
    let p = EePose {
        header: Header::new(1, "base"),
        child_frame_id: "ee".into(),
        base_from_ee: Isometry3::identity(),
    };
    add(run(&mut t, "ee_pose", &p));
    let pts = Points3d {
        header: Header::new(1, "base"),
        point_set: "scene".into(),
        points: vec![],
    };
    add(run(&mut t, "object_points", &pts));
    let c = ActionChunk {
        header: Header::new(1, "base"),
        force_unit: ForceUnit::RawNorm,
        steps: vec![ActionStep {
            robot_points: vec![Point3::origin()],
            gripper: 0.0,
            force: 0.0,
        }],
    };
    add(run(&mut t, "chunk", &c));
    let g = GripperCommand {
        header: Header::new(1, "force_controller"),
        action: feelforce_schemas::GripperAction::Move,
        width_m: 0.08,
        speed_m_s: 0.1,
        force_n: 0.0,
        target_force: Some(2.0),
    };
    add(run(&mut t, "gripper", &g));
    let missing: Vec<_> = topics.difference(&made).collect();
    assert!(
        missing.is_empty(),
        "the layout shows {missing:?}, never written; written: {made:?}"
    );
}
