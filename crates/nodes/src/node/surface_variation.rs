//! The `surface-variation` node: the region de-projected into a cloud, and the grasp point the
//! profile's strategy picks from the candidates around the skeleton's centre.

use std::path::PathBuf;

use garmentflow_config::RegionProfile;
use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_perception::{CloudStage, GraspParams, Strategy};
use garmentflow_types::CameraModel;

use crate::args::{CameraArg, ProfileArg};
use crate::join::{FrameJoin, Received};
use crate::message::{self, frame_id, frame_metadata, no_grasp, CloudMessage};
use crate::runtime::{BuildContext, Launch, Node, Outbox, Payload, Port, Stage, REGION_PROFILE};

/// The node's declaration.
pub struct SurfaceVariationNode;

/// Arguments of `garmentflow node surface-variation`.
#[derive(clap::Args, Debug)]
pub struct SurfaceVariationArgs {
    #[command(flatten)]
    profile: ProfileArg,
    #[command(flatten)]
    camera: CameraArg,
}

impl Node for SurfaceVariationNode {
    const NAME: &'static str = "surface-variation";
    const ABOUT: &'static str =
        "The region's cloud (voxel grid, radius outliers) and the grasp point by the profile's strategy.";
    const INPUTS: &'static [Port] = &[
        Port { name: "depth", payload: "UInt16 W×H", about: "the frame's depth" },
        Port { name: "region", payload: "UInt8 W×H", about: "the clustered region" },
        Port { name: "centre", payload: "UInt32 [u, v]", about: "the skeleton's centre" },
    ];
    const OUTPUTS: &'static [Port] = &[
        Port {
            name: "grasp_region",
            payload: "Float64 (1 + n) × 3",
            about: "the grasp point then its n neighbours, camera frame; `strategy`, `surface_variation`, `cloud_points`",
        },
        Port {
            name: "cloud",
            payload: "Float64 M × 3",
            about: "the filtered cloud, camera frame, when a point was chosen (for the visual log); `candidates`, `neighbourhood`, `chosen`, `neighbourhood_size`",
        },
    ];
    type Args = SurfaceVariationArgs;

    fn build(args: SurfaceVariationArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        let profile = args.profile.load(ctx)?;
        Ok(Launch::Stage(Box::new(SurfaceVariation::new(args.camera.load(ctx)?, profile.strategy, profile.grasp))))
    }

    fn check(args: &SurfaceVariationArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        Ok([args.profile.check(ctx)?, vec![args.camera.check(ctx)?]].concat())
    }
}

/// `depth` + `region` + `centre` of one frame → cloud → grasp point → `grasp_region`:
/// Float64 `[x, y, z]` of the grasp point followed by its neighbourhood (camera frame, `n × 3`,
/// cloud order).
pub struct SurfaceVariation {
    camera: CameraModel,
    strategy: Strategy,
    params: GraspParams,
    join: FrameJoin,
}

impl SurfaceVariation {
    /// A stage for frames from `camera`.
    pub fn new(camera: CameraModel, strategy: Strategy, params: GraspParams) -> Self {
        Self { camera, strategy, params, join: FrameJoin::new(&["depth", "region", "centre"], 8) }
    }
}

impl Stage for SurfaceVariation {
    fn switch_profile(&mut self, profile: &RegionProfile) -> eyre::Result<bool> {
        // Frames half joined keep their parts: the new parameters apply from the next grasp.
        self.strategy = profile.strategy;
        self.params = profile.grasp.clone();
        Ok(true)
    }

    fn on_input(&mut self, id: &str, meta: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        let frame = frame_id(meta)?;
        let Some(parts) = self.join.add(id, frame, Received { metadata: meta.clone(), data: data.clone() }) else {
            return Ok(());
        };
        let (depth, region, centre) = (&parts[0], &parts[1], &parts[2]);
        // The outputs describe the depth frame, of the region the mask was segmented for.
        let mut upstream = depth.metadata.clone();
        if let Some(r) = region.metadata.get(REGION_PROFILE) {
            upstream.insert(REGION_PROFILE.into(), r.clone());
        }
        if let Some(reason) = no_grasp(&region.metadata).or_else(|| no_grasp(&centre.metadata)) {
            out.send_no_grasp("grasp_region", &upstream, &reason, Payload::F64(Vec::new()));
            return Ok(());
        }
        let depth_image = message::read_camera_depth(&upstream, &depth.data, &self.camera)?;
        let region_mask = message::read_mask(&region.metadata, &region.data)?;
        let c = message::read_centre(&centre.data)?;
        if (region_mask.width, region_mask.height) != (depth_image.width, depth_image.height)
            || c.u >= region_mask.width
            || c.v >= region_mask.height
        {
            eyre::bail!("region, centre and depth of frame {} do not agree in size", message::frame_id(meta)?);
        }
        match CloudStage::compute(&depth_image, &self.camera, &region_mask, c, &self.params) {
            Err(reason) => {
                out.send_no_grasp("grasp_region", &upstream, &reason.to_string(), Payload::F64(Vec::new()))
            }
            Ok(cloud) => {
                let chosen = cloud.choose(self.strategy, &self.params);
                let mut values = Vec::with_capacity(3 * (chosen.neighbourhood.len() + 1));
                let grasp = cloud.points[chosen.index as usize];
                values.extend([grasp.x, grasp.y, grasp.z]);
                for &i in &chosen.neighbourhood {
                    let p = cloud.points[i as usize];
                    values.extend([p.x, p.y, p.z]);
                }
                let mut m = frame_metadata(&upstream);
                m.insert("strategy".into(), Parameter::String(self.strategy.name().into()));
                m.insert("surface_variation".into(), Parameter::Float(chosen.surface_variation));
                m.insert("cloud_points".into(), Parameter::Integer(cloud.points.len() as i64));
                out.send("grasp_region", m, Payload::F64(values));
                let seen = CloudMessage {
                    points: cloud.points.iter().map(|p| [p.x, p.y, p.z]).collect(),
                    candidates: cloud.candidates.clone(),
                    neighbourhood: chosen.neighbourhood,
                    chosen: chosen.index,
                    neighbourhood_size: self.params.neighbourhood,
                };
                let (m, payload) = message::cloud_message(&seen, &upstream);
                out.send("cloud", m, payload);
            }
        }
        Ok(())
    }
}
