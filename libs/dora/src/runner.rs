//! The one dora runner of every feelforce node: a [`NodeDef`] as a dora process.

use std::process::ExitCode;
use std::time::Duration;

use dora_node_api::{DoraNode, Event, EventStream, StopCause, TryRecvError};
use feelforce_node::{Ctx, Flow, Message, Next, Node, NodeDef, NodeError, Spec, check_kind};

use crate::{meta_from_params, monotonic_ns, report};

/// The `main` of a node binary: logging, the configuration from the process environment
/// (the YAML's `env:`) and the command line (`args:`, which wins; relative paths against the
/// working folder, where dora starts nodes),
/// then [`serve`]; on error prints `<name>: <error with causes>` and exits 1.
pub fn run<N: NodeDef>() -> ExitCode {
    crate::init_logging();
    let env = feelforce_node::process_env();
    let args: Vec<std::ffi::OsString> = std::env::args_os().skip(1).collect();
    let result = N::from_env_and_args(&env, &args, std::path::Path::new(".")).and_then(|node| {
        let (dora, events) = DoraNode::init_from_env()
            .map_err(|e| NodeError::Fatal(format!("connecting to dora: {e}")))?;
        serve(node, &N::spec(), dora, events)
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{}: {}", N::NAME, report(&e));
            ExitCode::FAILURE
        }
    }
}

fn flush(dora: &mut DoraNode, ctx: &mut Ctx) -> Result<(), NodeError> {
    for (output, msg) in ctx.take() {
        crate::send_array(dora, &output, msg.data, &msg.meta).map_err(NodeError::fatal)?;
    }
    Ok(())
}

/// Tells the node how many messages of each input dora dropped since the last call.
fn report_drops<N: Node>(node: &mut N, events: &mut EventStream) {
    for (input, dropped) in events.drain_drop_counts() {
        if dropped > 0 {
            node.on_dropped(input.as_str(), dropped);
        }
    }
}

fn live_ctx() -> Ctx {
    Ctx::live(monotonic_ns(), crate::unix_ns())
}

/// One dora event for the node: inputs checked against the spec (unknown ids and wrong
/// kinds reported and skipped), `Stop` drained (dora 1.1 may announce it before inputs still
/// queued). `None`: the event asks nothing of the node.
fn on_event<N: Node>(
    node: &mut N,
    spec: &Spec,
    ctx: &mut Ctx,
    event: Event,
) -> Option<Result<Flow, NodeError>> {
    match event {
        Event::Input { id, metadata, data } => {
            let Some(kind) = spec.input(id.as_str()) else {
                tracing::warn!(
                    input = %id,
                    "unknown input ignored (expected {})",
                    spec.input_ids()
                );
                return None;
            };
            let msg = Message {
                data: data.as_array().clone(),
                meta: meta_from_params(&metadata.parameters),
                sent_ns: crate::dora_time_ns(&metadata),
            };
            Some(
                check_kind(id.as_str(), kind, &msg)
                    .and_then(|()| node.on_input(ctx, id.as_str(), &msg)),
            )
        }
        Event::InputClosed { id } => Some(node.on_input_closed(ctx, id.as_str())),
        // a source goes on producing when its (optional) inputs close
        Event::Stop(StopCause::AllInputsClosed) if spec.source => None,
        // a source stops at dora's stop; any other node drains: its loop ends with the stream
        Event::Stop(cause) => {
            tracing::debug!(?cause, "stop received");
            spec.source.then_some(Ok(Flow::Stop))
        }
        _ => None,
    }
}

/// What became of one call: stop or go on; a recoverable error is logged and skipped, any
/// other is kept in `result`.
fn settle(flow: Result<Flow, NodeError>, result: &mut Result<(), NodeError>) -> bool {
    match flow {
        Ok(Flow::Continue) => false,
        Ok(Flow::Stop) => true,
        Err(e) if e.is_recoverable() => {
            tracing::error!("{e}; skipped");
            false
        }
        Err(e) => {
            *result = Err(e);
            true
        }
    }
}

