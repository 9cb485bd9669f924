//! The house rules, read from `cargo metadata`: every crate of the workspace sits on a layer and
//! depends only on crates of lower layers (so nothing imports upward and there are no cycles);
//! an operator never imports dora or any runtime; a driver never imports perception; each
//! heavy runtime library enters in exactly one crate.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

/// Each workspace crate's layer: a crate may depend only on crates of a lower layer.
const LAYERS: &[(&str, u32)] = &[
    ("garmentflow-types", 0),
    // Operator cores and the other pure libraries: types only (and each other, one way).
    ("garmentflow-camera", 1),
    ("garmentflow-clusterer", 1),
    ("garmentflow-skeletoniser", 1),
    ("garmentflow-surface-variation", 1),
    ("garmentflow-pose", 1),
    ("garmentflow-hang-check", 1),
    ("garmentflow-motion", 1),
    ("garmentflow-behaviors", 1),
    ("garmentflow-viz", 1),
    ("garmentflow-recording", 1),
    ("garmentflow-segmenter", 2),
    ("garmentflow-drivers", 2),
    ("garmentflow-executive", 2),
    ("garmentflow-treelog", 2),
    ("garmentflow-sim", 2),
    // The pipeline and the configuration that chooses its variants.
    ("garmentflow-perception", 3),
    ("garmentflow-config", 4),
    ("garmentflow-dataset", 4),
    // Adapters: the dora nodes, then the one binary.
    ("garmentflow-nodes", 5),
    // The benchmarks (they run the whole cell in lockstep), then the one binary.
    ("garmentflow-bench", 6),
    ("garmentflow", 7),
];

/// Libraries that may enter the build in one crate only.
const ONLY_IN: &[(&str, &[&str])] = &[
    ("dora-node-api", &["garmentflow-nodes", "garmentflow"]),
    ("rerun", &["garmentflow-viz"]),
    ("mujoco-rs", &["garmentflow-sim"]),
    ("ort", &["garmentflow-segmenter"]),
    ("iceoryx2", &["garmentflow-nodes"]),
    ("rusqlite", &["garmentflow-treelog"]),
    ("ratatui", &["garmentflow"]),
];

const OPERATORS: &[&str] = &[
    "garmentflow-camera",
    "garmentflow-segmenter",
    "garmentflow-clusterer",
    "garmentflow-skeletoniser",
    "garmentflow-surface-variation",
    "garmentflow-pose",
    "garmentflow-hang-check",
];

/// Each workspace crate with its normal (not dev or build) dependencies.
fn workspace() -> BTreeMap<String, Vec<String>> {
    let root =
        Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into())).join("../..");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["metadata", "--no-deps", "--format-version", "1", "--offline"])
        .current_dir(&root)
        .output()
        .expect("cargo metadata");
    assert!(out.status.success(), "cargo metadata: {}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    doc["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let deps = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["kind"].is_null())
                .map(|d| d["name"].as_str().unwrap().to_string())
                .collect();
            (p["name"].as_str().unwrap().to_string(), deps)
        })
        .collect()
}

fn layer(name: &str) -> Option<u32> {
    LAYERS.iter().find(|(n, _)| *n == name).map(|(_, l)| *l)
}

#[test]
fn every_crate_depends_only_on_lower_layers() {
    let crates = workspace();
    for name in crates.keys() {
        assert!(layer(name).is_some(), "{name} has no layer in tests/architecture.rs: give it one");
    }
    for (name, deps) in &crates {
        let own = layer(name).unwrap();
        for dep in deps.iter().filter(|d| crates.contains_key(*d)) {
            let theirs = layer(dep).unwrap();
            assert!(theirs < own, "{name} (layer {own}) depends on {dep} (layer {theirs}): nothing imports upward");
        }
    }
}

#[test]
fn operators_import_no_runtime_and_drivers_no_perception() {
    let crates = workspace();
    for op in OPERATORS {
        for dep in &crates[*op] {
            let workspace_dep = crates.contains_key(dep);
            assert!(
                !workspace_dep || dep == "garmentflow-types" || OPERATORS.contains(&dep.as_str()),
                "operator {op} depends on {dep}: an operator imports only types and other operators"
            );
            assert!(!dep.starts_with("dora") && dep != "iceoryx2", "operator {op} imports the runtime ({dep})");
        }
    }
    for dep in &crates["garmentflow-drivers"] {
        assert!(
            !OPERATORS.contains(&dep.as_str()) && dep != "garmentflow-perception",
            "the drivers depend on {dep}: a driver never imports perception"
        );
    }
}

#[test]
fn each_runtime_library_enters_in_its_own_crate() {
    for (name, deps) in workspace() {
        for (library, allowed) in ONLY_IN {
            if deps.iter().any(|d| d == library) {
                assert!(allowed.contains(&name.as_str()), "{name} depends on {library}, which belongs to {allowed:?}");
            }
        }
    }
}
