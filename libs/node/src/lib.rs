//! # feelforce-node: the one shape of a feelforce node
//!
//! Every operator's library implements [`Node`] (what it does with an input, with its
//! outputs and the graph's clock at hand) and [`NodeDef`] (its declared ports, its
//! configuration and how it is built from it). Nothing here knows dora: `feelforce-dora`'s
//! runner drives a node as a dora process, `feelforce-graph`'s runner drives the same node in
//! one process on a simulated clock, from the same dataflow YAML.
//!
//! The configuration is a clap `Parser` whose arguments name their environment variables
//! (`FF_<NODE>_*`); [`config_from_env`] parses it from an explicit map of the YAML's `env:`
//! (the process environment is never read by it), with paths resolved against the dataflow's
//! folder as dora does by running the node there. Each node then validates the whole
//! configuration in its `build`, before any work, with the messages of [`check`].
#![warn(missing_docs)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use arrow::array::{Array, ArrayRef, NullArray};
use feelforce_schemas::{ArrowMessage, Meta, SchemaError, declared_kind};

pub mod check;

/// Environment of a node: the YAML's `env:` (values as strings).
pub type Env = BTreeMap<String, String>;

/// Errors of a node, whichever runner drives it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NodeError {
    /// The configuration is invalid; the node cannot start.
    #[error("{node}: configuration: {reason}")]
    Config {
        /// The node's binary name.
        node: String,
        /// What is wrong and what to do.
        reason: String,
    },
    /// One input message is unusable (wrong kind, fails its schema, wrong size): the runner
    /// reports it and the node goes on without it.
    #[error("input `{input}`: {reason}")]
    Input {
        /// The input id.
        input: String,
        /// Why.
        reason: String,
    },
    /// Encoding an output failed.
    #[error("output `{output}`: {source}")]
    Encode {
        /// The output id.
        output: String,
        /// The schema's error.
        source: SchemaError,
    },
    /// The node cannot go on (a robot fault, a disk error): the run ends with this error.
    #[error("{0}")]
    Fatal(String),
}

impl NodeError {
    /// A fatal error from anything displayable.
    pub fn fatal(e: impl std::fmt::Display) -> Self {
        NodeError::Fatal(e.to_string())
    }
    /// A configuration `node` (its binary's name) cannot start with.
    pub fn config(node: &str, e: impl std::fmt::Display) -> Self {
        NodeError::Config {
            node: node.to_owned(),
            reason: e.to_string(),
        }
    }
    /// A bad input message.
    pub fn input(input: &str, e: impl std::fmt::Display) -> Self {
        NodeError::Input {
            input: input.to_owned(),
            reason: e.to_string(),
        }
    }
    /// Whether the runner should skip the message and go on.
    pub fn is_recoverable(&self) -> bool {
        matches!(self, NodeError::Input { .. })
    }
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, NodeError>;

/// One message on an edge: an Arrow payload and its feelforce metadata.
#[derive(Debug, Clone)]
pub struct Message {
    /// The payload.
    pub data: ArrayRef,
    /// Its metadata (`ff.kind`, the header).
    pub meta: Meta,
    /// When the sender sent it, nanoseconds of the graph's clock (dora: UNIX time of the
    /// sender's timestamp; in-process: the simulated clock).
    pub sent_ns: u64,
}

impl Message {
    /// A timer's tick (no payload).
    pub fn tick(sent_ns: u64) -> Self {
        Message {
            data: std::sync::Arc::new(NullArray::new(0)),
            meta: Meta::new(),
            sent_ns,
        }
    }

    /// Encodes `msg`.
    pub fn encode<M: ArrowMessage>(output: &str, msg: &M, sent_ns: u64) -> Result<Self> {
        let (data, meta) = msg.to_arrow().map_err(|source| NodeError::Encode {
            output: output.to_owned(),
            source,
        })?;
        Ok(Message {
            data,
            meta,
            sent_ns,
        })
    }

    /// Decodes the payload as `M`; an error names the input.
    pub fn decode<M: ArrowMessage>(&self, input: &str) -> Result<M> {
        M::from_arrow(self.data.as_ref(), &self.meta).map_err(|e| NodeError::input(input, e))
    }

    /// The kind the metadata declares (`ff.kind`).
    pub fn kind(&self) -> Option<&str> {
        declared_kind(&self.meta)
    }

