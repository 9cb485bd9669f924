//! `garmentflow eval segmentation`: a model's Recall, Precision and IoU per garment on a dataset,
//! in the layout of the paper's Table I; `garmentflow eval grasping`: the grasp strategies'
//! success rates in the simulated cell, in the layout of Table II; `garmentflow eval hanging`: the
//! whole task on each garment in the simulated cell, in the layout of Table III (markdown on
//! stdout, JSON on request).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Subcommand};
use garmentflow_camera::read_depth_png;
use garmentflow_dataset::eval::{markdown, Evaluation};
use garmentflow_dataset::{read_manifest, Split};
use garmentflow_executive::ExecutiveConfig;
use garmentflow_segmenter::onnx::OnnxSegmenter;
use garmentflow_segmenter::{read_mask_png, Segmenter};
use garmentflow_types::InputError;

use garmentflow_bench::grasping::GraspingEval;
use garmentflow_bench::hanging::HangingEval;
use garmentflow_bench::progress::Progress;
use garmentflow_bench::record::{read_records, revision, ResultsSink, TrialKey, TrialRecord};
use garmentflow_bench::{report, BenchError};
use std::collections::BTreeSet;

/// A benchmark's error as the binary reports it: the message and its chain of sources.
fn report_error(e: BenchError) -> String {
    let mut text = e.to_string();
    let mut source = std::error::Error::source(&e);
    while let Some(s) = source {
        let line = s.to_string();
        if !text.contains(&line) {
            text += &format!(": {line}");
        }
        source = s.source();
    }
    text
}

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
        /// Replace a --json file that already exists (refused otherwise, before scoring).
        #[arg(long, requires = "json")]
        force: bool,
        /// ONNX Runtime intra-op threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
    },
    /// The grasp strategies on simulated scenes, each from the same saved state (Table II).
    Grasping {
        /// The simulated cell (config/sim.yaml).
        #[arg(long, default_value = "config/sim.yaml")]
        layout: PathBuf,
        /// The region profile; its segmenter `hsv` (the simulated collar is painted blue) or
        /// `onnx` (the learned U-Net, on depth).
        #[arg(long, default_value = "config/regions/collar.yaml")]
        profile: PathBuf,
        /// Scenarios.
        #[arg(long, value_delimiter = ',', default_value = "fd,cr1,cr2,cr3,cr4")]
        scenarios: Vec<String>,
        /// The garments the scenes are made of: one catalogue garment, or a comma-separated pool
        /// each garment of a scene is drawn from (e.g. trousers,shorts,skirt for the waistband;
        /// TS,trousers for mixed piles). Default: TS folded, the paper's shirts crumpled.
        #[arg(long)]
        garments: Option<String>,
        /// Scenes per scenario (seeds first-seed, first-seed + 1, ...).
        #[arg(long, default_value_t = 5)]
        scenes: u64,
        /// The first seed.
        #[arg(long, default_value_t = 1)]
        first_seed: u64,
        /// Strategies: ours, only-centering, only-surface-variation, centroid, and the
        /// Predicted-Point baselines predicted-point (B1) and predicted-point-o (B2).
        #[arg(long, value_delimiter = ',', default_value = "ours,only-centering,only-surface-variation,centroid")]
        strategies: Vec<String>,
        /// The Predicted-Point baselines' point model (ONNX with its sidecar, from
        /// `training/ --task point`); needed only for them.
        #[arg(long)]
        point_model: Option<PathBuf>,
        /// Scenes simulated at once (one thread each).
        #[arg(long, default_value_t = 2)]
        jobs: usize,
        /// Lift height a grasp is judged at, metres (the paper's 0.4 m).
        #[arg(long, default_value_t = 0.4)]
        lift: f64,
        /// The executive's settings: its `insert_depth` (how far past the perceived point the
        /// fingertips go along the approach) is the benchmark's too.
        #[arg(long, default_value = "config/executive.yaml")]
        executive: PathBuf,
        /// Override the insertion depth, metres.
        #[arg(long)]
        insert_depth: Option<f64>,
        #[command(flatten)]
        results: ResultsArgs,
    },
    /// The whole task — perception, tree, physics — on each garment, folded and crumpled; a
    /// trial succeeds when the garment rests on the peg at the end (Table III).
    Hanging {
        /// The simulated cell's dataflow, run in lockstep (deterministic, in this process).
        #[arg(long, default_value = "dataflow.sim.yml")]
        dataflow: PathBuf,
        /// Catalogue garments.
        #[arg(long, value_delimiter = ',', default_value = "TS,S1,S2,L1,L2,P1,P2,C1,C2,D1,D2")]
        garments: Vec<String>,
        /// Initial configurations: fd (folded), cr (crumpled: dropped from 0.4 m).
        #[arg(long, value_delimiter = ',', default_value = "fd,cr")]
        configs: Vec<String>,
        /// Trials per garment and configuration (seeds first-seed, first-seed + 1, ...).
        #[arg(long, default_value_t = 1)]
        trials: u64,
        /// The first seed.
        #[arg(long, default_value_t = 1)]
        first_seed: u64,
        /// A region profile for every node that reads one, instead of the dataflow's (e.g.
        /// config/regions/collar.yaml: HSV on the painted collar, not the learned U-Net).
        #[arg(long)]
        profile: Option<PathBuf>,
        /// Trials simulated at once (one thread each).
        #[arg(long, default_value_t = 2)]
        jobs: usize,
        /// The most simulated time a trial may take, seconds.
        #[arg(long, default_value_t = 90.0)]
        seconds: f64,
        /// Simulated seconds the physics settles after the tree ends, before the verdict.
        #[arg(long, default_value_t = 5.0)]
        settle: f64,
        #[command(flatten)]
        results: ResultsArgs,
    },
    /// Two result files of the same trials (before and after a change) compared: outcomes that
    /// agree, which way the rest flipped, each method's rate in both, the time each took.
    Compare {
        /// The result file before the change.
        before: PathBuf,
        /// The result file after it.
        after: PathBuf,
    },
    /// The tables of result files in the paper's layout, with 95 % Wilson intervals, the paired
    /// test of ours against each baseline and the failure classes; optionally the charts and
    /// the results page.
    Report {
        /// Result files (JSON lines from `eval grasping|hanging --results`).
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Write PNG charts into this folder.
        #[arg(long)]
        charts: Option<PathBuf>,
        /// Write the results page here (markdown: the tables, the charts, how to rerun).
        #[arg(long)]
        page: Option<PathBuf>,
        /// Result files of earlier steps (the same benchmark before a change to the cell),
        /// oldest first: the page compares each with FILES and keeps its tables, newest first.
        #[arg(long, requires = "page")]
        earlier: Vec<PathBuf>,
        /// Replace a page or charts already there (refused otherwise, before any is written).
        #[arg(long)]
        force: bool,
    },
}

