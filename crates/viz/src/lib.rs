//! The cell's visual log: what the camera saw, what perception made of it, where the tool went
//! and what the behaviour tree and the simulated physics said, as one rerun recording.
//!
//! [`CellLog`] writes to an `.rrd` file (open it with `rerun cell.rrd`) or streams to a running
//! viewer (`rerun+http://…/proxy`). Entities, all in the robot base frame (metres, z up):
//!
//! | entity | archetypes | from |
//! |---|---|---|
//! | `world/camera` | Transform3D, Pinhole (static) | `config/camera.yaml` |
//! | `world/camera/depth`, `world/camera/rgb` | DepthImage, Image | camera frames |
//! | `world/camera/mask`, `world/camera/region` | SegmentationImage | segmenter, clusterer |
//! | `world/camera/centre` | Points2D | skeletoniser |
//! | `world/grasp`, `world/grasp/axes` | Transform3D, Arrows3D (approach, closing) | pose |
//! | `world/grasp/pre_grasp` | Points3D | pose |
//! | `world/tool` | Transform3D, Arrows3D, Scalars (joint angles under `robot/joints/…`) | arm state |
//! | `robot/gripper_width` | Scalars | gripper state |
//! | `tree/status`, `sim/outcome` | TextLog | executive, simulated cell |
//!
//! Every message is logged on the `capture` timeline (the latest camera timestamp, so that poses
//! and states line up with the frame they follow) and on the `frame` sequence.

use std::collections::BTreeSet;
use std::io::BufReader;
use std::path::Path;

use garmentflow_types::CameraModel;
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use rerun::{
    Arrows3D, ChannelDatatype, ColorModel, DepthImage, Image, ImageFormat, Pinhole, Points2D, Points3D,
    RecordingStream, RecordingStreamBuilder, Scalars, SegmentationImage, TextLog, Transform3D,
};

pub mod overlay;
pub use overlay::{register_font, GraspOverlay};

/// Application id of the recordings (the viewer groups recordings by it).
pub const APP_ID: &str = "garmentflow";

/// Errors of the visual log, with what was being logged.
#[derive(Debug)]
pub struct VizError(pub String);

impl std::fmt::Display for VizError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for VizError {}

fn err(what: &str, e: impl std::fmt::Display) -> VizError {
    VizError(format!("{what}: {e}"))
}

/// The visual log of one run of the cell.
pub struct CellLog {
    rec: RecordingStream,
    frame: i64,
    capture_ns: i64,
}