/// Drives `node` with dora's events until the stream ends or the node stops: see
/// [`on_event`]; [`Node::on_idle`] every [`Node::idle_ms`]; a source's [`Node::produce`]
/// between events, at the time it asks; [`Node::finish`] at the end.
pub fn serve<N: Node>(
    mut node: N,
    spec: &Spec,
    mut dora: DoraNode,
    mut events: EventStream,
) -> Result<(), NodeError> {
    let declared: Vec<String> = dora
        .node_config()
        .outputs
        .iter()
        .map(|o| o.to_string())
        .collect();
    // dora's testing mode declares none: then the node does not filter
    if !declared.is_empty() {
        node.declared_outputs(&declared);
    }
    let inputs: Vec<String> = dora
        .node_config()
        .inputs
        .keys()
        .map(|i| i.to_string())
        .collect();
    if !inputs.is_empty() {
        node.declared_inputs(&inputs)?;
    }
    let mut result = Ok(());
    if spec.source {
        serve_source(&mut node, spec, &mut dora, &mut events, &mut result)?;
    } else {
        serve_inputs(&mut node, spec, &mut dora, &mut events, &mut result)?;
    }
    let mut ctx = live_ctx();
    let end = node.finish(&mut ctx);
    let sent = flush(&mut dora, &mut ctx);
    result.and(end).and(sent)
}

fn serve_inputs<N: Node>(
    node: &mut N,
    spec: &Spec,
    dora: &mut DoraNode,
    events: &mut EventStream,
    result: &mut Result<(), NodeError>,
) -> Result<(), NodeError> {
    let idle = node.idle_ms().map(Duration::from_millis);
    loop {
        let event = match idle {
            Some(d) => match events.recv_timeout(d) {
                // a timeout comes back as an error event
                Some(Event::Error(_)) => {
                    let mut ctx = live_ctx();
                    let flow = node.on_idle(&mut ctx);
                    flush(dora, &mut ctx)?;
                    if settle(flow, result) {
                        return Ok(());
                    }
                    continue;
                }
                other => other,
            },
            None => events.recv(),
        };
        report_drops(node, events);
        let Some(event) = event else {
            return Ok(());
        };
        let mut ctx = live_ctx();
        let stop = on_event(node, spec, &mut ctx, event).is_some_and(|f| settle(f, result));
        flush(dora, &mut ctx)?;
        if stop {
            return Ok(());
        }
    }
}

fn serve_source<N: Node>(
    node: &mut N,
    spec: &Spec,
    dora: &mut DoraNode,
    events: &mut EventStream,
    result: &mut Result<(), NodeError>,
) -> Result<(), NodeError> {
    let mut stream_open = true;
    let mut due: Option<i64> = None;
    loop {
        // the inputs first: everything waiting, then (while the source is not due) whatever
        // arrives until it is
        while stream_open {
            let wait_ns = due.map_or(0, |t| t - monotonic_ns());
            let event = if wait_ns > 0 {
                match events.recv_timeout(Duration::from_nanos(wait_ns as u64)) {
                    Some(Event::Error(_)) => break,
                    other => other,
                }
            } else {
                match events.try_recv() {
                    Ok(e) => Some(e),
                    Err(TryRecvError::Empty) => break,
                    Err(_) => None,
                }
            };
            report_drops(node, events);
            let Some(event) = event else {
                stream_open = false;
                break;
            };
            let mut ctx = live_ctx();
            let stop = on_event(node, spec, &mut ctx, event).is_some_and(|f| settle(f, result));
            flush(dora, &mut ctx)?;
            if stop {
                return Ok(());
            }
        }
        if let Some(t) = due {
            let wait_ns = t - monotonic_ns();
            if wait_ns > 0 {
                std::thread::sleep(Duration::from_nanos(wait_ns as u64));
            }
        }
        let mut ctx = live_ctx();
        let next = node.produce(&mut ctx);
        flush(dora, &mut ctx)?;
        match next {
            Ok(Next::Now) => due = None,
            Ok(Next::At(t)) => due = Some(t),
            Ok(Next::Done) => return Ok(()),
            Err(e) => {
                if settle(Err(e), result) {
                    return Ok(());
                }
                due = None;
            }
        }
    }
}
