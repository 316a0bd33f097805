//! # force-controller: policy decision + fingertip force -> gripper opening
//!
//! Input `policy` (`gripper_command`): `grasp` = close until the fingertip force reaches
//! `force_n` (the predicted force, in the unit of the force stream: raw norm unless
//! glove-source is calibrated); `move`, `stop` or `homing` = open. Input `force` (`force`, the
//! fingertip AnySkin through glove-source): each sample steps [`feelforce_control::Controller`].
//! Output `gripper` (`gripper_command`, `move` to an opening within the gripper's range, at a
//! fixed speed) and `events` (`controller_event`: converged, timeout, iteration_cap, ceiling,
//! saturated, opened; plus a `trace` event per iteration when `trace` is on, for plotting
//! (F_hat, F, g)). Time is the force samples' stamps.
#![warn(missing_docs)]

use clap::Parser;
use feelforce_control::{ControlError, Controller, ControllerConfig, Event};
use feelforce_node::{Ctx, Flow, Message, Node, NodeDef, Port};
use feelforce_schemas::{
    ControllerEvent, ControllerEventKind, ForceSample, ForceUnit, GripperAction, GripperCommand,
    Header,
};

/// Configuration (env `FF_FORCE_*`; defaults from the paper where it gives them).
#[derive(Debug, Clone, Parser)]
#[command(name = "ff-force-controller")]
pub struct Config {
    /// Proportional gain in the authors' units: gripper command (-1 open .. +1 closed) per
    /// force unit (paper 0.001; the closure 0-1 moves by half of it).
    #[arg(long, env = "FF_FORCE_KP", default_value_t = 0.001)]
    pub kp: f64,
    /// Derivative gain, command per (force unit / s) (the authors' code: 0).
    #[arg(long, env = "FF_FORCE_KD", default_value_t = 0.0)]
    pub kd: f64,
    /// Converged within this many force units (paper 5).
    #[arg(long, env = "FF_FORCE_EPS", default_value_t = 5.0)]
    pub eps: f64,
    /// Hard force ceiling: steps keep the predicted force below it; a reading above it stops
    /// closing and backs off.
    #[arg(long, env = "FF_FORCE_CEILING", default_value_t = 250.0)]
    pub ceiling: f64,
    /// Closure removed at the ceiling.
    #[arg(long, env = "FF_FORCE_BACKOFF", default_value_t = 0.05)]
    pub backoff: f64,
    /// Largest closure change per iteration (rate limit).
    #[arg(long, env = "FF_FORCE_MAX_STEP", default_value_t = 0.02)]
    pub max_step: f64,
    /// Force samples per iteration (the later half is averaged).
    #[arg(long, env = "FF_FORCE_SETTLE_SAMPLES", default_value_t = 10)]
    pub settle_samples: u32,
    /// Iterations per closing episode.
    #[arg(long, env = "FF_FORCE_MAX_ITERATIONS", default_value_t = 300)]
    pub max_iterations: u32,
    /// Seconds per closing episode.
    #[arg(long, env = "FF_FORCE_TIMEOUT_S", default_value_t = 8.0)]
    pub timeout_s: f64,
    /// The stiffest contact expected, force units per unit of closure (the whole stroke):
    /// bounds the closing step before contact, and is assumed until the object's stiffness is
    /// measured.
    #[arg(long, env = "FF_FORCE_MAX_STIFFNESS", default_value_t = 15_000.0)]
    pub max_stiffness: f64,
    /// Fully open width, metres (Franka Hand 0.08).
    #[arg(long, env = "FF_FORCE_MAX_WIDTH_M", default_value_t = 0.08)]
    pub max_width_m: f64,
    /// Finger speed of the commands, m/s.
    #[arg(long, env = "FF_FORCE_SPEED_M_S", default_value_t = 0.05)]
    pub speed_m_s: f64,
    /// Emit a `trace` event per iteration.
    #[arg(long, env = "FF_FORCE_TRACE", default_value_t = false, action = clap::ArgAction::Set)]
    pub trace: bool,
    /// While closing, hold the gripper where it is when no force sample came for this long,
    /// s (the runner's clock; a dead or unplugged sensor must not leave it closing).
    #[arg(long, env = "FF_FORCE_STALE_S", default_value_t = 0.2)]
    pub stale_s: f64,
}

