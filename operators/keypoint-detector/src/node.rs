//! The detector as a node: images of any input id -> `keypoints` per camera; `reset`
//! forgets tracked hands. With `FF_DETECTOR_WORKERS` = 1 it detects on the node's own thread
//! (each result sent in the same call: deterministic, what the in-process runner wants); with
//! more, one worker thread per camera and results sent as soon as they are ready.

use std::collections::BTreeMap;
use std::sync::mpsc;

use feelforce_node::{Ctx, Flow, Message, Node, NodeDef, NodeError, Port, PortKind};
use feelforce_schemas::{ArrowMessage, Image, Keypoints2d};

use crate::{Config, KeypointDetector, KeypointDetectorError, WorkerResult, Workers};

// one per node: the size difference costs nothing
#[allow(clippy::large_enum_variant)]
enum Engine {
    Inline(KeypointDetector),
    Pool(Workers, mpsc::Receiver<WorkerResult>),
}

/// `ff-keypoint-detector`.
pub struct DetectorNode {
    engine: Engine,
    totals: BTreeMap<String, (u64, u64)>,
    palm_runs: u64,
}

fn outcome(ctx: &mut Ctx, (input, r): WorkerResult) -> feelforce_node::Result<()> {
    match r {
        Ok(points) => ctx.send("keypoints", &points),
        Err(e) if e.is_fatal() => Err(NodeError::fatal(e)),
        // a bad frame is reported and skipped
        Err(e) => {
            tracing::error!(input = %input, "{e}");
            Ok(())
        }
    }
}

impl DetectorNode {
    /// Sends what the workers have finished.
    fn ready(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<()> {
        if let Engine::Pool(_, rx) = &self.engine {
            let done: Vec<WorkerResult> = rx.try_iter().collect();
            for r in done {
                outcome(ctx, r)?;
            }
        }
        Ok(())
    }

    /// Waits for the queued frames, sends their results, adds up the counts.
    fn settle(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<()> {
        match &mut self.engine {
            Engine::Inline(det) => {
                merge(&mut self.totals, std::mem::take(det.counts_mut()));
            }
            Engine::Pool(workers, _) => {
                let (c, p) = workers.finish();
                merge(&mut self.totals, c);
                self.palm_runs += p;
            }
        }
        self.ready(ctx)
    }
}

impl Node for DetectorNode {
    fn on_input(
        &mut self,
        ctx: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        if input == "reset" {
            self.settle(ctx)?;
            if let Engine::Inline(det) = &mut self.engine {
                det.reset();
            }
            tracing::info!("reset: hands are detected afresh on the next frames");
            return Ok(Flow::Continue);
        }
        let image: Image = msg.decode(input)?;
        match &mut self.engine {
            Engine::Inline(det) => {
                let r = det.push(&image);
                outcome(ctx, (input.to_owned(), r))?;
            }
            Engine::Pool(workers, _) => {
                workers
                    .push(input.to_owned(), image)
                    .map_err(NodeError::fatal)?;
                self.ready(ctx)?;
            }
        }
        Ok(Flow::Continue)
    }

    fn idle_ms(&self) -> Option<u64> {
        matches!(self.engine, Engine::Pool(..)).then_some(2)
    }

    fn on_idle(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<Flow> {
        self.ready(ctx)?;
        Ok(Flow::Continue)
    }

    fn finish(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<()> {
        self.settle(ctx)?;
        if let Engine::Inline(det) = &self.engine {
            self.palm_runs += det.palm_runs();
        }
        for (camera, (frames, hands)) in &self.totals {
            tracing::info!(%camera, frames, hands, "keypoint-detector done");
        }
        tracing::info!(palm_detections = self.palm_runs, "keypoint-detector done");
        Ok(())
    }
}

fn merge(into: &mut BTreeMap<String, (u64, u64)>, from: BTreeMap<String, (u64, u64)>) {
    for (k, (a, b)) in from {
        let e = into.entry(k).or_default();
        e.0 += a;
        e.1 += b;
    }
}

impl NodeDef for DetectorNode {
    type Config = Config;
    const NAME: &'static str = "ff-keypoint-detector";
    const ABOUT: &'static str = "camera images (any input ids) -> 2D hand keypoints per camera (MediaPipe's palm and landmark models on ONNX Runtime)";

    fn inputs() -> Vec<Port> {
        vec![Port::any("reset", "any message: forget tracked hands")]
    }
    fn any_inputs() -> Option<PortKind> {
        Some(PortKind::Message(Image::KIND))
    }
    fn outputs() -> Vec<Port> {
        vec![Port::of::<Keypoints2d>(
            "keypoints",
            "frame_id = camera; invisible rows when no hand",
        )]
    }
    fn extra_env() -> Vec<feelforce_node::EnvVar> {
        vec![feelforce_node::EnvVar::process(
            "ORT_DYLIB_PATH",
            "ONNX Runtime's library, loaded once per process (.env.sh sets it)",
        )]
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        let config_err = |e: KeypointDetectorError| NodeError::config(Self::NAME, e);
        // models open here: a missing model or runtime fails before the graph starts
        let engine = if cfg.workers == 1 {
            Engine::Inline(KeypointDetector::new(&cfg).map_err(config_err)?)
        } else {
            let (tx, rx) = mpsc::channel();
            Engine::Pool(Workers::new(&cfg, tx).map_err(config_err)?, rx)
        };
        tracing::info!(point_set = %cfg.point_set, mode = %cfg.mode, complexity = %cfg.complexity, workers = cfg.workers, "detecting hand keypoints");
        Ok(DetectorNode {
            engine,
            totals: BTreeMap::new(),
            palm_runs: 0,
        })
    }
}
