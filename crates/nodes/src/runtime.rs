//! The ground floor of the nodes: what a node is ([`Stage`], [`Node`], [`NodeDecl`]), what it
//! sends ([`Outbox`], [`Payload`]) and the one loop that connects a stage to dora
//! ([`run_stage`]). Nothing here knows any particular node or message; every other module of the
//! crate may import this one, and this one imports none of them.

use std::path::{Path, PathBuf};
use std::time::Duration;

use dora_node_api::{DoraArray, DoraNode, Event, EventStream, IntoArrow, MetadataParameters, Parameter};

/// A node's behaviour: one input in, outputs into the outbox.
pub trait Stage {
    /// Handles input `id`. An error is logged and the message dropped; the node keeps running,
    /// because one bad frame must not stop the cell.
    fn on_input(
        &mut self,
        id: &str,
        metadata: &MetadataParameters,
        data: &DoraArray,
        out: &mut Outbox,
    ) -> eyre::Result<()>;

    /// Whether the stage has nothing more to send (a replay that played its last frame); the
    /// node then idles until the dataflow stops (see [`linger`]).
    fn finished(&self) -> bool {
        false
    }

    /// Called once when the dataflow stops, before the node exits (the executive halts its tree,
    /// the robot stops the arm); what it queues is still sent.
    fn on_stop(&mut self, _out: &mut Outbox) {}
}

/// A payload to send.
#[derive(Debug, Clone, PartialEq)]
pub enum Payload {
    /// UInt8 array (masks, RGB).
    U8(Vec<u8>),
    /// UInt16 array (depth).
    U16(Vec<u16>),
    /// UInt32 array (pixel coordinates).
    U32(Vec<u32>),
    /// Float64 array (points, poses).
    F64(Vec<f64>),
}

impl Payload {
    /// The Arrow array dora would deliver for this payload (for driving stages in process).
    pub fn into_arrow(self) -> DoraArray {
        match self {
            Payload::U8(v) => v.into_arrow(),
            Payload::U16(v) => v.into_arrow(),
            Payload::U32(v) => v.into_arrow(),
            Payload::F64(v) => v.into_arrow(),
        }
    }
}

/// Outputs produced while handling one input.
#[derive(Debug, Default)]
pub struct Outbox {
    items: Vec<(String, MetadataParameters, Payload)>,
}

impl Outbox {
    /// Queues an output.
    pub fn send(&mut self, output: &str, metadata: MetadataParameters, payload: Payload) {
        self.items.push((output.to_string(), metadata, payload));
    }

    /// Takes the queued outputs.
    pub fn drain(&mut self) -> impl Iterator<Item = (String, MetadataParameters, Payload)> + '_ {
        self.items.drain(..)
    }
}

/// Metadata key of a tick's simulated time since the start, nanoseconds (Integer). A harness that
/// runs nodes on a simulated clock (lockstep) stamps its ticks with it; nodes that keep time
/// read it with [`clock_of`] and fall back to the wall clock when it is absent, as under dora.
pub const CLOCK_NS: &str = "lockstep_clock_ns";

/// The simulated time a tick carries, if it carries one.
pub fn clock_of(metadata: &MetadataParameters) -> Option<Duration> {
    match metadata.get(CLOCK_NS) {
        Some(Parameter::Integer(ns)) if *ns >= 0 => Some(Duration::from_nanos(*ns as u64)),
        _ => None,
    }
}

/// One input or output of a node, as its declaration lists it.
#[derive(Debug, Clone, Copy)]
pub struct Port {
    /// The input or output id, as a dataflow wires it.
    pub name: &'static str,
    /// Its Arrow type and payload (`UInt16 W×H depth`, `timer`, ...).
    pub payload: &'static str,
    /// What it is for.
    pub about: &'static str,
}

/// How a built node runs.
pub enum Launch {
    /// One input in, outputs out: [`run_stage`] under dora, the lockstep harness in process.
    Stage(Box<dyn Stage>),
    /// A node that drives its own event loop (the replay's timing); it runs only under dora.
    Own(Box<dyn FnOnce(DoraNode, EventStream) -> eyre::Result<()>>),
}

