//! Table II in the simulated cell. Every scene of the chosen scenarios and seeds is built once,
//! photographed by the virtual D435i and saved; each grasp method then starts from the same saved
//! state (a paired design), perceives in the same frame — the region profile's segmenter (`hsv`
//! on the rendered RGB, whose collar is painted blue, or the learned `onnx` U-Net on the depth)
//! and the whole chain — and runs the paper's grasp along its pose; the physics says whether the
//! region was lifted to the lift height. Scenes run in parallel, one per worker thread, each with
//! its own MuJoCo model and data.
//!
//! The Predicted-Point baselines (B1 `predicted-point`, B2 `predicted-point-o`) perceive
//! differently: the point model (trained with `training/ --task point`) finds the tagged collar
//! centre in the same depth frame, with no segmentation.

use std::path::PathBuf;
use std::time::Instant;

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

use crate::record::{shell_word, Benchmark, FailureClass, Outcome, Timings, TrialKey, TrialRecord};
use crate::BenchError;

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct GraspingEval {
    /// `config/sim.yaml`.
    pub layout: PathBuf,
    /// The region profile (its segmenter `hsv` or `onnx`).
    pub profile: PathBuf,
    /// Scenarios (`fd`, `cr1` … `cr4`).
    pub scenarios: Vec<String>,
    /// The garments the scenes are made of: one catalogue name, or a comma-separated pool each
    /// garment is drawn from (see [`Scenario::named`]); `None`: TS folded, shirts crumpled.
    pub garments: Option<String>,
    /// Seeds of each scenario.
    pub seeds: Vec<u64>,
    /// Methods, by name: [`Strategy::NAMES`] and [`PointOrientation::NAMES`].
    pub methods: Vec<String>,
    /// The point model of the Predicted-Point baselines (needed only for them).
    pub point_model: Option<PathBuf>,
    /// Worker threads.
    pub jobs: usize,
    /// How far past the perceived point the fingertips go along the approach, metres.
    pub insert_depth: f64,
    /// Lift height the grasp is judged at, metres.
    pub lift: f64,
}

/// A grasp method: one of the region strategies, or a Predicted-Point baseline.
#[derive(Debug, Clone, Copy)]
enum Method {
    Region(Strategy),
    Point(PointOrientation),
}

fn method(name: &str, seed: u64) -> Result<Method, BenchError> {
    Strategy::from_name(name, seed)
        .map(Method::Region)
        .or_else(|| PointOrientation::from_name(name).map(Method::Point))
        .ok_or_else(|| {
            let known: Vec<&str> = Strategy::NAMES.iter().chain(&PointOrientation::NAMES).copied().collect();
            BenchError::Choice(format!("unknown strategy `{name}` ({})", known.join(", ")))
        })
}

fn isometry(p: &garmentflow_types::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(p.translation), p.rotation)
}

impl GraspingEval {
    /// The command that reruns one method on one scene and prints its record.
    pub fn command(&self, scenario: &str, seed: u64, method: &str) -> String {
        let mut words: Vec<String> = ["garmentflow", "eval", "grasping"].map(String::from).into();
        let path = |p: &PathBuf| p.display().to_string();
        words.extend(["--layout".into(), path(&self.layout), "--profile".into(), path(&self.profile)]);
        words.extend(["--scenarios".into(), scenario.into(), "--first-seed".into(), seed.to_string()]);
        if let Some(g) = &self.garments {
            words.extend(["--garments".into(), g.clone()]);
        }
        words.extend(["--scenes".into(), "1".into(), "--strategies".into(), method.into()]);
        if let Some(m) = &self.point_model {
            words.extend(["--point-model".into(), path(m)]);
        }
        words.extend(["--insert-depth".into(), self.insert_depth.to_string(), "--lift".into(), self.lift.to_string()]);
        words.extend(["--jobs".into(), "1".into(), "--results".into(), "-".into()]);
        words.iter().map(|w| shell_word(w)).collect::<Vec<_>>().join(" ")
    }

