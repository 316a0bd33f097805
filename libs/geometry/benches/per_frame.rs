//! Per-frame cost of triangulation + retargeting for 2 cameras x 21 hand points.
//! `cargo bench -p feelforce-geometry` prints a markdown table; every row is also given as a
//! ratio to the plain DLT (no refinement) measured in the same run.

use std::hint::black_box;
use std::time::Instant;

use feelforce_geometry::retarget::{HandLayout, RetargetConfig, Retargeter};
use feelforce_geometry::triangulate::{Observation, TriangulateOptions, triangulate};
use feelforce_geometry::{PinholeCamera, base_from_camera_looking_at};
use nalgebra::{Matrix3, Point3, Vector3};

fn camera(eye: Point3<f64>, id: &str) -> PinholeCamera {
    let target = Point3::new(0.45, 0.0, 0.1);
    PinholeCamera::new(
        id,
        640,
        480,
        Matrix3::new(615.0, 0.0, 320.0, 0.0, 612.0, 240.0, 0.0, 0.0, 1.0),
        &[0.1, -0.2, 0.001, 0.0005, 0.05],
        base_from_camera_looking_at(eye, target, Vector3::z()),
    )
    .expect("valid camera")
}

fn time_per_frame(frames: usize, mut f: impl FnMut(usize)) -> f64 {
    for i in 0..frames / 10 {
        f(i);
    }
    let t = Instant::now();
    for i in 0..frames {
        f(i);
    }
    t.elapsed().as_secs_f64() * 1e6 / frames as f64
}

fn main() {
    let cams = [
        camera(Point3::new(0.45, -0.7, 0.55), "camera_1"),
        camera(Point3::new(1.1, 0.35, 0.5), "camera_2"),
    ];
    let hands: Vec<Vec<Point3<f64>>> = (0..64)
        .map(|f| {
            (0..21)
                .map(|i| {
                    let (i, f) = (i as f64, f as f64);
                    Point3::new(
                        0.4 + 0.008 * i + 0.001 * f,
                        0.02 * (i * 0.7).sin(),
                        0.1 + 0.01 * (i * 0.3).cos(),
                    )
                })
                .collect()
        })
        .collect();
    let pixels: Vec<Vec<[nalgebra::Point2<f64>; 2]>> = hands
        .iter()
        .map(|h| {
            h.iter()
                .map(|p| [0, 1].map(|c| cams[c].project(p).expect("in view")))
                .collect()
        })
        .collect();
    let tri = |frame: usize, opts: TriangulateOptions| -> Vec<Option<Point3<f64>>> {
        pixels[frame % pixels.len()]
            .iter()
            .map(|px| {
                let obs = [0, 1].map(|c| Observation {
                    camera: &cams[c],
                    pixel: px[c],
                    weight: 1.0,
                });
                triangulate(&obs, opts).ok().map(|t| t.point)
            })
            .collect()
    };
    let frames = 2000;
    let dlt = TriangulateOptions {
        refine: false,
        weighted: false,
    };
    let refined = TriangulateOptions::default();
    let t_dlt = time_per_frame(frames, |i| {
        black_box(tri(i, dlt));
    });
    let t_ref = time_per_frame(frames, |i| {
        black_box(tri(i, refined));
    });
    let mut r =
        Retargeter::new(RetargetConfig::default(), HandLayout::Mediapipe21).expect("config");
    let pts: Vec<Vec<Option<Point3<f64>>>> = hands
        .iter()
        .map(|h| h.iter().copied().map(Some).collect())
        .collect();
    let t_ret = time_per_frame(frames, |i| {
        black_box(r.retarget(&pts[i % pts.len()]).ok());
    });
    let mut r2 =
        Retargeter::new(RetargetConfig::default(), HandLayout::Mediapipe21).expect("config");
    let t_all = time_per_frame(frames, |i| {
        let p = tri(i, refined);
        black_box(r2.retarget(&p).ok());
    });
    println!("per-frame cost, 2 cameras x 21 points, {frames} frames (release build)\n");
    println!("| stage | us/frame | vs DLT only |");
    println!("|---|---:|---:|");
    for (name, t) in [
        (
            "triangulate: undistortion + DLT, no refinement (baseline)",
            t_dlt,
        ),
        ("triangulate: undistortion + DLT + refinement", t_ref),
        ("retarget (Kabsch + keypoints)", t_ret),
        ("triangulate (refined) + retarget", t_all),
    ] {
        println!("| {name} | {t:.1} | {:.2} |", t / t_dlt);
    }
}
