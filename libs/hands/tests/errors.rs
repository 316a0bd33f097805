//! Bad input gets errors that name the problem: empty and tiny images, wrong pixel types, a
//! missing or damaged model file, a model with another interface, bad thresholds.

use std::path::Path;

use feelforce_hands::models::MODELS_VAR;
use feelforce_hands::{Complexity, DetectorConfig, HandDetector, HandsError, ModelFiles};
use opencv::core::{CV_8UC3, CV_32FC3, Mat, Scalar};

fn models() -> ModelFiles {
    ModelFiles::from_env(Complexity::Full).expect(MODELS_VAR)
}

#[test]
fn bad_images_are_clear_errors() {
    let mut det = HandDetector::open(&models(), DetectorConfig::default()).unwrap();
    let e = det.detect(&Mat::default()).unwrap_err();
    assert!(
        matches!(e, HandsError::Input(_)) && e.to_string().contains("empty image"),
        "{e}"
    );
    let tiny = Mat::new_rows_cols_with_default(8, 640, CV_8UC3, Scalar::all(0.0)).unwrap();
    let e = det.detect(&tiny).unwrap_err();
    assert!(
        e.to_string().contains("640x8") && e.to_string().contains("too small"),
        "{e}"
    );
    assert!(!e.is_fatal());
    let float = Mat::new_rows_cols_with_default(480, 640, CV_32FC3, Scalar::all(0.0)).unwrap();
    let e = det.detect(&float).unwrap_err();
    assert!(e.to_string().contains("8-bit"), "{e}");
    // a black frame is fine and has no hand; odd sizes work
    let black = Mat::new_rows_cols_with_default(37, 1001, CV_8UC3, Scalar::all(0.0)).unwrap();
    assert!(det.detect(&black).unwrap().is_none());
}

fn copy_models(dir: &Path) -> ModelFiles {
    let src = models();
    let dst = ModelFiles::in_dir(dir, Complexity::Full);
    std::fs::copy(&src.palm, &dst.palm).unwrap();
    std::fs::copy(&src.landmark, &dst.landmark).unwrap();
    dst
}

#[test]
fn missing_damaged_and_wrong_models_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let files = ModelFiles::in_dir(dir.path(), Complexity::Full);
    let e = HandDetector::open(&files, DetectorConfig::default())
        .err()
        .unwrap();
    let msg = e.to_string();
    assert!(matches!(e, HandsError::ModelMissing { .. }), "{msg}");
    assert!(
        msg.contains("palm_detection_full.onnx") && msg.contains("scripts/setup.sh"),
        "{msg}"
    );
    assert!(e.is_fatal());

    // a truncated file
    let files = copy_models(dir.path());
    let bytes = std::fs::read(&files.landmark).unwrap();
    std::fs::write(&files.landmark, &bytes[..bytes.len() / 3]).unwrap();
    let e = HandDetector::open(&files, DetectorConfig::default())
        .err()
        .unwrap();
    let msg = e.to_string();
    assert!(matches!(e, HandsError::Model { .. }), "{msg}");
    assert!(
        msg.contains("hand_landmark_full.onnx") && msg.contains("damaged"),
        "{msg}"
    );

    // garbage bytes
    std::fs::write(&files.palm, b"this is not an ONNX model").unwrap();
    let e = HandDetector::open(&files, DetectorConfig::default())
        .err()
        .unwrap();
    assert!(e.to_string().contains("palm_detection_full.onnx"), "{e}");

    // a valid model of another kind where the palm model belongs
    let src = models();
    std::fs::copy(&src.landmark, &files.palm).unwrap();
    std::fs::copy(&src.landmark, &files.landmark).unwrap();
    let e = HandDetector::open(&files, DetectorConfig::default())
        .err()
        .unwrap();
    let msg = e.to_string();
    assert!(
        msg.contains("not MediaPipe's palm detection model") && msg.contains("[1, 192, 192, 3]"),
        "{msg}"
    );
}

#[test]
fn bad_configuration_is_refused() {
    let cfg = DetectorConfig {
        min_detection: 1.5,
        ..DetectorConfig::default()
    };
    let e = HandDetector::open(&models(), cfg).err().unwrap();
    assert!(e.to_string().contains("min_detection = 1.5"), "{e}");
    assert!(Complexity::parse("2").is_err());
    assert_eq!(Complexity::parse("lite").unwrap(), Complexity::Lite);
}
