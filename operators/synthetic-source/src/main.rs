//! `ff-synthetic-source`: the dora node around [`feelforce_synthetic_source::Source`].

use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use feelforce_dora::dora_node_api::{DoraNode, Event};
use feelforce_synthetic_source::{Config, Source};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-synthetic-source", run)
}

fn run() -> anyhow::Result<()> {
    let mut source = Source::new(Config::parse())?;
    let (mut node, mut events) = DoraNode::init_from_env().context("connecting to dora")?;
    while !source.done() {
        if let Ok(Event::Stop(_)) = events.try_recv() {
            break;
        }
        std::thread::sleep(source.wait(Instant::now()));
        let (array, meta) = source.next_message(feelforce_dora::monotonic_ns())?;
        feelforce_dora::send_array(&mut node, "out", array, &meta)?;
    }
    Ok(())
}
