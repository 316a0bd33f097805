//! Golden tests of the nodes through dora's own testing entry point: each node binary runs
//! with `DORA_TEST_WITH_INPUTS` (dora's integration-testing mode: inputs from a JSON file,
//! outputs to a JSONL file, no daemon), and
//! - its outputs match the checked-in golden file `tests/golden/<node>.jsonl` (regenerate with
//!   `FF_BLESS=1 cargo test -p feelforce-tests --test golden` and review the diff);
//! - the same node driven in one process by the registry (`feelforce-nodes`, what the
//!   in-process runner uses) on the same inputs sends the same outputs, in the same order.
//!
//! Compared: each output's id and its payload (dora's JSON of the Arrow data; floats within
//! 1e-7 relative, f32's precision). dora's output file holds no metadata, so headers are not compared here.

use std::path::{Path, PathBuf};
use std::process::Command;

use arrow::array::{Array, ArrayRef};
use arrow::record_batch::RecordBatch;
use feelforce_graph::Registry;
use feelforce_node::{Ctx, Env, Message, Next};
use feelforce_nodes::Nodes;
use feelforce_schemas::{
    ArrowMessage, EePose, ForceSample, ForceUnit, GripperAction, GripperCommand, Header,
    Keypoint2d, Keypoints2d, Meta, Point3dObs, Points3d, RobotState,
};
use feelforce_tests::node_bin;
use nalgebra::Point3;
use serde_json::{Value, json};

/// One input event: time offset (s), input id, payload.
struct Event {
    t_s: f64,
    input: &'static str,
    /// `None`: a timer's tick (no payload).
    data: Option<ArrayRef>,
    meta: Meta,
}

fn event<M: ArrowMessage>(t_s: f64, input: &'static str, msg: &M) -> Event {
    let (data, meta) = msg.to_arrow().expect("a valid test message");
    Event {
        t_s,
        input,
        data: Some(data),
        meta,
    }
}

