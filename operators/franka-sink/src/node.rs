//! The sink as a node: [`SinkNode`] drives either backend behind the same limits.
//!
//! Inputs: `pose` (ee_pose targets), `gripper` (gripper_command), `estop` (any message latches
//! the e-stop), `tick` (a timer for the watchdog; without one it is checked on every input and
//! when inputs are quiet), `sim_state` (robot_state from the simulator, sim backend). Outputs:
//! `sim_pose`, `sim_gripper` (to the simulator, stamped with the command they come from),
//! `robot_state` (fci backend), `event` (controller_event: clamped, refused, watchdog, estop,
//! fault). Time is the graph's clock from the node's first input; with `FF_SINK_CLOCK=sim` (sim
//! backend) it is the simulator's (the stamps of its `sim_state`, once one has come), so a
//! simulator slower than real time (lockstep under dora) trips neither the watchdog nor the
//! speed limits.

use feelforce_node::{Ctx, Flow, Message, Node, NodeDef, NodeError, Port};
use feelforce_schemas::{
    ArrowMessage, ControllerEvent, EePose, GripperCommand, Header, RobotState, Tick,
};

use crate::fci::FciArm;
use crate::{Arm, BackendKind, Config, SimArm, Sink, SinkClock, SinkError};

/// How long the sim backend waits for queued commands after the simulator ended, ms.
const SIM_GONE_DRAIN_MS: u64 = 200;

trait Outbox: Arm {
    /// Sends what the backend queued; `answers_ns`: the lockstep tick the targets answer.
    fn flush(
        &mut self,
        ctx: &mut Ctx,
        stamp_ns: i64,
        answers_ns: Option<i64>,
    ) -> feelforce_node::Result<()>;
    fn observe_sim(&mut self, state: RobotState);
}

impl Outbox for SimArm {
    fn flush(
        &mut self,
        ctx: &mut Ctx,
        stamp_ns: i64,
        answers_ns: Option<i64>,
    ) -> feelforce_node::Result<()> {
        for p in std::mem::take(&mut self.poses) {
            let msg = EePose {
                header: Header::new(stamp_ns, "base"),
                child_frame_id: "ee".into(),
                base_from_ee: p,
            };
            let (data, mut meta) = msg.to_arrow().map_err(|source| NodeError::Encode {
                output: "sim_pose".into(),
                source,
            })?;
            if let Some(t) = answers_ns {
                meta.insert(
                    feelforce_schemas::meta::keys::ANSWERS_NS.into(),
                    feelforce_schemas::MetaValue::Int(t),
                );
            }
            ctx.send_raw("sim_pose", data, meta);
        }
        for g in std::mem::take(&mut self.grippers) {
            ctx.send("sim_gripper", &g)?;
        }
        Ok(())
    }
    fn observe_sim(&mut self, state: RobotState) {
        self.observe(state);
    }
}

impl Outbox for FciArm {
    fn flush(
        &mut self,
        ctx: &mut Ctx,
        _stamp_ns: i64,
        _answers_ns: Option<i64>,
    ) -> feelforce_node::Result<()> {
        if let Some(s) = self.state().map_err(NodeError::fatal)? {
            ctx.send("robot_state", &s)?;
        }
        Ok(())
    }
    fn observe_sim(&mut self, _state: RobotState) {}
}

enum Backend {
    Sim(Box<Sink<SimArm>>),
    Fci(Box<Sink<FciArm>>),
}

/// ff-franka-sink's logic over either backend.
pub struct SinkNode {
    backend: Backend,
    t0_ns: Option<i64>,
    /// What time counts (FF_SINK_CLOCK).
    clock: SinkClock,
    /// Whether `sync` is wired (the simulator's lockstep).
    lockstep: bool,
    /// The newest `sim_state` stamp (sim backend): the simulator's clock.
    sim_clock_ns: Option<i64>,
    /// The latest time handed out, ns (the clock never runs back).
    last_ns: i64,
    /// Stamp of the latest command: what the commands sent on carry.
    stamp_ns: i64,
    /// FF_SINK_MAX_COMMAND_AGE_S, ns.
    max_age_ns: i64,
    sim_gone: bool,
    failed: bool,
}

