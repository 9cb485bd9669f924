//! The `executive` node: the behaviour tree that grasps, lifts, checks and hangs. It ticks the
//! tree on `tick`, takes in grasp poses and device states, and sends commands and its status.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use dora_node_api::{DoraArray, MetadataParameters};
use garmentflow_executive::{Executive, ExecutiveConfig, Perception};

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
        Ok(Launch::Stage(Box::new(ExecutiveStage::open(&ctx.path(&args.executive))?)))
    }

    fn check(args: &ExecutiveArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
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
}

impl ExecutiveStage {
    /// Loads `config/executive.yaml` and the tree it names.
    pub fn open(config: &std::path::Path) -> eyre::Result<Self> {
        let executive = Executive::new(ExecutiveConfig::from_yaml_file(config)?)?;
        Ok(Self { executive, start: Instant::now(), clock: None, logged: String::new() })
    }

    fn now(&self) -> Duration {
        self.clock.unwrap_or_else(|| self.start.elapsed())
    }

    fn flush(&mut self, out: &mut Outbox) {
        for c in self.executive.cell.take_commands() {
            let (output, m, p) = command_message(&c);
            out.send(output, m, p);
        }
        let (m, p) = status_message(&self.executive.status());
        let line = read_status(&m).line();
        if line != self.logged {
            eprintln!("executive: {line}");
            self.logged = line;
        }
        out.send("status", m, p);
    }
}

impl Stage for ExecutiveStage {
    fn on_input(&mut self, id: &str, m: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        let cell = &mut self.executive.cell;
        match id {
            "tick" => {
                self.clock = clock_of(m);
                self.executive.tick(self.now());
                self.flush(out);
            }
            "grasp_pose" => cell.add_perception(match read_grasp_pose(m, data)? {
                GraspPoseMessage::NoGrasp { frame_id, reason } => Perception::NoGrasp { frame_id, reason },
                GraspPoseMessage::Grasp { frame_id, pose, .. } => Perception::Grasp { frame_id, pose },
            }),
            "robot_state" => cell.set_robot(read_robot_state(m, data)?),
            "gripper_state" => cell.set_gripper(read_gripper_state(m, data)?),
            "hang" => {
                let at = self.now();
                self.executive.cell.set_hang(read_hang(m)?, at);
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