    /// Checks every choice and file before the first scene: the layout, the profile (one that
    /// can segment new scenes), the models, the methods and the scenarios.
    pub fn check(&self) -> Result<(CellLayout, RegionProfile), BenchError> {
        let layout = CellLayout::from_yaml_file(&self.layout)?;
        let profile = RegionProfile::from_file(&self.profile)?;
        if let SegmenterConfig::MaskFiles { .. } = profile.segmenter {
            return Err(InputError::new(
                &self.profile,
                "precomputed masks cannot segment new scenes: use a profile whose segmenter is `hsv` or `onnx`",
            )
            .into());
        }
        RegionSegmenter::open(&profile, Some(1))?; // the model loads, before the first scene
        for name in &self.methods {
            if let Method::Point(_) = method(name, 0)? {
                let Some(path) = &self.point_model else {
                    return Err(BenchError::Choice(format!("`{name}` needs a point model (--point-model)")));
                };
                OnnxPointModel::open(path, 1)?;
            }
        }
        for s in &self.scenarios {
            Scenario::named(s, 0, self.garments.as_deref()).map_err(|m| BenchError::Choice(m.to_string()))?;
        }
        Ok((layout, profile))
    }

    /// Runs every method not in `done` on every scene (a scene whose methods are all done is not
    /// built), handing each scene's records to `each` as the scene finishes.
    pub fn run(
        &self,
        done: &std::collections::BTreeSet<TrialKey>,
        revision: &str,
        mut each: impl FnMut(Result<Vec<TrialRecord>, BenchError>),
    ) -> Result<(), BenchError> {
        let (layout, profile) = self.check()?;
        let profile_name = self.profile.display().to_string();
        let mut scenes: Vec<(String, u64, Vec<String>)> = Vec::new();
        // Seed by seed across the scenarios, so that a run stopped early (and resumed later)
        // has covered every configuration alike.
        for &seed in &self.seeds {
            for scenario in &self.scenarios {
                let garment = scene_garment(scenario, seed, self.garments.as_deref())?;
                let todo: Vec<String> = self
                    .methods
                    .iter()
                    .filter(|m| {
                        let key = (
                            Benchmark::Grasping,
                            m.to_string(),
                            scenario.clone(),
                            garment.clone(),
                            seed,
                            profile_name.clone(),
                        );
                        !done.contains(&key)
                    })
                    .cloned()
                    .collect();
                if !todo.is_empty() {
                    scenes.push((scenario.clone(), seed, todo));
                }
            }
        }
        crate::workers::each_in_parallel(
            &scenes,
            self.jobs,
            |(scenario, seed, methods)| self.scene(&layout, &profile, scenario, *seed, methods, revision),
            |_, r| each(r),
        );
        Ok(())
    }

