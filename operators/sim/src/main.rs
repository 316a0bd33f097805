//! `ff-sim`: the dora node around [`feelforce_sim_node::SimNode`].
//! Inputs: `tick` (a dora timer: one physics tick each), `pose` (ee targets, base frame),
//! `gripper` (gripper commands). Outputs: `robot_state`, `camera_1`, `camera_2` (images),
//! `skin` (AnySkin frames), `force` (the fingertip force).

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use feelforce_dora::dora_node_api::{DoraNode, Event};
use feelforce_schemas::{EePose, GripperCommand};
use feelforce_sim_node::{Config, SimNode};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-sim", run)
}

fn run() -> anyhow::Result<()> {
    let cfg = Config::parse();
    let mut sim = SimNode::new(cfg)?;
    let (mut node, mut events) = DoraNode::init_from_env().context("connecting to dora")?;
    let mut seq = 0i64;
    while let Some(event) = events.recv() {
        let Event::Input { id, metadata, data } = event else {
            continue;
        };
        match id.as_str() {
            "tick" => {
                let out = sim.tick(feelforce_dora::monotonic_ns(), seq)?;
                seq += 1;
                if let Some(s) = &out.state {
                    feelforce_dora::send(&mut node, "robot_state", s)?;
                }
                for img in &out.images {
                    let output = img.header.frame_id.clone();
                    feelforce_dora::send(&mut node, &output, img)?;
                }
                if let Some(s) = &out.skin {
                    feelforce_dora::send(&mut node, "skin", s)?;
                }
                if let Some(f) = &out.force {
                    feelforce_dora::send(&mut node, "force", f)?;
                }
                if sim.finished() {
                    tracing::info!(simulated_s = sim.time_s(), "FF_SIM_DURATION_S reached");
                    break;
                }
            }
            "pose" => match feelforce_dora::decode::<EePose>(&id, &metadata, &data) {
                Ok(p) => sim.on_pose(&p),
                Err(e) => tracing::error!("{e}"),
            },
            "gripper" => match feelforce_dora::decode::<GripperCommand>(&id, &metadata, &data) {
                Ok(g) => sim.on_gripper(&g),
                Err(e) => tracing::error!("{e}"),
            },
            other => tracing::warn!(input = other, "unknown input ignored"),
        }
    }
    Ok(())
}
