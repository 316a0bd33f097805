//! Hand detector throughput against MediaPipe's own Python pipeline on the same frames, in the
//! same run: `cargo bench -p feelforce-hands --bench detector`.
//!
//! Workloads: the parity set (96 frames of real photos, static mode: palm detection on every
//! frame) and a video (two hand photos moving over 60 frames each, tracking mode). MediaPipe
//! runs `Hands.process` on already-decoded RGB frames (its time excludes image loading); ours
//! runs `HandDetector::detect` on decoded BGR frames, with 1 ONNX Runtime thread per model (what
//! MediaPipe's pipeline uses: its CPU time equals its wall time) and with 2. Prints a markdown
//! table.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use feelforce_hands::photos::{load_photo, moving_sequence, parity_frames, photo_dir};
use feelforce_hands::{Complexity, DetectorConfig, HandDetector, Mode};
use opencv::core::Mat;

const REPEAT: usize = 3;

fn mediapipe_seconds_per_frame(dir: &Path, video: bool, complexity: u8) -> f64 {
    let python = std::env::var_os("FF_MEDIAPIPE_PYTHON")
        .expect("FF_MEDIAPIPE_PYTHON is not set: run `bash scripts/setup.sh` and `. ./.env.sh`");
    let out = dir.join("mediapipe.json");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/mediapipe_hands.py");
    let mut cmd = Command::new(python);
    cmd.arg(script).arg(dir).arg(&out).args([
        "--repeat",
        &REPEAT.to_string(),
        "--complexity",
        &complexity.to_string(),
    ]);
    if video {
        cmd.arg("--video");
    }
    let o = cmd.output().expect("running MediaPipe");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(out).unwrap()).unwrap();
    v["seconds_per_frame"].as_f64().unwrap()
}

fn ours_seconds_per_frame(
    frames: &[Mat],
    mode: Mode,
    complexity: Complexity,
    threads: usize,
) -> (f64, u64) {
    let mut det = HandDetector::from_env(DetectorConfig {
        mode,
        complexity,
        threads,
        ..DetectorConfig::default()
    })
    .unwrap();
    det.detect(&frames[0]).unwrap(); // warm-up
    let mut total = 0.0;
    let mut runs = 0;
    for _ in 0..REPEAT {
        det.reset();
        let before = det.palm_runs();
        let t0 = Instant::now();
        for f in frames {
            std::hint::black_box(det.detect(f).unwrap());
        }
        total += t0.elapsed().as_secs_f64();
        runs = det.palm_runs() - before;
    }
    (total / (REPEAT * frames.len()) as f64, runs)
}

/// Two cameras at once: each half of `frames` on its own thread with its own detector (1 ONNX
/// Runtime thread each), as ff-keypoint-detector runs two cameras. Seconds per frame overall.
fn ours_two_cameras(frames: &[Mat], complexity: Complexity) -> f64 {
    let half = frames.len() / 2;
    let (a, b) = frames.split_at(half);
    let mut dets: Vec<HandDetector> = (0..2)
        .map(|_| {
            HandDetector::from_env(DetectorConfig {
                complexity,
                ..DetectorConfig::default()
            })
            .unwrap()
        })
        .collect();
    for d in &mut dets {
        d.detect(&frames[0]).unwrap();
    }
    let mut total = 0.0;
    for _ in 0..REPEAT {
        dets.iter_mut().for_each(HandDetector::reset);
        let t0 = Instant::now();
        std::thread::scope(|s| {
            for (d, part) in dets.iter_mut().zip([a, b]) {
                s.spawn(move || {
                    for f in part {
                        std::hint::black_box(d.detect(f).unwrap());
                    }
                });
            }
        });
        total += t0.elapsed().as_secs_f64();
    }
    total / (REPEAT * frames.len()) as f64
}

fn write_frames(frames: &[Mat]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for (i, f) in frames.iter().enumerate() {
        let p = dir.path().join(format!("{i:03}.png"));
        assert!(opencv::imgcodecs::imwrite_def(&p, f).unwrap());
    }
    dir
}

fn main() {
    // `cargo bench` passes --bench; `cargo test --benches` passes nothing: run only under bench
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let photos = photo_dir().unwrap();
    let still: Vec<Mat> = parity_frames(&photos)
        .unwrap()
        .into_iter()
        .map(|f| f.image)
        .collect();
    let mut video = moving_sequence(
        &load_photo(&photos, "Back_Projection_Theory2.jpg").unwrap(),
        60,
    )
    .unwrap();
    video.extend(moving_sequence(&load_photo(&photos, "handDst.jpg").unwrap(), 60).unwrap());
    let still_dir = write_frames(&still);
    let video_dir = write_frames(&video);

    println!(
        "| workload | models | MediaPipe Python ms/frame (fps) | feelforce 1 thread ms/frame (fps) | speed-up | feelforce 2 threads ms/frame (fps) | speed-up | feelforce palm runs |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (name, frames, dir, mode) in [
        ("96 photos, static mode", &still, &still_dir, Mode::Static),
        (
            "2 x 60-frame videos, tracking mode",
            &video,
            &video_dir,
            Mode::Tracking,
        ),
    ] {
        for (cx, c) in [(1u8, Complexity::Full), (0u8, Complexity::Lite)] {
            let mp = mediapipe_seconds_per_frame(dir.path(), mode == Mode::Tracking, cx);
            let (one, palm_runs) = ours_seconds_per_frame(frames, mode, c, 1);
            let (two, _) = ours_seconds_per_frame(frames, mode, c, 2);
            let cell = |s: f64| format!("{:.2} ({:.0})", s * 1e3, 1.0 / s);
            println!(
                "| {name} | {} | {} | {} | {:.2}x | {} | {:.2}x | {palm_runs} / {} |",
                if cx == 1 { "full" } else { "lite" },
                cell(mp),
                cell(one),
                mp / one,
                cell(two),
                mp / two,
                frames.len(),
            );
        }
    }
    println!();
    println!(
        "| two cameras (the two videos at once, one detector per camera on its own core) | models | MediaPipe Python ms/frame (fps), one pipeline | feelforce ms/frame (fps) | speed-up |"
    );
    println!("|---|---|---|---|---|");
    for (cx, c) in [(1u8, Complexity::Full), (0u8, Complexity::Lite)] {
        let mp = mediapipe_seconds_per_frame(video_dir.path(), true, cx);
        let two = ours_two_cameras(&video, c);
        println!(
            "| 2 x 60 frames, tracking mode | {} | {:.2} ({:.0}) | {:.2} ({:.0}) | {:.2}x |",
            if cx == 1 { "full" } else { "lite" },
            mp * 1e3,
            1.0 / mp,
            two * 1e3,
            1.0 / two,
            mp / two
        );
    }
}
