//! # feelforce-graph: dataflow YAML as types, and a deterministic in-process runner
//!
//! [`Dataflow`] is dora's dataflow file as types: nodes with their `path`, `inputs` (short
//! `node/output` or long `{source, queue_size, queue_policy}`), `outputs` and `env`; every key
//! it does not model (`build`, `args`, `_unstable_deploy`, ...) is kept as it was. It loads,
//! checks each node against the node's declared [`Spec`] (a misspelled input, output or `FF_*`
//! variable is an error naming the file, the node and the key), takes overlays ([`Dataflow::set_env`],
//! [`Dataflow::set_path`], [`Dataflow::remove_node`]) and saves: nothing edits YAML as text.
//!
//! [`run`] runs the same file in one process: each node built by a [`Registry`] from its
//! `path` and `env`, dora's timers as ticks of a simulated clock, every message delivered at
//! once, in a fixed order (timers by time, then by node and input order in the file; the
//! messages a delivery causes before the next timer, first in first out). Same file, same
//! seeds: the same messages, byte for byte.

use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};

use feelforce_node::{Ctx, Env, Flow, Message, Next, Node, NodeError, PortKind, Spec, check_kind};
use serde::{Deserialize, Serialize};

/// Errors of loading, checking and running a dataflow.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GraphError {
    /// The file cannot be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not a dataflow.
    #[error("{path}: not a dora dataflow: {reason}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A node's entry does not fit its declared spec, or the graph's edges do not fit.
    #[error("{path}: node `{node}`: {key}: {reason}")]
    Check {
        /// The file.
        path: PathBuf,
        /// The node id.
        node: String,
        /// The key (`inputs.tick`, `env.FF_SIM_TASKK`, `path`).
        key: String,
        /// What is wrong and what to do.
        reason: String,
    },
    /// An overlay names a node the file does not have.
    #[error("{path}: no node `{node}` (the file has: {have})")]
    NoNode {
        /// The file.
        path: PathBuf,
        /// The node asked for.
        node: String,
        /// The ids it has.
        have: String,
    },
    /// A node failed while running.
    #[error("node `{node}`: {source}")]
    Node {
        /// The node id.
        node: String,
        /// Its error.
        source: Box<NodeError>,
    },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, GraphError>;

/// An input's declaration: `node/output` or the long form.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum InputDecl {
    /// `input: node/output`.
    Short(String),
    /// `input: {source: node/output, queue_size: N, queue_policy: drop_oldest}`.
    Long {
        /// `node/output` or `dora/timer/...`.
        source: String,
        /// dora's queue length.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        queue_size: Option<u64>,
        /// `drop_oldest` or `backpressure`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        queue_policy: Option<String>,
        /// Other keys, kept.
        #[serde(flatten)]
        extra: BTreeMap<String, serde_yaml::Value>,
    },
}

impl InputDecl {
    /// Its source.
    pub fn source(&self) -> &str {
        match self {
            InputDecl::Short(s) => s,
            InputDecl::Long { source, .. } => source,
        }
    }
}

/// Where an input comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// A dora timer with this period, ns.
    Timer(u64),
    /// Another node's output.
    Output {
        /// The node id.
        node: String,
        /// Its output id.
        output: String,
    },
}

impl Source {
    /// Parses `dora/timer/millis/N`, `dora/timer/secs/N`, `dora/timer/hz/N` or `node/output`.
    pub fn parse(s: &str) -> std::result::Result<Source, String> {
        if let Some(t) = s.strip_prefix("dora/timer/") {
            let (unit, n) = t
                .split_once('/')
                .ok_or_else(|| format!("timer {s:?}: use dora/timer/millis/N"))?;
            let n: f64 = n
                .parse()
                .map_err(|_| format!("timer {s:?}: {n:?} is not a number"))?;
            let ns = match unit {
                "millis" => n * 1e6,
                "secs" => n * 1e9,
                "hz" if n > 0.0 => 1e9 / n,
                _ => return Err(format!("timer {s:?}: use millis, secs or hz")),
            };
            if !(ns.is_finite() && ns >= 1.0) {
                return Err(format!("timer {s:?}: the period must be positive"));
            }
            return Ok(Source::Timer(ns.round() as u64));
        }
        match s.split_once('/') {
            Some((node, output)) if !node.is_empty() && !output.is_empty() => Ok(Source::Output {
                node: node.into(),
                output: output.into(),
            }),
            _ => Err(format!(
                "source {s:?}: use node/output or dora/timer/millis/N"
            )),
        }
    }
}