impl Config {
    /// Checks every value, before the node starts: an error names the variable, the value
    /// given and the allowed range. (A ceiling too close to eps, `FF_FORCE_EPS=5
    /// FF_FORCE_CEILING=8`, left no room for a target: a clamp with min > max at the first
    /// grasp.)
    pub fn validate(&self) -> Result<(), ControlError> {
        use feelforce_node::check;
        check::above("FF_FORCE_KP", self.kp, 0.0)
            .and(check::at_least("FF_FORCE_KD", self.kd, 0.0))
            .and(check::above("FF_FORCE_EPS", self.eps, 0.0))
            .and(check::above("FF_FORCE_CEILING", self.ceiling, 0.0))
            .and(check::in_range("FF_FORCE_BACKOFF", self.backoff, 0.0, 1.0))
            .and(check::above_up_to(
                "FF_FORCE_MAX_STEP",
                self.max_step,
                0.0,
                1.0,
            ))
            .and(check::int_in_range(
                "FF_FORCE_SETTLE_SAMPLES",
                self.settle_samples,
                1,
                10_000,
            ))
            .and(check::int_in_range(
                "FF_FORCE_MAX_ITERATIONS",
                self.max_iterations,
                1,
                1_000_000,
            ))
            .and(check::seconds("FF_FORCE_TIMEOUT_S", self.timeout_s))
            .and(check::above(
                "FF_FORCE_MAX_STIFFNESS",
                self.max_stiffness,
                0.0,
            ))
            .and(check::above_up_to(
                "FF_FORCE_MAX_WIDTH_M",
                self.max_width_m,
                0.0,
                1.0,
            ))
            .and(check::above_up_to(
                "FF_FORCE_SPEED_M_S",
                self.speed_m_s,
                0.0,
                1.0,
            ))
            .and(check::seconds("FF_FORCE_STALE_S", self.stale_s))
            .map_err(ControlError::Setting)?;
        if self.ceiling <= 3.0 * self.eps {
            return Err(ControlError::Setting(format!(
                "FF_FORCE_CEILING={} is not above 3 x FF_FORCE_EPS={} ({}): the ceiling must leave room for a target band of +-eps below it",
                self.ceiling,
                self.eps,
                3.0 * self.eps
            )));
        }
        Ok(())
    }
}

/// What the node sends.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// To the gripper.
    Gripper(GripperCommand),
    /// To the events output.
    Event(ControllerEvent),
}

/// The node's logic, dora-free.
#[derive(Debug)]
pub struct ForceController {
    cfg: Config,
    ctrl: Controller,
    unit: ForceUnit,
    last_force: f64,
    /// Stamp of the latest force sample: the controller's clock.
    last_force_ns: Option<i64>,
    seq: i64,
    /// When (the runner's clock) the latest force sample, or the decision that started a
    /// closing episode, arrived.
    heard_ns: Option<i64>,
    /// The gripper was held for want of force samples (until the next one).
    starved: bool,
}

impl ForceController {
    /// Build from the configuration.
    pub fn new(cfg: Config) -> Result<Self, ControlError> {
        cfg.validate()?;
        let ctrl = Controller::new(ControllerConfig {
            kp: cfg.kp,
            kd: cfg.kd,
            eps: cfg.eps,
            ceiling: cfg.ceiling,
            backoff: cfg.backoff,
            max_step: cfg.max_step,
            settle_samples: cfg.settle_samples,
            max_iterations: cfg.max_iterations,
            timeout_s: cfg.timeout_s,
            min_closure: 0.0,
            max_closure: 1.0,
            max_stiffness: cfg.max_stiffness,
        })?;
        Ok(Self {
            cfg,
            ctrl,
            unit: ForceUnit::RawNorm,
            last_force: 0.0,
            last_force_ns: None,
            seq: 0,
            heard_ns: None,
            starved: false,
        })
    }

