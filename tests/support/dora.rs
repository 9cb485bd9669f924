//! What the dataflow tests share: writing a dataflow with a recorder added, running it under the
//! real dora CLI, and reading the executive's path through the tree from the recording.

use std::path::{Path, PathBuf};
use std::process::Command;

use dora_node_api::Parameter;
use garmentflow_nodes::recording::Recorded;
use serde_yaml::{Mapping, Value};

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// The nodes of `dataflow.sim.yml` run from the test binary, with absolute configuration paths
/// and the HSV collar profile (the painted collar's run is the same on every machine).
#[allow(dead_code)] // each test binary that includes this module uses some of it
pub fn sim_nodes() -> Vec<Value> {
    let root = repo();
    let bin = env!("CARGO_BIN_EXE_garmentflow");
    let doc: Value = serde_yaml::from_str(&std::fs::read_to_string(root.join("dataflow.sim.yml")).unwrap()).unwrap();
    let mut nodes = doc["nodes"].as_sequence().unwrap().clone();
    for node in &mut nodes {
        let m = node.as_mapping_mut().unwrap();
        m.remove("build");
        m.insert("path".into(), bin.into());
        if let Some(env) = m.get_mut("env").and_then(Value::as_mapping_mut) {
            for (key, value) in env.iter_mut() {
                let rel = value.as_str().unwrap_or_default();
                if key.as_str() == Some("GARMENTFLOW_PROFILE") {
                    *value = root.join("config/regions/collar.yaml").display().to_string().into();
                } else if key.as_str().is_some_and(|k| k != "GARMENTFLOW_SCENARIO") && rel.starts_with("config/") {
                    *value = root.join(rel).display().to_string().into();
                }
            }
        }
    }
    nodes
}

/// Writes `nodes` plus a recorder of `topics` (`node/output`, into `<dir>/run.mcap`) as
/// `<dir>/<name>`.
pub fn write_with_recorder(mut nodes: Vec<Value>, dir: &Path, topics: &[&str], name: &str) -> PathBuf {
    let bin = env!("CARGO_BIN_EXE_garmentflow");
    let inputs: String = topics.iter().map(|t| format!("  {}: {t}\n", t.replace('/', "."))).collect();
    let recorder = format!(
        "id: record\npath: {bin}\nargs: node record --output {}\ninputs:\n{inputs}",
        dir.join("run.mcap").display()
    );
    nodes.push(serde_yaml::from_str(&recorder).unwrap());
    let mut out = Mapping::new();
    out.insert("nodes".into(), Value::Sequence(nodes));
    let path = dir.join(name);
    std::fs::write(&path, serde_yaml::to_string(&out).unwrap()).unwrap();
    path
}

/// Runs `dora run --stop-after <stop_after> <flow>` in `dir`, asserts it succeeded, and returns
/// its output.
#[allow(dead_code)] // each test binary that includes this module uses some of it
pub fn run_dora(flow: &Path, dir: &Path, stop_after: &str) -> String {
    run_dora_with(flow, dir, stop_after, None)
}

/// [`run_dora`] with every node in the cell named `cell` (`GARMENTFLOW_CELL` in the environment
/// dora starts the nodes with).
#[allow(dead_code)]
pub fn run_dora_in_cell(flow: &Path, dir: &Path, stop_after: &str, cell: &str) -> String {
    run_dora_with(flow, dir, stop_after, Some(cell))
}

fn run_dora_with(flow: &Path, dir: &Path, stop_after: &str, cell: Option<&str>) -> String {
    let mut dora = Command::new("dora");
    if let Some(cell) = cell {
        dora.env("GARMENTFLOW_CELL", cell);
    }
    let out = dora
        .args(["run", "--stop-after", stop_after])
        .arg(flow)
        .current_dir(dir)
        .output()
        .expect("the dora CLI (pip install dora-rs-cli==1.1.0; .ci/run installs it)");
    let logs = format!("{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "dora run failed:\n{logs}");
    logs
}

/// The tree's active leaves over the recorded statuses, each run of the same leaf once.
#[allow(dead_code)]
pub fn visited(statuses: &[&Recorded]) -> Vec<String> {
    let mut visited: Vec<String> = Vec::new();
    for s in statuses {
        if let Some(Parameter::ListString(active)) = s.metadata.get("active") {
            for a in active {
                if visited.last() != Some(a) {
                    visited.push(a.clone());
                }
            }
        }
    }
    visited
}

/// How many of `order` appear in `visited` in that order.
#[allow(dead_code)]
pub fn in_order(visited: &[String], order: &[&str]) -> usize {
    let mut at = 0;
    for name in visited {
        if at < order.len() && name == order[at] {
            at += 1;
        }
    }
    at
}
