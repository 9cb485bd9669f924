//! The nodes this binary provides, one line each, and the ways to build one: from a command line
//! (`garmentflow node <name> …`, under dora), from a dataflow file's node (lockstep), or from
//! arguments in a test. Adding a node is its file in `node/` and its line in `node/mod.rs`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use dora_node_api::DoraNode;

use crate::control::{NodePlane, DEFAULT_CELL};
use crate::dataflow::{gives_flag, Dataflow, NodeSpec};
use crate::runtime::{run_stage, BuildContext, Launch, NodeDecl, Stage};

pub use crate::node::NODES;

/// The node called `name`.
pub fn find(name: &str) -> eyre::Result<&'static NodeDecl> {
    NODES.iter().find(|n| n.name == name).ok_or_else(|| {
        let names: Vec<&str> = NODES.iter().map(|n| n.name).collect();
        eyre::eyre!("unknown node `{name}` (this binary provides {})", names.join(", "))
    })
}

/// Parses a node's arguments (`argv[0]` is the program name). With `env`, the environment
/// variables the node reads are taken from it alone (each becomes its flag unless `argv` gives
/// the flag), not from this process's environment; without, clap reads the process's, as under
/// dora.
pub fn parse(
    decl: &NodeDecl,
    argv: &[String],
    env: Option<&BTreeMap<String, String>>,
) -> Result<clap::ArgMatches, clap::Error> {
    let Some(env) = env else { return decl.command().try_get_matches_from(argv) };
    let mut argv = argv.to_vec();
    for (var, flag) in env_flags(decl) {
        if let (false, Some(value)) = (gives_flag(&argv, &flag), env.get(&var)) {
            argv.push(format!("{flag}={value}"));
        }
    }
    decl.command().mut_args(|a| a.env(None::<&str>)).try_get_matches_from(argv)
}

/// Each environment variable node `decl` reads, with the flag it stands for.
pub fn env_flags(decl: &NodeDecl) -> Vec<(String, String)> {
    decl.command()
        .get_arguments()
        .filter_map(|a| Some((a.get_env()?.to_str()?.to_string(), format!("--{}", a.get_long()?))))
        .collect()
}

fn clap_error(e: clap::Error) -> eyre::Report {
    eyre::eyre!("{}", e.to_string().trim())
}

/// Builds a dataflow file's node as dora would start it: `garmentflow node <name> <args>` with
/// the node's own `env` (never this process's) and relative paths from `dir`, the dataflow's
/// folder. Fails for a node that is not one of garmentflow's or that runs its own loop.
pub fn stage_for_spec(spec: &NodeSpec, dir: &Path) -> eyre::Result<Box<dyn Stage>> {
    let (true, Some(name)) = (spec.is_garmentflow(), spec.node_name()) else {
        eyre::bail!("runs `{} {}`, not `garmentflow node <name>`", spec.path, spec.args.join(" "));
    };
    let decl = find(name)?;
    let argv: Vec<String> =
        std::iter::once(format!("garmentflow node {name}")).chain(spec.args[2..].iter().cloned()).collect();
    let matches = parse(decl, &argv, Some(&spec.env)).map_err(clap_error)?;
    decl.build(&matches, &BuildContext::in_process(dir))?.into_stage(name)
}

/// Checks a dataflow file's node without starting it: its arguments and `env` as dora would
/// give them, its inputs and outputs against the node's declared ports, and every file it names
/// ([`crate::runtime::Node::check`]). Returns the files read.
pub fn check_spec(spec: &NodeSpec, dir: &Path) -> eyre::Result<Vec<PathBuf>> {
    let (true, Some(name)) = (spec.is_garmentflow(), spec.node_name()) else {
        eyre::bail!("runs `{} {}`, not `garmentflow node <name>`", spec.path, spec.args.join(" "));
    };
    let decl = find(name)?;
    for (input, _) in &spec.inputs {
        if !decl.inputs.iter().any(|p| p.name == input) {
            let known: Vec<&str> = decl.inputs.iter().map(|p| p.name).collect();
            eyre::bail!("input `{input}`: node `{name}` reads {}", known.join(", "));
        }
    }
    for output in &spec.outputs {
        if !decl.outputs.iter().any(|p| p.name == output) {
            let known: Vec<&str> = decl.outputs.iter().map(|p| p.name).collect();
            eyre::bail!("output `{output}`: node `{name}` sends {}", known.join(", "));
        }
    }
    let argv: Vec<String> =
        std::iter::once(format!("garmentflow node {name}")).chain(spec.args[2..].iter().cloned()).collect();
    let matches = parse(decl, &argv, Some(&spec.env)).map_err(clap_error)?;
    decl.check(&matches, &BuildContext::in_process(dir))
}

/// One node's line in a whole dataflow's check.
#[derive(Debug)]
pub struct NodeCheck {
    /// The node's `id`.
    pub id: String,
    /// The files it read, or what is wrong; `None` for a node that is not garmentflow's (its
    /// own program checks its arguments).
    pub result: Option<eyre::Result<Vec<PathBuf>>>,
}

/// Checks every node of `flow` ([`check_spec`]); the file itself was checked when it was read
/// (ids, and that every input's source is some node's output).
pub fn check_dataflow(flow: &Dataflow) -> Vec<NodeCheck> {
    flow.nodes
        .iter()
        .map(|spec| NodeCheck {
            id: spec.id.clone(),
            result: spec.is_garmentflow().then(|| check_spec(spec, &flow.node_dir(spec))),
        })
        .collect()
}

