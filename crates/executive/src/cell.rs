//! The world the tree acts on: the latest robot, gripper and perception inputs, and the outbox of
//! commands, every motion passing the safety envelope before it is queued.

use garmentflow_behaviors::PortValue;
use garmentflow_motion::ur::pose_from_ur;
use garmentflow_motion::{Joints, Refusal, UrModel};
use nalgebra::{Isometry3, Translation3};

use crate::config::ExecutiveConfig;

/// A tool pose (fingertips, robot base frame) as the tree passes it between ports. Literals are
/// written as UR does: `x;y;z;rx;ry;rz` (metres, rotation vector in radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target(pub Isometry3<f64>);

impl PortValue for Target {
    const TYPE: &'static str = "Pose";
    fn parse(text: &str) -> Result<Self, String> {
        let v = Vec::<f64>::parse(text)?;
        let p: [f64; 6] =
            v.try_into().map_err(|v: Vec<f64>| format!("a pose has 6 numbers, `{text}` has {}", v.len()))?;
        Ok(Target(pose_from_ur(&p)))
    }
}

/// Why the cell would not queue a command (the leaf that asked fails with it).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandRefusal {
    /// The task has ended: nothing more moves.
    #[error("the task has ended ({0})")]
    Ended(String),
    /// No robot state has arrived yet, so where the arm is is unknown.
    #[error("no robot state yet")]
    NoRobotState,
    /// The arm reports a fault.
    #[error("robot fault: {0}")]
    RobotFault(String),
    /// A motion without waypoints.
    #[error("empty path")]
    EmptyPath,
    /// The path does not start at the arm's joints (radians away).
    #[error("path starts {0:.3} rad away from the arm's joints")]
    StartsAway(f64),
    /// The path leaves the safety envelope.
    #[error("refused: {0}")]
    Envelope(Refusal),
    /// A gripper width or force out of range.
    #[error("gripper width {width} m / force {force} N outside [0, {open_width}] m")]
    Gripper {
        /// The width asked for, metres.
        width: f64,
        /// The force asked for, newtons.
        force: f64,
        /// The gripper's widest opening, metres.
        open_width: f64,
    },
}

/// The arm as its driver reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotState {
    /// Measured joints, radians.
    pub joints: Joints,
    /// A motion is executing.
    pub busy: bool,
    /// The last motion command the driver accepted.
    pub command_id: u64,
    /// A protective stop, an emergency stop or a lost connection.
    pub fault: Option<String>,
    /// The last motion command the driver refused, and why (not a fault: the arm can move).
    pub refused: Option<(u64, String)>,
}

/// The gripper as its driver reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct GripperState {
    /// Finger opening, metres.
    pub width: f64,
    /// The fingers are moving.
    pub busy: bool,
    /// The last gripper command the driver accepted.
    pub command_id: u64,
    /// A driver fault.
    pub fault: Option<String>,
}

/// One perception result (one camera frame through the pipeline).
#[derive(Debug, Clone, PartialEq)]
pub enum Perception {
    /// A grasp pose (fingertips, base frame, Z the approach).
    Grasp {
        /// The camera frame it came from.
        frame_id: String,
        /// The pose.
        pose: Isometry3<f64>,
    },
    /// No grasp in this frame.
    NoGrasp {
        /// The camera frame.
        frame_id: String,
        /// Why (`empty mask`, ...).
        reason: String,
    },
}

/// What the hang check last said: whether the camera sees cloth hanging from the peg.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HangState {
    /// This frame shows cloth hanging from the rod.
    pub hanging: bool,
    /// Cloth points the frame shows around the rod.
    pub cloth_points: u64,
    /// Cloth points it shows lying on the table around the rod's footprint.
    pub table_points: u64,
    /// How long the check has said "hanging" without a break, up to this frame (zero when it
    /// does not).
    pub held: std::time::Duration,
}

/// How a motion command is executed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MoveKind {
    /// Joint-space move to the last waypoint (URScript `movej`).
    Joint,
    /// Straight tool line to the last waypoint (URScript `movel`).
    Linear,
}

/// A checked motion: the driver executes it, the waypoints are what was checked.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionCommand {
    /// Increasing command number, echoed in [`RobotState::command_id`].
    pub id: u64,
    /// Joint or linear.
    pub kind: MoveKind,
    /// Joint waypoints at equal time steps, from the current joints to the target.
    pub waypoints: Vec<Joints>,
    /// Seconds for the whole path.
    pub duration: f64,
    /// The flange pose of the last waypoint.
    pub flange: Isometry3<f64>,
}

/// A gripper command.
#[derive(Debug, Clone, PartialEq)]
pub struct GripperCommand {
    /// Increasing command number, echoed in [`GripperState::command_id`].
    pub id: u64,
    /// Target opening, metres (0 closes until the fingers stall on the garment).
    pub width: f64,
    /// Force limit, newtons.
    pub force: f64,
}

/// What the executive sends out.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Move the arm.
    Motion(MotionCommand),
    /// Move the fingers.
    Gripper(GripperCommand),
    /// Stop the arm now (a halted tree, a stopped dataflow).
    Stop,
}

/// Inputs in, commands out.
pub struct Cell {
    /// Settings, arm model and envelope.
    pub config: ExecutiveConfig,
    robot: Option<RobotState>,
    gripper: Option<GripperState>,
    perception: Option<Perception>,
    perception_count: u64,
    /// The latest hang check and the tick time it arrived at.
    hang: Option<(HangState, std::time::Duration)>,
    /// Set when a leaf has ended the whole task (see [`Cell::end_task`]).
    ended: Option<String>,
    outbox: Vec<Command>,
    sent: u64,
}

