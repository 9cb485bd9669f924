//! Skeletoniser operator core: thins the kept cluster to a one-pixel skeleton and finds its centre
//! (paper §III-B-1, "Skeletonize" and "Center extraction").
//!
//! * [`skeletonize`] reproduces scikit-image's 2-D `skeletonize` bit for bit, including its lookup
//!   table (which differs from textbook Zhang–Suen in some entries).
//! * [`skeleton_centre`] picks the skeleton pixel of maximum closeness centrality in the largest
//!   8-connected component.

mod centre;
mod thinning;

pub use centre::{fallback_centre, skeleton_centre, SkeletonGraph};
pub use thinning::{skeletonize, LUT};