struct Case {
    node: &'static str,
    env: Vec<(&'static str, String)>,
    outputs: Vec<&'static str>,
    events: Vec<Event>,
}

/// One output: its id and its payload as dora writes it.
#[derive(Debug, Clone)]
struct Out {
    id: String,
    data: Value,
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The node binary in dora's testing mode.
fn through_dora(case: &Case, dir: &Path) -> Vec<Out> {
    let mut events = Vec::new();
    for (i, e) in case.events.iter().enumerate() {
        let Some(data) = &e.data else {
            events.push(json!({"time_offset_secs": e.t_s, "type": "Input", "id": e.input}));
            continue;
        };
        let file = dir.join(format!("input-{i}.arrow"));
        let batch = RecordBatch::try_from_iter([("data", data.clone())]).unwrap();
        let mut w = arrow::ipc::writer::FileWriter::try_new(
            std::fs::File::create(&file).unwrap(),
            &batch.schema(),
        )
        .unwrap();
        w.write(&batch).unwrap();
        w.finish().unwrap();
        events.push(json!({
            "time_offset_secs": e.t_s,
            "type": "Input",
            "id": e.input,
            "metadata": serde_json::to_value(feelforce_dora::params_from_meta(&e.meta)).unwrap(),
            "path": file,
            "batch_index": 0,
            "column": "data",
        }));
    }
    let input = json!({
        "id": "golden",
        "outputs": case.outputs,
        "events": events,
    });
    let input_file = dir.join("inputs.json");
    std::fs::write(&input_file, serde_json::to_vec_pretty(&input).unwrap()).unwrap();
    let out_file = dir.join("outputs.jsonl");
    let mut cmd = Command::new(node_bin(case.node));
    // the node's configuration is this case's env only
    for (k, _) in std::env::vars() {
        if k.starts_with("FF_") && k != "FF_HAND_MODELS" && k != "FF_PANDA_ASSETS" {
            cmd.env_remove(k);
        }
    }
    let out = cmd
        .current_dir(dir)
        .envs(case.env.iter().map(|(k, v)| (*k, v.as_str())))
        .env("DORA_TEST_WITH_INPUTS", &input_file)
        .env("DORA_TEST_WRITE_OUTPUTS_TO", &out_file)
        .env("DORA_TEST_NO_OUTPUT_TIME_OFFSET", "1")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{} in dora's testing mode failed:\n{}",
        case.node,
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::read_to_string(&out_file)
        .unwrap_or_default()
        .lines()
        .map(|l| {
            let v: Value = serde_json::from_str(l).unwrap();
            Out {
                id: v["id"].as_str().unwrap().to_owned(),
                data: v.get("data").cloned().unwrap_or(Value::Null),
            }
        })
        .collect()
}

/// dora's JSON of a payload: a column `inner`, one value per row.
fn json_of(array: &ArrayRef) -> Value {
    if array.is_empty() {
        return Value::Array(Vec::new());
    }
    let batch = RecordBatch::try_from_iter([("inner", array.clone())]).unwrap();
    let mut w = arrow_json::ArrayWriter::new(Vec::new());
    w.write(&batch).unwrap();
    w.finish().unwrap();
    let rows: Vec<serde_json::Map<String, Value>> =
        serde_json::from_slice(&w.into_inner()).unwrap();
    Value::Array(
        rows.into_iter()
            .map(|mut r| r.remove("inner").unwrap_or(Value::Null))
            .collect(),
    )
}

/// The case's inputs again, in-process, each message stamped at an end of i64 (`i64::MIN`,
/// `i64::MAX`, alternating): an input may be refused (an error), the node must not panic
/// (debug builds check every stamp subtraction for overflow).
fn hostile_stamps(case: &Case) {
    let dir = tempfile::tempdir().unwrap();
    let env: Env = case
        .env
        .iter()
        .map(|(k, v)| ((*k).to_owned(), v.clone()))
        .collect();
    let spec = Nodes.spec(case.node).expect("a registered node");
    if spec.source {
        return;
    }
    let mut node = Nodes
        .build(case.node, &env, dir.path())
        .unwrap()
        .unwrap_or_else(|e| panic!("{}: {e}", case.node));
    node.declared_outputs(
        &case
            .outputs
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>(),
    );
    for (i, e) in case.events.iter().enumerate() {
        let t = (e.t_s * 1e9) as i64;
        let mut ctx = Ctx::new(t);
        let msg = match &e.data {
            Some(data) => {
                let mut meta = e.meta.clone();
                let extreme = if i % 2 == 0 { i64::MIN } else { i64::MAX };
                meta.insert(
                    feelforce_schemas::meta::keys::STAMP_NS.into(),
                    feelforce_schemas::MetaValue::Int(extreme),
                );
                Message {
                    data: data.clone(),
                    meta,
                    sent_ns: t as u64,
                }
            }
            None => Message::tick(t as u64),
        };
        let _ = node.on_input(&mut ctx, e.input, &msg);
        let _ = node.on_idle(&mut ctx);
    }
    let mut ctx = Ctx::new(i64::MAX / 2);
    let _ = node.finish(&mut ctx);
}

/// The same node built by the registry and driven in this process, its clock the events'.
fn in_process(case: &Case, dir: &Path) -> Vec<Out> {
    let env: Env = case
        .env
        .iter()
        .map(|(k, v)| ((*k).to_owned(), v.clone()))
        .collect();
    let spec = Nodes.spec(case.node).expect("a registered node");
    let mut node = Nodes
        .build(case.node, &env, dir)
        .unwrap()
        .unwrap_or_else(|e| panic!("{}: {e}", case.node));
    node.declared_outputs(
        &case
            .outputs
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>(),
    );
    let mut out = Vec::new();
    let mut keep = |ctx: &mut Ctx| {
        for (id, msg) in ctx.take() {
            out.push(Out {
                id: id.into_owned(),
                data: json_of(&msg.data),
            });
        }
    };
    for e in &case.events {
        let t = (e.t_s * 1e9) as i64;
        let mut ctx = Ctx::new(t);
        let msg = match &e.data {
            Some(data) => Message {
                data: data.clone(),
                meta: e.meta.clone(),
                sent_ns: t as u64,
            },
            None => Message::tick(t as u64),
        };
        let kind = spec.input(e.input).expect("a declared input");
        feelforce_node::check_kind(e.input, kind, &msg).unwrap();
        node.on_input(&mut ctx, e.input, &msg).unwrap();
        keep(&mut ctx);
    }
    if spec.source {
        let mut now = 0i64;
        loop {
            let mut ctx = Ctx::new(now);
            let next = node.produce(&mut ctx).unwrap();
            keep(&mut ctx);
            match next {
                Next::Done => break,
                Next::Now => now += 1_000_000,
                Next::At(t) => now = t.max(now + 1),
            }
        }
    }
    let mut ctx = Ctx::new(i64::MAX / 2);
    node.finish(&mut ctx).unwrap();
    keep(&mut ctx);
    out
}

fn same_value(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            // f32 columns: dora writes the widened f64, arrow's JSON the shortest f32
            x == y || (x - y).abs() <= 1e-7 * x.abs().max(y.abs())
        }
        // arrow's JSON writes NaN as null; dora writes it back as "NaN"
        (Value::Null, Value::String(s)) | (Value::String(s), Value::Null) => {
            matches!(s.as_str(), "NaN" | "Infinity" | "-Infinity")
        }
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same_value(a, b))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| same_value(v, w)))
        }
        _ => a == b,
    }
}

