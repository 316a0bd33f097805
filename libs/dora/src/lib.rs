//! # feelforce-dora: schemas messages on dora edges
//!
//! The only place where feelforce touches dora's types: converting dora's
//! `MetadataParameters` to and from [`feelforce_schemas::Meta`], sending and receiving
//! [`ArrowMessage`]s, the host monotonic clock that stamps captures, and logging set-up for
//! node binaries. Operators' `main.rs` use it so their `lib.rs` stays dora-free.
#![warn(missing_docs)]

use dora_node_api::arrow_v59::array::ArrayRef;
use dora_node_api::dora_core::config::DataId;
use dora_node_api::{DoraArray, DoraNode, Metadata, MetadataParameters, Parameter};
use feelforce_schemas::{ArrowMessage, Meta, MetaValue, SchemaError};

pub use dora_node_api;

mod runner;
pub use runner::{run, serve};

/// Errors of the glue.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GlueError {
    /// The payload or its metadata does not fit the schema.
    #[error("input `{input}`: {source}")]
    Schema {
        /// Input id.
        input: String,
        /// The schema error.
        source: SchemaError,
    },
    /// Encoding an outgoing message failed.
    #[error("output `{output}`: {source}")]
    Encode {
        /// Output id.
        output: String,
        /// The schema error.
        source: SchemaError,
    },
    /// dora refused to send.
    #[error("output `{output}`: dora: {reason}")]
    Send {
        /// Output id.
        output: String,
        /// dora's error text.
        reason: String,
    },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, GlueError>;

/// dora parameters -> feelforce metadata. Timestamps become RFC 3339 strings.
pub fn meta_from_params(params: &MetadataParameters) -> Meta {
    params
        .iter()
        .map(|(k, v)| {
            let mv = match v {
                Parameter::Bool(b) => MetaValue::Bool(*b),
                Parameter::Integer(i) => MetaValue::Int(*i),
                Parameter::Float(f) => MetaValue::Float(*f),
                Parameter::String(s) => MetaValue::Str(s.clone()),
                Parameter::ListInt(l) => MetaValue::IntList(l.clone()),
                Parameter::ListFloat(l) => MetaValue::FloatList(l.clone()),
                Parameter::ListString(l) => MetaValue::StrList(l.clone()),
                Parameter::Timestamp(t) => MetaValue::Str(t.to_rfc3339()),
                // `Parameter` may grow; keep the value readable rather than dropping it.
                #[allow(unreachable_patterns)]
                other => MetaValue::Str(format!("{other:?}")),
            };
            (k.clone(), mv)
        })
        .collect()
}

/// feelforce metadata -> dora parameters.
pub fn params_from_meta(meta: &Meta) -> MetadataParameters {
    meta.iter()
        .map(|(k, v)| {
            let p = match v {
                MetaValue::Bool(b) => Parameter::Bool(*b),
                MetaValue::Int(i) => Parameter::Integer(*i),
                MetaValue::Float(f) => Parameter::Float(*f),
                MetaValue::Str(s) => Parameter::String(s.clone()),
                MetaValue::IntList(l) => Parameter::ListInt(l.clone()),
                MetaValue::FloatList(l) => Parameter::ListFloat(l.clone()),
                MetaValue::StrList(l) => Parameter::ListString(l.clone()),
            };
            (k.clone(), p)
        })
        .collect()
}

/// Decodes an input as message kind `M`.
pub fn decode<M: ArrowMessage>(input: &DataId, metadata: &Metadata, data: &DoraArray) -> Result<M> {
    let meta = meta_from_params(&metadata.parameters);
    M::from_arrow(data.as_array().as_ref(), &meta).map_err(|source| GlueError::Schema {
        input: input.to_string(),
        source,
    })
}

/// Sends a raw Arrow array with feelforce metadata.
pub fn send_array(node: &mut DoraNode, output: &str, array: ArrayRef, meta: &Meta) -> Result<()> {
    node.send_output(
        DataId::from(output.to_owned()),
        params_from_meta(meta),
        array,
    )
    .map_err(|e| GlueError::Send {
        output: output.to_owned(),
        reason: e.to_string(),
    })
}

/// Encodes and sends a message.
pub fn send<M: ArrowMessage>(node: &mut DoraNode, output: &str, msg: &M) -> Result<()> {
    let (array, meta) = msg.to_arrow().map_err(|source| GlueError::Encode {
        output: output.to_owned(),
        source,
    })?;
    send_array(node, output, array, &meta)
}

/// Encodes and sends a message it consumes (an image's pixels move into the Arrow buffer
/// instead of being copied).
pub fn send_owned<M: ArrowMessage>(node: &mut DoraNode, output: &str, msg: M) -> Result<()> {
    let (array, meta) = msg.into_arrow().map_err(|source| GlueError::Encode {
        output: output.to_owned(),
        source,
    })?;
    send_array(node, output, array, &meta)
}

/// The sender's dora timestamp in nanoseconds since the UNIX epoch.
pub fn dora_time_ns(metadata: &Metadata) -> u64 {
    let d = metadata.timestamp().get_time().to_duration();
    d.as_nanos().min(u64::MAX as u128) as u64
}

/// Now on the host monotonic clock (`CLOCK_MONOTONIC`), nanoseconds: the clock of `stamp_ns`.
pub fn monotonic_ns() -> i64 {
    feelforce_node::host_monotonic_ns()
}

/// Now on the system clock, nanoseconds since the UNIX epoch (0 if the clock is before 1970).
pub fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// An error and its causes on one line, each cause only once (many of our errors already
/// quote their source in their message). Node binaries print this and exit non-zero.
pub fn report(err: &(dyn std::error::Error + 'static)) -> String {
    let mut out = err.to_string();
    let mut cause = err.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !out.contains(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
        cause = c.source();
    }
    out
}

/// The `main` of every node binary: sets up logging, runs `run`, and on error prints
/// `<name>: <error with causes>` once and exits 1.
pub fn node_main<E>(
    name: &str,
    run: impl FnOnce() -> std::result::Result<(), E>,
) -> std::process::ExitCode
where
    E: AsRef<dyn std::error::Error + Send + Sync + 'static>,
{
    init_logging();
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {}", report(e.as_ref()));
            std::process::ExitCode::FAILURE
        }
    }
}

/// Logging for node binaries: to stderr (dora collects it), level from `RUST_LOG`
/// (default `info`).
pub fn init_logging() {
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .try_init();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metadata_converts_both_ways_without_loss() {
        let mut meta = Meta::new();
        meta.insert("a".into(), MetaValue::Int(3));
        meta.insert("b".into(), MetaValue::Str("bgr8".into()));
        meta.insert("c".into(), MetaValue::FloatList(vec![0.5, -1.0]));
        meta.insert("d".into(), MetaValue::Bool(false));
        meta.insert("e".into(), MetaValue::StrList(vec!["x".into()]));
        meta.insert("f".into(), MetaValue::IntList(vec![1, 2]));
        meta.insert("g".into(), MetaValue::Float(2.5));
        assert_eq!(meta_from_params(&params_from_meta(&meta)), meta);
    }

    #[test]
    fn report_names_each_cause_once() {
        #[derive(Debug, thiserror::Error)]
        #[error("outer: {source}")]
        struct Outer {
            source: std::io::Error,
        }
        let e = Outer {
            source: std::io::Error::other("disk full"),
        };
        assert_eq!(report(&e), "outer: disk full");
    }

    #[test]
    fn monotonic_clock_moves_forward() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(a > 0 && b >= a);
    }
}
