//! The executive: the configured tree over a [`Cell`], ticked by the caller at the configured
//! rate, with its status for logs and visualisation.

use std::time::Duration;

use garmentflow_behaviors::{Failure, Status, Tree};
use garmentflow_types::InputError;

use crate::cell::{Cell, Target};
use crate::config::ExecutiveConfig;
use crate::leaves::registry;

/// Where the task stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Not started: waiting for the arm and the gripper to report a healthy state.
    Waiting,
    /// The tree is running.
    Running,
    /// The garment hangs.
    Succeeded,
    /// The tree failed (see the last failure).
    Failed,
    /// Halted from outside (the dataflow stopped).
    Halted,
}

impl Phase {
    /// Lower-case name for messages.
    pub fn as_str(self) -> &'static str {
        match self {
            Phase::Waiting => "waiting",
            Phase::Running => "running",
            Phase::Succeeded => "succeeded",
            Phase::Failed => "failed",
            Phase::Halted => "halted",
        }
    }
}

/// Published every tick.
#[derive(Debug, Clone, PartialEq)]
pub struct ExecutiveStatus {
    /// The task's phase.
    pub phase: Phase,
    /// Running leaves ("the active node").
    pub active: Vec<String>,
    /// The attempt under way of the innermost running retry (grasp attempts inside a whole-task
    /// attempt; 0 outside every retry).
    pub attempt: u64,
    /// The last failure any node reported.
    pub last_failure: Option<Failure>,
}

/// The tree and the world it acts on.
pub struct Executive {
    tree: Tree<Cell>,
    /// Inputs and the command outbox.
    pub cell: Cell,
    phase: Phase,
}

impl Executive {
    /// Loads the configured tree and puts the configuration on its blackboard.
    pub fn new(config: ExecutiveConfig) -> Result<Self, InputError> {
        let mut tree = Tree::load(&config.tree, &registry())?;
        let board = tree.blackboard();
        board.set("home", config.home.to_vec());
        board.set("waypoint", Target(config.waypoint));
        board.set("hook", Target(config.hook));
        board.set("attempts", config.attempts);
        board.set("task_attempts", config.task_attempts);
        board.set("hang_settle_ms", config.hang_settle_ms);
        board.set("hang_held_ms", config.hang_held_ms);
        board.set("hang_max_age_ms", config.hang_max_age_ms);
        board.set("max_misses", config.max_misses);
        board.set("perception_timeout_ms", config.perception_timeout_ms);
        board.set("motion_timeout_ms", config.motion_timeout_ms);
        for (key, v) in [
            ("pre_grasp_offset", config.pre_grasp_offset),
            ("insert_depth", config.insert_depth),
            ("lift_height", config.lift_height),
            ("hook_clearance", config.hook_clearance),
            ("joint_speed", config.joint_speed),
            ("insert_speed", config.insert_speed),
            ("carry_speed", config.carry_speed),
            ("open_width", config.open_width),
            ("grip_force", config.grip_force),
            ("held_min_width", config.held_min_width),
            ("carry_min_width", config.carry_min_width),
            ("slip_radius", config.slip_radius),
        ] {
            board.set(key, v);
        }
        Ok(Self { tree, cell: Cell::new(config), phase: Phase::Waiting })
    }

    /// Whether the task may start: the arm reports a state without a fault, and the gripper a
    /// state.
    pub fn cell_ready(&self) -> bool {
        matches!(self.cell.robot(), Some(r) if r.fault.is_none())
            && self.cell.gripper().is_some_and(|g| g.fault.is_none())
    }

    /// One tick at `now`. The task waits until the cell is ready, then runs; a finished task is
    /// not restarted.
    pub fn tick(&mut self, now: Duration) -> Phase {
        if self.phase == Phase::Waiting {
            if !self.cell_ready() {
                return self.phase;
            }
            self.cell.continue_command_ids();
        }
        if matches!(self.phase, Phase::Waiting | Phase::Running) {
            self.phase = match self.tree.tick(&mut self.cell, now) {
                Status::Running => Phase::Running,
                Status::Success => Phase::Succeeded,
                Status::Failure => Phase::Failed,
            };
            if self.phase == Phase::Running && self.cell.ended().is_some() {
                // A leaf ended the task inside a retry that went on to its next attempt: stop
                // what that attempt started (the cell queued no command after the end).
                self.tree.halt(&mut self.cell, now);
                self.phase = Phase::Failed;
            }
        }
        self.phase
    }

    /// Halts the tree (running motions are stopped) and the task.
    pub fn halt(&mut self, now: Duration) {
        self.tree.halt(&mut self.cell, now);
        // A halted motion leaf has already queued a stop; whatever else was running (a gripper
        // move, a wait for perception), the arm is stopped all the same.
        if !self.cell.stop_queued() {
            self.cell.stop_arm();
        }
        if matches!(self.phase, Phase::Waiting | Phase::Running) {
            self.phase = Phase::Halted;
        }
    }

    /// The task's status.
    pub fn status(&self) -> ExecutiveStatus {
        let snap = self.tree.snapshot();
        ExecutiveStatus {
            phase: self.phase,
            active: snap.running,
            attempt: snap.attempts.last().map_or(0, |a| a.attempt),
            last_failure: snap.last_failure,
        }
    }
}
