//! `ff-triangulator`: the dora node around [`feelforce_triangulator::Triangulator`].
//! Inputs: `keypoints_2d` from each camera (any input ids). Output: `points` (`points_3d`).

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use feelforce_dora::dora_node_api::{DoraNode, Event};
use feelforce_schemas::Keypoints2d;
use feelforce_triangulator::{Config, Triangulator};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-triangulator", run)
}

fn run() -> anyhow::Result<()> {
    let cfg = Config::parse();
    let mut tri = Triangulator::new(&cfg)?;
    let (mut node, mut events) = DoraNode::init_from_env().context("connecting to dora")?;
    while let Some(event) = events.recv() {
        let Event::Input { id, metadata, data } = event else {
            continue;
        };
        let kp: Keypoints2d = match feelforce_dora::decode(&id, &metadata, &data) {
            Ok(k) => k,
            Err(e) => {
                tracing::error!("{e}");
                continue;
            }
        };
        match tri.push(kp) {
            Ok(Some(points)) => feelforce_dora::send(&mut node, "points", &points)?,
            Ok(None) => {}
            Err(e) => tracing::error!(input = %id, "{e}"),
        }
    }
    Ok(())
}
