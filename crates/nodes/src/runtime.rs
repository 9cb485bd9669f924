//! The ground floor of the nodes: what a node is ([`Stage`], [`Node`], [`NodeDecl`]), what it
//! sends ([`Outbox`], [`Payload`]) and the one loop that connects a stage to dora
//! ([`run_stage`]). Nothing here knows any particular node or message; every other module of the
//! crate may import this one, and this one imports none of them.

use std::path::{Path, PathBuf};
use std::time::Duration;

use dora_node_api::arrow_utils::ipc_encode::PreparedIpc;
use dora_node_api::metadata::{FRAMING, FRAMING_ARROW_IPC};
use dora_node_api::{
    DataSample, DoraArray, DoraNode, Event, EventStream, IntoArrow, MetadataParameters, Parameter, SampleAllocator,
};
use garmentflow_config::RegionProfile;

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

    /// Takes the cell's new region profile (`garmentflow cell profile FILE`) for the next input.
    /// Returns whether the stage reads a profile at all; a stage that cannot use the profile
    /// returns an error and keeps the one it had.
    fn switch_profile(&mut self, _profile: &RegionProfile) -> eyre::Result<bool> {
        Ok(false)
    }

    /// Takes several region profiles to choose between (`garmentflow cell profile a.yaml,b.yaml`):
    /// the segmenter chooses per frame; every other stage starts on the first and follows the
    /// region each frame names (see [`RegionFollower`]).
    fn switch_profiles(&mut self, profiles: &[(PathBuf, RegionProfile)]) -> eyre::Result<bool> {
        match profiles.first() {
            Some((_, first)) => self.switch_profile(first),
            None => eyre::bail!("no region profile"),
        }
    }

    /// A new task begins in the same cell (a harness running several in a row, `garmentflow sim
    /// run --tasks`): the executive starts its tree afresh, the simulated cell's operator takes
    /// what hangs on the peg off it. Nothing by default.
    fn new_task(&mut self) -> eyre::Result<()> {
        Ok(())
    }

    /// The image inputs (UInt8 or UInt16, `width` × `height` in their metadata) whose latest
    /// frame the node shows on its cell's taps, for a viewer to read in place
    /// (`garmentflow cell tap`); none by default.
    fn taps(&self) -> &'static [&'static str] {
        &[]
    }
}

/// What the cell's operator orders every node of the running dataflow to do (sent over the
/// control plane; see `control::NodePlane`).
#[derive(Debug, Clone, PartialEq)]
pub enum CellOrder {
    /// Switch to this region profile (an absolute path, checked by the executive) from the next
    /// input on.
    SwitchProfile(PathBuf),
    /// End: the task was stopped (`garmentflow cell stop`); the node finishes what it holds,
    /// stops as at a dataflow stop, and exits, so that the dataflow ends once all have.
    End,
}

/// A node's link to its cell's control plane under dora: the orders it hears, the reports it
/// gives.
pub trait CellPlane {
    /// The orders given since the last call, oldest first (never blocks).
    fn poll(&mut self) -> Vec<CellOrder>;
    /// Publishes how the stage did over the last period (what `garmentflow monitor` shows).
    fn report(&mut self, report: &StageReport);
    /// Shows input `name`'s frame on its tap (see [`Stage::taps`]): an image of the size its
    /// metadata says, else nothing; no taps by default.
    fn tap(&mut self, _name: &str, _metadata: &MetadataParameters, _data: &DoraArray) {}
}

/// How a stage did over one report period: its rate and how long it took per input.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StageReport {
    /// The node's id in the dataflow.
    pub node: String,
    /// The period, seconds.
    pub period_s: f64,
    /// Inputs handled in it.
    pub inputs: u64,
    /// Outputs sent in it.
    pub outputs: u64,
    /// Inputs whose handling failed (logged and dropped).
    pub errors: u64,
    /// Mean handling time per input, milliseconds (0 when none came).
    pub mean_ms: f64,
    /// Longest handling time, milliseconds.
    pub max_ms: f64,
    /// Why the node did not take the last profile it was ordered to (it runs on its old one).
    #[serde(default)]
    pub profile_error: Option<String>,
}

