//! Hardware drivers of the cell, with no runtime dependency beyond std and libc:
//!
//! - [`ur`]: a UR arm — URScript programs (`movej`, `movel`, `stopj`) on port 30002/30003 and the
//!   state from RTDE (port 30004, protocol 2, an output recipe at up to 125 Hz);
//! - [`gripper`]: the stepper gripper's ASCII line protocol over a serial port;
//! - [`peer`]: protocol peers for both (a controller on loopback, firmware on a pseudo-terminal)
//!   that the tests drive the real driver code against.

pub mod error;
pub mod gripper;
pub mod peer;
pub mod rtde;
pub mod serial;
pub mod ur;
pub mod urscript;

pub use error::DriverError;
pub use gripper::{GripperConfig, GripperDriver, GripperReading};
pub use ur::{UrConfig, UrDriver, UrState};
