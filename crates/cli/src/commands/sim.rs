//! `garmentflow sim`: the simulated cell outside a dataflow — a scene's MuJoCo model, a rendered
//! and saved scene, and RGB-D recordings for `garmentflow label`: many settled scenes, or
//! garments being handled.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Subcommand};
use garmentflow_sim::garment::{by_name, catalogue, GarmentSpec};
use garmentflow_sim::record::{record_garment, RecordPlan};
use garmentflow_sim::render::{render, Frame};
use garmentflow_sim::scenario::Scenario;
use garmentflow_sim::{CellLayout, SimError};
use garmentflow_types::png_io::{write_gray16, write_rgb8};
use garmentflow_types::rng::Rng;
use garmentflow_types::InputError;

use garmentflow_bench::workers::in_parallel;
use garmentflow_nodes::cellrun::{run_tasks, CellPlan};

use crate::progress::Progress;

/// Arguments of `garmentflow sim`.
#[derive(Args)]
pub struct SimArgs {
    /// The cell layout.
    #[arg(long, env = "GARMENTFLOW_SIM", default_value = "config/sim.yaml", global = true)]
    layout: PathBuf,
    /// Replace outputs that are already there (a scene's files, recorded frames, a transcript,
    /// last frames); refused otherwise, before any work.
    #[arg(long, global = true)]
    force: bool,
    #[command(subcommand)]
    command: SimCommand,
}

/// Which scene.
#[derive(Args)]
struct SceneChoice {
    /// fd, cr1, cr2, cr3 or cr4.
    #[arg(long, default_value = "fd")]
    scenario: String,
    /// The scene's seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// One catalogue garment for every garment of the scene, or a comma-separated pool each
    /// garment is drawn from (`TS,trousers`: a mixed pile).
    #[arg(long)]
    garment: Option<String>,
}