fn same(what: &str, a: &[Out], b: &[Out]) {
    assert_eq!(
        a.iter().map(|o| o.id.as_str()).collect::<Vec<_>>(),
        b.iter().map(|o| o.id.as_str()).collect::<Vec<_>>(),
        "{what}: output ids differ"
    );
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            same_value(&x.data, &y.data),
            "{what}: output {i} ({}) differs:\n{}\nvs\n{}",
            x.id,
            x.data,
            y.data
        );
    }
}

fn check(case: Case) {
    check_with(case, true);
}

/// Runs `case` through dora's testing mode (in `<dir>/dora`) and in-process (in
/// `<dir>/local`); their outputs must be the same. The folder and dora's outputs.
fn both_runners(case: &Case) -> (tempfile::TempDir, Vec<Out>) {
    let dir = tempfile::tempdir().unwrap();
    let dora_dir = dir.path().join("dora");
    let local_dir = dir.path().join("local");
    std::fs::create_dir_all(&dora_dir).unwrap();
    std::fs::create_dir_all(&local_dir).unwrap();
    let dora = through_dora(case, &dora_dir);
    let local = in_process(case, &local_dir);
    same(
        &format!("{}: dora's testing mode vs in-process", case.node),
        &dora,
        &local,
    );
    (dir, dora)
}

/// `golden`: also against `tests/golden/<node>.jsonl` (nodes whose numbers do not depend on
/// the CPU's floating point kernels).
fn check_with(case: Case, golden: bool) -> Vec<Out> {
    let (_dir, dora) = both_runners(&case);
    hostile_stamps(&case);
    assert!(!dora.is_empty(), "{}: no outputs", case.node);
    if golden {
        against_golden(&case, &dora);
    }
    dora
}

/// `dora`'s outputs against `tests/golden/<node>.jsonl` (`FF_BLESS=1` writes it).
fn against_golden(case: &Case, dora: &[Out]) {
    let golden = repo()
        .join("tests/golden")
        .join(format!("{}.jsonl", case.node));
    let text: String = dora
        .iter()
        .map(|o| format!("{}\n", json!({"id": o.id, "data": o.data})))
        .collect();
    if std::env::var_os("FF_BLESS").is_some() {
        std::fs::create_dir_all(golden.parent().unwrap()).unwrap();
        std::fs::write(&golden, text).unwrap();
        return;
    }
    let expected = std::fs::read_to_string(&golden).unwrap_or_else(|_| {
        panic!(
            "{} missing: run FF_BLESS=1 cargo test -p feelforce-tests --test golden and review it",
            golden.display()
        )
    });
    let expected: Vec<Out> = expected
        .lines()
        .map(|l| {
            let v: Value = serde_json::from_str(l).unwrap();
            Out {
                id: v["id"].as_str().unwrap().to_owned(),
                data: v["data"].clone(),
            }
        })
        .collect();
    same(
        &format!("{}: vs {}", case.node, golden.display()),
        dora,
        &expected,
    );
}

fn header(t_ns: i64, frame: &str) -> Header {
    Header::new(t_ns, frame)
}

#[test]
fn force_controller() {
    let grasp = GripperCommand {
        header: header(10_000_000, "gripper"),
        action: GripperAction::Grasp,
        width_m: 0.0,
        speed_m_s: 0.05,
        force_n: 0.0,
        target_force: Some(30.0),
    };
    let mut events = vec![event(0.01, "policy", &grasp)];
    // the fingertip: nothing, then contact, then the target
    for i in 0..30 {
        let f = ForceSample {
            header: header(20_000_000 + i * 10_000_000, "fingertip"),
            force: if i < 8 { 0.2 } else { (i - 8) as f64 * 4.0 },
            unit: ForceUnit::RawNorm,
        };
        events.push(event(0.02 + i as f64 * 0.01, "force", &f));
    }
    let open = GripperCommand {
        header: header(400_000_000, "gripper"),
        action: GripperAction::Move,
        width_m: 0.08,
        speed_m_s: 0.1,
        force_n: 0.0,
        target_force: None,
    };
    events.push(event(0.4, "policy", &open));
    check(Case {
        node: "ff-force-controller",
        env: vec![("FF_FORCE_SETTLE_SAMPLES", "2".into())],
        outputs: vec!["gripper", "events"],
        events,
    });
}

/// Pixels of `p_base` in a camera of `calibration`.
fn project(cal: &feelforce_geometry::Calibration, camera: &str, p: Point3<f64>) -> (f64, f64) {
    let cam = &cal.cameras[camera];
    let uv = cam.project(&p).unwrap();
    (uv.x, uv.y)
}

