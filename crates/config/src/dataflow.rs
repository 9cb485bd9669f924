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
    Ok(NodeSpec { id, path, args: args.split_whitespace().map(str::to_string).collect(), env, inputs, outputs })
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
