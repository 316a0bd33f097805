//! The controller against the gripper + object model: convergence, the ceiling over 1000
//! randomised trials, timeouts, iteration caps, saturation, opening.

use feelforce_control::model::{GripperModel, Plant};
use feelforce_control::{Controller, ControllerConfig, Event, bench};

const DT: f64 = 1.0 / 200.0; // AnySkin rate

struct Run {
    events: Vec<(f64, Event)>,
    peak: f64,
    final_force: f64,
    closures: Vec<f64>,
}

fn run(cfg: ControllerConfig, model: GripperModel, target: f64, seconds: f64, seed: u64) -> Run {
    let mut c = Controller::new(cfg).unwrap();
    let mut plant = Plant::new(model, seed);
    let mut events = Vec::new();
    let mut closures = Vec::new();
    c.on_policy(0.0, true, target);
    let steps = (seconds / DT) as usize;
    for i in 0..steps {
        let t = i as f64 * DT;
        let reading = plant.step(DT, c.closure());
        let s = c.on_force(t, reading);
        if let Some(e) = s.event {
            events.push((t, e));
        }
        closures.push(c.closure());
    }
    Run {
        events,
        peak: plant.peak_force,
        final_force: plant.true_force(),
        closures,
    }
}

#[test]
fn converges_to_the_predicted_force() {
    let r = run(
        ControllerConfig::default(),
        GripperModel::default(),
        80.0,
        6.0,
        1,
    );
    assert!(
        r.events.iter().any(|(_, e)| *e == Event::Converged),
        "{:?}",
        r.events
    );
    assert!(
        (r.final_force - 80.0).abs() <= 5.0 + 3.0,
        "final force {}",
        r.final_force
    );
    assert!(r.peak < ControllerConfig::default().ceiling);
}

/// Deterministic pseudo-random numbers for the trials.
fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn never_exceeds_the_ceiling_in_1000_randomised_trials() {
    let cfg = ControllerConfig::default();
    let mut s = 42u64;
    let mut converged = 0;
    let mut worst: f64 = 0.0;
    for trial in 0..1000 {
        let model = GripperModel {
            object_width_m: 0.02 + 0.05 * lcg(&mut s),
            stiffness: 3_000.0 + 17_000.0 * lcg(&mut s),
            noise: 2.0 * lcg(&mut s),
            delay: (lcg(&mut s) * 5.0) as usize,
            tau_s: 0.01 + 0.03 * lcg(&mut s),
            ..GripperModel::default()
        };
        let target = 20.0 + 130.0 * lcg(&mut s);
        let r = run(cfg, model, target, 8.0, trial);
        worst = worst.max(r.peak);
        assert!(
            r.peak <= cfg.ceiling,
            "trial {trial}: peak {} > ceiling {} ({model:?}, target {target})",
            r.peak,
            cfg.ceiling
        );
        if r.events.iter().any(|(_, e)| *e == Event::Converged) {
            converged += 1;
        }
    }
    assert!(
        converged >= 990,
        "converged in {converged} of 1000 trials (worst peak {worst})"
    );
}

#[test]
fn a_stiff_object_hits_the_ceiling_and_the_controller_backs_off() {
    let cfg = ControllerConfig {
        ceiling: 120.0,
        ..ControllerConfig::default()
    };
    let model = GripperModel {
        stiffness: 400_000.0,
        noise: 0.0,
        delay: 0,
        ..GripperModel::default()
    };
    let r = run(cfg, model, 100.0, 4.0, 3);
    let (t_hit, _) = *r
        .events
        .iter()
        .find(|(_, e)| *e == Event::Ceiling)
        .expect("ceiling event");
    // After the ceiling the closure never grows again in this episode.
    let k = (t_hit / DT) as usize;
    assert!(r.closures[k..].windows(2).all(|w| w[1] <= w[0] + 1e-12));
    assert!(r.final_force <= cfg.ceiling, "{}", r.final_force);
}