    fn gripper(&mut self, stamp_ns: i64, closure: f64) -> Output {
        self.seq += 1;
        Output::Gripper(GripperCommand {
            header: Header {
                stamp_ns,
                frame_id: "gripper".into(),
                seq: Some(self.seq),
            },
            action: GripperAction::Move,
            width_m: ((1.0 - closure) * self.cfg.max_width_m).clamp(0.0, self.cfg.max_width_m),
            speed_m_s: self.cfg.speed_m_s,
            force_n: 0.0,
            target_force: None,
        })
    }

    fn event(&self, stamp_ns: i64, kind: ControllerEventKind, detail: String) -> Output {
        Output::Event(ControllerEvent {
            header: Header {
                stamp_ns,
                frame_id: "gripper".into(),
                seq: None,
            },
            event: kind,
            target_force: self.ctrl.target(),
            measured_force: self.last_force,
            gripper_width_m: (1.0 - self.ctrl.closure()) * self.cfg.max_width_m,
            iteration: self.ctrl.iteration(),
            force_unit: self.unit,
            detail,
        })
    }

    fn outputs(&mut self, stamp_ns: i64, step: feelforce_control::Step) -> Vec<Output> {
        let mut out = Vec::new();
        if let Some(c) = step.closure {
            out.push(self.gripper(stamp_ns, c));
            if self.cfg.trace {
                out.push(self.event(stamp_ns, ControllerEventKind::Trace, String::new()));
            }
        }
        if let Some(e) = step.event {
            let (kind, detail) = match e {
                Event::Converged => (
                    ControllerEventKind::Converged,
                    "force within eps of the target",
                ),
                Event::Timeout => (
                    ControllerEventKind::Timeout,
                    "closing took longer than FF_FORCE_TIMEOUT_S; holding",
                ),
                Event::IterationCap => (
                    ControllerEventKind::IterationCap,
                    "FF_FORCE_MAX_ITERATIONS reached; holding",
                ),
                Event::Ceiling => (
                    ControllerEventKind::Ceiling,
                    "force above FF_FORCE_CEILING; backed off",
                ),
                Event::Saturated => (
                    ControllerEventKind::Saturated,
                    "fully closed and still short of the target",
                ),
                Event::Opened => (ControllerEventKind::Opened, "policy says open"),
            };
            out.push(self.event(stamp_ns, kind, detail.into()));
        }
        out
    }

    /// A policy decision arriving at `now_ns`. The controller keeps one clock, the force
    /// samples' stamps (its timeout counts in them): a decision is placed at the latest
    /// sample's stamp, and at `now_ns` only before the first sample.
    ///
    /// Only FTF's decisions are the controller's: `grasp` with a `target_force` closes until
    /// the fingertip reads it. Every other command (FTF's open `move`, a baseline's `grasp`
    /// with its force in newtons, a continuous `move`) goes on to the gripper unchanged, and
    /// ends a closing episode (`opened`).
    pub fn on_policy(&mut self, cmd: &GripperCommand, now_ns: i64) -> Vec<Output> {
        let t_ns = self.last_force_ns.unwrap_or(now_ns);
        let was_closing = self.ctrl.is_closing();
        let mut out = match (cmd.action, cmd.target_force) {
            (GripperAction::Grasp, Some(target)) => {
                let step = self.ctrl.on_policy(t_ns as f64 * 1e-9, true, target);
                self.outputs(t_ns, step)
            }
            _ => {
                let step = self.ctrl.on_policy(t_ns as f64 * 1e-9, false, 0.0);
                let mut out = vec![Output::Gripper(cmd.clone())];
                // the controller's own opening is replaced by the command itself
                out.extend(
                    self.outputs(t_ns, step)
                        .into_iter()
                        .filter(|o| matches!(o, Output::Event(_))),
                );
                out
            }
        };
        if !was_closing && self.ctrl.is_closing() {
            out.insert(
                0,
                self.event(
                    t_ns,
                    ControllerEventKind::Closing,
                    "closing to the policy's force target; the arm holds".into(),
                ),
            );
        }
        out
    }

