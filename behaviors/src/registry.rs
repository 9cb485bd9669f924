//! Leaf nodes: the trait an application implements, the context a tick sees, and the registry
//! that maps XML IDs to leaf factories and their ports.

use std::collections::{BTreeMap, HashMap};
use std::fmt::Display;
use std::time::Duration;

use crate::blackboard::Blackboard;
use crate::ports::{Binding, Direction, PortError, PortSpec, PortValue};
use crate::tree::{Failure, Status};

/// An action or condition, ticked with the world `W` it acts on.
///
/// `tick` is called while the node is running or when it starts ([`Ctx::is_starting`] tells
/// which); it returns `Running` to be ticked again. `halt` is called when a running node is
/// interrupted (a reactive parent, a timeout, the tree being stopped) and must stop what it
/// started.
pub trait Leaf<W>: Send {
    /// One tick.
    fn tick(&mut self, ctx: &mut Ctx<'_, W>) -> Status;
    /// Interrupts a running node.
    fn halt(&mut self, _ctx: &mut Ctx<'_, W>) {}
}

/// What a leaf is, for TreeNodesModel (Groot2 draws the two differently).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LeafKind {
    /// Does something, may take several ticks.
    Action,
    /// Checks something, answers at once.
    Condition,
}

impl LeafKind {
    /// The element name in TreeNodesModel.
    pub fn tag(self) -> &'static str {
        match self {
            LeafKind::Action => "Action",
            LeafKind::Condition => "Condition",
        }
    }
}

/// The view of the tree a node has while ticking: its ports, the world, the time.
pub struct Ctx<'a, W> {
    /// The world the tree acts on.
    pub world: &'a mut W,
    /// The time of this tick (monotonic, from the caller).
    pub now: Duration,
    pub(crate) starting: bool,
    pub(crate) name: &'a str,
    pub(crate) ports: &'a HashMap<&'static str, Binding>,
    pub(crate) board: &'a mut Blackboard,
    pub(crate) scope: usize,
    pub(crate) failure: &'a mut Option<Failure>,
}

impl<W> Ctx<'_, W> {
    /// True on the tick that starts the node (it was not running before).
    pub fn is_starting(&self) -> bool {
        self.starting
    }

    /// The node's instance name (its `name` attribute, else its ID).
    pub fn name(&self) -> &str {
        self.name
    }

    /// Reads an input port.
    pub fn input<T: PortValue>(&self, port: &str) -> Result<T, PortError> {
        match self.ports.get(port) {
            None => Err(PortError::Undeclared(port.into())),
            Some(Binding::Literal(v)) => v.downcast_ref::<T>().cloned().ok_or_else(|| PortError::Type {
                port: port.into(),
                message: format!("declared with another type than {}", T::TYPE),
            }),
            Some(Binding::Key(key)) => match self.board.get_in::<T>(self.scope, key) {
                Ok(Some(v)) => Ok(v),
                Ok(None) => Err(PortError::Unset { port: port.into(), key: key.clone() }),
                Err(message) => Err(PortError::Type { port: port.into(), message }),
            },
        }
    }

    /// Writes an output port.
    pub fn output<T: PortValue>(&mut self, port: &str, value: T) -> Result<(), PortError> {
        match self.ports.get(port) {
            None => Err(PortError::Undeclared(port.into())),
            Some(Binding::Literal(_)) => Err(PortError::NotWritable(port.into())),
            Some(Binding::Key(key)) => {
                self.board.set_in(self.scope, key, value);
                Ok(())
            }
        }
    }

    /// Writes `text` to the entry `key` of this node's scope (SetBlackboard's way).
    pub(crate) fn write_entry_text(&mut self, key: &str, text: &str) {
        self.board.set_text(self.scope, key, text);
    }

    /// Records why this node fails (the tree keeps the last reason) and returns `Failure`.
    pub fn fail(&mut self, reason: impl Display) -> Status {
        *self.failure = Some(Failure { node: self.name.to_string(), reason: reason.to_string(), at: self.now });
        Status::Failure
    }
}

type Factory<W> = Box<dyn Fn() -> Box<dyn Leaf<W>> + Send + Sync>;

pub(crate) struct LeafEntry<W> {
    pub kind: LeafKind,
    pub ports: Vec<PortSpec>,
    pub factory: Factory<W>,
}

/// The leaves a tree may use, by XML ID. Built-in controls and decorators need no registration.
pub struct Registry<W> {
    pub(crate) leaves: BTreeMap<String, LeafEntry<W>>,
}

impl<W: 'static> Default for Registry<W> {
    fn default() -> Self {
        Self::new()
    }
}

impl<W: 'static> Registry<W> {
    /// A registry with the built-in leaves (`AlwaysSuccess`, `AlwaysFailure`, `Sleep`,
    /// `SetBlackboard`).
    pub fn new() -> Self {
        let mut r = Self { leaves: BTreeMap::new() };
        crate::builtin::register_leaves(&mut r);
        r
    }

    /// Registers a leaf under `id`; `make` builds a fresh instance for every use in a tree.
    /// Registering an ID twice replaces the first.
    pub fn register<F, L>(&mut self, id: &str, kind: LeafKind, ports: Vec<PortSpec>, make: F)
    where
        F: Fn() -> L + Send + Sync + 'static,
        L: Leaf<W> + 'static,
    {
        let factory: Factory<W> = Box::new(move || Box::new(make()));
        self.leaves.insert(id.to_string(), LeafEntry { kind, ports, factory });
    }

    /// The ports of a registered leaf.
    pub fn ports(&self, id: &str) -> Option<&[PortSpec]> {
        self.leaves.get(id).map(|e| e.ports.as_slice())
    }

    /// The registered leaf IDs with their kinds.
    pub fn leaves(&self) -> impl Iterator<Item = (&str, LeafKind, &[PortSpec])> {
        self.leaves.iter().map(|(id, e)| (id.as_str(), e.kind, e.ports.as_slice()))
    }
}

/// True for ports a node only writes.
pub(crate) fn is_output(spec: &PortSpec) -> bool {
    spec.direction == Direction::Output
}