impl Cell {
    /// A cell with no inputs yet.
    pub fn new(config: ExecutiveConfig) -> Self {
        Self {
            config,
            robot: None,
            gripper: None,
            perception: None,
            perception_count: 0,
            hang: None,
            ended: None,
            outbox: Vec::new(),
            sent: 0,
        }
    }

    /// The arm model.
    pub fn model(&self) -> &UrModel {
        &self.config.model
    }

    /// Takes in a robot state.
    pub fn set_robot(&mut self, state: RobotState) {
        self.robot = Some(state);
    }

    /// Takes in a gripper state.
    pub fn set_gripper(&mut self, state: GripperState) {
        self.gripper = Some(state);
    }

    /// Takes in a perception result.
    pub fn add_perception(&mut self, p: Perception) {
        self.perception = Some(p);
        self.perception_count += 1;
    }

    /// Forgets the latest perception result (the region profile changed): a leaf waiting for a
    /// grasp waits for the next one.
    pub fn forget_perception(&mut self) {
        self.perception = None;
    }

    /// Takes in a hang check that arrived at tick time `at`.
    pub fn set_hang(&mut self, state: HangState, at: std::time::Duration) {
        self.hang = Some((state, at));
    }

    /// The latest hang check and when it arrived.
    pub fn hang(&self) -> Option<(HangState, std::time::Duration)> {
        self.hang
    }

    /// Ends the whole task with `reason`, whatever retries enclose the leaf that calls it: the
    /// executive halts the tree after this tick and reports `failed`, and no command is queued
    /// from now on.
    pub fn end_task(&mut self, reason: impl Into<String>) {
        self.ended.get_or_insert(reason.into());
    }

    /// Why the task was ended, if a leaf ended it.
    pub fn ended(&self) -> Option<&str> {
        self.ended.as_deref()
    }

    /// The latest robot state.
    pub fn robot(&self) -> Option<&RobotState> {
        self.robot.as_ref()
    }

    /// The latest gripper state.
    pub fn gripper(&self) -> Option<&GripperState> {
        self.gripper.as_ref()
    }

    /// The latest perception result and how many have arrived (to tell a fresh one).
    pub fn perception(&self) -> (Option<&Perception>, u64) {
        (self.perception.as_ref(), self.perception_count)
    }

    /// The commands queued since the last call, in order.
    pub fn take_commands(&mut self) -> Vec<Command> {
        std::mem::take(&mut self.outbox)
    }

    /// The flange pose for fingertips at `tool`.
    pub fn flange_for(&self, tool: &Isometry3<f64>) -> Isometry3<f64> {
        tool * Translation3::new(0.0, 0.0, -self.config.envelope.tool_length)
    }

    /// Queues a motion after checking it: it must start at the arm's measured joints and stay
    /// inside the envelope (every waypoint, every segment's speed). Returns its id.
    pub fn send_motion(
        &mut self,
        kind: MoveKind,
        waypoints: Vec<Joints>,
        duration: f64,
    ) -> Result<u64, CommandRefusal> {
        if let Some(reason) = &self.ended {
            return Err(CommandRefusal::Ended(reason.clone()));
        }
        let robot = self.robot.as_ref().ok_or(CommandRefusal::NoRobotState)?;
        if let Some(fault) = &robot.fault {
            return Err(CommandRefusal::RobotFault(fault.clone()));
        }
        let (first, last) = match (waypoints.first(), waypoints.last()) {
            (Some(f), Some(l)) => (*f, *l),
            _ => return Err(CommandRefusal::EmptyPath),
        };
        let off = garmentflow_motion::ur::max_step(&first, &robot.joints);
        if off > self.config.joint_tolerance {
            return Err(CommandRefusal::StartsAway(off));
        }
        self.config.envelope.check_path(&self.config.model, &waypoints, duration).map_err(CommandRefusal::Envelope)?;
        self.sent += 1;
        let flange = self.config.model.forward(&last);
        self.outbox.push(Command::Motion(MotionCommand { id: self.sent, kind, waypoints, duration, flange }));
        Ok(self.sent)
    }

    /// Queues a gripper command (width within `[0, open_width]`, force positive).
    pub fn send_gripper(&mut self, width: f64, force: f64) -> Result<u64, CommandRefusal> {
        if let Some(reason) = &self.ended {
            return Err(CommandRefusal::Ended(reason.clone()));
        }
        let open_width = self.config.open_width;
        if !((0.0..=open_width).contains(&width) && force.is_finite() && force > 0.0) {
            return Err(CommandRefusal::Gripper { width, force, open_width });
        }
        self.sent += 1;
        self.outbox.push(Command::Gripper(GripperCommand { id: self.sent, width, force }));
        Ok(self.sent)
    }

    /// Continues the command numbering after the ids the devices report, so that ids of a
    /// previous run still held by the controller or the firmware never pass for this run's.
    pub fn continue_command_ids(&mut self) {
        let seen = [self.robot.as_ref().map(|r| r.command_id), self.gripper.as_ref().map(|g| g.command_id)];
        self.sent = seen.into_iter().flatten().fold(self.sent, u64::max);
    }

    /// Whether a stop of the arm is queued and not yet taken.
    pub fn stop_queued(&self) -> bool {
        self.outbox.contains(&Command::Stop)
    }

    /// Queues a stop of the arm.
    pub fn stop_arm(&mut self) {
        self.outbox.push(Command::Stop);
    }
}
