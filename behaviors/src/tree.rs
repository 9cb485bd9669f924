//! A loaded tree: the node arena, ticking and halting with BT.CPP 4.x semantics.

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Duration;

use crate::blackboard::Blackboard;
use crate::builtin::Control;
use crate::ports::{Binding, PortValue};
use crate::registry::{Ctx, Leaf};

/// What a tick returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Done, and it worked.
    Success,
    /// Done, and it did not.
    Failure,
    /// Not done: tick again.
    Running,
}

/// The last failure a node reported, for status messages.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    /// Instance name of the node.
    pub node: String,
    /// Why.
    pub reason: String,
    /// Tick time.
    pub at: Duration,
}

/// Progress of one `RetryUntilSuccessful`.
#[derive(Debug, Clone, PartialEq)]
pub struct Attempt {
    /// Instance name.
    pub node: String,
    /// The attempt under way, 1-based.
    pub attempt: u64,
}

/// One node of [`Tree::outline`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutlineNode {
    /// Its UID (BT.CPP's numbering, as in [`Transition::uid`]).
    pub uid: u16,
    /// How far below the root (0).
    pub depth: usize,
    /// Its type: a built-in control's or a registered leaf's ID.
    pub id: String,
    /// Its `name` attribute (the ID when it has none).
    pub name: String,
}

/// Where the tree is, after a tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Running leaves, in tree order (the "active node").
    pub running: Vec<String>,
    /// Every retry decorator that is running, with its attempt.
    pub attempts: Vec<Attempt>,
    /// The last failure reported since the tree was loaded.
    pub last_failure: Option<Failure>,
}

/// A node's status between ticks, as BehaviorTree.CPP's loggers record it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeStatus {
    /// Not started, or reset after it ended.
    Idle,
    /// Started and not yet ended.
    Running,
    /// Ended with success.
    Success,
    /// Ended with failure.
    Failure,
}

impl NodeStatus {
    /// BT.CPP's number for it (`NodeStatus` in `basic_types.h`: IDLE 0, RUNNING 1, SUCCESS 2,
    /// FAILURE 3; 4, SKIPPED, never occurs here).
    pub fn code(self) -> u8 {
        match self {
            NodeStatus::Idle => 0,
            NodeStatus::Running => 1,
            NodeStatus::Success => 2,
            NodeStatus::Failure => 3,
        }
    }
}

/// One node's change of status, as BT.CPP's loggers record it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Transition {
    /// The node's UID: BT.CPP's numbering, from 1 in depth-first order of the expanded tree.
    pub uid: u16,
    /// The status before.
    pub from: NodeStatus,
    /// The status after.
    pub to: NodeStatus,
}

impl From<Status> for NodeStatus {
    fn from(s: Status) -> Self {
        match s {
            Status::Success => NodeStatus::Success,
            Status::Failure => NodeStatus::Failure,
            Status::Running => NodeStatus::Running,
        }
    }
}

/// Per-node state of a built-in control.
#[derive(Default)]
pub(crate) struct Progress {
    /// Next child (sequences, fallbacks).
    index: usize,
    /// Attempts or cycles done (retry, repeat); successes (parallel).
    count: u64,
    /// Failures (parallel).
    failures: u64,
    /// Children finished (parallel).
    done: Vec<bool>,
    /// When the timeout started.
    started: Option<Duration>,
}

pub(crate) enum Behaviour<W> {
    Control(Control, Progress),
    SubTree,
    Leaf(Box<dyn Leaf<W>>),
}

pub(crate) struct Slot<W> {
    pub id: String,
    pub name: String,
    /// The element's other attributes as written (`ID` first for a SubTree, whose `id` is
    /// `SubTree`), for writing the tree back out.
    pub attrs: Vec<(String, String)>,
    pub children: Vec<usize>,
    pub status: NodeStatus,
    pub ports: HashMap<&'static str, Binding>,
    pub scope: usize,
    pub behaviour: Behaviour<W>,
}

/// A tree ready to tick against a world `W`.
pub struct Tree<W> {
    pub(crate) slots: Vec<Slot<W>>,
    pub(crate) board: Blackboard,
    pub(crate) root: usize,
    pub(crate) failure: Option<Failure>,
    pub(crate) file: PathBuf,
    /// Set by [`Tree::interrupt`]: the reason the running leaves fail at the next tick.
    pub(crate) interrupt: Option<String>,
    /// An error at tick (a control's port missing or unparsable, impossible thresholds): where
    /// BT.CPP throws, the tree stops — every node fails from then on and the tree is halted.
    pub(crate) fault: Option<Failure>,
    /// Every status change since the last [`Tree::take_transitions`], when recorded.
    pub(crate) transitions: Option<Vec<Transition>>,
    /// The main tree's ID.
    pub(crate) main: String,
}