    /// Whether the payload is empty (a timer tick, an "any message" trigger).
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }
}

/// The message kind a port carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PortKind {
    /// A feelforce message kind (`ArrowMessage::KIND`).
    Message(&'static str),
    /// Any message (the recorder, an e-stop or reset trigger).
    Any,
    /// A timer (`dora/timer/...`) or a clock's `tick` messages (ff-sim's `clock`: the
    /// simulated time in their stamps).
    Timer,
}

impl PortKind {
    /// Its name as node.yml files and errors write it.
    pub fn name(self) -> &'static str {
        match self {
            PortKind::Message(k) => k,
            PortKind::Any => "any",
            PortKind::Timer => "timer",
        }
    }
}

/// A declared input or output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Port {
    /// Its id in the YAML.
    pub id: &'static str,
    /// What it carries.
    pub kind: PortKind,
    /// What it is for.
    pub doc: &'static str,
}

impl Port {
    /// A port carrying message kind `M`.
    pub const fn of<M: ArrowMessage>(id: &'static str, doc: &'static str) -> Self {
        Port {
            id,
            kind: PortKind::Message(M::KIND),
            doc,
        }
    }
    /// A port carrying anything.
    pub const fn any(id: &'static str, doc: &'static str) -> Self {
        Port {
            id,
            kind: PortKind::Any,
            doc,
        }
    }
    /// A timer input.
    pub const fn timer(id: &'static str, doc: &'static str) -> Self {
        Port {
            id,
            kind: PortKind::Timer,
            doc,
        }
    }
}

/// What a node declares: the contract its YAML entries are checked against.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Spec {
    /// The binary's name (the YAML's `path`), e.g. `ff-force-controller`.
    pub name: &'static str,
    /// One line on what it does.
    pub about: &'static str,
    /// Its inputs.
    pub inputs: Vec<Port>,
    /// Whether inputs of any other id are accepted too (their kind: `any_input_kind`).
    pub any_inputs: Option<PortKind>,
    /// Its outputs.
    pub outputs: Vec<Port>,
    /// Whether outputs of any other id may be declared too (the replay: one per recorded
    /// topic), and what they carry.
    pub any_outputs: Option<PortKind>,
    /// Whether it produces on its own (a camera, the glove, a replay): runners call
    /// [`Node::produce`].
    pub source: bool,
    /// Its environment variables (from the configuration).
    pub env: Vec<EnvVar>,
}

/// One environment variable of a node's configuration.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnvVar {
    /// Its name.
    pub name: String,
    /// Its default, if any.
    pub default: Option<String>,
    /// Its help text.
    pub help: String,
    /// Whether it names a file or folder (relative values are against the dataflow's folder).
    pub path: bool,
    /// Whether it may name a file or folder, or something else (`FF_CAMERA_SOURCE`: a video,
    /// a folder of images, or a camera index): a relative value is against the dataflow's
    /// folder when a file or folder of that name is there (the argument's `value_hint` is
    /// `AnyPath`).
    pub maybe_path: bool,
    /// Whether the node reads it from the process environment, which every node of an
    /// in-process run shares (`ORT_DYLIB_PATH`): that runner refuses a YAML value that
    /// differs from the process's.
    pub process: bool,
    /// Its value's type as dora-hub's `dora-node.yml` writes it: `bool` (a flag), `int`,
    /// `float` or `string` (paths, lists, names).
    pub kind: &'static str,
    /// The values it takes, when they are a fixed set (a `ValueEnum`).
    pub choices: Vec<String>,
}

impl EnvVar {
    /// A variable the node reads from the process environment (see [`EnvVar::process`]).
    pub fn process(name: &str, help: &str) -> Self {
        EnvVar {
            name: name.into(),
            default: None,
            help: help.into(),
            path: true,
            maybe_path: false,
            process: true,
            kind: "string",
            choices: Vec::new(),
        }
    }
}

