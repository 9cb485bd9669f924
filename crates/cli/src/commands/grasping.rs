//! `garmentflow eval grasping`: the paper's Table II in the simulated cell. Every scene of the
//! chosen scenarios and seeds is built once, photographed by the virtual D435i and saved; each
//! grasp strategy then starts from the same saved state, perceives the collar in the same frame
//! (the region profile's segmenter on the rendered RGB-D, the whole perception chain) and runs
//! the paper's grasp along its pose; the physics says whether the collar was lifted 0.4 m.
//! Scenes run in parallel, one per worker thread, each with its own MuJoCo model and data.

use std::path::PathBuf;

use garmentflow_config::{RegionProfile, SegmenterConfig};
use garmentflow_perception::{GraspEstimate, Strategy};
use garmentflow_segmenter::hsv_mask;
use garmentflow_sim::render::render;
use garmentflow_sim::rng::Rng;
use garmentflow_sim::scenario::Scenario;
use garmentflow_sim::{script, CellLayout};
use garmentflow_types::{DepthImage, InputError};
use nalgebra::{Isometry3, Translation3};

use super::workers::in_parallel;

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct GraspingEval {
    /// `config/sim.yaml`.
    pub layout: PathBuf,
    /// The region profile (its segmenter must be `hsv`: the simulated collar is painted blue).
    pub profile: PathBuf,
    /// Scenarios (`fd`, `cr1` … `cr4`).
    pub scenarios: Vec<String>,
    /// Seeds of each scenario.
    pub seeds: Vec<u64>,
    /// Strategies, by name.
    pub strategies: Vec<String>,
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

fn strategy(name: &str, seed: u64) -> Result<Strategy, String> {
    Strategy::from_name(name, seed).ok_or_else(|| format!("unknown strategy `{name}` ({})", Strategy::NAMES.join(", ")))
}

fn isometry(p: &garmentflow_types::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(p.translation), p.rotation)
}

/// Every strategy on one scene.
fn scene_trials(
    layout: &CellLayout,
    profile: &RegionProfile,
    scenario: &str,
    seed: u64,
    strategies: &[String],
    insert_depth: f64,
    lift: f64,
) -> Result<Vec<Trial>, String> {
    let mut cell = Scenario::named(scenario, seed, None).and_then(|s| s.build(layout)).map_err(|e| e.to_string())?;
    let saved = cell.save();
    let frame = render(&cell, &mut Rng::new(seed));
    let cam = &layout.camera;
    let depth = DepthImage::borrowed(cam.width, cam.height, &frame.depth).ok_or("the frame's size is wrong")?;
    let mask = hsv_mask(&frame.rgb, cam.width, cam.height, &profile.tag_colour).ok_or("the frame's size is wrong")?;
    let mut trials = Vec::new();
    for name in strategies {
        let trial = |success: bool, note: String| Trial {
            scenario: scenario.to_string(),
            seed,
            strategy: name.clone(),
            success,
            note,
        };
        let estimate = match GraspEstimate::compute(&depth, &mask, cam, strategy(name, seed)?, &profile.grasp) {
            Ok(e) => e,
            Err(e) => {
                trials.push(trial(false, format!("no grasp: {e}")));
                continue;
            }
        };
        cell.restore(&saved).map_err(|e| e.to_string())?;
        let (grasp, pre) = (isometry(&estimate.pose.grasp), isometry(&estimate.pose.pre_grasp));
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
    if !matches!(profile.segmenter, SegmenterConfig::Hsv) {
        return Err(InputError::new(
            &e.profile,
            "the simulated collar is painted blue: use a profile whose segmenter is `hsv`",
        ));
    }
    for name in &e.strategies {
        strategy(name, 0).map_err(|m| InputError::new(&e.profile, m))?;
    }
    for s in &e.scenarios {
        Scenario::named(s, 0, None).map_err(|m| InputError::new(&e.layout, m.to_string()))?;
    }
    let scenes: Vec<(String, u64)> =
        e.scenarios.iter().flat_map(|s| e.seeds.iter().map(move |&seed| (s.clone(), seed))).collect();
    let results = in_parallel(&scenes, e.jobs, |(scenario, seed)| {
        let r = scene_trials(&layout, &profile, scenario, *seed, &e.strategies, e.insert_depth, e.lift);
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
