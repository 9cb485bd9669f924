//! `garmentflow config check`: a whole cell's configuration checked at once, before `dora start`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Subcommand};
use garmentflow_nodes::dataflow::Dataflow;
use garmentflow_nodes::registry::check_dataflow;

/// Arguments of `garmentflow config`.
#[derive(Args)]
pub struct ConfigArgs {
    #[command(subcommand)]
    action: ConfigAction,
}

#[derive(Subcommand)]
enum ConfigAction {
    /// Check dataflow files and every configuration file their nodes name (camera, region
    /// profiles, executive and its tree, safety envelope, robot, gripper, simulated cell), as
    /// each node would read them at start, opening no device. Prints each node's files; exits 1
    /// if anything is wrong, after reporting all of it.
    Check {
        /// Dataflow files (default: dataflow.yml and dataflow.sim.yml).
        #[arg(default_values = ["dataflow.yml", "dataflow.sim.yml"])]
        dataflows: Vec<PathBuf>,
    },
}

/// Runs `garmentflow config`.
pub fn run(args: &ConfigArgs) -> ExitCode {
    let ConfigAction::Check { dataflows } = &args.action;
    let mut failures = 0;
    for file in dataflows {
        let flow = match Dataflow::from_yaml_file(file) {
            Ok(flow) => flow,
            Err(e) => {
                eprintln!("error: {e:#}");
                failures += 1;
                continue;
            }
        };
        println!("{}", file.display());
        for node in check_dataflow(&flow) {
            match node.result {
                None => println!("  {:<18} not garmentflow's: its own program checks it", node.id),
                Some(Ok(files)) => {
                    let files: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
                    println!("  {:<18} ok  {}", node.id, files.join(", "));
                }
                Some(Err(e)) => {
                    failures += 1;
                    println!("  {:<18} ERROR", node.id);
                    eprintln!("error: {}: node `{}`: {e:#}", file.display(), node.id);
                }
            }
        }
    }
    if failures == 0 {
        ExitCode::SUCCESS
    } else {
        eprintln!("{failures} problem(s) found");
        ExitCode::from(1)
    }
}