    /// A fingertip force sample.
    pub fn on_force(&mut self, f: &ForceSample) -> Vec<Output> {
        self.unit = f.unit;
        if f.force.is_finite() {
            self.last_force = f.force;
        }
        self.last_force_ns = Some(f.header.stamp_ns);
        let step = self.ctrl.on_force(f.header.stamp_ns as f64 * 1e-9, f.force);
        self.outputs(f.header.stamp_ns, step)
    }

    /// The underlying controller.
    pub fn controller(&self) -> &Controller {
        &self.ctrl
    }
}

impl ForceController {
    /// The freshness check at `now_ns` of the runner's clock: while closing with no force
    /// sample for FF_FORCE_STALE_S, a `stop` (the gripper holds where it is) and a `fault`
    /// event, once per silence; the next sample resumes the episode.
    pub fn check_fresh(&mut self, now_ns: i64) -> Vec<Output> {
        let Some(heard) = self.heard_ns else {
            return Vec::new();
        };
        let silent_s = now_ns.saturating_sub(heard) as f64 * 1e-9;
        if !self.ctrl.is_closing() || self.starved || silent_s <= self.cfg.stale_s {
            return Vec::new();
        }
        self.starved = true;
        self.seq += 1;
        let stamp = self.last_force_ns.unwrap_or(now_ns);
        vec![
            Output::Gripper(GripperCommand {
                header: Header {
                    stamp_ns: stamp,
                    frame_id: "gripper".into(),
                    seq: Some(self.seq),
                },
                action: GripperAction::Stop,
                width_m: 0.0,
                speed_m_s: 0.0,
                force_n: 0.0,
                target_force: None,
            }),
            self.event(
                stamp,
                ControllerEventKind::Fault,
                format!(
                    "no force sample for {silent_s:.3} s while closing (FF_FORCE_STALE_S = {} s): gripper held; is the fingertip sensor connected?",
                    self.cfg.stale_s
                ),
            ),
        ]
    }

    fn emit(&self, ctx: &mut Ctx, out: Vec<Output>) -> feelforce_node::Result<()> {
        for o in out {
            match o {
                Output::Gripper(g) => ctx.send("gripper", &g)?,
                Output::Event(e) => {
                    if e.event != ControllerEventKind::Trace {
                        tracing::info!(
                            event = e.event.as_str(),
                            target = e.target_force,
                            force = e.measured_force,
                            width_m = e.gripper_width_m,
                            "force controller"
                        );
                    }
                    ctx.send("events", &e)?;
                }
            }
        }
        Ok(())
    }
}

impl Node for ForceController {
    fn on_input(
        &mut self,
        ctx: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        let now = ctx.now_ns();
        let mut out = match input {
            "policy" => {
                let cmd: GripperCommand = msg.decode(input)?;
                let was_closing = self.ctrl.is_closing();
                let out = self.on_policy(&cmd, now);
                if !was_closing && self.ctrl.is_closing() {
                    // a new episode: its silence counts from here
                    self.heard_ns = Some(self.heard_ns.map_or(now, |h| h.max(now)));
                }
                out
            }
            _ => {
                let f: ForceSample = msg.decode(input)?;
                self.heard_ns = Some(now);
                self.starved = false;
                self.on_force(&f)
            }
        };
        out.extend(self.check_fresh(now));
        self.emit(ctx, out)?;
        Ok(Flow::Continue)
    }