#[test]
fn triangulator() {
    let cal_path = repo().join("dataflows/sim-calibration.yml");
    let cal = feelforce_geometry::Calibration::load(&cal_path).unwrap();
    let points = [
        Point3::new(0.5, 0.0, 0.1),
        Point3::new(0.45, 0.1, 0.05),
        Point3::new(0.6, -0.1, 0.2),
    ];
    let mut events = Vec::new();
    for f in 0..4i64 {
        for (c, camera) in ["camera_1", "camera_2"].into_iter().enumerate() {
            let kps = points
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let (u, v) = project(
                        &cal,
                        camera,
                        *p + nalgebra::Vector3::new(0.0, 0.01 * f as f64, 0.0),
                    );
                    Keypoint2d {
                        u_px: u + 0.3 * ((i + c) as f64).sin(),
                        v_px: v - 0.2,
                        confidence: 0.9,
                        visible: !(f == 2 && i == 1 && c == 0),
                        interpolated: false,
                    }
                })
                .collect();
            let msg = Keypoints2d {
                header: header(1_000_000_000 + f * 33_000_000, camera),
                point_set: "scene".into(),
                width: 640,
                height: 480,
                points: kps,
            };
            events.push(event(
                0.01 + f as f64 * 0.02 + c as f64 * 0.005,
                camera,
                &msg,
            ));
        }
    }
    check(Case {
        node: "ff-triangulator",
        env: vec![(
            "FF_TRIANGULATOR_CALIBRATION",
            cal_path.display().to_string(),
        )],
        outputs: vec!["points"],
        events,
    });
}

#[test]
fn gap_filler() {
    let mut events = Vec::new();
    for f in 0..12i64 {
        let kps = (0..3)
            .map(|i| {
                let seen = !(3..6).contains(&f) || i != 1;
                if seen {
                    Keypoint2d {
                        u_px: 100.0 + 5.0 * f as f64 + 10.0 * i as f64,
                        v_px: 200.0 - 2.0 * f as f64,
                        confidence: 0.95,
                        visible: true,
                        interpolated: false,
                    }
                } else {
                    Keypoint2d::MISSING
                }
            })
            .collect();
        let msg = Keypoints2d {
            header: header(f * 33_000_000, "camera_1"),
            point_set: "mediapipe21".into(),
            width: 640,
            height: 480,
            points: kps,
        };
        events.push(event(0.01 + f as f64 * 0.005, "camera_1", &msg));
    }
    check(Case {
        node: "ff-gap-filler",
        env: vec![],
        outputs: vec!["keypoints"],
        events,
    });
}

#[test]
fn retargeter() {
    let mut events = Vec::new();
    for f in 0..6i64 {
        let t = 1_000_000_000 + f * 33_000_000;
        let pinch = 0.06 - 0.01 * f as f64;
        let wrist = Point3::new(0.4, 0.0, 0.3);
        // wrist, index MCP, PIP, DIP, tip, thumb CMC, MCP, IP, tip
        let pts = [
            wrist,
            Point3::new(0.48, 0.02, 0.28),
            Point3::new(0.51, 0.02, 0.25),
            Point3::new(0.53, 0.02, 0.23),
            Point3::new(0.55, 0.02, 0.21),
            Point3::new(0.43, -0.02, 0.28),
            Point3::new(0.47, -0.03, 0.25),
            Point3::new(0.51, -0.03, 0.23),
            Point3::new(0.55, 0.02 - pinch, 0.21),
        ];
        let hand = Points3d {
            header: header(t, "base"),
            point_set: "ftf9".into(),
            points: pts
                .iter()
                .map(|p| Point3dObs {
                    position_m: *p,
                    valid: true,
                    reprojection_error_px: Some(0.5),
                })
                .collect(),
        };
        let force = ForceSample {
            header: header(t - 2_000_000, "glove"),
            force: 3.0 * f as f64,
            unit: ForceUnit::RawNorm,
        };
        events.push(event(0.01 + f as f64 * 0.01, "force", &force));
        events.push(event(0.015 + f as f64 * 0.01, "hand", &hand));
    }
    check(Case {
        node: "ff-retargeter",
        env: vec![],
        outputs: vec!["robot_state"],
        events,
    });
}

#[test]
fn synthetic_source() {
    check(Case {
        node: "ff-synthetic-source",
        env: vec![
            ("FF_SYNTH_KIND", "force".into()),
            ("FF_SYNTH_COUNT", "5".into()),
            ("FF_SYNTH_HZ", "200".into()),
        ],
        outputs: vec!["out"],
        events: Vec::new(),
    });
}

#[test]
fn replay() {
    // a recording with two topics, written by the recorder node itself
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    let env: Env = [("FF_RECORDER_PATH".to_owned(), path.display().to_string())]
        .into_iter()
        .collect();
    let mut rec = Nodes
        .build("ff-recorder", &env, dir.path())
        .unwrap()
        .unwrap();
    for i in 0..6i64 {
        let f = ForceSample {
            header: header(i * 10_000_000, "glove"),
            force: i as f64,
            unit: ForceUnit::RawNorm,
        };
        let (data, meta) = f.to_arrow().unwrap();
        let t = 1_000_000_000 + i * 10_000_000;
        let msg = Message {
            data,
            meta,
            sent_ns: t as u64,
        };
        let mut ctx = Ctx::new(t);
        rec.on_input(&mut ctx, if i % 2 == 0 { "force" } else { "other" }, &msg)
            .unwrap();
    }
    rec.finish(&mut Ctx::new(2_000_000_000)).unwrap();
    drop(rec);
    check(Case {
        node: "ff-replay",
        env: vec![
            ("FF_REPLAY_PATH", path.display().to_string()),
            ("FF_REPLAY_SPEED", "0".into()),
            // dora's testing mode declares no outputs: the topic filter picks them
            ("FF_REPLAY_TOPICS", "force".into()),
        ],
        outputs: vec!["force"],
        events: Vec::new(),
    });
}