    /// Every method of `methods` on one scene.
    fn scene(
        &self,
        layout: &CellLayout,
        profile: &RegionProfile,
        scenario: &str,
        seed: u64,
        methods: &[String],
        revision: &str,
    ) -> Result<Vec<TrialRecord>, BenchError> {
        let at = |e: &dyn std::fmt::Display| BenchError::Trial(format!("scene {scenario} seed {seed}: {e}"));
        let started = Instant::now();
        let scene = Scenario::named(scenario, seed, self.garments.as_deref()).map_err(|e| at(&e))?;
        let garment = scene.garments.iter().map(|g| g.name.as_str()).collect::<Vec<_>>().join("+");
        let mut cell = scene.build(layout).map_err(|e| at(&e))?;
        let saved = cell.save();
        let settled_at = cell.time();
        let frame = render(&cell, &mut Rng::new(seed));
        let cam = &layout.camera;
        let depth = DepthImage::borrowed(cam.width, cam.height, &frame.depth)
            .ok_or_else(|| at(&"the frame's size is wrong"))?;
        let mut segmenter = RegionSegmenter::open(profile, Some(1))?;
        let mask = match segmenter.input() {
            SegmenterInput::Depth => segmenter.segment_depth(&format!("{scenario}_{seed}"), &depth),
            SegmenterInput::Rgb => segmenter.segment_rgb(&frame.rgb, cam.width, cam.height),
        }
        .map_err(|e| at(&e))?;
        // The point model's prediction, once per scene, when a baseline needs it.
        let predicted = match &self.point_model {
            Some(path) if methods.iter().any(|s| PointOrientation::from_name(s).is_some()) => {
                let mut model = OnnxPointModel::open(path, 1)?;
                Some(model.predict(&depth).map_err(|e| at(&e))?)
            }
            _ => None,
        };
        // The scene's build and perception are shared by its methods: each carries an even share.
        let shared = started.elapsed().as_secs_f64() / methods.len() as f64;
        let mut records = Vec::new();
        for name in methods {
            let began = Instant::now();
            let record =
                |outcome: Outcome, failure: Option<FailureClass>, note: String, sim_s: f64, wall: f64| TrialRecord {
                    benchmark: Benchmark::Grasping,
                    method: name.clone(),
                    configuration: scenario.to_string(),
                    garment: garment.clone(),
                    seed,
                    profile: self.profile.display().to_string(),
                    outcome,
                    failure,
                    note,
                    timings: Timings { wall_s: shared + wall, sim_s },
                    revision: revision.to_string(),
                    command: self.command(scenario, seed, name),
                    run: None,
                };
            let failed = |class: FailureClass, note: String| {
                record(Outcome::Failure, Some(class), note, 0.0, began.elapsed().as_secs_f64())
            };
            let pose = match method(name, seed)? {
                Method::Region(strategy) => {
                    GraspEstimate::compute(&depth, &mask, cam, strategy, &profile.grasp).map(|e| e.pose)
                }
                Method::Point(orientation) => match predicted.flatten() {
                    None => {
                        records
                            .push(failed(FailureClass::NothingFound, "no grasp: the point model found no tag".into()));
                        continue;
                    }
                    Some(p) => PointGrasp::compute(&depth, cam, p.pixel, orientation, &profile.grasp).map(|g| g.pose),
                },
            };
            let pose = match pose {
                Ok(p) => p,
                Err(e) => {
                    records.push(failed(FailureClass::NothingFound, format!("no grasp: {e}")));
                    continue;
                }
            };
            cell.restore(&saved).map_err(|e| at(&e))?;
            let (grasp, pre) = (isometry(&pose.grasp), isometry(&pose.pre_grasp));
            let executed = script::grasp_along(&mut cell, &grasp, &pre, self.insert_depth, self.lift);
            let sim_s = cell.time() - settled_at;
            let wall = began.elapsed().as_secs_f64();
            records.push(match executed {
                Err(e) => {
                    record(Outcome::Failure, Some(FailureClass::Unreachable), format!("not executed: {e}"), sim_s, wall)
                }
                Ok(()) => {
                    let g = cell.grasp_outcome(self.lift);
                    if g.success {
                        let note = format!("{} vertices held on the region, lifted {:.2} m", g.held_vertices, g.lifted);
                        record(Outcome::Success, None, note, sim_s, wall)
                    } else if g.held_vertices == 0 {
                        record(
                            Outcome::Failure,
                            Some(FailureClass::NotGrasped),
                            "closed on nothing".into(),
                            sim_s,
                            wall,
                        )
                    } else if !g.on_region {
                        let note = format!("{} vertices held, off the region", g.held_vertices);
                        record(Outcome::Failure, Some(FailureClass::WrongPart), note, sim_s, wall)
                    } else {
                        let note = format!("held, lifted only {:.2} m", g.lifted);
                        record(Outcome::Failure, Some(FailureClass::Dropped), note, sim_s, wall)
                    }
                }
            });
        }
        Ok(records)
    }
}

/// The scene's garments, `+`-joined, from its scenario, seed and garment pool (without building it).
pub fn scene_garment(scenario: &str, seed: u64, garments: Option<&str>) -> Result<String, BenchError> {
    let scene = Scenario::named(scenario, seed, garments).map_err(|e| BenchError::Choice(e.to_string()))?;
    Ok(scene.garments.iter().map(|g| g.name.as_str()).collect::<Vec<_>>().join("+"))
}
