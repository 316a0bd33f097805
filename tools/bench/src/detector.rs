//! `ff-bench detector`: the hand detector against MediaPipe's own Python pipeline on the same
//! frames, in the same run (the tracking-mode part of `cargo bench -p feelforce-hands --bench
//! detector`, which also times static photos and 2 threads): two 60-frame videos of real hand
//! photos moving, full and lite models; ours with one ONNX Runtime thread, and as
//! ff-keypoint-detector runs two cameras (one detector per camera, each on its own core).

use feelforce_hands::photos::{load_photo, moving_sequence, photo_dir};
use feelforce_hands::speed::{
    mediapipe_seconds_per_frame, seconds_per_frame, two_cameras_seconds_per_frame, write_frames,
};
use feelforce_hands::{Complexity, Mode};

use crate::Goal;

const REPEAT: usize = 3;

pub fn detector_bench() -> anyhow::Result<Vec<Goal>> {
    let photos = photo_dir()?;
    let mut video = moving_sequence(&load_photo(&photos, "Back_Projection_Theory2.jpg")?, 60)?;
    video.extend(moving_sequence(&load_photo(&photos, "handDst.jpg")?, 60)?);
    let dir = tempfile::tempdir()?;
    write_frames(dir.path(), &video)?;
    println!(
        "hand detector vs MediaPipe Python (mediapipe 0.10.21, Hands.process), the same {} frames (2 x 60-frame videos, tracking mode), {REPEAT} passes\n",
        video.len()
    );
    println!(
        "| models | MediaPipe ms/frame (fps) | feelforce, 1 thread, ms/frame (fps) | speed-up | feelforce, two cameras in parallel, ms/frame (fps) | speed-up |"
    );
    println!("|---|---:|---:|---:|---:|---:|");
    let mut goals = Vec::new();
    for c in [Complexity::Full, Complexity::Lite] {
        let name = if c == Complexity::Full {
            "full"
        } else {
            "lite"
        };
        eprintln!("detector: {name} models, MediaPipe");
        let mp = mediapipe_seconds_per_frame(dir.path(), true, c, REPEAT)?;
        eprintln!("detector: {name} models, feelforce");
        let (one, _) = seconds_per_frame(&video, Mode::Tracking, c, 1, REPEAT)?;
        let two = two_cameras_seconds_per_frame(&video, c, REPEAT)?;
        let cell = |s: f64| format!("{:.2} ({:.0})", s * 1e3, 1.0 / s);
        println!(
            "| {name} | {} | {} | {:.2}x | {} | {:.2}x |",
            cell(mp),
            cell(one),
            mp / one,
            cell(two),
            mp / two
        );
        if c == Complexity::Full {
            goals.push(Goal {
                figure: "hand detector vs MediaPipe Python, full models, tracking mode".into(),
                measured: format!(
                    "{:.2}x with one thread, {:.2}x as two cameras in parallel",
                    mp / one,
                    mp / two
                ),
                goal: ">= 3x",
                met: mp / two >= 3.0,
            });
        }
    }
    Ok(goals)
}
