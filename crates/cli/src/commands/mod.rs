//! One module per subcommand.

pub mod config;
pub mod eval;
pub mod grasp;
pub mod label;
pub mod latency;
pub mod node;
pub mod peer;
pub mod recording;
pub mod sim;
pub mod tree;
