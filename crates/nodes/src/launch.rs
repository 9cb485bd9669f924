//! Building a node by name from its settings and running it under dora.

use std::path::{Path, PathBuf};

use dora_node_api::DoraNode;
use garmentflow_config::{RegionProfile, SegmenterConfig};
use garmentflow_types::CameraModel;

use crate::camera::ReplayCamera;
use crate::cell::{ExecutiveNode, GripperNode, RobotNode};
use crate::pipeline::{Clusterer, PoseStage, Skeletoniser, SurfaceVariation};
use crate::recording::{run_replay, Recorder};
use crate::segmenter::{HsvTag, Learned, MaskFiles};
use crate::sim::{SimNode, SimSettings};
use crate::viz::{VizNode, VizSettings};
use crate::{run_stage, Stage};
use garmentflow_executive::ExecutiveConfig;
use garmentflow_segmenter::onnx::OnnxSegmenter;

/// The nodes this binary provides.
pub const NODES: [&str; 13] = [
    "camera",
    "segmenter",
    "clusterer",
    "skeletoniser",
    "surface-variation",
    "pose",
    "executive",
    "robot",
    "gripper",
    "record",
    "replay",
    "sim",
    "viz",
];

/// The inputs each node reads and the outputs it sends, as a dataflow must wire them.
pub fn ports(name: &str) -> Option<(&'static [&'static str], &'static [&'static str])> {
    Some(match name {
        "camera" => (&["tick"], &["image", "depth"]),
        "segmenter" => (&["image", "depth"], &["mask"]),
        "clusterer" => (&["mask"], &["region"]),
        "skeletoniser" => (&["region"], &["centre", "skeleton"]),
        "surface-variation" => (&["depth", "region", "centre"], &["grasp_region"]),
        "pose" => (&["grasp_region"], &["grasp_pose"]),
        "executive" => {
            (&["tick", "grasp_pose", "robot_state", "gripper_state"], &["robot_command", "gripper_command", "status"])
        }
        "robot" | "gripper" => (&["tick", "command"], &["state"]),
        "sim" => (
            &["tick", "robot_command", "gripper_command"],
            &["image", "depth", "robot_state", "gripper_state", "outcome"],
        ),
        "viz" => (
            &[
                "depth",
                "image",
                "mask",
                "region",
                "centre",
                "grasp_pose",
                "robot_state",
                "gripper_state",
                "status",
                "outcome",
            ],
            &[],
        ),
        _ => return None,
    })
}

/// What a node needs to know; each node reads the parts it uses.
#[derive(Debug, Clone, Default)]
pub struct NodeSettings {
    /// Region profile (`config/regions/<region>.yaml`).
    pub profile: Option<PathBuf>,
    /// Camera model (`config/camera.yaml`).
    pub camera: Option<PathBuf>,
    /// Recording folder for the replay camera.
    pub frames: Option<PathBuf>,
    /// Replay in a loop instead of once.
    pub looping: bool,
    /// Synthetic timestamp step of the replay, nanoseconds.
    pub period_ns: i64,
    /// record: the MCAP file to write.
    pub output: Option<PathBuf>,
    /// record: the dataflow file to attach to the recording.
    pub dataflow: Option<PathBuf>,
    /// replay: the MCAP file to play.
    pub recording: Option<PathBuf>,
    /// replay: the recorded node whose outputs to republish.
    pub source: Option<String>,
    /// replay: as fast as possible instead of at the recorded timing.
    pub fast: bool,
    /// replay: timing scale (1.0 = recorded timing, 0.5 = half speed).
    pub speed: f64,
    /// executive: `config/executive.yaml`.
    pub executive: Option<PathBuf>,
    /// robot: `config/robot.yaml`.
    pub robot: Option<PathBuf>,
    /// gripper: `config/gripper.yaml`.
    pub gripper: Option<PathBuf>,
    /// sim: the cell layout (`config/sim.yaml`).
    pub sim: Option<PathBuf>,
    /// sim: the scenario (`fd`, `cr1` … `cr4`).
    pub scenario: Option<String>,
    /// sim: the scenario's seed.
    pub seed: u64,
    /// sim: one catalogue garment for the whole scene.
    pub garment: Option<String>,
    /// sim: simulated time per tick, seconds.
    pub sim_step: f64,
    /// viz: the `.rrd` file to write or the viewer URL to stream to.
    pub viz: String,
    /// viz: log the images of every n-th camera frame.
    pub viz_every: u64,
    /// pose: log a line per frame (under dora; in-process runs leave it off).
    pub log_frames: bool,
}

impl NodeSettings {
    /// These settings with every relative path taken from `dir` (dora starts a node in its
    /// dataflow's folder; an in-process run has to say so).
    pub fn relative_to(mut self, dir: &Path) -> Self {
        for p in [
            &mut self.profile,
            &mut self.camera,
            &mut self.frames,
            &mut self.output,
            &mut self.dataflow,
            &mut self.recording,
            &mut self.executive,
            &mut self.robot,
            &mut self.gripper,
            &mut self.sim,
        ]
        .into_iter()
        .flatten()
        {
            if p.is_relative() {
                *p = dir.join(&*p);
            }
        }
        if !self.viz.contains("://") && Path::new(&self.viz).is_relative() {
            self.viz = dir.join(&self.viz).to_string_lossy().into_owned();
        }
        self
    }
}