fn tick(t_s: f64, input: &'static str) -> Event {
    Event {
        t_s,
        input,
        data: None,
        meta: Meta::new(),
    }
}

fn down_pose(x: f64, y: f64, z: f64) -> nalgebra::Isometry3<f64> {
    let r = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
        1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
    ));
    nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(x, y, z),
        nalgebra::UnitQuaternion::from_rotation_matrix(&r),
    )
}

fn robot_state(t_ns: i64, x: f64, closed: bool) -> RobotState {
    RobotState {
        header: header(t_ns, "base"),
        base_from_ee: down_pose(x, 0.0, 0.3),
        gripper_closed: closed,
        gripper_width_m: if closed { 0.03 } else { 0.08 },
        force: 0.0,
        force_unit: ForceUnit::RawNorm,
        keypoints: (0..9)
            .map(|i| {
                Point3::new(
                    x + 0.01 * i as f64,
                    0.02 * (i % 3) as f64,
                    0.3 - 0.01 * i as f64,
                )
            })
            .collect(),
    }
}

/// The simulator node: timer ticks in, the physics out (MuJoCo, seeded; needs
/// FF_PANDA_ASSETS from `.env.sh`). Not checked against a golden file: MuJoCo's floating
/// point may differ between CPUs; the two runners must agree exactly on this machine.
#[test]
fn sim() {
    let mut events = Vec::new();
    for i in 0..15 {
        events.push(tick(0.01 + i as f64 * 0.01, "tick"));
    }
    let dir = tempfile::tempdir().unwrap();
    check_with(
        Case {
            node: "ff-sim",
            env: vec![
                ("FF_SIM_TASK", "bread".into()),
                ("FF_SIM_SEED", "1001".into()),
                ("FF_SIM_DURATION_S", "10".into()),
                ("FF_SIM_CAMERA_HZ", "0".into()),
                (
                    "FF_SIM_OUTCOME_FILE",
                    dir.path().join("outcome.json").display().to_string(),
                ),
            ],
            outputs: vec!["robot_state", "scene_keypoints", "skin", "force"],
            events,
        },
        false,
    );
}

/// The policy: a paper-shaped (small) FTF model with seeded weights, exported to ONNX; its
/// observation history filled by states, object points and force, stepped by the timer.
/// ONNX Runtime's kernels may differ between CPUs: no golden file, the runners must agree.
#[test]
fn policy() {
    use feelforce_policy::config::{Normalization, PolicyConfig};
    let dir = tempfile::tempdir().unwrap();
    let cfg = PolicyConfig {
        object_points: 2,
        ..PolicyConfig::default()
    }
    .small();
    let model =
        feelforce_policy::model::PolicyModel::new(cfg.clone(), Normalization::unit(&cfg), 1)
            .unwrap();
    let onnx = dir.path().join("policy.onnx");
    feelforce_policy::onnx::export(&model, 0, &onnx).unwrap();
    let mut events = Vec::new();
    for i in 0..14i64 {
        let t = 0.01 + i as f64 * 0.02;
        let stamp = 1_000_000_000 + i * 20_000_000;
        events.push(event(
            t,
            "robot_state",
            &robot_state(stamp, 0.4 + 0.002 * i as f64, false),
        ));
        let objects = Points3d {
            header: header(stamp, "base"),
            point_set: "scene".into(),
            points: [Point3::new(0.5, 0.0, 0.05), Point3::new(0.55, 0.05, 0.05)]
                .iter()
                .map(|p| Point3dObs {
                    position_m: *p,
                    valid: true,
                    reprojection_error_px: Some(0.2),
                })
                .collect(),
        };
        events.push(event(t + 0.002, "object_points", &objects));
        let f = ForceSample {
            header: header(stamp, "fingertip"),
            force: 0.5 * i as f64,
            unit: ForceUnit::RawNorm,
        };
        events.push(event(t + 0.004, "force", &f));
        // the simulator's clock (a stamped tick): the time the observations' ages count in,
        // the same under both runners (a timer's tick would be the host's time under dora)
        events.push(event(
            t + 0.006,
            "tick",
            &feelforce_schemas::Tick {
                header: header(stamp + 5_000_000, "sim"),
            },
        ));
    }
    check_with(
        Case {
            node: "ff-policy",
            env: vec![
                ("FF_POLICY_MODEL", onnx.display().to_string()),
                ("FF_POLICY_TRIGGER", "tick".into()),
            ],
            outputs: vec!["ee_pose", "gripper_command", "chunk"],
            events,
        },
        false,
    );
}

