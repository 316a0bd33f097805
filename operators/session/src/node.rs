//! The session as a node: keys from a terminal, a pedal or the `keys` input -> [`Session`];
//! its actions -> the recorder's `control`, the glove's `rezero`, the sources' `stop`, cues
//! on the terminal (and spoken). A source: it runs on the graph's clock.

use std::sync::mpsc;

use arrow::array::{Array, StringArray};
use feelforce_node::{Ctx, Flow, Message, Next, Node, NodeDef, NodeError, Port};
use feelforce_schemas::{
    EpisodeControl, EpisodeReport, ForceSample, Header, Keypoints2d, MetaValue, Tick,
};

use feelforce_console::{ConsoleError, Device, Input};

use crate::{Action, Config, Key, KeyParser, Session, Speak};

/// A thread that turns a device's bytes into keys (its own parser: an arrow key's escape
/// sequence from one device is not mixed with another's bytes).
fn keys_from(d: &Device, tx: mpsc::Sender<Key>, what: &'static str) -> Result<(), ConsoleError> {
    let (btx, brx) = mpsc::channel();
    d.read_into(btx)?;
    std::thread::spawn(move || {
        let mut parser = KeyParser::default();
        for input in brx {
            match input {
                Input::Bytes(b) => {
                    for k in parser.push(&b) {
                        if tx.send(k).is_err() {
                            return;
                        }
                    }
                }
                Input::Gone(why) => {
                    tracing::warn!("{what}: {why}; no more keys from it");
                    return;
                }
            }
        }
    });
    Ok(())
}

fn on_path(program: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(program).is_file()))
}

fn unix_now_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// `ff-session`.
pub struct SessionNode {
    session: Session,
    keys: Option<mpsc::Receiver<Key>>,
    terminal: Option<Device>,
    _pedal: Option<Device>,
    speak: bool,
    over: bool,
    /// Whether `status` is wired (lines are sent on it).
    status: bool,
}

impl SessionNode {
    fn print(&mut self, ctx: &mut Ctx, text: &str) {
        tracing::info!("{text}");
        if self.status {
            let line: arrow::array::ArrayRef =
                std::sync::Arc::new(StringArray::from(vec![text.to_owned()]));
            ctx.send_raw("status", line, Default::default());
        }
        if let Some(t) = self.terminal.as_mut() {
            // \r: the terminal may be in raw mode (a serial console, a pty without ONLCR)
            t.write_all(format!("{text}\r\n").as_bytes());
        }
    }

    fn act(&mut self, ctx: &mut Ctx, actions: Vec<Action>) -> feelforce_node::Result<()> {
        let now = ctx.now_ns();
        for a in actions {
            match a {
                Action::Control(c) => ctx.send("control", &c)?,
                Action::Rezero => ctx.send(
                    "rezero",
                    &Tick {
                        header: Header::new(now, "session"),
                    },
                )?,
                Action::Say(s) => {
                    self.print(ctx, &format!(">> {s}"));
                    if self.speak {
                        std::thread::spawn(move || {
                            let _ = std::process::Command::new("espeak-ng")
                                .args(["-s", "170", &s])
                                .stdout(std::process::Stdio::null())
                                .stderr(std::process::Stdio::null())
                                .status();
                        });
                    }
                }
                Action::Line(s) => self.print(ctx, &s),
                Action::Stop => {
                    ctx.send(
                        "stop",
                        &Tick {
                            header: Header::new(now, "session"),
                        },
                    )?;
                    self.over = true;
                }
            }
        }
        self.session.save(unix_now_s()).map_err(NodeError::fatal)?;
        Ok(())
    }

    fn flow(&self) -> Flow {
        if self.over {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }
}

impl Node for SessionNode {
    fn declared_outputs(&mut self, outputs: &[String]) {
        self.status = outputs.iter().any(|o| o == "status");
    }

    fn on_input(
        &mut self,
        ctx: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        let now = ctx.now_ns();
        let actions = match input {
            "keys" => {
                let Some(a) = msg.data.as_any().downcast_ref::<StringArray>() else {
                    return Err(NodeError::input(
                        input,
                        format!(
                            "expected a Utf8 array of keys (next, rerecord, fail, pause, quit), got {}",
                            msg.data.data_type()
                        ),
                    ));
                };
                let mut out = Vec::new();
                for s in a.iter().flatten() {
                    match Key::parse(s) {
                        Some(k) => out.extend(self.session.key(k, now)),
                        None => tracing::warn!(
                            key = s,
                            "unknown key ignored (next, rerecord, fail, pause, quit)"
                        ),
                    }
                }
                out
            }
            "report" => {
                let r: EpisodeReport = msg.decode(input)?;
                self.session.report(&r, now)
            }
            "force" => {
                let f: ForceSample = msg.decode(input)?;
                self.session.force(f.force, f.unit.as_str());
                Vec::new()
            }
            "hands" => {
                let k: Keypoints2d = msg.decode(input)?;
                let seen = k.points.iter().any(|p| p.visible);
                self.session.hand(&k.header.frame_id, seen);
                Vec::new()
            }
            "glove" => {
                if let Some(MetaValue::Int(n)) = msg.meta.get("frames_rejected") {
                    self.session.glove_rejected(*n);
                }
                Vec::new()
            }
            _ => Vec::new(),
        };
        self.act(ctx, actions)?;
        Ok(self.flow())
    }

