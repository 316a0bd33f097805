//! The controller against the paper's bare loop on the same objects, noise and delays: the
//! benchmark of `ff-bench force` and `cargo bench -p feelforce-control`, and the tests' plants.
//!
//! Objects span soft foam to a hard plastic cap (1 000 to 100 000 force units per metre of
//! squeeze, log-uniform: 80 to 8 000 per unit of closure on the 0.08 m stroke, so the paper's
//! `k K` runs from 0.04 to 4 and the bare loop's stability limit `k K < 2` lies inside the
//! range), sensor noise 0-10 units, delays 0-4 readings, finger time constant 5-20 ms (an iteration of 10 readings is 2.5 of them or more), targets 20-200
//! units; about a quarter of the cases cannot reach their target even fully closed.

use crate::model::{GripperModel, PaperLoop, Plant};
use crate::{ControlError, Controller, ControllerConfig, Event};

/// The AnySkin rate the benchmark samples at, Hz.
pub const SENSOR_HZ: f64 = 200.0;

/// One object, sensor and target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    /// The plant.
    pub model: GripperModel,
    /// The predicted force, sensor units.
    pub target: f64,
    /// The noise seed.
    pub seed: u64,
}

impl Case {
    /// The largest force the gripper can reach on the object (fully closed).
    pub fn max_force(&self) -> f64 {
        self.model.stiffness * self.model.object_width_m
    }

    /// Whether the target can be reached within eps (with a margin of one eps).
    pub fn reachable(&self, eps: f64) -> bool {
        self.max_force() >= self.target + 2.0 * eps
    }
}

/// Deterministic uniform numbers in [0, 1).
pub fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// `n` randomised cases over the benchmark's range.
pub fn cases(n: usize, seed: u64) -> Vec<Case> {
    let mut s = seed;
    (0..n)
        .map(|i| {
            let stiffness = 1_000.0 * 100f64.powf(lcg(&mut s));
            let model = GripperModel {
                object_width_m: 0.01 + 0.06 * lcg(&mut s),
                stiffness,
                noise: 10.0 * lcg(&mut s),
                delay: (lcg(&mut s) * 5.0) as usize,
                tau_s: 0.005 + 0.015 * lcg(&mut s),
                ..GripperModel::default()
            };
            Case {
                model,
                target: 20.0 + 180.0 * lcg(&mut s),
                seed: seed.wrapping_add(i as u64),
            }
        })
        .collect()
}

/// How one run ended.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outcome {
    /// Iterations to convergence, when it converged.
    pub converged_after: Option<u32>,
    /// Seconds to convergence.
    pub converged_s: Option<f64>,
    /// The true force when it converged.
    pub force_at_convergence: Option<f64>,
    /// The largest true (noise-free) force of the run.
    pub peak_true_force: f64,
    /// Events reported (the controller only).
    pub saturated: bool,
    /// Timeout or iteration cap reported (the controller only).
    pub gave_up: bool,
    /// A reading passed the ceiling (the controller only).
    pub ceiling_hit: bool,
}

/// Runs the controller on `case` for `seconds`.
pub fn run_controller(
    cfg: ControllerConfig,
    case: &Case,
    seconds: f64,
) -> Result<Outcome, ControlError> {
    let dt = 1.0 / SENSOR_HZ;
    let mut c = Controller::new(cfg)?;
    let mut plant = Plant::new(case.model, case.seed);
    c.on_policy(0.0, true, case.target);
    let mut out = Outcome::default();
    for i in 0..(seconds * SENSOR_HZ) as usize {
        let t = i as f64 * dt;
        let reading = plant.step(dt, c.closure());
        match c.on_force(t, reading).event {
            Some(Event::Converged) if out.converged_after.is_none() => {
                out.converged_after = Some(c.iteration());
                out.converged_s = Some(t);
                out.force_at_convergence = Some(plant.true_force());
            }
            Some(Event::Saturated) => out.saturated = true,
            Some(Event::Timeout | Event::IterationCap) => out.gave_up = true,
            Some(Event::Ceiling) => out.ceiling_hit = true,
            _ => {}
        }
    }
    out.peak_true_force = plant.peak_force;
    Ok(out)
}

/// Runs the paper's bare loop on `case` for `seconds` (it stops at convergence).
pub fn run_paper(case: &Case, settle_samples: u32, seconds: f64) -> Outcome {
    let dt = 1.0 / SENSOR_HZ;
    let mut p = PaperLoop::new(case.target, settle_samples);
    let mut plant = Plant::new(case.model, case.seed);
    let mut out = Outcome::default();
    for i in 0..(seconds * SENSOR_HZ) as usize {
        let reading = plant.step(dt, p.closure());
        if p.on_force(reading) {
            out.converged_after = Some(p.iterations());
            out.converged_s = Some(i as f64 * dt);
            out.force_at_convergence = Some(plant.true_force());
            break;
        }
    }
    out.peak_true_force = plant.peak_force;
    out
}

