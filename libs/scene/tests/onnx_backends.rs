//! The optional ONNX backends, run through ONNX Runtime with small models this test writes:
//! a random-filter convolution as the dense feature extractor (propagation), and a window model
//! with CoTracker's online interface that keeps every query where it is (a static tracker:
//! on a static scene it must return the points unchanged, through the resize and coordinate
//! scaling of the window). Plus the errors for missing, corrupt and mismatched models.

mod common;

use std::path::Path;

use candle_onnx::onnx;
use common::{Scene, moving_pose};
use feelforce_scene::onnx::OnnxOnlineTracker;
use feelforce_scene::{PointTracker, PropagateConfig, Propagator};
use nalgebra::{Isometry3, Point2, Translation3, UnitQuaternion, Vector3};
use prost::Message;

const FLOAT: i32 = onnx::tensor_proto::DataType::Float as i32;
const INT64: i32 = onnx::tensor_proto::DataType::Int64 as i32;

fn value(name: &str, dims: &[Result<i64, &str>]) -> onnx::ValueInfoProto {
    use onnx::tensor_shape_proto::{Dimension, dimension::Value};
    onnx::ValueInfoProto {
        name: name.into(),
        r#type: Some(onnx::TypeProto {
            value: Some(onnx::type_proto::Value::TensorType(
                onnx::type_proto::Tensor {
                    elem_type: FLOAT,
                    shape: Some(onnx::TensorShapeProto {
                        dim: dims
                            .iter()
                            .map(|d| Dimension {
                                value: Some(match d {
                                    Ok(n) => Value::DimValue(*n),
                                    Err(s) => Value::DimParam((*s).into()),
                                }),
                                ..Default::default()
                            })
                            .collect(),
                    }),
                },
            )),
            ..Default::default()
        }),
        ..Default::default()
    }
}

fn node(
    op: &str,
    inputs: &[&str],
    output: &str,
    attribute: Vec<onnx::AttributeProto>,
) -> onnx::NodeProto {
    onnx::NodeProto {
        op_type: op.into(),
        name: output.into(),
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.into()],
        attribute,
        ..Default::default()
    }
}

fn ints(name: &str, v: &[i64]) -> onnx::AttributeProto {
    onnx::AttributeProto {
        name: name.into(),
        r#type: onnx::attribute_proto::AttributeType::Ints as i32,
        ints: v.to_vec(),
        ..Default::default()
    }
}

fn int(name: &str, v: i64) -> onnx::AttributeProto {
    onnx::AttributeProto {
        name: name.into(),
        r#type: onnx::attribute_proto::AttributeType::Int as i32,
        i: v,
        ..Default::default()
    }
}

fn write(path: &Path, graph: onnx::GraphProto) {
    let model = onnx::ModelProto {
        ir_version: 8,
        producer_name: "feelforce-scene tests".into(),
        opset_import: vec![onnx::OperatorSetIdProto {
            domain: String::new(),
            version: 17,
        }],
        graph: Some(graph),
        ..Default::default()
    };
    std::fs::write(path, model.encode_to_vec()).expect("write model");
}

/// 5x5 mean filter, then a convolution 3 -> 32 channels with 17x17 seeded zero-mean random
/// filters at stride 4 (a coarse, smooth feature map like DIFT's), dynamic image size.
fn feature_model(path: &Path) {
    let (c, k) = (32usize, 17usize);
    let mut state = 0x1234_5678u64;
    let mut w: Vec<f32> = (0..c * 3 * k * k)
        .map(|_| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 33) as f32 / (1u64 << 31) as f32) - 0.5
        })
        .collect();
    // Zero-mean filters respond to texture, not to brightness.
    for f in w.chunks_mut(3 * k * k) {
        let m = f.iter().sum::<f32>() / f.len() as f32;
        f.iter_mut().for_each(|v| *v -= m);
    }
    let weight = onnx::TensorProto {
        name: "w".into(),
        dims: vec![c as i64, 3, k as i64, k as i64],
        data_type: FLOAT,
        float_data: w,
        ..Default::default()
    };
    write(
        path,
        onnx::GraphProto {
            name: "features".into(),
            node: vec![
                node(
                    "AveragePool",
                    &["image"],
                    "smooth",
                    vec![
                        ints("kernel_shape", &[5, 5]),
                        ints("pads", &[2, 2, 2, 2]),
                        ints("strides", &[1, 1]),
                    ],
                ),
                node(
                    "Conv",
                    &["smooth", "w"],
                    "features",
                    vec![
                        ints("pads", &[8, 8, 8, 8]),
                        ints("strides", &[4, 4]),
                        ints("kernel_shape", &[17, 17]),
                    ],
                ),
            ],
            initializer: vec![weight],
            input: vec![value("image", &[Ok(1), Ok(3), Err("h"), Err("w")])],
            output: vec![value(
                "features",
                &[Ok(1), Ok(c as i64), Err("fh"), Err("fw")],
            )],
            ..Default::default()
        },
    );
}

