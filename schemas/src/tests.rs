//! Roundtrip and rejection tests for every message kind.

use std::sync::Arc;

use arrow::array::{Array, ArrayRef, Float32Array, Float64Array, StructArray, UInt8Array};
use arrow::datatypes::{DataType, Field};
use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::meta::keys;
use crate::*;

fn header() -> Header {
    Header::new(123_456_789, "base").with_seq(7)
}

fn pose() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.4, -0.1, 0.3),
        UnitQuaternion::from_scaled_axis(Vector3::new(std::f64::consts::PI, 0.1, -0.2)),
    )
}

fn image() -> Image {
    Image {
        header: Header::new(5, "camera_1").with_seq(1),
        encoding: ImageEncoding::Bgr8,
        width: 4,
        height: 2,
        data: (0..24).collect(),
    }
}

fn anyskin() -> AnySkinFrame {
    AnySkinFrame {
        header: Header::new(9, "glove"),
        magnetometers: (0..5)
            .map(|i| Magnetometer {
                temperature_c: 30.0 + i as f32,
                bx: i as f32,
                by: -(i as f32),
                bz: 100.5,
            })
            .collect(),
        unit: "raw".into(),
    }
}

fn force() -> ForceSample {
    ForceSample {
        header: Header::new(11, "glove"),
        force: 80.25,
        unit: ForceUnit::RawNorm,
    }
}

fn keypoints() -> Keypoints2d {
    Keypoints2d {
        header: Header::new(12, "camera_2"),
        point_set: "ftf9".into(),
        width: 640,
        height: 480,
        points: vec![
            Keypoint2d {
                u_px: 10.5,
                v_px: 20.25,
                confidence: 0.9,
                visible: true,
                interpolated: false,
            },
            Keypoint2d {
                u_px: f64::NAN,
                v_px: f64::NAN,
                confidence: 0.0,
                visible: false,
                interpolated: false,
            },
        ],
    }
}

fn points() -> Points3d {
    Points3d {
        header: header(),
        point_set: "scene".into(),
        points: vec![
            Point3dObs {
                position_m: Point3::new(0.1, 0.2, 0.3),
                valid: true,
                reprojection_error_px: Some(0.4),
            },
            Point3dObs {
                position_m: Point3::new(f64::NAN, f64::NAN, f64::NAN),
                valid: false,
                reprojection_error_px: None,
            },
        ],
    }
}

fn ee_pose() -> EePose {
    EePose {
        header: header(),
        child_frame_id: "ee".into(),
        base_from_ee: pose(),
    }
}

fn robot_state() -> RobotState {
    RobotState {
        header: header(),
        base_from_ee: pose(),
        gripper_closed: true,
        gripper_width_m: 0.031,
        force: 2.5,
        force_unit: ForceUnit::Newton,
        keypoints: vec![Point3::new(0.0, 0.04, 0.16), Point3::new(0.0, -0.04, 0.16)],
    }
}

fn chunk() -> ActionChunk {
    ActionChunk {
        header: header(),
        force_unit: ForceUnit::RawNorm,
        steps: (0..20)
            .map(|i| ActionStep {
                robot_points: (0..9)
                    .map(|p| Point3::new(i as f64, p as f64, 0.5))
                    .collect(),
                gripper: -0.2,
                force: 80.0 + i as f64,
            })
            .collect(),
    }
}

fn gripper_command() -> GripperCommand {
    GripperCommand {
        header: header(),
        action: GripperAction::Grasp,
        width_m: 0.02,
        speed_m_s: 0.05,
        force_n: 10.0,
        target_force: None,
    }
}

fn controller_event() -> ControllerEvent {
    ControllerEvent {
        header: header(),
        event: ControllerEventKind::Converged,
        target_force: 80.0,
        measured_force: 77.0,
        gripper_width_m: 0.021,
        iteration: 14,
        force_unit: ForceUnit::RawNorm,
        detail: "within eps 5".into(),
    }
}

fn calibration() -> CameraCalibration {
    CameraCalibration {
        header: header(),
        camera_id: "camera_1".into(),
        width: 640,
        height: 480,
        k: Matrix3::new(615.0, 0.0, 320.0, 0.0, 615.0, 240.0, 0.0, 0.0, 1.0),
        dist: vec![0.1, -0.05, 0.001, 0.0, 0.0],
        base_from_camera: pose(),
    }
}

