//! Tracking and propagation on rendered sequences with known ground truth.

mod common;

use common::{Scene, median, moving_pose};
use feelforce_scene::render::Occluder;
use feelforce_scene::{LkTracker, PointTracker, PropagateConfig, Propagator, TrackerConfig};
use nalgebra::{Isometry3, Point2, Translation3, UnitQuaternion, Vector3};
use opencv::core::Rect;
use opencv::prelude::*;

#[test]
fn lk_tracks_moving_objects_to_under_a_pixel() {
    let scene = Scene::new(11);
    let frames = 60;
    let poses = |i: usize| {
        [
            moving_pose(0, i as f64 / frames as f64),
            moving_pose(1, i as f64 / frames as f64),
        ]
    };
    let plane: Vec<(usize, Point2<f64>)> = (0..2)
        .flat_map(|o| scene.object_points(o).into_iter().map(move |p| (o, p)))
        .collect();
    let truth = |i: usize| -> Vec<Point2<f64>> {
        plane
            .iter()
            .map(|(o, p)| scene.project(&poses(i)[*o], *p))
            .collect()
    };
    let mut tr = LkTracker::new(
        TrackerConfig::default(),
        &scene.render(&poses(0), &[]),
        &truth(0),
    )
    .expect("tracker");
    let mut errors = Vec::new();
    let mut lost = 0;
    for i in 1..=frames {
        let out = tr.track(&scene.render(&poses(i), &[])).expect("track");
        for (p, t) in out.iter().zip(truth(i)) {
            if p.visible {
                errors.push((Point2::new(p.u_px, p.v_px) - t).norm());
            } else {
                lost += 1;
            }
        }
    }
    let worst = errors.iter().copied().fold(0.0, f64::max);
    let med = median(&mut errors);
    println!("median {med:.3} px, worst {worst:.3} px, lost {lost}");
    assert!(med <= 1.0, "median tracking error {med} px");
    assert!(worst < 3.0, "worst tracking error {worst} px");
    assert!(
        lost <= frames * plane.len() / 50,
        "{lost} point-frames lost on an unoccluded sequence"
    );
}

#[test]
fn occluded_points_are_flagged_not_drifted_and_come_back() {
    let scene = Scene::new(21);
    let pose = |i: usize| {
        [
            moving_pose(0, i as f64 / 80.0),
            moving_pose(1, i as f64 / 80.0),
        ]
    };
    let plane = scene.object_points(0);
    let truth = |i: usize| -> Vec<Point2<f64>> {
        plane
            .iter()
            .map(|p| scene.project(&pose(i)[0], *p))
            .collect()
    };
    // A hand-like grey block sweeps left to right across object 0 and leaves again.
    let t0 = truth(0);
    let (xmin, _) = t0
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.x), b.max(p.x)));
    let (ymin, ymax) = t0
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.y), b.max(p.y)));
    let occluder = |i: usize| -> Option<Occluder> {
        (10..40).contains(&i).then(|| {
            let x = (xmin - 150.0 + (i - 10) as f64 * 14.0) as i32;
            Occluder {
                rect: Rect::new(x, (ymin - 40.0) as i32, 120, (ymax - ymin + 80.0) as i32),
                grey: 70.0,
            }
        })
    };
    let covered = |r: &Rect, p: &Point2<f64>, margin: f64| {
        p.x >= f64::from(r.x) - margin
            && p.x <= f64::from(r.x + r.width) + margin
            && p.y >= f64::from(r.y) - margin
            && p.y <= f64::from(r.y + r.height) + margin
    };
    let mut tr = LkTracker::new(TrackerConfig::default(), &scene.render(&pose(0), &[]), &t0)
        .expect("tracker");
    let mut last_good: Vec<Point2<f64>> = t0.clone();
    let mut was_lost = vec![false; plane.len()];
    let mut flagged = 0;
    let mut back_errors = Vec::new();
    for i in 1..60 {
        let occ: Vec<Occluder> = occluder(i).into_iter().collect();
        let out = tr.track(&scene.render(&pose(i), &occ)).expect("track");
        let t = truth(i);
        for k in 0..plane.len() {
            let p = Point2::new(out[k].u_px, out[k].v_px);
            let hidden = occ.iter().any(|o| covered(&o.rect, &t[k], 0.0));
            if hidden {
                assert!(
                    !out[k].visible,
                    "frame {i}: point {k} is under the occluder but reported visible at {p}"
                );
            }
            if out[k].visible {
                let e = (p - t[k]).norm();
                assert!(e < 2.0, "frame {i}: visible point {k} is {e:.2} px off");
                if was_lost[k] {
                    back_errors.push(e);
                }
                last_good[k] = p;
                was_lost[k] = false;
            } else {
                flagged += 1;
                was_lost[k] = true;
                assert!(
                    (p - last_good[k]).norm() < 1e-9,
                    "frame {i}: lost point {k} moved"
                );
                assert_eq!(out[k].confidence, 0.0);
            }
        }
    }
    let final_out = tr.points();
    let t = truth(59);
    for (k, p) in final_out.iter().enumerate() {
        assert!(
            p.visible,
            "point {k} was not re-acquired after the occluder left"
        );
        let e = (Point2::new(p.u_px, p.v_px) - t[k]).norm();
        assert!(e < 1.5, "re-acquired point {k} is {e:.2} px off");
    }
    assert!(
        flagged >= plane.len() * 5,
        "only {flagged} point-frames flagged during the occlusion"
    );
    assert!(!back_errors.is_empty(), "no point was re-acquired");
    println!("flagged {flagged}, re-acquisition errors {back_errors:?}");
}

