//! `garmentflow tree`: tools for the executive's behaviour trees.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Subcommand};
use garmentflow_behaviors::{nodes_model_xml, Tree};
use garmentflow_executive::{registry, Cell};

/// Arguments of `garmentflow tree`.
#[derive(Args)]
pub struct TreeArgs {
    #[command(subcommand)]
    action: TreeAction,
}

#[derive(Subcommand)]
enum TreeAction {
    /// Print the TreeNodesModel of the executive's leaves (paste it into a tree file for Groot2).
    Model,
    /// Load a tree file against the executive's leaves: unknown nodes or ports, malformed
    /// attributes and type clashes are reported with file and line.
    Check {
        /// The tree file (BehaviorTree.CPP v4 XML).
        file: PathBuf,
    },
}

/// Runs `garmentflow tree`.
pub fn run(args: &TreeArgs) -> ExitCode {
    match &args.action {
        TreeAction::Model => {
            print!("{}", nodes_model_xml(&registry()));
            ExitCode::SUCCESS
        }
        TreeAction::Check { file } => match Tree::<Cell>::load(file, &registry()) {
            Ok(tree) => {
                println!("{}: {} nodes, ok", file.display(), tree.node_ids().len());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(1)
            }
        },
    }
}
