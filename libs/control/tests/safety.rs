//! The arm guard: box, step limits, refusals, watchdog, e-stop; random command streams never
//! leave the box or exceed a step.

use feelforce_control::safety::{ArmGuard, ArmLimits, Limited, Refusal};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

fn pose(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
    )
}

#[test]
fn outside_the_box_is_clamped_and_big_jumps_are_shortened() {
    let mut g = ArmGuard::new(ArmLimits::default(), Some(pose(0.5, 0.0, 0.3)));
    let (p, l) = g.filter(0.0, &pose(0.5, 0.0, 0.32)).unwrap();
    assert_eq!(l, Limited::No);
    assert!((p.translation.z - 0.32).abs() < 1e-12);
    // Far below the table: clamped to z = 0.05, and only 5 cm per command.
    let mut z = p.translation.z;
    for k in 1..=20 {
        let (p, l) = g.filter(0.1 * k as f64, &pose(0.5, 0.0, -1.0)).unwrap();
        assert_eq!(l, Limited::Clamped);
        assert!(z - p.translation.z <= 0.05 + 1e-12);
        z = p.translation.z;
    }
    assert!((z - 0.05).abs() < 1e-12, "{z}");
    let (p, _) = g
        .filter(
            2.2,
            &Isometry3::from_parts(
                Translation3::new(0.5, 0.0, 0.05),
                UnitQuaternion::identity(),
            ),
        )
        .unwrap();
    assert!(
        p.rotation.angle_to(&pose(0.0, 0.0, 0.0).rotation) <= 0.3 + 1e-9,
        "rotation step limited"
    );
}

#[test]
fn nan_is_refused_estop_latches_and_the_watchdog_fires() {
    let mut g = ArmGuard::new(ArmLimits::default(), None);
    assert_eq!(
        g.filter(0.0, &pose(f64::NAN, 0.0, 0.3)).unwrap_err(),
        Refusal::NonFinite
    );
    assert!(g.filter(0.0, &pose(0.5, 0.0, 0.3)).is_ok());
    assert!(!g.watchdog(0.4, 0.0));
    assert!(g.watchdog(0.6, 0.0), "no command for 0.6 s > 0.5 s");
    g.estop();
    assert_eq!(
        g.filter(0.7, &pose(0.5, 0.0, 0.3)).unwrap_err(),
        Refusal::EStop
    );
    g.reset(pose(0.5, 0.0, 0.3));
    assert!(g.filter(0.8, &pose(0.5, 0.0, 0.3)).is_ok());
    assert_eq!(
        g.filter(f64::NAN, &pose(0.5, 0.0, 0.3)).unwrap_err(),
        Refusal::NonFinite,
        "a NaN time"
    );
    assert!(
        ArmGuard::new(ArmLimits::default(), None).watchdog(0.6, 0.0),
        "fires when nothing ever came"
    );
    // Exactly half a turn away: no panic, rotation held for that step.
    let mut g = ArmGuard::new(ArmLimits::default(), Some(pose(0.5, 0.0, 0.3)));
    let flipped =
        Isometry3::from_parts(Translation3::new(0.5, 0.0, 0.3), UnitQuaternion::identity());
    let (p, _) = g.filter(0.0, &flipped).unwrap();
    assert!(p.rotation.angle_to(&pose(0.5, 0.0, 0.3).rotation) <= 0.3 + 1e-9);
}

/// The flood: 20 targets 1 ms apart, each at the far side of the box, move the arm
/// about 5 cm + 1 m/s * 19 ms, not across the box.
#[test]
fn a_flood_moves_no_faster_than_the_speed_limit() {
    let l = ArmLimits::default();
    let start = pose(0.3, -0.3, 0.3);
    let mut g = ArmGuard::new(l, Some(start));
    let mut p = start;
    for k in 0..20 {
        p = g
            .filter(1.0 + k as f64 * 1e-3, &pose(0.7, 0.35, 0.6))
            .unwrap()
            .0;
    }
    let moved = (p.translation.vector - start.translation.vector).norm();
    assert!(
        moved <= l.max_step_m + l.max_speed_m_s * 0.019 + 1e-9,
        "{moved}"
    );
    assert!(
        moved > l.max_step_m - 1e-9,
        "the first target of the flood gets its step"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]
    #[test]
    fn random_commands_stay_in_the_box_and_within_a_step(targets in proptest::collection::vec((-3.0f64..3.0, -3.0f64..3.0, -3.0f64..3.0, -4.0f64..4.0, -4.0f64..4.0, -4.0f64..4.0), 1..40)) {
        let l = ArmLimits::default();
        let start = pose(0.5, 0.0, 0.3);
        let mut g = ArmGuard::new(l, Some(start));
        let mut last = start;
        for (k, (x, y, z, a, b, c)) in targets.into_iter().enumerate() {
            let t = Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_scaled_axis(Vector3::new(a, b, c)));
            let (p, _) = g.filter(k as f64 * 0.1, &t).unwrap();
            let v = p.translation.vector;
            for i in 0..3 {
                prop_assert!(v[i] >= l.min_m[i] - 1e-12 && v[i] <= l.max_m[i] + 1e-12);
            }
            prop_assert!((v - last.translation.vector).norm() <= l.max_step_m + 1e-9);
            prop_assert!(p.rotation.angle_to(&last.rotation) <= l.max_step_rad + 1e-9);
            last = p;
        }
    }

    /// Floods (0 s apart), reordered times (earlier than the last), silences: between any two
    /// commands the arm moved at most one step plus the speed limit times the time between
    /// them (the latest time seen counts, never an earlier one).
    #[test]
    fn over_time_the_arm_is_no_faster_than_its_speed_limit(stream in proptest::collection::vec((prop_oneof![Just(0.0f64), 0.0f64..0.002, -0.2f64..0.0, 0.0f64..0.3, 0.5f64..3.0], -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -4.0f64..4.0), 1..60)) {
        let l = ArmLimits::default();
        let start = pose(0.5, 0.0, 0.3);
        let mut g = ArmGuard::new(l, Some(start));
        let mut t = 10.0;
        let mut seen: Vec<(f64, Isometry3<f64>)> = Vec::new();
        let mut latest = f64::NEG_INFINITY;
        for (dt, x, y, z, a) in stream {
            t += dt;
            let target = Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_scaled_axis(Vector3::new(a, 0.0, 0.0)));
            let (p, _) = g.filter(t, &target).unwrap();
            latest = latest.max(t);
            for (t0, p0) in &seen {
                let span = (latest - t0).max(0.0);
                let moved = (p.translation.vector - p0.translation.vector).norm();
                prop_assert!(moved <= l.max_step_m + l.max_speed_m_s * span + 1e-9, "moved {moved} in {span} s");
                let turned = p.rotation.angle_to(&p0.rotation);
                prop_assert!(turned <= l.max_step_rad + l.max_speed_rad_s * span + 1e-9, "turned {turned} in {span} s");
            }
            seen.push((latest, p));
        }
    }
}