/// Whether `a` takes a path or something else (`value_hint = AnyPath` on a `String`).
/// The dora-hub type of `a`'s value (see [`EnvVar::kind`]).
fn value_kind(a: &clap::Arg) -> &'static str {
    use std::any::TypeId;
    if !a.get_action().takes_values() {
        return "bool";
    }
    if a.get_value_delimiter().is_some() {
        // a comma-separated list
        return "string";
    }
    let t = a.get_value_parser().type_id();
    let is = |id: TypeId| t == id;
    if is(TypeId::of::<bool>()) {
        "bool"
    } else if is(TypeId::of::<f64>()) || is(TypeId::of::<f32>()) {
        "float"
    } else if [
        TypeId::of::<u8>(),
        TypeId::of::<u16>(),
        TypeId::of::<u32>(),
        TypeId::of::<u64>(),
        TypeId::of::<usize>(),
        TypeId::of::<i8>(),
        TypeId::of::<i16>(),
        TypeId::of::<i32>(),
        TypeId::of::<i64>(),
        TypeId::of::<isize>(),
    ]
    .into_iter()
    .any(is)
    {
        "int"
    } else {
        "string"
    }
}

fn maybe_path(a: &clap::Arg) -> bool {
    a.get_value_hint() == clap::ValueHint::AnyPath
        && a.get_value_parser().type_id() != std::any::TypeId::of::<PathBuf>()
}

impl Spec {
    /// The input `id`, or the kind any other input id takes.
    pub fn input(&self, id: &str) -> Option<PortKind> {
        self.inputs
            .iter()
            .find(|p| p.id == id)
            .map(|p| p.kind)
            .or(self.any_inputs)
    }
    /// The output `id`.
    pub fn output(&self, id: &str) -> Option<&Port> {
        self.outputs.iter().find(|p| p.id == id)
    }
    /// The kind output `id` carries, if the node has it (declared, or any id it accepts).
    pub fn output_kind(&self, id: &str) -> Option<PortKind> {
        self.output(id).map(|p| p.kind).or(self.any_outputs)
    }
    /// The ids of its inputs, for error messages.
    pub fn input_ids(&self) -> String {
        ids(&self.inputs)
    }
    /// The ids of its outputs, for error messages.
    pub fn output_ids(&self) -> String {
        ids(&self.outputs)
    }
    /// Whether `name` is one of its environment variables.
    pub fn has_env(&self, name: &str) -> bool {
        self.env.iter().any(|e| e.name == name)
    }
}

fn ids(ports: &[Port]) -> String {
    ports.iter().map(|p| p.id).collect::<Vec<_>>().join(", ")
}

/// What the node wants after a call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Keep going.
    Continue,
    /// The node is done (its outputs close).
    Stop,
}

/// An output's id: a declared port's (static) or one the graph names (the replay's topics).
pub type OutputId = std::borrow::Cow<'static, str>;

/// The graph's clock as a device source reads it after blocking (a camera frame's capture
/// time): the host's monotonic clock live, the simulated instant in-process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clock {
    /// `CLOCK_MONOTONIC` of the host (dora runs).
    Host,
    /// A simulated instant, nanoseconds (the in-process runner).
    Simulated(i64),
}

impl Clock {
    /// Now on this clock, nanoseconds.
    pub fn now_ns(self) -> i64 {
        match self {
            Clock::Host => host_monotonic_ns(),
            Clock::Simulated(t) => t,
        }
    }
}

/// Now on the host monotonic clock (`CLOCK_MONOTONIC`), nanoseconds: the clock of every
/// `stamp_ns` in a live graph.
pub fn host_monotonic_ns() -> i64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec * 1_000_000_000 + ts.tv_nsec
}

/// The outputs and the clock of one call.
#[derive(Debug)]
pub struct Ctx {
    now_ns: i64,
    log_ns: u64,
    clock: Clock,
    sent: Vec<(OutputId, Message)>,
}

