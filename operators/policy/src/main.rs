//! `ff-policy`: the dora node around [`feelforce_policy_node::PolicyNode`].
//!
//! Inputs: `robot_state` (RobotState), `object_points` (Points3d, when the model has object
//! points), `force` (fingertip ForceSample, optional), `tick` (optional timer when
//! FF_POLICY_TRIGGER=tick; with FF_POLICY_TRIGGER=object_points each new object_points steps it), `reset` (any message: new episode). Outputs: `ee_pose` (EePose),
//! `gripper_command` (GripperCommand), `chunk` (ActionChunk, the raw prediction).

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use feelforce_dora::dora_node_api::{DoraNode, Event};
use feelforce_policy_node::{Config, PolicyNode};
use feelforce_schemas::{ForceSample, Points3d, RobotState};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-policy", run)
}

fn run() -> anyhow::Result<()> {
    let mut policy = PolicyNode::new(Config::parse())?;
    let card = policy.card().clone();
    tracing::info!(
        action_space = card.model.action_space.name(),
        robot_points = card.model.robot_points,
        object_points = card.model.object_points,
        history = card.model.history,
        chunk = card.model.chunk,
        step = card.step,
        "policy loaded"
    );
    let (mut node, mut events) = DoraNode::init_from_env().context("connecting to dora")?;
    let mut robot_gone = false;
    while let Some(event) = events.recv() {
        let action = match event {
            Event::Input { id, metadata, data } => {
                let result = match id.as_str() {
                    "robot_state" => feelforce_dora::decode::<RobotState>(&id, &metadata, &data)
                        .map_err(anyhow::Error::from)
                        .and_then(|s| Ok(policy.on_robot_state(&s)?)),
                    "object_points" => feelforce_dora::decode::<Points3d>(&id, &metadata, &data)
                        .map_err(anyhow::Error::from)
                        .and_then(|p| Ok(policy.on_object_points(&p)?)),
                    "force" => feelforce_dora::decode::<ForceSample>(&id, &metadata, &data)
                        .map(|f| {
                            policy.on_force(&f);
                            None
                        })
                        .map_err(anyhow::Error::from),
                    "tick" if robot_gone => {
                        tracing::info!("robot_state closed: the robot's node ended; stopping");
                        break;
                    }
                    "tick" => Ok(policy.step(feelforce_dora::monotonic_ns())?),
                    "reset" => {
                        policy.reset();
                        tracing::info!("policy reset: history and votes cleared");
                        Ok(None)
                    }
                    other => {
                        tracing::warn!(
                            input = other,
                            "unknown input ignored (expected robot_state, object_points, force, tick, reset)"
                        );
                        Ok(None)
                    }
                };
                match result {
                    Ok(a) => a,
                    // A bad observation is reported and skipped; nothing is sent for it.
                    Err(e) => {
                        tracing::error!("{e:#}; skipped");
                        None
                    }
                }
            }
            // dora may announce the stop before the queued inputs are delivered: drain them,
            // the loop ends when the event stream does.
            Event::Stop(_) => None,
            // The robot's node ended. Stepped by robot states, the node ends by itself once
            // every input is closed; stepped by a timer it would run on, so it stops at the
            // next tick (dora may announce the close before the last queued states, which
            // are still handled until then).
            Event::InputClosed { id } if id.as_str() == "robot_state" => {
                robot_gone = true;
                None
            }
            _ => None,
        };
        if let Some(a) = action {
            feelforce_dora::send(&mut node, "ee_pose", &a.pose)?;
            feelforce_dora::send(&mut node, "gripper_command", &a.gripper)?;
            feelforce_dora::send(&mut node, "chunk", &a.chunk)?;
        }
    }
    Ok(())
}
