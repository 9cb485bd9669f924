//! `garmentflow node <name>`: one of the dataflow's nodes (started by dora, not by hand).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, CommandFactory, FromArgMatches, Parser};
use garmentflow_nodes::lockstep::NodeSpec;
use garmentflow_nodes::{build_stage, run_node, NodeSettings, Stage};

/// Arguments of `garmentflow node`.
#[derive(Args)]
pub struct NodeArgs {
    /// The node: camera, segmenter, clusterer, skeletoniser, surface-variation, pose, executive,
    /// robot, gripper, record, replay, sim or viz.
    name: String,
    /// Region profile (config/regions/<region>.yaml).
    #[arg(long, env = "GARMENTFLOW_PROFILE")]
    profile: Option<PathBuf>,
    /// Camera model (config/camera.yaml).
    #[arg(long, env = "GARMENTFLOW_CAMERA")]
    camera: Option<PathBuf>,
    /// camera: the recording folder to replay (depth/*.png, optional rgb/*.png).
    #[arg(long)]
    frames: Option<PathBuf>,
    /// camera: replay in a loop rather than once.
    #[arg(long = "loop")]
    looping: bool,
    /// camera: timestamp step between replayed frames, milliseconds.
    #[arg(long, default_value_t = 66)]
    period_ms: i64,
    /// record: the MCAP file to write.
    #[arg(long)]
    output: Option<PathBuf>,
    /// record: a dataflow file to attach to the recording.
    #[arg(long)]
    dataflow: Option<PathBuf>,
    /// replay: the MCAP recording to play.
    #[arg(long)]
    recording: Option<PathBuf>,
    /// replay: whose recorded outputs to republish (e.g. camera).
    #[arg(long)]
    source: Option<String>,
    /// replay: as fast as possible rather than at the recorded timing.
    #[arg(long)]
    fast: bool,
    /// replay: timing scale, 1.0 = as recorded, 0.5 = half speed.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// executive: its configuration (config/executive.yaml), which names the tree.
    #[arg(long, env = "GARMENTFLOW_EXECUTIVE")]
    executive: Option<PathBuf>,
    /// robot: the arm's controller (config/robot.yaml).
    #[arg(long, env = "GARMENTFLOW_ROBOT")]
    robot: Option<PathBuf>,
    /// gripper: the gripper's serial line (config/gripper.yaml).
    #[arg(long, env = "GARMENTFLOW_GRIPPER")]
    gripper: Option<PathBuf>,
    /// sim: the simulated cell's layout (config/sim.yaml).
    #[arg(long, env = "GARMENTFLOW_SIM")]
    sim: Option<PathBuf>,
    /// sim: the scene: fd, cr1, cr2, cr3 or cr4.
    #[arg(long, env = "GARMENTFLOW_SCENARIO")]
    scenario: Option<String>,
    /// sim: the scene's seed.
    #[arg(long, env = "GARMENTFLOW_SEED", default_value_t = 1)]
    seed: u64,
    /// sim: one catalogue garment (TS, S1 ... D2, trousers) for every garment of the scene.
    #[arg(long, env = "GARMENTFLOW_GARMENT")]
    garment: Option<String>,
    /// sim: simulated milliseconds per tick.
    #[arg(long, default_value_t = 20.0)]
    sim_step_ms: f64,
    /// viz: the rerun recording to write (.rrd) or a viewer to stream to (rerun+http://...).
    #[arg(long, env = "GARMENTFLOW_VIZ", default_value = "out/cell.rrd")]
    viz: String,
    /// viz: log the images of every n-th camera frame.
    #[arg(long, env = "GARMENTFLOW_VIZ_EVERY", default_value_t = 5)]
    viz_every: u64,
}

/// `garmentflow node …` parsed on its own (for nodes of a dataflow file run in process).
#[derive(Parser)]
#[command(name = "garmentflow node")]
struct NodeCommand {
    #[command(flatten)]
    args: NodeArgs,
}

/// The stage a dataflow node runs, built as `garmentflow node <name>` would build it under dora:
/// from the node's `args`, its `env` (each variable a flag of this command reads, unless the
/// args give the flag) and paths relative to `dir`, the dataflow's folder. Fails for a node that
/// is not this binary's.
pub fn stage_for(spec: &NodeSpec, dir: &Path) -> eyre::Result<Box<dyn Stage>> {
    let is_ours = Path::new(&spec.path).file_name().is_some_and(|f| f == "garmentflow");
    let (true, Some(name)) = (is_ours, spec.node_name()) else {
        eyre::bail!("runs `{} {}`, not `garmentflow node <name>`", spec.path, spec.args.join(" "));
    };
    let mut argv: Vec<String> = std::iter::once("node".to_string()).chain(spec.args[1..].iter().cloned()).collect();
    for (var, flag) in env_flags() {
        if let (false, Some(value)) = (gives_flag(spec, &flag), spec.env.get(&var)) {
            argv.push(format!("{flag}={value}"));
        }
    }
    // Only the node's own env counts: this process's environment must not change the run.
    let matches = NodeCommand::command()
        .mut_args(|a| a.env(None::<&str>))
        .try_get_matches_from(&argv)
        .map_err(|e| eyre::eyre!("{}", e.to_string().trim()))?;
    let parsed = NodeCommand::from_arg_matches(&matches).map_err(|e| eyre::eyre!("{}", e.to_string().trim()))?;
    let settings = NodeSettings { log_frames: false, ..settings(&parsed.args) };
    build_stage(name, &settings.relative_to(dir))
}

/// Each environment variable `garmentflow node` reads, with the flag it stands for.
fn env_flags() -> Vec<(String, String)> {
    NodeCommand::command()
        .get_arguments()
        .filter_map(|a| Some((a.get_env()?.to_str()?.to_string(), format!("--{}", a.get_long()?))))
        .collect()
}

/// Whether the node's args give `flag` (which then wins over its env, as under dora).
pub fn gives_flag(spec: &NodeSpec, flag: &str) -> bool {
    spec.args.iter().any(|a| a == flag || a.strip_prefix(flag).is_some_and(|rest| rest.starts_with('=')))
}

/// The flag environment variable `var` stands for in `garmentflow node`, if any.
pub fn flag_of_env(var: &str) -> Option<String> {
    env_flags().into_iter().find(|(v, _)| v == var).map(|(_, flag)| flag)
}

fn settings(args: &NodeArgs) -> NodeSettings {
    NodeSettings {
        profile: args.profile.clone(),
        camera: args.camera.clone(),
        frames: args.frames.clone(),
        looping: args.looping,
        period_ns: args.period_ms * 1_000_000,
        output: args.output.clone(),
        dataflow: args.dataflow.clone(),
        recording: args.recording.clone(),
        source: args.source.clone(),
        fast: args.fast,
        speed: args.speed,
        executive: args.executive.clone(),
        robot: args.robot.clone(),
        gripper: args.gripper.clone(),
        sim: args.sim.clone(),
        scenario: args.scenario.clone(),
        seed: args.seed,
        garment: args.garment.clone(),
        sim_step: args.sim_step_ms / 1000.0,
        viz: args.viz.clone(),
        viz_every: args.viz_every,
        log_frames: true,
    }
}

/// Runs the node; configuration errors exit 1 with one line.
pub fn run(args: &NodeArgs) -> ExitCode {
    match run_node(&args.name, &settings(args)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: node {}: {e:#}", args.name);
            ExitCode::from(1)
        }
    }
}
