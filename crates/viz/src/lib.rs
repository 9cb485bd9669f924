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
//! | `world/camera/mask`, `world/camera/region`, `world/camera/skeleton` | SegmentationImage | segmenter, clusterer, skeletoniser |
//! | `world/camera/centre` | Points2D | skeletoniser |
//! | `world/cloud` | Transform3D (static, the camera's pose) | `config/camera.yaml` |
//! | `world/cloud/points` | Points3D coloured by surface variation (dark purple low, yellow high) | surface variation |
//! | `world/cloud/candidates`, `world/cloud/neighbourhood`, `world/cloud/grasp_point` | Points3D | surface variation |
//! | `world/grasp`, `world/grasp/axes` | Transform3D, Arrows3D (approach, closing) | pose |
//! | `world/grasp/pre_grasp` | Points3D | pose |
//! | `world/arm/j1/…/j6` | Transform3D per joint frame (each relative to the one before), TransformAxes3D | arm state |
//! | `world/arm/links` | LineStrips3D through the joint frames | arm state |
//! | `world/tool` | Transform3D, Arrows3D, Scalars (joint angles under `robot/joints/…`) | arm state |
//! | `world/garment` | Mesh3D, base frame | simulated cell |
//! | `robot/gripper_width` | Scalars | gripper state |
//! | `tree/phase` | StateChange | executive |
//! | `tree/status`, `tree/active`, `sim/outcome` | TextLog | executive, simulated cell |
//!
//! Every message is logged on the `capture` timeline (the camera timestamp of the frame it
//! belongs to, or the latest one, so that poses and states line up with the frame they follow)
//! and on the `frame` sequence. [`CellLog::open`] sends a default blueprint ([`blueprint`]) so
//! the recording opens laid out.

use std::collections::BTreeSet;
use std::io::BufReader;
use std::path::Path;

use garmentflow_types::CameraModel;
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, Horizontal, Spatial2DView, Spatial3DView, StateTimelineView, Tabs, TextLogView,
    TimeSeriesView, Vertical,
};
use rerun::{
    Arrows3D, ChannelDatatype, ColorModel, DepthImage, Image, ImageFormat, LineStrips3D, Mesh3D, Pinhole, Points2D,
    Points3D, RecordingStream, RecordingStreamBuilder, Scalars, SegmentationImage, StateChange, TextLog, Transform3D,
    TransformAxes3D,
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
    /// The joint frames' axes are logged (static: they never change).
    arm_axes: bool,
}

/// Whether a log target is a viewer to stream to (`rerun+http(s)://…`) rather than a file.
pub fn streams_to_viewer(target: &str) -> bool {
    target.starts_with("rerun+http://") || target.starts_with("rerun+https://")
}

