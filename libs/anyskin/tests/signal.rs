//! Force estimation, rate aggregation and calibration against closed-form expectations.

use feelforce_anyskin::calibration::ForceCalibration;
use feelforce_anyskin::emulator::{emulated_frame, press_depth};
use feelforce_anyskin::force::{Aggregated, Aggregation, ForceEstimator, RateAggregator};
use feelforce_schemas::Magnetometer;

#[test]
fn force_is_the_press_depth_after_a_five_frame_baseline() {
    let mut est = ForceEstimator::new(0, 5).unwrap();
    for i in 0..5 {
        assert_eq!(
            est.push(&emulated_frame(i, 5)).unwrap(),
            None,
            "frame {i} is baseline"
        );
    }
    assert_eq!(est.baseline(), Some([100.0, -50.0, 200.0]));
    for i in 5..400 {
        let f = est.push(&emulated_frame(i, 5)).unwrap().unwrap();
        let want = f64::from(200.0 + press_depth(i)) - 200.0;
        assert!((f - want.abs()).abs() < 1e-9, "frame {i}: {f} vs {want}");
    }
}

#[test]
fn baseline_is_the_mean_and_rezero_retakes_it() {
    let m = |x: f32, y: f32, z: f32| {
        vec![Magnetometer {
            temperature_c: 30.0,
            bx: x,
            by: y,
            bz: z,
        }]
    };
    let mut est = ForceEstimator::new(0, 2).unwrap();
    assert_eq!(est.push(&m(1.0, 2.0, 3.0)).unwrap(), None);
    assert_eq!(est.push(&m(3.0, 2.0, 5.0)).unwrap(), None);
    // baseline (2, 2, 4); (5, 6, 4) - baseline = (3, 4, 0) -> 5
    assert_eq!(est.push(&m(5.0, 6.0, 4.0)).unwrap(), Some(5.0));
    est.rezero();
    assert_eq!(est.push(&m(5.0, 6.0, 4.0)).unwrap(), None);
    assert_eq!(est.push(&m(5.0, 6.0, 4.0)).unwrap(), None);
    assert_eq!(est.push(&m(5.0, 6.0, 4.0)).unwrap(), Some(0.0));
    assert!(
        ForceEstimator::new(3, 5)
            .unwrap()
            .push(&m(0.0, 0.0, 0.0))
            .is_err()
    );
    assert!(ForceEstimator::new(0, 0).is_err());
}

fn feed(agg: &mut RateAggregator, samples: &[(u64, f64)]) -> Vec<Aggregated> {
    let mut out = Vec::new();
    for &(t, v) in samples {
        agg.push(t, v, &mut out);
    }
    out
}

#[test]
fn average_and_nearest_from_200_hz_to_30_hz() {
    // 200 Hz samples, value = stamp in ms.
    let samples: Vec<(u64, f64)> = (0..400).map(|i| (i * 5_000_000, (i * 5) as f64)).collect();
    let mut avg = RateAggregator::new(30.0, Aggregation::Average).unwrap();
    let out = feed(&mut avg, &samples);
    let p = avg.period_ns();
    assert_eq!(p, 33_333_333);
    // Two seconds at 30 Hz: ticks 1..=59 complete (the 60th is still open).
    assert_eq!(out.len(), 59);
    for a in &out {
        assert_eq!(a.stamp_ns % p, 0);
        let lo = a.stamp_ns - p;
        let inside: Vec<f64> = samples
            .iter()
            .filter(|(t, _)| *t >= lo && *t < a.stamp_ns)
            .map(|s| s.1)
            .collect();
        let mean = inside.iter().sum::<f64>() / inside.len() as f64;
        assert_eq!(a.samples as usize, inside.len());
        assert!((a.value - mean).abs() < 1e-9);
    }
    let mut near = RateAggregator::new(30.0, Aggregation::Nearest).unwrap();
    let out = feed(&mut near, &samples);
    assert_eq!(out.len(), 59);
    for (k, a) in out.iter().enumerate() {
        let tick = (k as u64 + 1) * p;
        let best = samples
            .iter()
            .min_by_key(|(t, _)| t.abs_diff(tick))
            .unwrap();
        assert_eq!(a.stamp_ns, best.0, "tick {tick}");
        assert_eq!(a.value, best.1);
    }
}