fn need<'a>(value: &'a Option<PathBuf>, flag: &str, node: &str) -> eyre::Result<&'a PathBuf> {
    value.as_ref().ok_or_else(|| eyre::eyre!("node `{node}` needs {flag}"))
}

/// Builds node `name`'s stage from its settings (this reads and checks every file it needs, so
/// configuration errors surface before the node joins the dataflow).
pub fn build_stage(name: &str, s: &NodeSettings) -> eyre::Result<Box<dyn Stage>> {
    let profile = || -> eyre::Result<RegionProfile> {
        RegionProfile::from_file(need(&s.profile, "--profile", name)?).map_err(|e| eyre::eyre!("{e}"))
    };
    let camera = || -> eyre::Result<CameraModel> {
        CameraModel::from_yaml_file(need(&s.camera, "--camera", name)?).map_err(|e| eyre::eyre!("{e}"))
    };
    Ok(match name {
        "camera" => Box::new(
            ReplayCamera::open(need(&s.frames, "--frames", name)?, camera()?, s.looping, s.period_ns)
                .map_err(|e| eyre::eyre!("{e}"))?,
        ),
        "segmenter" => match profile()? {
            RegionProfile { segmenter: SegmenterConfig::MaskFiles { dir }, .. } => Box::new(MaskFiles { dir }),
            RegionProfile { segmenter: SegmenterConfig::Hsv, tag_colour, .. } => Box::new(HsvTag { range: tag_colour }),
            RegionProfile { segmenter: SegmenterConfig::Onnx { model, threads }, .. } => {
                Box::new(Learned { segmenter: OnnxSegmenter::open(&model, threads).map_err(|e| eyre::eyre!("{e}"))? })
            }
        },
        "clusterer" => Box::new(Clusterer { distance_threshold: profile()?.grasp.cluster_distance }),
        "skeletoniser" => Box::new(Skeletoniser),
        "surface-variation" => {
            let p = profile()?;
            Box::new(SurfaceVariation::new(camera()?, p.strategy, p.grasp))
        }
        "pose" => Box::new(PoseStage {
            camera: camera()?,
            pre_grasp_offset: profile()?.grasp.pre_grasp_offset,
            log_frames: s.log_frames,
        }),
        "executive" => Box::new(ExecutiveNode::open(need(&s.executive, "--executive", name)?)?),
        "robot" => Box::new(RobotNode::open(need(&s.robot, "--robot", name)?)?),
        "gripper" => Box::new(GripperNode::open(need(&s.gripper, "--gripper", name)?)?),
        "sim" => {
            // The grasp is judged at the executive's lift height when its file is given.
            let lift_height = match &s.executive {
                Some(path) => ExecutiveConfig::from_yaml_file(path).map_err(|e| eyre::eyre!("{e}"))?.lift_height,
                None => 0.4,
            };
            let settings = SimSettings {
                layout: need(&s.sim, "--sim", name)?.clone(),
                robot: need(&s.robot, "--robot", name)?.clone(),
                scenario: s.scenario.clone().unwrap_or_else(|| "fd".into()),
                seed: s.seed,
                garment: s.garment.clone(),
                period: s.sim_step,
                lift_height,
            };
            Box::new(SimNode::open(&settings)?)
        }
        "viz" => Box::new(VizNode::open(&VizSettings {
            target: s.viz.clone(),
            camera: need(&s.camera, "--camera", name)?.clone(),
            robot: need(&s.robot, "--robot", name)?.clone(),
            image_every: s.viz_every,
        })?),
        "record" => Box::new(Recorder::create(need(&s.output, "--output", name)?, s.dataflow.as_deref())?),
        other => eyre::bail!("unknown node `{other}` (this binary provides {})", NODES.join(", ")),
    })
}

/// Runs node `name` in the dataflow that started this process.
pub fn run_node(name: &str, settings: &NodeSettings) -> eyre::Result<()> {
    if name == "replay" {
        let recording = need(&settings.recording, "--recording", name)?;
        let source = settings.source.as_deref().ok_or_else(|| eyre::eyre!("node `replay` needs --source"))?;
        let (node, events) = DoraNode::init_from_env().map_err(|e| eyre::eyre!("cannot join the dataflow: {e}"))?;
        if !(settings.speed.is_finite() && settings.speed > 0.0) {
            eyre::bail!("--speed must be positive, got {}", settings.speed);
        }
        let speed = (!settings.fast).then_some(settings.speed);
        return run_replay(node, events, recording, source, speed);
    }
    let stage = build_stage(name, settings)?;
    let (node, events) = DoraNode::init_from_env().map_err(|e| eyre::eyre!("cannot join the dataflow: {e}"))?;
    run_stage(stage, node, events)
}