/// One row of the comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// What ran.
    pub name: String,
    /// Reachable cases it converged on.
    pub converged: usize,
    /// Reachable cases.
    pub reachable: usize,
    /// Iterations to convergence, p50 and p99.
    pub iterations_p50_p99: (u32, u32),
    /// Worst true force above the ceiling (negative: below it).
    pub worst_over_ceiling: f64,
    /// Worst true force above the target's band (`target + eps`).
    pub worst_over_band: f64,
}

/// The comparison of the controller with the bare loop on the same cases.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// Controller and bare loop.
    pub rows: Vec<Row>,
    /// Reachable cases where the bare loop converged and the controller did not.
    pub missed_where_paper_converged: Vec<usize>,
    /// Unreachable cases the controller ended without reporting saturation or giving up.
    pub unreachable_unreported: Vec<usize>,
    /// Unreachable cases.
    pub unreachable: usize,
    /// Cases where the controller's true force passed `ceiling + eps`.
    pub over_ceiling: Vec<usize>,
    /// The bare loop's horizon and the controller's, seconds.
    pub horizons_s: (f64, f64),
    /// The controller's run on each case, in the order of the cases.
    pub controller: Vec<Outcome>,
}

fn row(name: &str, outs: &[Outcome], cases: &[Case], cfg: &ControllerConfig) -> Row {
    let mut iters: Vec<u32> = Vec::new();
    let (mut converged, mut reachable) = (0, 0);
    let (mut over_ceiling, mut over_band) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for (o, c) in outs.iter().zip(cases) {
        over_ceiling = over_ceiling.max(o.peak_true_force - cfg.ceiling);
        if c.reachable(cfg.eps) {
            reachable += 1;
            over_band = over_band.max(o.peak_true_force - (c.target + cfg.eps));
            if let Some(n) = o.converged_after {
                converged += 1;
                iters.push(n);
            }
        }
    }
    iters.sort_unstable();
    let q = |p: f64| {
        iters
            .get(((iters.len().max(1) - 1) as f64 * p).round() as usize)
            .copied()
            .unwrap_or(0)
    };
    Row {
        name: name.into(),
        converged,
        reachable,
        iterations_p50_p99: (q(0.5), q(0.99)),
        worst_over_ceiling: over_ceiling,
        worst_over_band: over_band,
    }
}

/// Runs both on every case. The bare loop gets `paper_s` seconds (it has no timeout of its
/// own), the controller `controller_s` (its timeout ends it earlier).
pub fn compare(
    cfg: ControllerConfig,
    cases: &[Case],
    paper_s: f64,
    controller_s: f64,
) -> Result<Report, ControlError> {
    let ours = cases
        .iter()
        .map(|c| run_controller(cfg, c, controller_s))
        .collect::<Result<Vec<_>, _>>()?;
    let paper: Vec<Outcome> = cases
        .iter()
        .map(|c| run_paper(c, cfg.settle_samples, paper_s))
        .collect();
    let mut report = Report {
        rows: vec![
            row("feelforce controller", &ours, cases, &cfg),
            row("paper's bare loop", &paper, cases, &cfg),
        ],
        missed_where_paper_converged: Vec::new(),
        unreachable_unreported: Vec::new(),
        unreachable: 0,
        over_ceiling: Vec::new(),
        horizons_s: (paper_s, controller_s),
        controller: Vec::new(),
    };
    for (i, c) in cases.iter().enumerate() {
        let (o, p) = (&ours[i], &paper[i]);
        if o.peak_true_force > cfg.ceiling + cfg.eps {
            report.over_ceiling.push(i);
        }
        if c.reachable(cfg.eps) {
            if p.converged_after.is_some() && o.converged_after.is_none() {
                report.missed_where_paper_converged.push(i);
            }
        } else {
            report.unreachable += 1;
            if o.converged_after.is_none() && !(o.saturated || o.gave_up) {
                report.unreachable_unreported.push(i);
            }
        }
    }
    report.controller = ours;
    Ok(report)
}

impl Report {
    /// A markdown table.
    pub fn table(&self) -> String {
        let mut s = String::from(
            "| loop | converged (reachable targets) | iterations p50 / p99 | worst true force over the ceiling | worst true force over target + eps |\n|---|---|---|---|---|\n",
        );
        for r in &self.rows {
            s.push_str(&format!(
                "| {} | {}/{} ({:.1}%) | {} / {} | {:+.1} | {:+.1} |\n",
                r.name,
                r.converged,
                r.reachable,
                100.0 * r.converged as f64 / r.reachable.max(1) as f64,
                r.iterations_p50_p99.0,
                r.iterations_p50_p99.1,
                r.worst_over_ceiling,
                r.worst_over_band,
            ));
        }
        s.push_str(&format!(
            "\nReachable cases where the bare loop converged (in {:.0} s) and the controller did not (in {:.0} s): {}. \
             Cases where the controller's true force passed ceiling + eps: {}. \
             Unreachable targets: {}, ended without a saturation, timeout or cap report: {}.\n",
            self.horizons_s.0,
            self.horizons_s.1,
            self.missed_where_paper_converged.len(),
            self.over_ceiling.len(),
            self.unreachable,
            self.unreachable_unreported.len(),
        ));
        s
    }
}
