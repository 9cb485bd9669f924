//! The cell's executive (paper §III-C): the garment-hanging behaviour tree
//! (`behaviors/trees/hang_garment.xml`) over a [`Cell`] that holds the latest robot, gripper and
//! perception inputs and queues the commands, each motion checked against the safety envelope
//! before it can reach a driver. No runtime dependency: the dataflow node feeds it.

pub mod cell;
pub mod config;
pub mod executive;
pub mod leaves;

pub use cell::{
    Cell, Command, CommandRefusal, GripperCommand, GripperState, HangState, MotionCommand, MoveKind, Perception,
    RobotState, Target,
};
pub use config::ExecutiveConfig;
pub use executive::{status_line, Executive, ExecutiveStatus, NotNow, Phase};
pub use leaves::registry;