/// How often a node reports to its cell.
pub const REPORT_PERIOD: Duration = Duration::from_secs(1);

/// A [`StageReport`] being counted.
struct ReportWindow {
    since: std::time::Instant,
    inputs: u64,
    outputs: u64,
    errors: u64,
    busy: Duration,
    longest: Duration,
}

impl ReportWindow {
    fn new() -> Self {
        Self {
            since: std::time::Instant::now(),
            inputs: 0,
            outputs: 0,
            errors: 0,
            busy: Duration::ZERO,
            longest: Duration::ZERO,
        }
    }

    fn count(&mut self, took: Duration, outputs: usize, failed: bool) {
        self.inputs += 1;
        self.outputs += outputs as u64;
        self.errors += u64::from(failed);
        self.busy += took;
        self.longest = self.longest.max(took);
    }

    /// The report once the period is over (and a fresh window), else nothing.
    fn due(&mut self, node: &str, profile_error: &Option<String>) -> Option<StageReport> {
        let period = self.since.elapsed();
        if period < REPORT_PERIOD {
            return None;
        }
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let report = StageReport {
            node: node.to_string(),
            period_s: period.as_secs_f64(),
            inputs: self.inputs,
            outputs: self.outputs,
            errors: self.errors,
            mean_ms: if self.inputs == 0 { 0.0 } else { ms(self.busy) / self.inputs as f64 },
            max_ms: ms(self.longest),
            profile_error: profile_error.clone(),
        };
        *self = Self::new();
        Some(report)
    }
}

/// How long a node ordered to end still handles the inputs that reach it (the executive's last
/// commands and status, sent just before the order) before it stops and exits.
pub const END_DRAIN: Duration = Duration::from_millis(300);

/// Carries out an order to switch to the profile at `path` (or the comma-separated profiles) on
/// `stage`, logging what it did as `node`; the error when the stage cannot use it (it keeps the
/// profile it had), with its cause.
pub fn apply_profile(node: &str, stage: &mut dyn Stage, path: &Path) -> eyre::Result<()> {
    let read = split_profiles(path)
        .into_iter()
        .map(|p| RegionProfile::from_file(&p).map(|profile| (p, profile)))
        .collect::<Result<Vec<_>, _>>();
    let switched = read.map_err(eyre::Report::from).and_then(|all| match &all[..] {
        [(_, one)] => stage.switch_profile(one),
        _ => stage.switch_profiles(&all),
    });
    match switched {
        Ok(true) => {
            eprintln!("{node}: region profile now {}", path.display());
            Ok(())
        }
        Ok(false) => Ok(()),
        Err(e) => {
            let e = e.wrap_err(format!("keeping its region profile, {} cannot be used", path.display()));
            eprintln!("warning: {node}: {e:#}");
            Err(e)
        }
    }
}

/// The profiles of a comma-separated list (`GARMENTFLOW_PROFILE`, an operator's switch), blanks
/// around the names dropped.
pub fn split_profiles(list: &Path) -> Vec<PathBuf> {
    list.to_string_lossy().split(',').map(str::trim).filter(|p| !p.is_empty()).map(PathBuf::from).collect()
}

/// Metadata key of the region profile a frame was segmented for (String, the profile's file as
/// the segmenter's dataflow names it): set when the segmenter chooses among several regions, and
/// carried downstream with the frame's other keys, so that every later stage applies that
/// region's parameters to that frame.
pub const REGION_PROFILE: &str = "region_profile";

/// Keeps a stage on the region its inputs name ([`REGION_PROFILE`]): when a frame names another
/// profile than the last, the stage switches to it before handling the frame. Profiles are read
/// once each.
#[derive(Default)]
pub struct RegionFollower {
    current: Option<String>,
    read: std::collections::HashMap<String, RegionProfile>,
}

impl RegionFollower {
    /// Forgets which region the stage follows (an operator's order just set its profile), so
    /// that the next frame naming one switches it.
    pub fn forget(&mut self) {
        self.current = None;
    }