/// Encodes, checks the declared type, decodes.
fn roundtrip<M: ArrowMessage + std::fmt::Debug>(m: &M) -> M {
    let (arr, meta) = m.to_arrow().expect("encode");
    assert_eq!(arr.data_type(), &M::data_type(), "{} data type", M::KIND);
    assert_eq!(declared_kind(&meta), Some(M::KIND));
    M::from_arrow(arr.as_ref(), &meta).expect("decode")
}

#[test]
fn every_kind_roundtrips_exactly() {
    assert_eq!(roundtrip(&image()), image());
    assert_eq!(roundtrip(&anyskin()), anyskin());
    assert_eq!(roundtrip(&force()), force());
    assert_eq!(roundtrip(&gripper_command()), gripper_command());
    assert_eq!(roundtrip(&controller_event()), controller_event());
    assert_eq!(roundtrip(&chunk()), chunk());
    let tick = Tick { header: header() };
    assert_eq!(roundtrip(&tick), tick);
    let s = roundtrip(&robot_state());
    assert_eq!(s.keypoints, robot_state().keypoints);
    assert!(
        (s.base_from_ee.inverse() * pose())
            .translation
            .vector
            .norm()
            < 1e-12
    );
    assert!(
        roundtrip(&ee_pose())
            .base_from_ee
            .rotation
            .angle_to(&pose().rotation)
            < 1e-12
    );
    let c = roundtrip(&calibration());
    assert_eq!(c.k, calibration().k);
    assert_eq!(c.dist, calibration().dist);
    assert!((c.base_from_camera.inverse() * pose()).rotation.angle() < 1e-9);
}

#[test]
fn points_with_nan_roundtrip_when_marked_missing() {
    let k = roundtrip(&keypoints());
    assert_eq!(k.points[0], keypoints().points[0]);
    assert!(!k.points[1].visible && k.points[1].u_px.is_nan());
    let p = roundtrip(&points());
    assert_eq!(p.points[0], points().points[0]);
    assert!(!p.points[1].valid && p.points[1].reprojection_error_px.is_none());
}

#[test]
fn image_with_wrong_byte_count_names_the_size() {
    let (arr, meta) = image().to_arrow().unwrap();
    let short: ArrayRef = Arc::new(UInt8Array::from(vec![0u8; 23]));
    let err = Image::from_arrow(short.as_ref(), &meta).unwrap_err();
    assert!(err.to_string().contains("24 bytes (4x2x3 bgr8)"), "{err}");
    assert!(Image::from_arrow(arr.as_ref(), &meta).is_ok());
}

#[test]
fn image_without_width_names_the_key() {
    let (arr, mut meta) = image().to_arrow().unwrap();
    meta.remove(keys::WIDTH);
    let err = Image::from_arrow(arr.as_ref(), &meta).unwrap_err();
    assert!(
        matches!(err, SchemaError::MissingMeta { key: "width", .. }),
        "{err}"
    );
}

#[test]
fn image_with_unknown_encoding_is_refused() {
    let (arr, mut meta) = image().to_arrow().unwrap();
    meta.insert(keys::ENCODING.into(), MetaValue::Str("yuv422".into()));
    let err = Image::from_arrow(arr.as_ref(), &meta).unwrap_err();
    assert!(err.to_string().contains("yuv422"), "{err}");
}

#[test]
fn jpeg_image_must_start_with_soi() {
    let mut img = image();
    img.encoding = ImageEncoding::Jpeg;
    img.data = vec![1, 2, 3, 4, 5].into();
    assert!(img.to_arrow().is_err());
    img.data = vec![0xFF, 0xD8, 0xFF, 0xE0, 0, 0].into();
    assert_eq!(roundtrip(&img), img);
}

#[test]
fn nan_force_is_an_error_both_ways() {
    let mut f = force();
    f.force = f64::NAN;
    assert!(matches!(
        f.to_arrow(),
        Err(SchemaError::BadValue { field: "force", .. })
    ));
    let (_, meta) = force().to_arrow().unwrap();
    let fields = vec![Field::new("force", DataType::Float64, false)];
    let arr = StructArray::try_new(
        fields.into(),
        vec![Arc::new(Float64Array::from(vec![f64::INFINITY])) as ArrayRef],
        None,
    )
    .unwrap();
    let err = ForceSample::from_arrow(&arr, &meta).unwrap_err();
    assert!(err.to_string().contains("finite"), "{err}");
}

#[test]
fn force_with_unknown_unit_is_refused() {
    let (arr, mut meta) = force().to_arrow().unwrap();
    meta.insert(keys::UNIT.into(), MetaValue::Str("lbf".into()));
    assert!(
        ForceSample::from_arrow(arr.as_ref(), &meta)
            .unwrap_err()
            .to_string()
            .contains("lbf")
    );
}

