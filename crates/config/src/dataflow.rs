//! A dataflow file (dora 1.x schema), read as much as running its nodes in process needs: each
//! node's id, executable, `args`, `env`, inputs and outputs. Errors name the file and the node.

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

use garmentflow_types::config_file::{parse_yaml, read_text};
use garmentflow_types::InputError;
use serde_yaml::Value;

/// The longest timer period accepted, milliseconds (a day).
const MAX_PERIOD_MS: u64 = 86_400_000;

/// Where an input's messages come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// `dora/timer/millis/N` (or `secs/N`): a tick every `period_ms`.
    Timer {
        /// Milliseconds between ticks.
        period_ms: u64,
    },
    /// `node/output`.
    Output {
        /// The sending node's id.
        node: String,
        /// Its output.
        output: String,
    },
}

/// One node of a dataflow file.
#[derive(Debug, Clone)]
pub struct NodeSpec {
    /// `id`.
    pub id: String,
    /// `path`: the executable dora would start.
    pub path: String,
    /// `args`, split at whitespace.
    pub args: Vec<String>,
    /// `env`, values as strings.
    pub env: BTreeMap<String, String>,
    /// `inputs`, in file order.
    pub inputs: Vec<(String, Source)>,
    /// `outputs`.
    pub outputs: Vec<String>,
    /// `deploy.working_dir`: the folder the node's machine starts it in, when the file says.
    pub working_dir: Option<PathBuf>,
}

impl NodeSpec {
    /// `<name>` when the node's args are `node <name> …`, as garmentflow's nodes are started.
    pub fn node_name(&self) -> Option<&str> {
        match self.args.as_slice() {
            [node, name, ..] if node == "node" => Some(name),
            _ => None,
        }
    }

    /// Whether this is one of garmentflow's nodes: the `garmentflow` binary run as `node <name>`.
    pub fn is_garmentflow(&self) -> bool {
        Path::new(&self.path).file_name().is_some_and(|f| f == "garmentflow") && self.node_name().is_some()
    }

    /// Whether the node's args give `flag` (which then wins over its env, as under dora).
    pub fn gives_flag(&self, flag: &str) -> bool {
        gives_flag(&self.args, flag)
    }
}

/// Whether command-line `args` give `flag`, as `--flag value` or `--flag=value`.
pub fn gives_flag(args: &[String], flag: &str) -> bool {
    args.iter().any(|a| a == flag || a.strip_prefix(flag).is_some_and(|rest| rest.starts_with('=')))
}

/// A dataflow file (dora 1.x schema), as much of it as lockstep needs.
#[derive(Debug, Clone)]
pub struct Dataflow {
    /// The file it was read from.
    pub file: PathBuf,
    /// Its nodes, in file order.
    pub nodes: Vec<NodeSpec>,
}

impl Dataflow {
    /// Reads a dataflow file; errors name the file and, where it applies, the node.
    pub fn from_yaml_file(path: &Path) -> Result<Self, InputError> {
        Self::from_yaml_str(&read_text(path)?, path)
    }

    /// Parses dataflow YAML read from `path`, with the same checks.
    pub fn from_yaml_str(text: &str, path: &Path) -> Result<Self, InputError> {
        // dora's schema, not ours: read as a document (the one reader, with its size limit), then
        // the parts lockstep and the checks use are checked here.
        let doc: Value = parse_yaml(text, path)?;
        let fail = |what: String| InputError::new(path, what);
        let nodes = doc.get("nodes").and_then(Value::as_sequence).ok_or_else(|| fail("no `nodes` list".into()))?;
        let nodes = nodes
            .iter()
            .enumerate()
            .map(|(i, n)| node_spec(n).map_err(|e| fail(format!("node {}: {e}", i + 1))))
            .collect::<Result<Vec<_>, _>>()?;
        // Sets, not scans: a file may hold many nodes, and the checks stay linear in its size.
        let mut ids = HashSet::new();
        for n in &nodes {
            if !ids.insert(n.id.as_str()) {
                return Err(fail(format!("node id `{}` is used twice", n.id)));
            }
        }
        let sent: HashSet<(&str, &str)> =
            nodes.iter().flat_map(|n| n.outputs.iter().map(|o| (n.id.as_str(), o.as_str()))).collect();
        for n in &nodes {
            for (input, source) in &n.inputs {
                if let Source::Output { node, output } = source {
                    let known = sent.contains(&(node.as_str(), output.as_str()));
                    if !known {
                        return Err(fail(format!("node `{}` input `{input}`: no node sends `{node}/{output}`", n.id)));
                    }
                }
            }
        }
        Ok(Self { file: path.to_path_buf(), nodes })
    }

    /// The folder the file lies in: dora starts nodes there, so their relative paths start there.
    pub fn dir(&self) -> &Path {
        self.file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."))
    }

    /// The folder dora starts `node` in: its `deploy.working_dir` where the file gives one (a
    /// relative one taken from the file's folder), else the file's folder.
    pub fn node_dir(&self, node: &NodeSpec) -> PathBuf {
        match &node.working_dir {
            Some(dir) => self.dir().join(dir),
            None => self.dir().to_path_buf(),
        }
    }
}

