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
    /// Talk to a running cell (its executive's control plane): status, pause, resume, stop,
    /// retry, a region profile.
    Cell(commands::cell::CellArgs),
    /// Watch a running cell in the terminal: its tree, stages and arm; keys pause, resume, stop.
    Monitor(commands::monitor::MonitorArgs),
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
        Command::Cell(args) => commands::cell::run(&args),
        Command::Monitor(args) => commands::monitor::run(&args),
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The `garmentflow` command lines of the README's `sh` blocks (`target/release/garmentflow …`
    /// or `cargo run --release -- …`), split into words as a shell would, with comments,
    /// redirections and pipes cut off and continued lines joined.
    fn readme_commands(text: &str) -> Vec<(String, Vec<String>)> {
        let mut commands = Vec::new();
        let mut in_sh = false;
        let mut line = String::new();
        for raw in text.lines() {
            if raw.starts_with("```") {
                in_sh = raw.trim() == "```sh";
                continue;
            }
            if !in_sh {
                continue;
            }
            if let Some(head) = raw.strip_suffix('\\') {
                line += head;
                continue;
            }
            line += raw;
            let whole = std::mem::take(&mut line);
            let command = whole.split(" #").next().unwrap_or_default();
            let command = command.split(['>', '|', ';']).next().unwrap_or_default();
            let words: Vec<&str> = command.split_whitespace().collect();
            let args = match words.as_slice() {
                ["target/release/garmentflow", rest @ ..] => rest,
                ["cargo", "run", "--release", "--", rest @ ..] => rest,
                _ => continue,
            };
            let mut argv = vec!["garmentflow".to_string()];
            argv.extend(args.iter().map(|w| w.trim_matches(['\'', '"']).to_string()));
            commands.push((whole.trim().to_string(), argv));
        }
        commands
    }

    #[test]
    fn every_command_the_readme_shows_is_one_the_binary_accepts() {
        let readme = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md");
        let text = std::fs::read_to_string(&readme).unwrap();
        let commands = readme_commands(&text);
        assert!(commands.len() >= 25, "found only {} commands in {}", commands.len(), readme.display());
        let refused: Vec<String> = commands
            .iter()
            .filter_map(|(line, argv)| Cli::try_parse_from(argv).err().map(|e| format!("{line}\n  {e}")))
            .collect();
        assert!(refused.is_empty(), "README commands the argument parser refuses:\n{}", refused.join("\n"));
    }

    #[test]
    fn the_extraction_finds_continued_lines_and_drops_what_is_not_the_binary() {
        let text = "```sh\ntarget/release/garmentflow eval grasping --scenes 3 \\\n  --jobs 2   # note\n\
                    cargo bench -p x\n```\n```\ntarget/release/garmentflow not-sh\n```\n\
                    ```sh\ncargo run --release -- sim world > out/cell.xml\n```\n";
        let argvs: Vec<Vec<String>> = readme_commands(text).into_iter().map(|(_, a)| a).collect();
        assert_eq!(
            argvs,
            vec![
                vec!["garmentflow", "eval", "grasping", "--scenes", "3", "--jobs", "2"],
                vec!["garmentflow", "sim", "world"],
            ]
        );
    }
}