#[test]
fn a_column_of_the_wrong_type_names_the_field() {
    let (_, meta) = force().to_arrow().unwrap();
    let arr = StructArray::try_new(
        vec![Field::new("force", DataType::Float32, false)].into(),
        vec![Arc::new(Float32Array::from(vec![1.0f32])) as ArrayRef],
        None,
    )
    .unwrap();
    let err = ForceSample::from_arrow(&arr, &meta).unwrap_err();
    assert!(
        matches!(err, SchemaError::WrongFieldType { field: "force", .. }),
        "{err}"
    );
}

#[test]
fn a_message_of_another_kind_is_named_in_the_error() {
    let (arr, meta) = force().to_arrow().unwrap();
    let err = RobotState::from_arrow(arr.as_ref(), &meta).unwrap_err();
    assert!(matches!(
        err,
        SchemaError::WrongKind {
            expected: "robot_state",
            ..
        }
    ));
}

/// Every decoder fed every other kind's payload (kind key stripped, so decoding really runs)
/// returns an error and never panics.
#[test]
fn every_decoder_rejects_every_other_payload_without_panicking() {
    let encoded: Vec<(&str, ArrayRef, Meta)> = vec![
        enc(&image()),
        enc(&anyskin()),
        enc(&force()),
        enc(&keypoints()),
        enc(&points()),
        enc(&ee_pose()),
        enc(&robot_state()),
        enc(&chunk()),
        enc(&gripper_command()),
        enc(&controller_event()),
        enc(&calibration()),
    ];
    fn enc<M: ArrowMessage>(m: &M) -> (&'static str, ArrayRef, Meta) {
        let (a, mut meta) = m.to_arrow().unwrap();
        meta.remove(keys::KIND);
        (M::KIND, a, meta)
    }
    fn check<M: ArrowMessage>(encoded: &[(&str, ArrayRef, Meta)]) {
        for (kind, arr, meta) in encoded {
            let r = M::from_arrow(arr.as_ref(), meta);
            if *kind == M::KIND {
                assert!(r.is_ok(), "{kind} must decode its own payload");
            } else {
                assert!(r.is_err(), "{} accepted a {kind} payload", M::KIND);
            }
        }
    }
    check::<Image>(&encoded);
    check::<AnySkinFrame>(&encoded);
    check::<ForceSample>(&encoded);
    check::<Keypoints2d>(&encoded);
    check::<Points3d>(&encoded);
    check::<EePose>(&encoded);
    check::<RobotState>(&encoded);
    check::<ActionChunk>(&encoded);
    check::<GripperCommand>(&encoded);
    check::<ControllerEvent>(&encoded);
    check::<CameraCalibration>(&encoded);
}

#[test]
fn non_unit_quaternion_is_refused() {
    let (arr, meta) = ee_pose().to_arrow().unwrap();
    let s = arr.as_any().downcast_ref::<StructArray>().unwrap();
    let mut cols: Vec<ArrayRef> = s.columns().to_vec();
    cols[3] = Arc::new(Float64Array::from(vec![2.0]));
    let bad = StructArray::try_new(s.fields().clone(), cols, None).unwrap();
    let err = EePose::from_arrow(&bad, &meta).unwrap_err();
    assert!(err.to_string().contains("unit norm"), "{err}");
}

