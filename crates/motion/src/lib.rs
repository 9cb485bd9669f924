//! Arm kinematics for the cell (no runtime dependency): the UR5's forward kinematics and its
//! closed-form inverse (up to eight solutions), with the choice of the solution nearest to the
//! current joints within limits. Motion planning and the safety envelope build on this, and so
//! does the gate every motion passes before it reaches an arm ([`gate`]).

pub mod envelope;
pub mod gate;
pub mod line;
pub mod path;
pub mod ur;

pub use envelope::{Envelope, Refusal};
pub use gate::{check_motion, GateRefusal, Motion};
pub use line::{stop_at_floor, straight_line};
pub use path::{joint_interpolation, path_duration};
pub use ur::{Joints, UrModel};
