//! # feelforce-control: the force-feedback gripper controller, with limits
//!
//! The paper's inference-time controller (Algorithm "ForceFeedbackGripperControl"): when the
//! policy says *closed*, repeat `g <- g + k (F_hat - F)`, send `g`, read `F`, until
//! `|F_hat - F| <= eps` (paper: k = 0.001, eps = 5 sensor units), with `g` the authors' gripper
//! command, -1 open .. +1 closed. This crate's state is the *closure* `c = (g + 1) / 2` in
//! [0, 1] (0 = open, 1 = closed; the commanded opening is `(1 - c) * max_width`), so the
//! paper's step is applied as `c <- c + (kp / 2) (F_hat - F)`: [`ControllerConfig::kp`] is in
//! the authors' units and means what their 0.001 meant ([`Controller::command`] gives `g`).
//!
//! The bare loop converges only while `k * K < 2` (K the contact stiffness in force units per
//! command unit) and can push the force past any ceiling by one step's worth. This controller
//! adds, all configurable ([`ControllerConfig`]):
//! - **settling**: each iteration waits `settle_samples` sensor readings and uses the mean of the
//!   later half (the Franka Hand is slow, readings lag the command), longer while that half
//!   still drifts; the readings' spread gives the noise level. A window within eps right after a
//!   step is confirmed by one more with the closure unchanged before [`Event::Converged`] (a
//!   force still rising is not taken for the target);
//! - **stiffness-aware steps**: from its own steps and settled readings in contact, the
//!   controller fits the contact stiffness `dF/dc` (least squares over its latest points in
//!   contact) with an upper bound (the fit plus two standard errors from the readings' noise).
//!   Until the first contact it closes by the paper's step (`k F_hat`: the first touch grows
//!   with the target), at most the free step, the largest that keeps the first touch of the
//!   stiffest object expected ([`ControllerConfig::max_stiffness`]) below the ceiling; in contact it steps to the target by the fit (a Newton step: a few iterations on
//!   soft objects, limited by `max_step`, one or two on stiff ones), limited so that the force
//!   predicted with the upper bound stays inside the target's band (`F_hat + eps / 2`) and
//!   below `ceiling - eps` less three standard deviations of the readings (before the fit
//!   exists the bound is `max_stiffness`: the paper's step, no larger than that allows). Opening after too much force uses the fit,
//!   or the least opening the bound allows; after losing contact it returns to where the fit
//!   puts the target, or halfway to the last contact;
//! - **a bounded rate**: the closure changes by at most `max_step` per iteration;
//! - **an iteration cap and a timeout** end a closing episode ([`Event::IterationCap`],
//!   [`Event::Timeout`]: the closure is then held, never increased);
//! - **a hard force ceiling on every reading** as a backstop to the prediction: above it the
//!   controller stops closing and backs off by `backoff` ([`Event::Ceiling`]); a target above
//!   the ceiling is clamped below it; non-finite readings are ignored and counted.
//!
//! - **regulation while holding**: after [`Event::Converged`] each settled window outside the
//!   band gets one step toward the target (as the authors' code steps at every iteration while
//!   the policy says closed), so a push or a pull on the held object is answered; contact lost
//!   altogether starts a new closing episode, bounded like the first.
//!
//! When the policy says *open*, the gripper opens at once ([`Event::Opened`]) and the stiffness
//! estimate is forgotten (the next grasp may hold another object).
#![warn(missing_docs)]

pub mod bench;
pub mod model;
pub mod safety;

/// Errors of the controller.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum ControlError {
    /// A setting is out of range.
    #[error("force controller setting `{name}`: {why}")]
    Config {
        /// The setting.
        name: &'static str,
        /// What is allowed.
        why: String,
    },
    /// A setting of the node that runs the controller is out of range; the message names its
    /// variable, the value given and the allowed range.
    #[error("{0}")]
    Setting(String),
}

