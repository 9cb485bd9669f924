//! The `viz` node: everything the cell sees, decides and does, into a rerun recording
//! ([`garmentflow_viz::CellLog`]): camera frames, masks, the skeleton centre, grasp poses, the
//! tool pose from the arm's joints, the gripper, the tree's status and the simulated outcome.
//!
//! Images are heavy (a 640×480 depth + RGB + masks frame is ~2 MB before compression), so only
//! every `image_every`-th camera frame's images and masks are logged; poses, states and status
//! lines are logged as they come, text only when it changes.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_config::hardware::RobotSettings;
use garmentflow_types::CameraModel;
use garmentflow_viz::CellLog;
use nalgebra::{Point3, Translation3};

use crate::args::{CameraArg, RobotArg};
use crate::message::cell::{read_gripper_state, read_outcome, read_robot_state, read_status};
use crate::message::{self, bytes, frame_id, integer, no_grasp, read_grasp_pose, GraspPoseMessage};
use crate::runtime::{BuildContext, Launch, Node, Outbox, Port, Stage};

/// The node's declaration.
pub struct VizNode;

/// Arguments of `garmentflow node viz`.
#[derive(clap::Args, Debug)]
pub struct VizArgs {
    /// The rerun recording to write (.rrd) or a viewer to stream to (rerun+http://...).
    #[arg(long, env = "GARMENTFLOW_VIZ", default_value = "out/cell.rrd")]
    viz: String,
    /// Log the images of every n-th camera frame.
    #[arg(long, env = "GARMENTFLOW_VIZ_EVERY", default_value_t = 5)]
    viz_every: u64,
    #[command(flatten)]
    camera: CameraArg,
    #[command(flatten)]
    robot: RobotArg,
}

impl Node for VizNode {
    const NAME: &'static str = "viz";
    const ABOUT: &'static str = "The visual log: whichever of its inputs the dataflow wires, into a rerun recording.";
    const INPUTS: &'static [Port] = &[
        Port { name: "depth", payload: "UInt16 W×H", about: "every n-th frame's depth image" },
        Port { name: "image", payload: "UInt8 W×H×3", about: "and its RGB image" },
        Port { name: "mask", payload: "UInt8 W×H", about: "the segmented region of the logged frames" },
        Port { name: "region", payload: "UInt8 W×H", about: "the clustered region of the logged frames" },
        Port { name: "centre", payload: "UInt32 [u, v]", about: "the skeleton's centre of the logged frames" },
        Port { name: "grasp_pose", payload: "Float64 [x, y, z, qx, qy, qz, qw]", about: "every grasp and pre-grasp" },
        Port { name: "robot_state", payload: "Float64 [q1 … q6]", about: "the tool pose from the joints" },
        Port { name: "gripper_state", payload: "Float64 [width]", about: "the fingers' opening" },
        Port { name: "status", payload: "UInt8, empty", about: "the tree's status line, when it changes" },
        Port { name: "outcome", payload: "UInt8, empty", about: "the physics' account, when it changes" },
    ];
    const OUTPUTS: &'static [Port] = &[];
    type Args = VizArgs;

    fn build(args: VizArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        let target = if args.viz.contains("://") || Path::new(&args.viz).is_absolute() {
            args.viz
        } else {
            ctx.path(Path::new(&args.viz)).to_string_lossy().into_owned()
        };
        let stage = VizStage::open(&target, args.camera.load(ctx)?, args.robot.load(ctx)?, args.viz_every)?;
        Ok(Launch::Stage(Box::new(stage)))
    }

    fn check(args: &VizArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        Ok(vec![args.camera.check(ctx)?, args.robot.check(ctx)?])
    }
}

/// Frames whose images were logged, remembered so that their masks are logged too.
const REMEMBERED: usize = 16;

/// The viz node's stage.
pub struct VizStage {
    log: CellLog,
    robot: RobotSettings,
    image_every: u64,
    frames: u64,
    current: String,
    logged_frames: VecDeque<String>,
    status: String,
    outcome: String,
}

