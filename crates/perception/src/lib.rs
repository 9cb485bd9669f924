//! The grasp-pose pipeline (paper §III-B): chains the operator cores — clusterer, skeletoniser,
//! surface variation, pose — and implements the grasp strategies compared in the paper.
//!
//! Every strategy runs all five stages (cluster, skeleton and centre, cloud, candidate scoring,
//! pose); they differ only in which cloud point becomes the grasp point.

mod pipeline;
mod strategy;

pub use pipeline::{centre_of, CloudStage, GraspEstimate, GraspParams, NoGrasp, Stages};
pub use strategy::{splitmix64, Strategy};
