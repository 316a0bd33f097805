//! # feelforce-control: the force-feedback gripper controller, with limits
//!
//! The paper's inference-time controller (Algorithm "ForceFeedbackGripperControl"): when the
//! policy says *closed*, repeat `g <- g + kp (F_hat - F) + kd d(F_hat - F)/dt`, send `g`, read
//! `F`, until `|F_hat - F| <= eps` (paper: kp = 0.001, eps = 5 sensor units). `g` is the gripper
//! closure in [0, 1] (0 = open, 1 = closed), so the commanded opening is `(1 - g) * max_width`.
//!
//! What the authors' loop lacks and a real tool needs, all configurable ([`ControllerConfig`]):
//! each iteration waits `settle_samples` sensor readings and uses the mean of the later half (the
//! Franka Hand is slow, readings lag the command); the closure changes by at most
//! `max_step` per iteration; an iteration cap and a timeout end a closing episode
//! ([`Event::IterationCap`], [`Event::Timeout`]: the closure is then held, never increased);
//! a hard force ceiling is checked on *every* reading: above it the controller stops closing
//! and backs off by `backoff` ([`Event::Ceiling`]); a target above the ceiling is clamped below
//! it; non-finite readings are ignored and counted. When the policy says *open*, the gripper
//! opens at once ([`Event::Opened`]).
#![warn(missing_docs)]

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
}

/// Controller settings (paper defaults where the paper gives them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerConfig {
    /// Proportional gain, closure per force unit (paper 0.001).
    pub kp: f64,
    /// Derivative gain, closure per (force unit / s) (paper: called PD, code is P only: 0).
    pub kd: f64,
    /// Converged when `|F_hat - F| <= eps` (paper 5 sensor units).
    pub eps: f64,
    /// Hard ceiling on the measured force.
    pub ceiling: f64,
    /// Closure removed when the ceiling is hit.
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
            self.kp,
            self.kd,
            self.eps,
            self.ceiling,
            self.backoff,
            self.max_step,
            self.timeout_s,
            self.min_closure,
            self.max_closure,
        ];
        if finite.iter().any(|v| !v.is_finite()) {
            return bad("*", "all values must be finite");
        }
        if self.kp <= 0.0 || self.kd < 0.0 {
            return bad("kp", "kp must be > 0 and kd >= 0");
        }
        if self.eps <= 0.0 || self.ceiling <= self.eps {
            return bad("ceiling", "need 0 < eps < ceiling");
        }
        if !(0.0..=1.0).contains(&self.min_closure)
            || !(self.min_closure..=1.0).contains(&self.max_closure)
        {
            return bad("max_closure", "need 0 <= min_closure <= max_closure <= 1");
        }
        if self.max_step <= 0.0 || self.backoff < 0.0 {
            return bad("max_step", "need max_step > 0 and backoff >= 0");
        }
        if self.settle_samples == 0 || self.max_iterations == 0 || self.timeout_s <= 0.0 {
            return bad(
                "settle_samples",
                "settle_samples, max_iterations and timeout_s must be > 0",
            );
        }
        Ok(())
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
    /// The measured force exceeded the ceiling; backed off.
    Ceiling,
    /// The closure hit its limit with the force still short of the target (once per episode).
    Saturated,
    /// The gripper was opened.
    Opened,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Open,
    Closing {
        started_s: f64,
        iteration: u32,
        samples: u32,
        sum: f64,
        count: u32,
        last_err: Option<(f64, f64)>,
    },
    Holding,
    Stopped,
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
        })
    }

    /// The current closure command.
    pub fn closure(&self) -> f64 {
        self.closure
    }

    /// The force target in use (after clamping below the ceiling).
    pub fn target(&self) -> f64 {
        self.target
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
            Mode::Holding | Mode::Stopped if retarget => self.start(t_s, target),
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
            samples: 0,
            sum: 0.0,
            count: 0,
            last_err: None,
        };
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
            Mode::Holding => {
                // Re-regulate if the force drifts well away from the target (object slips).
                if (self.target - force).abs() > 3.0 * c.eps {
                    self.start(t_s, self.target);
                }
                Step::default()
            }
            Mode::Open | Mode::Stopped => Step::default(),
            Mode::Closing {
                started_s,
                iteration,
                samples,
                sum,
                count,
                last_err,
            } => {
                if t_s - *started_s > c.timeout_s {
                    self.mode = Mode::Stopped;
                    return Step {
                        closure: None,
                        event: Some(Event::Timeout),
                    };
                }
                *samples += 1;
                if *samples > c.settle_samples / 2 {
                    *sum += force;
                    *count += 1;
                }
                if *samples < c.settle_samples {
                    return Step::default();
                }
                let f = *sum / f64::from((*count).max(1));
                let err = self.target - f;
                *samples = 0;
                *sum = 0.0;
                *count = 0;
                if err.abs() <= c.eps {
                    self.mode = Mode::Holding;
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
                let delta = (c.kp * err + c.kd * derr).clamp(-c.max_step, c.max_step);
                let want = self.closure + delta;
                let next = want.clamp(c.min_closure, c.max_closure);
                // Reported once, when the closure first reaches its limit short of the target.
                let saturated = next != want
                    && err > 0.0
                    && next >= c.max_closure
                    && self.closure < c.max_closure;
                self.closure = next;
                Step {
                    closure: Some(next),
                    event: saturated.then_some(Event::Saturated),
                }
            }
        }
    }
}