impl Ctx {
    /// A context at `now_ns` of the graph's clock.
    pub fn new(now_ns: i64) -> Self {
        Ctx {
            now_ns,
            log_ns: now_ns.max(0) as u64,
            clock: Clock::Simulated(now_ns),
            sent: Vec::new(),
        }
    }
    /// A context of a live run at this instant of the host's monotonic clock.
    pub fn live(now_ns: i64, log_ns: u64) -> Self {
        Ctx {
            now_ns,
            log_ns,
            clock: Clock::Host,
            sent: Vec::new(),
        }
    }
    /// The graph's clock, for a source that blocks on a device and stamps what it got after
    /// (every other use: [`Ctx::now_ns`]).
    pub fn clock(&self) -> Clock {
        self.clock
    }
    /// The same with a separate time to log at (dora: UNIX time, for recordings people open
    /// in Foxglove; in-process it is the simulated clock).
    pub fn with_log_ns(mut self, log_ns: u64) -> Self {
        self.log_ns = log_ns;
        self
    }
    /// When to say a message was received, in a recording (UNIX ns live; the simulated clock
    /// in-process).
    pub fn log_ns(&self) -> u64 {
        self.log_ns
    }
    /// Now, nanoseconds of the graph's clock (dora: the host's monotonic clock; in-process:
    /// the simulated clock). Nodes never read another clock.
    pub fn now_ns(&self) -> i64 {
        self.now_ns
    }
    /// Now in seconds.
    pub fn now_s(&self) -> f64 {
        self.now_ns as f64 * 1e-9
    }
    fn sent_ns(&self) -> u64 {
        self.now_ns.max(0) as u64
    }
    /// Sends `msg` on `output`.
    pub fn send<M: ArrowMessage>(&mut self, output: &'static str, msg: &M) -> Result<()> {
        let m = Message::encode(output, msg, self.sent_ns())?;
        self.sent.push((output.into(), m));
        Ok(())
    }
    /// Sends `msg`, moving its payload (images).
    pub fn send_owned<M: ArrowMessage>(&mut self, output: &'static str, msg: M) -> Result<()> {
        let (data, meta) = msg.into_arrow().map_err(|source| NodeError::Encode {
            output: output.to_owned(),
            source,
        })?;
        let sent_ns = self.sent_ns();
        self.sent.push((
            output.into(),
            Message {
                data,
                meta,
                sent_ns,
            },
        ));
        Ok(())
    }
    /// Sends a raw payload (on a declared output or one the graph names).
    pub fn send_raw(&mut self, output: impl Into<OutputId>, data: ArrayRef, meta: Meta) {
        let sent_ns = self.sent_ns();
        self.sent.push((
            output.into(),
            Message {
                data,
                meta,
                sent_ns,
            },
        ));
    }
    /// Whether nothing was sent yet.
    pub fn is_empty(&self) -> bool {
        self.sent.is_empty()
    }
    /// What was sent, in order (for the runner).
    pub fn take(&mut self) -> Vec<(OutputId, Message)> {
        std::mem::take(&mut self.sent)
    }
}

/// When a source wants its next [`Node::produce`] call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Next {
    /// As soon as waiting inputs are handled (a device that blocks until its next frame or
    /// bytes; in-process: one millisecond later).
    Now,
    /// At this time of the graph's clock, nanoseconds (a paced replay, a fixed rate).
    At(i64),
    /// It is exhausted: the node ends (its outputs close).
    Done,
}

/// A node: reacts to its inputs, sends on its outputs. dora-free.
pub trait Node {
    /// A message on `input` (already checked to be a declared input of the declared kind).
    fn on_input(&mut self, ctx: &mut Ctx, input: &str, msg: &Message) -> Result<Flow>;

    /// `input` will receive nothing more (its sender ended).
    fn on_input_closed(&mut self, _ctx: &mut Ctx, _input: &str) -> Result<Flow> {
        Ok(Flow::Continue)
    }

    /// Nothing arrived for [`Node::idle_ms`] (live) or nothing is left at this instant
    /// (in-process): flush, or stop once a drain is over.
    fn on_idle(&mut self, _ctx: &mut Ctx) -> Result<Flow> {
        Ok(Flow::Continue)
    }

    /// The runner dropped `count` messages of `input` before delivering them (a queue's
    /// `drop_oldest`).
    fn on_dropped(&mut self, _input: &str, _count: u64) {}

    /// A source's turn (its spec says `source`): send what is due, say when to call again.
    /// Runners call it between inputs; a source never ends because its inputs closed.
    fn produce(&mut self, _ctx: &mut Ctx) -> Result<Next> {
        Ok(Next::Done)
    }

    /// The outputs the dataflow declares for this node, before the first call (the replay
    /// sends only the recorded topics the graph wants).
    fn declared_outputs(&mut self, _outputs: &[String]) {}

    /// The inputs the dataflow connects for this node, before the first call (ff-sim keeps
    /// lockstep only when its `sync` is wired); an error refuses the wiring (the run does not
    /// start).
    fn declared_inputs(&mut self, _inputs: &[String]) -> Result<()> {
        Ok(())
    }

