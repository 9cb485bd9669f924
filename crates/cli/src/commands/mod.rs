//! One module per subcommand.

pub mod grasp;