#[test]
fn propagation_finds_points_on_independently_moved_objects() {
    let scene = Scene::new(31);
    let a = [moving_pose(0, 0.0), moving_pose(1, 0.0)];
    // Another demo: the objects elsewhere, turned, nearer, one tilted.
    let b = [
        Isometry3::from_parts(
            Translation3::new(-0.02, 0.04, 0.68),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -0.45),
        ),
        Isometry3::from_parts(
            Translation3::new(-0.20, -0.12, 0.8),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3)
                * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.2),
        ),
    ];
    let (ra, rb) = (scene.render(&a, &[]), scene.render(&b, &[]));
    let plane: Vec<(usize, Point2<f64>)> = (0..2)
        .flat_map(|o| scene.object_points(o).into_iter().map(move |p| (o, p)))
        .collect();
    let pa: Vec<Point2<f64>> = plane
        .iter()
        .map(|(o, p)| scene.project(&a[*o], *p))
        .collect();
    let pb: Vec<Point2<f64>> = plane
        .iter()
        .map(|(o, p)| scene.project(&b[*o], *p))
        .collect();
    for features in ["sift", "orb"] {
        let cfg = PropagateConfig {
            features: features.parse().expect("kind"),
            ..Default::default()
        };
        let mut prop = Propagator::new(cfg).expect("propagator");
        let out = prop.propagate(&ra, &pa, &rb).expect("propagate");
        let mut errs: Vec<f64> = out
            .iter()
            .zip(&pb)
            .map(|(o, t)| (Point2::new(o.u_px, o.v_px) - t).norm())
            .collect();
        for (k, o) in out.iter().enumerate() {
            assert!(
                !o.needs_review,
                "{features}: point {k} flagged: {:?}",
                o.reason
            );
            assert!(
                o.confidence >= 0.7,
                "{features}: point {k} confidence {}",
                o.confidence
            );
        }
        let worst = errs.iter().copied().fold(0.0, f64::max);
        let med = median(&mut errs);
        println!("{features}: median {med:.3} px, worst {worst:.3} px");
        assert!(
            med < 1.0 && worst < 2.0,
            "{features}: propagation error median {med}, worst {worst}"
        );
    }
}

