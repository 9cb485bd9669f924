//! `garmentflow eval segmentation`: a model's Recall, Precision and IoU per garment on a dataset,
//! in the layout of the paper's Table I (markdown on stdout, JSON on request).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Subcommand};
use garmentflow_camera::read_depth_png;
use garmentflow_dataset::eval::{markdown, Evaluation};
use garmentflow_dataset::{read_manifest, Split};
use garmentflow_segmenter::onnx::OnnxSegmenter;
use garmentflow_segmenter::{read_mask_png, Segmenter};
use garmentflow_types::InputError;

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

/// Runs `garmentflow eval`.
pub fn run(args: &EvalArgs) -> ExitCode {
    let What::Segmentation { model, data, splits, json, threads } = &args.what;
    match segmentation(model, data, splits, json.as_deref(), *threads) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
