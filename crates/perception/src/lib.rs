//! The grasp-pose pipeline (paper §III-B): chains the operator cores — clusterer, skeletoniser,
//! surface variation, pose — and implements the grasp strategies compared in the paper.
//!
//! Every strategy runs all five stages (cluster, skeleton and centre, cloud, candidate scoring,
//! pose); they differ only in which cloud point becomes the grasp point. The Predicted-Point
//! baselines ([`point`]) skip the segmentation: a network's point, oriented top-down or by PCA.

mod pipeline;
pub mod point;
mod strategy;

pub use pipeline::{centre_of, CloudStage, GraspEstimate, GraspParams, NoGrasp, Stages};
pub use point::{PointGrasp, PointOrientation};
pub use strategy::Strategy;

/// The pose every strategy ends in (the pose operator's), re-exported for the estimates' users.
pub use garmentflow_pose::GraspPose;