/// Where a benchmark's trial records go.
#[derive(Args, Debug, Clone)]
struct ResultsArgs {
    /// Append every trial as one JSON line to this file as it finishes (`-`: print the lines on
    /// stdout and nothing else). The table is printed from the file's records at the end.
    #[arg(long)]
    results: Option<PathBuf>,
    /// Carry on a run whose result file already holds trials: those are skipped.
    #[arg(long, requires = "results")]
    resume: bool,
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
    force: bool,
) -> Result<(), InputError> {
    garmentflow_types::refuse_existing(json, force)?;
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
        garmentflow_types::write_atomic(path, text.as_bytes())?;
    }
    Ok(())
}

/// Runs a benchmark: records appended as trials finish, a progress bar, the table at the end.
fn benchmark(
    results: &ResultsArgs,
    total: impl FnOnce(&BTreeSet<TrialKey>) -> u64,
    run: impl FnOnce(&BTreeSet<TrialKey>, &str, &mut dyn FnMut(Result<TrialRecord, BenchError>)) -> Result<(), BenchError>,
) -> Result<(), BenchError> {
    let (mut sink, done) = match &results.results {
        Some(path) => {
            let (sink, done) = ResultsSink::open(path, results.resume)?;
            (Some(sink), done)
        }
        None => (None, BTreeSet::new()),
    };
    let revision = revision();
    let mut progress = Progress::new(total(&done));
    let mut records = Vec::new();
    let mut write_error = None;
    let mut setup_errors = 0;
    run(&done, &revision, &mut |r| match r {
        Ok(record) => {
            let line = format!(
                "{} {} {} seed {}: {} ({})",
                record.method,
                record.configuration,
                record.garment,
                record.seed,
                if record.success() { "success" } else { "failure" },
                record.note
            );
            progress.record(&record, &line);
            if let Some(sink) = sink.as_mut() {
                if let Err(e) = sink.write(&record) {
                    write_error.get_or_insert(e);
                }
            }
            records.push(record);
        }
        Err(e) => {
            setup_errors += 1;
            progress.println(&format!("error: {e}"));
        }
    })?;
    progress.finish();
    if let Some(e) = write_error {
        return Err(e);
    }
    let to_stdout = results.results.as_deref() == Some(Path::new("-"));
    if !to_stdout {
        // The table covers the whole file when resuming, not only this run's part.
        let all = match &results.results {
            Some(path) => read_records(path)?,
            None => records,
        };
        print!("{}", report::markdown(&all));
    }
    if setup_errors > 0 {
        return Err(BenchError::Trial(format!("{setup_errors} trial(s) could not be set up (see above)")));
    }
    Ok(())
}