impl VizStage {
    /// Opens the recording `target` (an `.rrd` file or a viewer's URL) and logs the camera.
    pub fn open(target: &str, camera: CameraModel, robot: RobotSettings, image_every: u64) -> eyre::Result<Self> {
        if image_every == 0 {
            eyre::bail!("the viz node's image interval must be at least 1 frame");
        }
        let log = CellLog::open(target)?;
        log.camera(&camera)?;
        Ok(VizStage {
            log,
            robot,
            image_every,
            frames: 0,
            current: String::new(),
            logged_frames: VecDeque::new(),
            status: String::new(),
            outcome: String::new(),
        })
    }

    /// Moves to the frame of `meta` if it is a new one; true if this frame's images are logged.
    fn frame(&mut self, meta: &MetadataParameters) -> eyre::Result<bool> {
        let id = frame_id(meta)?;
        if id != self.current {
            self.frames += 1;
            self.log.at_frame(integer(meta, message::TIMESTAMP).unwrap_or(0));
            if (self.frames - 1).is_multiple_of(self.image_every) {
                self.logged_frames.push_back(id.clone());
                if self.logged_frames.len() > REMEMBERED {
                    self.logged_frames.pop_front();
                }
            }
            self.current = id;
        }
        Ok(self.logged_frames.back() == Some(&self.current))
    }

    fn was_logged(&self, meta: &MetadataParameters) -> bool {
        frame_id(meta).is_ok_and(|id| self.logged_frames.contains(&id))
    }

    fn outcome_line(meta: &MetadataParameters) -> String {
        let o = read_outcome(meta);
        format!(
            "held {} vertices{}{}{}",
            o.held_vertices,
            if o.on_region { " on the region" } else { "" },
            if o.grasped { ", grasp succeeded" } else { "" },
            if o.hung { ", hangs on the peg" } else { "" }
        )
    }
}

impl Stage for VizStage {
    fn on_input(
        &mut self,
        id: &str,
        meta: &MetadataParameters,
        data: &DoraArray,
        _out: &mut Outbox,
    ) -> eyre::Result<()> {
        match id {
            "depth" => {
                if self.frame(meta)? {
                    let depth = message::read_depth(meta, data)?;
                    let scale = match meta.get(message::DEPTH_SCALE) {
                        Some(Parameter::Float(s)) if *s > 0.0 => *s,
                        _ => garmentflow_types::camera::DEFAULT_DEPTH_SCALE,
                    };
                    self.log.depth(depth.width, depth.height, &depth.data, scale)?;
                }
            }
            "image" => {
                if self.frame(meta)? {
                    let (w, h) = message::size(meta)?;
                    self.log.rgb(w, h, bytes(data, "image")?)?;
                }
            }
            "mask" | "region" => {
                if no_grasp(meta).is_none() && self.was_logged(meta) {
                    let (w, h) = message::size(meta)?;
                    self.log.mask(id, w, h, bytes(data, id)?)?;
                }
            }
            "centre" => {
                if no_grasp(meta).is_none() && self.was_logged(meta) {
                    let c = message::read_centre(data)?;
                    self.log.centre(c.u as f32, c.v as f32)?;
                }
            }
            "grasp_pose" => {
                if let GraspPoseMessage::Grasp { pose, pre_grasp, .. } = read_grasp_pose(meta, data)? {
                    self.log.grasp(&pose, pre_grasp.map(|p| Point3::from(p.translation.vector)))?;
                }
            }
            "robot_state" => {
                let joints = read_robot_state(meta, data)?.joints;
                let flange = self.robot.envelope.arm.forward(&joints);
                let tool = flange * Translation3::new(0.0, 0.0, self.robot.envelope.tool_length);
                self.log.tool(&tool, &joints)?;
            }
            "gripper_state" => self.log.gripper(read_gripper_state(meta, data)?.width)?,
            "status" => {
                let status = read_status(meta);
                let line = status.line();
                if line != self.status {
                    self.log.text("tree/status", &line, status.phase == "failed")?;
                    self.status = line;
                }
            }
            "outcome" => {
                let line = Self::outcome_line(meta);
                if line != self.outcome {
                    self.log.text("sim/outcome", &line, false)?;
                    self.outcome = line;
                }
            }
            other => eyre::bail!("the viz node has no input `{other}`"),
        }
        Ok(())
    }

    fn on_stop(&mut self, _out: &mut Outbox) {
        if let Err(e) = self.log.flush() {
            eprintln!("warning: viz: {e}");
        }
    }
}

impl Drop for VizStage {
    fn drop(&mut self) {
        // The recording must be complete however the node ends.
        let _ = self.log.flush();
    }
}
