//! # estop: the operator's e-stop as a dora source
//!
//! `ff-estop` watches an operator's terminal (`FF_ESTOP_TERMINAL`: any key), a serial/USB
//! button (`FF_ESTOP_BUTTON`: any byte it sends), and its `trigger` input (any message: a
//! software e-stop from another node). The first of them trips it: it sends `estop` at once
//! and again every `FF_ESTOP_REPEAT_MS` until the dataflow ends (latched; ff-franka-sink
//! latches on the first one, the repeats cover a sink that restarted). Fail-safe: a device
//! that ends or fails (the button's adapter unplugged, the terminal closed) trips it too,
//! since a stop that cannot be pressed any more must stop the arm. A device that cannot be
//! opened at start is an error: the arm does not run without its e-stop. Wire an output of
//! the node it protects to `watch` (the sink's `event`): the e-stop ends when that node does.
//! Wire the recorder's `report` to `recorder`: when the recorder ends without having closed its
//! file (it failed: a full disk; it was killed), the e-stop trips, since the run would go on
//! unrecorded.
//!
//! This is a software stop in the command path. It does not replace the robot's own
//! hardware e-stop, which cuts the motors' power.
#![warn(missing_docs)]

use std::path::PathBuf;
use std::sync::mpsc;

use clap::Parser;
use feelforce_console::{Device, Input};
use feelforce_node::{Ctx, Flow, Message, Next, Node, NodeDef, NodeError, Port};
use feelforce_schemas::{EpisodeReport, Header, Tick};

/// Configuration (env `FF_ESTOP_*`).
#[derive(Debug, Clone, Parser)]
#[command(name = "ff-estop")]
pub struct Config {
    /// The operator's terminal: any key trips the stop (find yours with `tty`).
    #[arg(long, env = "FF_ESTOP_TERMINAL")]
    pub terminal: Option<PathBuf>,
    /// A serial/USB button: any byte it sends trips the stop, and so does its end.
    #[arg(long, env = "FF_ESTOP_BUTTON")]
    pub button: Option<PathBuf>,
    /// The button's baud rate.
    #[arg(long, env = "FF_ESTOP_BUTTON_BAUD", default_value_t = 9600)]
    pub button_baud: u32,
    /// Once tripped, `estop` again every this many milliseconds.
    #[arg(long, env = "FF_ESTOP_REPEAT_MS", default_value_t = 200)]
    pub repeat_ms: u64,
}

impl Config {
    /// Checks every value before a device is opened: an error names the variable, the value
    /// given and the allowed range.
    pub fn validate(&self) -> feelforce_node::Result<()> {
        use feelforce_node::check;
        let baud = feelforce_console::baud_constant(self.button_baud)
            .map(|_| ())
            .map_err(|_| {
                format!(
                    "FF_ESTOP_BUTTON_BAUD={}: use one of 1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200",
                    self.button_baud
                )
            });
        check::int_in_range("FF_ESTOP_REPEAT_MS", self.repeat_ms, 1, 5000)
            .and(baud)
            .map_err(|e| NodeError::config(EStopNode::NAME, e))
    }
}