impl CellLog {
    /// Opens the log at `target`: a URL (`rerun+http://127.0.0.1:9876/proxy`) streams to a viewer,
    /// anything else is an `.rrd` file to write (its folder is created).
    pub fn open(target: &str) -> Result<Self, VizError> {
        let builder = RecordingStreamBuilder::new(APP_ID);
        let rec = if target.starts_with("rerun+http://") || target.starts_with("rerun+https://") {
            builder.connect_grpc_opts(target.to_string()).map_err(|e| err(&format!("connecting to {target}"), e))?
        } else {
            let path = Path::new(target);
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| err(&format!("creating {}", dir.display()), e))?;
            }
            builder.save(path).map_err(|e| err(&format!("opening {target}"), e))?
        };
        Ok(CellLog { rec, frame: 0, capture_ns: 0 })
    }

    /// Logs the camera's pose and intrinsics (static: they hold for the whole run).
    pub fn camera(&self, camera: &CameraModel) -> Result<(), VizError> {
        let e = &camera.extrinsics;
        let q = e.rotation;
        let t = e.translation;
        self.rec
            .log_static("world/camera", &Transform3D::from_translation_rotation(vec3(&t), quat(&q)))
            .map_err(|e| err("logging the camera pose", e))?;
        let pinhole = Pinhole::from_focal_length_and_resolution(
            [camera.fx as f32, camera.fy as f32],
            [camera.width as f32, camera.height as f32],
        )
        .with_principal_point([camera.cx as f32, camera.cy as f32]);
        self.rec.log_static("world/camera", &pinhole).map_err(|e| err("logging the intrinsics", e))
    }

    /// Moves the log to a camera frame captured at `timestamp_ns`: what follows belongs to it.
    pub fn at_frame(&mut self, timestamp_ns: i64) {
        self.frame += 1;
        self.capture_ns = timestamp_ns;
        self.stamp();
    }

    fn stamp(&self) {
        self.rec.set_time_sequence("frame", self.frame);
        self.rec.set_timestamp_nanos_since_epoch("capture", self.capture_ns);
    }

    /// A raw depth frame (`depth_scale` metres per unit).
    pub fn depth(&self, width: u32, height: u32, depth: &[u16], depth_scale: f64) -> Result<(), VizError> {
        check_len("depth", width, height, 1, depth.len())?;
        let bytes: Vec<u8> = depth.iter().flat_map(|d| d.to_le_bytes()).collect();
        let image = DepthImage::from_gray16(bytes, [width, height]).with_meter((1.0 / depth_scale) as f32);
        self.stamp();
        self.rec.log("world/camera/depth", &image).map_err(|e| err("logging a depth frame", e))
    }

    /// An RGB frame, 3 bytes per pixel.
    pub fn rgb(&self, width: u32, height: u32, rgb: &[u8]) -> Result<(), VizError> {
        check_len("rgb", width, height, 3, rgb.len())?;
        let image =
            Image::from_color_model_and_bytes(rgb.to_vec(), [width, height], ColorModel::RGB, ChannelDatatype::U8);
        self.stamp();
        self.rec.log("world/camera/rgb", &image).map_err(|e| err("logging an RGB frame", e))
    }

    /// A 0 / 255 mask as a segmentation layer (class 1 where set) at `entity` under the camera:
    /// `mask` (segmenter) or `region` (clusterer).
    pub fn mask(&self, entity: &str, width: u32, height: u32, mask: &[u8]) -> Result<(), VizError> {
        check_len(entity, width, height, 1, mask.len())?;
        let classes: Vec<u8> = mask.iter().map(|&m| u8::from(m > 0)).collect();
        let image = SegmentationImage::new(classes, ImageFormat::segmentation([width, height], ChannelDatatype::U8));
        self.stamp();
        self.rec.log(format!("world/camera/{entity}"), &image).map_err(|e| err("logging a mask", e))
    }

    /// A tool-like frame at `entity` (base frame) with its approach and closing arrows.
    fn frame_with_axes(&self, entity: &str, pose: &Isometry3<f64>) -> Result<(), VizError> {
        let t = Transform3D::from_translation_rotation(vec3(&pose.translation.vector), quat(&pose.rotation));
        self.rec.log(entity, &t).map_err(|e| err(&format!("logging {entity}"), e))?;
        self.rec.log(format!("{entity}/axes"), &tool_axes()).map_err(|e| err(&format!("logging {entity}'s axes"), e))
    }

    /// The skeleton's centre, pixels.
    pub fn centre(&self, u: f32, v: f32) -> Result<(), VizError> {
        self.stamp();
        self.rec
            .log("world/camera/centre", &Points2D::new([(u, v)]).with_radii([4.0]))
            .map_err(|e| err("logging the centre", e))
    }

    /// A grasp pose (fingertips, base frame) with its pre-grasp position.
    pub fn grasp(&self, pose: &Isometry3<f64>, pre_grasp: Option<Point3<f64>>) -> Result<(), VizError> {
        self.stamp();
        self.frame_with_axes("world/grasp", pose)?;
        if let Some(p) = pre_grasp {
            self.rec
                .log("world/grasp/pre_grasp", &Points3D::new([point_in(pose, &p)]).with_radii([0.006]))
                .map_err(|e| err("logging the pre-grasp", e))?;
        }
        Ok(())
    }

    /// The tool (fingertip) pose the arm's joints give, and the joints themselves.
    pub fn tool(&self, pose: &Isometry3<f64>, joints: &[f64]) -> Result<(), VizError> {
        self.stamp();
        self.frame_with_axes("world/tool", pose)?;
        for (k, q) in joints.iter().enumerate() {
            self.rec
                .log(format!("robot/joints/q{}", k + 1), &Scalars::new([*q]))
                .map_err(|e| err("logging a joint", e))?;
        }
        Ok(())
    }

    /// The gripper's opening, metres.
    pub fn gripper(&self, width: f64) -> Result<(), VizError> {
        self.stamp();
        self.rec.log("robot/gripper_width", &Scalars::new([width])).map_err(|e| err("logging the gripper", e))
    }

    /// A line of text under `entity` (`tree/status`, `sim/outcome`).
    pub fn text(&self, entity: &str, line: &str, warning: bool) -> Result<(), VizError> {
        self.stamp();
        let log = TextLog::new(line).with_level(if warning { "WARN" } else { "INFO" });
        self.rec.log(entity, &log).map_err(|e| err("logging a text line", e))
    }

    /// Writes out everything logged so far.
    pub fn flush(&self) -> Result<(), VizError> {
        self.rec.flush_blocking().map_err(|e| err("flushing the log", e))
    }
}

/// The entity paths (`/world/camera/depth` …) of every data chunk in the `.rrd` file at `path`,
/// read with rerun's own decoder: what a viewer opening the file will show.
pub fn recorded_entities(path: &Path) -> Result<BTreeSet<String>, VizError> {
    let what = format!("reading {}", path.display());
    let file = std::fs::File::open(path).map_err(|e| err(&what, e))?;
    let mut out = BTreeSet::new();
    for msg in re_log_encoding::DecoderApp::decode_eager(BufReader::new(file)).map_err(|e| err(&what, e))? {
        if let re_log_types::LogMsg::ArrowMsg(_, arrow) = msg.map_err(|e| err(&what, e))? {
            let chunk = re_chunk::Chunk::from_arrow_msg(&arrow).map_err(|e| err(&what, e))?;
            out.insert(chunk.entity_path().to_string());
        }
    }
    Ok(out)
}

/// The tool's approach (z, blue) and closing (x, red) axes, 8 cm long, in the tool frame.
fn tool_axes() -> Arrows3D {
    Arrows3D::from_vectors([[0.0, 0.0, 0.08], [0.08, 0.0, 0.0]])
        .with_colors([[40, 90, 255], [230, 50, 50]])
        .with_labels(["approach", "closing"])
}

fn point_in(frame: &Isometry3<f64>, p: &Point3<f64>) -> [f32; 3] {
    let local = frame.inverse_transform_point(p);
    [local.x as f32, local.y as f32, local.z as f32]
}

fn vec3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn quat(q: &UnitQuaternion<f64>) -> rerun::Quaternion {
    rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32])
}

fn check_len(what: &str, width: u32, height: u32, channels: usize, len: usize) -> Result<(), VizError> {
    let expected = width as usize * height as usize * channels;
    if len == expected {
        Ok(())
    } else {
        Err(VizError(format!("{what}: {len} values for a {width}×{height}×{channels} image ({expected} expected)")))
    }
}