fn step<A: Outbox>(
    sink: &mut Sink<A>,
    ctx: &mut Ctx,
    (t, now_ns): (f64, i64),
    input: &str,
    msg: &Message,
    stamp_ns: &mut i64,
    answers_ns: Option<i64>,
) -> feelforce_node::Result<Result<(), SinkError>> {
    let r = match input {
        "estop" => sink.estop(t),
        "tick" => sink.on_tick(t).map(|_| ()),
        "pose" => {
            let p: EePose = msg.decode(input)?;
            *stamp_ns = p.header.stamp_ns;
            sink.on_pose(t, now_ns, &p).map(|_| ())
        }
        "gripper" => {
            let g: GripperCommand = msg.decode(input)?;
            *stamp_ns = g.header.stamp_ns;
            sink.on_gripper(t, now_ns, &g).map(|_| ())
        }
        // sim_state
        _ => {
            let s: RobotState = msg.decode(input)?;
            sink.arm().observe_sim(s);
            sink.pose_known().and_then(|()| sink.on_tick(t).map(|_| ()))
        }
    };
    if let Err(e) = &r {
        sink.fault(t, e);
    }
    sink.arm().flush(ctx, *stamp_ns, answers_ns)?;
    for ev in sink.take_events() {
        ctx.send("event", &ev)?;
    }
    Ok(r)
}

impl SinkNode {
    /// The simulator's lockstep: the policy's answer to the clock tick at `stamp_ns` goes on
    /// with the target, on sim_pose (the target again, stamped with the answer's time), so
    /// that it cannot overtake the policy's new target (dora keeps the order within one input,
    /// not across inputs); before any target, on `sync`.
    fn answer(&mut self, ctx: &mut Ctx, stamp_ns: i64) -> feelforce_node::Result<()> {
        let target = match &self.backend {
            Backend::Sim(s) => s.arm_ref().last_sent(),
            Backend::Fci(_) => None,
        };
        match target {
            Some(base_from_ee) => ctx.send(
                "sim_pose",
                &EePose {
                    header: Header::new(stamp_ns, "base"),
                    child_frame_id: "ee".into(),
                    base_from_ee,
                },
            ),
            None => ctx.send(
                "sync",
                &Tick {
                    header: Header::new(stamp_ns, "arm"),
                },
            ),
        }
    }

    /// Now on the sink's clock, ns (the clock that stamps are compared with).
    fn now_ns(&self, ctx: &Ctx) -> i64 {
        match (self.clock, self.sim_clock_ns) {
            (SinkClock::Sim, Some(t)) => t,
            _ => ctx.now_ns(),
        }
    }

    fn t_s(&mut self, ctx: &Ctx) -> f64 {
        let now = self.now_ns(ctx);
        self.t_s_at(now)
    }

    /// The sink's time (s from its first input, never back) at `now` of its clock.
    fn t_s_at(&mut self, now: i64) -> f64 {
        let t0 = *self.t0_ns.get_or_insert(now);
        self.last_ns = self.last_ns.max(now.saturating_sub(t0));
        self.last_ns as f64 * 1e-9
    }