impl<W> Tree<W> {
    /// The file the tree came from.
    pub fn file(&self) -> &std::path::Path {
        &self.file
    }

    /// The main tree's blackboard (set inputs such as configured poses before ticking).
    pub fn blackboard(&mut self) -> &mut Blackboard {
        &mut self.board
    }

    /// Ticks the root once at time `now`.
    pub fn tick(&mut self, world: &mut W, now: Duration) -> Status {
        let status = self.tick_node(self.root, world, now);
        self.interrupt = None;
        if self.fault.is_some() {
            self.halt(world, now);
            return Status::Failure;
        }
        status
    }

    /// The error that stopped the tree, if one did (see [`Tree::tick`]): it is not a failure
    /// a retry may recover from, since the tree itself is wrong at that node.
    pub fn fault(&self) -> Option<&Failure> {
        self.fault.as_ref()
    }

    /// Halts every running node (the tree can be ticked again afterwards, from the start; after
    /// an error at tick, [`Tree::fault`], every tick fails at once).
    pub fn halt(&mut self, world: &mut W, now: Duration) {
        self.halt_node(self.root, world, now);
    }

    /// Halts the running leaves only: each stops what it started and starts afresh at the next
    /// tick, from the world as it then is, while every control keeps its place (the sequence its
    /// child, the retry its attempt, the timeout its start). What an operator's pause needs: the
    /// arm stops, and on resume the motion under way is planned again from the measured joints
    /// instead of the stale one being carried on.
    pub fn restart_running_leaves(&mut self, world: &mut W, now: Duration) {
        let running: Vec<usize> = (0..self.slots.len())
            .filter(|&i| {
                matches!(self.slots[i].behaviour, Behaviour::Leaf(_)) && self.slots[i].status == NodeStatus::Running
            })
            .collect();
        for i in running {
            self.halt_node(i, world, now);
        }
    }

    /// Makes every leaf still running at the next tick fail with `reason` (halted first, as a
    /// reactive parent would halt it): the tree then does what it does with that failure, e.g.
    /// the enclosing retry starts its next attempt. Leaves that start during that tick run
    /// normally. An operator's "retry".
    pub fn interrupt(&mut self, reason: impl Into<String>) {
        self.interrupt = Some(reason.into());
    }

    /// True while the root is running.
    pub fn is_running(&self) -> bool {
        self.slots[self.root].status == NodeStatus::Running
    }

    /// The running leaves, retry attempts and last failure.
    pub fn snapshot(&self) -> Snapshot {
        let mut running = Vec::new();
        let mut attempts = Vec::new();
        self.walk(self.root, &mut |s| {
            if s.status != NodeStatus::Running {
                return false;
            }
            match &s.behaviour {
                Behaviour::Leaf(_) => running.push(s.name.clone()),
                Behaviour::Control(Control::Retry, p) => {
                    attempts.push(Attempt { node: s.name.clone(), attempt: p.count + 1 })
                }
                _ => {}
            }
            true
        });
        Snapshot { running, attempts, last_failure: self.failure.clone() }
    }

    /// Visits nodes depth-first; `visit` returns whether to descend.
    fn walk(&self, i: usize, visit: &mut impl FnMut(&Slot<W>) -> bool) {
        if visit(&self.slots[i]) {
            for &c in &self.slots[i].children {
                self.walk(c, visit);
            }
        }
    }

    /// Every node, depth-first in tree order, with its depth below the root (0), its type
    /// (`Sequence`, `MoveTo`, …) and its name: the tree as a monitor or a log draws it.
    pub fn outline(&self) -> Vec<OutlineNode> {
        let mut out = Vec::new();
        self.outline_from(self.root, 0, &mut out);
        out
    }

    fn outline_from(&self, i: usize, depth: usize, out: &mut Vec<OutlineNode>) {
        let slot = &self.slots[i];
        out.push(OutlineNode { uid: crate::log::uid_of(i), depth, id: slot.id.clone(), name: slot.name.clone() });
        for &c in &slot.children {
            self.outline_from(c, depth + 1, out);
        }
    }

