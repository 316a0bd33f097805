//! `ff-dataset-writer`: the dora node around [`feelforce_dataset_writer::write_dataset`].
//! Inputs: `state` (robot_state), `object_points` (points_3d), `force` (optional). Use
//! `queue_policy: backpressure` on every input: nothing may be lost. The dataset is written when
//! the inputs close (end of the replayed demonstration).

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use feelforce_dataset_writer::{Config, Episode, write_dataset};
use feelforce_dora::dora_node_api::{DoraNode, Event};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-dataset-writer", run)
}

fn run() -> anyhow::Result<()> {
    let cfg = Config::parse();
    cfg.validate()?;
    let (_node, mut events) = DoraNode::init_from_env().context("connecting to dora")?;
    let mut ep = Episode::default();
    // Stop may precede queued inputs (dora 1.1): drain until the stream ends.
    while let Some(event) = events.recv() {
        let Event::Input { id, metadata, data } = event else {
            continue;
        };
        let r = match id.as_str() {
            "state" => feelforce_dora::decode(&id, &metadata, &data).map(|s| ep.states.push(s)),
            "object_points" => {
                feelforce_dora::decode(&id, &metadata, &data).map(|o| ep.objects.push(o))
            }
            "force" => feelforce_dora::decode(&id, &metadata, &data).map(|f| ep.forces.push(f)),
            other => {
                tracing::warn!(input = other, "unknown input ignored");
                Ok(())
            }
        };
        if let Err(e) = r {
            tracing::error!("{e}");
        }
    }
    let report = write_dataset(&cfg, &mut ep)?;
    tracing::info!(out = %cfg.out.display(), ?report, "dataset written");
    Ok(())
}