#[test]
fn gaps_are_skipped_not_invented_and_bad_samples_ignored() {
    let mut avg = RateAggregator::new(10.0, Aggregation::Average).unwrap();
    let out = feed(
        &mut avg,
        &[
            (0, 1.0),
            (50_000_000, f64::NAN),
            (60_000_000, 3.0),
            (550_000_000, 5.0),
            (40_000_000, 9.0),
            (720_000_000, 7.0),
        ],
    );
    // windows: [0,100ms) -> mean(1,3)=2 ; nothing until 500 ms ; [500,600) -> 5 ; 9.0 is older: ignored
    assert_eq!(
        out.iter()
            .map(|a| (a.stamp_ns / 1_000_000, a.value))
            .collect::<Vec<_>>(),
        vec![(100, 2.0), (600, 5.0)]
    );
    let mut near = RateAggregator::new(10.0, Aggregation::Nearest).unwrap();
    let out = feed(
        &mut near,
        &[
            (0, 1.0),
            (90_000_000, 2.0),
            (550_000_000, 5.0),
            (720_000_000, 7.0),
        ],
    );
    // ticks 100 -> 90 ms sample; 200..400 have no sample within a period; 500 -> 550; 600 -> 550 ; 700 -> 720
    assert_eq!(
        out.iter()
            .map(|a| (a.stamp_ns / 1_000_000, a.value))
            .collect::<Vec<_>>(),
        vec![(90, 2.0), (550, 5.0), (550, 5.0), (720, 7.0)]
    );
    assert!(RateAggregator::new(0.0, Aggregation::Average).is_err());
    assert!(RateAggregator::new(f64::NAN, Aggregation::Average).is_err());
}

#[test]
fn calibration_fit_recovers_known_polynomials_and_roundtrips_yaml() {
    // newtons = 0.2 + 0.004 x + 2e-6 x^2 over 0..800 sensor units, 0-5 N like the paper.
    let truth = |x: f64| 0.2 + 0.004 * x + 2.0e-6 * x * x;
    let pairs: Vec<(f64, f64)> = (0..40)
        .map(|i| i as f64 * 20.0)
        .map(|x| (x, truth(x)))
        .collect();
    let cal = ForceCalibration::fit(&pairs, 2).unwrap();
    for (c, w) in cal.coefficients.iter().zip([0.2, 0.004, 2.0e-6]) {
        assert!((c - w).abs() < 1e-9 * w.abs().max(1e-3), "{c} vs {w}");
    }
    assert!(cal.rms_residual_n < 1e-9);
    assert!((cal.apply(500.0).unwrap() - truth(500.0)).abs() < 1e-9);
    assert_eq!(cal.input_range, [0.0, 780.0]);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("force.yml");
    cal.save(&path).unwrap();
    assert_eq!(ForceCalibration::load(&path).unwrap(), cal);

    let lin = ForceCalibration::fit(&[(0.0, -0.5), (100.0, 0.5), (200.0, 1.5)], 1).unwrap();
    assert_eq!(lin.apply(0.0), Some(0.0), "clamped at 0 N");
    assert_eq!(lin.apply(f64::NAN), None);
}

#[test]
fn calibration_errors_are_clear() {
    assert!(
        ForceCalibration::fit(&[(1.0, 1.0), (2.0, 2.0)], 1)
            .unwrap_err()
            .to_string()
            .contains("need at least 3")
    );
    assert!(
        ForceCalibration::fit(&[(1.0, 1.0); 5], 1)
            .unwrap_err()
            .to_string()
            .contains("equal")
    );
    assert!(
        ForceCalibration::fit(&[(1.0, f64::NAN); 5], 1)
            .unwrap_err()
            .to_string()
            .contains("non-finite")
    );
    assert!(ForceCalibration::fit(&[(1.0, 1.0); 5], 7).is_err());
    let p = std::path::Path::new("x.yml");
    let e = ForceCalibration::from_yaml("kind: spline\ninput_unit: raw_norm\nunit: N\ncoefficients: [1]\nsamples: 3\nrms_residual_n: 0\ninput_range: [0, 1]\n", p).unwrap_err();
    assert!(
        e.to_string().contains("spline") && e.to_string().contains("x.yml"),
        "{e}"
    );
    let e = ForceCalibration::from_yaml("kind: polynomial\nbogus: 1\n", p).unwrap_err();
    assert!(e.to_string().contains("bogus"), "{e}");
    let e = ForceCalibration::load(std::path::Path::new("/nonexistent/force.yml")).unwrap_err();
    assert!(e.to_string().contains("feelforce force-calibration"), "{e}");
}
