//! The controller against the gripper + object model: convergence, the ceiling over 1000
//! randomised trials, timeouts, iteration caps, saturation, opening.

use feelforce_control::model::{GripperModel, Plant};
use feelforce_control::{Controller, ControllerConfig, Event};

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
