//! The `viz` node: everything the cell sees, decides and does, into a rerun recording
//! ([`garmentflow_viz::CellLog`]): camera frames, masks, the skeleton centre, grasp poses, the
//! tool pose from the arm's joints, the gripper, the tree's status and the simulated outcome.
//!
//! Images are heavy (a 640×480 depth + RGB + masks frame is ~2 MB before compression), so only
//! every `image_every`-th camera frame's images and masks are logged; poses, states and status
//! lines are logged as they come, text only when it changes.

use std::collections::VecDeque;
use std::path::PathBuf;

use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_config::hardware::RobotSettings;
use garmentflow_types::CameraModel;
use garmentflow_viz::CellLog;
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion};

use crate::cell::floats;
use crate::message::{self, frame_id, integer, no_grasp, string, Outbox};
use crate::Stage;

/// What the viz node is built from.
#[derive(Debug, Clone)]
pub struct VizSettings {
    /// An `.rrd` file to write, or a viewer's URL (`rerun+http://127.0.0.1:9876/proxy`).
    pub target: String,
    /// `config/camera.yaml`: the camera's pose and intrinsics.
    pub camera: PathBuf,
    /// `config/robot.yaml`: the kinematics and tool length that turn joints into the tool pose.
    pub robot: PathBuf,
    /// Log the images of every n-th camera frame (1: all).
    pub image_every: u64,
}

/// Frames whose images were logged, remembered so that their masks are logged too.
const REMEMBERED: usize = 16;

/// The viz node.
pub struct VizNode {
    log: CellLog,
    robot: RobotSettings,
    image_every: u64,
    frames: u64,
    current: String,
    logged_frames: VecDeque<String>,
    status: String,
    outcome: String,
}

impl VizNode {
    /// Opens the recording and logs the camera.
    pub fn open(s: &VizSettings) -> eyre::Result<Self> {
        if s.image_every == 0 {
            eyre::bail!("the viz node's image interval must be at least 1 frame");
        }
        let camera = CameraModel::from_yaml_file(&s.camera).map_err(|e| eyre::eyre!("{e}"))?;
        let robot = RobotSettings::from_file(&s.robot).map_err(|e| eyre::eyre!("{e}"))?;
        let log = CellLog::open(&s.target)?;
        log.camera(&camera)?;
        Ok(VizNode {
            log,
            robot,
            image_every: s.image_every,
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

    fn status_line(meta: &MetadataParameters) -> String {
        let phase = string(meta, "phase").unwrap_or_default();
        let active = string(meta, "active").unwrap_or_default();
        let attempt = integer(meta, "attempt").unwrap_or(0);
        let mut line = format!("{phase} [{active}] attempt {attempt}");
        if let Some(f) = string(meta, "last_failure").filter(|f| !f.is_empty()) {
            line += &format!("; last failure: {f}");
        }
        line
    }

    fn outcome_line(meta: &MetadataParameters) -> String {
        let flag = |k: &str| matches!(meta.get(k), Some(Parameter::Bool(true)));
        let held = integer(meta, "held_vertices").unwrap_or(0);
        format!(
            "held {held} vertices{}{}{}",
            if flag("on_region") { " on the region" } else { "" },
            if flag("grasped") { ", grasp succeeded" } else { "" },
            if flag("hung") { ", hangs on the peg" } else { "" }
        )
    }
}

fn bytes<'a>(data: &'a DoraArray, what: &str) -> eyre::Result<&'a [u8]> {
    data.try_into().map_err(|e| eyre::eyre!("{what} is not UInt8: {e}"))
}

/// `[x, y, z, qx, qy, qz, qw]` as a pose.
fn pose_of(v: &[f64]) -> Option<Isometry3<f64>> {
    let [x, y, z, qx, qy, qz, qw] = v else { return None };
    let q = Quaternion::new(*qw, *qx, *qy, *qz);
    (q.norm() > 1e-9).then(|| Isometry3::from_parts(Translation3::new(*x, *y, *z), UnitQuaternion::from_quaternion(q)))
}

impl Stage for VizNode {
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
                    let v: &[u32] = data.try_into().map_err(|e| eyre::eyre!("centre is not UInt32: {e}"))?;
                    if let [u, v] = v {
                        self.log.centre(*u as f32, *v as f32)?;
                    }
                }
            }
            "grasp_pose" => {
                if no_grasp(meta).is_none() {
                    let pose = pose_of(floats(data, "grasp_pose")?)
                        .ok_or_else(|| eyre::eyre!("grasp_pose is not [x, y, z, qx, qy, qz, qw]"))?;
                    let pre = match meta.get("pre_grasp") {
                        Some(Parameter::ListFloat(v)) => pose_of(v).map(|p| Point3::from(p.translation.vector)),
                        _ => None,
                    };
                    self.log.grasp(&pose, pre)?;
                }
            }
            "robot_state" => {
                let q = floats(data, "robot_state")?;
                let joints: [f64; 6] =
                    q.try_into().map_err(|_| eyre::eyre!("robot_state has {} joints, not 6", q.len()))?;
                let flange = self.robot.model.forward(&joints);
                let tool = flange * Translation3::new(0.0, 0.0, self.robot.envelope.tool_length);
                self.log.tool(&tool, &joints)?;
            }
            "gripper_state" => {
                if let [width] = floats(data, "gripper_state")? {
                    self.log.gripper(*width)?;
                }
            }
            "status" => {
                let line = Self::status_line(meta);
                if line != self.status {
                    let failed = string(meta, "phase").as_deref() == Some("failed");
                    self.log.text("tree/status", &line, failed)?;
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

impl Drop for VizNode {
    fn drop(&mut self) {
        // The recording must be complete however the node ends.
        let _ = self.log.flush();
    }
}
