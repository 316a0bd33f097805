//! # foxglove-bridge: watch a running dataflow in Foxglove
//!
//! `ff-foxglove` serves Foxglove's WebSocket protocol (`foxglove.websocket.v1`) on
//! `ws://127.0.0.1:8765` and streams whatever it is wired to, translated by
//! `feelforce-foxglove` exactly as the recorder writes it into files: images, calibration and
//! camera poses (`FF_FOXGLOVE_CALIBRATION`), transforms, poses, keypoint overlays, 3D points,
//! force and gripper plots, controller events. Wire any outputs to its inputs (any names, any
//! kinds) and open Foxglove's "Foxglove WebSocket" connection to the URL it logs.
//!
//! Who may connect: it binds the loopback address (other machines cannot reach it unless
//! `FF_FOXGLOVE_HOST` says otherwise and `FF_FOXGLOVE_ALLOW_REMOTE=true`); a connection must
//! name this host and port in `Host` (a page that reaches the port through DNS rebinding is
//! refused) and, when it comes from a web page (`Origin`), from one of `FF_FOXGLOVE_ORIGINS`
//! (Foxglove's web app by default; the desktop app and scripts send no `Origin`).
//!
//! A viewer never slows the dataflow: the node translates only while someone is connected,
//! each viewer has a bounded queue whose oldest frames a slow viewer loses (counted and
//! logged at the end), and each channel's last message is sent to a viewer when it
//! subscribes (the calibration, sent once, is not missed).
#![warn(missing_docs)]

pub mod hub;

use std::net::{IpAddr, TcpListener};
use std::path::PathBuf;
use std::sync::Arc;

use clap::Parser;
use feelforce_foxglove::{Encoded, Translator};
use feelforce_geometry::Calibration;
use feelforce_node::{Ctx, Flow, Message, Node, NodeDef, NodeError, PortKind};

use crate::hub::{Hub, Policy};

/// Configuration, from the node's `env:` or the command line.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "ff-foxglove",
    about = "A Foxglove WebSocket server streaming its inputs as Foxglove's messages"
)]
pub struct Config {
    /// Address to listen on (the loopback address: this machine only).
    #[arg(long, env = "FF_FOXGLOVE_HOST", default_value = "127.0.0.1")]
    pub host: IpAddr,
    /// Port (Foxglove's default 8765; 0: any free port, logged and written to
    /// FF_FOXGLOVE_URL_FILE).
    #[arg(long, env = "FF_FOXGLOVE_PORT", default_value_t = 8765)]
    pub port: u16,
    /// Allow an address other machines can reach in FF_FOXGLOVE_HOST (the stream has no
    /// password: anyone who reaches the port sees the cameras).
    #[arg(long, env = "FF_FOXGLOVE_ALLOW_REMOTE", default_value_t = false, action = clap::ArgAction::Set)]
    pub allow_remote: bool,
    /// Web origins allowed to connect, comma-separated (`*`: any page; connections without an
    /// Origin header, from the desktop app or scripts, are always allowed).
    #[arg(
        long,
        env = "FF_FOXGLOVE_ORIGINS",
        value_delimiter = ',',
        default_value = "https://app.foxglove.dev"
    )]
    pub origins: Vec<String>,
    /// The cameras' calibration YAML: each camera's calibration and pose for Foxglove.
    #[arg(long, env = "FF_FOXGLOVE_CALIBRATION")]
    pub calibration: Option<PathBuf>,
    /// Most viewers at once.
    #[arg(long, env = "FF_FOXGLOVE_MAX_CLIENTS", default_value_t = 8)]
    pub max_clients: usize,
    /// Messages queued per viewer before its oldest are dropped.
    #[arg(long, env = "FF_FOXGLOVE_QUEUE", default_value_t = 256)]
    pub queue: usize,
    /// Write the server's URL into this file once it listens.
    #[arg(long, env = "FF_FOXGLOVE_URL_FILE")]
    pub url_file: Option<PathBuf>,
}