/// Controller settings (paper defaults where the paper gives them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerConfig {
    /// Proportional gain in the authors' units: gripper command (-1 open .. +1 closed) per
    /// force unit (paper 0.001). The closure (0-1) moves by `kp / 2` per force unit.
    pub kp: f64,
    /// Derivative gain, command per (force unit / s) (paper: called PD, code is P only: 0).
    pub kd: f64,
    /// Converged when `|F_hat - F| <= eps` (paper 5 sensor units).
    pub eps: f64,
    /// Hard ceiling on the force: steps are limited so the predicted force stays below
    /// `ceiling - eps`; a reading above it backs off.
    pub ceiling: f64,
    /// Closure removed when a reading passes the ceiling.
    pub backoff: f64,
    /// Largest closure change per iteration.
    pub max_step: f64,
    /// Sensor readings per iteration (the later half is averaged).
    pub settle_samples: u32,
    /// Iterations per closing episode before giving up.
    pub max_iterations: u32,
    /// Seconds per closing episode before giving up.
    pub timeout_s: f64,
    /// Closure limits.
    pub min_closure: f64,
    /// Closure limits.
    pub max_closure: f64,
    /// The stiffest contact expected, force units per unit of closure (a whole stroke): the
    /// closing step before contact is at most `(ceiling - eps) / max_stiffness`, and until the
    /// controller has measured the object's stiffness it assumes this one. The default,
    /// 15 000 (188 000 units per metre on the Franka Hand's 0.08 m stroke), is about twice the
    /// hard plastic cap of the benchmark ([`bench`]): the margin covers fingers that lag the
    /// command by up to half an iteration at the first touch.
    pub max_stiffness: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            kp: 0.001,
            kd: 0.0,
            eps: 5.0,
            ceiling: 250.0,
            backoff: 0.05,
            max_step: 0.02,
            settle_samples: 10,
            max_iterations: 300,
            timeout_s: 8.0,
            min_closure: 0.0,
            max_closure: 1.0,
            max_stiffness: 15_000.0,
        }
    }
}

impl ControllerConfig {
    /// Check the settings.
    pub fn validate(&self) -> Result<(), ControlError> {
        let bad = |name, why: &str| {
            Err(ControlError::Config {
                name,
                why: why.into(),
            })
        };
        let finite = [
            ("kp", self.kp),
            ("kd", self.kd),
            ("eps", self.eps),
            ("ceiling", self.ceiling),
            ("backoff", self.backoff),
            ("max_step", self.max_step),
            ("timeout_s", self.timeout_s),
            ("min_closure", self.min_closure),
            ("max_closure", self.max_closure),
            ("max_stiffness", self.max_stiffness),
        ];
        if let Some((name, _)) = finite.iter().find(|(_, v)| !v.is_finite()) {
            return bad(name, "must be a finite number");
        }
        if self.kp <= 0.0 || self.kd < 0.0 {
            return bad("kp", "kp must be > 0 and kd >= 0");
        }
        if self.eps <= 0.0 || self.ceiling <= 3.0 * self.eps {
            return bad("ceiling", "need 0 < eps and ceiling > 3 eps");
        }
        if !(0.0..=1.0).contains(&self.min_closure)
            || !(self.min_closure..=1.0).contains(&self.max_closure)
        {
            return bad("max_closure", "need 0 <= min_closure <= max_closure <= 1");
        }
        if self.max_step <= 0.0 || self.backoff < 0.0 {
            return bad("max_step", "need max_step > 0 and backoff >= 0");
        }
        if self.max_stiffness <= 0.0 {
            return bad(
                "max_stiffness",
                "must be > 0 (force units per unit of closure)",
            );
        }
        if self.settle_samples == 0 || self.max_iterations == 0 || self.timeout_s <= 0.0 {
            return bad(
                "settle_samples",
                "settle_samples, max_iterations and timeout_s must be > 0",
            );
        }
        Ok(())
    }

    /// The closing step before contact: at most `max_step`, and small enough that the stiffest
    /// expected object cannot pass `ceiling - eps` at first touch.
    pub fn free_step(&self) -> f64 {
        self.max_step
            .min((self.ceiling - self.eps) / self.max_stiffness)
    }
}

