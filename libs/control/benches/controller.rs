//! `cargo bench -p feelforce-control`: the controller's loop rate against the model step alone,
//! its convergence time on the gripper + object model, and the comparison with the paper's bare
//! loop on the same 3000 randomised objects (also `ff-bench force`).

use std::hint::black_box;
use std::time::Instant;

use feelforce_control::model::{GripperModel, Plant};
use feelforce_control::{Controller, ControllerConfig, bench};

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
    // Convergence time distribution and the comparison with the paper's bare loop, on the
    // benchmark's objects (feelforce_control::bench: soft foam to a hard plastic cap).
    let objects = bench::cases(3000, 1);
    let report = bench::compare(cfg, &objects, 30.0, cfg.timeout_s + 2.0).unwrap();
    let mut times = Vec::new();
    let mut failed = 0;
    let ran = objects.iter().zip(&report.controller);
    for (_, outcome) in ran.filter(|(c, _)| c.reachable(cfg.eps)) {
        match outcome.converged_s {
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
        "| convergence time p50 / p90 / p99 / max (s, {} reachable targets) | {:.2} / {:.2} / {:.2} / {:.2} |",
        times.len() + failed,
        q(0.5),
        q(0.9),
        q(0.99),
        q(1.0)
    );
    println!(
        "| reachable targets not converged in {:.0} s | {failed} |",
        report.horizons_s.1
    );
    println!();
    print!("{}", report.table());
}