impl Launch {
    /// The stage, or an error for a node that runs its own loop.
    pub fn into_stage(self, name: &str) -> eyre::Result<Box<dyn Stage>> {
        match self {
            Launch::Stage(s) => Ok(s),
            Launch::Own(_) => eyre::bail!("node `{name}` runs its own event loop: it runs only under dora"),
        }
    }
}

/// Where a node is being built: relative paths in its arguments are taken from `dir` (dora starts
/// a node in its dataflow's folder; an in-process run has to say so).
#[derive(Debug, Clone)]
pub struct BuildContext {
    /// The dataflow's folder.
    pub dir: PathBuf,
    /// Whether the node runs as its own process under dora (it may log a line per frame then);
    /// false in process, where many nodes share one log.
    pub under_dora: bool,
}

impl BuildContext {
    /// A node started by dora in the current directory.
    pub fn dora() -> Self {
        Self { dir: PathBuf::from("."), under_dora: true }
    }

    /// A node run in process for a dataflow in `dir`.
    pub fn in_process(dir: &Path) -> Self {
        Self { dir: dir.to_path_buf(), under_dora: false }
    }

    /// `path`, taken from the dataflow's folder when relative.
    pub fn path(&self, path: &Path) -> PathBuf {
        if path.is_relative() {
            self.dir.join(path)
        } else {
            path.to_path_buf()
        }
    }
}

/// A node this binary provides, declared in the node's own file: its name, its ports, its
/// arguments (a clap `Args` struct, with the environment variables that stand for them) and how
/// it is built. The registry lists one line per node; `garmentflow node <name>`, lockstep, the
/// dataflow checks and the node table in `crates/nodes/README.md` all read the declaration.
pub trait Node {
    /// `garmentflow node <NAME>`.
    const NAME: &'static str;
    /// One line on what it does.
    const ABOUT: &'static str;
    /// The inputs it reads.
    const INPUTS: &'static [Port];
    /// The outputs it sends.
    const OUTPUTS: &'static [Port];
    /// Its arguments.
    type Args: clap::Args;
    /// Builds the node from its arguments (reading and checking every file it needs, so that
    /// configuration errors surface before the node joins the dataflow).
    fn build(args: Self::Args, ctx: &BuildContext) -> eyre::Result<Launch>;
}

/// A [`Node`]'s declaration as a value, for the registry's table.
#[derive(Clone, Copy)]
pub struct NodeDecl {
    /// [`Node::NAME`].
    pub name: &'static str,
    /// [`Node::ABOUT`].
    pub about: &'static str,
    /// [`Node::INPUTS`].
    pub inputs: &'static [Port],
    /// [`Node::OUTPUTS`].
    pub outputs: &'static [Port],
    command: fn() -> clap::Command,
    build: fn(&clap::ArgMatches, &BuildContext) -> eyre::Result<Launch>,
}

impl std::fmt::Debug for NodeDecl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NodeDecl").field("name", &self.name).finish_non_exhaustive()
    }
}

impl NodeDecl {
    /// The declaration of `N`.
    pub const fn of<N: Node>() -> Self {
        Self {
            name: N::NAME,
            about: N::ABOUT,
            inputs: N::INPUTS,
            outputs: N::OUTPUTS,
            command: command_of::<N>,
            build: build_of::<N>,
        }
    }

    /// The node's arguments as a clap command named `garmentflow node <name>`.
    pub fn command(&self) -> clap::Command {
        (self.command)()
    }

    /// Builds the node from arguments parsed by [`NodeDecl::command`].
    pub fn build(&self, matches: &clap::ArgMatches, ctx: &BuildContext) -> eyre::Result<Launch> {
        (self.build)(matches, ctx)
    }

    /// Whether the node reads input `name`.
    pub fn reads(&self, name: &str) -> bool {
        self.inputs.iter().any(|p| p.name == name)
    }

