//! `garmentflow cell`: talk to a running cell through its control plane (iceoryx2, on this
//! machine), without touching its dataflow.

use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, Subcommand};
use garmentflow_nodes::control::{ControlClient, Request, StatusWatch, TapWatch, DEFAULT_CELL, STATUS_HEARTBEAT};

/// Arguments of `garmentflow cell`.
#[derive(Args)]
pub struct CellArgs {
    #[command(subcommand)]
    action: CellAction,
    /// The cell's name: its executive's `GARMENTFLOW_CELL`.
    #[arg(long, env = "GARMENTFLOW_CELL", default_value = DEFAULT_CELL, global = true)]
    cell: String,
    /// Print the reply as one JSON object (`ok`, `message`, `status`).
    #[arg(long, global = true)]
    json: bool,
    /// How long to wait for the answer, milliseconds (the cell gives up on a command its
    /// executive has not taken within 2 s: wait longer than that to learn the outcome).
    #[arg(long, default_value_t = 5000, global = true)]
    timeout_ms: u64,
}

#[derive(Subcommand, Clone)]
enum CellAction {
    /// Where the task stands: phase, running leaves, attempt, last failure.
    Status,
    /// Halt the tree and stop the arm where it is (a gripper move under way goes on).
    Pause,
    /// Go on after a pause; the motion under way is planned anew from the measured joints.
    Resume,
    /// End the task: the tree halted, the arm stopped, the gripper left as it is; then every
    /// garmentflow node of the dataflow ends (a node of another program, such as a RealSense
    /// camera, ends with `dora stop`).
    Stop,
    /// Fail the attempt under way so that the tree starts its next one.
    Retry,
    /// Switch the region profile: the segmenter, clusterer, surface-variation and pose nodes use
    /// it from their next frame on, without a restart (a grasp already found is dropped).
    /// Several, comma-separated: the cell chooses the region per frame.
    Profile {
        /// The profile (config/regions/<region>.yaml), relative to this directory, or profiles
        /// separated by commas.
        file: std::path::PathBuf,
    },
    /// The behaviour tree the cell runs, one node per line, its running leaves marked `>`.
    Tree,
    /// Print the status each time it changes (one JSON line each with `--json`) until the task
    /// ends, or the cell goes silent.
    Watch,
    /// The latest frame of one of the cell's taps, read in place from shared memory: `depth`
    /// (the segmenter's input) or `mask` (the segmenter's output, as the clusterer got it).
    /// Prints its frame id and size; `-o` writes it as a PNG (16-bit depth, 8-bit mask).
    Tap {
        /// `depth` or `mask`.
        #[arg(value_parser = ["depth", "mask"])]
        name: String,
        /// Write the frame here (PNG; folders created).
        #[arg(short, long)]
        output: Option<std::path::PathBuf>,
        /// Replace an -o file that already exists (refused otherwise, before the cell is asked).
        #[arg(long, requires = "output")]
        force: bool,
    },
}

/// Runs `garmentflow cell`; exit 1 when the cell cannot be reached, 2 when it refused.
pub fn run(args: &CellArgs) -> ExitCode {
    let request = match &args.action {
        CellAction::Watch => return watch(args),
        CellAction::Tap { name, output, force } => {
            if let Err(e) = garmentflow_types::refuse_existing(output, *force) {
                eprintln!("error: {e}");
                return ExitCode::from(1);
            }
            return tap(args, name, output.as_deref());
        }
        CellAction::Status => Request::Status,
        CellAction::Pause => Request::Pause,
        CellAction::Resume => Request::Resume,
        CellAction::Stop => Request::Stop,
        CellAction::Retry => Request::Retry,
        CellAction::Tree => Request::Tree,
        // The cell reads the files where it runs: send it the absolute paths.
        CellAction::Profile { file } => {
            let mut paths = Vec::new();
            for one in garmentflow_nodes::runtime::split_profiles(file) {
                match std::fs::canonicalize(&one) {
                    Ok(path) => paths.push(path.display().to_string()),
                    Err(e) => {
                        eprintln!("error: {}: {e}", one.display());
                        return ExitCode::from(1);
                    }
                }
            }
            Request::Profile { path: paths.join(",") }
        }
    };
    let reply = ControlClient::connect(&args.cell)
        .and_then(|client| client.request(request.clone(), Duration::from_millis(args.timeout_ms)));
    let reply = match reply {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    if args.json {
        println!("{}", serde_json::to_string(&reply).expect("a reply serialises"));
    } else {
        if !reply.message.is_empty() {
            println!("{}", reply.message);
        }
        for node in reply.tree.iter().flatten() {
            let mark = if node.is_running(&reply.status) { '>' } else { ' ' };
            let kind = if node.id == node.name { String::new() } else { format!(" ({})", node.id) };
            println!("{mark} {}{}{kind}", "  ".repeat(node.depth), node.name);
        }
        println!("{}", reply.status.line());
    }
    if reply.ok {
        ExitCode::SUCCESS
    } else {
        if !args.json {
            eprintln!("error: cell `{}` refused `{}`", args.cell, request.as_str());
        }
        ExitCode::from(2)
    }
}

/// `garmentflow cell tap`: exit 0 with a frame, 1 when the cell cannot be reached or shows none.
fn tap(args: &CellArgs, name: &str, output: Option<&std::path::Path>) -> ExitCode {
    let timeout = Duration::from_millis(args.timeout_ms);
    let frame = ControlClient::connect(&args.cell)
        .and_then(|client| client.request(Request::Status, timeout))
        .and_then(|reply| TapWatch::open(&reply.status.plane, name))
        .and_then(|watch| {
            watch.next(timeout, |f| {
                let line = format!("frame {}: {}×{} {name}", f.frame_id, f.width, f.height);
                let written = output.map(|path| {
                    super::create_parent(path)?;
                    match f.depth() {
                        Some(depth) => garmentflow_types::png_io::write_gray16(path, f.width, f.height, &depth),
                        None => garmentflow_types::png_io::write_gray8(path, f.width, f.height, f.pixels),
                    }
                    .map_err(|e| e.to_string())
                });
                (line, written)
            })
        });
    match frame {
        Ok(Some((line, written))) => {
            match (written, output) {
                (Some(Err(e)), _) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(1);
                }
                (Some(Ok(())), Some(path)) => println!("{line} → {}", path.display()),
                _ => println!("{line}"),
            }
            ExitCode::SUCCESS
        }
        Ok(None) => {
            eprintln!("error: cell `{}` showed no {name} frame within {} ms", args.cell, args.timeout_ms);
            ExitCode::from(1)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

/// `garmentflow cell watch`: exit 0 when the task ends, 1 when the cell cannot be reached or
/// falls silent.
fn watch(args: &CellArgs) -> ExitCode {
    let watch = match StatusWatch::open(&args.cell) {
        Ok(w) => w,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    let silence = Duration::from_millis(args.timeout_ms).max(STATUS_HEARTBEAT * 3);
    let mut last = None;
    loop {
        let status = match watch.next(silence) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("error: {e}: the cell stopped publishing its status");
                return ExitCode::from(1);
            }
        };
        // A line per change of what the line says (the joints move on every tick).
        if last.as_ref() != Some(&status.line()) {
            if args.json {
                println!("{}", serde_json::to_string(&status).expect("a status serialises"));
            } else {
                println!("{}", status.line());
            }
        }
        if matches!(status.phase.as_str(), "succeeded" | "failed" | "halted") {
            return ExitCode::SUCCESS;
        }
        last = Some(status.line());
    }
}
