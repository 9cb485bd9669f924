//! The `executive` node: the behaviour tree that grasps, lifts, checks and hangs. It ticks the
//! tree on `tick`, takes in grasp poses and device states, and sends commands and its status.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use dora_node_api::{DoraArray, MetadataParameters};
use garmentflow_config::segmenter::shared_input;
use garmentflow_config::RegionProfile;
use garmentflow_executive::{Executive, ExecutiveConfig, Perception, Phase};

use garmentflow_treelog::{Stamped, TreeLog};

use crate::control::{CellStatus, ControlServer, PerceptionSeen, Reply, Request, TreeLine, DEFAULT_CELL};

use crate::message::cell::{
    command_message, read_gripper_state, read_hang, read_robot_state, read_status, status_message,
};
use crate::message::{read_grasp_pose, GraspPoseMessage};
use crate::runtime::{clock_of, BuildContext, Launch, Node, Outbox, Port, Stage};

/// The node's declaration.
pub struct ExecutiveNode;

/// Arguments of `garmentflow node executive`.
#[derive(clap::Args, Debug)]
pub struct ExecutiveArgs {
    /// Its configuration (config/executive.yaml), which names the tree and the safety envelope.
    #[arg(long, env = "GARMENTFLOW_EXECUTIVE")]
    executive: PathBuf,
    /// The cell's name on the control plane (`garmentflow cell … --cell NAME`). Under dora the
    /// control plane runs as `cell` when none is given; in process (lockstep) only when given.
    #[arg(long, env = "GARMENTFLOW_CELL")]
    cell: Option<String>,
    /// Write the tree's every transition to this BehaviorTree.CPP SQLite log (`.db3`, a session
    /// per run) and its FileLogger2 `.btlog` beside it, which Groot2 replays.
    #[arg(long, env = "GARMENTFLOW_TREE_LOG")]
    tree_log: Option<PathBuf>,
}

impl Node for ExecutiveNode {
    const NAME: &'static str = "executive";
    const ABOUT: &'static str = "The behaviour tree of the task: grasp, lift, check, hang; every motion gated by the envelope.";
    const INPUTS: &'static [Port] = &[
        Port { name: "tick", payload: "timer", about: "ticks the tree (a lockstep tick carries the simulated clock)" },
        Port { name: "grasp_pose", payload: "Float64 [x, y, z, qx, qy, qz, qw]", about: "perception's latest grasp" },
        Port { name: "robot_state", payload: "Float64 [q1 … q6]", about: "the arm's joints and command state" },
        Port { name: "gripper_state", payload: "Float64 [width]", about: "the fingers' opening and command state" },
        Port { name: "hang", payload: "UInt8, empty", about: "the hang check: is the garment on the peg (`IsHanging`)" },
    ];
    const OUTPUTS: &'static [Port] = &[
        Port { name: "robot_command", payload: "Float64 6 × waypoints", about: "a motion (`joint` / `linear`) or `stop`" },
        Port { name: "gripper_command", payload: "Float64 [width, force]", about: "open or close the fingers" },
        Port { name: "status", payload: "UInt8, empty", about: "`phase`, `active`, `attempt`, `failed_node`, `last_failure`" },
    ];
    type Args = ExecutiveArgs;

    fn build(args: ExecutiveArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        let mut stage = ExecutiveStage::open(&ctx.path(&args.executive))?;
        let cell = args.cell.or_else(|| ctx.under_dora.then(|| DEFAULT_CELL.to_string()));
        if let Some(cell) = cell {
            stage = stage.with_control(&cell, ctx.dataflow.as_deref());
        }
        if let Some(log) = &args.tree_log {
            stage = stage.with_tree_log(&ctx.path(log));
        }
        Ok(Launch::Stage(Box::new(stage)))
    }

    fn check(args: &ExecutiveArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        if let Some(cell) = &args.cell {
            crate::control::check_cell_name(cell)?;
        }
        if let Some(log) = &args.tree_log {
            garmentflow_treelog::check_path(log).map_err(|e| eyre::eyre!("--tree-log {e}"))?;
        }
        let path = ctx.path(&args.executive);
        let config = ExecutiveConfig::from_yaml_file(&path)?;
        let tree = config.tree.clone();
        Executive::new(config)?;
        Ok(vec![path, tree])
    }
}

