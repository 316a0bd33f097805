//! `ff-retargeter`: the dora node around [`feelforce_retargeter::RetargetNode`].
//! Inputs: `hand` (`points_3d`, mediapipe21 or ftf9), `force` (`force`). Output: `state`
//! (`robot_state`).

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use feelforce_dora::dora_node_api::{DoraNode, Event};
use feelforce_retargeter::{Config, Outcome, RetargetNode};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-retargeter", run)
}

fn run() -> anyhow::Result<()> {
    let mut core = RetargetNode::new(&Config::parse())?;
    let (mut node, mut events) = DoraNode::init_from_env().context("connecting to dora")?;
    let mut skipped = 0u64;
    while let Some(event) = events.recv() {
        let outcomes = match event {
            Event::Input { id, metadata, data } => match id.as_str() {
                "hand" => match feelforce_dora::decode(&id, &metadata, &data) {
                    Ok(h) => core.push_hand(h),
                    Err(e) => {
                        tracing::error!("{e}");
                        continue;
                    }
                },
                "force" => match feelforce_dora::decode(&id, &metadata, &data) {
                    Ok(f) => core.push_force(f),
                    Err(e) => {
                        tracing::error!("{e}");
                        continue;
                    }
                },
                other => {
                    tracing::warn!(input = other, "unknown input (expected `hand` or `force`)");
                    continue;
                }
            },
            Event::InputClosed { id } if id.as_str() == "force" => core.flush(),
            _ => continue,
        };
        for o in outcomes {
            match o {
                Outcome::State(s) => feelforce_dora::send(&mut node, "state", &s)?,
                Outcome::Skipped { stamp_ns, reason } => {
                    skipped += 1;
                    tracing::warn!(stamp_ns, "hand frame skipped: {reason}");
                }
            }
        }
    }
    // Frames still waiting for force when the stream ended: send what can be sent.
    for o in core.flush() {
        if let Outcome::State(s) = o
            && let Err(e) = feelforce_dora::send(&mut node, "state", &s)
        {
            tracing::warn!("final frame not sent: {e}");
        }
    }
    tracing::info!(skipped, "retargeter finished");
    Ok(())
}
