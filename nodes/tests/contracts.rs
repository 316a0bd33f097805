//! Each registered node's `node.yml` contract lists exactly the inputs, outputs and `FF_*`
//! variables the code declares (its `NodeDef`): the contract cannot drift from the code.

use std::collections::BTreeSet;
use std::path::Path;

use feelforce_nodes::Nodes;

fn keys(v: &serde_yaml::Value, key: &str) -> BTreeSet<String> {
    v.get(key)
        .and_then(|m| m.as_mapping())
        .map(|m| {
            m.keys()
                .filter_map(|k| k.as_str().map(str::to_owned))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn node_yml_contracts_match_the_code() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../operators");
    let mut problems = Vec::new();
    for spec in Nodes::specs() {
        let found = std::fs::read_dir(&root)
            .unwrap()
            .flatten()
            .map(|e| e.path().join("node.yml"))
            .filter(|p| p.is_file())
            .find_map(|p| {
                let v: serde_yaml::Value =
                    serde_yaml::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
                (v.get("id").and_then(|i| i.as_str()) == Some(spec.name)).then_some((p, v))
            });
        let Some((path, v)) = found else {
            problems.push(format!(
                "{}: no operators/*/node.yml with this id",
                spec.name
            ));
            continue;
        };
        let inputs: BTreeSet<String> = spec.inputs.iter().map(|p| p.id.to_owned()).collect();
        let outputs: BTreeSet<String> = spec.outputs.iter().map(|p| p.id.to_owned()).collect();
        let env: BTreeSet<String> = spec
            .env
            .iter()
            .map(|e| e.name.clone())
            .filter(|n| n.starts_with("FF_"))
            .collect();
        let yi = keys(&v, "inputs");
        let yi: BTreeSet<String> = if spec.any_inputs.is_some() {
            yi.intersection(&inputs).cloned().collect()
        } else {
            yi
        };
        let ye: BTreeSet<String> = keys(&v, "env")
            .into_iter()
            .filter(|n| n.starts_with("FF_"))
            .collect();
        let yo = keys(&v, "outputs");
        let yo: BTreeSet<String> = if spec.any_outputs.is_some() {
            yo.intersection(&outputs).cloned().collect()
        } else {
            yo
        };
        for (what, code, yml) in [
            ("inputs", inputs, yi),
            ("outputs", outputs, yo),
            ("env", env, ye),
        ] {
            if code != yml {
                problems.push(format!(
                    "{}: {what}: only in the code {:?}, only in node.yml {:?}",
                    path.display(),
                    code.difference(&yml).collect::<Vec<_>>(),
                    yml.difference(&code).collect::<Vec<_>>()
                ));
            }
        }
    }
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
}

/// The operator folder whose Cargo.toml builds binary `name`.
fn operator_dir(name: &str) -> Option<std::path::PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../operators");
    let mut dirs: Vec<_> = std::fs::read_dir(&root)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    dirs.sort();
    dirs.into_iter().find(|d| {
        std::fs::read_to_string(d.join("Cargo.toml"))
            .is_ok_and(|t| t.contains(&format!("name = \"{name}\"")))
    })
}

/// Each operator's `dora-node.yml` (dora-hub's node manifest) is what the code makes of its
/// `NodeDef` and clap `Config` (`feelforce_nodes::manifest`): a port, a variable, a default or
/// a help text changed in the code and not in the file fails here. `FF_BLESS=1` rewrites the
/// files.
#[test]
fn dora_node_manifests_are_generated_from_the_code() {
    use feelforce_nodes::manifest::{FILE_NAME, Manifest, manifest, manifest_yaml};
    let bless = std::env::var_os("FF_BLESS").is_some();
    let mut problems = Vec::new();
    for spec in Nodes::specs() {
        let Some(dir) = operator_dir(spec.name) else {
            problems.push(format!(
                "{}: no operators/*/Cargo.toml builds it",
                spec.name
            ));
            continue;
        };
        let path = dir.join(FILE_NAME);
        let want = manifest_yaml(&spec);
        if bless {
            std::fs::write(&path, &want).unwrap();
        }
        let have = std::fs::read_to_string(&path).unwrap_or_default();
        if have != want {
            problems.push(format!(
                "{} differs from the code (run `FF_BLESS=1 cargo test -p feelforce-nodes --test contracts`)",
                path.display()
            ));
            continue;
        }
        // dora-hub's shape: every field known (dora refuses unknown ones), read back the same
        let back: Manifest =
            serde_yaml::from_str(&have).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(back, manifest(&spec), "{}", path.display());
        for (id, port) in back.inputs.iter().chain(&back.outputs) {
            if let Some(t) = &port.ty {
                assert!(
                    back.types.contains_key(t),
                    "{}: {id}: {t} not in types",
                    path.display()
                );
            }
        }
    }
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
}