/// The sink's sim backend: targets and gripper commands through the limits (a target out of
/// the box clamped, a too-long step shortened, the gripper force capped).
#[test]
fn franka_sink_sim_backend() {
    let mut events = vec![event(
        0.01,
        "sim_state",
        &robot_state(1_000_000_000, 0.4, false),
    )];
    for i in 0..8i64 {
        let stamp = 1_010_000_000 + i * 20_000_000;
        let target = EePose {
            header: header(stamp, "base"),
            child_frame_id: "ee".into(),
            // toward x = 0.9, past the box's 0.75, 4 cm a step
            base_from_ee: down_pose(0.4 + 0.06 * (i + 1) as f64, 0.0, 0.3),
        };
        events.push(event(0.02 + i as f64 * 0.02, "pose", &target));
        events.push(event(
            0.03 + i as f64 * 0.02,
            "sim_state",
            &robot_state(stamp + 10_000_000, 0.4 + 0.05 * i as f64, false),
        ));
    }
    let squeeze = GripperCommand {
        header: header(1_200_000_000, "gripper"),
        action: GripperAction::Grasp,
        width_m: 0.02,
        speed_m_s: 0.5,
        force_n: 500.0,
        target_force: None,
    };
    events.push(event(0.2, "gripper", &squeeze));
    check(Case {
        node: "ff-franka-sink",
        env: vec![
            ("FF_SINK_BACKEND", "sim".into()),
            // the simulator's stamps are the clock (commands' ages, speed over time): the same
            // under both runners
            ("FF_SINK_CLOCK", "sim".into()),
            ("FF_SINK_WORKSPACE_MIN", "0.2,-0.4,0.01".into()),
            ("FF_SINK_WORKSPACE_MAX", "0.75,0.4,0.7".into()),
            ("FF_SINK_MAX_STEP_M", "0.05".into()),
            ("FF_SINK_WATCHDOG_S", "5".into()),
            ("FF_SINK_MAX_FORCE_N", "70".into()),
        ],
        outputs: vec!["sim_pose", "sim_gripper", "event"],
        events,
    });
}

/// The camera source on a folder of small images: numbered frames, unpaced.
#[test]
fn camera_source() {
    use feelforce_vision::opencv::{core, imgcodecs, prelude::*};
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    for i in 0..3 {
        let img = core::Mat::new_rows_cols_with_default(
            4,
            6,
            core::CV_8UC3,
            core::Scalar::new(10.0 * i as f64, 100.0, 200.0 - i as f64, 0.0),
        )
        .unwrap();
        assert!(
            imgcodecs::imwrite(
                frames.join(format!("{i:03}.png")).to_str().unwrap(),
                &img,
                &core::Vector::new()
            )
            .unwrap()
        );
        let _ = img.rows();
    }
    check(Case {
        node: "ff-camera-source",
        env: vec![
            ("FF_CAMERA_SOURCE", frames.display().to_string()),
            ("FF_CAMERA_PACE", "unpaced".into()),
        ],
        outputs: vec!["image"],
        events: Vec::new(),
    });
}

/// The point tracker (Lucas-Kanade, OpenCV): the annotated points tracked through moving
/// synthetic frames of two cameras.
#[test]
fn point_tracker() {
    use feelforce_schemas::{Image, ImageEncoding};
    use feelforce_synth::stereo;
    let dir = tempfile::tempdir().unwrap();
    let frame = |i: u64| -> Image {
        Image {
            header: header(stereo::START_NS + i as i64 * 33_333_333, "camera_1"),
            encoding: ImageEncoding::Bgr8,
            width: 640,
            height: 480,
            data: feelforce_synth::camera_frame(0, i, 640, 480).into(),
        }
    };
    let first = feelforce_vision::convert::mat_from_image(&frame(0)).unwrap();
    stereo::write_annotation(dir.path(), &first).unwrap();
    let mut events = Vec::new();
    for i in 0..5u64 {
        let one = frame(i);
        let mat = feelforce_vision::convert::mat_from_image(&one).unwrap();
        let two = feelforce_vision::convert::image_from_mat(
            &stereo::shifted(&mat).unwrap(),
            header(one.header.stamp_ns, "camera_2"),
            false,
        )
        .unwrap();
        events.push(event(0.02 + i as f64 * 0.04, "camera_1", &one));
        events.push(event(0.04 + i as f64 * 0.04, "camera_2", &two));
    }
    check(Case {
        node: "ff-point-tracker",
        env: vec![
            (
                "FF_TRACKER_ANNOTATION",
                dir.path().join("scene.yml").display().to_string(),
            ),
            // the stream is the annotated one: the first frames are the annotated frames
            ("FF_TRACKER_PROPAGATE", "false".into()),
        ],
        outputs: vec!["points"],
        events,
    });
}

