//! `ff-force-controller`: the dora node around [`feelforce_force_controller::ForceController`].

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use feelforce_dora::dora_node_api::{DoraNode, Event};
use feelforce_force_controller::{Config, ForceController, Output};
use feelforce_schemas::{ForceSample, GripperCommand};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-force-controller", run)
}

fn run() -> anyhow::Result<()> {
    let mut ctl = ForceController::new(Config::parse())?;
    let (mut node, mut events) = DoraNode::init_from_env().context("connecting to dora")?;
    while let Some(event) = events.recv() {
        let out = match event {
            Event::Input { id, metadata, data } => match id.as_str() {
                // A malformed message is reported and skipped: the controller keeps its limits.
                "policy" => match feelforce_dora::decode::<GripperCommand>(&id, &metadata, &data) {
                    Ok(cmd) => ctl.on_policy(&cmd, feelforce_dora::monotonic_ns()),
                    Err(e) => {
                        tracing::error!("{e}; ignored");
                        continue;
                    }
                },
                "force" => match feelforce_dora::decode::<ForceSample>(&id, &metadata, &data) {
                    Ok(f) => ctl.on_force(&f),
                    Err(e) => {
                        tracing::error!("{e}; ignored");
                        continue;
                    }
                },
                other => {
                    tracing::warn!(
                        input = other,
                        "unknown input ignored (expected policy, force)"
                    );
                    continue;
                }
            },
            Event::Stop(_) => break,
            _ => continue,
        };
        for o in out {
            match o {
                Output::Gripper(g) => feelforce_dora::send(&mut node, "gripper", &g)?,
                Output::Event(e) => {
                    if e.event != feelforce_schemas::ControllerEventKind::Trace {
                        tracing::info!(
                            event = e.event.as_str(),
                            target = e.target_force,
                            force = e.measured_force,
                            width_m = e.gripper_width_m,
                            "force controller"
                        );
                    }
                    feelforce_dora::send(&mut node, "events", &e)?;
                }
            }
        }
    }
    Ok(())
}
