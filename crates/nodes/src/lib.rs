//! The dataflow nodes of the cell: thin dora-rs adapters around the operator cores.
//!
//! The crate is built in floors; a module imports only from floors below it:
//!
//! | floor | modules | what |
//! |---|---|---|
//! | 0 | [`runtime`] | what a node is ([`runtime::Stage`], [`runtime::Node`]), sending, the loop under dora |
//! | 1 | [`message`], [`args`], [`join`], [`link`], [`arm`], [`recording`], [`latency`], [`dataflow`], [`lockstep`], [`control`] | every port's encode/decode, shared arguments, frame joins, device links, the arm's command path, MCAP, dataflow files, the lockstep runner (it runs whatever stages it is given), and the control plane on iceoryx2 (requests to a running executive, its status, its orders to the other nodes) |
//! | 2 | [`node`] | one file per node: its stage, arguments and declaration |
//! | 3 | [`registry`] | the list of nodes and the ways to build one |
//! | 4 | [`cellrun`] | the simulated cell's dataflow in lockstep: its verdicts and transcript |
//!
//! Messages are described in `ARCHITECTURE.md`; the nodes' ports and parameters in this crate's
//! README (generated from the declarations by [`registry::markdown`]).

pub mod runtime;

pub mod args;
pub mod arm;
pub mod control;
/// Dataflow files are read below the runtime (pure parsing, fuzzed without dora); re-exported here
/// where lockstep and the checks always found them.
pub use garmentflow_config::dataflow;
pub mod join;
pub mod latency;
pub mod link;
pub mod message;
pub mod recording;

pub mod node;

pub mod registry;

pub mod cellrun;
pub mod lockstep;
