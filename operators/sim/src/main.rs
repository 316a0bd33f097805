//! `ff-sim`: the dora node around [`feelforce_sim_node::SimNode`].
//! Inputs: `tick` (a dora timer: one physics tick each), `pose` (ee targets, base frame),
//! `gripper` (gripper commands). Outputs: `robot_state`, `camera_1`, `camera_2` (images),
//! `skin` (AnySkin frames), `force` (the fingertip force), `scene_keypoints` (with a task),
//! `hand_keypoints` (human mode).

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use feelforce_dora::dora_node_api::{DoraNode, Event};
use feelforce_schemas::{EePose, GripperCommand};
use feelforce_sim_node::{Clock, Config, SimNode};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-sim", run)
}

fn run() -> anyhow::Result<()> {
    let cfg = Config::parse();
    let mut sim = SimNode::new(cfg)?;
    let (mut node, mut events) = DoraNode::init_from_env().context("connecting to dora")?;
    let mut seq = 0i64;
    let t0_ns = feelforce_dora::monotonic_ns();
    while let Some(event) = events.recv() {
        let Event::Input { id, metadata, data } = event else {
            continue;
        };
        match id.as_str() {
            "tick" => {
                let stamp = match sim.config().clock {
                    Clock::Host => feelforce_dora::monotonic_ns(),
                    Clock::Sim => {
                        t0_ns + ((sim.time_s() + sim.config().tick_s) * 1e9).round() as i64
                    }
                };
                let out = sim.tick(stamp, seq)?;
                seq += 1;
                if let Some(s) = &out.state {
                    feelforce_dora::send(&mut node, "robot_state", s)?;
                }
                for img in out.images {
                    let output = img.header.frame_id.clone();
                    feelforce_dora::send_owned(&mut node, &output, img)?;
                }
                if let Some(s) = &out.skin {
                    feelforce_dora::send(&mut node, "skin", s)?;
                }
                if let Some(f) = &out.force {
                    feelforce_dora::send(&mut node, "force", f)?;
                }
                for k in &out.scene_keypoints {
                    feelforce_dora::send(&mut node, "scene_keypoints", k)?;
                }
                for k in &out.hand_keypoints {
                    feelforce_dora::send(&mut node, "hand_keypoints", k)?;
                }
                if sim.finished() {
                    tracing::info!(simulated_s = sim.time_s(), "the trial is over");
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
    if let Some(end) = sim.trial_end()? {
        tracing::info!(task = %end.task, seed = end.seed, outcome = end.outcome.name(), max_force_n = end.max_force_n, "trial");
        if let Some(path) = &sim.config().outcome_file {
            std::fs::write(path, end.to_json() + "\n")
                .with_context(|| format!("writing FF_SIM_OUTCOME_FILE {}", path.display()))?;
        }
    }
    Ok(())
}
