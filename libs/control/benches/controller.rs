//! `cargo bench -p feelforce-control`: the controller's loop rate and its convergence time on
//! the gripper + object model (1000 randomised objects), against the model step alone.

use std::hint::black_box;
use std::time::Instant;

use feelforce_control::model::{GripperModel, Plant};
use feelforce_control::{Controller, ControllerConfig, Event};

fn lcg(s: &mut u64) -> f64 {
    *s = s
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*s >> 11) as f64 / (1u64 << 53) as f64
}

fn main() {
    let dt = 1.0 / 200.0;
    let cfg = ControllerConfig::default();
    // Loop rate: controller steps per second (plant excluded), and the plant alone as baseline.
    let n = 2_000_000;
    let mut plant = Plant::new(GripperModel::default(), 1);
    let readings: Vec<f64> = (0..1000)
        .map(|i| plant.step(dt, (i as f64 / 1000.0).min(0.6)))
        .collect();
    let mut c = Controller::new(cfg).unwrap();
    c.on_policy(0.0, true, 80.0);
    let t = Instant::now();
    for i in 0..n {
        black_box(c.on_force(i as f64 * dt, readings[i % 1000]));
        if i % 5000 == 0 {
            c.on_policy(i as f64 * dt, true, 80.0 + (i % 3) as f64 * 20.0);
        }
    }
    let ctrl_rate = n as f64 / t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut p = Plant::new(GripperModel::default(), 2);
    for i in 0..n {
        black_box(p.step(dt, (i % 100) as f64 / 100.0));
    }
    let plant_rate = n as f64 / t.elapsed().as_secs_f64();
    // Convergence time distribution.
    let mut s = 7u64;
    let mut times = Vec::new();
    let mut failed = 0;
    for trial in 0..1000 {
        let model = GripperModel {
            object_width_m: 0.02 + 0.05 * lcg(&mut s),
            stiffness: 3_000.0 + 17_000.0 * lcg(&mut s),
            noise: 2.0 * lcg(&mut s),
            delay: (lcg(&mut s) * 5.0) as usize,
            ..GripperModel::default()
        };
        let target = 20.0 + 130.0 * lcg(&mut s);
        let mut c = Controller::new(cfg).unwrap();
        let mut plant = Plant::new(model, trial);
        c.on_policy(0.0, true, target);
        let mut done = None;
        for i in 0..(10.0 / dt) as usize {
            let r = plant.step(dt, c.closure());
            if c.on_force(i as f64 * dt, r).event == Some(Event::Converged) {
                done = Some(i as f64 * dt);
                break;
            }
        }
        match done {
            Some(t) => times.push(t),
            None => failed += 1,
        }
    }
    times.sort_by(f64::total_cmp);
    let q = |p: f64| times[((times.len() - 1) as f64 * p) as usize];
    println!("| measure | value |");
    println!("|---|---|");
    println!("| controller steps/s (one step per force sample) | {ctrl_rate:.0} |");
    println!("| model steps/s (baseline) | {plant_rate:.0} |");
    println!(
        "| controller cost vs model step | {:.2}x |",
        plant_rate / ctrl_rate
    );
    println!("| x the 200 Hz sensor rate | {:.0} |", ctrl_rate / 200.0);
    println!(
        "| convergence time p50 / p90 / p99 / max (s, 1000 objects) | {:.2} / {:.2} / {:.2} / {:.2} |",
        q(0.5),
        q(0.9),
        q(0.99),
        q(1.0)
    );
    println!("| trials not converged in 10 s | {failed} |");
}