/// Builds node `name` in process from `args` alone (no environment), paths relative to the
/// current directory: how tests and benchmarks drive one stage.
pub fn stage(name: &str, args: &[&str]) -> eyre::Result<Box<dyn Stage>> {
    let decl = find(name)?;
    let argv: Vec<String> = std::iter::once(name).chain(args.iter().copied()).map(str::to_string).collect();
    let matches = parse(decl, &argv, Some(&BTreeMap::new())).map_err(clap_error)?;
    decl.build(&matches, &BuildContext::in_process(Path::new(".")))?.into_stage(name)
}

/// Builds node `decl` from parsed arguments and runs it in the dataflow that started this process.
pub fn run_under_dora(decl: &NodeDecl, matches: &clap::ArgMatches) -> eyre::Result<()> {
    // Every file is read and checked before the node joins the dataflow.
    let ctx = BuildContext::dora();
    let launch = decl.build(matches, &ctx)?;
    let (node, events) = DoraNode::init_from_env().map_err(|e| eyre::eyre!("cannot join the dataflow: {e}"))?;
    match launch {
        Launch::Stage(stage) => {
            let plane = cell_plane(&ctx).map(|o| Box::new(o) as Box<dyn crate::runtime::CellPlane>);
            run_stage(stage, node, events, plane)
        }
        Launch::Own(run) => run(node, events),
    }
}

/// The control plane of the cell a node under dora belongs to (`GARMENTFLOW_CELL`, else
/// `cell`); a node that cannot reach it says so and runs without it.
fn cell_plane(ctx: &BuildContext) -> Option<NodePlane> {
    let cell = std::env::var("GARMENTFLOW_CELL").unwrap_or_else(|_| DEFAULT_CELL.to_string());
    match NodePlane::open(&cell, ctx.dataflow.as_deref()) {
        Ok(watch) => Some(watch),
        Err(e) => {
            eprintln!("warning: no control plane for this node: {e}");
            None
        }
    }
}

/// The nodes as Markdown: per node, what it does, its inputs, outputs and parameters (the
/// generated part of `crates/nodes/README.md`).
pub fn markdown() -> String {
    let mut s = String::new();
    for decl in NODES {
        let _ = writeln!(s, "### `{}`\n\n{}\n", decl.name, decl.about);
        let _ = writeln!(s, "| port | | payload | |\n|---|---|---|---|");
        for (dir, ports) in [("input", decl.inputs), ("output", decl.outputs)] {
            for p in ports {
                let _ = writeln!(s, "| `{}` | {dir} | {} | {} |", p.name, p.payload, p.about);
            }
        }
        let command = decl.command();
        let params: Vec<&clap::Arg> = command.get_arguments().filter(|a| a.get_long().is_some()).collect();
        if !params.is_empty() {
            let _ = writeln!(s, "\n| parameter | environment | default | |\n|---|---|---|---|");
            for a in params {
                let env = a.get_env().map(|e| format!("`{}`", e.to_string_lossy())).unwrap_or_default();
                let default: Vec<String> =
                    a.get_default_values().iter().map(|v| v.to_string_lossy().into_owned()).collect();
                let default = if default.is_empty() {
                    if a.is_required_set() {
                        "required".to_string()
                    } else {
                        String::new()
                    }
                } else {
                    format!("`{}`", default.join(","))
                };
                let help = a.get_help().map(|h| h.to_string()).unwrap_or_default();
                let _ = writeln!(s, "| `--{}` | {env} | {default} | {help} |", a.get_long().unwrap_or_default());
            }
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_node_has_a_distinct_name_and_a_command_clap_accepts() {
        for (i, decl) in NODES.iter().enumerate() {
            assert!(NODES[..i].iter().all(|other| other.name != decl.name), "{} twice", decl.name);
            decl.command().debug_assert();
        }
        assert!(find("dance").unwrap_err().to_string().contains("this binary provides camera, segmenter"));
    }

    #[test]
    fn a_nodes_env_becomes_its_flags_unless_its_args_give_them() {
        let decl = find("sim").unwrap();
        let env: BTreeMap<String, String> =
            [("GARMENTFLOW_SEED", "7"), ("GARMENTFLOW_SCENARIO", "cr2"), ("GARMENTFLOW_PROFILE", "ignored.yaml")]
                .into_iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect();
        let argv: Vec<String> = ["sim", "--sim", "s.yaml", "--seed", "3"].into_iter().map(String::from).collect();
        let m = parse(decl, &argv, Some(&env)).unwrap();
        assert_eq!(m.get_one::<u64>("seed"), Some(&3), "the args' flag wins");
        assert_eq!(m.get_one::<String>("scenario").map(String::as_str), Some("cr2"), "the env gives the rest");
        let missing = parse(decl, &argv[..1], Some(&BTreeMap::new())).unwrap_err().to_string();
        assert!(missing.contains("--sim"), "{missing}");
    }

    #[test]
    fn the_markdown_lists_every_node_with_its_ports_and_parameters() {
        let md = markdown();
        for decl in NODES {
            assert!(md.contains(&format!("### `{}`", decl.name)));
        }
        assert!(md.contains("| `--profile` | `GARMENTFLOW_PROFILE` | required |"), "{md}");
        assert!(md.contains("| `grasp_pose` | output |"));
    }
}