impl CellLog {
    /// Opens the log at `target`: a URL (`rerun+http://127.0.0.1:9876/proxy`) streams to a viewer,
    /// anything else is an `.rrd` file to write (its folder is created).
    pub fn open(target: &str) -> Result<Self, VizError> {
        let builder = RecordingStreamBuilder::new(APP_ID);
        let rec = if streams_to_viewer(target) {
            builder.connect_grpc_opts(target.to_string()).map_err(|e| err(&format!("connecting to {target}"), e))?
        } else {
            let path = Path::new(target);
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| err(&format!("creating {}", dir.display()), e))?;
            }
            builder.save(path).map_err(|e| err(&format!("opening {target}"), e))?
        };
        blueprint().send(&rec, BlueprintActivation::default()).map_err(|e| err("sending the blueprint", e))?;
        Ok(CellLog { rec, frame: 0, capture_ns: 0, arm_axes: false })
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
        self.rec.log_static("world/camera", &pinhole).map_err(|e| err("logging the intrinsics", e))?;
        // The cloud is in the camera's frame too, but not under the pinhole (whose children are
        // drawn in image space).
        self.rec
            .log_static("world/cloud", &Transform3D::from_translation_rotation(vec3(&t), quat(&q)))
            .map_err(|e| err("logging the cloud's frame", e))
    }

    /// Moves the log to camera frame number `frame`, captured at `timestamp_ns`: what follows
    /// belongs to it (frame numbers need not rise: a frame's images may follow later states).
    pub fn at_frame(&mut self, frame: i64, timestamp_ns: i64) {
        self.frame = frame;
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
    /// `mask` (segmenter), `region` (clusterer) or `skeleton` (skeletoniser).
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

    /// The filtered cloud of a frame (camera frame, metres) coloured by each point's surface
    /// variation (`surface_variation[i]`, dark purple at the frame's lowest, yellow at its highest), the
    /// candidates around the centre, the chosen point's neighbourhood and the chosen point
    /// (indices into `points`; out-of-range ones are an error).
    pub fn cloud(
        &self,
        points: &[[f64; 3]],
        surface_variation: &[f64],
        candidates: &[u32],
        neighbourhood: &[u32],
        chosen: u32,
    ) -> Result<(), VizError> {
        if surface_variation.len() != points.len() {
            return Err(VizError(format!(
                "cloud: {} surface variations for {} points",
                surface_variation.len(),
                points.len()
            )));
        }
        let pick = |indices: &[u32]| -> Result<Vec<[f32; 3]>, VizError> {
            indices
                .iter()
                .map(|&i| points.get(i as usize).map(|p| p.map(|c| c as f32)))
                .collect::<Option<_>>()
                .ok_or_else(|| VizError(format!("cloud: an index past its {} points", points.len())))
        };
        let (low, high) =
            surface_variation.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
        let colours =
            surface_variation.iter().map(|&v| sv_colour(if high > low { (v - low) / (high - low) } else { 0.0 }));
        self.stamp();
        let all = Points3D::new(points.iter().map(|p| p.map(|c| c as f32))).with_colors(colours).with_radii([0.0015]);
        self.rec.log("world/cloud/points", &all).map_err(|e| err("logging the cloud", e))?;
        let marked = [
            ("candidates", pick(candidates)?, [255, 255, 255], 0.0025),
            ("neighbourhood", pick(neighbourhood)?, [40, 200, 80], 0.0022),
            ("grasp_point", pick(&[chosen])?, [230, 30, 30], 0.005),
        ];
        for (entity, at, colour, radius) in marked {
            let points = Points3D::new(at).with_colors([colour]).with_radii([radius]);
            self.rec
                .log(format!("world/cloud/{entity}"), &points)
                .map_err(|e| err(&format!("logging the {entity}"), e))?;
        }
        Ok(())
    }

    /// The arm as a transform tree: `frames` are the base-frame poses of its joint frames 1…n
    /// (the last the flange), logged as `world/arm/j1/…/jn`, each relative to its parent, with
    /// their axes, and the links between them as one line.
    pub fn arm(&mut self, frames: &[Isometry3<f64>]) -> Result<(), VizError> {
        self.stamp();
        let mut path = String::from("world/arm");
        let mut parent = Isometry3::identity();
        for (k, frame) in frames.iter().enumerate() {
            path.push_str(&format!("/j{}", k + 1));
            let local = parent.inverse() * frame;
            let t = Transform3D::from_translation_rotation(vec3(&local.translation.vector), quat(&local.rotation));
            self.rec.log(path.as_str(), &t).map_err(|e| err("logging a joint frame", e))?;
            if !self.arm_axes {
                let axes = TransformAxes3D::new(0.05);
                self.rec.log_static(path.as_str(), &axes).map_err(|e| err("logging a joint's axes", e))?;
            }
            parent = *frame;
        }
        self.arm_axes = true;
        let strip: Vec<[f32; 3]> =
            std::iter::once([0.0; 3]).chain(frames.iter().map(|f| vec3(&f.translation.vector))).collect();
        let links = LineStrips3D::new([strip]).with_colors([[160, 160, 170]]).with_radii([0.02]);
        self.rec.log("world/arm/links", &links).map_err(|e| err("logging the arm's links", e))
    }

    /// The garment as the physics sees it: `vertices` in the base frame and the mesh's triangles
    /// (indices into `vertices`; out-of-range ones are an error).
    pub fn garment(&self, vertices: &[[f64; 3]], triangles: &[[u32; 3]]) -> Result<(), VizError> {
        if let Some(t) = triangles.iter().find(|t| t.iter().any(|&i| i as usize >= vertices.len())) {
            return Err(VizError(format!("garment: triangle {t:?} past its {} vertices", vertices.len())));
        }
        self.stamp();
        let mesh = Mesh3D::new(vertices.iter().map(|v| v.map(|c| c as f32)))
            .with_triangle_indices(triangles.iter().copied())
            .with_albedo_factor(0xB4_B4_C8_FF);
        self.rec.log("world/garment", &mesh).map_err(|e| err("logging the garment", e))
    }

    /// The tree's phase (`running`, `paused`, `succeeded` …) as a state on its timeline.
    pub fn phase(&self, phase: &str) -> Result<(), VizError> {
        self.stamp();
        self.rec.log("tree/phase", &StateChange::single(phase)).map_err(|e| err("logging the phase", e))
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

    /// A line of text under `entity` (`tree/status`, `tree/active`, `sim/outcome`).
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

/// The layout a recording opens with: the 3-D scene (cloud, grasp, arm, garment) beside the
/// camera's images, the tree's phase and text logs below, the joints and gripper in a tab.
pub fn blueprint() -> Blueprint {
    let scene = Spatial3DView::new("Cell").with_origin("/world");
    let camera = Tabs::new([
        Spatial2DView::new("Depth and perception").with_origin("/world/camera").into(),
        Spatial2DView::new("RGB").with_origin("/world/camera").with_contents(["/world/camera/rgb"]).into(),
    ]);
    let logs = Horizontal::new([
        StateTimelineView::new("Phase").with_contents(["/tree/phase"]).into(),
        TextLogView::new("Tree and physics").with_contents(["/tree/**", "/sim/**"]).into(),
        Tabs::new([
            TimeSeriesView::new("Joints").with_contents(["/robot/joints/**"]).into(),
            TimeSeriesView::new("Gripper").with_contents(["/robot/gripper_width"]).into(),
        ])
        .into(),
    ]);
    Blueprint::new(
        Vertical::new([Horizontal::new([scene.into(), camera.into()]).into(), logs.into()]).with_row_shares([3.0, 1.0]),
    )
}

/// Surface variation in [0, 1] → colour, dark purple through teal to yellow (a viridis-like ramp).
fn sv_colour(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 3] = [[68.0, 1.0, 84.0], [33.0, 145.0, 140.0], [253.0, 231.0, 37.0]];
    let t = t.clamp(0.0, 1.0) * 2.0;
    let (a, b, f) = if t < 1.0 { (STOPS[0], STOPS[1], t) } else { (STOPS[1], STOPS[2], t - 1.0) };
    [0, 1, 2].map(|c| (a[c] + (b[c] - a[c]) * f).round() as u8)
}

/// The entity paths (`/world/camera/depth` …) of every data chunk in the `.rrd` file at `path`,
/// read with rerun's own decoder: what a viewer opening the file will show.
pub fn recorded_entities(path: &Path) -> Result<BTreeSet<String>, VizError> {
    entities_of(path, re_log_types::StoreKind::Recording)
}

/// The entity paths of the blueprint the `.rrd` file at `path` carries (its layout: views and
/// containers under `/viewport`, `/view`, `/container` …); empty when it has none.
pub fn blueprint_entities(path: &Path) -> Result<BTreeSet<String>, VizError> {
    entities_of(path, re_log_types::StoreKind::Blueprint)
}

fn entities_of(path: &Path, kind: re_log_types::StoreKind) -> Result<BTreeSet<String>, VizError> {
    let what = format!("reading {}", path.display());
    let file = std::fs::File::open(path).map_err(|e| err(&what, e))?;
    let mut out = BTreeSet::new();
    for msg in re_log_encoding::DecoderApp::decode_eager(BufReader::new(file)).map_err(|e| err(&what, e))? {
        if let re_log_types::LogMsg::ArrowMsg(store, arrow) = msg.map_err(|e| err(&what, e))? {
            if store.kind() == kind {
                let chunk = re_chunk::Chunk::from_arrow_msg(&arrow).map_err(|e| err(&what, e))?;
                out.insert(chunk.entity_path().to_string());
            }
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