    /// How often [`Node::on_idle`] is wanted when inputs are quiet, milliseconds.
    fn idle_ms(&self) -> Option<u64> {
        None
    }

    /// The end: the run stopped or every input closed. Write what is left (files, the
    /// outcome), stop the hardware. Called once.
    fn finish(&mut self, _ctx: &mut Ctx) -> Result<()> {
        Ok(())
    }
}

/// How a node is declared and built; `feelforce-dora`'s `run::<N>()` and the in-process
/// registry use it.
pub trait NodeDef: Node + Sized + 'static {
    /// The configuration (clap arguments with `env = "FF_..."`).
    type Config: clap::Parser;

    /// The binary's name.
    const NAME: &'static str;
    /// One line on what it does.
    const ABOUT: &'static str;

    /// Declared inputs.
    fn inputs() -> Vec<Port>;
    /// Declared outputs.
    fn outputs() -> Vec<Port>;
    /// The kind outputs of undeclared ids carry, if the graph may name any (the replay).
    fn any_outputs() -> Option<PortKind> {
        None
    }
    /// Whether the node produces on its own ([`Node::produce`]).
    const SOURCE: bool = false;
    /// The kind inputs of undeclared ids take, if any are accepted (the recorder, the
    /// triangulator).
    fn any_inputs() -> Option<PortKind> {
        None
    }

    /// Variables the node reads from the process environment besides its configuration
    /// (`FF_PANDA_ASSETS`, `ORT_DYLIB_PATH`): declared, so the YAML checks accept them.
    fn extra_env() -> Vec<EnvVar> {
        Vec::new()
    }

    /// Builds the node from its configuration.
    fn build(cfg: Self::Config) -> Result<Self>;

    /// Its spec (ports and environment variables).
    fn spec() -> Spec {
        Spec {
            name: Self::NAME,
            about: Self::ABOUT,
            inputs: Self::inputs(),
            any_inputs: Self::any_inputs(),
            outputs: Self::outputs(),
            any_outputs: Self::any_outputs(),
            source: Self::SOURCE,
            env: env_vars::<Self::Config>()
                .into_iter()
                .chain(Self::extra_env())
                .collect(),
        }
    }

    /// Builds the node from the YAML's `env:`, relative paths against `base` (the dataflow's
    /// folder).
    fn from_env(env: &Env, base: &Path) -> Result<Self> {
        Self::build(config_from_env::<Self::Config>(Self::NAME, env, base)?)
    }

    /// Builds the node from `env:` and the command line (`args:`).
    fn from_env_and_args(env: &Env, args: &[std::ffi::OsString], base: &Path) -> Result<Self> {
        Self::build(config_from::<Self::Config>(Self::NAME, env, args, base)?)
    }
}

/// The environment variables of configuration `C`.
pub fn env_vars<C: clap::CommandFactory>() -> Vec<EnvVar> {
    C::command()
        .get_arguments()
        .filter_map(|a| {
            let name = a.get_env()?.to_str()?.to_owned();
            Some(EnvVar {
                name,
                default: (!a.get_default_values().is_empty()).then(|| {
                    a.get_default_values()
                        .iter()
                        .map(|v| v.to_string_lossy().into_owned())
                        .collect::<Vec<_>>()
                        .join(",")
                }),
                help: a.get_help().map(|h| h.to_string()).unwrap_or_default(),
                path: a.get_value_parser().type_id() == std::any::TypeId::of::<PathBuf>(),
                maybe_path: maybe_path(a),
                process: false,
                kind: value_kind(a),
                choices: a
                    .get_possible_values()
                    .iter()
                    .filter(|v| !v.is_hide_set())
                    .map(|v| v.get_name().to_owned())
                    .collect(),
            })
        })
        .collect()
}

/// Parses configuration `C` of node `node` from `env` only (not the process environment):
/// each argument's environment variable, when present, is its value; relative paths (the
/// arguments of type `PathBuf`, and those with `value_hint = AnyPath` when `base` holds a file
/// or folder of that name) are resolved against `base`.
pub fn config_from_env<C: clap::Parser>(node: &str, env: &Env, base: &Path) -> Result<C> {
    config_from::<C>(node, env, &[], base)
}

