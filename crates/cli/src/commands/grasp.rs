//! `garmentflow grasp`: the perception pipeline on one frame, printed as one JSON object.
//!
//! The region comes from a mask file (`--mask`), from the learned U-Net run on the depth image
//! (`--model`), or from a region profile's segmenter (`--profile`, which also gives the strategy
//! and the pipeline's parameters, as the dataflow's nodes use them); the Predicted-Point
//! baselines (`--strategy predicted-point|predicted-point-o`) take the point model's prediction
//! (`--point-model`) instead of a region.
//!
//! Exit status: 0 with the JSON on stdout; 2 with `error: <reason>` when the scene allows no grasp;
//! 1 with `error: <file>: <problem>` when an input cannot be read or does not fit the others.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use garmentflow_camera::{load_depth_frame, DepthFrame};
use garmentflow_config::segmenter::{RegionSegmenter, SegmenterInput};
use garmentflow_config::RegionProfile;
use garmentflow_perception::{GraspEstimate, GraspParams, GraspPose, PointGrasp, PointOrientation, Strategy};
use garmentflow_segmenter::onnx::OnnxSegmenter;
use garmentflow_segmenter::point::{OnnxPointModel, PredictedPoint};
use garmentflow_segmenter::{MaskFile, Segmenter};
use garmentflow_types::png_io::{read_png, Channels, Samples};
use garmentflow_types::{Mask, Pixel, Point3};
use garmentflow_viz::GraspOverlay;
use serde::Serialize;

/// Arguments of `garmentflow grasp`.
#[derive(Args)]
pub struct GraspArgs {
    /// Depth PNG: 16-bit, one channel, metres = value × depth_scale, 0 = no data.
    #[arg(long, value_name = "D.png")]
    depth: PathBuf,
    /// Region mask PNG: 8-bit, nonzero = region.
    #[arg(long, value_name = "M.png", conflicts_with = "model")]
    mask: Option<PathBuf>,
    /// Segment the region from the depth with this U-Net (`.onnx`, its `.json` sidecar beside it;
    /// needs ORT_DYLIB_PATH) instead of reading a mask.
    #[arg(long, value_name = "U.onnx")]
    model: Option<PathBuf>,
    /// The Predicted-Point baselines' point model (`.onnx` and sidecar), for their strategies.
    #[arg(long, value_name = "P.onnx")]
    point_model: Option<PathBuf>,
    /// A region profile (config/regions/<region>.yaml): its segmenter finds the region when
    /// neither --mask nor --model is given, and its strategy (unless --strategy) and pipeline
    /// parameters are used instead of the defaults.
    #[arg(long, value_name = "P.yaml")]
    profile: Option<PathBuf>,
    /// The RGB PNG taken with the depth (8-bit RGB), for a profile whose segmenter is `hsv`.
    #[arg(long, value_name = "I.png")]
    rgb: Option<PathBuf>,
    /// Camera YAML (ROS calibration format, plus depth_scale and extrinsics).
    #[arg(long, value_name = "C.yaml")]
    camera: PathBuf,
    /// Grasp strategy: ours, only-centering, only-surface-variation, centroid, or the baselines
    /// predicted-point (top-down) and predicted-point-o (PCA orientation). Default: the
    /// profile's, else ours.
    #[arg(long, value_parser = parse_strategy_name)]
    strategy: Option<String>,
    /// Seed for the only-centering draw.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// ONNX Runtime intra-op threads for `--model` and `--point-model`.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Add intermediate values under "debug".
    #[arg(long)]
    debug: bool,
    /// Also draw what perception made of the frame over its depth image into this PNG: the mask,
    /// the kept region, the skeleton and its centre, the candidates, the grasp point and the
    /// gripper's axes, with a legend (folders created). Written when a grasp is found (exit 0).
    #[arg(long, value_name = "OUT.png")]
    overlay: Option<PathBuf>,
    /// Replace an --overlay file that already exists (refused otherwise, before any work).
    #[arg(long, requires = "overlay")]
    force: bool,
}

