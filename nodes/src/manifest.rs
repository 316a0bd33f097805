//! Each node's contract as dora-hub's node manifest (`dora-node.yml`, `apiVersion: 1`), made
//! from its [`Spec`]: its ports with their message kinds and docs, its environment variables
//! with their types, defaults, choices and help (from the clap `Config`).
//!
//! `operators/<op>/dora-node.yml` holds what [`manifest`] makes; `nodes/tests/contracts.rs`
//! fails when the two differ (`FF_BLESS=1` rewrites the files) and
//! `tests/dataflows.rs` has `dora validate --node-manifest` accept each file.

use std::collections::BTreeMap;

use feelforce_node::{EnvVar, Port, PortKind, Spec};
use serde::{Deserialize, Serialize};

/// The manifest's file name (dora's `MANIFEST_FILENAME`).
pub const FILE_NAME: &str = "dora-node.yml";
/// The index namespace of feelforce's nodes.
pub const NAMESPACE: &str = "feelforce";

/// dora-hub's `NodeManifest` (the fields feelforce writes; unknown fields are refused, as
/// dora refuses them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The manifest schema version: 1.
    #[serde(rename = "apiVersion")]
    pub api_version: u64,
    /// The binary's name.
    pub name: String,
    /// [`NAMESPACE`].
    pub namespace: String,
    /// The node's one line ([`Spec::about`]) and what else it accepts.
    pub description: String,
    /// dora-hub categories.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub categories: Vec<String>,
    /// Search words.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub keywords: Vec<String>,
    /// `rust`.
    pub runtime: String,
    /// The built binary, relative to the operator's folder.
    pub entrypoint: String,
    /// The command that builds it there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub build: Option<String>,
    /// `<os>-<arch>` it is built and tested on.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub platforms: Vec<String>,
    /// The dora versions it runs with.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dora: Option<String>,
    /// Declared inputs.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub inputs: BTreeMap<String, PortDef>,
    /// Declared outputs.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub outputs: BTreeMap<String, PortDef>,
    /// The configuration: one variable per clap argument.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub env: BTreeMap<String, EnvDef>,
    /// The message kinds the ports carry (feelforce-schemas), under [`NAMESPACE`].
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub types: BTreeMap<String, TypeDef>,
}

/// One port.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PortDef {
    /// Its type URN (none: any message, or a timer).
    #[serde(default, rename = "type", skip_serializing_if = "Option::is_none")]
    pub ty: Option<String>,
    /// Inputs: whether the dataflow must wire it (feelforce's nodes check their own wiring:
    /// `false` for every input).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub required: Option<bool>,
    /// What it is for.
    pub description: String,
}

/// One environment variable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvDef {
    /// `string`, `int`, `float` or `bool`.
    #[serde(rename = "type")]
    pub ty: String,
    /// Its default, typed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub default: Option<serde_yaml::Value>,
    /// The help text, with its choices and whether it is a path.
    pub description: String,
}

/// A shipped type (a feelforce-schemas message kind).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TypeDef {
    /// Its Arrow type: every feelforce message is a struct array.
    pub arrow: String,
    /// Where it is defined.
    pub description: String,
}

/// The type URN of a message kind.
pub fn type_urn(kind: &str) -> String {
    format!("{NAMESPACE}/msg/v1/{kind}")
}

fn categories(name: &str) -> &'static [&'static str] {
    match name {
        "ff-camera-source" | "ff-glove-source" => &["sensor"],
        "ff-synthetic-source" => &["sensor", "simulator"],
        "ff-sim" => &["simulator", "robot"],
        "ff-recorder" | "ff-dataset-writer" | "ff-session" => &["recorder"],
        "ff-replay" => &["recorder", "sensor"],
        "ff-keypoint-detector" | "ff-policy" => &["ml-inference"],
        "ff-point-tracker" | "ff-triangulator" | "ff-retargeter" => &["transform"],
        "ff-gap-filler" => &["filter"],
        "ff-force-controller" => &["robot", "actuator"],
        "ff-franka-sink" => &["actuator", "robot"],
        "ff-estop" => &["robot"],
        "ff-view" => &["visualization"],
        _ => &[],
    }
}