/// The executive as a stage.
pub struct ExecutiveStage {
    executive: Executive,
    /// Its settings, for a new task's tree.
    config: ExecutiveConfig,
    start: Instant,
    /// The simulated clock of the last tick that carried one (None under dora: wall time counts).
    clock: Option<Duration>,
    /// The last status line logged (one line per change, in `dora logs`).
    logged: String,
    /// The control plane, when it runs.
    control: Option<ControlServer>,
    /// The region profile the operator switched the cell to, if any.
    profile: Option<String>,
    /// The tree log, when one is written, and the wall-clock time (µs since the epoch) the
    /// stage's clock counts from.
    tree_log: Option<(TreeLog, i64)>,
}

impl ExecutiveStage {
    /// Loads `config/executive.yaml` and the tree it names.
    pub fn open(config: &std::path::Path) -> eyre::Result<Self> {
        let config = ExecutiveConfig::from_yaml_file(config)?;
        let executive = Executive::new(config.clone())?;
        Ok(Self {
            executive,
            config,
            start: Instant::now(),
            clock: None,
            logged: String::new(),
            control: None,
            profile: None,
            tree_log: None,
        })
    }

    /// Serves the control plane as `cell`, its orders for the nodes of `dataflow`. A control
    /// plane that cannot start (the name is taken by another running cell) is reported and left
    /// out: the task runs all the same.
    pub fn with_control(mut self, cell: &str, dataflow: Option<&str>) -> Self {
        match ControlServer::start(cell, dataflow) {
            Ok(server) => {
                eprintln!("executive: control plane up as `{cell}` (garmentflow cell status --cell {cell})");
                let outline = self.executive.outline();
                server.set_tree(
                    outline.into_iter().map(|n| TreeLine { uid: n.uid, depth: n.depth, id: n.id, name: n.name }).collect(),
                );
                self.control = Some(server);
            }
            Err(e) => eprintln!("warning: executive: no control plane: {e}"),
        }
        self
    }

    /// Writes every transition of the tree to `db3` (BT.CPP's SQLite logger format) and to the
    /// `.btlog` beside it. A log that cannot be created is reported, and the cell runs without.
    pub fn with_tree_log(mut self, db3: &std::path::Path) -> Self {
        let (xml, nodes) = self.executive.tree_log_header();
        let epoch_us = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_micros() as i64)
            - self.now().as_micros() as i64;
        match TreeLog::create(db3, &xml, &nodes, epoch_us) {
            Ok(log) => {
                eprintln!("executive: tree log {} (session {}) and its .btlog", db3.display(), log.session());
                self.executive.record_transitions();
                self.tree_log = Some((log, epoch_us));
            }
            Err(e) => eprintln!("warning: executive: no tree log: {e}"),
        }
        self
    }

    /// Hands the tick's transitions to the tree log (its own thread writes them); a tick the
    /// log could not take is counted and said once, and never holds up the task.
    fn log_transitions(&mut self) {
        let now_us = self.now().as_micros() as i64;
        let transitions = self.executive.take_transitions();
        let Some((log, epoch_us)) = &mut self.tree_log else { return };
        let batch: Vec<Stamped> = transitions.iter().map(|t| Stamped::at(t, *epoch_us + now_us)).collect();
        if !log.write(batch) && log.dropped() == 1 {
            eprintln!("warning: executive: the tree log is behind or stopped: transitions are being dropped");
        }
    }

    /// Carries out the operators' requests that came in since the last tick.
    fn serve_requests(&mut self, now: Duration) {
        let Some(control) = &self.control else { return };
        for pending in control.take_requests() {
            let executive = &mut self.executive;
            let done = match &pending.request {
                // Answered by the server thread from what it holds.
                Request::Status | Request::Tree => Ok(String::new()),
                Request::Pause => executive.pause(now).map(|_| "paused: the tree is held and the arm stopped".into()),
                Request::Resume => executive.resume(now).map(|_| "resumed".into()),
                Request::Retry => {
                    executive.retry("retry asked for by the operator").map(|_| "retrying: the attempt under way fails".into())
                }
                Request::Profile { path } => match check_profile(path) {
                    Ok(()) => {
                        // A grasp found with the old region's operators is not acted on.
                        executive.cell.forget_perception();
                        control.order_profile(path);
                        self.profile = Some(path.clone());
                        Ok(format!("region profile now {path}: the perception nodes use it from their next frame"))
                    }
                    Err(e) => Err(garmentflow_executive::NotNow(e)),
                },
                Request::Stop => {
                    let before = executive.status().phase;
                    executive.halt(now);
                    // Every node of the dataflow ends after the stop command goes out.
                    control.order_end();
                    Ok(match before {
                        Phase::Succeeded | Phase::Failed | Phase::Halted => {
                            format!("the task had already ended ({}); the arm stopped", before.as_str())
                        }
                        _ => "stopped: the tree halted and the arm stopped".into(),
                    })
                }
            };
            let (ok, message) = match done {
                Ok(m) => (true, m),
                Err(e) => (false, e.to_string()),
            };
            let status = control.set_status(cell_status(executive, &self.profile));
            pending.answer(Reply::new(ok, message, status));
        }
    }

    fn now(&self) -> Duration {
        self.clock.unwrap_or_else(|| self.start.elapsed())
    }

    fn flush(&mut self, out: &mut Outbox) {
        self.log_transitions();
        for c in self.executive.cell.take_commands() {
            let (output, m, p) = command_message(&c);
            out.send(output, m, p);
        }
        let status = self.executive.status();
        let (m, p) = status_message(&status);
        let line = read_status(&m).line();
        if line != self.logged {
            eprintln!("executive: {line}");
            self.logged = line;
        }
        out.send("status", m, p);
        if let Some(control) = &self.control {
            let _ = control.set_status(cell_status(&self.executive, &self.profile));
        }
    }
}

