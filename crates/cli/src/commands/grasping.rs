//! `garmentflow eval grasping`: the paper's Table II in the simulated cell. Every scene of the
//! chosen scenarios and seeds is built once, photographed by the virtual D435i and saved; each
//! grasp strategy then starts from the same saved state, perceives the collar in the same frame
//! (the region profile's segmenter — `hsv` on the rendered RGB, whose collar is painted blue, or
//! the learned `onnx` U-Net on the depth — then the whole perception chain) and runs
//! the paper's grasp along its pose; the physics says whether the collar was lifted 0.4 m.
//! Scenes run in parallel, one per worker thread, each with its own MuJoCo model and data.
//!
//! The Predicted-Point baselines (B1 `predicted-point`, B2 `predicted-point-o`) perceive
//! differently: the point model (`--point-model`, trained with `training/ --task point`) finds the
//! tagged collar centre in the same depth frame, with no segmentation.

use std::path::PathBuf;

use garmentflow_config::segmenter::{RegionSegmenter, SegmenterInput};
use garmentflow_config::{RegionProfile, SegmenterConfig};
use garmentflow_perception::{GraspEstimate, PointGrasp, PointOrientation, Strategy};
use garmentflow_segmenter::point::OnnxPointModel;
use garmentflow_sim::render::render;
use garmentflow_sim::scenario::Scenario;
use garmentflow_sim::{script, CellLayout};
use garmentflow_types::rng::Rng;
use garmentflow_types::{DepthImage, InputError};
use nalgebra::{Isometry3, Translation3};

use super::workers::in_parallel;

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct GraspingEval {
    /// `config/sim.yaml`.
    pub layout: PathBuf,
    /// The region profile (its segmenter `hsv` or `onnx`).
    pub profile: PathBuf,
    /// Scenarios (`fd`, `cr1` … `cr4`).
    pub scenarios: Vec<String>,
    /// Seeds of each scenario.
    pub seeds: Vec<u64>,
    /// Strategies, by name: [`Strategy::NAMES`] and [`PointOrientation::NAMES`].
    pub strategies: Vec<String>,
    /// The point model of the Predicted-Point baselines (needed only for them).
    pub point_model: Option<PathBuf>,
    /// Worker threads.
    pub jobs: usize,
    /// How far past the perceived point the fingertips go along the approach, metres.
    pub insert_depth: f64,
    /// Lift height the grasp is judged at, metres.
    pub lift: f64,
}

/// One strategy's try on one scene.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Trial {
    /// Scenario name.
    pub scenario: String,
    /// Scene seed.
    pub seed: u64,
    /// Strategy name.
    pub strategy: String,
    /// The physics confirmed the region lifted.
    pub success: bool,
    /// What happened, in words.
    pub note: String,
}

/// A grasp method: one of the region strategies, or a Predicted-Point baseline.
#[derive(Debug, Clone, Copy)]
enum Method {
    Region(Strategy),
    Point(PointOrientation),
}

fn method(name: &str, seed: u64) -> Result<Method, String> {
    Strategy::from_name(name, seed)
        .map(Method::Region)
        .or_else(|| PointOrientation::from_name(name).map(Method::Point))
        .ok_or_else(|| {
            let known: Vec<&str> = Strategy::NAMES.iter().chain(&PointOrientation::NAMES).copied().collect();
            format!("unknown strategy `{name}` ({})", known.join(", "))
        })
}

fn isometry(p: &garmentflow_types::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(p.translation), p.rotation)
}