    fn watchdog(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<()> {
        let t = self.t_s(ctx);
        let stamp = self.stamp_ns;
        match &mut self.backend {
            Backend::Sim(s) => tick_and_flush(s.as_mut(), ctx, t, stamp),
            Backend::Fci(s) => tick_and_flush(s.as_mut(), ctx, t, stamp),
        }
    }
}

fn tick_and_flush<A: Outbox>(
    sink: &mut Sink<A>,
    ctx: &mut Ctx,
    t: f64,
    stamp_ns: i64,
) -> feelforce_node::Result<()> {
    let r = sink.on_tick(t);
    if let Err(e) = &r {
        sink.fault(t, e);
    }
    sink.arm().flush(ctx, stamp_ns, None)?;
    for ev in sink.take_events() {
        ctx.send("event", &ev)?;
    }
    r.map(|_| ()).map_err(NodeError::fatal)
}

fn hold<A: Outbox>(sink: &mut Sink<A>, ctx: &mut Ctx, stamp_ns: i64) {
    let _ = sink.arm().hold();
    let _ = sink.arm().flush(ctx, stamp_ns, None);
}

impl Node for SinkNode {
    fn on_input(
        &mut self,
        ctx: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        if input == "sim_state" && !matches!(self.backend, Backend::Sim(_)) {
            tracing::warn!("sim_state ignored: the fci backend reads the robot itself");
            return Ok(Flow::Continue);
        }
        if input == "sync" {
            let t: Tick = msg.decode(input)?;
            self.answer(ctx, t.header.stamp_ns)?;
            return Ok(Flow::Continue);
        }
        let sent_before = match &self.backend {
            Backend::Sim(s) => s.arm_ref().sent(),
            Backend::Fci(_) => 0,
        };
        if input == "sim_state"
            && let Some(t) = feelforce_schemas::declared_stamp_ns(&msg.meta)
        {
            if self.sim_clock_ns.is_none() && self.clock == SinkClock::Sim {
                // the simulator's clock starts now: the sink's time is counted from its first
                // stamp, not from the host's time of an earlier input (a simulator slower
                // than real time would otherwise leave the sink's time standing still)
                self.t0_ns = None;
                self.last_ns = 0;
            }
            self.sim_clock_ns = Some(self.sim_clock_ns.map_or(t, |c| c.max(t)));
        }
        let mut now = self.now_ns(ctx);
        if self.clock == SinkClock::Sim
            && matches!(input, "pose" | "gripper")
            && let Some(stamp) = feelforce_schemas::declared_stamp_ns(&msg.meta)
            && stamp > now
            && stamp.saturating_sub(now) <= self.max_age_ns
        {
            // on the simulator's clock a command stamped after the latest state that reached
            // the sink (its observation's state overtook this one under dora) shows that the
            // simulator got there: its stamp is the time. Only up to the age limit ahead of
            // the simulator's own stamps, so a flood of commands stamped ahead gains no time.
            now = stamp;
        }
        let t = (self.t_s_at(now), now);
        // a target's answer to the lockstep's tick goes on with what it sends
        // (its `ff.answers_ns`, or its stamp)
        let answers = (input == "pose" && self.lockstep).then(|| {
            feelforce_schemas::declared_answers_ns(&msg.meta)
                .or(feelforce_schemas::declared_stamp_ns(&msg.meta))
                .unwrap_or(self.stamp_ns)
        });
        let r = match &mut self.backend {
            Backend::Sim(s) => step(s.as_mut(), ctx, t, input, msg, &mut self.stamp_ns, answers)?,
            Backend::Fci(s) => step(s.as_mut(), ctx, t, input, msg, &mut self.stamp_ns, answers)?,
        };
        // lockstep: a target is the policy's answer to the simulator's clock tick; one the
        // limits refused still owes the simulator that answer
        if let Some(a) = answers
            && let Backend::Sim(s) = &self.backend
            && s.arm_ref().sent() == sent_before
        {
            self.answer(ctx, a)?;
        }
        match r {
            Ok(()) => Ok(Flow::Continue),
            // a robot fault ends the node (the arm is stopped in finish)
            Err(e) => {
                self.failed = true;
                Err(NodeError::fatal(e))
            }
        }
    }

    fn declared_inputs(&mut self, inputs: &[String]) -> feelforce_node::Result<()> {
        self.lockstep = inputs.iter().any(|i| i == "sync");
        Ok(())
    }

