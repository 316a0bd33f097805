//! Hand detector throughput against MediaPipe's own Python pipeline on the same frames, in the
//! same run: `cargo bench -p feelforce-hands --bench detector`.
//!
//! Workloads: the parity set (96 frames of real photos, static mode: palm detection on every
//! frame) and a video (two hand photos moving over 60 frames each, tracking mode). MediaPipe
//! runs `Hands.process` on already-decoded RGB frames (its time excludes image loading); ours
//! runs `HandDetector::detect` on decoded BGR frames, with 1 ONNX Runtime thread per model (what
//! MediaPipe's pipeline uses: its CPU time equals its wall time) and with 2. Prints a markdown
//! table.

use feelforce_hands::photos::{load_photo, moving_sequence, parity_frames, photo_dir};
use feelforce_hands::speed::{
    mediapipe_seconds_per_frame, seconds_per_frame, two_cameras_seconds_per_frame, write_frames,
};
use feelforce_hands::{Complexity, Mode};
use opencv::core::Mat;

const REPEAT: usize = 3;

fn frames_dir(frames: &[Mat]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    write_frames(dir.path(), frames).unwrap();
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
    let still_dir = frames_dir(&still);
    let video_dir = frames_dir(&video);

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
        for c in [Complexity::Full, Complexity::Lite] {
            let mp =
                mediapipe_seconds_per_frame(dir.path(), mode == Mode::Tracking, c, REPEAT).unwrap();
            let (one, palm_runs) = seconds_per_frame(frames, mode, c, 1, REPEAT).unwrap();
            let (two, _) = seconds_per_frame(frames, mode, c, 2, REPEAT).unwrap();
            let cell = |s: f64| format!("{:.2} ({:.0})", s * 1e3, 1.0 / s);
            println!(
                "| {name} | {} | {} | {} | {:.2}x | {} | {:.2}x | {palm_runs} / {} |",
                if c == Complexity::Full {
                    "full"
                } else {
                    "lite"
                },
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
    for c in [Complexity::Full, Complexity::Lite] {
        let mp = mediapipe_seconds_per_frame(video_dir.path(), true, c, REPEAT).unwrap();
        let two = two_cameras_seconds_per_frame(&video, c, REPEAT).unwrap();
        println!(
            "| 2 x 60 frames, tracking mode | {} | {:.2} ({:.0}) | {:.2} ({:.0}) | {:.2}x |",
            if c == Complexity::Full {
                "full"
            } else {
                "lite"
            },
            mp * 1e3,
            1.0 / mp,
            two * 1e3,
            1.0 / two,
            mp / two
        );
    }
}