    /// Switches `stage` to the profile `metadata` names, if that is not the one it follows; the
    /// error when the profile cannot be read or used (the stage keeps the one it had, and the
    /// next frame of that region tries again).
    pub fn follow(&mut self, stage: &mut dyn Stage, metadata: &MetadataParameters) -> eyre::Result<()> {
        let Some(Parameter::String(path)) = metadata.get(REGION_PROFILE) else { return Ok(()) };
        if self.current.as_ref() == Some(path) {
            return Ok(());
        }
        if !self.read.contains_key(path) {
            let profile = RegionProfile::from_file(Path::new(path))?;
            self.read.insert(path.clone(), profile);
        }
        stage
            .switch_profile(&self.read[path])
            .map_err(|e| e.wrap_err(format!("the frame's region profile {path} cannot be used")))?;
        self.current = Some(path.clone());
        Ok(())
    }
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

/// The pixel types a frame is written in place as.
pub trait FrameElement: bytemuck::Pod + Default {
    /// The frame as a payload, when it is not written in place.
    fn payload(values: Vec<Self>) -> Payload;
    /// `len` values that differ from their neighbours, to find where a frame's pixels lie in
    /// its Arrow IPC stream.
    fn pattern(len: usize) -> Vec<Self>;
}

impl FrameElement for u8 {
    fn payload(values: Vec<u8>) -> Payload {
        Payload::U8(values)
    }
    fn pattern(len: usize) -> Vec<u8> {
        (0..len).map(|i| (i % 251) as u8).collect()
    }
}

impl FrameElement for u16 {
    fn payload(values: Vec<u16>) -> Payload {
        Payload::U16(values)
    }
    fn pattern(len: usize) -> Vec<u16> {
        (0..len).map(|i| (i % 65_521) as u16).collect()
    }
}

/// Where a frame's pixels go in the Arrow IPC stream dora sends: the bytes before and after them
/// depend only on the array's type and length (the schema and the record batch's buffer table),
/// so they are computed once per kind of frame and the pixels are written between them.
#[derive(Debug, Clone)]
struct FrameLayout {
    element: &'static str,
    len: usize,
    header: Vec<u8>,
    pixel_bytes: usize,
    trailer: Vec<u8>,
}

impl FrameLayout {
    /// The layout of a `len`-element array of `T`, as dora's own encoder writes it.
    fn of<T: FrameElement>(len: usize) -> Option<Self> {
        let pattern = T::pattern(len);
        let bytes: Vec<u8> = bytemuck::cast_slice(&pattern).to_vec();
        let prepared = PreparedIpc::new(&T::payload(pattern).into_arrow())?;
        let mut stream = vec![0u8; prepared.byte_len()];
        prepared.encode_into(&mut stream).ok()?;
        // Arrow places every body buffer 64-aligned (8 is enough to find it).
        let last = stream.len().checked_sub(bytes.len())?;
        let body = (0..=last).step_by(8).find(|&o| stream[o..o + bytes.len()] == bytes[..])?;
        Some(Self {
            element: std::any::type_name::<T>(),
            len,
            header: stream[..body].to_vec(),
            pixel_bytes: bytes.len(),
            trailer: stream[body + bytes.len()..].to_vec(),
        })
    }

    /// Where the pixels go.
    fn body(&self) -> std::ops::Range<usize> {
        self.header.len()..self.header.len() + self.pixel_bytes
    }