#[test]
fn no_object_saturates_then_times_out_and_holds() {
    // Free closing from open to closed takes 1 / max_step = 50 iterations of 50 ms: 2.5 s.
    let cfg = ControllerConfig {
        timeout_s: 4.0,
        ..ControllerConfig::default()
    };
    let model = GripperModel {
        object_width_m: 0.0,
        ..GripperModel::default()
    };
    let r = run(cfg, model, 80.0, 6.0, 4);
    assert_eq!(
        r.events
            .iter()
            .filter(|(_, e)| *e == Event::Saturated)
            .count(),
        1,
        "reported once"
    );
    let (t, _) = *r
        .events
        .iter()
        .find(|(_, e)| *e == Event::Timeout)
        .expect("timeout");
    assert!((4.0..4.1).contains(&t), "timed out at {t}");
    let k = (t / DT) as usize;
    assert!(
        r.closures[k..].windows(2).all(|w| w[0] == w[1]),
        "closure held after the timeout"
    );
    assert_eq!(*r.closures.last().unwrap(), 1.0);
}

#[test]
fn the_iteration_cap_ends_an_episode() {
    let cfg = ControllerConfig {
        max_iterations: 5,
        timeout_s: 100.0,
        ..ControllerConfig::default()
    };
    let r = run(cfg, GripperModel::default(), 80.0, 2.0, 5);
    assert!(
        r.events.iter().any(|(_, e)| *e == Event::IterationCap),
        "{:?}",
        r.events
    );
}

#[test]
fn opening_is_immediate_and_targets_are_clamped_below_the_ceiling() {
    let mut c = Controller::new(ControllerConfig::default()).unwrap();
    c.on_policy(0.0, true, 1e9);
    assert!(c.target() < ControllerConfig::default().ceiling);
    for i in 0..30 {
        c.on_force(i as f64 * DT, 0.0);
    }
    assert!(c.closure() > 0.0);
    let s = c.on_policy(1.0, false, 0.0);
    assert_eq!(
        s,
        feelforce_control::Step {
            closure: Some(0.0),
            event: Some(Event::Opened)
        }
    );
    assert_eq!(
        c.on_force(1.1, f64::NAN),
        feelforce_control::Step::default()
    );
    assert_eq!(c.ignored(), 1);
}

#[test]
fn bad_settings_are_refused() {
    for cfg in [
        ControllerConfig {
            kp: 0.0,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            ceiling: 1.0,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            max_closure: 1.5,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            timeout_s: f64::NAN,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            settle_samples: 0,
            ..ControllerConfig::default()
        },
    ] {
        assert!(Controller::new(cfg).is_err(), "{cfg:?}");
    }
}

#[test]
fn the_gain_is_in_the_authors_units() {
    // The authors' loop moves their command g (-1 open .. +1 closed) by k (F_hat - F): from
    // open, nothing touched, F_hat = 80: g = -1 + 0.001 * 80. In contact, before the stiffness
    // is fitted (one point), the same step when the prior and the rate limit leave room for
    // it: F = 20 moves g by 0.001 * 60.
    let cfg = ControllerConfig {
        max_step: 0.1,
        max_stiffness: 100.0,
        ..ControllerConfig::default()
    };
    let mut c = Controller::new(cfg).unwrap();
    assert_eq!(c.command(), -1.0);
    c.on_policy(0.0, true, 80.0);
    let mut t = 0.0;
    let mut window = |c: &mut Controller, f: f64| {
        let mut last = None;
        for _ in 0..cfg.settle_samples {
            t += DT;
            if let Some(cl) = c.on_force(t, f).closure {
                last = Some(cl);
            }
        }
        last
    };
    window(&mut c, 0.0).expect("a step");
    assert!(
        (c.command() - (-1.0 + 0.001 * 80.0)).abs() < 1e-12,
        "{}",
        c.command()
    );
    let g0 = c.command();
    window(&mut c, 20.0).expect("a step");
    assert!(
        (c.command() - g0 - 0.001 * 60.0).abs() < 1e-12,
        "{}",
        c.command() - g0
    );
}

