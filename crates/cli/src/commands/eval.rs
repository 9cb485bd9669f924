//! `garmentflow eval segmentation`: a model's Recall, Precision and IoU per garment on a dataset,
//! in the layout of the paper's Table I; `garmentflow eval grasping`: the grasp strategies'
//! success rates in the simulated cell, in the layout of Table II (markdown on stdout, JSON on
//! request).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Subcommand};
use garmentflow_camera::read_depth_png;
use garmentflow_dataset::eval::{markdown, Evaluation};
use garmentflow_dataset::{read_manifest, Split};
use garmentflow_segmenter::onnx::OnnxSegmenter;
use garmentflow_segmenter::{read_mask_png, Segmenter};
use garmentflow_types::InputError;

use super::grasping::{evaluate, markdown as grasping_markdown, GraspingEval};

/// Arguments of `garmentflow eval`.
#[derive(Args)]
pub struct EvalArgs {
    #[command(subcommand)]
    what: What,
}

#[derive(Subcommand)]
enum What {
    /// Score a segmentation model on a dataset from `garmentflow label`.
    Segmentation {
        /// The model (`.onnx`, its `.json` sidecar beside it).
        #[arg(long)]
        model: PathBuf,
        /// The dataset folder (with manifest.json).
        #[arg(long)]
        data: PathBuf,
        /// Splits to score: seen garments' `val` frames and unseen garments' `test` frames by default.
        #[arg(long, value_delimiter = ',', default_value = "val,test")]
        splits: Vec<String>,
        /// Also write the scores as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// ONNX Runtime intra-op threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
    },
    /// The grasp strategies on simulated scenes, each from the same saved state (Table II).
    Grasping {
        /// The simulated cell (config/sim.yaml).
        #[arg(long, default_value = "config/sim.yaml")]
        layout: PathBuf,
        /// The region profile; its segmenter must be `hsv` (the simulated collar is blue).
        #[arg(long, default_value = "config/regions/collar.yaml")]
        profile: PathBuf,
        /// Scenarios.
        #[arg(long, value_delimiter = ',', default_value = "fd,cr1,cr2,cr3,cr4")]
        scenarios: Vec<String>,
        /// Scenes per scenario (seeds first-seed, first-seed + 1, ...).
        #[arg(long, default_value_t = 5)]
        scenes: u64,
        /// The first seed.
        #[arg(long, default_value_t = 1)]
        first_seed: u64,
        /// Strategies.
        #[arg(long, value_delimiter = ',', default_value = "ours,only-centering,only-surface-variation,centroid")]
        strategies: Vec<String>,
        /// Scenes simulated at once (one thread each).
        #[arg(long, default_value_t = 2)]
        jobs: usize,
        /// Lift height a grasp is judged at, metres (the paper's 0.4 m).
        #[arg(long, default_value_t = 0.4)]
        lift: f64,
        /// Also write every trial as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

fn split_of(name: &str) -> Result<Split, String> {
    match name {
        "train" => Ok(Split::Train),
        "val" => Ok(Split::Val),
        "test" => Ok(Split::Test),
        other => Err(format!("unknown split `{other}` (train, val, test)")),
    }
}

fn segmentation(
    model: &Path,
    data: &Path,
    splits: &[String],
    json: Option<&Path>,
    threads: usize,
) -> Result<(), InputError> {
    let splits: Vec<Split> =
        splits.iter().map(|s| split_of(s)).collect::<Result<_, _>>().map_err(|e| InputError::new(data, e))?;
    let manifest = read_manifest(data)?;
    let mut segmenter = OnnxSegmenter::open(model, threads)?;
    let mut evaluation = Evaluation::default();
    let mut frames = 0;
    for s in manifest.samples.iter().filter(|s| splits.contains(&s.split)) {
        let depth = read_depth_png(&data.join(&s.depth))?;
        let label = read_mask_png(&data.join(&s.mask))?;
        if (label.width, label.height) != (depth.width, depth.height) {
            return Err(InputError::new(data.join(&s.mask), "the label's size differs from its depth frame's"));
        }
        let predicted = segmenter.segment(&depth)?;
        evaluation.add(&s.garment, s.split != Split::Test, &predicted, &label);
        frames += 1;
    }
    if frames == 0 {
        return Err(InputError::new(data, format!("no samples in the splits {splits:?}")));
    }
    let scores = evaluation.scores();
    print!("{}", markdown(&scores));
    if let Some(path) = json {
        let text = serde_json::to_string_pretty(&serde_json::json!({
            "model": model.display().to_string(),
            "data": data.display().to_string(),
            "training_data_sha256": segmenter.config().training_data_sha256,
            "scores": scores,
        }))
        .map_err(|e| InputError::new(path, e.to_string()))?;
        std::fs::write(path, text).map_err(|e| InputError::new(path, format!("cannot write: {e}")))?;
    }
    Ok(())
}

fn grasping(e: &GraspingEval, json: Option<&Path>) -> Result<(), InputError> {
    let trials = evaluate(e)?;
    print!("{}", grasping_markdown(&trials, &e.scenarios, &e.strategies));
    if let Some(path) = json {
        let text = serde_json::to_string_pretty(&serde_json::json!({ "trials": trials }))
            .map_err(|err| InputError::new(path, err.to_string()))?;
        std::fs::write(path, text).map_err(|err| InputError::new(path, format!("cannot write: {err}")))?;
    }
    Ok(())
}

/// Runs `garmentflow eval`.
pub fn run(args: &EvalArgs) -> ExitCode {
    let result = match &args.what {
        What::Segmentation { model, data, splits, json, threads } => {
            segmentation(model, data, splits, json.as_deref(), *threads)
        }
        What::Grasping { layout, profile, scenarios, scenes, first_seed, strategies, jobs, lift, json } => {
            let e = GraspingEval {
                layout: layout.clone(),
                profile: profile.clone(),
                scenarios: scenarios.clone(),
                seeds: (*first_seed..first_seed + scenes).collect(),
                strategies: strategies.clone(),
                jobs: *jobs,
                lift: *lift,
            };
            grasping(&e, json.as_deref())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