impl Config {
    /// Checks every value before anything is opened: an error names the variable.
    pub fn validate(&self) -> feelforce_node::Result<()> {
        use feelforce_node::check;
        let r = (|| {
            if !self.host.is_loopback() && !self.allow_remote {
                return Err(format!(
                    "FF_FOXGLOVE_HOST={}: other machines could watch the cameras (no password): use 127.0.0.1, or set FF_FOXGLOVE_ALLOW_REMOTE=true to mean it",
                    self.host
                ));
            }
            check::int_in_range("FF_FOXGLOVE_MAX_CLIENTS", self.max_clients, 1, 64)?;
            check::int_in_range("FF_FOXGLOVE_QUEUE", self.queue, 1, 100_000)?;
            for o in &self.origins {
                let plain = o == "*"
                    || ((o.starts_with("http://") || o.starts_with("https://"))
                        && !o.contains(char::is_whitespace)
                        && !o.ends_with('/'));
                if !plain {
                    return Err(format!(
                        "FF_FOXGLOVE_ORIGINS: {o:?} is not an origin: give scheme://host[:port] without a path (or `*`)"
                    ));
                }
            }
            Ok(())
        })();
        r.map_err(|e| NodeError::config(BridgeNode::NAME, e))
    }
}

/// The bridge as a node: every input goes to the viewers.
pub struct BridgeNode {
    hub: Arc<Hub>,
    translator: Translator,
    buf: Vec<Encoded>,
    url: String,
}

impl BridgeNode {
    /// The URL viewers connect to.
    pub fn url(&self) -> &str {
        &self.url
    }
}

impl Node for BridgeNode {
    fn on_input(
        &mut self,
        ctx: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        if self.hub.clients() == 0 {
            return Ok(Flow::Continue);
        }
        self.buf.clear();
        self.translator
            .translate_or_warn(input, msg.data.as_ref(), &msg.meta, &mut self.buf);
        let log_ns = ctx.log_ns();
        for m in self.buf.drain(..) {
            self.hub.publish(m, log_ns);
        }
        Ok(Flow::Continue)
    }

    fn finish(&mut self, _ctx: &mut Ctx) -> feelforce_node::Result<()> {
        tracing::info!(
            viewers = self.hub.connected_total(),
            dropped = self.hub.dropped(),
            "foxglove bridge ends (dropped: frames slow viewers did not take)"
        );
        self.hub.shutdown();
        Ok(())
    }
}

impl NodeDef for BridgeNode {
    type Config = Config;
    const NAME: &'static str = "ff-foxglove";
    const ABOUT: &'static str = "a Foxglove WebSocket server (ws://127.0.0.1:8765): its inputs, any kind, live in Foxglove as images, calibration, transforms, poses, overlays, 3D points and plots";

    fn inputs() -> Vec<feelforce_node::Port> {
        Vec::new()
    }
    fn any_inputs() -> Option<PortKind> {
        Some(PortKind::Any)
    }
    fn outputs() -> Vec<feelforce_node::Port> {
        Vec::new()
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        cfg.validate()?;
        let calibration = cfg
            .calibration
            .as_deref()
            .map(Calibration::load)
            .transpose()
            .map_err(|e| NodeError::config(Self::NAME, format!("FF_FOXGLOVE_CALIBRATION: {e}")))?;
        let listener = TcpListener::bind((cfg.host, cfg.port)).map_err(|e| {
            NodeError::config(
                Self::NAME,
                format!(
                    "cannot listen on {}:{} ({e}): another bridge or Foxglove server holds the port? set FF_FOXGLOVE_PORT (0: any free port)",
                    cfg.host, cfg.port
                ),
            )
        })?;
        let addr = listener
            .local_addr()
            .map_err(|e| NodeError::config(Self::NAME, e))?;
        let host = match addr.ip() {
            IpAddr::V6(ip) => format!("[{ip}]"),
            ip => ip.to_string(),
        };
        let mut hosts = vec![format!("{host}:{}", addr.port())];
        if addr.ip().is_loopback() {
            hosts.push(format!("localhost:{}", addr.port()));
        }
        let url = format!("ws://{}", hosts[0]);
        let hub = Hub::new("feelforce", cfg.max_clients, cfg.queue);
        hub.serve(
            listener,
            Policy {
                hosts,
                origins: cfg.origins.clone(),
            },
        );
        tracing::info!("Foxglove: open a Foxglove WebSocket connection to {url}");
        eprintln!("ff-foxglove: serving Foxglove on {url}");
        if let Some(f) = &cfg.url_file {
            std::fs::write(f, format!("{url}\n")).map_err(|e| {
                NodeError::config(
                    Self::NAME,
                    format!("FF_FOXGLOVE_URL_FILE={}: {e}", f.display()),
                )
            })?;
        }
        Ok(BridgeNode {
            hub,
            translator: Translator::new(calibration),
            buf: Vec::new(),
            url,
        })
    }
}

#[cfg(test)]
mod tests;