    /// The whole stream's length.
    fn total(&self) -> usize {
        self.header.len() + self.pixel_bytes + self.trailer.len()
    }
}

/// Writes frames straight into dora's output samples (shared memory for large payloads).
struct FrameWriter {
    allocator: SampleAllocator,
    layouts: Vec<FrameLayout>,
}

impl FrameWriter {
    /// A sample for a `len`-element frame of `T`, its stream written but for the pixels, and
    /// where the pixels go; None when the frame cannot be written in place.
    fn sample<T: FrameElement>(&mut self, len: usize) -> Option<(DataSample, std::ops::Range<usize>)> {
        let element = std::any::type_name::<T>();
        let at = match self.layouts.iter().position(|l| l.element == element && l.len == len) {
            Some(at) => at,
            None => {
                self.layouts.push(FrameLayout::of::<T>(len)?);
                self.layouts.len() - 1
            }
        };
        let layout = &self.layouts[at];
        let mut sample = self.allocator.allocate(layout.total()).ok()?;
        let body = layout.body();
        sample[..body.start].copy_from_slice(&layout.header);
        sample[body.end..].copy_from_slice(&layout.trailer);
        Some((sample, body))
    }
}

/// One queued output.
pub enum Outgoing {
    /// A payload dora encodes when it is sent (one copy into its sample).
    Array(String, MetadataParameters, Payload),
    /// A frame already written into the sample it travels in.
    InPlace(String, MetadataParameters, DataSample),
}

/// Outputs produced while handling one input.
#[derive(Default)]
pub struct Outbox {
    items: Vec<Outgoing>,
    frames: Option<FrameWriter>,
}

impl std::fmt::Debug for Outbox {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Outbox").field("queued", &self.items.len()).finish_non_exhaustive()
    }
}

impl Outbox {
    /// An outbox that writes frames ([`Outbox::send_frame`]) straight into `allocator`'s samples.
    pub fn writing_into(allocator: SampleAllocator) -> Self {
        Self { items: Vec::new(), frames: Some(FrameWriter { allocator, layouts: Vec::new() }) }
    }

    /// Queues an output.
    pub fn send(&mut self, output: &str, metadata: MetadataParameters, payload: Payload) {
        self.items.push(Outgoing::Array(output.to_string(), metadata, payload));
    }

    /// Queues a frame of `len` pixels that `fill` writes: under dora straight into the
    /// shared-memory sample it will travel in, so sending copies nothing, with the Arrow type
    /// (UInt8 / UInt16) and metadata any dora node expects; in process into a vector.
    pub fn send_frame<T: FrameElement, E>(
        &mut self,
        output: &str,
        metadata: MetadataParameters,
        len: usize,
        fill: impl FnOnce(&mut [T]) -> Result<(), E>,
    ) -> Result<(), E> {
        if let Some((mut sample, body)) = self.frames.as_mut().and_then(|w| w.sample::<T>(len)) {
            // The pixels are 64-aligned inside the sample; a sample that is not aligned itself
            // takes the copying path below.
            if let Ok(pixels) = bytemuck::try_cast_slice_mut::<u8, T>(&mut sample[body]) {
                fill(pixels)?;
                self.items.push(Outgoing::InPlace(output.to_string(), metadata, sample));
                return Ok(());
            }
        }
        let mut values = vec![T::default(); len];
        fill(&mut values)?;
        self.send(output, metadata, T::payload(values));
        Ok(())
    }

    /// Takes the queued outputs as payloads (a frame written in place is read back out of its
    /// sample: for tests and tools, not the send path).
    pub fn drain(&mut self) -> impl Iterator<Item = (String, MetadataParameters, Payload)> + '_ {
        self.items.drain(..).filter_map(|item| match item {
            Outgoing::Array(output, m, p) => Some((output, m, p)),
            Outgoing::InPlace(output, m, sample) => {
                let array = dora_node_api::arrow_utils::decode_arrow_ipc(&sample).ok()?;
                let payload = if let Ok(v) = <&[u16]>::try_from(&array) {
                    Payload::U16(v.to_vec())
                } else {
                    Payload::U8(<&[u8]>::try_from(&array).ok()?.to_vec())
                };
                Some((output, m, payload))
            }
        })
    }

    /// Takes the queued outputs as they are sent.
    pub fn drain_outgoing(&mut self) -> impl Iterator<Item = Outgoing> + '_ {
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
    /// The id of the dataflow the node was started in (dora's uuid), when under dora.
    pub dataflow: Option<String>,
}

impl BuildContext {
    /// A node started by dora in the current directory.
    pub fn dora() -> Self {
        Self { dir: PathBuf::from("."), under_dora: true, dataflow: dataflow_id_from_env() }
    }