/// A small object moved on its own (too few features of its own for its motion to be fitted,
/// so its prior is the table's): the first search, 10 px around that prior, finds nothing
/// like it; the wider second one finds the point. Without it, the point is flagged for review.
#[test]
fn propagation_finds_a_small_object_that_moved_farther_than_its_prior_says() {
    let mut scene = Scene::new(53);
    // an egg: 3.5 cm across (28 px at 0.75 m), bright and smooth (a radial shade, no texture
    // for features of its own), unlike the textured table around it
    let side = 56;
    let mut egg = opencv::core::Mat::new_rows_cols_with_default(
        side,
        side,
        opencv::core::CV_8UC3,
        opencv::core::Scalar::all(0.0),
    )
    .expect("mat");
    for y in 0..side {
        for x in 0..side {
            let r = (f64::from(x - side / 2).hypot(f64::from(y - side / 2))) / f64::from(side);
            let v = (235.0 - 160.0 * r * r) as u8;
            *egg.at_2d_mut::<opencv::core::Vec3b>(y, x).expect("px") = [v, v, v].into();
        }
    }
    scene.objects = vec![feelforce_vision::render::PlaneTexture {
        image: egg,
        px_per_m: 1600.0,
    }];
    let at = |x: f64, y: f64| Isometry3::translation(x, y, 0.75);
    let (a, b) = ([at(-0.02, 0.01)], [at(0.015, -0.012)]); // 28 px right, 18 px up
    let centre = Point2::new(0.0175, 0.0175);
    let (pa, pb) = (scene.project(&a[0], centre), scene.project(&b[0], centre));
    assert!((pb - pa).norm() > 25.0, "moved {} px", (pb - pa).norm());
    let (ra, rb) = (scene.render(&a, &[]), scene.render(&b, &[]));
    let mut prop = Propagator::new(PropagateConfig::default()).expect("propagator");
    let out = prop.propagate(&ra, &[pa], &rb).expect("propagate")[0].clone();
    let err = (Point2::new(out.u_px, out.v_px) - pb).norm();
    assert!(
        !out.needs_review && err < 1.0 && out.confidence >= 0.7,
        "{err:.2} px off: {out:?}"
    );
    let mut narrow = Propagator::new(PropagateConfig {
        wide_refine_px: 0,
        ..Default::default()
    })
    .expect("propagator");
    let out = narrow.propagate(&ra, &[pa], &rb).expect("propagate")[0].clone();
    assert!(out.needs_review && out.reason.is_some(), "{out:?}");
}

#[test]
fn propagation_flags_a_point_hidden_in_the_target() {
    let scene = Scene::new(41);
    let a = [moving_pose(0, 0.0), moving_pose(1, 0.0)];
    let b = [moving_pose(0, 0.6), moving_pose(1, 0.6)];
    let plane = scene.object_points(0);
    let pa: Vec<Point2<f64>> = plane.iter().map(|p| scene.project(&a[0], *p)).collect();
    let pb: Vec<Point2<f64>> = plane.iter().map(|p| scene.project(&b[0], *p)).collect();
    let hide = Occluder {
        rect: Rect::new(pb[0].x as i32 - 30, pb[0].y as i32 - 30, 60, 60),
        grey: 90.0,
    };
    let mut prop = Propagator::new(PropagateConfig::default()).expect("propagator");
    let out = prop
        .propagate(&scene.render(&a, &[]), &pa, &scene.render(&b, &[hide]))
        .expect("propagate");
    assert!(
        out[0].needs_review,
        "the hidden point was not flagged: {:?}",
        out[0]
    );
    assert!(out[0].reason.is_some());
    for (k, o) in out.iter().enumerate().skip(1) {
        // Points whose refinement patch (31 px) overlaps the occluder may be flagged too.
        let r = hide.rect;
        let near = pb[k].x > f64::from(r.x - 16)
            && pb[k].x < f64::from(r.x + r.width + 16)
            && pb[k].y > f64::from(r.y - 16)
            && pb[k].y < f64::from(r.y + r.height + 16);
        if !near {
            assert!(!o.needs_review, "visible point {k} flagged: {:?}", o.reason);
        }
    }
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let scene = Scene::new(51);
    let img = scene.render(&[moving_pose(0, 0.0), moving_pose(1, 0.0)], &[]);
    let mut tr = LkTracker::new(TrackerConfig::default(), &img, &[Point2::new(100.0, 100.0)])
        .expect("tracker");
    let small = opencv::core::Mat::new_rows_cols_with_default(
        10,
        10,
        opencv::core::CV_8UC3,
        opencv::core::Scalar::all(0.0),
    )
    .expect("mat");
    let e = tr.track(&small).expect_err("size change").to_string();
    assert!(e.contains("10x10") && e.contains("640x480"), "{e}");
    let e = tr
        .track(&opencv::core::Mat::default())
        .expect_err("empty")
        .to_string();
    assert!(e.contains("empty"), "{e}");
    let e = LkTracker::new(
        TrackerConfig::default(),
        &img,
        &[Point2::new(f64::NAN, 1.0)],
    )
    .err()
    .expect("nan")
    .to_string();
    assert!(e.contains("non-finite"), "{e}");
    let e = LkTracker::new(
        TrackerConfig {
            window_px: 4,
            ..Default::default()
        },
        &img,
        &[],
    )
    .err()
    .expect("bad config")
    .to_string();
    assert!(e.contains("window_px"), "{e}");
}
