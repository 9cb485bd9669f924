//! Protocol peers: stand-ins for the controller and the gripper firmware that speak the same
//! protocols on loopback or a pseudo-terminal, so the real drivers are tested without hardware.
//! They implement the protocols, not physics: the arm moves at the commanded speed, the
//! gripper's fingers stall at a configured object width.

pub mod gripper;
pub mod ur;