/// Checks a profile an operator asks for (or comma-separated profiles to choose between): each
/// an absolute path to a profile that reads and checks.
fn check_profile(path: &str) -> Result<(), String> {
    let files = crate::runtime::split_profiles(std::path::Path::new(path));
    if files.is_empty() {
        return Err("no region profile named".into());
    }
    let mut profiles = Vec::new();
    for file in files {
        if !file.is_absolute() {
            return Err(format!("`{}` is not an absolute path (the cell's folder is not the asker's)", file.display()));
        }
        let profile = RegionProfile::from_file(&file).map_err(|e| format!("cannot switch to {}: {e}", file.display()))?;
        profiles.push((file, profile));
    }
    shared_input(&profiles).map(|_| ()).map_err(|e| e.to_string())
}

/// The executive's status as the control plane reports it (the cell's name is the server's).
fn cell_status(executive: &Executive, profile: &Option<String>) -> CellStatus {
    let s = executive.status();
    let cell = &executive.cell;
    let perception = match cell.perception().0 {
        Some(Perception::Grasp { frame_id, pose }) => {
            let t = pose.translation.vector;
            let q = pose.rotation.coords; // [i, j, k, w]
            Some(PerceptionSeen {
                frame_id: frame_id.clone(),
                grasp: Some([t.x, t.y, t.z, q.x, q.y, q.z, q.w]),
                no_grasp: None,
            })
        }
        Some(Perception::NoGrasp { frame_id, reason }) => {
            Some(PerceptionSeen { frame_id: frame_id.clone(), grasp: None, no_grasp: Some(reason.clone()) })
        }
        None => None,
    };
    CellStatus {
        active_uids: executive.running_uids(),
        profile: profile.clone(),
        joints: cell.robot().map(|r| r.joints),
        gripper_width: cell.gripper().map(|g| g.width),
        perception,
        // Named by the server, which knows both.
        cell: String::new(),
        plane: String::new(),
        phase: s.phase.as_str().into(),
        active: s.active.clone(),
        attempt: s.attempt,
        last_failure: s.last_failure.as_ref().map(|f| format!("{}: {}", f.node, f.reason)),
    }
}

impl Stage for ExecutiveStage {
    fn on_input(&mut self, id: &str, m: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        match id {
            "tick" => {
                self.clock = clock_of(m);
                let now = self.now();
                self.serve_requests(now);
                self.executive.tick(now);
                self.flush(out);
            }
            "grasp_pose" => self.executive.cell.add_perception(match read_grasp_pose(m, data)? {
                GraspPoseMessage::NoGrasp { frame_id, reason } => Perception::NoGrasp { frame_id, reason },
                GraspPoseMessage::Grasp { frame_id, pose, .. } => Perception::Grasp { frame_id, pose },
            }),
            "robot_state" => self.executive.cell.set_robot(read_robot_state(m, data)?),
            "gripper_state" => self.executive.cell.set_gripper(read_gripper_state(m, data)?),
            "hang" => {
                let at = self.now();
                self.executive.set_hang(read_hang(m)?, at);
            }
            other => eyre::bail!("unexpected input `{other}`"),
        }
        Ok(())
    }

    fn on_stop(&mut self, out: &mut Outbox) {
        self.executive.halt(self.now());
        self.flush(out);
    }

    fn new_task(&mut self) -> eyre::Result<()> {
        // A fresh tree: its first tick starts the task; the devices' next states reach it as
        // they reached the last one.
        self.executive = Executive::new(self.config.clone())?;
        eprintln!("executive: a new task");
        Ok(())
    }
}
