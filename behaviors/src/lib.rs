//! A behaviour-tree engine that reads trees in the BehaviorTree.CPP v4 XML format.
//!
//! - [`Registry`] holds the leaf nodes an application provides (actions and conditions), with
//!   their typed ports; the built-in control and decorator nodes are always there.
//! - [`Tree::load`] reads an XML file against a registry and rejects, with file and line, unknown
//!   nodes or ports, malformed attributes and blackboard entries used with two types.
//! - [`Tree::tick`] ticks the root once; [`Tree::halt`] stops whatever is running.
//!
//! Semantics follow BehaviorTree.CPP 4.x: `Sequence`, `ReactiveSequence`, `Fallback`,
//! `ReactiveFallback`, `Parallel`, `RetryUntilSuccessful`, `Repeat`, `Timeout`, `Inverter`,
//! `ForceSuccess`, `ForceFailure`, `SubTree` (with port remapping and `_autoremap`), and the leaves
//! `AlwaysSuccess`, `AlwaysFailure`, `Sleep`, `SetBlackboard`. Time is whatever the caller passes to
//! `tick`, so runs are deterministic and tests need no sleeping.

mod blackboard;
mod builtin;
mod log;
mod model;
mod ports;
mod registry;
mod tree;
mod xml;

pub use blackboard::Blackboard;
pub use model::nodes_model_xml;
pub use ports::{Direction, PortError, PortSpec, PortValue};
pub use registry::{Ctx, Leaf, LeafKind, Registry};
pub use tree::{Failure, NodeStatus, OutlineNode, Snapshot, Status, Transition, Tree};
pub use xml::{MAX_DEPTH, MAX_FILE_BYTES, MAX_NODES};
