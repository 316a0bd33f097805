//! A policy model and its card must agree (issue #24, point 2): a card that describes another
//! model (its history, chunk or point counts edited), a garbage or truncated file, a model
//! without a card, a card bomb: each an error naming the file, never a panic at the first step.

use std::path::Path;

use candle_onnx::onnx::ModelProto;
use feelforce_policy::config::{Normalization, PolicyCard, PolicyConfig, Range};
use feelforce_policy::model::PolicyModel;
use feelforce_policy::onnx::{CARD_KEY, export};
use feelforce_policy::runtime::OrtPolicy;
use prost::Message;

fn small_model(path: &Path) {
    let cfg = PolicyConfig {
        history: 2,
        chunk: 3,
        robot_points: 4,
        object_points: 1,
        width: 16,
        layers: 1,
        heads: 2,
        projector_hidden: 16,
        head_hidden: 8,
        ..PolicyConfig::default()
    };
    let norm = Normalization {
        robot_points: Range::new(vec![0.0; 12], vec![1.0; 12]),
        object_points: Range::new(vec![0.0; 3], vec![1.0; 3]),
        gripper: Range::new(vec![-1.0], vec![1.0]),
        force: Range::new(vec![0.0], vec![50.0]),
    };
    let model = PolicyModel::with_constant_heads(cfg, norm, 0.0, 0.0).unwrap();
    export(&model, 0, path).unwrap();
}

/// `path`'s model with its card replaced by `edit(card)`'s YAML, written to `out`.
fn with_card(path: &Path, out: &Path, edit: impl FnOnce(&mut String)) {
    let mut proto = ModelProto::decode(std::fs::read(path).unwrap().as_slice()).unwrap();
    let prop = proto
        .metadata_props
        .iter_mut()
        .find(|p| p.key == CARD_KEY)
        .unwrap();
    edit(&mut prop.value);
    std::fs::write(out, proto.encode_to_vec()).unwrap();
}

fn edited(path: &Path, out: &Path, f: impl FnOnce(&mut PolicyCard)) {
    with_card(path, out, |yaml| {
        let mut card: PolicyCard = serde_yaml::from_str(yaml).unwrap();
        f(&mut card);
        *yaml = serde_yaml::to_string(&card).unwrap();
    });
}

fn load_err(path: &Path) -> String {
    match OrtPolicy::load(path, 1) {
        Ok(_) => panic!("{} loaded", path.display()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_card_that_describes_another_model_is_an_error_naming_the_mismatch() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("policy.onnx");
    small_model(&good);
    OrtPolicy::load(&good, 1).expect("the exported model and its card agree");

    let bad = dir.path().join("history.onnx");
    edited(&good, &bad, |c| c.model.history = 3);
    let e = load_err(&bad);
    assert!(
        e.contains("history.onnx") && e.contains("robot_points") && e.contains("[batch, 2, 4, 3]"),
        "{e}"
    );

    let bad = dir.path().join("chunk.onnx");
    edited(&good, &bad, |c| c.model.chunk = 7);
    let e = load_err(&bad);
    assert!(
        e.contains("chunk.onnx") && e.contains("robot_points_chunk"),
        "{e}"
    );

    // a card without object points for a model that takes them: the inputs differ
    let bad = dir.path().join("objects.onnx");
    edited(&good, &bad, |c| {
        c.model.object_points = 0;
        c.normalization.object_points = Range::new(vec![], vec![]);
    });
    let e = load_err(&bad);
    assert!(
        e.contains("objects.onnx") && e.contains("object_points"),
        "{e}"
    );
}

#[test]
fn garbage_truncated_and_cardless_models_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("policy.onnx");
    small_model(&good);
    let bytes = std::fs::read(&good).unwrap();

    let garbage = dir.path().join("garbage.onnx");
    std::fs::write(&garbage, b"this is not an onnx model at all").unwrap();
    assert!(load_err(&garbage).contains("garbage.onnx"));

    for (k, cut) in [8, bytes.len() / 3, bytes.len() / 2, bytes.len() - 1]
        .into_iter()
        .enumerate()
    {
        let short = dir.path().join(format!("short{k}.onnx"));
        std::fs::write(&short, &bytes[..cut]).unwrap();
        let e = load_err(&short);
        assert!(e.contains(&format!("short{k}.onnx")), "cut at {cut}: {e}");
    }

    let empty = dir.path().join("empty.onnx");
    std::fs::write(&empty, b"").unwrap();
    assert!(load_err(&empty).contains("empty.onnx"));

    let cardless = dir.path().join("cardless.onnx");
    let mut proto = ModelProto::decode(bytes.as_slice()).unwrap();
    proto.metadata_props.retain(|p| p.key != CARD_KEY);
    std::fs::write(&cardless, proto.encode_to_vec()).unwrap();
    let e = load_err(&cardless);
    assert!(e.contains("cardless.onnx") && e.contains(CARD_KEY), "{e}");

    // a card that is an alias bomb or nests 100000 deep, a card of 8 MiB
    for (name, card) in [
        (
            "bomb",
            "a: &a [x,x,x,x,x,x,x,x,x,x]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a,*a]\nc: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b,*b]\nd: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c,*c]\ne: [*d,*d,*d,*d,*d,*d,*d,*d,*d,*d]\n".to_string(),
        ),
        ("deep", "[".repeat(100_000)),
        ("huge", format!("model: {}\n", "x".repeat(8 << 20))),
    ] {
        let path = dir.path().join(format!("{name}.onnx"));
        with_card(&good, &path, |yaml| *yaml = card);
        let t = std::time::Instant::now();
        let e = load_err(&path);
        assert!(e.contains(&format!("{name}.onnx")), "{name}: {e}");
        assert!(t.elapsed().as_secs() < 10, "{name}: {:?}", t.elapsed());
    }
}
