//! Tracker cost per frame: 10 points x 2 cameras at 640x480 (issue #6), Lucas-Kanade with the
//! forward-backward and appearance checks, against a bare pyramidal Lucas-Kanade pass over the
//! same points measured in the same run (the ratio is the cost of the checks). Also the
//! propagation cost per frame pair. `cargo bench -p feelforce-scene` prints a markdown table.

use std::hint::black_box;
use std::time::Instant;

use feelforce_geometry::PinholeCamera;
use feelforce_scene::render::{noise_texture, project, render_scene};
use feelforce_scene::{LkTracker, PointTracker, PropagateConfig, Propagator, TrackerConfig};
use nalgebra::{Isometry3, Matrix3, Point2, Translation3, UnitQuaternion, Vector3};
use opencv::core::{Mat, Point2f, Size, TermCriteria, Vector};

fn camera(id: &str) -> PinholeCamera {
    PinholeCamera::new(
        id,
        640,
        480,
        Matrix3::new(600.0, 0.0, 320.0, 0.0, 600.0, 240.0, 0.0, 0.0, 1.0),
        &[],
        Isometry3::identity(),
    )
    .expect("camera")
}

fn pose(i: usize, cam: usize) -> Isometry3<f64> {
    let t = i as f64 / 30.0;
    Isometry3::from_parts(
        Translation3::new(-0.08 + 0.05 * t + 0.02 * cam as f64, -0.06 + 0.02 * t, 0.7),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.1 * t),
    )
}

fn main() {
    let quick = std::env::var_os("FF_BENCH_QUICK").is_some();
    let frames = if quick { 20 } else { 120 };
    let obj = noise_texture(3, 240, 200, 1500.0).expect("texture");
    let bg = noise_texture(4, 700, 520, 500.0).expect("background");
    let bg_pose = Isometry3::translation(-0.7, -0.52, 1.0);
    let cams = [camera("camera_1"), camera("camera_2")];
    let plane_pts: Vec<Point2<f64>> = (0..10)
        .map(|k| Point2::new(0.02 + 0.012 * (k % 5) as f64, 0.03 + 0.05 * (k / 5) as f64))
        .collect();
    let mut seqs: Vec<Vec<Mat>> = Vec::new();
    for (c, cam) in cams.iter().enumerate() {
        seqs.push(
            (0..=frames)
                .map(|i| {
                    render_scene(cam, (&bg, &bg_pose), &[(&obj, pose(i, c))], &[]).expect("render")
                })
                .collect(),
        );
    }
    let starts: Vec<Vec<Point2<f64>>> = (0..2)
        .map(|c| {
            plane_pts
                .iter()
                .map(|p| project(&cams[c], &pose(0, c), *p).expect("visible"))
                .collect()
        })
        .collect();

    // Baseline: one bare forward pyramidal LK pass per frame and camera on grey frames.
    let greys: Vec<Vec<Mat>> = seqs
        .iter()
        .map(|s| {
            s.iter()
                .map(|m| {
                    let mut g = Mat::default();
                    opencv::imgproc::cvt_color_def(m, &mut g, opencv::imgproc::COLOR_BGR2GRAY)
                        .expect("grey");
                    g
                })
                .collect()
        })
        .collect();
    let crit = TermCriteria::new(3, 40, 0.005).expect("criteria");
    let t = Instant::now();
    for c in 0..2 {
        let mut pts: Vector<Point2f> = starts[c]
            .iter()
            .map(|p| Point2f::new(p.x as f32, p.y as f32))
            .collect();
        for i in 1..=frames {
            let mut next = Vector::<Point2f>::new();
            let (mut st, mut err) = (Vector::<u8>::new(), Vector::<f32>::new());
            opencv::video::calc_optical_flow_pyr_lk(
                &greys[c][i - 1],
                &greys[c][i],
                &pts,
                &mut next,
                &mut st,
                &mut err,
                Size::new(21, 21),
                3,
                crit,
                0,
                1e-4,
            )
            .expect("lk");
            pts = black_box(next);
        }
    }
    let base_ms = t.elapsed().as_secs_f64() * 1e3 / frames as f64;

    let t = Instant::now();
    for c in 0..2 {
        let mut tr =
            LkTracker::new(TrackerConfig::default(), &seqs[c][0], &starts[c]).expect("tracker");
        for frame in &seqs[c][1..] {
            black_box(tr.track(frame).expect("track"));
        }
    }
    let ours_ms = t.elapsed().as_secs_f64() * 1e3 / frames as f64;

    let mut prop = Propagator::new(PropagateConfig::default()).expect("propagator");
    let reps = if quick { 2 } else { 6 };
    let t = Instant::now();
    for r in 0..reps {
        black_box(
            prop.propagate(&seqs[0][0], &starts[0], &seqs[0][frames / 2 + r])
                .expect("propagate"),
        );
    }
    let prop_ms = t.elapsed().as_secs_f64() * 1e3 / reps as f64;

    println!("| stage (10 points x 2 cameras, 640x480) | ms per frame | ratio to bare LK |");
    println!("|---|---|---|");
    println!(
        "| bare pyramidal LK, forward only, on grey frames (baseline) | {base_ms:.2} | 1.00 |"
    );
    println!(
        "| LkTracker (fb check, appearance check, BGR->grey) | {ours_ms:.2} | {:.2} |",
        ours_ms / base_ms
    );
    println!(
        "| propagation, SIFT + local RANSAC + refinement (1 camera, 10 points) | {prop_ms:.1} | {:.1} |",
        prop_ms / base_ms
    );
    println!(
        "\n{frames} frames per camera; 30 fps needs <= 33 ms per frame for both cameras together."
    );
}
