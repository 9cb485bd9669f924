//! `garmentflow node <name> …`: one of the dataflow's nodes (started by dora, not by hand). Each
//! node declares its own arguments (`crates/nodes/src/node/`); this command only dispatches.

use std::process::ExitCode;

use clap::Args;
use garmentflow_nodes::registry::{self, NODES};

/// Arguments of `garmentflow node`. Its own `--help` is handled here, so that
/// `garmentflow node <name> --help` reaches the node's arguments.
#[derive(Args)]
#[command(after_help = node_list(), disable_help_flag = true)]
pub struct NodeArgs {
    /// The node (see the list below); `garmentflow node <name> --help` shows its arguments.
    #[arg(allow_hyphen_values = true)]
    name: String,
    /// The node's own arguments.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    args: Vec<String>,
}

fn node_list() -> String {
    let width = NODES.iter().map(|n| n.name.len()).max().unwrap_or(0);
    let lines: Vec<String> = NODES.iter().map(|n| format!("  {:width$}  {}", n.name, n.about)).collect();
    format!("Nodes:\n{}", lines.join("\n"))
}

/// Runs the node; configuration errors exit 1 with one line.
pub fn run(args: &NodeArgs) -> ExitCode {
    if matches!(args.name.as_str(), "-h" | "--help") {
        println!("Run one of the dataflow's nodes (dora starts these; see dataflow.yml)\n");
        println!("Usage: garmentflow node <NAME> [ARGS]...   (garmentflow node <NAME> --help: its arguments)\n");
        println!("{}", node_list());
        return ExitCode::SUCCESS;
    }
    let decl = match registry::find(&args.name) {
        Ok(decl) => decl,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    let argv: Vec<String> =
        std::iter::once(format!("garmentflow node {}", args.name)).chain(args.args.iter().cloned()).collect();
    let matches = match registry::parse(decl, &argv, None) {
        Ok(m) => m,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { ExitCode::from(1) } else { ExitCode::SUCCESS };
        }
    };
    match registry::run_under_dora(decl, &matches) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: node {}: {e:#}", args.name);
            ExitCode::from(1)
        }
    }
}
