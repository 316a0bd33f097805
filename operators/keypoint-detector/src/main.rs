//! `ff-keypoint-detector`: the dora node around [`feelforce_keypoint_detector::Workers`].
//! Inputs: images of any input id (the camera is the image's `frame_id`), `reset` (any payload:
//! forget tracked hands). Output: `keypoints` (`keypoints_2d`, point set `mediapipe21` or `ftf9`).
//!
//! Threads: one reads dora events, the workers detect (one per camera), this one sends the
//! results as soon as they are ready.

use std::process::ExitCode;
use std::sync::mpsc;

use anyhow::Context;
use clap::Parser;
use feelforce_dora::dora_node_api::{DoraNode, Event};
use feelforce_keypoint_detector::{Config, WorkerResult, Workers};
use feelforce_schemas::Image;

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-keypoint-detector", run)
}

enum Msg {
    Image(String, Image),
    Reset,
    Closed,
    Done(WorkerResult),
}

fn run() -> anyhow::Result<()> {
    let cfg = Config::parse();
    let (tx, rx) = mpsc::channel::<Msg>();
    let (res_tx, res_rx) = mpsc::channel::<WorkerResult>();
    // Models open before dora: a missing model or runtime fails here, with the set-up command.
    let mut workers = Workers::new(&cfg, res_tx)?;
    tracing::info!(point_set = %cfg.point_set, mode = %cfg.mode, complexity = %cfg.complexity, workers = cfg.workers, "detecting hand keypoints");
    let (mut node, mut events) = DoraNode::init_from_env().context("connecting to dora")?;
    let ev_tx = tx.clone();
    std::thread::spawn(move || {
        // Stop may arrive before queued inputs (dora 1.1): drain until the stream ends.
        while let Some(event) = events.recv() {
            let Event::Input { id, metadata, data } = event else {
                continue;
            };
            let msg = if id.as_str() == "reset" {
                Msg::Reset
            } else {
                match feelforce_dora::decode::<Image>(&id, &metadata, &data) {
                    Ok(i) => Msg::Image(id.to_string(), i),
                    Err(e) => {
                        tracing::error!("{e}");
                        continue;
                    }
                }
            };
            if ev_tx.send(msg).is_err() {
                return;
            }
        }
        let _ = ev_tx.send(Msg::Closed);
    });
    std::thread::spawn(move || {
        for r in res_rx {
            if tx.send(Msg::Done(r)).is_err() {
                return;
            }
        }
    });
    let send = |node: &mut DoraNode, (id, r): WorkerResult| -> anyhow::Result<()> {
        match r {
            Ok(points) => feelforce_dora::send(node, "keypoints", &points)?,
            Err(e) if e.is_fatal() => return Err(e.into()),
            Err(e) => tracing::error!(input = %id, "{e}"),
        }
        Ok(())
    };
    let mut totals = std::collections::BTreeMap::new();
    let mut palm_runs = 0;
    loop {
        match rx.recv() {
            Ok(Msg::Image(id, image)) => workers.push(id, image)?,
            Ok(Msg::Reset) => {
                let (c, p) = workers.finish();
                merge(&mut totals, c);
                palm_runs += p;
                tracing::info!("reset: hands are detected afresh on the next frames");
            }
            Ok(Msg::Done(r)) => send(&mut node, r)?,
            Ok(Msg::Closed) | Err(_) => break,
        }
    }
    // inputs are done: let the workers finish their queues, then send what is left (the
    // channel ends once the workers and the forwarding thread have dropped their senders)
    let (c, p) = workers.finish();
    merge(&mut totals, c);
    palm_runs += p;
    drop(workers);
    for msg in rx {
        if let Msg::Done(r) = msg {
            send(&mut node, r)?;
        }
    }
    for (camera, (frames, hands)) in &totals {
        tracing::info!(%camera, frames, hands, "keypoint-detector done");
    }
    tracing::info!(palm_detections = palm_runs, "keypoint-detector done");
    Ok(())
}

fn merge(
    into: &mut std::collections::BTreeMap<String, (u64, u64)>,
    from: std::collections::BTreeMap<String, (u64, u64)>,
) {
    for (k, (a, b)) in from {
        let e = into.entry(k).or_default();
        e.0 += a;
        e.1 += b;
    }
}