/// The hand detector (MediaPipe's models on ONNX Runtime, one worker: inline) on a real hand
/// photo moving across two cameras' frames. ONNX Runtime's kernels may differ between CPUs:
/// no golden file; the runners must agree and the hand must be found.
#[test]
fn keypoint_detector() {
    use feelforce_hands::photos;
    let photo = photos::load_photo(
        &photos::photo_dir().expect("FF_HAND_PHOTOS from .env.sh"),
        "Back_Projection_Theory2.jpg",
    )
    .unwrap();
    let frames = photos::moving_sequence(&photo, 4).unwrap();
    let mut events = Vec::new();
    for (i, mat) in frames.iter().enumerate() {
        for (c, camera) in ["camera_1", "camera_2"].into_iter().enumerate() {
            let img = feelforce_vision::convert::image_from_mat(
                mat,
                header(1_000_000_000 + i as i64 * 33_333_333, camera),
                false,
            )
            .unwrap();
            events.push(event(0.05 + i as f64 * 0.1 + c as f64 * 0.05, camera, &img));
        }
    }
    let out = check_with(
        Case {
            node: "ff-keypoint-detector",
            env: vec![
                ("FF_DETECTOR_WORKERS", "1".into()),
                ("FF_DETECTOR_POINT_SET", "ftf9".into()),
            ],
            outputs: vec!["keypoints"],
            events,
        },
        false,
    );
    assert_eq!(out.len(), 8, "one keypoint set per image");
    let seen = out
        .iter()
        .filter(|o| o.data.to_string().contains("\"visible\":true"))
        .count();
    assert!(seen >= 6, "the hand is found in {seen} of 8 images");
}

/// A node whose output is files: both runners write the same bytes.
fn check_files(case: Case, files: &[&str]) {
    let (dir, _) = both_runners(&case);
    let (dora_dir, local_dir) = (dir.path().join("dora"), dir.path().join("local"));
    for f in files {
        let a = std::fs::read(dora_dir.join(f))
            .unwrap_or_else(|e| panic!("{}: {f} through dora: {e}", case.node));
        let b = std::fs::read(local_dir.join(f))
            .unwrap_or_else(|e| panic!("{}: {f} in-process: {e}", case.node));
        assert!(a == b, "{}: {f} differs between the runners", case.node);
    }
}

/// The dataset writer: one demonstration's streams -> the same LeRobot episode, byte for
/// byte, from both runners.
#[test]
fn dataset_writer() {
    let mut events = Vec::new();
    for i in 0..30i64 {
        let stamp = 1_000_000_000 + i * 33_333_333;
        let mut s = robot_state(stamp, 0.4 + 0.003 * i as f64, i > 15);
        s.force = 0.4 * i as f64;
        events.push(event(0.01 + i as f64 * 0.003, "state", &s));
        let objects = Points3d {
            header: header(stamp + 1_000_000, "base"),
            point_set: "scene".into(),
            points: vec![Point3dObs {
                position_m: Point3::new(0.5, 0.01 * i as f64, 0.05),
                valid: i != 7,
                reprojection_error_px: Some(0.3),
            }],
        };
        events.push(event(0.011 + i as f64 * 0.003, "object_points", &objects));
    }
    check_files(
        Case {
            node: "ff-dataset-writer",
            env: vec![("FF_WRITER_OUT", "ds".into())],
            outputs: vec![],
            events,
        },
        &[
            "ds/meta/info.json",
            "ds/meta/stats.json",
            "ds/data/chunk-000/file-000.parquet",
        ],
    );
}