#[test]
fn robot_keypoints_must_come_in_triples() {
    let (arr, meta) = robot_state().to_arrow().unwrap();
    let s = arr.as_any().downcast_ref::<StructArray>().unwrap();
    let mut cols: Vec<ArrayRef> = s.columns().to_vec();
    cols[10] = crate::columns::list_f64_col("t", &[vec![1.0, 2.0]]).unwrap();
    let bad = StructArray::try_new(s.fields().clone(), cols, None).unwrap();
    let err = RobotState::from_arrow(&bad, &meta).unwrap_err();
    assert!(
        matches!(
            err,
            SchemaError::WrongShape {
                field: "keypoints_m",
                actual: 2,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn ragged_action_chunk_is_refused() {
    let mut c = chunk();
    c.steps[3].robot_points.pop();
    assert!(matches!(
        c.to_arrow(),
        Err(SchemaError::WrongShape {
            field: "robot_points_m",
            ..
        })
    ));
}

#[test]
fn non_rigid_extrinsics_are_refused() {
    let mut m = isometry_to_row_major(&pose());
    m[0] *= 2.0;
    assert!(
        isometry_from_row_major(&m)
            .unwrap_err()
            .contains("rotation")
    );
    let back = isometry_from_row_major(&isometry_to_row_major(&pose())).unwrap();
    assert!((back.inverse() * pose()).translation.vector.norm() < 1e-12);
}

#[test]
fn calibration_with_odd_distortion_count_is_refused() {
    let mut c = calibration();
    c.dist = vec![0.1, 0.2, 0.3];
    assert!(matches!(
        c.to_arrow(),
        Err(SchemaError::WrongShape { field: "dist", .. })
    ));
}

#[test]
fn negative_gripper_width_is_refused() {
    let mut g = gripper_command();
    g.width_m = -0.01;
    assert!(g.to_arrow().is_err());
}

#[test]
fn missing_stamp_is_named() {
    let (arr, mut meta) = anyskin().to_arrow().unwrap();
    meta.remove(keys::STAMP_NS);
    let err = AnySkinFrame::from_arrow(arr.as_ref(), &meta).unwrap_err();
    assert!(err.to_string().contains("stamp_ns"), "{err}");
}

#[test]
fn an_image_moved_into_arrow_is_the_same_message_and_still_checked() {
    let img = image();
    let (copied, meta_c) = img.to_arrow().unwrap();
    let (moved, meta_m) = img.clone().into_arrow().unwrap();
    assert_eq!(meta_c, meta_m);
    assert_eq!(copied.to_data(), moved.to_data());
    assert_eq!(Image::from_arrow(moved.as_ref(), &meta_m).unwrap(), img);
    let mut bad = image();
    bad.data = bad.data[..bad.data.len() - 1].into();
    assert!(matches!(
        bad.into_arrow(),
        Err(SchemaError::WrongShape { .. })
    ));
}

#[test]
fn a_tick_refuses_another_payload_and_needs_its_stamp() {
    let (_, meta) = Tick { header: header() }.to_arrow().unwrap();
    let bytes: ArrayRef = Arc::new(UInt8Array::from(vec![1u8]));
    let err = Tick::from_arrow(bytes.as_ref(), &meta).unwrap_err();
    assert!(
        err.to_string().contains("tick: expected Arrow type Null"),
        "{err}"
    );
    let (arr, mut meta) = Tick { header: header() }.to_arrow().unwrap();
    meta.remove(keys::STAMP_NS);
    let err = Tick::from_arrow(arr.as_ref(), &meta).unwrap_err();
    assert!(err.to_string().contains("stamp_ns"), "{err}");
}

#[test]
fn image_pixels_are_shared_not_copied_through_arrow() {
    let img = image();
    let ptr = img.data.as_ptr();
    // encoding by reference or by value: the array's values are the image's bytes
    let (by_ref, _) = img.to_arrow().unwrap();
    let (array, meta) = img.clone().into_arrow().unwrap();
    for a in [&by_ref, &array] {
        let v = a.as_any().downcast_ref::<UInt8Array>().unwrap();
        assert_eq!(v.values().as_ptr(), ptr);
    }
    // decoding: the image's bytes are the array's
    let back = Image::from_arrow(array.as_ref(), &meta).unwrap();
    assert_eq!(back.data.as_ptr(), ptr);
    assert_eq!(back, img);
    // a slice of a larger array decodes to that slice, still shared
    let big = UInt8Array::from((0..48u8).collect::<Vec<_>>());
    let slice = big.slice(24, 24);
    let part = Image::from_arrow(&slice, &meta).unwrap();
    assert_eq!(&part.data[..], &(24..48u8).collect::<Vec<_>>()[..]);
    assert_eq!(part.data.as_ptr(), unsafe { big.values().as_ptr().add(24) });
}

#[test]
fn pixels_give_their_vec_back_without_a_copy_when_they_own_it() {
    let v: Vec<u8> = vec![1, 2, 3];
    let ptr = v.as_ptr();
    let p = Pixels::from(v);
    assert_eq!(p.as_ptr(), ptr);
    assert_eq!(p.clone().as_ptr(), ptr, "clones share");
    let shared = p.clone();
    let copied = p.into_vec();
    assert_ne!(copied.as_ptr(), ptr, "shared: a copy");
    assert_eq!(copied, [1, 2, 3]);
    let owned = shared.into_vec();
    assert_eq!(owned.as_ptr(), ptr, "sole owner: the same allocation");
    assert_eq!(
        format!("{:?}", Pixels::from(&[0u8; 5][..])),
        "Pixels(5 bytes)"
    );
}
