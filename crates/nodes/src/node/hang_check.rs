//! The `hang-check` node: for every depth frame, whether cloth hangs from the peg's rod
//! (operators/hang-check), and how long it has without a break, for the tree's `IsHanging`.

use std::path::PathBuf;
use std::time::Duration;

use dora_node_api::{DoraArray, MetadataParameters};
use garmentflow_executive::HangState;
use garmentflow_hang_check::{check, HangVolume};
use garmentflow_types::CameraModel;

use crate::message::cell::hang_message;
use crate::message::{integer, read_camera_depth, TIMESTAMP};
use crate::runtime::{BuildContext, Launch, Node, Outbox, Port, Stage};

/// The node's declaration.
pub struct HangCheckNode;

/// Arguments of `garmentflow node hang-check`.
#[derive(clap::Args, Debug)]
pub struct HangCheckArgs {
    /// The camera whose depth frames arrive (config/camera.yaml): intrinsics and pose.
    #[arg(long, env = "GARMENTFLOW_CAMERA")]
    camera: PathBuf,
    /// Where to look and how much cloth to see (config/hang_check.yaml, which names the peg).
    #[arg(long, env = "GARMENTFLOW_HANG_CHECK")]
    hang_check: PathBuf,
}

impl Node for HangCheckNode {
    const NAME: &'static str = "hang-check";
    const ABOUT: &'static str = "Whether a garment hangs on the peg: cloth in the depth frame around and below the rod.";
    const INPUTS: &'static [Port] = &[Port { name: "depth", payload: "UInt16 W×H", about: "the camera's depth frames" }];
    const OUTPUTS: &'static [Port] = &[Port {
        name: "hang",
        payload: "UInt8, empty",
        about: "`hanging`, `cloth_points` (around the rod), `table_points` (on the table around it), `held_ms` (hanging without a break up to this frame)",
    }];
    type Args = HangCheckArgs;

    fn build(args: HangCheckArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        let camera = CameraModel::from_yaml_file(&ctx.path(&args.camera))?;
        let volume = garmentflow_config::hang_check::hang_volume_from_file(&ctx.path(&args.hang_check))?;
        Ok(Launch::Stage(Box::new(HangCheck { camera, volume, since_ns: None })))
    }

    fn check(args: &HangCheckArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        let (camera, hang_check) = (ctx.path(&args.camera), ctx.path(&args.hang_check));
        CameraModel::from_yaml_file(&camera)?;
        garmentflow_config::hang_check::hang_volume_from_file(&hang_check)?;
        Ok(vec![camera, hang_check])
    }
}

/// `depth` → `hang`, counting how long the frames have said "hanging" by their timestamps.
pub struct HangCheck {
    camera: CameraModel,
    volume: HangVolume,
    /// The timestamp of the first frame of the current unbroken run of "hanging" frames.
    since_ns: Option<i64>,
}

impl Stage for HangCheck {
    fn on_input(&mut self, _id: &str, meta: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        let depth = read_camera_depth(meta, data, &self.camera)?;
        let timestamp = integer(meta, TIMESTAMP).ok_or_else(|| eyre::eyre!("depth lacks an integer `{TIMESTAMP}`"))?;
        let reading = check(&depth, &self.camera, &self.volume)?;
        let held = if reading.hanging {
            let since = *self.since_ns.get_or_insert(timestamp);
            Duration::from_nanos(timestamp.saturating_sub(since).max(0) as u64)
        } else {
            self.since_ns = None;
            Duration::ZERO
        };
        let state = HangState {
            hanging: reading.hanging,
            cloth_points: reading.cloth_points as u64,
            table_points: reading.table_points as u64,
            held,
        };
        let (m, p) = hang_message(&state, meta);
        out.send("hang", m, p);
        Ok(())
    }
}
