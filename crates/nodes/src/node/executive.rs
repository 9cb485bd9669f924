//! The `executive` node: the behaviour tree that grasps, lifts, checks and hangs. It ticks the
//! tree on `tick`, takes in grasp poses and device states, and sends commands and its status.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use dora_node_api::{DoraArray, MetadataParameters};
use garmentflow_executive::{Executive, ExecutiveConfig, ExecutiveStatus, Perception, Phase};

use crate::control::{CellStatus, ControlServer, Reply, Request, DEFAULT_CELL};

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
            stage = stage.with_control(&cell);
        }
        Ok(Launch::Stage(Box::new(stage)))
    }

    fn check(args: &ExecutiveArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        if let Some(cell) = &args.cell {
            crate::control::check_cell_name(cell)?;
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
    start: Instant,
    /// The simulated clock of the last tick that carried one (None under dora: wall time counts).
    clock: Option<Duration>,
    /// The last status line logged (one line per change, in `dora logs`).
    logged: String,
    /// The control plane, when it runs.
    control: Option<ControlServer>,
}

impl ExecutiveStage {
    /// Loads `config/executive.yaml` and the tree it names.
    pub fn open(config: &std::path::Path) -> eyre::Result<Self> {
        let executive = Executive::new(ExecutiveConfig::from_yaml_file(config)?)?;
        Ok(Self { executive, start: Instant::now(), clock: None, logged: String::new(), control: None })
    }

    /// Serves the control plane as `cell`. A control plane that cannot start (the name is taken
    /// by another running cell) is reported and left out: the task runs all the same.
    pub fn with_control(mut self, cell: &str) -> Self {
        match ControlServer::start(cell) {
            Ok(server) => {
                eprintln!("executive: control plane up as `{cell}` (garmentflow cell status --cell {cell})");
                self.control = Some(server);
            }
            Err(e) => eprintln!("warning: executive: no control plane: {e}"),
        }
        self
    }

    /// Carries out the operators' requests that came in since the last tick.
    fn serve_requests(&mut self, now: Duration) {
        let Some(control) = &self.control else { return };
        for pending in control.take_requests() {
            let executive = &mut self.executive;
            let done = match pending.request {
                Request::Status => Ok(String::new()),
                Request::Pause => executive.pause(now).map(|_| "paused: the tree is held and the arm stopped".into()),
                Request::Resume => executive.resume(now).map(|_| "resumed".into()),
                Request::Retry => {
                    executive.retry("retry asked for by the operator").map(|_| "retrying: the attempt under way fails".into())
                }
                Request::Stop => {
                    let before = executive.status().phase;
                    executive.halt(now);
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
            let status = cell_status(&executive.status());
            control.set_status(status.clone());
            pending.answer(Reply { ok, message, status });
        }
    }

    fn now(&self) -> Duration {
        self.clock.unwrap_or_else(|| self.start.elapsed())
    }

    fn flush(&mut self, out: &mut Outbox) {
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
            control.set_status(cell_status(&status));
        }
    }
}

/// The executive's status as the control plane reports it (the cell's name is the server's).
fn cell_status(s: &ExecutiveStatus) -> CellStatus {
    CellStatus {
        cell: String::new(),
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
}
