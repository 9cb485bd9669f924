//! The `viz` node: everything the cell sees, decides and does, into a rerun recording
//! ([`garmentflow_viz::CellLog`]): the depth and RGB of every frame the perception used, its mask,
//! kept region, skeleton and centre, the cloud coloured by surface variation with the candidates
//! and the chosen neighbourhood, grasp poses, the arm as a transform tree from its joints, the
//! gripper, the garment's mesh (simulated cell), the tree's phase, active leaves and status, and
//! the simulated outcome. The recording opens with a default layout (`garmentflow_viz::blueprint`).
//!
//! A frame the perception used is one whose mask came back from the segmenter (a camera faster
//! than the segmenter has frames nobody used); its images are logged when the mask arrives, from
//! the recent frames kept here. `viz_every` thins them: the images of every n-th used frame
//! (1, the default: all). Poses, states and status lines are logged as they come, text only when
//! it changes.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_config::hardware::RobotSettings;
use garmentflow_surface_variation::CloudIndex;
use garmentflow_types::CameraModel;
use garmentflow_viz::CellLog;
use nalgebra::{Point3, Translation3, Vector3};

use crate::args::{CameraArg, RobotArg};
use crate::message::cell::{read_garment, read_gripper_state, read_outcome, read_robot_state, read_status};
use crate::message::{self, bytes, frame_id, integer, no_grasp, read_cloud, read_grasp_pose, GraspPoseMessage};
use crate::runtime::{BuildContext, Launch, Node, Outbox, Port, Stage};

/// The node's declaration.
pub struct VizNode;

/// Arguments of `garmentflow node viz`.
#[derive(clap::Args, Debug)]
pub struct VizArgs {
    /// The rerun recording to write (.rrd) or a viewer to stream to (rerun+http://...).
    #[arg(long, env = "GARMENTFLOW_VIZ", default_value = "out/cell.rrd")]
    viz: String,
    /// Log the images of every n-th frame the perception used (1: every one).
    #[arg(long, env = "GARMENTFLOW_VIZ_EVERY", default_value_t = 1)]
    viz_every: u64,
    /// Replace a `.rrd` file that is already there (the node refuses to start otherwise). The
    /// shipped dataflows set it: their log is the last run's view, the tree log keeps every run.
    #[arg(
        long = "viz-force",
        env = "GARMENTFLOW_VIZ_FORCE",
        default_value_t = false,
        num_args = 0..=1,
        default_missing_value = "true",
        action = clap::ArgAction::Set,
        value_parser = clap::builder::FalseyValueParser::new()
    )]
    viz_force: bool,
    #[command(flatten)]
    camera: CameraArg,
    #[command(flatten)]
    robot: RobotArg,
}

impl Node for VizNode {
    const NAME: &'static str = "viz";
    const ABOUT: &'static str = "The visual log: whichever of its inputs the dataflow wires, into a rerun recording.";
    const INPUTS: &'static [Port] = &[
        Port { name: "depth", payload: "UInt16 W×H", about: "the camera's depth, kept until the perception has used the frame" },
        Port { name: "image", payload: "UInt8 W×H×3", about: "and its RGB image" },
        Port { name: "mask", payload: "UInt8 W×H", about: "the segmented region: its frame's images are logged with it" },
        Port { name: "region", payload: "UInt8 W×H", about: "the clustered region of the logged frames" },
        Port { name: "skeleton", payload: "UInt8 W×H", about: "the region's skeleton of the logged frames" },
        Port { name: "centre", payload: "UInt32 [u, v]", about: "the skeleton's centre of the logged frames" },
        Port { name: "cloud", payload: "Float64 M × 3", about: "the filtered cloud, coloured here by surface variation" },
        Port { name: "grasp_pose", payload: "Float64 [x, y, z, qx, qy, qz, qw]", about: "every grasp and pre-grasp" },
        Port { name: "robot_state", payload: "Float64 [q1 … q6]", about: "the arm's joint frames and tool pose" },
        Port { name: "gripper_state", payload: "Float64 [width]", about: "the fingers' opening" },
        Port { name: "garment", payload: "Float64 V × 3", about: "the simulated garments' mesh" },
        Port { name: "status", payload: "UInt8, empty", about: "the tree's phase, active leaves and status line, when they change" },
        Port { name: "outcome", payload: "UInt8, empty", about: "the physics' account, when it changes" },
    ];
    const OUTPUTS: &'static [Port] = &[];
    type Args = VizArgs;

    fn build(args: VizArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        let streamed = garmentflow_viz::streams_to_viewer(&args.viz);
        let target = if streamed || Path::new(&args.viz).is_absolute() {
            args.viz
        } else {
            ctx.path(Path::new(&args.viz)).to_string_lossy().into_owned()
        };
        if !streamed && Path::new(&target).exists() && !args.viz_force {
            eyre::bail!("{target}: already exists: set GARMENTFLOW_VIZ_FORCE (--viz-force) to replace it, or log elsewhere");
        }
        let stage = VizStage::open(&target, args.camera.load(ctx)?, args.robot.load(ctx)?, args.viz_every)?;
        Ok(Launch::Stage(Box::new(stage)))
    }

    fn check(args: &VizArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        Ok(vec![args.camera.check(ctx)?, args.robot.check(ctx)?])
    }
}

