//! Parity with MediaPipe's own Python Hands pipeline (mediapipe==0.10.21) on real photographs
//! of hands from Debian's opencv-doc (see `feelforce_hands::photos`): the same 640x480 frames
//! go through both; detection decisions must agree on >= 95% of frames and the mean landmark
//! distance must be <= 3 px where both detect.

use std::path::{Path, PathBuf};
use std::process::Command;

use feelforce_hands::photos::{parity_frames, photo_dir};
use feelforce_hands::{DetectorConfig, HandDetector, Mode};
use opencv::prelude::*;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn mediapipe_python() -> PathBuf {
    PathBuf::from(std::env::var_os("FF_MEDIAPIPE_PYTHON").expect(
        "FF_MEDIAPIPE_PYTHON is not set: run `bash scripts/setup.sh` (it creates MediaPipe's venv) and `. ./.env.sh`",
    ))
}

/// Runs MediaPipe on the PNG frames of `dir`; returns the parsed JSON.
fn reference(dir: &Path, video: bool) -> serde_json::Value {
    let out = dir.join("mediapipe.json");
    let mut cmd = Command::new(mediapipe_python());
    cmd.arg(root().join("scripts/mediapipe_hands.py"))
        .arg(dir)
        .arg(&out)
        .args(["--repeat", "0"]);
    if video {
        cmd.arg("--video");
    }
    let o = cmd.output().expect("running MediaPipe's Python pipeline");
    assert!(
        o.status.success(),
        "mediapipe_hands.py failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap()
}

fn landmarks(v: &serde_json::Value) -> Option<Vec<[f64; 2]>> {
    let lm = v.get("hand")?.get("landmarks_px")?.as_array()?;
    Some(
        lm.iter()
            .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
            .collect(),
    )
}

#[test]
fn matches_mediapipe_on_real_hand_photos() {
    let frames = parity_frames(&photo_dir().unwrap()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for (i, f) in frames.iter().enumerate() {
        let p = dir.path().join(format!("{i:03}_{}.png", f.name));
        assert!(opencv::imgcodecs::imwrite_def(&p, &f.image).unwrap());
    }
    let reference = reference(dir.path(), false);
    let refs = reference["frames"].as_array().unwrap();
    assert_eq!(refs.len(), frames.len());

    let mut det = HandDetector::from_env(DetectorConfig {
        mode: Mode::Static,
        ..DetectorConfig::default()
    })
    .unwrap();
    let (mut agree, mut both, mut err_sum, mut worst) =
        (0usize, 0usize, 0.0f64, (0.0f64, String::new()));
    let (mut hands_seen, mut hand_agree) = (0, 0);
    for (i, (f, r)) in frames.iter().zip(refs).enumerate() {
        let png = dir.path().join(r["file"].as_str().unwrap());
        let img = opencv::imgcodecs::imread(&png, opencv::imgcodecs::IMREAD_COLOR).unwrap();
        assert_eq!((img.cols(), img.rows()), (640, 480));
        let ours = det.detect(&img).unwrap();
        let theirs = landmarks(r);
        let same = ours.is_some() == theirs.is_some();
        agree += same as usize;
        let mut line = format!(
            "{i:3} {:<48} mediapipe {:<5} ours {:<5}",
            f.name,
            theirs.is_some(),
            ours.is_some()
        );
        if let (Some(o), Some(label)) = (&ours, r["hand"].get("handedness")) {
            let mine = format!("{:?}", o.handedness.0);
            hand_agree += (mine == label.as_str().unwrap()) as usize;
        }
        if let (Some(o), Some(t)) = (&ours, &theirs) {
            let e: f64 = o
                .landmarks_px
                .iter()
                .zip(t)
                .map(|(a, b)| ((a[0] as f64 - b[0]).powi(2) + (a[1] as f64 - b[1]).powi(2)).sqrt())
                .sum::<f64>()
                / 21.0;
            both += 1;
            err_sum += e;
            if e > worst.0 {
                worst = (e, f.name.clone());
            }
            line += &format!(" mean error {e:6.2} px");
        }
        hands_seen += (f.has_hand && theirs.is_some()) as usize;
        eprintln!("{line}");
    }
    let agreement = agree as f64 / frames.len() as f64;
    let mean = err_sum / both.max(1) as f64;
    eprintln!(
        "parity: {} frames, detection agreement {:.1}%, mean landmark error {mean:.3} px over {both} frames (worst {:.2} px on {})",
        frames.len(),
        agreement * 100.0,
        worst.0,
        worst.1
    );
    assert_eq!(
        hand_agree, both,
        "handedness labels differ from MediaPipe's"
    );
    // the set must exercise both decisions
    assert!(
        hands_seen >= 30,
        "MediaPipe found hands in only {hands_seen} frames"
    );
    assert!(both >= 30);
    assert!(
        agreement >= 0.95,
        "detection agreement {agreement:.3} < 0.95"
    );
    assert!(mean <= 3.0, "mean landmark error {mean:.3} px > 3 px");
}

/// A video: one hand photo moving (shift, turn, zoom) over 40 frames. Our tracking mode against
/// MediaPipe's video mode (`static_image_mode=False`): same landmarks, and palm detection runs
/// once, on the first frame.
#[test]
fn tracking_mode_matches_mediapipe_video_mode() {
    use feelforce_hands::photos::{load_photo, moving_sequence};
    let base = load_photo(&photo_dir().unwrap(), "Back_Projection_Theory2.jpg").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let n = 40;
    for (i, frame) in moving_sequence(&base, n).unwrap().iter().enumerate() {
        let p = dir.path().join(format!("{i:03}.png"));
        assert!(opencv::imgcodecs::imwrite_def(&p, frame).unwrap());
    }
    let reference = reference(dir.path(), true);
    let refs = reference["frames"].as_array().unwrap();
    let mut det = HandDetector::from_env(DetectorConfig::default()).unwrap();
    let (mut both, mut sum) = (0, 0.0);
    for r in refs {
        let img = opencv::imgcodecs::imread(
            dir.path().join(r["file"].as_str().unwrap()),
            opencv::imgcodecs::IMREAD_COLOR,
        )
        .unwrap();
        let ours = det.detect(&img).unwrap();
        let theirs = landmarks(r);
        assert_eq!(ours.is_some(), theirs.is_some(), "{}", r["file"]);
        if let (Some(o), Some(t)) = (ours, theirs) {
            both += 1;
            sum += o
                .landmarks_px
                .iter()
                .zip(&t)
                .map(|(a, b)| ((a[0] as f64 - b[0]).powi(2) + (a[1] as f64 - b[1]).powi(2)).sqrt())
                .sum::<f64>()
                / 21.0;
        }
    }
    let mean = sum / both.max(1) as f64;
    eprintln!(
        "video: {both}/{n} frames with a hand, mean landmark error {mean:.3} px, palm detection ran {} times",
        det.palm_runs()
    );
    assert_eq!(both, n);
    assert!(mean <= 3.0, "mean landmark error {mean:.3} px");
    assert_eq!(
        det.palm_runs(),
        1,
        "tracking mode must reuse the landmarks' ROI"
    );
}
