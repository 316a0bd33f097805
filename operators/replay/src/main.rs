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
    // progress for a supervising tool (feelforce preprocess): "<replayed s> <total s>"
    let progress_file = std::env::var_os("FF_REPLAY_PROGRESS_FILE").map(std::path::PathBuf::from);
    let range = recording.time_range_ns();
    let mut last_progress = Instant::now();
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
                let log_time = m.log_time;
                feelforce_dora::send_array(&mut node, &m.topic, m.array, &m.meta)?;
                if let (Some(file), Some((t0, t1))) = (&progress_file, range)
                    && last_progress.elapsed().as_millis() >= 200
                {
                    last_progress = Instant::now();
                    write_progress(file, log_time.saturating_sub(t0), t1.saturating_sub(t0));
                }
            }
        }
    }
    if let (Some(file), Some((t0, t1))) = (&progress_file, range) {
        write_progress(file, t1 - t0, t1 - t0);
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

/// Best effort: a progress file that cannot be written is not the replay's problem.
fn write_progress(file: &std::path::Path, done_ns: u64, total_ns: u64) {
    let tmp = file.with_extension("tmp");
    let text = format!(
        "{:.3} {:.3}\n",
        done_ns as f64 * 1e-9,
        total_ns as f64 * 1e-9
    );
    if std::fs::write(&tmp, text).is_ok() {
        let _ = std::fs::rename(&tmp, file);
    }
}