    fn on_input_closed(&mut self, _ctx: &mut Ctx, input: &str) -> feelforce_node::Result<Flow> {
        if input == "sim_state" && matches!(self.backend, Backend::Sim(_)) {
            tracing::info!("sim_state closed: the simulator ended; stopping");
            self.sim_gone = true;
        }
        Ok(Flow::Continue)
    }

    fn on_idle(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<Flow> {
        // Once the simulator has ended, the commands still queued are handled, then the node
        // stops when nothing more arrives (without waiting for its other inputs).
        if self.sim_gone {
            return Ok(Flow::Stop);
        }
        self.watchdog(ctx)?;
        Ok(Flow::Continue)
    }

    fn idle_ms(&self) -> Option<u64> {
        Some(SIM_GONE_DRAIN_MS)
    }

    fn finish(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<()> {
        // Leaving (end of stream or a fault): stop the arm.
        let stamp = self.stamp_ns;
        match &mut self.backend {
            Backend::Sim(s) => hold(s.as_mut(), ctx, stamp),
            Backend::Fci(s) => hold(s.as_mut(), ctx, stamp),
        }
        Ok(())
    }
}

impl NodeDef for SinkNode {
    type Config = Config;
    const NAME: &'static str = "ff-franka-sink";
    const ABOUT: &'static str = "end-effector targets and gripper commands -> a Franka Panda (FCI) or the simulator, behind the safety limits";

    fn inputs() -> Vec<Port> {
        vec![
            Port::of::<EePose>("pose", "end-effector targets (base frame)"),
            Port::of::<GripperCommand>("gripper", "gripper commands"),
            Port::any("estop", "any message latches the e-stop"),
            Port::timer("tick", "a timer for the watchdog (optional)"),
            Port::of::<RobotState>("sim_state", "the simulator's robot state (sim backend)"),
            Port::of::<Tick>(
                "sync",
                "ff-policy's step: passed on to the simulator after the target before it (on sim_pose, or on sync before any target)",
            ),
        ]
    }
    fn outputs() -> Vec<Port> {
        vec![
            Port::of::<EePose>("sim_pose", "limited targets to the simulator (sim backend)"),
            Port::of::<GripperCommand>("sim_gripper", "limited gripper commands to the simulator"),
            Port::of::<RobotState>("robot_state", "the robot (fci backend)"),
            Port::of::<ControllerEvent>("event", "clamped, refused, watchdog, estop, fault"),
            Port::of::<Tick>(
                "sync",
                "the `sync` input passed on while there is no target yet: ff-sim's lockstep",
            ),
        ]
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        let config = |e: SinkError| NodeError::config(Self::NAME, e);
        cfg.validate().map_err(config)?;
        let (arm_limits, gripper_limits) = cfg.limits().map_err(config)?;
        let backend = match cfg.backend {
            BackendKind::Sim => {
                let sink = Sink::new(SimArm::default(), arm_limits, gripper_limits, 0.0)
                    .map_err(config)?
                    .with_max_command_age_s(cfg.max_command_age_s);
                tracing::info!(
                    backend = "sim",
                    ?arm_limits,
                    ?gripper_limits,
                    "franka-sink ready"
                );
                Backend::Sim(Box::new(sink))
            }
            BackendKind::Fci => {
                // connect before joining the loop: no robot means a clear error now
                let arm = FciArm::connect(&cfg).map_err(config)?;
                let sink = Sink::new(arm, arm_limits, gripper_limits, 0.0)
                    .map_err(config)?
                    .with_max_command_age_s(cfg.max_command_age_s);
                tracing::info!(backend = "fci", robot = %cfg.robot_ip, ?arm_limits, "franka-sink ready");
                Backend::Fci(Box::new(sink))
            }
        };
        Ok(SinkNode {
            backend,
            t0_ns: None,
            clock: cfg.clock,
            lockstep: false,
            sim_clock_ns: None,
            last_ns: 0,
            stamp_ns: 0,
            max_age_ns: (cfg.max_command_age_s * 1e9).round() as i64,
            sim_gone: false,
            failed: false,
        })
    }
}