/// What the controller reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// `|F_hat - F| <= eps`.
    Converged,
    /// The episode ran out of time; closure held.
    Timeout,
    /// The episode ran out of iterations; closure held.
    IterationCap,
    /// A reading exceeded the ceiling; backed off.
    Ceiling,
    /// The closure hit its limit with the force still short of the target (once per episode).
    Saturated,
    /// The gripper was opened.
    Opened,
}

/// Readings of one iteration. After `settle_samples` readings the later half is averaged, as
/// long as the force has stopped moving: while the later half's two quarters differ by more
/// than their noise (the fingers still travelling, a lagging sensor), the window slides on, up
/// to four times its length.
#[derive(Debug, Clone, PartialEq, Default)]
struct Window {
    readings: Vec<f64>,
}

/// Mean and standard error of the mean. The spread comes from successive differences (von
/// Neumann's estimator), so a force still drifting does not pass for noise.
fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len().max(1) as f64;
    let mean = x.iter().sum::<f64>() / n;
    if x.len() < 2 {
        return (mean, 0.0);
    }
    let var = x.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum::<f64>() / (2.0 * (n - 1.0));
    (mean, (var / n).sqrt())
}

impl Window {
    /// Adds a reading; returns the settled measurement when the window is done.
    fn push(&mut self, settle_samples: u32, force: f64, eps: f64) -> Option<Measured> {
        self.readings.push(force);
        let n = self.readings.len();
        let settle = settle_samples as usize;
        if n < settle {
            return None;
        }
        let late = &self.readings[n - (settle - settle / 2)..];
        let h = late.len() / 2;
        let done = if h >= 1 && n < 4 * settle {
            let (a, sa) = mean_se(&late[..h]);
            let (b, sb) = mean_se(&late[h..]);
            (b - a).abs() <= 2.0 * sa.hypot(sb) + 0.5 * eps
        } else {
            true
        };
        if !done {
            return None;
        }
        let (mean, se) = mean_se(late);
        let sd = se * (late.len() as f64).sqrt();
        self.readings.clear();
        Some(Measured {
            force: mean,
            // at least a tenth of eps: readings without noise still leave the quantisation
            se: se.max(0.1 * eps),
            sd,
        })
    }
}

/// One settled measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Measured {
    force: f64,
    /// Standard error of the mean.
    se: f64,
    /// Standard deviation of one reading.
    sd: f64,
}

#[derive(Debug, Clone, PartialEq)]
enum Mode {
    Open,
    Closing {
        started_s: f64,
        iteration: u32,
        window: Window,
        last_err: Option<(f64, f64)>,
        /// The closure did not change since the window before this one (the force has had a
        /// whole window to settle): a window within eps then converges.
        settled: bool,
    },
    Holding {
        window: Window,
    },
    Stopped,
}

/// A settled point of the contact law: the closure in effect and the force it gave.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Point {
    closure: f64,
    force: f64,
    se: f64,
    sd: f64,
}

/// Contact points kept for the stiffness fit (the latest; older ones may lie on another part
/// of a non-linear contact law).
const FIT_POINTS: usize = 5;

/// What the controller knows of the object between its fingers (reset when it opens).
#[derive(Debug, Clone, PartialEq)]
struct Contact {
    /// Whether the last settled point was in contact.
    touching: bool,
    /// The latest settled points in contact.
    points: Vec<Point>,
    /// Fitted stiffness, force units per unit of closure, when the fit determines it.
    k_est: Option<f64>,
    /// An upper bound on the stiffness (the fit plus two standard errors, or the prior).
    k_hi: f64,
    prior: f64,
    /// The standard deviation of single readings of the latest windows of this grasp.
    sds: Vec<f64>,
    /// The latest point in contact (kept when contact is lost: the object is not farther).
    last_touch: Option<Point>,
}

/// Windows whose reading noise is kept (their median is the noise level: a window that caught
/// the force rising does not pass for noise).
const NOISE_WINDOWS: usize = 9;