fn parse_strategy_name(s: &str) -> Result<String, String> {
    if PointOrientation::from_name(s).is_some() {
        return Ok(s.to_string());
    }
    s.parse::<Strategy>().map(|_| s.to_string())
}

/// Runs the command and maps the outcome to the exit status contract.
pub fn run(args: &GraspArgs) -> ExitCode {
    if let Err(e) = garmentflow_types::refuse_existing(&args.overlay, args.force) {
        return fail(1, &e.to_string());
    }
    let frame = match load_depth_frame(&args.depth, &args.camera) {
        Ok(frame) => frame,
        Err(e) => return fail(1, &e.to_string()),
    };
    let profile = match args.profile.as_deref().map(RegionProfile::from_file).transpose() {
        Ok(profile) => profile,
        Err(e) => return fail(1, &e.to_string()),
    };
    let params = profile.as_ref().map_or_else(GraspParams::default, |p| p.grasp.clone());
    let strategy_name = match (&args.strategy, &profile) {
        (Some(name), _) => name.clone(),
        (None, Some(p)) => p.strategy.name().to_string(),
        (None, None) => "ours".to_string(),
    };
    let report = if let Some(orientation) = PointOrientation::from_name(&strategy_name) {
        let Some(path) = &args.point_model else {
            return fail(1, &format!("--strategy {strategy_name} needs --point-model"));
        };
        let predicted = match OnnxPointModel::open(path, args.threads).and_then(|mut m| m.predict(&frame.depth)) {
            Ok(Some(p)) => p,
            Ok(None) => return fail(2, &format!("{}: the point model found no tag", path.display())),
            Err(e) => return fail(1, &e.to_string()),
        };
        match PointGrasp::compute(&frame.depth, &frame.camera, predicted.pixel, orientation, &params) {
            Ok(g) => {
                if let Some(path) = &args.overlay {
                    let none = Mask::empty(frame.depth.width, frame.depth.height);
                    let caption = format!(
                        "{strategy_name}: predicted ({:.0}, {:.0}) p {:.2}; {}",
                        predicted.u,
                        predicted.v,
                        predicted.probability,
                        grasp_caption(&g.pose, g.chosen.surface_variation)
                    );
                    let marks =
                        Marks { centre: (g.depth_px, "predicted point"), candidates: (g.points.clone(), "patch") };
                    let picture = overlay(&frame, None, &none, &none, marks, &g.pose, caption);
                    if let Err(e) = write_overlay(&picture, path) {
                        return fail(1, &e);
                    }
                }
                serde_json::to_string(&PointReport::new(&strategy_name, &predicted, &g))
            }
            Err(reason) => return fail(2, &reason.to_string()),
        }
    } else {
        let strategy = match (&args.strategy, &profile) {
            (None, Some(p)) => p.strategy,
            _ => Strategy::from_name(&strategy_name, args.seed).expect("validated by the argument parser"),
        };
        let mask = match region_mask(args, profile.as_ref(), &frame.depth, &strategy_name) {
            Ok(mask) => mask,
            Err(e) => return fail(1, &e),
        };
        match GraspEstimate::compute(&frame.depth, &mask, &frame.camera, strategy, &params) {
            Ok(estimate) => {
                if let Some(path) = &args.overlay {
                    let s = &estimate.stages;
                    let candidates = s.cloud.candidates.iter().map(|&i| s.cloud.points[i as usize]).collect();
                    let caption = format!(
                        "{}: {} region px; {}",
                        estimate.strategy.name(),
                        s.cluster_pixels,
                        grasp_caption(&estimate.pose, estimate.chosen.surface_variation)
                    );
                    let marks = Marks { centre: (s.centre_px, "centre"), candidates: (candidates, "candidates") };
                    let picture = overlay(&frame, Some(&mask), &s.region, &s.skeleton, marks, &estimate.pose, caption);
                    if let Err(e) = write_overlay(&picture, path) {
                        return fail(1, &e);
                    }
                }
                serde_json::to_string(&GraspReport::new(&estimate, args.debug))
            }
            Err(reason) => return fail(2, &reason.to_string()),
        }
    };
    let json = report.expect("plain data serialises");
    let mut out = std::io::stdout().lock();
    if writeln!(out, "{json}").and_then(|_| out.flush()).is_err() {
        return ExitCode::from(1);
    }
    ExitCode::SUCCESS
}

