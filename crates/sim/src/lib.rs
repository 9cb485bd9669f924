//! The simulated garment cell: MuJoCo cloth on a table, a virtual RealSense D435i above it, a UR5
//! moved along the same kinematics as the executive's, and a parallel two-finger gripper.
//!
//! - [`garment`]: procedural garments (panels, seams, the labelled region band) and the catalogue.
//! - [`world`]: the MuJoCo scene (MJCF) built from a [`world::CellLayout`] and garments.
//! - [`render`]: depth and RGB images of the scene through the camera model, with the D435i's noise.
//! - [`cell`]: [`cell::SimCell`], the running cell: arm and gripper commands, physics, grasp
//!   attachment, state save and restore, outcome checks.
//! - [`scenario`]: the paper's benchmark scenes (`fd`, `cr1`…`cr4`), seeded.

pub mod cell;
pub mod garment;
pub mod record;
pub mod render;
pub mod scenario;
pub mod script;
pub mod world;

pub use cell::{SimCell, SimError};
pub use garment::{catalogue, GarmentSpec};
pub use world::CellLayout;
