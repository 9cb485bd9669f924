//! `garmentflow`: one binary for the cell. Subcommands run the perception pipeline on files,
//! host the dataflow's nodes (`garmentflow node <name>`), run the simulated cell and the benchmarks,
//! so that one binary is linked instead of one per node.

mod commands;
mod progress;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Grasp garments by their structural regions.
#[derive(Parser)]
#[command(name = "garmentflow", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Check a cell's configuration: dataflows and every file their nodes name.
    Config(commands::config::ConfigArgs),
    /// Estimate a grasp pose from a depth image, a region mask and the camera model.
    Grasp(commands::grasp::GraspArgs),
    /// Run one of the dataflow's nodes (dora starts these; see dataflow.yml).
    Node(Box<commands::node::NodeArgs>),
    /// Run a dataflow with a recorder of its outputs added (an MCAP file).
    Record(commands::recording::RecordArgs),
    /// Run a dataflow with one node replaced by its recorded outputs (`--check`: compare the
    /// replayed run with the recording).
    Replay(commands::recording::ReplayArgs),
    /// Compare two recordings topic by topic and frame by frame; exit 1 on any difference, 2
    /// when they cannot be compared.
    Compare(commands::recording::CompareArgs),
    /// Check behaviour-tree files and print the node palette for Groot2.
    Tree(commands::tree::TreeArgs),
    /// Run a protocol peer (UR controller, gripper firmware) to try the drivers without hardware.
    Peer(commands::peer::PeerArgs),
    /// Per-output latencies of a recorded run, measured from the camera's frames.
    Latency(commands::latency::LatencyArgs),
    /// Make a segmentation dataset from RGB-D recordings of garments with a painted region.
    Label(commands::label::LabelArgs),
    /// Score a model on a dataset (segmentation: Recall, Precision, IoU per garment).
    Eval(commands::eval::EvalArgs),
    /// The simulated cell: a scene's MuJoCo model, a rendered scene, recordings for labelling.
    Sim(commands::sim::SimArgs),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            // Usage errors are bad input (exit 1); exit 2 is reserved for "no grasp possible".
            return if e.use_stderr() { ExitCode::from(1) } else { ExitCode::SUCCESS };
        }
    };
    match cli.command {
        Command::Config(args) => commands::config::run(&args),
        Command::Grasp(args) => commands::grasp::run(&args),
        Command::Node(args) => commands::node::run(&args),
        Command::Record(args) => commands::recording::record(&args),
        Command::Replay(args) => commands::recording::replay(&args),
        Command::Compare(args) => commands::recording::compare(&args),
        Command::Tree(args) => commands::tree::run(&args),
        Command::Peer(args) => commands::peer::run(&args),
        Command::Latency(args) => commands::latency::run(&args),
        Command::Label(args) => commands::label::run(&args),
        Command::Eval(args) => commands::eval::run(&args),
        Command::Sim(args) => commands::sim::run(&args),
    }
}