fn grasp_caption(pose: &GraspPose, surface_variation: f64) -> String {
    let p = pose.grasp.translation;
    format!("grasp ({:.3}, {:.3}, {:.3}) m in the base frame, surface variation {surface_variation:.4}", p.x, p.y, p.z)
}

/// The points an overlay marks, each with its name in the legend.
struct Marks {
    centre: (Pixel, &'static str),
    candidates: (Vec<Point3>, &'static str),
}

/// The picture of one grasp; the pose's axes are turned from the base frame into the camera's.
fn overlay<'a>(
    frame: &'a DepthFrame,
    mask: Option<&'a Mask>,
    region: &'a Mask,
    skeleton: &'a Mask,
    marks: Marks,
    pose: &GraspPose,
    caption: String,
) -> GraspOverlay<'a> {
    let to_camera = frame.camera.extrinsics.rotation.inverse();
    GraspOverlay {
        camera: &frame.camera,
        depth: &frame.depth,
        mask,
        region,
        skeleton,
        centre: marks.centre.0,
        centre_name: marks.centre.1,
        candidates: marks.candidates.0,
        candidates_name: marks.candidates.1,
        grasp: pose.position_camera,
        approach: to_camera * pose.approach,
        closing: to_camera * pose.closing,
        caption,
    }
}

fn write_overlay(picture: &GraspOverlay, path: &std::path::Path) -> Result<(), String> {
    super::create_parent(path)?;
    picture.write_png(path).map_err(|e| e.to_string())
}

/// The region: the mask file, the U-Net's segmentation of the depth, or the profile's segmenter.
fn region_mask(
    args: &GraspArgs,
    profile: Option<&RegionProfile>,
    depth: &garmentflow_types::DepthImage,
    strategy: &str,
) -> Result<Mask, String> {
    match (&args.mask, &args.model, profile) {
        (Some(mask), _, _) => MaskFile::new(mask).segment(depth).map_err(|e| e.to_string()),
        (None, Some(model), _) => {
            OnnxSegmenter::open(model, args.threads).and_then(|mut m| m.segment(depth)).map_err(|e| e.to_string())
        }
        (None, None, Some(profile)) => {
            let mut segmenter = RegionSegmenter::open(profile, Some(args.threads)).map_err(|e| e.to_string())?;
            match segmenter.input() {
                SegmenterInput::Depth => {
                    let frame = args.depth.file_stem().unwrap_or_default().to_string_lossy();
                    segmenter.segment_depth(&frame, depth).map_err(|e| e.to_string())
                }
                SegmenterInput::Rgb => {
                    let Some(rgb) = &args.rgb else {
                        return Err("the profile's segmenter is hsv: it needs the RGB image (--rgb)".to_string());
                    };
                    let image = read_png(rgb).map_err(|e| e.to_string())?;
                    let Samples::U8(pixels) = image.samples else {
                        return Err(format!("{}: the RGB image must be 8-bit", rgb.display()));
                    };
                    if image.channels != Channels::Rgb || (image.width, image.height) != (depth.width, depth.height) {
                        return Err(format!("{}: the RGB image must be 8-bit RGB of the depth's size", rgb.display()));
                    }
                    segmenter.segment_rgb(&pixels, image.width, image.height).map_err(|e| e.to_string())
                }
            }
        }
        (None, None, None) => Err(format!("--strategy {strategy} needs the region: --mask, --model or --profile")),
    }
}

