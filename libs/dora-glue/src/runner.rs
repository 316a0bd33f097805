//! The one dora runner of every feelforce node: a [`NodeDef`] as a dora process.

use std::process::ExitCode;
use std::time::Duration;

use dora_node_api::dora_core::config::DataId;
use dora_node_api::{DoraNode, Event, EventStream};
use feelforce_node::{Ctx, Flow, Message, Node, NodeDef, NodeError, Spec, check_kind};

use crate::{meta_from_params, monotonic_ns, params_from_meta, report};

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
        dora.send_output(
            DataId::from(output.to_owned()),
            params_from_meta(&msg.meta),
            msg.data,
        )
        .map_err(|e| NodeError::Fatal(format!("output `{output}`: dora: {e}")))?;
    }
    Ok(())
}

/// Drives `node` with dora's events until the stream ends or the node stops: inputs checked
/// against the spec (unknown ids and wrong kinds are reported and skipped), a bad message
/// skipped with its error, `Stop` drained (dora 1.1 may announce it before inputs still
/// queued), [`Node::on_idle`] every [`Node::idle_ms`], [`Node::finish`] at the end.
pub fn serve<N: Node>(
    mut node: N,
    spec: &Spec,
    mut dora: DoraNode,
    mut events: EventStream,
) -> Result<(), NodeError> {
    let idle = node.idle_ms().map(Duration::from_millis);
    let mut result = Ok(());
    loop {
        let event = match idle {
            Some(d) => match events.recv_timeout(d) {
                // a timeout comes back as an error event
                Some(Event::Error(_)) => {
                    let mut ctx = Ctx::new(monotonic_ns()).with_log_ns(crate::unix_ns());
                    let flow = node.on_idle(&mut ctx);
                    flush(&mut dora, &mut ctx)?;
                    match flow {
                        Ok(Flow::Continue) => continue,
                        Ok(Flow::Stop) => break,
                        Err(e) => {
                            result = Err(e);
                            break;
                        }
                    }
                }
                other => other,
            },
            None => events.recv(),
        };
        for (input, dropped) in events.drain_drop_counts() {
            if dropped > 0 {
                node.on_dropped(input.as_str(), dropped);
            }
        }
        let Some(event) = event else { break };
        let mut ctx = Ctx::new(monotonic_ns()).with_log_ns(crate::unix_ns());
        let flow = match event {
            Event::Input { id, metadata, data } => {
                let Some(kind) = spec.input(id.as_str()) else {
                    tracing::warn!(
                        input = %id,
                        "unknown input ignored (expected {})",
                        spec.input_ids()
                    );
                    continue;
                };
                let msg = Message {
                    data: data.as_array().clone(),
                    meta: meta_from_params(&metadata.parameters),
                    sent_ns: crate::dora_time_ns(&metadata),
                };
                check_kind(id.as_str(), kind, &msg)
                    .and_then(|()| node.on_input(&mut ctx, id.as_str(), &msg))
            }
            Event::InputClosed { id } => node.on_input_closed(&mut ctx, id.as_str()),
            // drain: the loop ends when the event stream does
            Event::Stop(cause) => {
                tracing::debug!(?cause, "stop received; draining");
                Ok(Flow::Continue)
            }
            _ => Ok(Flow::Continue),
        };
        let stop = match flow {
            Ok(Flow::Continue) => false,
            Ok(Flow::Stop) => true,
            Err(e) if e.is_recoverable() => {
                tracing::error!("{e}; skipped");
                false
            }
            Err(e) => {
                result = Err(e);
                true
            }
        };
        flush(&mut dora, &mut ctx)?;
        if stop {
            break;
        }
    }
    let mut ctx = Ctx::new(monotonic_ns()).with_log_ns(crate::unix_ns());
    let end = node.finish(&mut ctx);
    let sent = flush(&mut dora, &mut ctx);
    result.and(end).and(sent)
}