    /// A node run in process for a dataflow in `dir`.
    pub fn in_process(dir: &Path) -> Self {
        Self { dir: dir.to_path_buf(), under_dora: false, dataflow: None }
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

/// The dataflow id in the node configuration dora hands a node it starts (`DORA_NODE_CONFIG`),
/// read before the node joins, so that a node can be built knowing its dataflow.
fn dataflow_id_from_env() -> Option<String> {
    let raw = std::env::var("DORA_NODE_CONFIG").ok()?;
    let id = serde_yaml::from_str::<serde_yaml::Value>(&raw)
        .ok()
        .and_then(|config| Some(config.get("dataflow_id")?.as_str()?.to_string()));
    if id.is_none() {
        eprintln!("warning: DORA_NODE_CONFIG names no dataflow_id: this node cannot meet its executive's orders");
    }
    id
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
    /// Reads and checks every file the arguments name, as `build` would, but opens no device,
    /// connection or output: what `garmentflow config check` runs for each node of a dataflow.
    /// Returns the files it read.
    fn check(args: &Self::Args, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>>;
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
    check: fn(&clap::ArgMatches, &BuildContext) -> eyre::Result<Vec<PathBuf>>,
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
            check: check_of::<N>,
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

    /// Checks the files named by arguments parsed by [`NodeDecl::command`] ([`Node::check`]).
    pub fn check(&self, matches: &clap::ArgMatches, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        (self.check)(matches, ctx)
    }
}

fn command_of<N: Node>() -> clap::Command {
    use clap::Args;
    // The declaration's line, not the Args struct's doc comment, is the node's about.
    N::Args::augment_args(clap::Command::new(N::NAME)).bin_name(format!("garmentflow node {}", N::NAME)).about(N::ABOUT)
}

fn args_of<N: Node>(matches: &clap::ArgMatches) -> eyre::Result<N::Args> {
    use clap::FromArgMatches;
    N::Args::from_arg_matches(matches).map_err(|e| eyre::eyre!("{}", e.to_string().trim()))
}

fn build_of<N: Node>(matches: &clap::ArgMatches, ctx: &BuildContext) -> eyre::Result<Launch> {
    N::build(args_of::<N>(matches)?, ctx)
}

fn check_of<N: Node>(matches: &clap::ArgMatches, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
    N::check(&args_of::<N>(matches)?, ctx)
}

/// Set to `1`, frames are sent through dora's own encoder, one copy each, instead of being written
/// in place (to compare the two; `garmentflow latency` measures them).
pub const COPY_FRAMES: &str = "GARMENTFLOW_COPY_FRAMES";

/// How often a node that waits for its next input looks for its cell's orders.
const ORDERS_POLL: Duration = Duration::from_millis(100);

/// Runs `stage` on the node's events until the dataflow stops (or its cell's `plane` ends it),
/// sending whatever it produces and reporting to the plane how it does.
pub fn run_stage(
    mut stage: Box<dyn Stage>,
    mut node: DoraNode,
    mut events: EventStream,
    mut plane: Option<Box<dyn CellPlane>>,
) -> eyre::Result<()> {
    let mut out = match std::env::var(COPY_FRAMES).as_deref() {
        Ok("1") => Outbox::default(),
        _ => Outbox::writing_into(node.sample_allocator()),
    };
    let mut stopping = false;
    // Set when the cell ordered the node to end: it exits at this instant.
    let mut ending: Option<std::time::Instant> = None;
    let mut window = ReportWindow::new();
    let mut profile_error = None;
    let id = node.id().to_string();
    let mut region = RegionFollower::default();
    loop {
        if let (Some(plane), Some(report)) = (plane.as_mut(), window.due(&id, &profile_error)) {
            plane.report(&report);
        }
        for order in plane.as_mut().map(|o| o.poll()).unwrap_or_default() {
            match order {
                CellOrder::SwitchProfile(path) => {
                    profile_error = apply_profile(&id, stage.as_mut(), &path).err().map(|e| format!("{e:#}"));
                    region.forget();
                }
                CellOrder::End => {
                    ending.get_or_insert_with(|| std::time::Instant::now() + END_DRAIN);
                }
            }
        }
        if let Some(at) = ending {
            if std::time::Instant::now() >= at {
                eprintln!("{}: ended by the cell's stop (garmentflow cell stop)", node.id());
                if !stopping {
                    stage.on_stop(&mut out);
                }
                for item in out.drain_outgoing() {
                    if let Err(e) = send_outgoing(&mut node, item) {
                        eprintln!("warning: {} while ending: {e:#}", node.id());
                    }
                }
                break;
            }
        }
        // A stop can arrive before inputs already queued: keep handling them until the stream
        // ends, with a deadline in case it does not. A node that hears orders wakes to look.
        let event = if stopping {
            events.recv_timeout(Duration::from_secs(5))
        } else if plane.is_some() {
            match events.recv_timeout(ORDERS_POLL) {
                // dora reports a wait that timed out as an error event.
                Some(Event::Error(e)) if e.starts_with("Timeout event stream error") => continue,
                other => other,
            }
        } else {
            events.recv()
        };
        let Some(event) = event else { break };
        match event {
            Event::Input { id, metadata, data } => {
                let started = std::time::Instant::now();
                let handled = region
                    .follow(stage.as_mut(), &metadata.parameters)
                    .and_then(|()| stage.on_input(id.as_str(), &metadata.parameters, &data, &mut out));
                if let Err(e) = &handled {
                    eprintln!("warning: {} input `{id}`: {e:#}", node.id());
                }
                let mut sent = 0;
                for item in out.drain_outgoing() {
                    send_outgoing(&mut node, item)?;
                    sent += 1;
                }
                window.count(started.elapsed(), sent, handled.is_err());
                // After the outputs are on their way: a viewer's copy is off the frame's path.
                if let Some(plane) = plane.as_mut().filter(|_| stage.taps().contains(&id.as_str())) {
                    plane.tap(id.as_str(), &metadata.parameters, &data);
                }
                if stage.finished() {
                    linger_or_end(&mut events, plane.as_deref_mut());
                    break;
                }
            }
            Event::Stop(_) if !stopping => {
                stopping = true;
                stage.on_stop(&mut out);
                for item in out.drain_outgoing() {
                    // The daemon may already refuse outputs while stopping; that is not an error.
                    if let Err(e) = send_outgoing(&mut node, item) {
                        eprintln!("warning: {} while stopping: {e:#}", node.id());
                    }
                }
            }
            Event::Stop(_) => {}
            _ if stage.finished() => {
                linger_or_end(&mut events, plane.as_deref_mut());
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

/// [`linger`], but a node that hears its cell's orders ends when ordered to.
fn linger_or_end(events: &mut EventStream, plane: Option<&mut (dyn CellPlane + 'static)>) {
    let Some(plane) = plane else { return linger(events) };
    loop {
        if plane.poll().contains(&CellOrder::End) {
            return;
        }
        match events.recv_timeout(ORDERS_POLL) {
            Some(Event::Stop(_)) | None => return,
            Some(_) => {}
        }
    }
}

/// Metadata key of the wall-clock time an output was handed to dora, ns since the Unix epoch
/// (Integer): a recorder's receive time minus it is the hop's latency (`garmentflow latency`).
pub const SENT_NS: &str = "sent_ns";

fn stamp(params: &mut MetadataParameters) {
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    params.insert(SENT_NS.into(), Parameter::Integer(now.as_nanos() as i64));
}

/// Sends one queued output, stamped with [`SENT_NS`].
pub fn send_outgoing(node: &mut DoraNode, item: Outgoing) -> eyre::Result<()> {
    match item {
        Outgoing::Array(output, params, payload) => send(node, output, params, payload),
        Outgoing::InPlace(output, mut params, sample) => {
            stamp(&mut params);
            // The sample already holds a complete Arrow IPC stream: say so, as dora's own
            // encoders do, and hand it over without a copy.
            params.insert(FRAMING.into(), Parameter::String(FRAMING_ARROW_IPC.into()));
            node.send_output_sample(output.into(), params, Some(sample))
                .map_err(|e| eyre::eyre!("sending an output: {e}"))
        }
    }
}

/// Sends one payload as output `output`, stamped with [`SENT_NS`].
pub fn send(node: &mut DoraNode, output: String, mut params: MetadataParameters, payload: Payload) -> eyre::Result<()> {
    stamp(&mut params);
    let sent = match payload {
        Payload::U8(v) => node.send_output(output.into(), params, v.into_arrow()),
        Payload::U16(v) => node.send_output(output.into(), params, v.into_arrow()),
        Payload::U32(v) => node.send_output(output.into(), params, v.into_arrow()),
        Payload::F64(v) => node.send_output(output.into(), params, v.into_arrow()),
    };
    sent.map_err(|e| eyre::eyre!("sending an output: {e}"))
}

#[cfg(test)]
mod tests {
    use dora_node_api::arrow_utils::decode_arrow_ipc;

    use super::*;

    fn encoded(array: DoraArray) -> Vec<u8> {
        let prepared = PreparedIpc::new(&array).unwrap();
        let mut stream = vec![0u8; prepared.byte_len()];
        prepared.encode_into(&mut stream).unwrap();
        stream
    }

    #[test]
    fn a_frame_written_in_place_is_the_stream_dora_would_encode() {
        for len in [4096, 640 * 480] {
            let depth: Vec<u16> = (0..len).map(|i| (i * 7919 % 65_536) as u16).collect();
            let layout = FrameLayout::of::<u16>(len).unwrap();
            let stream = [&layout.header[..], bytemuck::cast_slice(&depth), &layout.trailer[..]].concat();
            assert_eq!(stream, encoded(depth.clone().into_arrow()), "{len} depth values");
            assert_eq!(<&[u16]>::try_from(&decode_arrow_ipc(&stream).unwrap()).unwrap(), &depth[..]);

            let mask: Vec<u8> = (0..len).map(|i| if i % 3 == 0 { 255 } else { 0 }).collect();
            let layout = FrameLayout::of::<u8>(len).unwrap();
            let stream = [&layout.header[..], &mask[..], &layout.trailer[..]].concat();
            assert_eq!(stream, encoded(mask.clone().into_arrow()), "{len} mask values");
        }
    }

    #[test]
    fn frames_go_into_the_allocators_samples_and_read_back_as_sent() {
        let mut out = Outbox::writing_into(SampleAllocator::heap());
        let mut m = MetadataParameters::new();
        m.insert("frame_id".into(), Parameter::String("f1".into()));
        out.send_frame::<u16, ()>("depth", m.clone(), 6000, |px| {
            px.iter_mut().enumerate().for_each(|(i, p)| *p = i as u16);
            Ok(())
        })
        .unwrap();
        out.send("pose", m.clone(), Payload::F64(vec![1.0]));
        let queued: Vec<Outgoing> = out.drain_outgoing().collect();
        assert!(matches!(&queued[0], Outgoing::InPlace(o, _, _) if o == "depth"), "the frame is written in place");
        assert!(matches!(&queued[1], Outgoing::Array(o, _, _) if o == "pose"));

        // Without an allocator (lockstep, tests) a frame is a plain payload; a failed fill sends nothing.
        let mut plain = Outbox::default();
        plain.send_frame::<u8, ()>("mask", m.clone(), 3, |px| Ok(px.copy_from_slice(&[0, 255, 0]))).unwrap();
        assert!(plain.send_frame::<u8, &str>("mask", m.clone(), 3, |_| Err("unreadable")).is_err());
        let sent: Vec<_> = plain.drain().collect();
        assert_eq!(sent, vec![("mask".to_string(), m.clone(), Payload::U8(vec![0, 255, 0]))]);

        let mut again = Outbox::writing_into(SampleAllocator::heap());
        again.send_frame::<u16, ()>("depth", m.clone(), 5000, |px| Ok(px.fill(700))).unwrap();
        let (_, _, payload) = again.drain().next().unwrap();
        assert_eq!(payload, Payload::U16(vec![700; 5000]), "read back out of its sample");
    }
}