fn fail(code: u8, message: &str) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(code)
}

/// The JSON document printed on success; field order is the documented one.
#[derive(Serialize)]
struct GraspReport {
    strategy: &'static str,
    cluster_pixels: usize,
    skeleton_pixels: usize,
    center_px: [u32; 2],
    grasp: GraspJson,
    pre_grasp: PoseJson,
    #[serde(skip_serializing_if = "Option::is_none")]
    debug: Option<DebugJson>,
}

/// The JSON document of a Predicted-Point grasp.
#[derive(Serialize)]
struct PointReport {
    strategy: String,
    predicted_px: [f64; 2],
    probability: f64,
    depth_px: [u32; 2],
    grasp: GraspJson,
    pre_grasp: PoseJson,
}

impl PointReport {
    fn new(strategy: &str, p: &PredictedPoint, g: &PointGrasp) -> Self {
        Self {
            strategy: strategy.to_string(),
            predicted_px: [p.u, p.v],
            probability: p.probability,
            depth_px: [g.depth_px.u, g.depth_px.v],
            grasp: GraspJson::new(&g.pose, g.chosen.surface_variation),
            pre_grasp: PoseJson::new(&g.pose),
        }
    }
}

#[derive(Serialize)]
struct GraspJson {
    position_camera: [f64; 3],
    position: [f64; 3],
    rotation_xyzw: [f64; 4],
    approach: [f64; 3],
    closing: [f64; 3],
    surface_variation: f64,
}

#[derive(Serialize)]
struct PoseJson {
    position: [f64; 3],
    rotation_xyzw: [f64; 4],
}

#[derive(Serialize)]
struct DebugJson {
    clusters: usize,
    region_pixels: usize,
    centre_depth_px: [u32; 2],
    centre_point_camera: [f64; 3],
    raw_points: usize,
    voxel_points: usize,
    cloud_points: usize,
    candidates: Vec<u32>,
    chosen_index: u32,
    neighbourhood: Vec<u32>,
    eigenvalues: [f64; 3],
}

fn arr(p: &garmentflow_types::Point3) -> [f64; 3] {
    [p.x, p.y, p.z]
}

impl GraspJson {
    fn new(pose: &GraspPose, surface_variation: f64) -> Self {
        Self {
            position_camera: arr(&pose.position_camera),
            position: arr(&pose.grasp.translation),
            rotation_xyzw: pose.rotation_xyzw(),
            approach: arr(&pose.approach),
            closing: arr(&pose.closing),
            surface_variation,
        }
    }
}

impl PoseJson {
    fn new(pose: &GraspPose) -> Self {
        Self { position: arr(&pose.pre_grasp.translation), rotation_xyzw: pose.pre_grasp.rotation_xyzw() }
    }
}

impl GraspReport {
    fn new(e: &GraspEstimate, debug: bool) -> Self {
        let s = &e.stages;
        let pose = &e.pose;
        Self {
            strategy: e.strategy.name(),
            cluster_pixels: s.cluster_pixels,
            skeleton_pixels: s.skeleton.count(),
            center_px: [s.centre_px.u, s.centre_px.v],
            grasp: GraspJson::new(pose, e.chosen.surface_variation),
            pre_grasp: PoseJson::new(pose),
            debug: debug.then(|| DebugJson {
                clusters: s.clusters,
                region_pixels: s.region.count(),
                centre_depth_px: [s.cloud.centre_depth_px.u, s.cloud.centre_depth_px.v],
                centre_point_camera: arr(&s.cloud.centre_point),
                raw_points: s.cloud.raw_points,
                voxel_points: s.cloud.voxel_points,
                cloud_points: s.cloud.points.len(),
                candidates: s.cloud.candidates.clone(),
                chosen_index: e.chosen.index,
                neighbourhood: e.chosen.neighbourhood.clone(),
                eigenvalues: e.chosen.pca.eigenvalues,
            }),
        }
    }
}
