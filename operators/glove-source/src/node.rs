//! The glove as a node: the port thread's bytes -> `raw` frames and `force`; `rezero`
//! re-takes the baseline. A device source: its arrival stamps are the host's monotonic clock.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use feelforce_node::{Ctx, Flow, Message, Next, Node, NodeDef, NodeError, Port};
use feelforce_schemas::{AnySkinFrame, ArrowMessage, ForceSample, MetaValue};

use crate::{Config, GloveError, GloveProcessor, PortEvent, PortReader};

/// `ff-glove-source`.
pub struct GloveNode {
    cfg: Config,
    proc: GloveProcessor,
    port: Option<(PortReader, mpsc::Receiver<PortEvent>)>,
    reconnects: u64,
    last_log: Instant,
}

impl GloveNode {
    fn bytes(&mut self, ctx: &mut Ctx, data: &[u8], stamp_ns: i64) -> feelforce_node::Result<()> {
        let out = self.proc.push(data, stamp_ns);
        let s = self.proc.stats();
        for frame in &out.raw {
            let (array, mut meta) = frame.to_arrow().map_err(|source| NodeError::Encode {
                output: "raw".into(),
                source,
            })?;
            meta.insert(
                "frames_rejected".into(),
                MetaValue::Int(s.rejected() as i64),
            );
            meta.insert(
                "bytes_discarded".into(),
                MetaValue::Int(s.bytes_discarded as i64),
            );
            meta.insert("resyncs".into(), MetaValue::Int(s.resyncs as i64));
            meta.insert("reconnects".into(), MetaValue::Int(self.reconnects as i64));
            ctx.send_raw("raw", array, meta);
        }
        for f in &out.force {
            ctx.send("force", f)?;
        }
        Ok(())
    }
}

impl Node for GloveNode {
    fn on_input(&mut self, _: &mut Ctx, input: &str, _: &Message) -> feelforce_node::Result<Flow> {
        match input {
            "rezero" => {
                self.proc.rezero();
                tracing::info!("re-zeroing the force baseline");
            }
            "stop" => {
                tracing::info!("stop: the glove's port closes");
                return Ok(Flow::Stop);
            }
            _ => {}
        }
        Ok(Flow::Continue)
    }

    fn on_input_closed(&mut self, _: &mut Ctx, input: &str) -> feelforce_node::Result<Flow> {
        // a collection session ended (or died): nothing records the glove any more
        Ok(if input == "stop" {
            Flow::Stop
        } else {
            Flow::Continue
        })
    }

    fn produce(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<Next> {
        let (_, rx) = self.port.get_or_insert_with(|| {
            let (tx, rx) = mpsc::channel();
            // the port thread stamps arrivals on the host's clock: the glove is a device
            let reader = PortReader::spawn(&self.cfg, tx, feelforce_node::host_monotonic_ns);
            (reader, rx)
        });
        let event = rx.recv_timeout(Duration::from_millis(20));
        match event {
            Ok(PortEvent::Bytes { data, stamp_ns }) => self.bytes(ctx, &data, stamp_ns)?,
            Ok(PortEvent::Opened { count }) => {
                if count > 1 {
                    self.reconnects += 1;
                    self.proc.reconnected();
                    tracing::warn!(port = %self.cfg.port.display(), reconnects = self.reconnects, "port reopened");
                } else {
                    tracing::info!(port = %self.cfg.port.display(), format = ?self.cfg.format, "reading AnySkin");
                }
            }
            Ok(PortEvent::Lost(why)) => tracing::warn!("AnySkin port lost ({why}); reopening"),
            Ok(PortEvent::Failed(why)) => return Err(NodeError::fatal(GloveError::Port(why))),
            Ok(PortEvent::Ended) | Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Ok(Next::Done);
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
        if self.last_log.elapsed() > Duration::from_secs(5) {
            let s = self.proc.stats();
            tracing::info!(
                frames = s.frames,
                rejected = s.rejected(),
                resyncs = s.resyncs,
                reconnects = self.reconnects,
                "glove"
            );
            self.last_log = Instant::now();
        }
        Ok(Next::Now)
    }

    fn finish(&mut self, _: &mut Ctx) -> feelforce_node::Result<()> {
        if let Some((reader, _)) = self.port.take() {
            reader.stop();
        }
        let s = self.proc.stats();
        tracing::info!(
            frames = s.frames,
            rejected_non_finite = s.rejected_non_finite,
            rejected_temperature = s.rejected_temperature,
            rejected_field = s.rejected_field,
            rejected_malformed = s.rejected_malformed,
            resyncs = s.resyncs,
            bytes_discarded = s.bytes_discarded,
            reconnects = self.reconnects,
            "glove-source done"
        );
        Ok(())
    }
}

impl NodeDef for GloveNode {
    type Config = Config;
    const NAME: &'static str = "ff-glove-source";
    const ABOUT: &'static str = "an AnySkin board's serial bytes -> magnetometer frames and a force stream (garbage resynchronised, reconnects survived)";
    const SOURCE: bool = true;

    fn inputs() -> Vec<Port> {
        vec![
            Port::any(
                "rezero",
                "any message: re-take the force baseline from the next frames",
            ),
            Port::any(
                "stop",
                "any message, or its sender ending (a collection session): close the port and end",
            ),
        ]
    }
    fn outputs() -> Vec<Port> {
        vec![
            Port::of::<AnySkinFrame>("raw", "magnetometer frames; metadata: parser counters"),
            Port::of::<ForceSample>("force", "the estimated force"),
        ]
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        let proc = GloveProcessor::new(&cfg).map_err(|e| NodeError::config(Self::NAME, e))?;
        Ok(GloveNode {
            cfg,
            proc,
            port: None,
            reconnects: 0,
            last_log: Instant::now(),
        })
    }
}
