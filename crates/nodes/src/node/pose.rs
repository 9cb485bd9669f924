//! The `pose` node: the grasp region's PCA → the grasp and pre-grasp poses in the robot base frame.

use std::path::PathBuf;

use garmentflow_config::RegionProfile;
use dora_node_api::{DoraArray, MetadataParameters};
use garmentflow_pose::grasp_pose;
use garmentflow_types::{CameraModel, Pca, Point3};

use crate::args::{CameraArg, ProfileArg};
use crate::message::{self, floats, grasp_pose_message, no_grasp};
use crate::runtime::{BuildContext, Launch, Node, Outbox, Payload, Port, Stage};

/// The node's declaration.
pub struct PoseNode;

/// Arguments of `garmentflow node pose`.
#[derive(clap::Args, Debug)]
pub struct PoseArgs {
    #[command(flatten)]
    profile: ProfileArg,
    #[command(flatten)]
    camera: CameraArg,
}

impl Node for PoseNode {
    const NAME: &'static str = "pose";
    const ABOUT: &'static str = "The grasp pose from the grasp region's principal axes, in the robot base frame.";
    const INPUTS: &'static [Port] =
        &[Port { name: "grasp_region", payload: "Float64 (1 + n) × 3", about: "the grasp point and its neighbours" }];
    const OUTPUTS: &'static [Port] = &[Port {
        name: "grasp_pose",
        payload: "Float64 [x, y, z, qx, qy, qz, qw]",
        about: "base frame; `pre_grasp`, `approach`, `closing`, `position_camera`, `strategy`, `surface_variation`",
    }];
    type Args = PoseArgs;

    fn build(args: PoseArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        Ok(Launch::Stage(Box::new(PoseStage {
            camera: args.camera.load(ctx)?,
            pre_grasp_offset: args.profile.load(ctx)?.grasp.pre_grasp_offset,
            log_frames: ctx.under_dora,
        })))
    }

    fn check(args: &PoseArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        Ok([args.profile.check(ctx)?, vec![args.camera.check(ctx)?]].concat())
    }
}

/// `grasp_region` → PCA → `grasp_pose`: Float64 `[x, y, z, qx, qy, qz, qw]` in the robot base
/// frame; metadata adds `pre_grasp` (same layout), `approach`, `closing` and `position_camera`.
pub struct PoseStage {
    /// The camera's pose in the base frame.
    pub camera: CameraModel,
    /// Pre-grasp distance back along the approach, metres.
    pub pre_grasp_offset: f64,
    /// Log a line per frame (under dora, in `dora logs`; off for in-process runs).
    pub log_frames: bool,
}

impl Stage for PoseStage {
    fn switch_profile(&mut self, profile: &RegionProfile) -> eyre::Result<bool> {
        self.pre_grasp_offset = profile.grasp.pre_grasp_offset;
        Ok(true)
    }

    fn on_input(&mut self, _id: &str, meta: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        if let Some(reason) = no_grasp(meta) {
            if self.log_frames {
                println!("frame {}: no grasp ({reason})", message::frame_id(meta).unwrap_or_default());
            }
            out.send_no_grasp("grasp_pose", meta, &reason, Payload::F64(Vec::new()));
            return Ok(());
        }
        let values = floats(data, "grasp_region")?;
        if values.len() < 6 || !values.len().is_multiple_of(3) {
            eyre::bail!(
                "grasp_region holds {} values, expected a point and a neighbourhood of 3-vectors",
                values.len()
            );
        }
        let points: Vec<Point3> = values.chunks_exact(3).map(|c| Point3::new(c[0], c[1], c[2])).collect();
        let pca = Pca::of(&points[1..]).expect("checked non-empty");
        let g = grasp_pose(&points[0], &pca, &self.camera.extrinsics, self.pre_grasp_offset);
        // One line per frame in the node's log (`dora logs <dataflow> pose`).
        if self.log_frames {
            let (t, q) = (g.grasp.translation, g.rotation_xyzw());
            println!(
                "frame {}: grasp at [{:.4}, {:.4}, {:.4}] m, rotation xyzw [{:.4}, {:.4}, {:.4}, {:.4}]",
                message::frame_id(meta).unwrap_or_default(),
                t.x,
                t.y,
                t.z,
                q[0],
                q[1],
                q[2],
                q[3]
            );
        }
        let (m, payload) = grasp_pose_message(&g, meta);
        out.send("grasp_pose", m, payload);
        Ok(())
    }
}
