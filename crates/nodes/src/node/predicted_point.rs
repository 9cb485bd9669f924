//! The `predicted-point` node: the paper's Predicted-Point baselines in the dataflow. A network
//! (`training/ --task point`) predicts the region's centre pixel straight from the depth image;
//! the grasp is taken there, straight down (B1, `predicted-point`) or oriented by the PCA of the
//! cloth around it (B2, `predicted-point-o`). It stands in for the whole segmenter → … → pose
//! chain: give it the id `pose` and the executive takes its `grasp_pose` unchanged.

use std::path::PathBuf;

use garmentflow_config::RegionProfile;
use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_perception::{GraspParams, PointGrasp, PointOrientation};
use garmentflow_segmenter::point::OnnxPointModel;
use garmentflow_types::CameraModel;

use crate::args::{CameraArg, ProfileArg};
use crate::message::{self, grasp_pose_message};
use crate::runtime::{BuildContext, Launch, Node, Outbox, Payload, Port, Stage};

/// The node's declaration.
pub struct PredictedPointNode;

/// Arguments of `garmentflow node predicted-point`.
#[derive(clap::Args, Debug)]
pub struct PredictedPointArgs {
    /// The point model (`.onnx`, its `.json` sidecar beside it).
    #[arg(long, env = "GARMENTFLOW_POINT_MODEL")]
    point_model: PathBuf,
    /// The baseline: predicted-point (B1, straight down) or predicted-point-o (B2, PCA).
    #[arg(long, default_value = "predicted-point-o", value_parser = parse_baseline)]
    baseline: String,
    /// ONNX Runtime intra-op threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    #[command(flatten)]
    profile: ProfileArg,
    #[command(flatten)]
    camera: CameraArg,
}

fn parse_baseline(s: &str) -> Result<String, String> {
    PointOrientation::from_name(s)
        .map(|o| o.name().to_string())
        .ok_or_else(|| format!("unknown baseline '{s}' (expected {})", PointOrientation::NAMES.join(" or ")))
}

impl Node for PredictedPointNode {
    const NAME: &'static str = "predicted-point";
    const ABOUT: &'static str =
        "The Predicted-Point baselines (B1 straight down, B2 by PCA): a network's pixel → grasp pose, no segmentation.";
    const INPUTS: &'static [Port] = &[Port { name: "depth", payload: "UInt16 W×H", about: "the frame's depth" }];
    const OUTPUTS: &'static [Port] = &[Port {
        name: "grasp_pose",
        payload: "Float64 [x, y, z, qx, qy, qz, qw]",
        about: "as the pose node's, `strategy` the baseline; `predicted_px`, `probability`",
    }];
    type Args = PredictedPointArgs;

    fn build(args: PredictedPointArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        let orientation = PointOrientation::from_name(&args.baseline).expect("checked by the argument parser");
        Ok(Launch::Stage(Box::new(PredictedPointStage {
            model: OnnxPointModel::open(&ctx.path(&args.point_model), args.threads)?,
            orientation,
            camera: args.camera.load(ctx)?,
            params: args.profile.load(ctx)?.grasp,
        })))
    }

    fn check(args: &PredictedPointArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        let model = ctx.path(&args.point_model);
        if !model.is_file() {
            eyre::bail!("--point-model {}: no such file", model.display());
        }
        Ok([vec![model], args.profile.check(ctx)?, vec![args.camera.check(ctx)?]].concat())
    }
}

/// The baselines as a stage.
pub struct PredictedPointStage {
    model: OnnxPointModel,
    orientation: PointOrientation,
    camera: CameraModel,
    params: GraspParams,
}

impl Stage for PredictedPointStage {
    fn switch_profile(&mut self, profile: &RegionProfile) -> eyre::Result<bool> {
        // The point model is the baseline's own, not the profile's: only the grasp parameters change.
        self.params = profile.grasp.clone();
        Ok(true)
    }

    fn on_input(&mut self, _id: &str, meta: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        let depth = message::read_camera_depth(meta, data, &self.camera)?;
        let Some(predicted) = self.model.predict(&depth)? else {
            out.send_no_grasp("grasp_pose", meta, "the point model found no tag", Payload::F64(Vec::new()));
            return Ok(());
        };
        match PointGrasp::compute(&depth, &self.camera, predicted.pixel, self.orientation, &self.params) {
            Err(reason) => out.send_no_grasp("grasp_pose", meta, &reason.to_string(), Payload::F64(Vec::new())),
            Ok(g) => {
                let mut upstream = meta.clone();
                upstream.insert("strategy".into(), Parameter::String(self.orientation.name().into()));
                upstream.insert("surface_variation".into(), Parameter::Float(g.chosen.surface_variation));
                let (mut m, payload) = grasp_pose_message(&g.pose, &upstream);
                m.insert("predicted_px".into(), Parameter::ListFloat(vec![predicted.u, predicted.v]));
                m.insert("probability".into(), Parameter::Float(predicted.probability));
                out.send("grasp_pose", m, payload);
            }
        }
        Ok(())
    }
}