/// One node of the file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct NodeDecl {
    /// Its id.
    pub id: String,
    /// The binary (`ff-sim`, or a path to one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
    /// Inputs by id.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub inputs: BTreeMap<String, InputDecl>,
    /// Output ids.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub outputs: Vec<String>,
    /// Environment (scalars).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub env: BTreeMap<String, serde_yaml::Value>,
    /// Other keys (`build`, `args`, `_unstable_deploy`, ...), kept.
    #[serde(flatten)]
    pub extra: BTreeMap<String, serde_yaml::Value>,
}

impl NodeDecl {
    /// A node `id` running `path`, with these outputs and nothing else yet.
    pub fn new(id: &str, path: &str, outputs: &[&str]) -> Self {
        NodeDecl {
            id: id.into(),
            path: Some(path.into()),
            outputs: outputs.iter().map(|o| (*o).to_owned()).collect(),
            ..NodeDecl::default()
        }
    }

    /// The same with `key` in its env.
    pub fn with_env(mut self, key: &str, value: impl Into<String>) -> Self {
        self.env
            .insert(key.into(), serde_yaml::Value::String(value.into()));
        self
    }

    /// The same with input `input` from `source` (`node/output` or a timer).
    pub fn with_input(mut self, input: &str, source: &str) -> Self {
        self.inputs
            .insert(input.into(), InputDecl::Short(source.into()));
        self
    }

    /// The same with input `input` from `source` through a dora queue of `size` and
    /// `policy` (`drop_oldest` or `backpressure`).
    pub fn with_queued_input(mut self, input: &str, source: &str, size: u64, policy: &str) -> Self {
        self.inputs.insert(
            input.into(),
            InputDecl::Long {
                source: source.into(),
                queue_size: Some(size),
                queue_policy: Some(policy.into()),
                extra: BTreeMap::new(),
            },
        );
        self
    }

    /// The binary's name: the last component of `path` without `.exe`.
    pub fn binary(&self) -> Option<&str> {
        let p = self.path.as_deref()?;
        let name = p.rsplit(['/', '\\']).next().unwrap_or(p);
        Some(name.strip_suffix(".exe").unwrap_or(name))
    }

    /// The environment as strings (YAML numbers and booleans as written).
    pub fn env_strings(&self) -> Env {
        self.env
            .iter()
            .filter_map(|(k, v)| Some((k.clone(), scalar(v)?)))
            .collect()
    }
}

fn scalar(v: &serde_yaml::Value) -> Option<String> {
    match v {
        serde_yaml::Value::String(s) => Some(s.clone()),
        serde_yaml::Value::Number(n) => Some(n.to_string()),
        serde_yaml::Value::Bool(b) => Some(b.to_string()),
        serde_yaml::Value::Null => Some(String::new()),
        _ => None,
    }
}

/// A dataflow file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dataflow {
    /// Its nodes, in file order.
    pub nodes: Vec<NodeDecl>,
    /// Other top-level keys, kept.
    #[serde(flatten)]
    pub extra: BTreeMap<String, serde_yaml::Value>,
    /// Where it was loaded from (relative paths in `env` are against its folder).
    #[serde(skip)]
    pub file: PathBuf,
}

/// The largest dataflow file read.
pub const MAX_FILE_BYTES: u64 = 4 << 20;
/// The deepest nesting of a dataflow file (feelforce's reach 5).
pub const MAX_DEPTH: usize = 32;