    fn on_input_closed(&mut self, ctx: &mut Ctx, input: &str) -> feelforce_node::Result<Flow> {
        if input == "report" {
            let actions = self.session.recorder_gone(ctx.now_ns());
            self.act(ctx, actions)?;
        }
        Ok(self.flow())
    }

    fn produce(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<Next> {
        let now = ctx.now_ns();
        let mut actions = Vec::new();
        if let Some(rx) = &self.keys {
            while let Ok(k) = rx.try_recv() {
                actions.extend(self.session.key(k, now));
            }
        }
        actions.extend(self.session.tick(now));
        self.act(ctx, actions)?;
        if self.over || self.session.is_done() {
            return Ok(Next::Done);
        }
        // keys are polled; without a device only the session's own deadlines matter
        let poll = now
            + if self.keys.is_some() {
                20_000_000
            } else {
                100_000_000
            };
        Ok(Next::At(
            self.session
                .next_due()
                .map_or(poll, |t| t.max(now + 1).min(poll)),
        ))
    }

    fn finish(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<()> {
        let actions = self.session.stop(ctx.now_ns());
        let r = self.act(ctx, actions);
        if let Some(t) = self.terminal.as_mut() {
            t.restore();
        }
        r
    }
}

impl NodeDef for SessionNode {
    type Config = Config;
    const NAME: &'static str = "ff-session";
    const ABOUT: &'static str = "a collection session split into episodes: countdown, episode, reset; keys from a terminal, a pedal or messages; tells the recorder where episodes start and stop";
    const SOURCE: bool = true;

    fn inputs() -> Vec<Port> {
        vec![
            Port::any(
                "keys",
                "Utf8 array of keys (next, rerecord, fail, pause, quit), e.g. from a pedal node",
            ),
            Port::of::<EpisodeReport>("report", "the recorder's account of each episode"),
            Port::of::<ForceSample>("force", "the glove's force: each episode's peak"),
            Port::any(
                "glove",
                "the glove's raw frames: their frames_rejected counter",
            ),
            Port::of::<Keypoints2d>(
                "hands",
                "a hand detector's keypoints (frame_id = camera): whether a hand was seen in both cameras",
            ),
        ]
    }
    fn outputs() -> Vec<Port> {
        vec![
            Port::of::<EpisodeControl>("control", "to the recorder's control"),
            Port::of::<Tick>(
                "rezero",
                "to the glove's rezero: at each countdown's start (hand off the object)",
            ),
            Port::of::<Tick>("stop", "to the sources' stop: the session is over"),
            Port::any(
                "status",
                "every cue and line printed, as Utf8 (to ff-view's status)",
            ),
        ]
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        cfg.validate()
            .map_err(|e| NodeError::config(Self::NAME, e))?;
        let speak = match cfg.speak {
            Speak::Off => false,
            Speak::Auto => on_path("espeak-ng"),
            Speak::On if on_path("espeak-ng") => true,
            Speak::On => {
                return Err(NodeError::config(
                    Self::NAME,
                    "FF_SESSION_SPEAK=on but espeak-ng is not on PATH: apt-get install espeak-ng, or FF_SESSION_SPEAK=auto",
                ));
            }
        };
        let session =
            Session::new(&cfg, unix_now_s()).map_err(|e| NodeError::config(Self::NAME, e))?;
        let (tx, rx) = mpsc::channel();
        let mut any = false;
        let terminal = match &cfg.terminal {
            Some(p) => {
                let d = Device::open(p, "opening the terminal (FF_SESSION_TERMINAL)", None)
                    .map_err(|e| NodeError::config(Self::NAME, e))?;
                keys_from(&d, tx.clone(), "terminal")
                    .map_err(|e| NodeError::config(Self::NAME, e))?;
                any = true;
                Some(d)
            }
            None => None,
        };
        let pedal = match &cfg.pedal {
            Some(p) => {
                let d = Device::open(
                    p,
                    "opening the pedal (FF_SESSION_PEDAL)",
                    Some(cfg.pedal_baud),
                )
                .map_err(|e| NodeError::config(Self::NAME, e))?;
                keys_from(&d, tx, "pedal").map_err(|e| NodeError::config(Self::NAME, e))?;
                any = true;
                Some(d)
            }
            None => None,
        };
        Ok(SessionNode {
            session,
            keys: any.then_some(rx),
            terminal,
            _pedal: pedal,
            speak,
            over: false,
            status: true,
        })
    }
}
