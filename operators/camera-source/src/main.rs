//! `ff-camera-source`: the dora node around [`feelforce_camera_source::CameraSource`].
//! Output `image`; metadata key `dropped_frames` carries the running count of frames a live
//! camera dropped.

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use feelforce_camera_source::{CameraSource, Config};
use feelforce_dora::dora_node_api::{DoraNode, Event, StopCause};
use feelforce_schemas::{ArrowMessage, MetaValue};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-camera-source", run)
}

fn run() -> anyhow::Result<()> {
    let cfg = Config::parse();
    let mut source = CameraSource::open(cfg.clone())?;
    let (mut node, mut events) = DoraNode::init_from_env().context("connecting to dora")?;
    tracing::info!(source = %source.spec(), camera = %cfg.camera_id, "capturing");
    let mut sent = 0u64;
    loop {
        if let Ok(Event::Stop(StopCause::Manual)) = events.try_recv() {
            break;
        }
        let Some(frame) = source.next(feelforce_dora::monotonic_ns)? else {
            break;
        };
        if frame.dropped_before > 0 {
            tracing::warn!(camera = %cfg.camera_id, dropped = frame.dropped_before, total = frame.dropped_total, "camera dropped frames");
        }
        let (array, mut meta) = frame.image.to_arrow()?;
        meta.insert(
            "dropped_frames".into(),
            MetaValue::Int(frame.dropped_total as i64),
        );
        feelforce_dora::send_array(&mut node, "image", array, &meta)?;
        sent += 1;
        if sent.is_multiple_of(300) {
            tracing::info!(camera = %cfg.camera_id, frames = sent, dropped = frame.dropped_total, "camera");
        }
    }
    tracing::info!(camera = %cfg.camera_id, frames = sent, loops = source.loops(), "camera-source done");
    Ok(())
}
