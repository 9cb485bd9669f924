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
    /// Held by an operator: the tree is not ticked and the arm stands still (`resume` goes on).
    Paused,
    /// Halted from outside (the dataflow stopped, or an operator's `stop`).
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
            Phase::Paused => "paused",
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

/// One status as the executive logs it and `garmentflow cell` prints it:
/// `phase [active, ...] attempt n; last failure: Node: reason` (`last_failure` as `Node: reason`).
pub fn status_line(
    phase: &str,
    active: &[String],
    attempt: impl std::fmt::Display,
    last_failure: Option<&str>,
) -> String {
    let failure = last_failure.map(|f| format!("; last failure: {f}")).unwrap_or_default();
    format!("{phase} [{}] attempt {attempt}{failure}", active.join(", "))
}

/// The tree and the world it acts on.
pub struct Executive {
    tree: Tree<Cell>,
    /// Inputs and the command outbox.
    pub cell: Cell,
    phase: Phase,
    /// When the current pause began (caller's clock).
    paused_at: Option<Duration>,
    /// Time spent paused so far: the tree's clock is the caller's less this, so that no timeout,
    /// sleep or settling wait runs on while the cell is held.
    paused_for: Duration,
    /// An operator's retry waits for the next tick (a pause now would lose it).
    retry_pending: bool,
}

/// Why an operator's request was not carried out (nothing was changed).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct NotNow(pub String);

impl NotNow {
    fn phase(request: &str, phase: Phase) -> Self {
        NotNow(format!("cannot {request} a task that is {}", phase.as_str()))
    }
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
        Ok(Self {
            tree,
            cell: Cell::new(config),
            phase: Phase::Waiting,
            paused_at: None,
            paused_for: Duration::ZERO,
            retry_pending: false,
        })
    }

    /// Whether the task may start: the arm reports a state without a fault, and the gripper a
    /// state.
    pub fn cell_ready(&self) -> bool {
        matches!(self.cell.robot(), Some(r) if r.fault.is_none())
            && self.cell.gripper().is_some_and(|g| g.fault.is_none())
    }

    /// The tree's clock at the caller's `now`: paused time left out.
    pub fn tree_time(&self, now: Duration) -> Duration {
        let paused = self.paused_for + self.paused_at.map_or(Duration::ZERO, |at| now.saturating_sub(at));
        now.saturating_sub(paused)
    }

    /// Takes in a hang check that arrived at the caller's `now`.
    pub fn set_hang(&mut self, state: crate::cell::HangState, now: Duration) {
        let at = self.tree_time(now);
        self.cell.set_hang(state, at);
    }

    /// One tick at `now`. The task waits until the cell is ready, then runs; a finished task is
    /// not restarted, and a paused one is not ticked.
    pub fn tick(&mut self, now: Duration) -> Phase {
        if self.phase == Phase::Paused {
            return self.phase;
        }
        self.retry_pending = false;
        let now = self.tree_time(now);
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

    /// An operator's pause: the running leaves are halted (a motion under way queues a stop)
    /// and the arm is stopped where it is; a gripper move under way goes on. Nothing is ticked
    /// until [`Executive::resume`].
    pub fn pause(&mut self, now: Duration) -> Result<(), NotNow> {
        if self.phase != Phase::Running {
            return Err(NotNow::phase("pause", self.phase));
        }
        if self.retry_pending {
            return Err(NotNow("cannot pause before the retry asked for has started".into()));
        }
        let tree_now = self.tree_time(now);
        self.tree.restart_running_leaves(&mut self.cell, tree_now);
        if !self.cell.stop_queued() {
            self.cell.stop_arm();
        }
        self.paused_at = Some(now);
        self.phase = Phase::Paused;
        Ok(())
    }

    /// Goes on after a pause: the leaves that were running start again at the next tick, each
    /// from the cell as it is then (a motion is planned anew from the measured joints). The last
    /// hang check is aged by the pause, so that only a reading taken since counts as fresh.
    pub fn resume(&mut self, now: Duration) -> Result<(), NotNow> {
        let (Phase::Paused, Some(at)) = (self.phase, self.paused_at) else {
            return Err(NotNow::phase("resume", self.phase));
        };
        let paused = now.saturating_sub(at);
        if let Some((state, seen)) = self.cell.hang() {
            self.cell.set_hang(state, seen.saturating_sub(paused));
        }
        self.paused_at = None;
        self.paused_for += paused;
        self.phase = Phase::Running;
        Ok(())
    }

    /// An operator's retry: what runs fails at the next tick with `reason`, and the tree does
    /// what it does with a failure there (the enclosing retry starts its next attempt, after
    /// the tree's own recovery). Refused while paused (resume first: the paused leaves have
    /// been halted, there is nothing running to fail) and outside every retry (the failure
    /// would end the task).
    pub fn retry(&mut self, reason: &str) -> Result<(), NotNow> {
        if self.phase != Phase::Running {
            return Err(NotNow::phase("retry", self.phase));
        }
        if self.tree.snapshot().attempts.is_empty() {
            return Err(NotNow("no attempt is under way to retry (the task is starting)".into()));
        }
        self.tree.interrupt(reason);
        self.retry_pending = true;
        Ok(())
    }

    /// Halts the tree (running motions are stopped) and the task.
    pub fn halt(&mut self, now: Duration) {
        let tree_now = self.tree_time(now);
        if let Some(at) = self.paused_at.take() {
            self.paused_for += now.saturating_sub(at);
        }
        let now = tree_now;
        self.tree.halt(&mut self.cell, now);
        // A halted motion leaf has already queued a stop; whatever else was running (a gripper
        // move, a wait for perception), the arm is stopped all the same.
        if !self.cell.stop_queued() {
            self.cell.stop_arm();
        }
        if matches!(self.phase, Phase::Waiting | Phase::Running | Phase::Paused) {
            self.phase = Phase::Halted;
        }
    }

    /// Records the tree's status changes from now on ([`Executive::take_transitions`]).
    pub fn record_transitions(&mut self) {
        self.tree.record_transitions();
    }

    /// The tree's status changes since the last call, in order (for a tree log).
    pub fn take_transitions(&mut self) -> Vec<garmentflow_behaviors::Transition> {
        self.tree.take_transitions()
    }

    /// The tree as BT.CPP's loggers store it (node UIDs, subtree paths, the node models) and
    /// each node's UID and full path: what a tree log's header holds.
    pub fn tree_log_header(&self) -> (String, Vec<(u16, String)>) {
        (self.tree.metadata_xml(&garmentflow_behaviors::nodes_model_xml(&registry())), self.tree.node_paths())
    }

    /// The UIDs of the tree's running leaves ([`garmentflow_behaviors::Tree::running_leaf_uids`]).
    pub fn running_uids(&self) -> Vec<u16> {
        self.tree.running_leaf_uids()
    }

    /// The tree's outline ([`garmentflow_behaviors::Tree::outline`]).
    pub fn outline(&self) -> Vec<garmentflow_behaviors::OutlineNode> {
        self.tree.outline()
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
