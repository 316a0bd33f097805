//! # feelforce-nodes: every node the in-process runner and the dataflow checks know
//!
//! [`Nodes`] maps a YAML `path` (the binary's name) to the node's [`Spec`] and builds it from
//! its `env:`. A dataflow whose nodes are all here runs in one process
//! ([`feelforce_graph::run`]) as it runs under dora, each node through the same `NodeDef`.

use std::path::Path;

pub mod manifest;

use feelforce_camera_source::CameraNode;
use feelforce_dataset_writer::WriterNode;
use feelforce_estop::EStopNode;
use feelforce_force_controller::ForceController;
use feelforce_foxglove_bridge::BridgeNode;
use feelforce_franka_sink::SinkNode;
use feelforce_gap_filler::GapFillerNode;
use feelforce_glove_source::GloveNode;
use feelforce_graph::Registry;
use feelforce_keypoint_detector::DetectorNode;
use feelforce_node::{Env, Node, NodeDef, Result, Spec};
use feelforce_point_tracker::TrackerNode;
use feelforce_policy_node::PolicyNode;
use feelforce_recorder::RecorderNode;
use feelforce_replay::ReplayNode;
use feelforce_retargeter::RetargetNode;
use feelforce_session::node::SessionNode;
use feelforce_sim_node::SimNode;
use feelforce_synthetic_source::SyntheticSource;
use feelforce_triangulator::Triangulator;
use feelforce_view::ViewNode;

/// The registry of feelforce's nodes.
#[derive(Debug, Clone, Copy, Default)]
pub struct Nodes;

fn boxed<N: NodeDef>(env: &Env, base: &Path) -> Result<Box<dyn Node>> {
    N::from_env(env, base).map(|n| Box::new(n) as Box<dyn Node>)
}

type Entry = (fn() -> Spec, fn(&Env, &Path) -> Result<Box<dyn Node>>);

fn entries() -> [(&'static str, Entry); 19] {
    [
        (
            SimNode::NAME,
            (<SimNode as NodeDef>::spec, boxed::<SimNode>),
        ),
        (
            Triangulator::NAME,
            (Triangulator::spec, boxed::<Triangulator>),
        ),
        (PolicyNode::NAME, (PolicyNode::spec, boxed::<PolicyNode>)),
        (
            ForceController::NAME,
            (ForceController::spec, boxed::<ForceController>),
        ),
        (SinkNode::NAME, (SinkNode::spec, boxed::<SinkNode>)),
        (
            RecorderNode::NAME,
            (RecorderNode::spec, boxed::<RecorderNode>),
        ),
        (
            RetargetNode::NAME,
            (RetargetNode::spec, boxed::<RetargetNode>),
        ),
        (
            GapFillerNode::NAME,
            (GapFillerNode::spec, boxed::<GapFillerNode>),
        ),
        (WriterNode::NAME, (WriterNode::spec, boxed::<WriterNode>)),
        (TrackerNode::NAME, (TrackerNode::spec, boxed::<TrackerNode>)),
        (
            DetectorNode::NAME,
            (DetectorNode::spec, boxed::<DetectorNode>),
        ),
        (CameraNode::NAME, (CameraNode::spec, boxed::<CameraNode>)),
        (GloveNode::NAME, (GloveNode::spec, boxed::<GloveNode>)),
        (ReplayNode::NAME, (ReplayNode::spec, boxed::<ReplayNode>)),
        (
            SyntheticSource::NAME,
            (SyntheticSource::spec, boxed::<SyntheticSource>),
        ),
        (SessionNode::NAME, (SessionNode::spec, boxed::<SessionNode>)),
        (ViewNode::NAME, (ViewNode::spec, boxed::<ViewNode>)),
        (EStopNode::NAME, (EStopNode::spec, boxed::<EStopNode>)),
        (BridgeNode::NAME, (BridgeNode::spec, boxed::<BridgeNode>)),
    ]
}

impl Nodes {
    /// Every spec, in a fixed order.
    pub fn specs() -> Vec<Spec> {
        entries().iter().map(|(_, (spec, _))| spec()).collect()
    }
}

impl Registry for Nodes {
    fn spec(&self, name: &str) -> Option<Spec> {
        entries()
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, (spec, _))| spec())
    }

    fn build(&self, name: &str, env: &Env, base: &Path) -> Option<Result<Box<dyn Node>>> {
        entries()
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, (_, build))| build(env, base))
    }
}