/// Where the nodes of a dataflow run when it is split across machines: what dora's per-node
/// `deploy` block says (`machine`: the id a daemon was started with, `dora daemon --machine-id`;
/// `working_dir`: the folder that machine starts the node in).
#[derive(Debug, Clone)]
pub struct Placement {
    /// The machine of each node named here, by node id.
    pub machines: BTreeMap<String, String>,
    /// The machine of every other node.
    pub others: String,
    /// Each machine's folder for its nodes (its copy of the repository, built), where it differs
    /// from `working_dir`.
    pub working_dirs: BTreeMap<String, PathBuf>,
    /// The folder for the machines not in `working_dirs`.
    pub working_dir: PathBuf,
}

impl Placement {
    /// The machine that runs `node`.
    pub fn machine_of(&self, node: &str) -> &str {
        self.machines.get(node).unwrap_or(&self.others)
    }

    fn working_dir_of(&self, machine: &str) -> &Path {
        self.working_dirs.get(machine).unwrap_or(&self.working_dir)
    }
}

/// Dataflow YAML `text` (read from `path`) with every node given a `deploy` block as `placement`
/// says (replacing any it had), ready for `dora start` against daemons with those machine ids.
/// The file is checked as [`Dataflow::from_yaml_str`] checks it; a node id `placement` names
/// that the file lacks, a machine id that is not a plain name, or a folder that is not absolute
/// (it is a path on another machine: nothing here can resolve it) is an error naming the file.
pub fn deploy(text: &str, path: &Path, placement: &Placement) -> Result<String, InputError> {
    let flow = Dataflow::from_yaml_str(text, path)?;
    let fail = |what: String| InputError::new(path, what);
    for node in placement.machines.keys() {
        if !flow.nodes.iter().any(|n| &n.id == node) {
            return Err(fail(format!("no node `{node}` to place")));
        }
    }
    let machines = placement.machines.values().chain([&placement.others]).chain(placement.working_dirs.keys());
    for machine in machines {
        let plain = !machine.is_empty() && machine.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c));
        if !plain {
            return Err(fail(format!("machine id `{machine}` is not a plain name (letters, digits, `-`, `_`, `.`)")));
        }
    }
    for dir in placement.working_dirs.values().chain([&placement.working_dir]) {
        if !dir.is_absolute() {
            return Err(fail(format!("working folder {} is not an absolute path", dir.display())));
        }
    }
    let mut doc: Value = parse_yaml(text, path)?;
    let nodes = doc.get_mut("nodes").and_then(Value::as_sequence_mut).ok_or_else(|| fail("no `nodes` list".into()))?;
    for (node, spec) in nodes.iter_mut().zip(&flow.nodes) {
        let machine = placement.machine_of(&spec.id);
        let mut deploy = serde_yaml::Mapping::new();
        deploy.insert("machine".into(), machine.into());
        deploy.insert("working_dir".into(), placement.working_dir_of(machine).display().to_string().into());
        let node = node.as_mapping_mut().ok_or_else(|| fail(format!("node `{}` is not a mapping", spec.id)))?;
        node.insert("deploy".into(), Value::Mapping(deploy));
    }
    serde_yaml::to_string(&doc).map_err(|e| fail(format!("cannot write the placed dataflow: {e}")))
}

fn scalar(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        Value::Bool(b) => Some(b.to_string()),
        _ => None,
    }
}

fn node_spec(n: &Value) -> Result<NodeSpec, String> {
    let id = n.get("id").and_then(scalar).ok_or("no `id`")?;
    let field = |key: &str| n.get(key).and_then(scalar);
    let path = field("path").ok_or(format!("`{id}` has no `path`"))?;
    let args = field("args").unwrap_or_default();
    if args.contains(['"', '\'', '\\']) {
        return Err(format!("`{id}`: quoted `args` are not supported here: {args}"));
    }
    let mut env = BTreeMap::new();
    if let Some(map) = mapping(n, "env", &id)? {
        for (k, v) in map {
            let (Some(k), Some(v)) = (scalar(k), scalar(v)) else {
                return Err(format!("`{id}`: env entries must be scalars"));
            };
            env.insert(k, v);
        }
    }
    let mut inputs = Vec::new();
    if let Some(map) = mapping(n, "inputs", &id)? {
        for (k, v) in map {
            let input = scalar(k).ok_or(format!("`{id}`: an input name is not a string"))?;
            let source = match v {
                Value::Mapping(m) => m.get("source").and_then(scalar),
                v => scalar(v),
            }
            .ok_or(format!("`{id}` input `{input}` has no source"))?;
            inputs.push((input.clone(), parse_source(&source).map_err(|e| format!("`{id}` input `{input}`: {e}"))?));
        }
    }
    let outputs = match n.get("outputs") {
        None => Vec::new(),
        Some(Value::Sequence(s)) => {
            s.iter().map(|o| scalar(o).ok_or(format!("`{id}`: bad output"))).collect::<Result<_, _>>()?
        }
        Some(_) => return Err(format!("`{id}`: `outputs` is not a list")),
    };
    let working_dir = match mapping(n, "deploy", &id)? {
        None => None,
        Some(deploy) => match deploy.get("working_dir") {
            None | Some(Value::Null) => None,
            Some(dir) => Some(PathBuf::from(scalar(dir).ok_or(format!("`{id}`: `deploy.working_dir` is not a path"))?)),
        },
    };
    let args = args.split_whitespace().map(str::to_string).collect();
    Ok(NodeSpec { id, path, args, env, inputs, outputs, working_dir })
}