/// CoTracker-like window model (T = 8, 120x160 input) that returns every query's (x, y) at every
/// step with visibility 1; the video enters through a zero-weighted mean so it is a real input.
fn static_tracker_model(path: &Path) {
    let t = 8i64;
    let i64s = |name: &str, v: &[i64]| onnx::TensorProto {
        name: name.into(),
        dims: vec![v.len() as i64],
        data_type: INT64,
        int64_data: v.to_vec(),
        ..Default::default()
    };
    let f32s = |name: &str, dims: Vec<i64>, v: Vec<f32>| onnx::TensorProto {
        name: name.into(),
        dims,
        data_type: FLOAT,
        float_data: v,
        ..Default::default()
    };
    write(
        path,
        onnx::GraphProto {
            name: "online_tracker".into(),
            node: vec![
                node("Slice", &["queries", "s1", "s3", "ax2"], "xy", vec![]),
                node("Unsqueeze", &["xy", "ax1"], "xy1", vec![]),
                node("ReduceMean", &["video"], "vmean", vec![int("keepdims", 0)]),
                node("Mul", &["vmean", "zero"], "vzero", vec![]),
                node("Add", &["xy1", "steps"], "xyt", vec![]),
                node("Add", &["xyt", "vzero"], "tracks", vec![]),
                node(
                    "ReduceSum",
                    &["tracks", "ax3"],
                    "sum",
                    vec![int("keepdims", 0)],
                ),
                node("Mul", &["sum", "zero"], "sum0", vec![]),
                node("Add", &["sum0", "one"], "visibility", vec![]),
            ],
            initializer: vec![
                i64s("s1", &[1]),
                i64s("s3", &[3]),
                i64s("ax2", &[2]),
                i64s("ax1", &[1]),
                i64s("ax3", &[3]),
                f32s("steps", vec![1, t, 1, 1], vec![0.0; t as usize]),
                f32s("zero", vec![], vec![0.0]),
                f32s("one", vec![], vec![1.0]),
            ],
            input: vec![
                value("video", &[Ok(1), Ok(t), Ok(3), Ok(120), Ok(160)]),
                value("queries", &[Ok(1), Err("n"), Ok(3)]),
            ],
            output: vec![
                value("tracks", &[Ok(1), Ok(t), Err("n"), Ok(2)]),
                value("visibility", &[Ok(1), Ok(t), Err("n")]),
            ],
            ..Default::default()
        },
    );
}

#[test]
fn onnx_features_propagate_points() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("features.onnx");
    feature_model(&model);
    let scene = Scene::new(61);
    let a = [moving_pose(0, 0.0), moving_pose(1, 0.0)];
    // Shifted objects (translation only: the random filters are not rotation invariant).
    let shift = |p: &Isometry3<f64>, dx: f64, dy: f64| Translation3::new(dx, dy, 0.0) * p;
    let b = [shift(&a[0], 0.021, -0.013), shift(&a[1], -0.017, 0.024)];
    let plane: Vec<(usize, Point2<f64>)> = (0..2)
        .flat_map(|o| scene.object_points(o).into_iter().map(move |p| (o, p)))
        .collect();
    let pa: Vec<Point2<f64>> = plane
        .iter()
        .map(|(o, p)| scene.project(&a[*o], *p))
        .collect();
    let pb: Vec<Point2<f64>> = plane
        .iter()
        .map(|(o, p)| scene.project(&b[*o], *p))
        .collect();
    let mut prop = Propagator::new(PropagateConfig {
        model: Some(model),
        min_confidence: 0.5,
        ..Default::default()
    })
    .expect("ONNX propagator");
    let out = prop
        .propagate(&scene.render(&a, &[]), &pa, &scene.render(&b, &[]))
        .expect("propagate");
    for (k, (o, t)) in out.iter().zip(&pb).enumerate() {
        let e = (Point2::new(o.u_px, o.v_px) - t).norm();
        assert!(e < 1.0, "point {k}: {e:.2} px off ({o:?})");
    }
}

#[test]
fn onnx_online_tracker_keeps_a_static_scene_still_through_the_window() {
    let dir = tempfile::tempdir().expect("tmp");
    let model = dir.path().join("tracker.onnx");
    static_tracker_model(&model);
    let scene = Scene::new(71);
    let poses = [moving_pose(0, 0.0), moving_pose(1, 0.0)];
    let img = scene.render(&poses, &[]);
    let pts = vec![
        Point2::new(100.5, 200.25),
        Point2::new(400.0, 300.0),
        Point2::new(12.0, 470.0),
    ];
    let mut tr = OnnxOnlineTracker::new(&model, 1, &img, &pts).expect("tracker");
    assert_eq!(tr.window(), 8);
    for _ in 0..12 {
        let out = tr.track(&img).expect("track");
        for (o, p) in out.iter().zip(&pts) {
            assert!(o.visible);
            assert!(
                (Point2::new(o.u_px, o.v_px) - p).norm() < 1e-3,
                "{o:?} vs {p}"
            );
        }
    }
}

#[test]
fn missing_corrupt_and_mismatched_models_are_clear_errors() {
    let dir = tempfile::tempdir().expect("tmp");
    let missing = dir.path().join("nope.onnx");
    let e = Propagator::new(PropagateConfig {
        model: Some(missing.clone()),
        ..Default::default()
    })
    .err()
    .expect("missing")
    .to_string();
    assert!(e.contains("nope.onnx") && e.contains("not found"), "{e}");

    let corrupt = dir.path().join("corrupt.onnx");
    std::fs::write(&corrupt, b"\x08\x07garbage that is not a protobuf model").expect("write");
    let e = Propagator::new(PropagateConfig {
        model: Some(corrupt),
        ..Default::default()
    })
    .err()
    .expect("corrupt")
    .to_string();
    assert!(e.contains("corrupt.onnx"), "{e}");

    // A feature model handed to the tracker: wrong interface, named.
    let features = dir.path().join("features.onnx");
    feature_model(&features);
    let scene = Scene::new(81);
    let img = scene.render(&[moving_pose(0, 0.0), moving_pose(1, 0.0)], &[]);
    let e = OnnxOnlineTracker::new(&features, 1, &img, &[Point2::new(5.0, 5.0)])
        .err()
        .expect("mismatch")
        .to_string();
    assert!(
        e.contains("video") && e.contains("queries") && e.contains("features.onnx"),
        "{e}"
    );
    let _ = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.0);
}
