//! `garmentflow eval hanging`: the paper's Table III in the simulated cell. Each trial is the
//! whole task — the simulated cell's dataflow (perception, the behaviour tree with its retries,
//! the sim) run in lockstep on one garment of the catalogue, folded (`fd`) or dropped crumpled
//! (`cr`: the `cr1` scenario) — and succeeds when, after the tree has finished and the physics
//! has settled, the garment rests on the peg. Trials run in parallel, one per worker thread.

use garmentflow_sim::garment::by_name;
use std::path::PathBuf;

use super::workers::in_parallel;
use garmentflow_nodes::cellrun::{run_cell, CellPlan, CellRun};

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct HangingEval {
    /// The simulated cell's dataflow (`dataflow.sim.yml`).
    pub dataflow: PathBuf,
    /// Catalogue garments.
    pub garments: Vec<String>,
    /// Initial configurations: `fd` (folded) and `cr` (crumpled).
    pub configs: Vec<String>,
    /// Seeds of each garment and configuration.
    pub seeds: Vec<u64>,
    /// A region profile instead of the dataflow's (see [`CellPlan::profile`]).
    pub profile: Option<PathBuf>,
    /// Worker threads.
    pub jobs: usize,
    /// The most simulated time a trial may take, seconds.
    pub seconds: f64,
    /// Simulated seconds of settling after the tree ends.
    pub settle: f64,
}

/// One trial.
#[derive(Debug, Clone, serde::Serialize)]
pub struct HangTrial {
    /// Catalogue garment.
    pub garment: String,
    /// `fd` or `cr`.
    pub config: String,
    /// Scene seed.
    pub seed: u64,
    /// The garment rests on the peg at the end.
    pub hung: bool,
    /// What the run came to.
    pub run: CellRun,
}

fn scenario_of(config: &str) -> Result<&'static str, String> {
    match config {
        "fd" => Ok("fd"),
        "cr" => Ok("cr1"),
        other => Err(format!("unknown configuration `{other}` (fd or cr)")),
    }
}

/// Runs the evaluation; trials come back in the order garment, configuration, seed.
pub fn evaluate(e: &HangingEval) -> Result<Vec<HangTrial>, String> {
    for g in &e.garments {
        by_name(g).ok_or_else(|| format!("no garment `{g}` in the catalogue"))?;
    }
    for c in &e.configs {
        scenario_of(c)?;
    }
    let trials: Vec<(String, String, u64)> = e
        .garments
        .iter()
        .flat_map(|g| e.configs.iter().flat_map(move |c| e.seeds.iter().map(move |&s| (g.clone(), c.clone(), s))))
        .collect();
    let results = in_parallel(&trials, e.jobs, |(garment, config, seed)| {
        let plan = CellPlan {
            dataflow: e.dataflow.clone(),
            scenario: Some(scenario_of(config).expect("checked").to_string()),
            seed: Some(*seed),
            garment: Some(garment.clone()),
            profile: e.profile.clone(),
            without: vec!["viz".into()],
            seconds: e.seconds,
            settle: e.settle,
            transcript: None,
        };
        let r = run_cell(&plan).map_err(|err| format!("{err:#}"));
        eprintln!(
            "trial {garment} {config} seed {seed}: {}",
            match &r {
                Ok(run) => run.summary(),
                Err(m) => m.clone(),
            }
        );
        r
    });
    trials
        .into_iter()
        .zip(results)
        .map(|((garment, config, seed), r)| {
            let run = r.map_err(|m| format!("{garment} {config} seed {seed}: {m}"))?;
            Ok(HangTrial { garment, config, seed, hung: run.hung, run })
        })
        .collect()
}

/// Successes per configuration and garment as a markdown table, in the layout of Table III.
pub fn markdown(trials: &[HangTrial], garments: &[String], configs: &[String]) -> String {
    let cell = |f: &dyn Fn(&HangTrial) -> bool| {
        let n = trials.iter().filter(|t| f(t)).count();
        let ok = trials.iter().filter(|t| f(t) && t.hung).count();
        format!("{ok}/{n}")
    };
    let mut out = format!(
        "| initial config. | {} | overall |\n|---|{}---|\n",
        garments.join(" | "),
        "---|".repeat(garments.len())
    );
    for c in configs {
        out += &format!("| {c} |");
        for g in garments {
            out += &format!(" {} |", cell(&|t: &HangTrial| &t.config == c && &t.garment == g));
        }
        out += &format!(" {} |\n", cell(&|t: &HangTrial| &t.config == c));
    }
    out
}
