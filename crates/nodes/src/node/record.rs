//! The `record` node: every input it is wired, as one MCAP channel each ([`crate::recording`]).

use std::path::{Path, PathBuf};

use crate::recording::Recorder;
use crate::runtime::{BuildContext, Launch, Node, Port};

/// The node's declaration.
pub struct RecordNode;

/// Arguments of `garmentflow node record`.
#[derive(clap::Args, Debug)]
pub struct RecordArgs {
    /// The MCAP file to write.
    #[arg(long)]
    output: PathBuf,
    /// A dataflow file to attach to the recording.
    #[arg(long)]
    dataflow: Option<PathBuf>,
    /// Record each message's metadata and receive time but not its data: hops measured without
    /// the recorder's own writing (`garmentflow latency`; such a file cannot be replayed).
    #[arg(long)]
    timing_only: bool,
    /// Replace an --output recording that already exists (the node refuses to start otherwise).
    #[arg(long)]
    force: bool,
}

impl Node for RecordNode {
    const NAME: &'static str = "record";
    const ABOUT: &'static str = "Records every input to an MCAP file (input `<node>.<output>` becomes topic `<node>/<output>`).";
    const INPUTS: &'static [Port] =
        &[Port { name: "*", payload: "any", about: "any output, wired as `<node>.<output>: <node>/<output>`" }];
    const OUTPUTS: &'static [Port] = &[];
    type Args = RecordArgs;

    fn build(args: RecordArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        let dataflow = args.dataflow.map(|d| ctx.path(&d));
        let output = ctx.path(&args.output);
        // A recording is data: a second run with the same file keeps the first's.
        garmentflow_types::refuse_existing([&output], args.force)?;
        let recorder = Recorder::create(&output, dataflow.as_deref())?;
        Ok(Launch::Stage(Box::new(if args.timing_only { recorder.timing_only() } else { recorder })))
    }

    fn check(args: &RecordArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        let output = ctx.path(&args.output);
        let folder = output.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        if folder.exists() && !folder.is_dir() {
            eyre::bail!("--output {}: {} is not a folder", output.display(), folder.display());
        }
        Ok(args.dataflow.iter().map(|d| ctx.path(d)).collect())
    }
}