/// Field `key` of node `id`: absent, or a mapping.
fn mapping<'a>(n: &'a Value, key: &str, id: &str) -> Result<Option<&'a serde_yaml::Mapping>, String> {
    match n.get(key) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::Mapping(m)) => Ok(Some(m)),
        Some(_) => Err(format!("`{id}`: `{key}` is not a mapping")),
    }
}

fn parse_source(s: &str) -> Result<Source, String> {
    let parts: Vec<&str> = s.split('/').collect();
    match parts.as_slice() {
        ["dora", "timer", unit, n] => {
            let n: u64 = n.parse().map_err(|_| format!("bad timer period in `{s}`"))?;
            let period_ms = match *unit {
                "millis" => Some(n),
                "secs" => n.checked_mul(1000),
                _ => return Err(format!("unknown timer unit in `{s}`")),
            };
            let period_ms = period_ms.filter(|p| (1..=MAX_PERIOD_MS).contains(p));
            let Some(period_ms) = period_ms else {
                return Err(format!("timer period in `{s}` is not between 1 ms and a day"));
            };
            Ok(Source::Timer { period_ms })
        }
        [node, output] if !node.is_empty() && !output.is_empty() => {
            Ok(Source::Output { node: node.to_string(), output: output.to_string() })
        }
        _ => Err(format!("`{s}` is neither `node/output` nor a dora timer")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FLOW: &str = "nodes:\n  - id: sim\n    path: target/release/garmentflow\n    args: node sim\n    outputs: [depth]\n  - id: segmenter\n    path: target/release/garmentflow\n    args: node segmenter\n    inputs:\n      depth: sim/depth\n";

    fn placement() -> Placement {
        Placement {
            machines: [("segmenter".to_string(), "gpu".to_string())].into(),
            others: "cell".into(),
            working_dirs: [("gpu".to_string(), PathBuf::from("/opt/garmentflow"))].into(),
            working_dir: "/home/robot/garmentflow".into(),
        }
    }

    #[test]
    fn a_placed_dataflow_pins_each_node_to_its_machine_and_folder() {
        let placed = deploy(FLOW, Path::new("flow.yml"), &placement()).unwrap();
        let doc: Value = serde_yaml::from_str(&placed).unwrap();
        let deploy_of =
            |i: usize| (doc["nodes"][i]["deploy"]["machine"].clone(), doc["nodes"][i]["deploy"]["working_dir"].clone());
        assert_eq!(deploy_of(0), ("cell".into(), "/home/robot/garmentflow".into()));
        assert_eq!(deploy_of(1), ("gpu".into(), "/opt/garmentflow".into()));
        // Still the same dataflow, and read back its nodes start in their machine's folder.
        let flow = Dataflow::from_yaml_str(&placed, Path::new("out/flow.yml")).unwrap();
        assert_eq!(
            flow.nodes[1].inputs,
            [("depth".to_string(), Source::Output { node: "sim".into(), output: "depth".into() })]
        );
        assert_eq!(flow.node_dir(&flow.nodes[1]), Path::new("/opt/garmentflow"));
        assert_eq!(
            Dataflow::from_yaml_str(FLOW, Path::new("d/flow.yml")).unwrap().node_dir(&flow.nodes[0]),
            Path::new("/home/robot/garmentflow")
        );
    }

    #[test]
    fn placing_a_node_the_file_lacks_or_a_folder_on_no_particular_machine_is_refused() {
        let mut p = placement();
        p.machines.insert("segmentr".into(), "gpu".into());
        let e = deploy(FLOW, Path::new("flow.yml"), &p).unwrap_err().to_string();
        assert!(e.contains("flow.yml") && e.contains("no node `segmentr`"), "{e}");
        let mut p = placement();
        p.working_dir = "garmentflow".into();
        let e = deploy(FLOW, Path::new("flow.yml"), &p).unwrap_err().to_string();
        assert!(e.contains("not an absolute path"), "{e}");
        let mut p = placement();
        p.others = "cell computer".into();
        let e = deploy(FLOW, Path::new("flow.yml"), &p).unwrap_err().to_string();
        assert!(e.contains("`cell computer` is not a plain name"), "{e}");
        let e = deploy("nodes: 3\n", Path::new("flow.yml"), &placement()).unwrap_err().to_string();
        assert!(e.contains("no `nodes` list"), "{e}");
    }
}
