//! `ff-replay`: the dora node around [`feelforce_replay::Replay`].
//! Declare one output per recorded topic you want (the topic is the recorder's input id).

use std::collections::HashSet;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use feelforce_dora::dora_node_api::DoraNode;
use feelforce_dora::dora_node_api::dora_core::config::DataId;
use feelforce_replay::{Config, Pacer, Recording, ReplayItem};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-replay", run)
}

fn run() -> anyhow::Result<()> {
    let cfg = Config::parse();
    cfg.validate()?;
    let recording = Recording::open(&cfg.path)?;
    let mut replay = recording.replay(cfg.topics.as_deref())?;
    let (mut node, _events) = DoraNode::init_from_env().context("connecting to dora")?;
    let mut pacer = Pacer::new(cfg.speed);
    let mut undeclared = HashSet::new();
    for item in replay.by_ref() {
        match item {
            ReplayItem::Problem(p) => tracing::error!("{}: {p}", cfg.path.display()),
            ReplayItem::Message(m) => {
                if !node.validate_output(&DataId::from(m.topic.clone())) {
                    if undeclared.insert(m.topic.clone()) {
                        tracing::warn!(topic = %m.topic, "recorded topic is not an output of this node in the dataflow: not replayed");
                    }
                    continue;
                }
                std::thread::sleep(pacer.wait(m.log_time, Instant::now()));
                feelforce_dora::send_array(&mut node, &m.topic, m.array, &m.meta)?;
            }
        }
    }
    let stats = replay.stats();
    tracing::info!(sent = ?stats.sent, skipped = stats.skipped, problems = stats.problems.len(), "replay finished");
    if cfg.strict && !stats.problems.is_empty() {
        anyhow::bail!(
            "{} is damaged ({} problems, first {}); FF_REPLAY_STRICT is set",
            cfg.path.display(),
            stats.problems.len(),
            stats.problems[0]
        );
    }
    Ok(())
}
