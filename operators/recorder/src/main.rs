//! `ff-recorder`: the dora node around [`feelforce_recorder::Recorder`].
//! Wire every input to record; give them `queue_policy: backpressure` (see the README).

use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use feelforce_dora::dora_node_api::{DoraNode, Event};
use feelforce_dora::{dora_time_ns, meta_from_params, unix_ns};
use feelforce_recorder::{Config, Recorder};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-recorder", run)
}

fn run() -> anyhow::Result<()> {
    let cfg = Config::parse();
    let mut rec = Recorder::open(&cfg)?;
    let (_node, mut events) = DoraNode::init_from_env().context("connecting to dora")?;
    tracing::info!(path = %cfg.path.display(), "recording");
    let tick = Duration::from_millis(cfg.flush_ms.clamp(10, 1000));
    loop {
        let event = events.recv_timeout(tick);
        for (input, dropped) in events.drain_drop_counts() {
            if dropped > 0 {
                rec.note_dropped(input.as_str(), dropped);
                tracing::error!(%input, dropped, "dora dropped messages before the recorder saw them: use queue_policy: backpressure");
            }
        }
        match event {
            Some(Event::Input { id, metadata, data }) => {
                let meta = meta_from_params(&metadata.parameters);
                let gap = rec.record(
                    id.as_str(),
                    data.as_array(),
                    &meta,
                    unix_ns(),
                    dora_time_ns(&metadata),
                )?;
                if gap > 0 {
                    tracing::warn!(input = %id, missing = gap, "gap in the sender's seq numbers");
                }
            }
            Some(Event::InputClosed { id }) => tracing::debug!(input = %id, "input closed"),
            // dora may deliver `Stop` ahead of inputs still queued (its scheduler reorders
            // events); keep receiving until the stream itself ends so nothing queued is lost.
            Some(Event::Stop(cause)) => tracing::debug!(?cause, "stop received; draining"),
            None => break,
            // Timeouts (`Event::Error`) and other events: just give the writer its tick.
            Some(_) => {}
        }
        rec.tick()?;
    }
    let counts = rec.finish()?;
    for (input, c) in &counts {
        tracing::info!(%input, received = c.received, missing = c.missing, dropped = c.dropped, "recorded");
    }
    Ok(())
}