/// Every strategy on one scene.
fn scene_trials(
    e: &GraspingEval,
    layout: &CellLayout,
    profile: &RegionProfile,
    scenario: &str,
    seed: u64,
) -> Result<Vec<Trial>, String> {
    let (strategies, insert_depth, lift) = (&e.strategies, e.insert_depth, e.lift);
    let mut cell = Scenario::named(scenario, seed, None).and_then(|s| s.build(layout)).map_err(|e| e.to_string())?;
    let saved = cell.save();
    let frame = render(&cell, &mut Rng::new(seed));
    let cam = &layout.camera;
    let depth = DepthImage::borrowed(cam.width, cam.height, &frame.depth).ok_or("the frame's size is wrong")?;
    let mut segmenter = RegionSegmenter::open(profile, Some(1)).map_err(|e| e.to_string())?;
    let mask = match segmenter.input() {
        SegmenterInput::Depth => segmenter.segment_depth(&format!("{scenario}_{seed}"), &depth),
        SegmenterInput::Rgb => segmenter.segment_rgb(&frame.rgb, cam.width, cam.height),
    }
    .map_err(|e| e.to_string())?;
    // The point model's prediction, once per scene, when a baseline needs it.
    let predicted = match &e.point_model {
        Some(path) if strategies.iter().any(|s| PointOrientation::from_name(s).is_some()) => {
            let mut model = OnnxPointModel::open(path, 1).map_err(|e| e.to_string())?;
            Some(model.predict(&depth).map_err(|e| e.to_string())?)
        }
        _ => None,
    };
    let mut trials = Vec::new();
    for name in strategies {
        let trial = |success: bool, note: String| Trial {
            scenario: scenario.to_string(),
            seed,
            strategy: name.clone(),
            success,
            note,
        };
        let pose = match method(name, seed)? {
            Method::Region(strategy) => {
                GraspEstimate::compute(&depth, &mask, cam, strategy, &profile.grasp).map(|e| e.pose)
            }
            Method::Point(orientation) => match predicted.flatten() {
                None => {
                    trials.push(trial(false, "no grasp: the point model found no tag".into()));
                    continue;
                }
                Some(p) => PointGrasp::compute(&depth, cam, p.pixel, orientation, &profile.grasp).map(|g| g.pose),
            },
        };
        let pose = match pose {
            Ok(p) => p,
            Err(e) => {
                trials.push(trial(false, format!("no grasp: {e}")));
                continue;
            }
        };
        cell.restore(&saved).map_err(|e| e.to_string())?;
        let (grasp, pre) = (isometry(&pose.grasp), isometry(&pose.pre_grasp));
        trials.push(match script::grasp_along(&mut cell, &grasp, &pre, insert_depth, lift) {
            Err(e) => trial(false, format!("not executed: {e}")),
            Ok(()) => {
                let g = cell.grasp_outcome(lift);
                let note = if g.success {
                    format!("{} vertices held on the region, lifted {:.2} m", g.held_vertices, g.lifted)
                } else if g.held_vertices == 0 {
                    "closed on nothing".into()
                } else if !g.on_region {
                    format!("{} vertices held, off the region", g.held_vertices)
                } else {
                    format!("held, lifted only {:.2} m", g.lifted)
                };
                trial(g.success, note)
            }
        });
    }
    Ok(trials)
}

/// Runs the evaluation; trials come back in scene order.
pub fn evaluate(e: &GraspingEval) -> Result<Vec<Trial>, InputError> {
    let layout = CellLayout::from_yaml_file(&e.layout)?;
    let profile = RegionProfile::from_file(&e.profile)?;
    if let SegmenterConfig::MaskFiles { .. } = profile.segmenter {
        return Err(InputError::new(
            &e.profile,
            "precomputed masks cannot segment new scenes: use a profile whose segmenter is `hsv` or `onnx`",
        ));
    }
    RegionSegmenter::open(&profile, Some(1))?; // the model loads, before the first scene
    for name in &e.strategies {
        if let Method::Point(_) = method(name, 0).map_err(|m| InputError::new(&e.profile, m))? {
            let Some(path) = &e.point_model else {
                return Err(InputError::new(&e.profile, format!("`{name}` needs a point model (--point-model)")));
            };
            OnnxPointModel::open(path, 1)?;
        }
    }
    for s in &e.scenarios {
        Scenario::named(s, 0, None).map_err(|m| InputError::new(&e.layout, m.to_string()))?;
    }
    let scenes: Vec<(String, u64)> =
        e.scenarios.iter().flat_map(|s| e.seeds.iter().map(move |&seed| (s.clone(), seed))).collect();
    let results = in_parallel(&scenes, e.jobs, |(scenario, seed)| {
        let r = scene_trials(e, &layout, &profile, scenario, *seed);
        eprintln!(
            "scene {scenario} seed {seed}: {}",
            match &r {
                Ok(t) => t
                    .iter()
                    .map(|t| format!("{} {}", t.strategy, if t.success { "ok" } else { "failed" }))
                    .collect::<Vec<_>>()
                    .join(", "),
                Err(m) => m.clone(),
            }
        );
        r
    });
    let mut trials = Vec::new();
    for ((scenario, seed), r) in scenes.iter().zip(results) {
        trials.extend(r.map_err(|m| InputError::new(&e.layout, format!("scene {scenario} seed {seed}: {m}")))?);
    }
    Ok(trials)
}

/// The success rates as a markdown table: strategies down, scenarios across, as Table II.
pub fn markdown(trials: &[Trial], scenarios: &[String], strategies: &[String]) -> String {
    let rate = |f: &dyn Fn(&Trial) -> bool| {
        let n = trials.iter().filter(|t| f(t)).count();
        let ok = trials.iter().filter(|t| f(t) && t.success).count();
        if n == 0 {
            "—".to_string()
        } else {
            format!("{:.0} % ({ok}/{n})", 100.0 * ok as f64 / n as f64)
        }
    };
    let mut out =
        format!("| method | {} | all |\n|---|{}---|\n", scenarios.join(" | "), "---|".repeat(scenarios.len()));
    for s in strategies {
        let mut row = format!("| {s} |");
        for sc in scenarios {
            row += &format!(" {} |", rate(&|t: &Trial| &t.strategy == s && &t.scenario == sc));
        }
        row += &format!(" {} |\n", rate(&|t: &Trial| &t.strategy == s));
        out += &row;
    }
    out
}
