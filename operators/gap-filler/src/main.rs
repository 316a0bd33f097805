//! `ff-gap-filler`: buffers keypoint messages (any input id) and, when every input has ended,
//! sends them gap-filled on `keypoints`.

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use feelforce_dora::dora_node_api::{DoraNode, Event};
use feelforce_gap_filler::{Config, GapFiller};
use feelforce_schemas::Keypoints2d;

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-gap-filler", run)
}

fn run() -> anyhow::Result<()> {
    let cfg = Config::parse();
    let params = cfg.gap_fill();
    // check the parameters before any data arrives
    feelforce_hands::fill_gaps(&mut [], &params)?;
    let (mut node, mut events) = DoraNode::init_from_env().context("connecting to dora")?;
    let mut filler = GapFiller::default();
    while let Some(event) = events.recv() {
        let Event::Input { id, metadata, data } = event else {
            continue;
        };
        match feelforce_dora::decode::<Keypoints2d>(&id, &metadata, &data) {
            Ok(k) => filler
                .push(k, cfg.max_messages)
                .map_err(anyhow::Error::msg)?,
            Err(e) => tracing::error!("{e}"),
        }
    }
    let (out, reports) = filler.finish(&params)?;
    for ((camera, set), r) in &reports {
        tracing::info!(%camera, point_set = %set, outliers = r.outliers, filled = r.filled, missing = r.missing, "gap filling");
    }
    for k in &out {
        feelforce_dora::send(&mut node, "keypoints", k)?;
    }
    tracing::info!(messages = out.len(), "gap-filler done");
    Ok(())
}
