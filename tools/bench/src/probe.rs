//! `ff-bench-probe`: a listening node for pipeline latency. For every input it notes the input
//! id, the message's capture stamp (`stamp_ns` metadata, host monotonic clock) and its receive
//! time on the same clock, and at the end writes them to `FF_BENCH_RESULT` as JSON
//! (`{"inputs": {"<id>": [[stamp_ns, recv_ns], ...]}}`). It decodes nothing else, so it adds
//! no work to the pipeline beyond one more subscriber.

use std::collections::BTreeMap;
use std::process::ExitCode;

use feelforce_dora::dora_node_api::{DoraNode, Event, Parameter};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-bench-probe", run)
}

fn run() -> anyhow::Result<()> {
    let result = std::env::var("FF_BENCH_RESULT")
        .map_err(|_| anyhow::anyhow!("FF_BENCH_RESULT (output JSON path) is not set"))?;
    let (_node, mut events) = DoraNode::init_from_env()?;
    let mut seen: BTreeMap<String, Vec<[i64; 2]>> = BTreeMap::new();
    let mut unstamped = 0u64;
    while let Some(event) = events.recv() {
        // `Stop` can overtake queued inputs: keep receiving until the stream ends.
        if let Event::Input { id, metadata, .. } = event {
            let recv = feelforce_dora::monotonic_ns();
            match metadata
                .parameters
                .get(feelforce_schemas::meta::keys::STAMP_NS)
            {
                Some(Parameter::Integer(stamp)) => {
                    seen.entry(id.to_string()).or_default().push([*stamp, recv])
                }
                _ => unstamped += 1,
            }
        }
    }
    let json = serde_json::json!({ "inputs": seen, "unstamped": unstamped });
    std::fs::write(&result, json.to_string())?;
    Ok(())
}