impl Contact {
    /// The noise of single readings: the median over the latest windows.
    fn reading_sd(&self) -> f64 {
        let mut v = self.sds.clone();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    }

    fn new(prior: f64) -> Self {
        Self {
            touching: false,
            points: Vec::new(),
            k_est: None,
            k_hi: prior,
            prior,
            sds: Vec::new(),
            last_touch: None,
        }
    }

    /// Learns from a new settled point: a least-squares line through the latest contact
    /// points, its slope's standard error from the readings' noise.
    fn update(&mut self, p: Point, eps: f64) {
        if self.sds.len() == NOISE_WINDOWS {
            self.sds.remove(0);
        }
        self.sds.push(p.sd);
        self.touching = p.force > eps.max(3.0 * p.se);
        if !self.touching {
            // out of contact (or a reading that only looked like contact): the next contact
            // starts a new fit; what was learnt of the stiffness still holds
            self.points.clear();
            self.k_hi = self.prior;
            return;
        }
        self.last_touch = Some(p);
        if self.points.len() == FIT_POINTS {
            self.points.remove(0);
        }
        self.points.push(p);
        let n = self.points.len() as f64;
        let cm = self.points.iter().map(|q| q.closure).sum::<f64>() / n;
        let fm = self.points.iter().map(|q| q.force).sum::<f64>() / n;
        let scc: f64 = self.points.iter().map(|q| (q.closure - cm).powi(2)).sum();
        if self.points.len() < 2 || scc < 1e-12 {
            return;
        }
        let scf: f64 = self
            .points
            .iter()
            .map(|q| (q.closure - cm) * (q.force - fm))
            .sum();
        let slope = scf / scc;
        // var(slope) = sum((c - cm)^2 se^2) / scc^2
        let var: f64 = self
            .points
            .iter()
            .map(|q| (q.closure - cm).powi(2) * q.se * q.se)
            .sum::<f64>()
            / (scc * scc);
        let se = var.sqrt();
        if slope > 2.0 * se {
            self.k_est = Some(slope);
            self.k_hi = slope + 2.0 * se;
        } else {
            self.k_est = None;
            self.k_hi = self.prior.min(slope.max(0.0) + 2.0 * se);
        }
    }
}

/// The output of one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Step {
    /// New closure command, when it changed.
    pub closure: Option<f64>,
    /// Something to report.
    pub event: Option<Event>,
}

/// The controller state machine; feed it sensor readings ([`Controller::on_force`]) and policy
/// decisions ([`Controller::on_policy`]).
#[derive(Debug, Clone)]
pub struct Controller {
    cfg: ControllerConfig,
    mode: Mode,
    closure: f64,
    target: f64,
    iteration: u32,
    ignored: u64,
    regulated: u64,
    contact: Contact,
}