/// [`config_from_env`] with command-line arguments too (the YAML's `args:`, which dora passes
/// to the process); an option given on the command line wins over its variable.
pub fn config_from<C: clap::Parser>(
    node: &str,
    env: &Env,
    args: &[std::ffi::OsString],
    base: &Path,
) -> Result<C> {
    let cmd = C::command();
    let mut argv: Vec<std::ffi::OsString> = vec![node.into()];
    let given = |long: &str| {
        let flag = format!("--{long}");
        args.iter().any(|a| {
            a.to_str()
                .is_some_and(|a| a == flag || a.starts_with(&format!("{flag}=")))
        })
    };
    for a in cmd.get_arguments() {
        let Some(var) = a.get_env().and_then(|e| e.to_str()) else {
            continue;
        };
        let Some(value) = env.get(var) else { continue };
        let Some(long) = a.get_long() else { continue };
        if given(long) {
            continue;
        }
        let takes_value = a.get_action().takes_values();
        if !takes_value {
            // a flag (SetTrue): present when the value is truthy
            match value.to_ascii_lowercase().as_str() {
                "1" | "true" | "yes" | "on" => argv.push(format!("--{long}").into()),
                "0" | "false" | "no" | "off" | "" => {}
                other => {
                    return Err(NodeError::Config {
                        node: node.into(),
                        reason: format!("{var} = {other:?}: use true or false"),
                    });
                }
            }
            continue;
        }
        let is_path = a.get_value_parser().type_id() == std::any::TypeId::of::<PathBuf>();
        let relative = !value.is_empty() && Path::new(value).is_relative();
        let v = if relative && (is_path || (maybe_path(a) && base.join(value).exists())) {
            base.join(value).into_os_string()
        } else {
            value.into()
        };
        let mut arg = std::ffi::OsString::from(format!("--{long}="));
        arg.push(v);
        argv.push(arg);
    }
    // the process environment must not change a node's configuration: drop clap's env reads
    let vars: Vec<(String, String)> = cmd
        .get_arguments()
        .filter_map(|a| {
            Some((
                format!("--{}", a.get_long()?),
                a.get_env()?.to_str()?.to_owned(),
            ))
        })
        .collect();
    argv.extend(args.iter().cloned());
    let cmd = cmd.mut_args(|a| a.env(None::<&str>));
    let reason = |e: clap::Error| NodeError::Config {
        node: node.into(),
        reason: clap_reason(&e, &vars),
    };
    let matches = cmd.try_get_matches_from(argv).map_err(reason)?;
    C::from_arg_matches(&matches).map_err(reason)
}

/// clap's first line, with the option named by its environment variable as the YAML has it.
fn clap_reason(e: &clap::Error, vars: &[(String, String)]) -> String {
    let mut text = e
        .to_string()
        .lines()
        .next()
        .unwrap_or("")
        .trim_start_matches("error: ")
        .to_owned();
    if let Some(clap::error::ContextValue::String(arg)) =
        e.get(clap::error::ContextKind::InvalidArg)
        && let Some((_, var)) = vars
            .iter()
            .find(|(long, _)| arg.split([' ', '=']).next() == Some(long.as_str()))
    {
        text = format!("{var}: {text}");
    }
    text
}

/// The process environment as an [`Env`] (what a dora node was started with).
pub fn process_env() -> Env {
    std::env::vars_os()
        .filter_map(|(k, v)| Some((k.into_string().ok()?, v.into_string().ok()?)))
        .collect()
}