#[derive(Subcommand)]
enum SimCommand {
    /// Run the simulated cell's dataflow in lockstep: every node of the file in this process on
    /// the simulated clock, so a run is the same every time (`dora run` runs the same nodes as
    /// processes, in real time). Stops when the tree has ended and the physics settled.
    Run {
        /// The dataflow (its `node sim` node is the cell).
        #[arg(long, default_value = "dataflow.sim.yml")]
        dataflow: PathBuf,
        /// Override the sim node's scenario (fd, cr1 ... cr4).
        #[arg(long)]
        scenario: Option<String>,
        /// Override the scene's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Override the garment (TS, S1 ... D2; trousers, shorts, skirt), or a comma-separated
        /// pool each garment of the scene is drawn from (`TS,trousers`: a mixed pile)
        #[arg(long)]
        garment: Option<String>,
        /// A region profile for every node that reads one, instead of the file's (e.g.
        /// config/regions/collar.yaml: HSV on the painted collar, not the learned U-Net).
        #[arg(long)]
        profile: Option<PathBuf>,
        /// Node ids to leave out (e.g. viz).
        #[arg(long, value_delimiter = ',')]
        without: Vec<String>,
        /// The most simulated time to run, seconds.
        #[arg(long, default_value_t = 90.0)]
        seconds: f64,
        /// Simulated seconds after the tree ends before the verdict.
        #[arg(long, default_value_t = 5.0)]
        settle: f64,
        /// Write every message of the run to this file, one JSON line each (time, sender,
        /// output, metadata, the data's type, length and hash): two runs compare with `diff`.
        #[arg(long)]
        transcript: Option<PathBuf>,
        /// Write the last frame of each of the cell's depth outputs to this folder as 16-bit
        /// PNGs: depth.png (the table camera), peg_depth.png (what the hang check saw last).
        #[arg(long)]
        last_frames: Option<PathBuf>,
        /// Serve the executive's control plane under this name while the run goes on
        /// (`garmentflow cell status --cell NAME` from another terminal).
        #[arg(long)]
        cell: Option<String>,
        /// Write the tree's every transition to this BehaviorTree.CPP SQLite log (`.db3`, a
        /// session per run) and its `.btlog` beside it, for Groot2 (none is written otherwise).
        #[arg(long)]
        tree_log: Option<PathBuf>,
        /// Tasks in a row in the same cell, a pile cleared garment by garment: after a task the
        /// tree ends `succeeded`, the garment is taken off the peg and the tree starts again on
        /// what is left (a task that does not succeed is the last); `--seconds` is per task. A
        /// line per task.
        #[arg(long, default_value_t = 1)]
        tasks: u32,
    },
    /// Print the scene's MuJoCo model (MJCF). To look at it in MuJoCo's viewer, from the same
    /// PyPI wheel the cell links (`pip install mujoco==3.17.0`): `mkdir -p out && garmentflow sim
    /// world > out/cell.xml`, then `python3 -m mujoco.viewer --mjcf=out/cell.xml`.
    World(SceneChoice),
    /// Build and settle a scene; write its camera frame (rgb/, depth/), camera.yaml and its saved
    /// state (state.json) to a folder.
    Scene {
        #[command(flatten)]
        scene: SceneChoice,
        /// The folder to write.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Build and settle many scenes — the views the cell's perception meets — and write them as
    /// recordings for `garmentflow label`: <output>/<garment>/{rgb,depth}/<scenario>_<seed>.png,
    /// the tagged collar centre of single-garment scenes in <output>/<garment>/point/, and
    /// <output>/camera.yaml. Each garment of the list is every garment of its scenes.
    Scenes {
        /// The folder to write.
        #[arg(short, long)]
        output: PathBuf,
        /// Catalogue garments (default: all of them).
        #[arg(long, value_delimiter = ',')]
        garments: Vec<String>,
        /// Scenarios.
        #[arg(long, value_delimiter = ',', default_value = "fd,cr1,cr2,cr3,cr4")]
        scenarios: Vec<String>,
        /// Scenes per garment and scenario (seeds first-seed, first-seed + 1, ...).
        #[arg(long, default_value_t = 10)]
        seeds: u64,
        /// The first seed (keep clear of the evaluations' seeds, which start at 1).
        #[arg(long, default_value_t = 1000)]
        first_seed: u64,
        /// Scenes built at once (one thread each).
        #[arg(long, default_value_t = 2)]
        jobs: usize,
    },
    /// Record garments being handled: <output>/<garment>/{rgb,depth}/<frame>.png, the tagged
    /// collar centre in <output>/<garment>/point/<frame>.json, and <output>/camera.yaml: the
    /// input of `garmentflow label`.
    Record {
        /// The folder to write.
        #[arg(short, long)]
        output: PathBuf,
        /// Catalogue garments to record (default: all of them).
        #[arg(long, value_delimiter = ',')]
        garments: Vec<String>,
        /// Frames per garment.
        #[arg(long, default_value_t = 60)]
        frames: usize,
        /// Frames per simulated second.
        #[arg(long, default_value_t = 5.0)]
        fps: f64,
        /// Seed of the drops and the handling.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
}

#[derive(Debug)]
enum Failure {
    Input(InputError),
    Sim(SimError),
    /// A lockstep run could not be built or run (the message names file and node).
    Run(String),
}

impl From<SimError> for Failure {
    fn from(e: SimError) -> Self {
        Failure::Sim(e)
    }
}

impl From<InputError> for Failure {
    fn from(e: InputError) -> Self {
        Failure::Input(e)
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Input(e) => e.fmt(f),
            Failure::Sim(e) => e.fmt(f),
            Failure::Run(m) => f.write_str(m),
        }
    }
}

fn write_frame(dir: &Path, name: &str, frame: &Frame) -> Result<(), Failure> {
    for sub in ["rgb", "depth"] {
        std::fs::create_dir_all(dir.join(sub)).map_err(|e| InputError::new(dir.join(sub), e.to_string()))?;
    }
    write_rgb8(&dir.join("rgb").join(format!("{name}.png")), frame.width, frame.height, &frame.rgb)?;
    write_gray16(&dir.join("depth").join(format!("{name}.png")), frame.width, frame.height, &frame.depth)?;
    // One garment in view: its tagged region centre, the label of the point-prediction model.
    if let [tag] = frame.tags.as_slice() {
        let path = dir.join("point").join(format!("{name}.json"));
        std::fs::create_dir_all(dir.join("point")).map_err(|e| InputError::new(dir.join("point"), e.to_string()))?;
        let json = serde_json::to_string(tag).map_err(|e| InputError::new(&path, e.to_string()))?;
        garmentflow_types::write_atomic(&path, json.as_bytes())?;
    }
    Ok(())
}

/// The files `write_frame` writes for frame `name` (the point label only for single-garment
/// frames, but it may be there from an earlier run).
fn frame_files(dir: &Path, name: &str) -> [PathBuf; 3] {
    [
        dir.join("rgb").join(format!("{name}.png")),
        dir.join("depth").join(format!("{name}.png")),
        dir.join("point").join(format!("{name}.json")),
    ]
}

/// The layout's camera calibration for the folder, checked before any work: `None` when the
/// folder holds it already. A folder holding another camera's is refused without `force`:
/// frames of two calibrations do not make one recording.
fn camera_for(layout: &CellLayout, dir: &Path, force: bool) -> Result<Option<Vec<u8>>, Failure> {
    let source = &layout.camera_file;
    let target = dir.join("camera.yaml");
    let wanted = std::fs::read(source).map_err(|e| InputError::io(source, "cannot read", e))?;
    match std::fs::read(&target) {
        Ok(held) if held == wanted => Ok(None),
        Ok(_) if !force => Err(InputError::new(
            &target,
            format!(
                "holds another camera's calibration than {}: pass --force to replace it, or choose another folder",
                source.display()
            ),
        )
        .into()),
        _ => Ok(Some(wanted)),
    }
}

/// Writes the calibration [`camera_for`] chose (the folder created either way).
fn write_camera(dir: &Path, camera: Option<Vec<u8>>) -> Result<(), Failure> {
    std::fs::create_dir_all(dir).map_err(|e| InputError::new(dir, e.to_string()))?;
    if let Some(bytes) = camera {
        garmentflow_types::write_atomic(&dir.join("camera.yaml"), &bytes)?;
    }
    Ok(())
}

fn run_command(args: &SimArgs) -> Result<(), Failure> {
    if let SimCommand::Run {
        dataflow,
        scenario,
        seed,
        garment,
        profile,
        without,
        seconds,
        settle,
        transcript,
        last_frames,
        cell,
        tree_log,
        tasks,
    } = &args.command
    {
        let plan = CellPlan {
            dataflow: dataflow.clone(),
            scenario: scenario.clone(),
            seed: *seed,
            garment: garment.clone(),
            profile: profile.clone(),
            without: without.clone(),
            seconds: *seconds,
            settle: *settle,
            transcript: transcript.clone(),
            last_frames: last_frames.clone(),
            cell: cell.clone(),
            tree_log: tree_log.clone(),
            tasks: *tasks,
            force: args.force,
        };
        let runs = run_tasks(&plan).map_err(|e| Failure::Run(format!("{e:#}")))?;
        match &runs[..] {
            [run] => println!("{}", run.summary()),
            _ => {
                for (k, run) in runs.iter().enumerate() {
                    println!("task {}: {}", k + 1, run.summary());
                }
            }
        }
        return Ok(());
    }
    let layout = CellLayout::from_yaml_file(&args.layout)?;
    match &args.command {
        SimCommand::Run { .. } => {} // above: its layout is the dataflow's
        SimCommand::World(s) => {
            let cell = Scenario::named(&s.scenario, s.seed, s.garment.as_deref())?.build(&layout)?;
            print!("{}", cell.mjcf());
        }
        SimCommand::Scene { scene: s, output } => {
            let mut files = frame_files(output, "000000").to_vec();
            files.push(output.join("state.json"));
            garmentflow_types::refuse_existing(&files, args.force)?;
            let camera = camera_for(&layout, output, args.force)?;
            let (cell, drops) = Scenario::named(&s.scenario, s.seed, s.garment.as_deref())?.build_counted(&layout)?;
            let frame = render(&cell, &mut Rng::new(s.seed));
            write_camera(output, camera)?;
            write_frame(output, "000000", &frame)?;
            let state = serde_json::to_string(&cell.save()).map_err(|e| SimError::State(e.to_string()))?;
            garmentflow_types::write_atomic(&output.join("state.json"), state.as_bytes())?;
            let redone = if drops > 1 {
                format!(", dropped {drops} times: the earlier drops landed out of reach")
            } else {
                String::new()
            };
            println!(
                "scene {} seed {} written to {} (t = {:.2} s{redone})",
                s.scenario,
                s.seed,
                output.display(),
                cell.time()
            );
        }
        SimCommand::Scenes { output, garments, scenarios, seeds, first_seed, jobs } => {
            let specs = garment_specs(garments)?;
            // Every name is checked before the first scene is built.
            for s in scenarios {
                Scenario::named(s, *first_seed, None)?;
            }
            let mut items = Vec::new();
            for spec in &specs {
                for s in scenarios {
                    items.extend((0..*seeds).map(|k| (spec.name.clone(), s.clone(), first_seed.saturating_add(k))));
                }
            }
            // More garments or seeds may join a folder; the scenes already in it stay.
            let files = items.iter().flat_map(|(g, s, seed)| frame_files(&output.join(g), &format!("{s}_{seed}")));
            garmentflow_types::refuse_existing(files, args.force)?;
            write_camera(output, camera_for(&layout, output, args.force)?)?;
            let progress = Progress::new(items.len() as u64, "scenes");
            let written = in_parallel(&items, *jobs, |(garment, scenario, seed)| -> Result<(), Failure> {
                let cell = Scenario::named(scenario, *seed, Some(garment))?.build(&layout)?;
                let frame = render(&cell, &mut Rng::new(*seed));
                let written = write_frame(&output.join(garment), &format!("{scenario}_{seed}"), &frame);
                progress.inc();
                written
            });
            progress.finish();
            written.into_iter().collect::<Result<Vec<()>, _>>()?;
            println!("{} scenes in {}", items.len(), output.display());
        }
        SimCommand::Record { output, garments, frames, fps, seed } => {
            let specs = garment_specs(garments)?;
            let files = specs
                .iter()
                .flat_map(|g| (0..*frames).flat_map(move |k| frame_files(&output.join(&g.name), &format!("{k:06}"))));
            garmentflow_types::refuse_existing(files, args.force)?;
            write_camera(output, camera_for(&layout, output, args.force)?)?;
            let progress = Progress::new((specs.len() * *frames) as u64, "frames");
            for (i, spec) in specs.iter().enumerate() {
                let dir = output.join(&spec.name);
                let plan = RecordPlan { frames: *frames, fps: *fps, seed: seed.wrapping_add(i as u64) };
                record_garment(&layout, spec, plan, |k, frame| {
                    progress.inc();
                    write_frame(&dir, &format!("{k:06}"), frame)
                })?;
                progress.println(&format!("{}: {frames} frames in {}", spec.name, dir.display()));
            }
            progress.finish();
        }
    }
    Ok(())
}

/// The catalogue garments named (all of them for none).
fn garment_specs(names: &[String]) -> Result<Vec<GarmentSpec>, SimError> {
    if names.is_empty() {
        return Ok(catalogue());
    }
    names
        .iter()
        .map(|g| by_name(g).ok_or_else(|| SimError::Command(format!("no garment `{g}` in the catalogue"))))
        .collect()
}

/// Runs the subcommand; bad input exits 1 with one line.
pub fn run(args: &SimArgs) -> ExitCode {
    match run_command(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
