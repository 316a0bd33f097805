//! `ff-bench-sink`: the raw baseline consumer. Counts inputs and bytes and, at the end, writes
//! `{"messages", "bytes", "first_ns", "last_ns"}` (receive times, UNIX ns) to `FF_BENCH_RESULT`.
//! It does nothing else with the data, so it measures dora's own transport.

use std::process::ExitCode;

use feelforce_dora::dora_node_api::{DoraNode, Event};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-bench-sink", run)
}

fn run() -> anyhow::Result<()> {
    let result = std::env::var("FF_BENCH_RESULT")
        .map_err(|_| anyhow::anyhow!("FF_BENCH_RESULT (output JSON path) is not set"))?;
    let (_node, mut events) = DoraNode::init_from_env()?;
    let (mut messages, mut bytes, mut first, mut last) = (0u64, 0u64, 0u64, 0u64);
    while let Some(event) = events.recv() {
        // `Stop` can overtake queued inputs: keep receiving until the stream ends.
        if let Event::Input { data, .. } = event {
            let now = feelforce_dora::unix_ns();
            if messages == 0 {
                first = now;
            }
            last = now;
            messages += 1;
            bytes += data
                .as_array()
                .to_data()
                .buffers()
                .iter()
                .map(|b| b.len() as u64)
                .sum::<u64>();
        }
    }
    let json = serde_json::json!({"messages": messages, "bytes": bytes, "first_ns": first, "last_ns": last});
    std::fs::write(&result, json.to_string())?;
    Ok(())
}