/// A stiff, noise-free object: K = 6000 force units per unit of closure is 3000 per unit of
/// the authors' command, so the bare loop's k K = 3 oscillates with a growing amplitude (it
/// passes the ceiling before it lands in the band by chance); the controller converges in a
/// few iterations after contact and never passes the ceiling.
#[test]
fn a_stiff_object_where_the_bare_loop_diverges_converges_in_few_iterations() {
    let model = GripperModel {
        stiffness: 6000.0 / 0.08,
        object_width_m: 0.04,
        noise: 0.0,
        delay: 2,
        ..GripperModel::default()
    };
    let cfg = ControllerConfig::default();
    let case = bench::Case {
        model,
        target: 120.0,
        seed: 1,
    };
    let paper = bench::run_paper(&case, cfg.settle_samples, 30.0);
    assert!(paper.peak_true_force > cfg.ceiling, "{paper:?}");
    let mut c = Controller::new(cfg).unwrap();
    let mut plant = Plant::new(model, 1);
    c.on_policy(0.0, true, 120.0);
    let (mut touched_at, mut converged_at) = (None, None);
    for i in 0..2000 {
        let r = plant.step(DT, c.closure());
        if plant.true_force() > 0.0 && touched_at.is_none() {
            touched_at = Some(c.iteration());
        }
        if c.on_force(i as f64 * DT, r).event == Some(Event::Converged) {
            converged_at = Some(c.iteration());
            break;
        }
    }
    let (t, k) = (touched_at.unwrap(), converged_at.expect("converged"));
    assert!(k - t <= 6, "{} iterations after contact", k - t);
    assert!(plant.peak_force <= cfg.ceiling, "{}", plant.peak_force);
    assert!((plant.true_force() - 120.0).abs() <= cfg.eps);
    let est = c.stiffness_estimate().expect("a stiffness estimate");
    assert!((est - 6000.0).abs() < 1200.0, "estimate {est}");
}

/// A soft object (k K = 0.05 for the authors' loop: the error shrinks 5% per iteration): with
/// the fitted stiffness the controller steps at its rate limit (`max_step`) and converges in
/// fewer iterations.
#[test]
fn a_soft_object_converges_in_fewer_iterations_than_the_bare_loop() {
    let model = GripperModel {
        stiffness: 100.0 / 0.08,
        object_width_m: 0.07,
        noise: 1.0,
        delay: 1,
        ..GripperModel::default()
    };
    let cfg = ControllerConfig::default();
    let case = bench::Case {
        model,
        target: 50.0,
        seed: 3,
    };
    let paper = bench::run_paper(&case, cfg.settle_samples, 60.0);
    let ours = bench::run_controller(cfg, &case, 10.0).unwrap();
    let (p, o) = (
        paper.converged_after.expect("the bare loop converges"),
        ours.converged_after.expect("the controller converges"),
    );
    assert!(o < p, "controller {o} iterations, bare loop {p}");
    assert!((ours.force_at_convergence.unwrap() - 50.0).abs() <= cfg.eps + 3.0);
}

#[test]
fn the_benchmark_range_converges_wherever_the_bare_loop_does_and_keeps_the_ceiling() {
    let cfg = ControllerConfig::default();
    let objects = bench::cases(400, 77);
    let r = bench::compare(cfg, &objects, 30.0, 10.0).unwrap();
    assert!(
        r.missed_where_paper_converged.is_empty(),
        "missed {:?}\n{}",
        r.missed_where_paper_converged,
        r.table()
    );
    assert!(r.over_ceiling.is_empty(), "{}", r.table());
    assert!(r.unreachable > 20 && r.unreachable_unreported.is_empty());
    // the bare loop passes the ceiling on some of the same objects: the range is a real one
    assert!(r.rows[1].worst_over_ceiling > cfg.eps, "{}", r.table());
}