    /// Whether the node sends output `name`.
    pub fn sends(&self, name: &str) -> bool {
        self.outputs.iter().any(|p| p.name == name)
    }
}

fn command_of<N: Node>() -> clap::Command {
    use clap::Args;
    // The declaration's line, not the Args struct's doc comment, is the node's about.
    N::Args::augment_args(clap::Command::new(N::NAME)).bin_name(format!("garmentflow node {}", N::NAME)).about(N::ABOUT)
}

fn build_of<N: Node>(matches: &clap::ArgMatches, ctx: &BuildContext) -> eyre::Result<Launch> {
    use clap::FromArgMatches;
    let args = N::Args::from_arg_matches(matches).map_err(|e| eyre::eyre!("{}", e.to_string().trim()))?;
    N::build(args, ctx)
}

/// Runs `stage` on the node's events until the dataflow stops, sending whatever it produces.
pub fn run_stage(mut stage: Box<dyn Stage>, mut node: DoraNode, mut events: EventStream) -> eyre::Result<()> {
    let mut out = Outbox::default();
    let mut stopping = false;
    loop {
        // A stop can arrive before inputs already queued: keep handling them until the stream
        // ends, with a deadline in case it does not.
        let event = if stopping { events.recv_timeout(Duration::from_secs(5)) } else { events.recv() };
        let Some(event) = event else { break };
        match event {
            Event::Input { id, metadata, data } => {
                if let Err(e) = stage.on_input(id.as_str(), &metadata.parameters, &data, &mut out) {
                    eprintln!("warning: {} input `{id}`: {e:#}", node.id());
                }
                for (output, params, payload) in out.drain() {
                    send(&mut node, output, params, payload)?;
                }
                if stage.finished() {
                    linger(&mut events);
                    break;
                }
            }
            Event::Stop(_) if !stopping => {
                stopping = true;
                stage.on_stop(&mut out);
                for (output, params, payload) in out.drain() {
                    // The daemon may already refuse outputs while stopping; that is not an error.
                    if let Err(e) = send(&mut node, output, params, payload) {
                        eprintln!("warning: {} while stopping: {e:#}", node.id());
                    }
                }
            }
            Event::Stop(_) => {}
            _ if stage.finished() => {
                linger(&mut events);
                break;
            }
            Event::InputClosed { .. } | Event::InputRecovered { .. } | Event::NodeRestarted { .. } => {}
            Event::Error(e) => eprintln!("warning: {}: {e}", node.id()),
            _ => {}
        }
    }
    Ok(())
}

/// Keeps a source node that has sent everything alive until the dataflow stops. A node that
/// exits while downstream nodes still hold or queue its messages can lose them (measured with
/// dora 1.1: a burst replayed by an exiting node lost frames), so sources end with the dataflow
/// (`dora stop`, Ctrl-C or `dora run --stop-after`).
pub fn linger(events: &mut EventStream) {
    loop {
        match events.recv() {
            Some(Event::Stop(_)) | None => return,
            Some(_) => {}
        }
    }
}

/// Metadata key of the wall-clock time an output was handed to dora, ns since the Unix epoch
/// (Integer): a recorder's receive time minus it is the hop's latency (`garmentflow latency`).
pub const SENT_NS: &str = "sent_ns";

/// Sends one payload as output `output`, stamped with [`SENT_NS`].
pub fn send(node: &mut DoraNode, output: String, mut params: MetadataParameters, payload: Payload) -> eyre::Result<()> {
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    params.insert(SENT_NS.into(), Parameter::Integer(now.as_nanos() as i64));
    let sent = match payload {
        Payload::U8(v) => node.send_output(output.into(), params, v.into_arrow()),
        Payload::U16(v) => node.send_output(output.into(), params, v.into_arrow()),
        Payload::U32(v) => node.send_output(output.into(), params, v.into_arrow()),
        Payload::F64(v) => node.send_output(output.into(), params, v.into_arrow()),
    };
    sent.map_err(|e| eyre::eyre!("sending an output: {e}"))
}
