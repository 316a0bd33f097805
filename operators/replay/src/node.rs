//! The replay as a node: one output per recorded topic the graph declares, each message when
//! its recorded time comes (scaled by the speed) on the graph's clock. A reader thread owns
//! the mapped file and walks it ahead of the sends.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Instant;

use feelforce_node::{Ctx, Flow, Message, Next, Node, NodeDef, NodeError, Port, PortKind};

use crate::{Config, Outgoing, Pacer, Recording, ReplayItem, ReplayStats};

enum Feed {
    Item(ReplayItem),
    End(ReplayStats),
}

/// `ff-replay`.
pub struct ReplayNode {
    cfg: Config,
    feed: mpsc::Receiver<Feed>,
    pending: Option<Outgoing>,
    pacer: Pacer,
    declared: Option<HashSet<String>>,
    undeclared: HashSet<String>,
    range: Option<(u64, u64)>,
    last_progress: Option<Instant>,
    stats: Option<ReplayStats>,
}

impl ReplayNode {
    fn progress(&mut self, log_time: u64, force: bool) {
        let (Some(file), Some((t0, t1))) = (&self.cfg.progress_file, self.range) else {
            return;
        };
        if !force
            && self
                .last_progress
                .is_some_and(|t| t.elapsed().as_millis() < 200)
        {
            return;
        }
        self.last_progress = Some(Instant::now());
        write_progress(file, log_time.saturating_sub(t0), t1.saturating_sub(t0));
    }
}

impl Node for ReplayNode {
    fn on_input(&mut self, _: &mut Ctx, _: &str, _: &Message) -> feelforce_node::Result<Flow> {
        Ok(Flow::Continue)
    }

    fn declared_outputs(&mut self, outputs: &[String]) {
        self.declared = Some(outputs.iter().cloned().collect());
    }

    fn produce(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<Next> {
        loop {
            let m = match self.pending.take() {
                Some(m) => m,
                None => match self.feed.recv() {
                    Ok(Feed::Item(ReplayItem::Problem(p))) => {
                        tracing::error!("{}: {p}", self.cfg.path.display());
                        continue;
                    }
                    Ok(Feed::Item(ReplayItem::Message(m))) => m,
                    Ok(Feed::End(stats)) => {
                        self.stats = Some(stats);
                        return Ok(Next::Done);
                    }
                    Err(_) => return Ok(Next::Done),
                },
            };
            if self
                .declared
                .as_ref()
                .is_some_and(|d| !d.contains(&m.topic))
            {
                if self.undeclared.insert(m.topic.clone()) {
                    tracing::warn!(topic = %m.topic, "recorded topic is not an output of this node in the dataflow: not replayed");
                }
                continue;
            }
            let due = self.pacer.due_ns(m.log_time, ctx.now_ns());
            if due > ctx.now_ns() {
                self.pending = Some(m);
                return Ok(Next::At(due));
            }
            let log_time = m.log_time;
            let mut meta = m.meta;
            if self.cfg.restamp {
                meta.insert(
                    feelforce_schemas::meta::keys::STAMP_NS.into(),
                    feelforce_schemas::MetaValue::Int(ctx.now_ns()),
                );
            }
            ctx.send_raw(m.topic, m.array, meta);
            self.progress(log_time, false);
            // one message per call: the runner hands out inputs and the clock in between
            return Ok(Next::Now);
        }
    }

    fn finish(&mut self, _: &mut Ctx) -> feelforce_node::Result<()> {
        if let Some((_, t1)) = self.range {
            self.progress(t1, true);
        }
        let Some(stats) = &self.stats else {
            tracing::info!("replay stopped before the end of the recording");
            return Ok(());
        };
        tracing::info!(sent = ?stats.sent, skipped = stats.skipped, problems = stats.problems.len(), "replay finished");
        if self.cfg.strict && !stats.problems.is_empty() {
            return Err(NodeError::Fatal(format!(
                "{} is damaged ({} problems, first {}); FF_REPLAY_STRICT is set",
                self.cfg.path.display(),
                stats.problems.len(),
                stats.problems[0]
            )));
        }
        Ok(())
    }
}

impl NodeDef for ReplayNode {
    type Config = Config;
    const NAME: &'static str = "ff-replay";
    const ABOUT: &'static str =
        "an MCAP recording's feelforce channels back onto the graph's edges, paced as recorded";
    const SOURCE: bool = true;

    fn inputs() -> Vec<Port> {
        Vec::new()
    }
    fn outputs() -> Vec<Port> {
        Vec::new()
    }
    fn any_outputs() -> Option<PortKind> {
        Some(PortKind::Any)
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        let config_err = |e: crate::ReplayError| NodeError::config(Self::NAME, e);
        cfg.validate().map_err(config_err)?;
        let recording = Recording::open(&cfg.path).map_err(config_err)?;
        // a file that is not MCAP fails here, before the graph starts
        drop(
            recording
                .replay(cfg.topics.as_deref())
                .map_err(config_err)?,
        );
        let range = recording.time_range_ns();
        let (tx, feed) = mpsc::sync_channel(256);
        let topics = cfg.topics.clone();
        std::thread::Builder::new()
            .name("replay-reader".into())
            .spawn(move || {
                let Ok(mut replay) = recording.replay(topics.as_deref()) else {
                    return;
                };
                for item in replay.by_ref() {
                    if tx.send(Feed::Item(item)).is_err() {
                        return;
                    }
                }
                let _ = tx.send(Feed::End(replay.stats().clone()));
            })
            .map_err(|e| NodeError::Fatal(format!("starting the reader thread: {e}")))?;
        Ok(ReplayNode {
            pacer: Pacer::new(cfg.speed),
            cfg,
            feed,
            pending: None,
            declared: None,
            undeclared: HashSet::new(),
            range,
            last_progress: None,
            stats: None,
        })
    }
}

/// Best effort: a progress file that cannot be written is not the replay's problem.
fn write_progress(file: &Path, done_ns: u64, total_ns: u64) {
    let tmp: PathBuf = file.with_extension("tmp");
    let text = format!(
        "{:.3} {:.3}\n",
        done_ns as f64 * 1e-9,
        total_ns as f64 * 1e-9
    );
    if std::fs::write(&tmp, text).is_ok() {
        let _ = std::fs::rename(&tmp, file);
    }
}