#[test]
fn a_max_stiffness_prior_is_checked_and_bounds_the_free_step() {
    let cfg = ControllerConfig {
        max_stiffness: 50_000.0,
        ..ControllerConfig::default()
    };
    assert!((cfg.free_step() - 245.0 / 50_000.0).abs() < 1e-12);
    assert_eq!(ControllerConfig::default().free_step(), 245.0 / 15_000.0);
    for bad in [0.0, -1.0, f64::INFINITY] {
        let cfg = ControllerConfig {
            max_stiffness: bad,
            ..ControllerConfig::default()
        };
        let e = Controller::new(cfg).unwrap_err().to_string();
        assert!(e.contains("max_stiffness"), "{e}");
    }
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig {
            // PROPTEST_CASES=N for a longer search; a fixed seed keeps CI's cases the same
            cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(96),
            rng_seed: proptest::test_runner::RngSeed::Fixed(25),
            ..ProptestConfig::default()
        })]
        /// Random plants over two orders of magnitude of stiffness, noise up to 10 units,
        /// delays up to 4 readings: reachable targets converge with the true force near the
        /// target, unreachable ones are reported, the true force never passes ceiling + eps.
        #[test]
        fn random_plants(
            log_k in 0.0f64..2.0,
            width in 0.01f64..0.07,
            noise in 0.0f64..10.0,
            delay in 0usize..=4,
            tau in 0.005f64..0.02,
            target in 20.0f64..200.0,
            seed in 0u64..1000,
        ) {
            let cfg = ControllerConfig::default();
            let case = bench::Case {
                model: GripperModel {
                    stiffness: 1_000.0 * 10f64.powf(log_k),
                    object_width_m: width,
                    noise,
                    delay,
                    tau_s: tau,
                    ..GripperModel::default()
                },
                target,
                seed,
            };
            let o = bench::run_controller(cfg, &case, 10.0).unwrap();
            prop_assert!(o.peak_true_force <= cfg.ceiling + cfg.eps, "{o:?}");
            if case.reachable(cfg.eps) {
                let f = o.force_at_convergence;
                prop_assert!(f.is_some(), "{o:?}");
                prop_assert!((f.unwrap() - target).abs() <= cfg.eps + 4.0 * noise, "{o:?}");
            } else if o.converged_after.is_none() {
                prop_assert!(o.saturated || o.gave_up, "{o:?}");
            }
        }
    }
}

/// A second, quasi-static plant in the authors' units (written apart from `model::Plant`): the
/// command g in -1 open .. +1 closed sets the opening linearly and at once, the object pushes
/// back `k (g - g_contact)` force units per command unit, the sensor adds uniform noise and
/// reports `delay` readings late. The paper's bare loop reads one settled window per iteration.
mod quasi_static {
    use super::*;
    use proptest::prelude::*;

    struct Plant {
        k: f64,
        g_contact: f64,
        noise: f64,
        pipe: std::collections::VecDeque<f64>,
        delay: usize,
        rng: u64,
        peak: f64,
    }

    impl Plant {
        fn force(&self, g: f64) -> f64 {
            (self.k * (g - self.g_contact)).max(0.0)
        }
        fn read(&mut self, g: f64) -> f64 {
            let f = self.force(g);
            self.peak = self.peak.max(f);
            self.rng = self.rng.wrapping_mul(6364136223846793005).wrapping_add(1);
            let u = (self.rng >> 11) as f64 / (1u64 << 53) as f64;
            self.pipe.push_back(f + self.noise * (2.0 * u - 1.0));
            if self.pipe.len() > self.delay {
                self.pipe.pop_front().unwrap_or(0.0)
            } else {
                0.0
            }
        }
    }

    fn plant(k: f64, g_contact: f64, noise: f64, delay: usize, seed: u64) -> Plant {
        Plant {
            k,
            g_contact,
            noise,
            pipe: Default::default(),
            delay,
            rng: seed,
            peak: 0.0,
        }
    }

