//! `garmentflow grasp`: the perception pipeline on one frame, printed as one JSON object.
//!
//! Exit status: 0 with the JSON on stdout; 2 with `error: <reason>` when the scene allows no grasp;
//! 1 with `error: <file>: <problem>` when an input cannot be read or does not fit the others.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use garmentflow_camera::load_depth_frame;
use garmentflow_perception::{GraspEstimate, GraspParams, Strategy};
use garmentflow_segmenter::{MaskFile, Segmenter};
use serde::Serialize;

/// Arguments of `garmentflow grasp`.
#[derive(Args)]
pub struct GraspArgs {
    /// Depth PNG: 16-bit, one channel, metres = value × depth_scale, 0 = no data.
    #[arg(long, value_name = "D.png")]
    depth: PathBuf,
    /// Region mask PNG: 8-bit, nonzero = region.
    #[arg(long, value_name = "M.png")]
    mask: PathBuf,
    /// Camera YAML (ROS calibration format, plus depth_scale and extrinsics).
    #[arg(long, value_name = "C.yaml")]
    camera: PathBuf,
    /// Grasp strategy: ours, only-centering, only-surface-variation or centroid.
    #[arg(long, default_value = "ours", value_parser = parse_strategy_name)]
    strategy: String,
    /// Seed for the only-centering draw.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Add intermediate values under "debug".
    #[arg(long)]
    debug: bool,
}

fn parse_strategy_name(s: &str) -> Result<String, String> {
    s.parse::<Strategy>().map(|_| s.to_string())
}

/// Runs the command and maps the outcome to the exit status contract.
pub fn run(args: &GraspArgs) -> ExitCode {
    let strategy = Strategy::from_name(&args.strategy, args.seed).expect("validated by the argument parser");
    let frame = match load_depth_frame(&args.depth, &args.camera) {
        Ok(frame) => frame,
        Err(e) => return fail(1, &e.to_string()),
    };
    let mask = match MaskFile::new(&args.mask).segment(&frame.depth) {
        Ok(mask) => mask,
        Err(e) => return fail(1, &e.to_string()),
    };
    match GraspEstimate::compute(&frame.depth, &mask, &frame.camera, strategy, &GraspParams::default()) {
        Ok(estimate) => {
            let json = serde_json::to_string(&GraspReport::new(&estimate, args.debug)).expect("plain data serialises");
            let mut out = std::io::stdout().lock();
            if writeln!(out, "{json}").and_then(|_| out.flush()).is_err() {
                return ExitCode::from(1);
            }
            ExitCode::SUCCESS
        }
        Err(reason) => fail(2, &reason.to_string()),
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

impl GraspReport {
    fn new(e: &GraspEstimate, debug: bool) -> Self {
        let s = &e.stages;
        let pose = &e.pose;
        Self {
            strategy: e.strategy.name(),
            cluster_pixels: s.cluster_pixels,
            skeleton_pixels: s.skeleton.count(),
            center_px: [s.centre_px.u, s.centre_px.v],
            grasp: GraspJson {
                position_camera: arr(&pose.position_camera),
                position: arr(&pose.grasp.translation),
                rotation_xyzw: pose.rotation_xyzw(),
                approach: arr(&pose.approach),
                closing: arr(&pose.closing),
                surface_variation: e.chosen.surface_variation,
            },
            pre_grasp: PoseJson {
                position: arr(&pose.pre_grasp.translation),
                rotation_xyzw: pose.pre_grasp.rotation_xyzw(),
            },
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
