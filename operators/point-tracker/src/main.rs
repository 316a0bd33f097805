//! `ff-point-tracker`: the dora node around [`feelforce_point_tracker::SceneTracker`].
//! Inputs: images of any input id (the camera is the image's `frame_id`), `reset` (any payload:
//! start over, e.g. between episodes). Output: `points` (`keypoints_2d`, point set `scene`).

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use feelforce_dora::dora_node_api::{DoraNode, Event};
use feelforce_point_tracker::{Config, SceneTracker};
use feelforce_schemas::Image;

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-point-tracker", run)
}

fn run() -> anyhow::Result<()> {
    let cfg = Config::parse();
    let mut tracker = SceneTracker::new(cfg.clone())?;
    tracing::info!(annotation = %cfg.annotation.display(), points = ?tracker.names(), backend = ?cfg.backend, "tracking scene points");
    let (mut node, mut events) = DoraNode::init_from_env().context("connecting to dora")?;
    let mut frames = 0u64;
    // Stop may arrive before queued inputs (dora 1.1): drain until the stream ends.
    while let Some(event) = events.recv() {
        let Event::Input { id, metadata, data } = event else {
            continue;
        };
        if id.as_str() == "reset" {
            tracker.reset();
            tracing::info!("reset: tracks start over on the next frames");
            continue;
        }
        let image: Image = match feelforce_dora::decode(&id, &metadata, &data) {
            Ok(i) => i,
            Err(e) => {
                tracing::error!("{e}");
                continue;
            }
        };
        match tracker.push(&image) {
            Ok(points) => {
                feelforce_dora::send(&mut node, "points", &points)?;
                frames += 1;
            }
            // A model or annotation that cannot work is fatal; a bad frame is not.
            Err(e) if e.is_fatal() => return Err(e.into()),
            Err(e) => tracing::error!(input = %id, "{e}"),
        }
    }
    let review = tracker.review();
    if !review.is_empty() {
        tracing::warn!(
            count = review.len(),
            "propagated points need review: fix them with `feelforce annotate --load`"
        );
    }
    tracing::info!(frames, "point-tracker done");
    Ok(())
}
