//! The `clusterer` node: the mask's largest single-linkage cluster, dilated 3×3 (`region`).

use std::path::PathBuf;

use garmentflow_config::RegionProfile;
use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_clusterer::extract_largest_cluster;
use garmentflow_perception::NoGrasp;

use crate::args::ProfileArg;
use crate::message::{self, mask_metadata, send_mask};
use crate::runtime::{BuildContext, Launch, Node, Outbox, Payload, Port, Stage};

/// The node's declaration.
pub struct ClustererNode;

/// Arguments of `garmentflow node clusterer`.
#[derive(clap::Args, Debug)]
pub struct ClustererArgs {
    #[command(flatten)]
    profile: ProfileArg,
}

impl Node for ClustererNode {
    const NAME: &'static str = "clusterer";
    const ABOUT: &'static str = "The mask's largest cluster (single linkage), dilated.";
    const INPUTS: &'static [Port] = &[Port { name: "mask", payload: "UInt8 W×H", about: "the segmented region" }];
    const OUTPUTS: &'static [Port] = &[Port {
        name: "region",
        payload: "UInt8 W×H",
        about: "the dilated largest cluster, 0 / 255; `cluster_pixels`, `clusters`",
    }];
    type Args = ClustererArgs;

    fn build(args: ClustererArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        let distance_threshold = args.profile.load(ctx)?.grasp.cluster_distance;
        Ok(Launch::Stage(Box::new(Clusterer { distance_threshold })))
    }

    fn check(args: &ClustererArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        args.profile.check(ctx)
    }
}

/// `mask` → largest cluster, dilated → `region` (mono8).
pub struct Clusterer {
    /// Single-linkage threshold, pixels.
    pub distance_threshold: f64,
}

impl Stage for Clusterer {
    fn taps(&self) -> &'static [&'static str] {
        // The cell's tap of its latest mask frame (garmentflow cell tap mask).
        &["mask"]
    }

    fn switch_profile(&mut self, profile: &RegionProfile) -> eyre::Result<bool> {
        self.distance_threshold = profile.grasp.cluster_distance;
        Ok(true)
    }

    fn on_input(&mut self, _id: &str, meta: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        if out.forward_no_grasp("region", meta, Payload::U8(Vec::new())) {
            return Ok(());
        }
        let mask = message::read_mask(meta, data)?;
        match extract_largest_cluster(&mask, self.distance_threshold) {
            None => out.send_no_grasp("region", meta, &NoGrasp::EmptyMask.to_string(), Payload::U8(Vec::new())),
            Some(c) => {
                let mut m = mask_metadata(&c.dilated, meta);
                m.insert("cluster_pixels".into(), Parameter::Integer(c.cluster_pixels as i64));
                m.insert("clusters".into(), Parameter::Integer(c.clusters as i64));
                send_mask(out, "region", m, &c.dilated);
            }
        }
        Ok(())
    }
}
