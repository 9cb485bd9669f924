//! The `skeletoniser` node: the region's skeleton and its closeness-centrality centre.

use std::path::PathBuf;

use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_perception::centre_of;
use garmentflow_skeletoniser::skeletonize;

use crate::message::{self, centre_payload, frame_metadata, mask_metadata, send_mask};
use crate::runtime::{BuildContext, Launch, Node, Outbox, Payload, Port, Stage};

/// The node's declaration.
pub struct SkeletoniserNode;

/// Arguments of `garmentflow node skeletoniser` (none: the skeleton has no parameters).
#[derive(clap::Args, Debug)]
pub struct SkeletoniserArgs {}

impl Node for SkeletoniserNode {
    const NAME: &'static str = "skeletoniser";
    const ABOUT: &'static str = "The region's skeleton (Zhang) and its centre (closeness centrality).";
    const INPUTS: &'static [Port] = &[Port { name: "region", payload: "UInt8 W×H", about: "the clustered region" }];
    const OUTPUTS: &'static [Port] = &[
        Port { name: "centre", payload: "UInt32 [u, v]", about: "the skeleton's centre; `skeleton_pixels`" },
        Port { name: "skeleton", payload: "UInt8 W×H", about: "the skeleton, 0 / 255 (for the visual log)" },
    ];
    type Args = SkeletoniserArgs;

    fn build(_: SkeletoniserArgs, _: &BuildContext) -> eyre::Result<Launch> {
        Ok(Launch::Stage(Box::new(Skeletoniser)))
    }

    fn check(_: &SkeletoniserArgs, _: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        Ok(Vec::new())
    }
}

/// `region` → skeleton → `centre` (UInt32 `[u, v]`), and `skeleton` (mono8) for visualisation.
pub struct Skeletoniser;

impl Stage for Skeletoniser {
    fn on_input(&mut self, _id: &str, meta: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        if out.forward_no_grasp("centre", meta, Payload::U32(Vec::new())) {
            return Ok(());
        }
        let region = message::read_mask(meta, data)?;
        if region.count() == 0 {
            eyre::bail!("region is empty but not marked `no_grasp`");
        }
        let skeleton = skeletonize(&region);
        let centre = centre_of(&skeleton, &region);
        let mut m = frame_metadata(meta);
        m.insert("skeleton_pixels".into(), Parameter::Integer(skeleton.count() as i64));
        out.send("centre", m, centre_payload(centre));
        send_mask(out, "skeleton", mask_metadata(&skeleton, meta), &skeleton);
        Ok(())
    }
}