/// What tripped it.
#[derive(Debug)]
enum Event {
    Pressed(&'static str),
    Gone(&'static str, String),
}

/// `ff-estop`.
pub struct EStopNode {
    events: Option<mpsc::Receiver<Event>>,
    devices: Vec<Device>,
    /// When it tripped (graph clock, ns) and why.
    tripped: Option<(i64, String)>,
    next_ns: i64,
    repeat_ns: i64,
    seq: i64,
    trigger_wired: bool,
    /// The recorder's file, once it reported one; whether it reported the file closed.
    recording: Option<String>,
    recorder_done: bool,
}

impl EStopNode {
    /// Whether it has tripped, and why.
    pub fn tripped(&self) -> Option<&str> {
        self.tripped.as_ref().map(|(_, why)| why.as_str())
    }

    fn trip(&mut self, now: i64, why: String) {
        if self.tripped.is_none() {
            tracing::error!(
                "E-STOP: {why}; the arm is stopped and stays stopped until the dataflow restarts"
            );
            for d in &self.devices {
                d.write_all(
                    b"\r\nE-STOP: the arm is stopped (restart the dataflow to release)\r\n",
                );
            }
            self.tripped = Some((now, why));
            self.next_ns = now;
        }
    }

    fn send_due(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<()> {
        let now = ctx.now_ns();
        if self.tripped.is_some() && now >= self.next_ns {
            self.seq += 1;
            ctx.send(
                "estop",
                &Tick {
                    header: Header::new(now, "estop").with_seq(self.seq),
                },
            )?;
            self.next_ns = now.saturating_add(self.repeat_ns);
        }
        Ok(())
    }
}

fn watch(d: &Device, what: &'static str, tx: mpsc::Sender<Event>) -> Result<(), NodeError> {
    let (btx, brx) = mpsc::channel();
    d.read_into(btx)
        .map_err(|e| NodeError::config(EStopNode::NAME, e))?;
    std::thread::spawn(move || {
        for input in brx {
            let ev = match input {
                Input::Bytes(b) if b.is_empty() => continue,
                Input::Bytes(_) => Event::Pressed(what),
                Input::Gone(why) => Event::Gone(what, why),
            };
            if tx.send(ev).is_err() {
                return;
            }
        }
    });
    Ok(())
}

impl Node for EStopNode {
    fn on_input(
        &mut self,
        ctx: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        if input == "watch" {
            return Ok(Flow::Continue);
        }
        if input == "recorder" {
            let r: EpisodeReport = msg.decode(input)?;
            self.recorder_done |= r.status == "kept";
            self.recording = Some(r.path);
            return Ok(Flow::Continue);
        }
        self.trip(ctx.now_ns(), format!("a message on `{input}`"));
        self.send_due(ctx)?;
        Ok(Flow::Continue)
    }

    fn on_input_closed(&mut self, ctx: &mut Ctx, input: &str) -> feelforce_node::Result<Flow> {
        // the node it protects has ended: nothing left to stop
        if input == "watch" {
            tracing::info!("`watch` closed: the protected node ended; the e-stop ends");
            return Ok(Flow::Stop);
        }
        if input == "recorder" && !self.recorder_done {
            let file = self.recording.as_deref().unwrap_or("its file");
            self.trip(
                ctx.now_ns(),
                format!(
                    "the recorder ended without closing {file} (it failed or was killed; its log says why): the run would go on unrecorded"
                ),
            );
            self.send_due(ctx)?;
        }
        Ok(Flow::Continue)
    }

    fn declared_inputs(&mut self, inputs: &[String]) -> feelforce_node::Result<()> {
        self.trigger_wired = inputs.iter().any(|i| i == "trigger");
        if self.devices.is_empty() && !self.trigger_wired {
            return Err(NodeError::config(
                Self::NAME,
                "nothing can trip this e-stop: set FF_ESTOP_TERMINAL (a terminal, `tty` names yours) or FF_ESTOP_BUTTON (a serial button), or wire its `trigger` input",
            ));
        }
        Ok(())
    }

    fn produce(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<Next> {
        let now = ctx.now_ns();
        let mut seen = Vec::new();
        if let Some(rx) = &self.events {
            while let Ok(e) = rx.try_recv() {
                seen.push(e);
            }
        }
        for e in seen {
            match e {
                Event::Pressed(what) => self.trip(now, format!("pressed on the {what}")),
                Event::Gone(what, why) => {
                    self.trip(now, format!("the {what} went away ({why}): fail-safe"))
                }
            }
        }
        self.send_due(ctx)?;
        // devices are polled every 10 ms; tripped, the repeats are due
        let poll = now.saturating_add(10_000_000);
        Ok(Next::At(if self.tripped.is_some() {
            self.next_ns.min(poll).max(now + 1)
        } else {
            poll
        }))
    }

    fn finish(&mut self, _ctx: &mut Ctx) -> feelforce_node::Result<()> {
        for d in &mut self.devices {
            d.restore();
        }
        Ok(())
    }
}

impl NodeDef for EStopNode {
    type Config = Config;
    const NAME: &'static str = "ff-estop";
    const SOURCE: bool = true;
    const ABOUT: &'static str = "the operator's e-stop: a terminal key, a serial button or a message trips it; latched; a device that goes away trips it";

    fn inputs() -> Vec<Port> {
        vec![
            Port::any("trigger", "any message trips the e-stop (a software stop)"),
            Port::any(
                "watch",
                "any output of the node it protects (the sink's event): when it closes, the e-stop ends; its messages are ignored",
            ),
            Port::of::<EpisodeReport>(
                "recorder",
                "the recorder's report: when it closes before a `kept` report (the recorder failed or was killed), the e-stop trips",
            ),
        ]
    }
    fn outputs() -> Vec<Port> {
        vec![Port::of::<Tick>(
            "estop",
            "sent when tripped and every FF_ESTOP_REPEAT_MS after: wire to ff-franka-sink's estop",
        )]
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        cfg.validate()?;
        let (tx, rx) = mpsc::channel();
        let mut devices = Vec::new();
        if let Some(p) = &cfg.terminal {
            let d = Device::open(p, "opening the e-stop terminal (FF_ESTOP_TERMINAL)", None)
                .map_err(|e| NodeError::config(Self::NAME, e))?;
            watch(&d, "terminal", tx.clone())?;
            d.write_all(b"e-stop armed: press any key here to stop the arm\r\n");
            devices.push(d);
        }
        if let Some(p) = &cfg.button {
            let d = Device::open(
                p,
                "opening the e-stop button (FF_ESTOP_BUTTON)",
                Some(cfg.button_baud),
            )
            .map_err(|e| NodeError::config(Self::NAME, e))?;
            watch(&d, "button", tx)?;
            devices.push(d);
        }
        tracing::info!(devices = devices.len(), "e-stop armed");
        Ok(EStopNode {
            events: (!devices.is_empty()).then_some(rx),
            devices,
            tripped: None,
            next_ns: 0,
            repeat_ns: (cfg.repeat_ms as i64) * 1_000_000,
            seq: 0,
            trigger_wired: false,
            recording: None,
            recorder_done: false,
        })
    }
}

#[cfg(test)]
mod tests;