fn report_files(
    files: &[PathBuf],
    earlier: &[PathBuf],
    charts: Option<&Path>,
    page: Option<&Path>,
    force: bool,
) -> Result<(), BenchError> {
    let records = report::read_all(files)?;
    let chart_files = charts.map(|dir| report::chart_files(&records, dir)).unwrap_or_default();
    garmentflow_types::refuse_existing(page.iter().copied().map(Path::to_path_buf).chain(chart_files), force)?;
    let tables = report::markdown(&records);
    print!("{tables}");
    // Every input is read before the first output is written.
    let earlier = earlier.iter().map(|f| Ok((f.clone(), read_records(f)?))).collect::<Result<Vec<_>, BenchError>>()?;
    let written = match charts {
        Some(dir) => report::charts(&records, dir)?,
        None => Vec::new(),
    };
    if let Some(page) = page {
        let text = report::page(&records, files, &earlier, &written, page);
        garmentflow_types::write_atomic(page, text.as_bytes()).map_err(|e| BenchError::Results {
            path: page.to_path_buf(),
            what: e.message.clone(),
            source: Some(std::io::Error::other(e)),
        })?;
    }
    Ok(())
}

/// Runs `garmentflow eval`.
pub fn run(args: &EvalArgs) -> ExitCode {
    let result = match &args.what {
        What::Segmentation { model, data, splits, json, threads, force } => {
            segmentation(model, data, splits, json.as_deref(), *threads, *force).map_err(|e| e.to_string())
        }
        What::Grasping {
            layout,
            profile,
            scenarios,
            garments,
            scenes,
            first_seed,
            strategies,
            point_model,
            jobs,
            lift,
            executive,
            insert_depth,
            results,
        } => {
            let insert_depth = match insert_depth {
                Some(d) => *d,
                None => match ExecutiveConfig::from_yaml_file(executive) {
                    Ok(c) => c.insert_depth,
                    Err(e) => {
                        eprintln!("error: {e}");
                        return ExitCode::from(1);
                    }
                },
            };
            let e = GraspingEval {
                layout: layout.clone(),
                profile: profile.clone(),
                scenarios: scenarios.clone(),
                garments: garments.clone(),
                seeds: (*first_seed..first_seed.saturating_add(*scenes)).collect(),
                methods: strategies.clone(),
                point_model: point_model.clone(),
                jobs: *jobs,
                insert_depth,
                lift: *lift,
            };
            let all = (e.scenarios.len() * e.seeds.len() * e.methods.len()) as u64;
            benchmark(
                results,
                |done| all.saturating_sub(done.len() as u64),
                |done, revision, each| {
                    e.run(done, revision, |scene| match scene {
                        Ok(records) => records.into_iter().for_each(|r| each(Ok(r))),
                        Err(err) => each(Err(err)),
                    })
                },
            )
            .map_err(report_error)
        }
        What::Hanging { dataflow, garments, configs, trials, first_seed, profile, jobs, seconds, settle, results } => {
            let e = HangingEval {
                dataflow: dataflow.clone(),
                garments: garments.clone(),
                configs: configs.clone(),
                seeds: (*first_seed..first_seed.saturating_add(*trials)).collect(),
                profile: profile.clone(),
                jobs: *jobs,
                seconds: *seconds,
                settle: *settle,
            };
            let all = (e.garments.len() * e.configs.len() * e.seeds.len()) as u64;
            benchmark(
                results,
                |done| all.saturating_sub(done.len() as u64),
                |done, revision, each| e.run(done, revision, each),
            )
            .map_err(report_error)
        }
        What::Compare { before, after } => (|| -> Result<(), BenchError> {
            print!("{}", report::compare(&read_records(before)?, &read_records(after)?));
            Ok(())
        })()
        .map_err(report_error),
        What::Report { files, charts, page, earlier, force } => {
            report_files(files, earlier, charts.as_deref(), page.as_deref(), *force).map_err(report_error)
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
