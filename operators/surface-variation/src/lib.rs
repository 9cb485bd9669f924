//! Surface-variation operator core (paper §III-B-2): builds the region's point cloud and scores
//! points by local surface variation, so that the grasp lands on a wrinkle near the centre.
//!
//! * [`cloud`]: de-projection, voxel down-sampling and radius outlier removal, with Open3D's
//!   semantics and a deterministic output order.
//! * [`neighbours`]: exact k-nearest-neighbour queries (kiddo), ordered by (distance², index).
//! * [`score`]: surface variation of a point's neighbourhood and the candidate search.

pub mod cloud;
pub mod neighbours;
pub mod score;

pub use cloud::{deproject_region, radius_outlier_removal, voxel_down_sample, CloudParams};
pub use neighbours::{nearest_by_scan, CloudIndex};
pub use score::{best_by_surface_variation, centroid, Scored};
