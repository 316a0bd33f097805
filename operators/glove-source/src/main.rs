//! `ff-glove-source`: the dora node around [`feelforce_glove_source`]. Outputs `raw`
//! (`anyskin_frame`) and `force`; input `rezero` (any payload) re-takes the baseline.

use std::process::ExitCode;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use feelforce_dora::dora_node_api::{DoraNode, Event, StopCause};
use feelforce_glove_source::{Config, GloveError, GloveProcessor, PortEvent, PortReader};
use feelforce_schemas::{ArrowMessage, MetaValue};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-glove-source", run)
}

fn run() -> anyhow::Result<()> {
    let cfg = Config::parse();
    let mut proc = GloveProcessor::new(&cfg)?;
    let (mut node, mut events) = DoraNode::init_from_env().context("connecting to dora")?;
    let (tx, rx) = mpsc::channel();
    let reader = PortReader::spawn(&cfg, tx, feelforce_dora::monotonic_ns);
    let mut reconnects = 0u64;
    let mut last_log = Instant::now();
    let result = loop {
        match rx.recv_timeout(Duration::from_millis(20)) {
            Ok(PortEvent::Bytes { data, stamp_ns }) => {
                let out = proc.push(&data, stamp_ns);
                let s = proc.stats();
                for frame in &out.raw {
                    let (array, mut meta) = frame.to_arrow()?;
                    meta.insert(
                        "frames_rejected".into(),
                        MetaValue::Int(s.rejected() as i64),
                    );
                    meta.insert(
                        "bytes_discarded".into(),
                        MetaValue::Int(s.bytes_discarded as i64),
                    );
                    meta.insert("resyncs".into(), MetaValue::Int(s.resyncs as i64));
                    meta.insert("reconnects".into(), MetaValue::Int(reconnects as i64));
                    feelforce_dora::send_array(&mut node, "raw", array, &meta)?;
                }
                for f in &out.force {
                    feelforce_dora::send(&mut node, "force", f)?;
                }
            }
            Ok(PortEvent::Opened { count }) => {
                if count > 1 {
                    reconnects += 1;
                    proc.reconnected();
                    tracing::warn!(port = %cfg.port.display(), reconnects, "port reopened");
                } else {
                    tracing::info!(port = %cfg.port.display(), format = ?cfg.format, "reading AnySkin");
                }
            }
            Ok(PortEvent::Lost(why)) => tracing::warn!("AnySkin port lost ({why}); reopening"),
            Ok(PortEvent::Failed(why)) => break Err(GloveError::Port(why).into()),
            Ok(PortEvent::Ended) | Err(mpsc::RecvTimeoutError::Disconnected) => break Ok(()),
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
        let mut stop = false;
        while let Ok(ev) = events.try_recv() {
            match ev {
                Event::Input { id, .. } if id.as_str() == "rezero" => {
                    proc.rezero();
                    tracing::info!("re-zeroing the force baseline");
                }
                // The rezero input closing is no reason to stop reading the glove.
                Event::Stop(StopCause::AllInputsClosed) => {
                    tracing::debug!("inputs closed; still reading")
                }
                Event::Stop(_) => stop = true,
                _ => {}
            }
        }
        if last_log.elapsed() > Duration::from_secs(5) {
            let s = proc.stats();
            tracing::info!(
                frames = s.frames,
                rejected = s.rejected(),
                resyncs = s.resyncs,
                reconnects,
                "glove"
            );
            last_log = Instant::now();
        }
        if stop {
            break Ok(());
        }
    };
    reader.stop();
    let s = proc.stats();
    tracing::info!(
        frames = s.frames,
        rejected_non_finite = s.rejected_non_finite,
        rejected_temperature = s.rejected_temperature,
        rejected_field = s.rejected_field,
        rejected_malformed = s.rejected_malformed,
        resyncs = s.resyncs,
        bytes_discarded = s.bytes_discarded,
        reconnects,
        "glove-source done"
    );
    result
}