fn port(p: &Port, input: bool, types: &mut BTreeMap<String, TypeDef>) -> PortDef {
    let ty = match p.kind {
        PortKind::Message(kind) => {
            let urn = type_urn(kind);
            types.entry(urn.clone()).or_insert_with(|| TypeDef {
                arrow: "Struct".into(),
                description: format!(
                    "feelforce-schemas message kind `{kind}` (the `ff.kind` metadata key)"
                ),
            });
            Some(urn)
        }
        PortKind::Any | PortKind::Timer => None,
    };
    let what = match p.kind {
        PortKind::Message(_) => String::new(),
        PortKind::Any => " (any message)".into(),
        PortKind::Timer => " (a timer: `dora/timer/...` or a clock's ticks)".into(),
    };
    PortDef {
        ty,
        required: input.then_some(false),
        description: format!("{}{what}", p.doc),
    }
}

fn typed_default(kind: &str, value: &str) -> serde_yaml::Value {
    use serde_yaml::Value;
    match kind {
        "bool" => value.parse::<bool>().map(Value::Bool).ok(),
        "int" => value.parse::<i64>().map(|v| Value::Number(v.into())).ok(),
        "float" => value.parse::<f64>().map(|v| Value::Number(v.into())).ok(),
        _ => None,
    }
    .unwrap_or_else(|| Value::String(value.to_owned()))
}

fn env(e: &EnvVar) -> EnvDef {
    let mut description = e.help.trim().trim_end_matches('.').to_owned();
    if description.is_empty() {
        description = e.name.clone();
    }
    if !e.choices.is_empty() && e.kind != "bool" {
        description.push_str(&format!("; one of: {}", e.choices.join(", ")));
    }
    if e.path && !description.contains("relative") {
        description.push_str("; a path, relative to the dataflow's folder");
    } else if e.maybe_path {
        description.push_str("; a file or folder of that name in the dataflow's folder is a path");
    }
    if e.process {
        description.push_str("; read from the process environment");
    }
    EnvDef {
        ty: e.kind.to_owned(),
        default: e.default.as_deref().map(|d| typed_default(e.kind, d)),
        description,
    }
}

/// The manifest of `spec`, whose binary is built in its operator's folder.
pub fn manifest(spec: &Spec) -> Manifest {
    let mut types = BTreeMap::new();
    let inputs = spec
        .inputs
        .iter()
        .map(|p| (p.id.to_owned(), port(p, true, &mut types)))
        .collect();
    let outputs = spec
        .outputs
        .iter()
        .map(|p| (p.id.to_owned(), port(p, false, &mut types)))
        .collect();
    let mut description = spec.about.to_owned();
    let kind = |k: PortKind| match k {
        PortKind::Message(kind) => format!("`{kind}`"),
        PortKind::Any => "any message".into(),
        PortKind::Timer => "a timer".into(),
    };
    if let Some(k) = spec.any_inputs {
        description.push_str(&format!(
            ". Inputs of any other id are accepted too ({})",
            kind(k)
        ));
    }
    if let Some(k) = spec.any_outputs {
        description.push_str(&format!(
            ". Outputs of any other id may be declared too ({})",
            kind(k)
        ));
    }
    if spec.source {
        description.push_str(". A source: it produces on its own");
    }
    let keywords = spec
        .name
        .trim_start_matches("ff-")
        .split('-')
        .map(str::to_owned)
        .chain(["feelforce".to_owned()])
        .collect();
    Manifest {
        api_version: 1,
        name: spec.name.to_owned(),
        namespace: NAMESPACE.into(),
        description,
        categories: categories(spec.name)
            .iter()
            .map(|c| (*c).to_owned())
            .collect(),
        keywords,
        runtime: "rust".into(),
        entrypoint: format!("target/release/{}", spec.name),
        build: Some(format!(
            "cargo build --release --target-dir target --bin {}",
            spec.name
        )),
        platforms: vec!["linux-x86_64".into()],
        dora: Some("^1.1".into()),
        inputs,
        outputs,
        env: spec.env.iter().map(|e| (e.name.clone(), env(e))).collect(),
        types,
    }
}

/// The file's text: a header saying where it comes from, then [`manifest`] as YAML.
pub fn manifest_yaml(spec: &Spec) -> String {
    let body = serde_yaml::to_string(&manifest(spec)).expect("a manifest serialises");
    format!(
        "# dora-hub node manifest of {name}, generated from its NodeDef and clap Config:\n\
         # do not edit; after changing the code run\n\
         #   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts\n\
         {body}",
        name = spec.name
    )
}
