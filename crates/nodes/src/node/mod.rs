//! The nodes, one file each: the stage, its arguments and its declaration ([`crate::runtime::Node`])
//! side by side. Adding a node is its file and its line in the list below, which declares the
//! module and puts the node in [`NODES`].

macro_rules! nodes {
    ($($module:ident :: $node:ident),* $(,)?) => {
        $(pub mod $module;)*

        /// Every node, in the order the dataflow runs them.
        pub const NODES: &[crate::runtime::NodeDecl] = &[$(crate::runtime::NodeDecl::of::<$module::$node>()),*];
    };
}

nodes! {
    camera::CameraNode,
    segmenter::SegmenterNode,
    clusterer::ClustererNode,
    skeletoniser::SkeletoniserNode,
    surface_variation::SurfaceVariationNode,
    pose::PoseNode,
    predicted_point::PredictedPointNode,
    hang_check::HangCheckNode,
    executive::ExecutiveNode,
    robot::RobotNode,
    gripper::GripperNode,
    sim::SimNode,
    viz::VizNode,
    record::RecordNode,
    replay::ReplayNode,
}