impl Dataflow {
    /// Loads a file (at most [`MAX_FILE_BYTES`]).
    pub fn load(path: &Path) -> Result<Self> {
        use std::io::Read;
        let file = std::fs::File::open(path).map_err(|source| GraphError::Io {
            path: path.into(),
            source,
        })?;
        let mut text = String::new();
        file.take(MAX_FILE_BYTES + 1)
            .read_to_string(&mut text)
            .map_err(|source| GraphError::Io {
                path: path.into(),
                source,
            })?;
        if text.len() as u64 > MAX_FILE_BYTES {
            return Err(GraphError::Parse {
                path: path.into(),
                reason: format!(
                    "over {MAX_FILE_BYTES} bytes: not a dataflow (feelforce's are a few KB)"
                ),
            });
        }
        Self::parse(&text, path)
    }

    /// Parses YAML text that came from `path`: nested at most [`MAX_DEPTH`] levels (checked
    /// first: libyaml is slow on deep flow nesting); serde_yaml refuses alias bombs.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        feelforce_schemas::untrusted::check_yaml_nesting(text, MAX_DEPTH).map_err(|reason| {
            GraphError::Parse {
                path: path.into(),
                reason,
            }
        })?;
        let mut d: Dataflow = serde_yaml::from_str(text).map_err(|e| GraphError::Parse {
            path: path.into(),
            reason: e.to_string(),
        })?;
        d.file = path.into();
        let mut seen = std::collections::BTreeSet::new();
        for n in &d.nodes {
            if !seen.insert(n.id.as_str()) {
                return Err(GraphError::Check {
                    path: path.into(),
                    node: n.id.clone(),
                    key: "id".into(),
                    reason: "two nodes have this id: give each its own".into(),
                });
            }
        }
        Ok(d)
    }

    /// The folder relative paths are against.
    pub fn base_dir(&self) -> PathBuf {
        match self.file.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.into(),
            _ => PathBuf::from("."),
        }
    }

    /// As YAML.
    pub fn to_yaml(&self) -> String {
        serde_yaml::to_string(self).expect("a dataflow always serialises")
    }

    /// Writes it to `path` (and remembers it as its file).
    pub fn save(&mut self, path: &Path) -> Result<()> {
        std::fs::write(path, self.to_yaml()).map_err(|source| GraphError::Io {
            path: path.into(),
            source,
        })?;
        self.file = path.into();
        Ok(())
    }

    /// The node `id`.
    pub fn node(&self, id: &str) -> Option<&NodeDecl> {
        self.nodes.iter().find(|n| n.id == id)
    }

    fn node_mut(&mut self, id: &str) -> Result<&mut NodeDecl> {
        let have = self.ids();
        let file = self.file.clone();
        self.nodes
            .iter_mut()
            .find(|n| n.id == id)
            .ok_or(GraphError::NoNode {
                path: file,
                node: id.into(),
                have,
            })
    }

    fn ids(&self) -> String {
        self.nodes
            .iter()
            .map(|n| n.id.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Sets `key` in node `id`'s env.
    pub fn set_env(&mut self, id: &str, key: &str, value: impl Into<String>) -> Result<()> {
        self.node_mut(id)?
            .env
            .insert(key.into(), serde_yaml::Value::String(value.into()));
        Ok(())
    }

    /// Wires node `id`'s input `input` to `decl` (a new input, or a new source for one).
    pub fn set_input(&mut self, id: &str, input: &str, decl: InputDecl) -> Result<()> {
        self.node_mut(id)?.inputs.insert(input.into(), decl);
        Ok(())
    }

    /// Sets node `id`'s `path` (a built binary, say).
    pub fn set_path(&mut self, id: &str, path: impl Into<String>) -> Result<()> {
        self.node_mut(id)?.path = Some(path.into());
        Ok(())
    }

    /// Removes node `id` and every input wired to it.
    pub fn remove_node(&mut self, id: &str) -> Result<NodeDecl> {
        self.node_mut(id)?;
        let i = self.nodes.iter().position(|n| n.id == id).unwrap_or(0);
        let gone = self.nodes.remove(i);
        for n in &mut self.nodes {
            n.inputs.retain(|_, d| {
                !matches!(Source::parse(d.source()), Ok(Source::Output { node, .. }) if node == id)
            });
        }
        Ok(gone)
    }

    /// Makes every relative path in the nodes' env absolute (against this file's folder), for
    /// the variables `specs` says are paths: the file can then be saved anywhere.
    pub fn resolve_paths(&mut self, specs: &dyn Fn(&str) -> Option<Spec>) {
        let base = self.base_dir();
        let base = std::fs::canonicalize(&base).unwrap_or(base);
        for n in &mut self.nodes {
            let Some(spec) = n.binary().and_then(specs) else {
                continue;
            };
            for (k, v) in n.env.iter_mut() {
                let Some(var) = spec.env.iter().find(|e| e.name == *k) else {
                    continue;
                };
                if let Some(s) = scalar(v)
                    && !s.is_empty()
                    && Path::new(&s).is_relative()
                    && (var.path || (var.maybe_path && base.join(&s).exists()))
                {
                    *v = serde_yaml::Value::String(base.join(&s).display().to_string());
                }
            }
        }
    }

    /// Removes `key` from node `id`'s env.
    pub fn remove_env(&mut self, id: &str, key: &str) -> Result<()> {
        self.node_mut(id)?.env.remove(key);
        Ok(())
    }

    /// The ids of the nodes running binary `name`.
    pub fn nodes_running(&self, name: &str) -> Vec<String> {
        self.nodes
            .iter()
            .filter(|n| n.binary() == Some(name))
            .map(|n| n.id.clone())
            .collect()
    }

    /// Removes every node's `build:` (a runner that already has the binaries).
    pub fn strip_build(&mut self) {
        for n in &mut self.nodes {
            n.extra.remove("build");
        }
    }

    /// Pins node `id` to dora machine `machine` (`deploy: {machine: ...}`).
    pub fn pin_machine(&mut self, id: &str, machine: &str) -> Result<()> {
        let mut deploy = serde_yaml::Mapping::new();
        deploy.insert("machine".into(), machine.into());
        self.node_mut(id)?
            .extra
            .insert("deploy".into(), serde_yaml::Value::Mapping(deploy));
        Ok(())
    }

    /// Points each node whose `path` is a bare binary name found in `bin_dir` at that file.
    pub fn use_binaries(&mut self, bin_dir: &Path) {
        for n in &mut self.nodes {
            if let Some(b) = n.binary().map(str::to_owned)
                && n.path.as_deref() == Some(b.as_str())
                && bin_dir.join(&b).is_file()
            {
                n.path = Some(bin_dir.join(&b).display().to_string());
            }
        }
    }

    fn check_err(&self, node: &str, key: String, reason: String) -> GraphError {
        GraphError::Check {
            path: self.file.clone(),
            node: node.into(),
            key,
            reason,
        }
    }

    /// Checks the graph: every source names a node and one of its outputs (or a timer);
    /// each node whose binary `specs` knows uses only its declared inputs (of the right kind),
    /// outputs and `FF_*` variables.
    pub fn check(&self, specs: &dyn Fn(&str) -> Option<Spec>) -> Result<()> {
        for n in &self.nodes {
            let spec = n.binary().and_then(specs);
            for (input, decl) in &n.inputs {
                let key = format!("inputs.{input}");
                let src = Source::parse(decl.source())
                    .map_err(|r| self.check_err(&n.id, key.clone(), r))?;
                if let InputDecl::Long {
                    queue_policy: Some(p),
                    ..
                } = decl
                    && p != "drop_oldest"
                    && p != "backpressure"
                {
                    return Err(self.check_err(
                        &n.id,
                        key,
                        format!("queue_policy {p:?}: use drop_oldest or backpressure"),
                    ));
                }
                let from_kind = match &src {
                    Source::Timer(_) => Some(PortKind::Timer),
                    Source::Output { node, output } => {
                        let Some(up) = self.node(node) else {
                            return Err(self.check_err(
                                &n.id,
                                key,
                                format!(
                                    "source {node}/{output}: no node `{node}` (the file has: {})",
                                    self.ids()
                                ),
                            ));
                        };
                        if !up.outputs.iter().any(|o| o == output) {
                            return Err(self.check_err(
                                &n.id,
                                key,
                                format!(
                                    "source {node}/{output}: node `{node}` lists no output `{output}` (it lists: {})",
                                    up.outputs.join(", ")
                                ),
                            ));
                        }
                        up.binary()
                            .and_then(specs)
                            .and_then(|s| s.output_kind(output))
                    }
                };
                let Some(spec) = &spec else { continue };
                let Some(kind) = spec.input(input) else {
                    return Err(self.check_err(
                        &n.id,
                        key,
                        format!(
                            "{} has no input `{input}` (its inputs: {})",
                            spec.name,
                            spec.input_ids()
                        ),
                    ));
                };
                let fits = match (kind, from_kind) {
                    (_, None) | (PortKind::Any, _) => true,
                    // a timer port takes a timer or a clock's `tick` messages (ff-sim's `clock`)
                    (PortKind::Timer, Some(k)) => {
                        k == PortKind::Timer || k == PortKind::Message("tick")
                    }
                    (PortKind::Message(_), Some(PortKind::Timer)) => false,
                    (PortKind::Message(want), Some(PortKind::Message(got))) => want == got,
                    (PortKind::Message(_), Some(PortKind::Any)) => true,
                };
                if !fits {
                    return Err(self.check_err(
                        &n.id,
                        key,
                        format!(
                            "{} takes `{}` here but {} sends `{}`",
                            spec.name,
                            kind.name(),
                            decl.source(),
                            from_kind.map_or("?", |k| k.name())
                        ),
                    ));
                }
            }
            let Some(spec) = &spec else { continue };
            for o in &n.outputs {
                if spec.output_kind(o).is_none() {
                    return Err(self.check_err(
                        &n.id,
                        format!("outputs.{o}"),
                        format!(
                            "{} has no output `{o}` (its outputs: {})",
                            spec.name,
                            spec.output_ids()
                        ),
                    ));
                }
            }
            for (k, v) in &n.env {
                if k.starts_with("FF_") && !spec.has_env(k) {
                    let close = closest(k, spec.env.iter().map(|e| e.name.as_str()));
                    return Err(self.check_err(
                        &n.id,
                        format!("env.{k}"),
                        format!(
                            "{} has no variable {k}{}",
                            spec.name,
                            close
                                .map(|c| format!(" (did you mean {c}?)"))
                                .unwrap_or_default()
                        ),
                    ));
                }
                if scalar(v).is_none() {
                    return Err(self.check_err(
                        &n.id,
                        format!("env.{k}"),
                        "must be a string, number or boolean".into(),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The name in `names` closest to `k` (edit distance at most 3).
fn closest<'a>(k: &str, names: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    names
        .map(|n| (levenshtein(k, n), n))
        .filter(|(d, _)| *d <= 3)
        .min()
        .map(|(_, n)| n)
}

fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur.push(sub.min(prev[j + 1] + 1).min(cur[j] + 1));
        }
        prev = cur;
    }
    prev[b.len()]
}

/// Builds nodes for the in-process runner.
pub trait Registry {
    /// The spec of binary `name`, if it is known.
    fn spec(&self, name: &str) -> Option<Spec>;
    /// Builds binary `name` from its env (relative paths against `base`); `None` if unknown.
    fn build(
        &self,
        name: &str,
        env: &Env,
        base: &Path,
    ) -> Option<feelforce_node::Result<Box<dyn Node>>>;
}

/// Sees every message sent: (node id, output id, simulated time ns, message).
pub type Tap<'a> = dyn FnMut(&str, &str, u64, &Message) + 'a;

/// What [`run`] can be told.
pub struct RunOptions<'a> {
    /// Stop (every node's `finish`) at this simulated time if the nodes have not all ended.
    pub max_time_ns: u64,
    /// Sees every message sent: (node id, output id, simulated time, message).
    pub tap: Option<&'a mut Tap<'a>>,
}

/// What a run did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunReport {
    /// Simulated time at the end, ns.
    pub end_ns: u64,
    /// Whether it stopped at `max_time_ns` rather than by the nodes ending.
    pub timed_out: bool,
    /// Messages delivered.
    pub delivered: u64,
    /// Per node: messages it rejected (wrong kind, bad payload), skipped as dora's runner does.
    pub skipped: BTreeMap<String, u64>,
    /// Per node: compute time of each `on_input` call that sent something, seconds
    /// (measured, so not part of the deterministic result).
    pub busy_s: BTreeMap<String, Vec<f64>>,
}

struct Live {
    id: String,
    spec: Spec,
    node: Box<dyn Node>,
    /// input id -> source
    inputs: Vec<(String, Source)>,
    open: BTreeMap<String, bool>,
    running: bool,
    /// A source's next produce call, simulated ns.
    next_at: Option<u64>,
}

enum Event {
    Input {
        to: usize,
        input: String,
        msg: Message,
    },
    Closed {
        to: usize,
        input: String,
    },
}

/// Runs `flow` in this process until every node has ended (or `max_time_ns`). The file is
/// checked first; every node must be one the registry knows.
pub fn run(
    flow: &Dataflow,
    registry: &dyn Registry,
    mut opts: RunOptions<'_>,
) -> Result<RunReport> {
    flow.check(&|n| registry.spec(n))?;
    let base = flow.base_dir();
    let mut live: Vec<Live> = Vec::new();
    for n in &flow.nodes {
        let name = n.binary().ok_or_else(|| {
            flow.check_err(
                &n.id,
                "path".into(),
                "no path: the in-process runner needs one of feelforce's nodes".into(),
            )
        })?;
        let spec = registry.spec(name).ok_or_else(|| {
            flow.check_err(
                &n.id,
                "path".into(),
                format!("{name} is not one of feelforce's nodes: run this file with dora (--runner dora)"),
            )
        })?;
        // a variable the node reads from the process environment is one for every node here
        let env = n.env_strings();
        for var in spec.env.iter().filter(|v| v.process) {
            if let Some(v) = env.get(&var.name)
                && std::env::var(&var.name).ok().as_deref() != Some(v.as_str())
            {
                return Err(flow.check_err(
                    &n.id,
                    format!("env.{}", var.name),
                    format!(
                        "{name} reads {} from the process environment, which the nodes of an in-process run share: export {}={v} before the run (or run this file with dora, --runner dora)",
                        var.name, var.name
                    ),
                ));
            }
        }
        let node = registry
            .build(name, &env, &base)
            .expect("the registry knows the spec, so the node")
            .map_err(|source| GraphError::Node {
                node: n.id.clone(),
                source: Box::new(source),
            })?;
        let inputs: Vec<(String, Source)> = n
            .inputs
            .iter()
            .map(|(k, d)| (k.clone(), Source::parse(d.source()).expect("checked")))
            .collect();
        let mut node = node;
        node.declared_outputs(&n.outputs);
        node.declared_inputs(&n.inputs.keys().cloned().collect::<Vec<_>>())
            .map_err(|source| GraphError::Node {
                node: n.id.clone(),
                source: Box::new(source),
            })?;
        live.push(Live {
            next_at: spec.source.then_some(0),
            id: n.id.clone(),
            open: inputs.iter().map(|(k, _)| (k.clone(), true)).collect(),
            spec,
            node,
            inputs,
            running: true,
        });
    }
    // subscribers of each (node, output), in file order
    let mut subs: BTreeMap<(String, String), Vec<(usize, String)>> = BTreeMap::new();
    let mut timers: Vec<(u64, usize, String)> = Vec::new();
    for (i, l) in live.iter().enumerate() {
        for (input, src) in &l.inputs {
            match src {
                Source::Timer(p) => timers.push((*p, i, input.clone())),
                Source::Output { node, output } => subs
                    .entry((node.clone(), output.clone()))
                    .or_default()
                    .push((i, input.clone())),
            }
        }
    }
    let mut report = RunReport::default();
    let mut now: u64 = 0;
    let mut queue: VecDeque<Event> = VecDeque::new();
    loop {
        // the timers due now, in file order
        let due: Vec<(usize, String)> = timers
            .iter()
            .filter(|(p, i, _)| now.is_multiple_of(*p) && live[*i].running)
            .map(|(_, i, input)| (*i, input.clone()))
            .collect();
        for (i, input) in due {
            queue.push_back(Event::Input {
                to: i,
                input,
                msg: Message::tick(now),
            });
            drain(&mut live, &subs, &mut queue, now, &mut report, &mut opts)?;
        }
        // the sources due now, in file order
        for i in 0..live.len() {
            if !live[i].running || live[i].next_at.is_none_or(|t| t > now) {
                continue;
            }
            let mut ctx = Ctx::new(now as i64);
            let flow_ = match live[i].node.produce(&mut ctx) {
                Ok(Next::Now) => {
                    live[i].next_at = Some(now + 1_000_000);
                    Ok(Flow::Continue)
                }
                Ok(Next::At(t)) => {
                    live[i].next_at = Some((t.max(0) as u64).max(now + 1));
                    Ok(Flow::Continue)
                }
                Ok(Next::Done) => Ok(Flow::Stop),
                Err(e) => {
                    live[i].next_at = Some(now + 1_000_000);
                    Err(e)
                }
            };
            let flow_ = settle(&live[i].id, flow_, &mut report)?;
            emit(
                &mut live, &subs, &mut queue, i, &mut ctx, now, &mut opts, flow_,
            )?;
            drain(&mut live, &subs, &mut queue, now, &mut report, &mut opts)?;
        }
        // nothing is left at this instant: idle calls
        for i in 0..live.len() {
            if live[i].running {
                let mut ctx = Ctx::new(now as i64);
                let flow_ = live[i]
                    .node
                    .on_idle(&mut ctx)
                    .map_err(|source| GraphError::Node {
                        node: live[i].id.clone(),
                        source: Box::new(source),
                    })?;
                emit(
                    &mut live, &subs, &mut queue, i, &mut ctx, now, &mut opts, flow_,
                )?;
                drain(&mut live, &subs, &mut queue, now, &mut report, &mut opts)?;
            }
        }
        if live.iter().all(|l| !l.running) {
            break;
        }
        // the next instant a timer fires or a source is due
        let next = timers
            .iter()
            .filter(|(_, i, _)| live[*i].running)
            .map(|(p, _, _)| (now / p + 1) * p)
            .chain(live.iter().filter(|l| l.running).filter_map(|l| l.next_at))
            .min();
        match next {
            Some(t) if t <= opts.max_time_ns => now = t,
            _ => {
                report.timed_out = next.is_some();
                break;
            }
        }
    }
    // the end: every node still running is stopped
    #[allow(clippy::needless_range_loop)]
    for i in 0..live.len() {
        if live[i].running {
            live[i].running = false;
            let mut ctx = Ctx::new(now as i64);
            live[i]
                .node
                .finish(&mut ctx)
                .map_err(|source| GraphError::Node {
                    node: live[i].id.clone(),
                    source: Box::new(source),
                })?;
        }
    }
    report.end_ns = now;
    Ok(report)
}

/// A call's result: a recoverable error (a bad message) is reported, counted and skipped;
/// any other ends the run with the node's id.
fn settle(
    id: &str,
    result: std::result::Result<Flow, NodeError>,
    report: &mut RunReport,
) -> Result<Flow> {
    match result {
        Ok(f) => Ok(f),
        Err(e) if e.is_recoverable() => {
            tracing::error!(node = %id, "{e}; skipped");
            *report.skipped.entry(id.to_owned()).or_default() += 1;
            Ok(Flow::Continue)
        }
        Err(source) => Err(GraphError::Node {
            node: id.to_owned(),
            source: Box::new(source),
        }),
    }
}

/// What node `id` sent in `ctx`: to the tap, then queued for every subscriber.
fn deliver(
    id: &str,
    ctx: &mut Ctx,
    subs: &BTreeMap<(String, String), Vec<(usize, String)>>,
    queue: &mut VecDeque<Event>,
    now: u64,
    opts: &mut RunOptions<'_>,
) {
    for (output, msg) in ctx.take() {
        if let Some(tap) = opts.tap.as_mut() {
            tap(id, &output, now, &msg);
        }
        if let Some(to) = subs.get(&(id.to_owned(), output.into_owned())) {
            for (i, input) in to {
                queue.push_back(Event::Input {
                    to: *i,
                    input: input.clone(),
                    msg: msg.clone(),
                });
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn emit(
    live: &mut [Live],
    subs: &BTreeMap<(String, String), Vec<(usize, String)>>,
    queue: &mut VecDeque<Event>,
    from: usize,
    ctx: &mut Ctx,
    now: u64,
    opts: &mut RunOptions<'_>,
    flow: Flow,
) -> Result<()> {
    let id = live[from].id.clone();
    deliver(&id, ctx, subs, queue, now, opts);
    if flow == Flow::Stop && live[from].running {
        live[from].running = false;
        let mut end = Ctx::new(now as i64);
        live[from]
            .node
            .finish(&mut end)
            .map_err(|source| GraphError::Node {
                node: id.clone(),
                source: Box::new(source),
            })?;
        // what finish sends still goes out, then its outputs close
        deliver(&id, &mut end, subs, queue, now, opts);
        for ((node, _), to) in subs.iter() {
            if *node == id {
                for (i, input) in to {
                    queue.push_back(Event::Closed {
                        to: *i,
                        input: input.clone(),
                    });
                }
            }
        }
    }
    Ok(())
}

fn drain(
    live: &mut [Live],
    subs: &BTreeMap<(String, String), Vec<(usize, String)>>,
    queue: &mut VecDeque<Event>,
    now: u64,
    report: &mut RunReport,
    opts: &mut RunOptions<'_>,
) -> Result<()> {
    while let Some(ev) = queue.pop_front() {
        let to = match &ev {
            Event::Input { to, .. } | Event::Closed { to, .. } => *to,
        };
        if !live[to].running {
            continue;
        }
        let mut ctx = Ctx::new(now as i64);
        let (result, timed) = match ev {
            Event::Input { input, msg, .. } => {
                report.delivered += 1;
                let kind = live[to].spec.input(&input).expect("checked");
                let t0 = std::time::Instant::now();
                let r = check_kind(&input, kind, &msg)
                    .and_then(|()| live[to].node.on_input(&mut ctx, &input, &msg));
                (r, Some(t0.elapsed().as_secs_f64()))
            }
            Event::Closed { input, .. } => {
                live[to].open.insert(input.clone(), false);
                let mut r = live[to].node.on_input_closed(&mut ctx, &input);
                // every input closed (timers never close): the stream ends, as dora's does
                let all_closed = live[to]
                    .inputs
                    .iter()
                    .all(|(k, s)| matches!(s, Source::Output { .. }) && !live[to].open[k]);
                // (a source goes on producing: its inputs are optional)
                if all_closed && !live[to].spec.source && matches!(r, Ok(Flow::Continue)) {
                    r = Ok(Flow::Stop);
                }
                (r, None)
            }
        };
        let flow = settle(&live[to].id, result, report)?;
        let sent = !ctx.is_empty();
        if let (Some(t), true) = (timed, sent) {
            report
                .busy_s
                .entry(live[to].id.clone())
                .or_default()
                .push(t);
        }
        emit(live, subs, queue, to, &mut ctx, now, opts, flow)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
