//! `garmentflow config check`: a whole cell's configuration checked at once, before `dora start`;
//! `garmentflow config deploy`: a dataflow split across machines.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Subcommand};
use garmentflow_nodes::dataflow::{deploy, Dataflow, Placement};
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
    /// Write a dataflow split across machines for `dora start` (dora's per-node `deploy`
    /// blocks): each `--machine NODE=MACHINE` on that machine, every other node on `--others`.
    /// Start one `dora daemon --machine-id MACHINE` per machine against one `dora coordinator`.
    Deploy {
        /// The dataflow to split (it stays as it is: `dora run` refuses `deploy` blocks).
        dataflow: PathBuf,
        /// A node and the machine id of the daemon that runs it (repeatable).
        #[arg(long = "machine", value_name = "NODE=MACHINE")]
        machines: Vec<String>,
        /// The machine of every node not named by `--machine`.
        #[arg(long, default_value = "cell")]
        others: String,
        /// The folder a machine starts its nodes in: the repository there, built (`dora start`
        /// runs no `build:` line on remote daemons). One `DIR` for every machine, or
        /// `MACHINE=DIR` where one differs; absolute (default: this folder).
        #[arg(long = "working-dir", value_name = "[MACHINE=]DIR")]
        working_dirs: Vec<String>,
        /// Where to write it (default: standard output).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Replace an -o file that already exists (refused otherwise).
        #[arg(long, requires = "output")]
        force: bool,
    },
}

/// Runs `garmentflow config`.
pub fn run(args: &ConfigArgs) -> ExitCode {
    match &args.action {
        ConfigAction::Check { dataflows } => check(dataflows),
        ConfigAction::Deploy { dataflow, machines, others, working_dirs, output, force } => {
            let onto_source = output.as_ref().is_some_and(|o| super::same_file(o, dataflow));
            let written = if onto_source {
                Err(eyre::eyre!("{}: the split would replace the file it is split from", dataflow.display()))
            } else {
                garmentflow_types::refuse_existing(output, *force)
                    .map_err(eyre::Report::from)
                    .and_then(|()| write_deployed(dataflow, machines, others, working_dirs, output.as_deref()))
            };
            match written {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    ExitCode::from(2)
                }
            }
        }
    }
}

fn write_deployed(
    dataflow: &Path,
    machines: &[String],
    others: &str,
    working_dirs: &[String],
    output: Option<&Path>,
) -> eyre::Result<()> {
    let pair = |flag: &str, s: &str| -> eyre::Result<(String, String)> {
        let (k, v) = s.split_once('=').ok_or_else(|| eyre::eyre!("{flag} {s}: expected KEY=VALUE"))?;
        Ok((k.to_string(), v.to_string()))
    };
    let machines: BTreeMap<String, String> =
        machines.iter().map(|m| pair("--machine", m)).collect::<eyre::Result<_>>()?;
    let mut placement = Placement {
        machines,
        others: others.to_string(),
        working_dirs: BTreeMap::new(),
        working_dir: std::env::current_dir()?,
    };
    for dir in working_dirs {
        match dir.split_once('=') {
            Some((machine, dir)) => placement.working_dirs.insert(machine.to_string(), dir.into()),
            None => Some(std::mem::replace(&mut placement.working_dir, dir.into())),
        };
    }
    let text = std::fs::read_to_string(dataflow).map_err(|e| eyre::eyre!("{}: {e}", dataflow.display()))?;
    let placed = deploy(&text, dataflow, &placement)?;
    // iceoryx2 is shared memory on one machine: nodes away from the executive's machine miss
    // its orders. Said at the moment the split is made, not discovered at a switch that fails.
    let flow = Dataflow::from_yaml_str(&text, dataflow)?;
    let executive = flow.nodes.iter().find(|n| n.node_name() == Some("executive"));
    if let Some(executive) = executive {
        let home = placement.machine_of(&executive.id);
        for node in flow.nodes.iter().filter(|n| n.is_garmentflow() && placement.machine_of(&n.id) != home) {
            eprintln!(
                "note: `{}` runs on `{}`, away from the executive on `{home}`: the control plane is shared \
                 memory on one machine, so `garmentflow cell profile` and `cell stop` do not reach it \
                 (restart the dataflow to switch its region; `dora stop` ends it)",
                node.id,
                placement.machine_of(&node.id)
            );
        }
    }
    let header = format!(
        "# {} split across machines by `garmentflow config deploy`: run it with `dora start` against\n\
         # one coordinator and a `dora daemon --machine-id <machine>` per machine (README, \"The cell\n\
         # across machines\"). Edit the source file and split it again rather than editing this one.\n",
        dataflow.display()
    );
    match output {
        Some(path) => {
            super::create_parent(path).map_err(|e| eyre::eyre!(e))?;
            garmentflow_types::write_atomic(path, (header + &placed).as_bytes())?
        }
        None => print!("{header}{placed}"),
    }
    Ok(())
}

fn check(dataflows: &[PathBuf]) -> ExitCode {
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
