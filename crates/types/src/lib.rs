//! Shared types of garmentflow: the camera model, images and masks, point clouds and poses.
//!
//! Every operator crate speaks in these types, so that stages can be chained in-process (the
//! `garmentflow grasp` command, the benchmarks) or across a dataflow without conversions.
//! The crate has no runtime dependencies beyond file decoding: it is safe to use anywhere.

pub mod atomic_file;
pub mod camera;
pub mod config_file;
pub mod error;
pub mod geometry;
pub mod image;
pub mod peg;
pub mod png_io;
pub mod rng;

pub use atomic_file::{refuse_existing, write_atomic, AtomicFile};
pub use camera::CameraModel;
pub use error::InputError;
pub use geometry::{Pca, Point3, Pose};
pub use image::{DepthImage, Mask, Pixel, Run, TaggedPoint};
pub use peg::Peg;