    /// The bare loop: g <- g + 0.001 (F_hat - F) on the mean of the later half of 10 readings;
    /// whether it converged with the true force within eps (not only a lucky noisy window at
    /// full closure short of the target).
    fn bare_loop_converges(mut p: Plant, target: f64, iterations: usize) -> bool {
        let mut g = -1.0;
        for _ in 0..iterations {
            let r: Vec<f64> = (0..10).map(|_| p.read(g)).collect();
            let f = r[5..].iter().sum::<f64>() / 5.0;
            if (target - f).abs() <= 5.0 {
                return (target - p.force(g)).abs() <= 5.0;
            }
            g = (g + 0.001 * (target - f)).clamp(-1.0, 1.0);
        }
        false
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(96),
            rng_seed: proptest::test_runner::RngSeed::Fixed(7),
            ..ProptestConfig::default()
        })]
        /// Stiffness 40-4000 force units per command unit (the bare loop's k K from 0.04 to
        /// 4), noise up to 10 units, delay up to 4 readings: wherever the bare loop converges
        /// (600 iterations), the controller does within its timeout, with the true force within
        /// the band, and the true force never passes ceiling + eps.
        #[test]
        fn converges_wherever_the_bare_loop_does(
            log_k in 0.0f64..2.0,
            g_contact in -0.9f64..0.8,
            noise in 0.0f64..10.0,
            delay in 0usize..=4,
            target in 20.0f64..200.0,
            seed in 1u64..1000,
        ) {
            let k = 40.0 * 10f64.powf(log_k);
            let paper = bare_loop_converges(plant(k, g_contact, noise, delay, seed), target, 600);
            let cfg = ControllerConfig::default();
            let mut c = Controller::new(cfg).unwrap();
            let mut p = plant(k, g_contact, noise, delay, seed);
            c.on_policy(0.0, true, target);
            let mut converged = None;
            for i in 0..(10.0 / DT) as usize {
                let r = p.read(c.command());
                if c.on_force(i as f64 * DT, r).event == Some(Event::Converged) {
                    converged = Some(p.force(c.command()));
                    break;
                }
            }
            prop_assert!(p.peak <= cfg.ceiling + cfg.eps, "peak {}", p.peak);
            if paper {
                let f = converged;
                prop_assert!(f.is_some(), "the bare loop converged, the controller did not");
                prop_assert!((f.unwrap() - target).abs() <= cfg.eps + noise, "true force {f:?}");
            }
        }
    }
}

/// After converging, the controller keeps regulating while it holds (the authors' code steps
/// toward the target at every iteration): the object's contact moving away (a pull, a slip:
/// the force drops by 40%) is answered by steps in place, without a new closing episode, and
/// noise alone inside the band takes no step.
#[test]
fn a_held_grasp_keeps_regulating_after_it_converged() {
    let cfg = ControllerConfig::default();
    let mut c = Controller::new(cfg).unwrap();
    let mut plant = Plant::new(GripperModel::default(), 3);
    c.on_policy(0.0, true, 80.0);
    let mut converged_at = None;
    let mut t = 0.0;
    while t < 6.0 {
        let s = c.on_force(t, plant.step(DT, c.closure()));
        if s.event == Some(Event::Converged) && converged_at.is_none() {
            converged_at = Some(t);
        }
        t += DT;
    }
    assert!(converged_at.is_some(), "never converged");
    assert_eq!(c.regulated(), 0, "noise inside the band took steps");
    let held = plant.true_force();
    // the object slides 1.5 mm out of the fingers
    plant.model.object_width_m -= 0.0015;
    let mut events = Vec::new();
    let end = t + 4.0;
    while t < end {
        let s = c.on_force(t, plant.step(DT, c.closure()));
        events.extend(s.event);
        assert!(!c.is_closing(), "a new episode started at {t:.2} s");
        t += DT;
    }
    assert!(c.regulated() > 0, "no regulating step");
    assert!(events.is_empty(), "{events:?}");
    let f = plant.true_force();
    assert!(
        (f - 80.0).abs() <= cfg.eps + 3.0,
        "held {held:.1}, after the slip and the regulation {f:.1}"
    );
}
