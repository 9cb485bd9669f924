//! `garmentflow peer`: the protocol peers as processes, to run the robot and gripper nodes (or
//! any RTDE / serial client) without hardware. They print where to connect, then serve until
//! killed (Ctrl-C, SIGTERM), whatever their standard input: `garmentflow peer ur &` from a
//! script keeps serving.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Subcommand};
use garmentflow_drivers::peer::gripper::GripperPeer;
use garmentflow_drivers::peer::ur::UrPeer;
use garmentflow_executive::ExecutiveConfig;

/// Arguments of `garmentflow peer`.
#[derive(Args)]
pub struct PeerArgs {
    #[command(subcommand)]
    peer: Peer,
}

#[derive(Subcommand)]
enum Peer {
    /// A UR controller on loopback: URScript and RTDE (protocol 2) ports. Prints
    /// `script <addr>` and `rtde <addr>`, then serves until killed (Ctrl-C).
    Ur {
        /// Start the arm at this configuration's home joints (and use its arm model).
        #[arg(long, default_value = "config/executive.yaml")]
        executive: PathBuf,
    },
    /// Gripper firmware on a pseudo-terminal. Prints `device <path>`, then serves until killed
    /// (Ctrl-C).
    Gripper {
        /// Width of the object between the fingers (metres); closing stalls there.
        #[arg(long)]
        object_width: Option<f64>,
    },
}

fn serve_until_killed() {
    let _ = std::io::stdout().flush();
    eprintln!("serving until killed (Ctrl-C)");
    // The peer answers on its own threads; this one only keeps the process alive.
    loop {
        std::thread::park();
    }
}

/// Runs a peer.
pub fn run(args: &PeerArgs) -> ExitCode {
    let result = match &args.peer {
        Peer::Ur { executive } => ExecutiveConfig::from_yaml_file(executive).map_err(|e| e.to_string()).and_then(|c| {
            let peer = UrPeer::start(c.model, c.home).map_err(|e| format!("cannot listen: {e}"))?;
            println!("script {}", peer.script_addr);
            println!("rtde {}", peer.rtde_addr);
            serve_until_killed();
            Ok(())
        }),
        Peer::Gripper { object_width } => {
            GripperPeer::start(*object_width).map_err(|e| format!("cannot open a pseudo-terminal: {e}")).map(|peer| {
                println!("device {}", peer.device.display());
                serve_until_killed();
            })
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