/// The recorder: whatever arrives goes into an MCAP file. It sends nothing, so the files are
/// compared: the same channels and, per channel, the same messages (payload and metadata, byte
/// for byte) from both runners. Log times are when the message arrived (dora's clock or the
/// runner's), so they are not compared.
#[test]
fn recorder() {
    let mut events = Vec::new();
    for i in 0..6i64 {
        let stamp = 1_000_000_000 + i * 10_000_000;
        events.push(event(
            0.01 + i as f64 * 0.01,
            "robot_state",
            &robot_state(stamp, 0.4 + 0.01 * i as f64, i % 2 == 0),
        ));
        let f = ForceSample {
            header: header(stamp, "robot_finger"),
            force: 1.5 * i as f64,
            unit: ForceUnit::RawNorm,
        };
        events.push(event(0.015 + i as f64 * 0.01, "force", &f));
    }
    let case = Case {
        node: "ff-recorder",
        env: vec![
            ("FF_RECORDER_PATH", "out.mcap".into()),
            ("FF_RECORDER_OVERWRITE", "true".into()),
        ],
        outputs: vec!["report"],
        events,
    };
    let dir = tempfile::tempdir().unwrap();
    let (dora_dir, local_dir) = (dir.path().join("dora"), dir.path().join("local"));
    std::fs::create_dir_all(&dora_dir).unwrap();
    std::fs::create_dir_all(&local_dir).unwrap();
    // one report, once the file is closed (the 50 ms of log time hold no sync)
    for (runner, outs) in [
        ("dora", through_dora(&case, &dora_dir)),
        ("in-process", in_process(&case, &local_dir)),
    ] {
        assert_eq!(outs.len(), 1, "{runner}: {outs:?}");
        assert_eq!(outs[0].id, "report", "{runner}");
        let text = outs[0].data.to_string();
        assert!(
            text.contains("robot_state") && text.contains("force"),
            "{runner}: {text}"
        );
    }
    let messages = |d: &Path| {
        let (channels, problems) = feelforce_tests::read_recording(&d.join("out.mcap"));
        assert!(problems.is_empty(), "{}: {problems:?}", d.display());
        channels
            .into_iter()
            .map(|(topic, ms)| (topic, ms.into_iter().map(|m| m.data).collect::<Vec<_>>()))
            .collect::<std::collections::BTreeMap<_, _>>()
    };
    let (a, b) = (messages(&dora_dir), messages(&local_dir));
    // the Arrow channels, and the Foxglove view of each message (issue #22)
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        [
            "force",
            "foxglove/force/plot",
            "foxglove/robot_state/plot",
            "foxglove/robot_state/points",
            "foxglove/tf",
            "robot_state"
        ],
        "recorded channels"
    );
    assert_eq!(a["robot_state"].len(), 6);
    assert_eq!(a["force"].len(), 6);
    assert!(
        a == b,
        "ff-recorder: the runners recorded different messages"
    );
    // and they are the messages sent: the robot states decode back to what went in
    let (channels, _) = feelforce_tests::read_recording(&local_dir.join("out.mcap"));
    let states: Vec<RobotState> = feelforce_tests::decode_all(&channels["robot_state"]);
    assert_eq!(
        states.iter().map(|s| s.header.stamp_ns).collect::<Vec<_>>(),
        (0..6)
            .map(|i| 1_000_000_000 + i * 10_000_000)
            .collect::<Vec<_>>()
    );
}

/// The glove source on the emulated AnySkin board (real frames through a pseudo-terminal,
/// with garbage, a truncated frame, a NaN and an overheated chip among them): the same
/// frames and forces from both runners, pinned to the golden file (each output in order; how
/// they interleave follows the reads). Stamps are the host's arrival times (a device), so only
/// the payloads are compared (as for every node here).
#[test]
fn glove_source() {
    use feelforce_anyskin::emulator::{Fault, Script};
    use feelforce_anyskin::parser::WireFormat;
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("anyskin");
    let script = Script {
        frames: 40,
        hz: 0.0,
        format: WireFormat::Binary,
        magnetometers: 5,
        faults: vec![
            (8, Fault::Garbage(b"\x00\xffnoise\r\n".to_vec())),
            (15, Fault::Truncated),
            (20, Fault::NonFinite),
            (25, Fault::Overheated),
            (30, Fault::CrlfInFloats),
        ],
        reader_timeout: std::time::Duration::from_secs(20),
    };
    let case = Case {
        node: "ff-glove-source",
        env: vec![
            ("FF_GLOVE_PORT", link.display().to_string()),
            ("FF_GLOVE_END_AFTER_DISCONNECT_S", "0.2".into()),
        ],
        outputs: vec!["raw", "force"],
        events: vec![],
    };
    let run = |f: &dyn Fn() -> Vec<Out>| {
        let (s, l) = (script.clone(), link.clone());
        let board = std::thread::spawn(move || feelforce_anyskin::emulator::run(&s, &l));
        let out = f();
        board.join().unwrap().expect("the emulated board streamed");
        out
    };
    let (dora_dir, local_dir) = (dir.path().join("dora"), dir.path().join("local"));
    std::fs::create_dir_all(&dora_dir).unwrap();
    std::fs::create_dir_all(&local_dir).unwrap();
    // how the bytes arrive in reads (the pty's timing) decides how frames and forces
    // interleave, not what each output carries: each output is compared as its own sequence
    let by_output = |mut v: Vec<Out>| {
        v.sort_by(|a, b| a.id.cmp(&b.id));
        v
    };
    let dora = by_output(run(&|| through_dora(&case, &dora_dir)));
    let local = by_output(run(&|| in_process(&case, &local_dir)));
    same(
        "ff-glove-source: dora's testing mode vs in-process",
        &dora,
        &local,
    );
    let frames = dora.iter().filter(|o| o.id == "raw").count();
    assert_eq!(frames, script.expected_frames().len(), "frames through");
    against_golden(&case, &dora);
}