/// Whether `msg` fits a port of `kind`; the reason if not.
pub fn check_kind(input: &str, kind: PortKind, msg: &Message) -> Result<()> {
    match kind {
        PortKind::Any | PortKind::Timer => Ok(()),
        PortKind::Message(k) => match msg.kind() {
            Some(got) if got == k => Ok(()),
            Some(got) => Err(NodeError::input(
                input,
                format!("expected a `{k}` message, got `{got}`: wire this input to a {k} output"),
            )),
            None => Err(NodeError::input(
                input,
                format!("expected a `{k}` message, got one without `ff.kind` metadata"),
            )),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cfg {
        #[arg(long, env = "FF_T_GAIN", default_value_t = 2.0)]
        gain: f64,
        #[arg(long, env = "FF_T_MODEL")]
        model: Option<PathBuf>,
        #[arg(long, env = "FF_T_ON", default_value_t = false, action = clap::ArgAction::Set)]
        on: bool,
        #[arg(long, env = "FF_T_FLAG")]
        flag: bool,
        #[arg(long, env = "FF_T_SOURCE", value_hint = clap::ValueHint::AnyPath, default_value = "")]
        source: String,
    }

    fn env(pairs: &[(&str, &str)]) -> Env {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }

    #[test]
    fn config_comes_from_the_map_with_paths_against_the_dataflow_folder() {
        let c: Cfg = config_from_env(
            "ff-t",
            &env(&[
                ("FF_T_GAIN", "-3.5"),
                ("FF_T_MODEL", "policy/p.onnx"),
                ("FF_T_ON", "true"),
                ("FF_T_FLAG", "1"),
            ]),
            Path::new("/flows"),
        )
        .unwrap();
        assert_eq!(c.gain, -3.5);
        assert_eq!(c.model.unwrap(), Path::new("/flows/policy/p.onnx"));
        assert!(c.on && c.flag);
    }

    /// A value that may be a path (a video) or not (a camera index) is against the dataflow's
    /// folder only when that folder holds a file of that name.
    #[test]
    fn a_maybe_path_is_resolved_only_when_the_file_is_there() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("clip.mp4"), b"").unwrap();
        let source = |v: &str| {
            config_from_env::<Cfg>("ff-t", &env(&[("FF_T_SOURCE", v)]), dir.path())
                .unwrap()
                .source
        };
        assert_eq!(
            source("clip.mp4"),
            dir.path().join("clip.mp4").display().to_string()
        );
        assert_eq!(source("0"), "0");
        assert_eq!(source("/dev/video2"), "/dev/video2");
        let vars = env_vars::<Cfg>();
        let var = vars.iter().find(|v| v.name == "FF_T_SOURCE").unwrap();
        assert!(var.maybe_path && !var.path && !var.process);
    }

    #[test]
    fn the_command_line_wins_over_the_variable() {
        let c: Cfg = config_from(
            "ff-t",
            &env(&[("FF_T_GAIN", "1"), ("FF_T_FLAG", "true")]),
            &["--gain".into(), "7".into()],
            Path::new("."),
        )
        .unwrap();
        assert_eq!(c.gain, 7.0);
        assert!(c.flag);
    }

    #[test]
    fn the_process_environment_does_not_change_a_config() {
        // SAFETY: this test's own variable; no other test reads FF_T_GAIN.
        unsafe { std::env::set_var("FF_T_GAIN", "99") };
        let c: Cfg = config_from_env("ff-t", &Env::new(), Path::new(".")).unwrap();
        assert_eq!(c.gain, 2.0);
    }

    #[test]
    fn a_bad_value_names_the_node() {
        let e = config_from_env::<Cfg>("ff-t", &env(&[("FF_T_GAIN", "x")]), Path::new("."))
            .unwrap_err();
        assert!(e.to_string().contains("ff-t"), "{e}");
        assert!(e.to_string().contains("gain"), "{e}");
        let e = config_from_env::<Cfg>("ff-t", &env(&[("FF_T_FLAG", "maybe")]), Path::new("."))
            .unwrap_err();
        assert!(e.to_string().contains("FF_T_FLAG"), "{e}");
    }

    #[test]
    fn env_vars_lists_the_configuration() {
        let v = env_vars::<Cfg>();
        let names: Vec<_> = v.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "FF_T_GAIN",
                "FF_T_MODEL",
                "FF_T_ON",
                "FF_T_FLAG",
                "FF_T_SOURCE"
            ]
        );
        assert_eq!(v[0].default.as_deref(), Some("2"));
    }

    #[test]
    fn kinds_are_checked() {
        let m = Message::encode(
            "x",
            &feelforce_schemas::ForceSample {
                header: feelforce_schemas::Header::new(1, "f"),
                force: 1.0,
                unit: feelforce_schemas::ForceUnit::RawNorm,
            },
            0,
        )
        .unwrap();
        assert!(check_kind("force", PortKind::Message("force"), &m).is_ok());
        let e = check_kind("force", PortKind::Message("robot_state"), &m).unwrap_err();
        assert!(e.is_recoverable() && e.to_string().contains("robot_state"));
    }
}
