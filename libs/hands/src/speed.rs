//! The detector's speed against MediaPipe's own Python pipeline on the same frames, in the
//! same run (`cargo bench -p feelforce-hands --bench detector`, `ff-bench detector`).
//!
//! MediaPipe runs `Hands.process` on already-decoded RGB frames (`scripts/mediapipe_hands.py`
//! in the venv of `$FF_MEDIAPIPE_PYTHON`; its time excludes image loading); ours runs
//! [`HandDetector::detect`] on decoded BGR frames.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use opencv::core::Mat;

use crate::{Complexity, DetectorConfig, HandDetector, HandsError, Mode, Result};

/// The Python of MediaPipe's venv (`$FF_MEDIAPIPE_PYTHON`, written to `.env.sh` by the set-up).
pub fn mediapipe_python() -> Result<PathBuf> {
    std::env::var_os("FF_MEDIAPIPE_PYTHON")
        .map(PathBuf::from)
        .ok_or_else(|| {
            HandsError::Reference(
                "FF_MEDIAPIPE_PYTHON is not set: run `bash scripts/setup.sh` and `. ./.env.sh`"
                    .into(),
            )
        })
}

/// Writes `frames` as `000.png`, `001.png`, ... into `dir` (what the MediaPipe script reads).
pub fn write_frames(dir: &Path, frames: &[Mat]) -> Result<()> {
    for (i, f) in frames.iter().enumerate() {
        let p = dir.join(format!("{i:03}.png"));
        if !opencv::imgcodecs::imwrite_def(p.to_str().unwrap_or_default(), f)? {
            return Err(HandsError::Input(format!("cannot write {}", p.display())));
        }
    }
    Ok(())
}

/// MediaPipe's seconds per frame over the PNG frames of `dir`, `repeat` passes.
pub fn mediapipe_seconds_per_frame(
    dir: &Path,
    video: bool,
    complexity: Complexity,
    repeat: usize,
) -> Result<f64> {
    let python = mediapipe_python()?;
    let out = dir.join("mediapipe.json");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/mediapipe_hands.py");
    let mut cmd = Command::new(&python);
    cmd.arg(&script).arg(dir).arg(&out).args([
        "--repeat",
        &repeat.to_string(),
        "--complexity",
        if complexity == Complexity::Full {
            "1"
        } else {
            "0"
        },
    ]);
    if video {
        cmd.arg("--video");
    }
    let o = cmd
        .output()
        .map_err(|e| HandsError::Reference(format!("cannot run {}: {e}", python.display())))?;
    if !o.status.success() {
        return Err(HandsError::Reference(format!(
            "{} failed: {}",
            script.display(),
            String::from_utf8_lossy(&o.stderr)
        )));
    }
    let text = std::fs::read_to_string(&out)
        .map_err(|e| HandsError::Reference(format!("{}: {e}", out.display())))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| HandsError::Reference(format!("{}: {e}", out.display())))?;
    v["seconds_per_frame"]
        .as_f64()
        .ok_or_else(|| HandsError::Reference(format!("{}: no seconds_per_frame", out.display())))
}

/// Our seconds per frame over `frames` (`repeat` passes after one warm-up frame, the state
/// reset before each pass) and the palm detector runs of the last pass.
pub fn seconds_per_frame(
    frames: &[Mat],
    mode: Mode,
    complexity: Complexity,
    threads: usize,
    repeat: usize,
) -> Result<(f64, u64)> {
    let first = frames
        .first()
        .ok_or_else(|| HandsError::Input("no frames to time".into()))?;
    let mut det = HandDetector::from_env(DetectorConfig {
        mode,
        complexity,
        threads,
        ..DetectorConfig::default()
    })?;
    det.detect(first)?;
    let (mut total, mut runs) = (0.0, 0);
    for _ in 0..repeat.max(1) {
        det.reset();
        let before = det.palm_runs();
        let t0 = Instant::now();
        for f in frames {
            std::hint::black_box(det.detect(f)?);
        }
        total += t0.elapsed().as_secs_f64();
        runs = det.palm_runs() - before;
    }
    Ok((total / (repeat.max(1) * frames.len()) as f64, runs))
}

/// Two cameras at once: each half of `frames` on its own thread with its own detector (one
/// ONNX Runtime thread each, tracking mode), as ff-keypoint-detector runs two cameras. Seconds
/// per frame overall.
pub fn two_cameras_seconds_per_frame(
    frames: &[Mat],
    complexity: Complexity,
    repeat: usize,
) -> Result<f64> {
    let first = frames
        .first()
        .ok_or_else(|| HandsError::Input("no frames to time".into()))?;
    let (a, b) = frames.split_at(frames.len() / 2);
    let mut dets = (0..2)
        .map(|_| {
            HandDetector::from_env(DetectorConfig {
                complexity,
                ..DetectorConfig::default()
            })
        })
        .collect::<Result<Vec<_>>>()?;
    for d in &mut dets {
        d.detect(first)?;
    }
    let mut total = 0.0;
    for _ in 0..repeat.max(1) {
        dets.iter_mut().for_each(HandDetector::reset);
        let t0 = Instant::now();
        std::thread::scope(|s| -> Result<()> {
            let handles: Vec<_> = dets
                .iter_mut()
                .zip([a, b])
                .map(|(d, part)| {
                    s.spawn(move || -> Result<()> {
                        for f in part {
                            std::hint::black_box(d.detect(f)?);
                        }
                        Ok(())
                    })
                })
                .collect();
            for h in handles {
                h.join()
                    .map_err(|_| HandsError::Input("a detector thread panicked".into()))??;
            }
            Ok(())
        })?;
        total += t0.elapsed().as_secs_f64();
    }
    Ok(total / (repeat.max(1) * frames.len()) as f64)
}