impl Controller {
    /// A controller, gripper open.
    pub fn new(cfg: ControllerConfig) -> Result<Self, ControlError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            mode: Mode::Open,
            closure: cfg.min_closure,
            target: 0.0,
            iteration: 0,
            ignored: 0,
            regulated: 0,
            contact: Contact::new(cfg.max_stiffness),
        })
    }

    /// The settings.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// The current closure command (0 open .. 1 closed).
    pub fn closure(&self) -> f64 {
        self.closure
    }

    /// The current command in the authors' units (-1 open .. +1 closed).
    pub fn command(&self) -> f64 {
        2.0 * self.closure - 1.0
    }

    /// The force target in use (after clamping below the ceiling).
    pub fn target(&self) -> f64 {
        self.target
    }

    /// The contact stiffness estimated so far in this grasp, force units per unit of closure.
    pub fn stiffness_estimate(&self) -> Option<f64> {
        self.contact.k_est
    }

    /// Iterations of the current (or last) closing episode.
    pub fn iteration(&self) -> u32 {
        self.iteration
    }

    /// Non-finite readings ignored so far.
    pub fn ignored(&self) -> u64 {
        self.ignored
    }

    /// Whether a closing episode is running.
    pub fn is_closing(&self) -> bool {
        matches!(self.mode, Mode::Closing { .. })
    }

    /// The policy's decision at time `t_s`: closed with predicted force `force_hat`, or open.
    pub fn on_policy(&mut self, t_s: f64, closed: bool, force_hat: f64) -> Step {
        if !closed {
            if self.mode == Mode::Open {
                return Step::default();
            }
            self.mode = Mode::Open;
            self.closure = self.cfg.min_closure;
            self.contact = Contact::new(self.cfg.max_stiffness);
            return Step {
                closure: Some(self.closure),
                event: Some(Event::Opened),
            };
        }
        let target = if force_hat.is_finite() {
            force_hat.clamp(0.0, self.cfg.ceiling - 2.0 * self.cfg.eps)
        } else {
            return Step::default();
        };
        let retarget = (target - self.target).abs() > self.cfg.eps;
        match self.mode {
            Mode::Open => self.start(t_s, target),
            Mode::Holding { .. } | Mode::Stopped if retarget => self.start(t_s, target),
            Mode::Closing { .. } => self.target = target,
            _ => {}
        }
        Step::default()
    }

    fn start(&mut self, t_s: f64, target: f64) {
        self.target = target;
        self.iteration = 0;
        self.mode = Mode::Closing {
            started_s: t_s,
            iteration: 0,
            window: Window::default(),
            last_err: None,
            settled: false,
        };
    }

    /// The closure change for one iteration, from the settled force `f` at closure `c`.
    fn step_size(&self, c: f64, f: f64, derr: f64) -> f64 {
        let cfg = &self.cfg;
        let err = self.target - f;
        let contact = self.contact.touching;
        // the paper's step, in closure units
        let paper = 0.5 * (cfg.kp * err + cfg.kd * derr);
        let k_hi = self.contact.k_hi.max(1e-9);
        let step = if !contact {
            if err > 0.0 {
                // closing in free space: the paper's step (k F_hat: the first touch grows with
                // the target, gentle for the small targets of fragile objects), at most the
                // free step (the stiffest expected object stays below the ceiling at first
                // touch) and at least a fifth of it (a small target must not take the whole
                // timeout to reach the object)
                let free = cfg.free_step();
                let step = paper.clamp(0.2 * free, free);
                match self.contact.last_touch {
                    // contact was lost by opening: the object starts before that point; go
                    // to where the fit puts the target, or halfway back
                    Some(t) if t.closure > c => {
                        let to = match self.contact.k_est {
                            Some(k) if t.force > self.target => {
                                t.closure - (t.force - self.target) / k
                            }
                            None if t.force > self.target => 0.5 * (c + t.closure),
                            _ => t.closure,
                        };
                        step.min((to - c).max(0.1 * free))
                    }
                    _ => step,
                }
            } else {
                paper
            }
        } else if err > 0.0 {
            // predicted with the upper bound, the force stays below ceiling - eps, less three
            // standard deviations of the readings (so that noise alone does not trip the
            // ceiling's backstop)
            let top = cfg.ceiling - cfg.eps - 3.0 * self.contact.reading_sd();
            let ceiling = ((top - f) / k_hi).max(0.0);
            match self.contact.k_est {
                // the fitted stiffness: a step to the target, inside the band even if the
                // object were as stiff as the bound
                Some(k) => (err / k).min((err + 0.5 * cfg.eps) / k_hi).min(ceiling),
                // not measured yet: the paper's step, inside the band if the object were as
                // stiff as the bound
                None => paper.min((err + 0.5 * cfg.eps) / k_hi).min(ceiling),
            }
        } else {
            // too much force: open by the fit, or (not measured yet) by the least opening
            // that could be enough
            err / self.contact.k_est.unwrap_or(k_hi)
        };
        step.clamp(-cfg.max_step, cfg.max_step)
    }

    /// Holding: one step toward the target from settled window `m`, if it is outside the
    /// band (eps plus its standard error). Contact lost altogether (the object slipped out)
    /// starts a closing episode instead, bounded by the iteration cap and the timeout.
    fn regulate(&mut self, t_s: f64, m: Measured) -> Step {
        let c = self.cfg;
        let err = self.target - m.force;
        if err.abs() <= c.eps + m.se {
            return Step::default();
        }
        self.contact.update(
            Point {
                closure: self.closure,
                force: m.force,
                se: m.se,
                sd: m.sd,
            },
            c.eps,
        );
        if !self.contact.touching {
            self.start(t_s, self.target);
            return Step::default();
        }
        let next = (self.closure + self.step_size(self.closure, m.force, 0.0))
            .clamp(c.min_closure, c.max_closure);
        if next == self.closure {
            return Step::default();
        }
        self.closure = next;
        self.regulated += 1;
        Step {
            closure: Some(next),
            event: None,
        }
    }

    /// Regulating steps taken while holding, over the controller's life.
    pub fn regulated(&self) -> u64 {
        self.regulated
    }

    /// A fingertip force reading at time `t_s`.
    pub fn on_force(&mut self, t_s: f64, force: f64) -> Step {
        if !force.is_finite() {
            self.ignored += 1;
            return Step::default();
        }
        let c = self.cfg;
        // The ceiling holds in every mode.
        if force > c.ceiling && self.mode != Mode::Open {
            self.closure = (self.closure - c.backoff).max(c.min_closure);
            self.mode = Mode::Stopped;
            return Step {
                closure: Some(self.closure),
                event: Some(Event::Ceiling),
            };
        }
        match &mut self.mode {
            Mode::Holding { window } => {
                // Keeps regulating, as the authors' code does (a step toward the target at every
                // iteration while the policy says closed): a settled window outside the band
                // (a push or a pull on the held object, a slip) gets one step, the arm is not
                // held and no new episode starts.
                let Some(m) = window.push(c.settle_samples, force, c.eps) else {
                    return Step::default();
                };
                self.regulate(t_s, m)
            }
            Mode::Open | Mode::Stopped => Step::default(),
            Mode::Closing {
                started_s,
                iteration,
                window,
                last_err,
                settled,
            } => {
                if t_s - *started_s > c.timeout_s {
                    self.mode = Mode::Stopped;
                    return Step {
                        closure: None,
                        event: Some(Event::Timeout),
                    };
                }
                let Some(m) = window.push(c.settle_samples, force, c.eps) else {
                    return Step::default();
                };
                let err = self.target - m.force;
                let point = Point {
                    closure: self.closure,
                    force: m.force,
                    se: m.se,
                    sd: m.sd,
                };
                if err.abs() <= c.eps && !*settled {
                    // within eps right after a step: hold the closure for one more window, so
                    // that a force still rising (fingers travelling, a lagging sensor) is not
                    // taken for the target
                    *settled = true;
                    return Step::default();
                }
                if err.abs() <= c.eps {
                    self.mode = Mode::Holding {
                        window: Window::default(),
                    };
                    self.contact.update(point, c.eps);
                    return Step {
                        closure: None,
                        event: Some(Event::Converged),
                    };
                }
                *iteration += 1;
                self.iteration = *iteration;
                if *iteration > c.max_iterations {
                    self.mode = Mode::Stopped;
                    return Step {
                        closure: None,
                        event: Some(Event::IterationCap),
                    };
                }
                let derr = match *last_err {
                    Some((t0, e0)) if t_s > t0 => (err - e0) / (t_s - t0),
                    _ => 0.0,
                };
                *last_err = Some((t_s, err));
                self.contact.update(point, c.eps);
                let want = self.closure + self.step_size(self.closure, m.force, derr);
                let next = want.clamp(c.min_closure, c.max_closure);
                // Reported once, when the closure first reaches its limit short of the target.
                let saturated = next != want
                    && err > 0.0
                    && next >= c.max_closure
                    && self.closure < c.max_closure;
                if let Mode::Closing { settled, .. } = &mut self.mode {
                    *settled = next == self.closure;
                }
                self.closure = next;
                Step {
                    closure: Some(next),
                    event: saturated.then_some(Event::Saturated),
                }
            }
        }
    }
}