/// Recent camera frames kept for the perception to use (a few frames' worth of its latency).
const REMEMBERED: usize = 16;

/// A recent camera frame: its number on the log's `frame` sequence, capture time and images.
struct CameraFrame {
    id: String,
    number: i64,
    timestamp_ns: i64,
    depth: Option<(MetadataParameters, DoraArray)>,
    image: Option<(MetadataParameters, DoraArray)>,
    /// Its images are in the log.
    logged: bool,
}

/// The viz node's stage.
pub struct VizStage {
    log: CellLog,
    robot: RobotSettings,
    image_every: u64,
    /// Camera frames seen, and frames the perception used.
    frames: i64,
    used: u64,
    recent: VecDeque<CameraFrame>,
    phase: String,
    active: Vec<String>,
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
            used: 0,
            recent: VecDeque::new(),
            phase: String::new(),
            active: Vec::new(),
            status: String::new(),
            outcome: String::new(),
        })
    }

    /// The kept frame of `meta`, a new one (the log moved on to it) if unseen.
    fn camera_frame(&mut self, meta: &MetadataParameters) -> eyre::Result<&mut CameraFrame> {
        let id = frame_id(meta)?;
        if let Some(k) = self.recent.iter().position(|f| f.id == id) {
            return Ok(&mut self.recent[k]);
        }
        self.frames += 1;
        let timestamp_ns = integer(meta, message::TIMESTAMP).unwrap_or(0);
        self.log.at_frame(self.frames, timestamp_ns);
        if self.recent.len() == REMEMBERED {
            self.recent.pop_front();
        }
        let frame = CameraFrame { id, number: self.frames, timestamp_ns, depth: None, image: None, logged: false };
        self.recent.push_back(frame);
        Ok(self.recent.back_mut().expect("just pushed"))
    }

    /// Logs with the log at the kept, logged frame of `meta` (then back at the latest): false,
    /// nothing logged, when that frame's images were not logged.
    fn at_logged_frame(
        &mut self,
        meta: &MetadataParameters,
        f: impl FnOnce(&mut CellLog) -> eyre::Result<()>,
    ) -> eyre::Result<bool> {
        let Ok(id) = frame_id(meta) else { return Ok(false) };
        let Some(frame) = self.recent.iter().find(|f| f.id == id && f.logged) else { return Ok(false) };
        self.log.at_frame(frame.number, frame.timestamp_ns);
        let done = f(&mut self.log);
        if let Some(latest) = self.recent.back() {
            self.log.at_frame(latest.number, latest.timestamp_ns);
        }
        done.map(|()| true)
    }

    /// The perception used the frame of `meta` (its mask came): log its images unless thinned.
    fn used_frame(&mut self, meta: &MetadataParameters) -> eyre::Result<()> {
        // Counted only for frames still kept (and once each): a mask of a frame that went unseen
        // takes no turn from the thinning.
        let Ok(id) = frame_id(meta) else { return Ok(()) };
        let Some(frame) = self.recent.iter_mut().find(|f| f.id == id && !f.logged) else { return Ok(()) };
        self.used += 1;
        if !(self.used - 1).is_multiple_of(self.image_every) {
            return Ok(());
        }
        frame.logged = true;
        let (depth, image) = (frame.depth.clone(), frame.image.clone());
        for (port, kept) in [("depth", depth), ("image", image)] {
            if let Some((m, data)) = kept {
                self.log_image(port, &m, &data)?;
            }
        }
        Ok(())
    }

    /// Logs a kept frame's `depth` or `image` at that frame.
    fn log_image(&mut self, port: &str, meta: &MetadataParameters, data: &DoraArray) -> eyre::Result<()> {
        self.at_logged_frame(meta, |log| {
            if port == "depth" {
                let d = message::read_depth(meta, data)?;
                let scale = match meta.get(message::DEPTH_SCALE) {
                    Some(Parameter::Float(s)) if *s > 0.0 => *s,
                    _ => garmentflow_types::camera::DEFAULT_DEPTH_SCALE,
                };
                log.depth(d.width, d.height, &d.data, scale)?;
            } else {
                let (w, h) = message::size(meta)?;
                log.rgb(w, h, bytes(data, "image")?)?;
            }
            Ok(())
        })?;
        Ok(())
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
            "depth" | "image" => {
                let frame = self.camera_frame(meta)?;
                let late = frame.logged;
                let kept = Some((meta.clone(), data.clone()));
                if id == "depth" {
                    frame.depth = kept;
                } else {
                    frame.image = kept;
                }
                // Its mask came first (the camera's frames can reach here after the segmenter's
                // answer): the frame is logged, so its image is too.
                if late {
                    self.log_image(id, meta, data)?;
                }
            }
            "mask" => {
                self.used_frame(meta)?;
                if no_grasp(meta).is_none() {
                    let (w, h) = message::size(meta)?;
                    let mask = bytes(data, id)?;
                    self.at_logged_frame(meta, |log| Ok(log.mask("mask", w, h, mask)?))?;
                }
            }
            "region" | "skeleton" => {
                if no_grasp(meta).is_none() {
                    let (w, h) = message::size(meta)?;
                    let mask = bytes(data, id)?;
                    self.at_logged_frame(meta, |log| Ok(log.mask(id, w, h, mask)?))?;
                }
            }
            "centre" => {
                if no_grasp(meta).is_none() {
                    let c = message::read_centre(data)?;
                    self.at_logged_frame(meta, |log| Ok(log.centre(c.u as f32, c.v as f32)?))?;
                }
            }
            "cloud" => {
                // Surface variation of every point, for the colours: the node computed it for
                // the candidates only, so the work is done here, for the logged frames alone.
                let logged = frame_id(meta).is_ok_and(|f| self.recent.iter().any(|r| r.id == f && r.logged));
                if logged {
                    let cloud = read_cloud(meta, data)?;
                    let points: Vec<Vector3<f64>> = cloud.points.iter().map(|p| Vector3::new(p[0], p[1], p[2])).collect();
                    let index = CloudIndex::new(&points);
                    let sv: Vec<f64> = (0..points.len() as u32)
                        .map(|i| index.score(i, cloud.neighbourhood_size).surface_variation)
                        .collect();
                    self.at_logged_frame(meta, |log| {
                        Ok(log.cloud(&cloud.points, &sv, &cloud.candidates, &cloud.neighbourhood, cloud.chosen)?)
                    })?;
                }
            }
            "grasp_pose" => {
                if let GraspPoseMessage::Grasp { pose, pre_grasp, .. } = read_grasp_pose(meta, data)? {
                    self.log.grasp(&pose, pre_grasp.map(|p| Point3::from(p.translation.vector)))?;
                }
            }
            "robot_state" => {
                let joints = read_robot_state(meta, data)?.joints;
                let frames = self.robot.envelope.arm.frames(&joints);
                // The last joint frame is the flange.
                let tool = frames[5] * Translation3::new(0.0, 0.0, self.robot.envelope.tool_length);
                self.log.arm(&frames)?;
                self.log.tool(&tool, &joints)?;
            }
            "gripper_state" => self.log.gripper(read_gripper_state(meta, data)?.width)?,
            "garment" => {
                let garment = read_garment(meta, data)?;
                self.log.garment(&garment.vertices, &garment.triangles)?;
            }
            "status" => {
                let status = read_status(meta);
                if status.phase != self.phase {
                    self.log.phase(&status.phase)?;
                    self.phase = status.phase.clone();
                }
                if status.active != self.active && !status.active.is_empty() {
                    self.log.text("tree/active", &status.active.join(", "), false)?;
                }
                self.active = status.active.clone();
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
