//! Arm kinematics for the cell (no runtime dependency): the UR5's forward kinematics and its
//! closed-form inverse (up to eight solutions), with the choice of the solution nearest to the
//! current joints within limits. Motion planning and the safety envelope build on this.

pub mod envelope;
pub mod line;
pub mod path;
pub mod ur;

pub use envelope::{Envelope, Refusal};
pub use line::{stop_at_floor, straight_line};
pub use path::{joint_interpolation, path_duration};
pub use ur::{Joints, UrModel};