    /// The UIDs of the running leaves, in tree order (names can repeat: a subtree included
    /// twice, unnamed nodes of one type).
    pub fn running_leaf_uids(&self) -> Vec<u16> {
        (0..self.slots.len())
            .filter(|&i| {
                matches!(self.slots[i].behaviour, Behaviour::Leaf(_)) && self.slots[i].status == NodeStatus::Running
            })
            .map(crate::log::uid_of)
            .collect()
    }

    /// Records every status change from now on, for [`Tree::take_transitions`] (a tree logger).
    pub fn record_transitions(&mut self) {
        self.transitions.get_or_insert_with(Vec::new);
    }

    /// The status changes since the last call, in the order they happened (none unless
    /// [`Tree::record_transitions`] was called).
    pub fn take_transitions(&mut self) -> Vec<Transition> {
        self.transitions.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// Sets node `i`'s status, recording the change.
    fn set_status(&mut self, i: usize, to: NodeStatus) {
        let from = self.slots[i].status;
        if from == to {
            return;
        }
        self.slots[i].status = to;
        if let Some(log) = &mut self.transitions {
            log.push(Transition { uid: crate::log::uid_of(i), from, to });
        }
    }

    /// The IDs of every node instance, in tree order (for tests and tools).
    pub fn node_ids(&self) -> Vec<String> {
        let mut out = Vec::new();
        self.walk(self.root, &mut |s| {
            out.push(s.id.clone());
            true
        });
        out
    }

    fn record_failure(&mut self, i: usize, reason: String, now: Duration) -> Status {
        self.failure = Some(Failure { node: self.slots[i].name.clone(), reason, at: now });
        Status::Failure
    }

    /// An error at tick: recorded as the last failure and as the tree's fault.
    fn tick_error(&mut self, i: usize, reason: String, now: Duration) -> Status {
        self.record_failure(i, reason, now);
        self.fault = self.failure.clone();
        Status::Failure
    }

    /// Reads a control's own input port (literal or `{key}`).
    fn control_input<T: PortValue>(&self, i: usize, port: &str) -> Result<T, String> {
        let slot = &self.slots[i];
        match slot.ports.get(port) {
            Some(Binding::Literal(v)) => {
                v.downcast_ref::<T>().cloned().ok_or_else(|| format!("port `{port}`: bad type"))
            }
            Some(Binding::Key(key)) => match self.board.get_in::<T>(slot.scope, key) {
                Ok(Some(v)) => Ok(v),
                Ok(None) => Err(format!("port `{port}`: blackboard entry `{key}` is not set")),
                Err(e) => Err(format!("port `{port}`: {e}")),
            },
            None => Err(format!("port `{port}` is missing")),
        }
    }

    pub(crate) fn tick_node(&mut self, i: usize, world: &mut W, now: Duration) -> Status {
        if self.fault.is_some() {
            return Status::Failure; // unwinding after an error at tick: no node runs
        }
        // A control (or subtree) is running from the moment it is ticked, before its children,
        // as BT.CPP's controls set themselves RUNNING: its loggers see the parent start first.
        if !matches!(self.slots[i].behaviour, Behaviour::Leaf(_)) && self.slots[i].status == NodeStatus::Idle {
            self.set_status(i, NodeStatus::Running);
        }
        let status = match &self.slots[i].behaviour {
            Behaviour::Leaf(_) => self.tick_leaf(i, world, now),
            Behaviour::SubTree => {
                let child = self.slots[i].children[0];
                let s = self.tick_node(child, world, now);
                if s != Status::Running {
                    self.halt_node(child, world, now);
                }
                s
            }
            Behaviour::Control(kind, _) => {
                let kind = *kind;
                self.tick_control(kind, i, world, now)
            }
        };
        self.set_status(i, status.into());
        status
    }

    fn tick_leaf(&mut self, i: usize, world: &mut W, now: Duration) -> Status {
        if self.slots[i].status == NodeStatus::Running {
            if let Some(reason) = self.interrupt.clone() {
                self.halt_node(i, world, now);
                return self.record_failure(i, reason, now);
            }
        }
        let Tree { slots, board, failure, .. } = self;
        let slot = &mut slots[i];
        let starting = slot.status != NodeStatus::Running;
        let Behaviour::Leaf(leaf) = &mut slot.behaviour else { unreachable!("tick_leaf on a non-leaf") };
        let mut ctx =
            Ctx { world, now, starting, name: &slot.name, ports: &slot.ports, board, scope: slot.scope, failure };
        leaf.tick(&mut ctx)
    }

    fn progress(&mut self, i: usize) -> &mut Progress {
        match &mut self.slots[i].behaviour {
            Behaviour::Control(_, p) => p,
            _ => unreachable!("progress of a non-control"),
        }
    }

    /// Halts (resets) every child of `i`.
    fn reset_children(&mut self, i: usize, world: &mut W, now: Duration) {
        for k in 0..self.slots[i].children.len() {
            let c = self.slots[i].children[k];
            self.halt_node(c, world, now);
        }
    }

    /// Halts all children of `i` but child number `keep`.
    fn halt_others(&mut self, i: usize, keep: usize, world: &mut W, now: Duration) {
        for k in 0..self.slots[i].children.len() {
            if k != keep {
                let c = self.slots[i].children[k];
                self.halt_node(c, world, now);
            }
        }
    }

    pub(crate) fn halt_node(&mut self, i: usize, world: &mut W, now: Duration) {
        if self.slots[i].status == NodeStatus::Idle {
            return;
        }
        let was_running = self.slots[i].status == NodeStatus::Running;
        match &self.slots[i].behaviour {
            Behaviour::Leaf(_) if was_running => {
                let Tree { slots, board, failure, .. } = self;
                let slot = &mut slots[i];
                let Behaviour::Leaf(leaf) = &mut slot.behaviour else { unreachable!() };
                let mut ctx = Ctx {
                    world,
                    now,
                    starting: false,
                    name: &slot.name,
                    ports: &slot.ports,
                    board,
                    scope: slot.scope,
                    failure,
                };
                leaf.halt(&mut ctx);
            }
            Behaviour::Leaf(_) => {}
            Behaviour::SubTree => self.reset_children(i, world, now),
            Behaviour::Control(..) => {
                self.reset_children(i, world, now);
                *self.progress(i) = Progress::default();
            }
        }
        self.set_status(i, NodeStatus::Idle);
    }

    fn child(&self, i: usize, k: usize) -> usize {
        self.slots[i].children[k]
    }

    fn tick_control(&mut self, kind: Control, i: usize, world: &mut W, now: Duration) -> Status {
        match kind {
            Control::Sequence => self.sequence(i, world, now, Status::Success),
            Control::Fallback => self.sequence(i, world, now, Status::Failure),
            Control::ReactiveSequence => self.reactive(i, world, now, Status::Success),
            Control::ReactiveFallback => self.reactive(i, world, now, Status::Failure),
            Control::Parallel => self.parallel(i, world, now),
            Control::Retry => self.repeat(i, world, now, "num_attempts", Status::Failure),
            Control::Repeat => self.repeat(i, world, now, "num_cycles", Status::Success),
            Control::Timeout => self.timeout(i, world, now),
            Control::Inverter | Control::ForceSuccess | Control::ForceFailure => {
                let c = self.child(i, 0);
                let s = self.tick_node(c, world, now);
                if s == Status::Running {
                    return s;
                }
                self.halt_node(c, world, now);
                match (kind, s) {
                    (Control::Inverter, Status::Success) => Status::Failure,
                    (Control::Inverter, _) | (Control::ForceSuccess, _) => Status::Success,
                    _ => Status::Failure,
                }
            }
        }
    }

    /// Sequence (`go_on` = Success) and Fallback (`go_on` = Failure): children in order, resuming
    /// at the running one; the first child that does not return `go_on` ends the node.
    fn sequence(&mut self, i: usize, world: &mut W, now: Duration, go_on: Status) -> Status {
        let n = self.slots[i].children.len();
        let mut index = self.progress(i).index;
        while index < n {
            let c = self.child(i, index);
            match self.tick_node(c, world, now) {
                Status::Running => {
                    self.progress(i).index = index;
                    return Status::Running;
                }
                s if s == go_on => index += 1,
                s => {
                    self.reset_children(i, world, now);
                    self.progress(i).index = 0;
                    return s;
                }
            }
        }
        self.reset_children(i, world, now);
        self.progress(i).index = 0;
        go_on
    }

    /// ReactiveSequence / ReactiveFallback: every tick starts from the first child; a running child
    /// halts all the others.
    fn reactive(&mut self, i: usize, world: &mut W, now: Duration, go_on: Status) -> Status {
        let n = self.slots[i].children.len();
        for k in 0..n {
            let c = self.child(i, k);
            match self.tick_node(c, world, now) {
                Status::Running => {
                    self.halt_others(i, k, world, now);
                    return Status::Running;
                }
                s if s == go_on => {}
                s => {
                    self.reset_children(i, world, now);
                    return s;
                }
            }
        }
        self.reset_children(i, world, now);
        go_on
    }

    fn parallel(&mut self, i: usize, world: &mut W, now: Duration) -> Status {
        let n = self.slots[i].children.len() as i64;
        let threshold = |t: i64| if t < 0 { (n + t + 1).max(0) } else { t };
        let (success_need, failure_need) =
            match (self.control_input::<i64>(i, "success_count"), self.control_input::<i64>(i, "failure_count")) {
                (Ok(s), Ok(f)) => (threshold(s), threshold(f)),
                (Err(e), _) | (_, Err(e)) => return self.tick_error(i, e, now),
            };
        if success_need > n || failure_need > n {
            let reason = format!("thresholds {success_need}/{failure_need} exceed its {n} children");
            return self.tick_error(i, reason, now);
        }
        if self.progress(i).done.len() != n as usize {
            self.progress(i).done = vec![false; n as usize];
        }
        for k in 0..n as usize {
            if !self.progress(i).done[k] {
                let c = self.child(i, k);
                match self.tick_node(c, world, now) {
                    Status::Success => {
                        let p = self.progress(i);
                        p.done[k] = true;
                        p.count += 1;
                    }
                    Status::Failure => {
                        let p = self.progress(i);
                        p.done[k] = true;
                        p.failures += 1;
                    }
                    Status::Running => {}
                }
            }
            let (successes, failures) = (self.progress(i).count as i64, self.progress(i).failures as i64);
            let verdict = if successes >= success_need {
                Some(Status::Success)
            } else if n - failures < success_need || failures == failure_need {
                Some(Status::Failure)
            } else {
                None
            };
            if let Some(s) = verdict {
                self.reset_children(i, world, now);
                *self.progress(i) = Progress::default();
                return s;
            }
        }
        Status::Running
    }

    /// RetryUntilSuccessful (`stop_on` = Success: retry after failures) and Repeat (`stop_on` =
    /// Failure: repeat after successes). Both loop within one tick, as BT.CPP does; with `-1`
    /// (forever) they yield after each synchronous round so that a tick always returns.
    fn repeat(&mut self, i: usize, world: &mut W, now: Duration, port: &str, until: Status) -> Status {
        let max = match self.control_input::<i64>(i, port) {
            Ok(m) => m,
            Err(e) => return self.tick_error(i, e, now),
        };
        let c = self.child(i, 0);
        // `until` is the exhausted result: Failure for retry, Success for repeat.
        let stop_on = if until == Status::Failure { Status::Success } else { Status::Failure };
        while max == -1 || (self.progress(i).count as i64) < max {
            let was_running = self.slots[c].status == NodeStatus::Running;
            match self.tick_node(c, world, now) {
                Status::Running => return Status::Running,
                s if s == stop_on => {
                    self.progress(i).count = 0;
                    self.halt_node(c, world, now);
                    return s;
                }
                _ => {
                    self.progress(i).count += 1;
                    self.halt_node(c, world, now);
                    if max == -1 && !was_running {
                        return Status::Running;
                    }
                }
            }
        }
        self.progress(i).count = 0;
        until
    }

    fn timeout(&mut self, i: usize, world: &mut W, now: Duration) -> Status {
        let msec = match self.control_input::<u64>(i, "msec") {
            Ok(m) => m,
            Err(e) => return self.tick_error(i, e, now),
        };
        let started = *self.progress(i).started.get_or_insert(now);
        let c = self.child(i, 0);
        // `msec="0"` is no timeout at all, as in BT.CPP (it sets no timer then).
        if msec > 0 && now.saturating_sub(started) >= Duration::from_millis(msec) {
            self.halt_node(c, world, now);
            self.progress(i).started = None;
            return self.record_failure(i, format!("timed out after {msec} ms"), now);
        }
        let s = self.tick_node(c, world, now);
        if s != Status::Running {
            self.halt_node(c, world, now);
            self.progress(i).started = None;
        }
        s
    }
}