    fn on_idle(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<Flow> {
        let out = self.check_fresh(ctx.now_ns());
        self.emit(ctx, out)?;
        Ok(Flow::Continue)
    }

    fn idle_ms(&self) -> Option<u64> {
        // a few checks per allowed silence
        Some(((self.cfg.stale_s * 1e3 / 4.0) as u64).clamp(5, 1000))
    }
}

impl NodeDef for ForceController {
    type Config = Config;
    const NAME: &'static str = "ff-force-controller";
    const ABOUT: &'static str = "closes the gripper until the fingertip AnySkin reads the policy's predicted force, within hard limits; passes every other gripper command on";

    fn inputs() -> Vec<Port> {
        vec![
            Port::of::<GripperCommand>("policy", "the policy's gripper decisions"),
            Port::of::<ForceSample>("force", "the fingertip force (the controller's clock)"),
        ]
    }
    fn outputs() -> Vec<Port> {
        vec![
            Port::of::<GripperCommand>("gripper", "commands to the gripper (through the arm sink)"),
            Port::of::<ControllerEvent>(
                "events",
                "closing, converged, timeout, iteration_cap, ceiling, saturated, opened, trace",
            ),
        ]
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        ForceController::new(cfg).map_err(|e| feelforce_node::NodeError::config(Self::NAME, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use feelforce_control::model::{GripperModel, Plant};

    fn cfg() -> Config {
        Config::parse_from(["ff-force-controller"])
    }

    /// The policy's grasp decision with predicted force `target`.
    fn grasp_command(target: f64) -> GripperCommand {
        GripperCommand {
            header: Header {
                stamp_ns: 0,
                frame_id: "policy".into(),
                seq: None,
            },
            action: GripperAction::Grasp,
            width_m: 0.0,
            speed_m_s: 0.05,
            force_n: 0.0,
            target_force: Some(target),
        }
    }

    #[test]
    fn closes_on_grasp_converges_on_the_model_and_opens_on_move() {
        let mut node = ForceController::new(cfg()).unwrap();
        let mut plant = Plant::new(GripperModel::default(), 9);
        let grasp = grasp_command(60.0);
        // the episode starts: the arm is told to hold
        let start = node.on_policy(&grasp, 0);
        assert!(
            matches!(&start[..], [Output::Event(e)] if e.event == ControllerEventKind::Closing),
            "{start:?}"
        );
        let mut width = 0.08;
        let mut events = Vec::new();
        for i in 0..1200 {
            let t = i * 5_000_000;
            let reading = plant.step(0.005, 1.0 - width / 0.08);
            let f = ForceSample {
                header: Header {
                    stamp_ns: t,
                    frame_id: "robot_finger".into(),
                    seq: None,
                },
                force: reading,
                unit: ForceUnit::RawNorm,
            };
            for o in node.on_force(&f) {
                match o {
                    Output::Gripper(g) => {
                        assert!((0.0..=0.08).contains(&g.width_m));
                        width = g.width_m;
                    }
                    Output::Event(e) => events.push(e.event),
                }
            }
        }
        assert!(
            events.contains(&ControllerEventKind::Converged),
            "{events:?}"
        );
        assert!((plant.true_force() - 60.0).abs() < 10.0);
        let open = GripperCommand {
            action: GripperAction::Move,
            width_m: 0.08,
            target_force: None,
            ..grasp
        };
        let out = node.on_policy(&open, 6_000_000_000);
        assert!(
            matches!(&out[0], Output::Gripper(g) if *g == open),
            "{out:?}"
        );
        assert!(matches!(&out[1], Output::Event(e) if e.event == ControllerEventKind::Opened));
    }

    /// The baselines' commands are not the controller's: a binary grasp in newtons and a
    /// continuous opening reach the gripper exactly as the policy sent them.
    #[test]
    fn baseline_commands_pass_unchanged() {
        let mut node = ForceController::new(cfg()).unwrap();
        let binary = GripperCommand {
            force_n: 70.0,
            target_force: None,
            ..grasp_command(0.0)
        };
        let continuous = GripperCommand {
            action: GripperAction::Move,
            width_m: 0.031,
            target_force: None,
            ..grasp_command(0.0)
        };
        for cmd in [binary, continuous] {
            let out = node.on_policy(&cmd, 0);
            assert!(
                matches!(&out[..], [Output::Gripper(g)] if *g == cmd),
                "{out:?}"
            );
            assert!(!node.controller().is_closing());
        }
    }

    /// Force stamps from one clock (a simulator's, from 0), decisions from another (the host's,
    /// ~10^3 s): the closing episode times out after FF_FORCE_TIMEOUT_S of force-sample time.
    #[test]
    fn the_timeout_counts_in_the_force_samples_clock() {
        let mut c = cfg();
        c.timeout_s = 1.0;
        let mut node = ForceController::new(c).unwrap();
        let sample = |t_ns: i64| ForceSample {
            header: Header {
                stamp_ns: t_ns,
                frame_id: "robot_finger".into(),
                seq: None,
            },
            force: 0.0,
            unit: ForceUnit::RawNorm,
        };
        node.on_force(&sample(0));
        let grasp = grasp_command(60.0);
        node.on_policy(&grasp, 1_000_000_000_000);
        let mut timed_out_at = None;
        for i in 1..400 {
            let t = i * 5_000_000;
            let out = node.on_force(&sample(t));
            if out
                .iter()
                .any(|o| matches!(o, Output::Event(e) if e.event == ControllerEventKind::Timeout))
            {
                timed_out_at = Some(t);
                break;
            }
        }
        let t = timed_out_at.expect("a timeout (no object: the force stays 0)");
        assert!(
            (1_000_000_000..1_100_000_000).contains(&t),
            "timed out at {t} ns"
        );
    }

    #[test]
    fn bad_settings_are_refused() {
        let mut c = cfg();
        c.max_width_m = 0.0;
        assert!(ForceController::new(c).is_err());
        let mut c = cfg();
        c.ceiling = 1.0;
        assert!(ForceController::new(c).is_err());
        // a ceiling too close to eps left no room for a target (a clamp with min > max at the
        // first grasp): refused at start, naming both variables
        let c = Config::parse_from(["ff-force-controller", "--eps", "5", "--ceiling", "8"]);
        let e = ForceController::new(c).unwrap_err().to_string();
        assert!(
            e.contains("FF_FORCE_CEILING=8") && e.contains("FF_FORCE_EPS=5"),
            "{e}"
        );
    }

    /// Each value that would panic later (a clamp with min > max, a Duration of NaN) or never
    /// act (a NaN threshold) is refused at start by [`Config::validate`], naming its variable.
    #[test]
    fn every_setting_out_of_range_is_an_error_naming_its_variable() {
        for (flag, value, var) in [
            ("--kp", "0", "FF_FORCE_KP"),
            ("--kp", "nan", "FF_FORCE_KP"),
            ("--kd", "-1", "FF_FORCE_KD"),
            ("--eps", "nan", "FF_FORCE_EPS"),
            ("--eps", "0", "FF_FORCE_EPS"),
            ("--ceiling", "inf", "FF_FORCE_CEILING"),
            ("--backoff", "2", "FF_FORCE_BACKOFF"),
            ("--max-step", "0", "FF_FORCE_MAX_STEP"),
            ("--settle-samples", "0", "FF_FORCE_SETTLE_SAMPLES"),
            ("--max-iterations", "0", "FF_FORCE_MAX_ITERATIONS"),
            ("--timeout-s", "nan", "FF_FORCE_TIMEOUT_S"),
            ("--timeout-s", "1e300", "FF_FORCE_TIMEOUT_S"),
            ("--max-stiffness", "0", "FF_FORCE_MAX_STIFFNESS"),
            ("--max-width-m", "-0.08", "FF_FORCE_MAX_WIDTH_M"),
            ("--speed-m-s", "nan", "FF_FORCE_SPEED_M_S"),
            ("--stale-s", "0", "FF_FORCE_STALE_S"),
        ] {
            let c = Config::parse_from(["ff-force-controller", &format!("{flag}={value}")]);
            let e = c.validate().unwrap_err().to_string();
            assert!(e.starts_with(var), "{flag} {value}: {e}");
            assert!(ForceController::new(c).is_err());
        }
        assert!(cfg().validate().is_ok());
    }

    /// Through the node's inputs: force samples stop while closing (an unplugged sensor):
    /// within FF_FORCE_STALE_S of the runner's clock the gripper is held (`stop`) and a
    /// `fault` event says why, once; a sample again resumes the closing; not closing, a
    /// silence is nothing.
    #[test]
    fn a_silent_sensor_holds_the_gripper() {
        use feelforce_node::{Ctx, Message};
        use feelforce_schemas::ArrowMessage;
        let mut node = ForceController::new(cfg()).unwrap();
        let sample = |t_ns: i64| {
            Message::encode(
                "force",
                &ForceSample {
                    header: Header::new(t_ns, "robot_finger"),
                    force: 0.0,
                    unit: ForceUnit::RawNorm,
                },
                0,
            )
            .unwrap()
        };
        let sent = |ctx: &mut Ctx| -> Vec<(String, Message)> {
            ctx.take()
                .into_iter()
                .map(|(id, m)| (id.into_owned(), m))
                .collect()
        };
        let ms = 1_000_000i64;
        let mut ctx = Ctx::new(0);
        node.on_input(&mut ctx, "force", &sample(0)).unwrap();
        // open and silent: nothing to hold
        let mut ctx = Ctx::new(900 * ms);
        node.on_idle(&mut ctx).unwrap();
        assert!(sent(&mut ctx).is_empty());
        let grasp = Message::encode("policy", &grasp_command(60.0), 0).unwrap();
        let mut ctx = Ctx::new(1000 * ms);
        node.on_input(&mut ctx, "policy", &grasp).unwrap();
        assert!(node.controller().is_closing());
        for k in 1..=5 {
            let mut ctx = Ctx::new((1000 + 10 * k) * ms);
            node.on_input(&mut ctx, "force", &sample(10 * k * ms))
                .unwrap();
        }
        let mut ctx = Ctx::new(1150 * ms);
        node.on_idle(&mut ctx).unwrap();
        assert!(
            sent(&mut ctx).is_empty(),
            "100 ms of silence is within 0.2 s"
        );
        let mut ctx = Ctx::new(1300 * ms);
        node.on_idle(&mut ctx).unwrap();
        let out = sent(&mut ctx);
        let ids: Vec<&str> = out.iter().map(|o| o.0.as_str()).collect();
        assert_eq!(ids, ["gripper", "events"]);
        let g = GripperCommand::from_arrow(out[0].1.data.as_ref(), &out[0].1.meta).unwrap();
        assert_eq!(g.action, GripperAction::Stop);
        let e = ControllerEvent::from_arrow(out[1].1.data.as_ref(), &out[1].1.meta).unwrap();
        assert_eq!(e.event, ControllerEventKind::Fault);
        assert!(e.detail.contains("FF_FORCE_STALE_S"), "{}", e.detail);
        let mut ctx = Ctx::new(1600 * ms);
        node.on_idle(&mut ctx).unwrap();
        assert!(sent(&mut ctx).is_empty(), "once per silence");
        // the sensor is back: closing goes on
        let mut closed = false;
        for k in 0..40 {
            let mut ctx = Ctx::new((1700 + 10 * k) * ms);
            node.on_input(&mut ctx, "force", &sample((100 + 10 * k) * ms))
                .unwrap();
            closed |= sent(&mut ctx).iter().any(|(id, m)| {
                id == "gripper"
                    && GripperCommand::from_arrow(m.data.as_ref(), &m.meta)
                        .is_ok_and(|g| g.action == GripperAction::Move)
            });
        }
        assert!(closed, "closing resumed");
        let mut c = cfg();
        c.stale_s = f64::NAN;
        assert!(ForceController::new(c).is_err());
    }
}
