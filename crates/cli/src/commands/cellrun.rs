//! The simulated cell's dataflow run in lockstep (`garmentflow_nodes::lockstep`): the nodes of
//! `dataflow.sim.yml`, built as dora would build them, in one thread on the simulated clock, so
//! that a run is the same every time. `garmentflow sim run` and `garmentflow eval hanging` use it.

use std::cell::RefCell;
use std::path::PathBuf;
use std::time::Duration;

use dora_node_api::Parameter;
use garmentflow_nodes::lockstep::{Dataflow, Lockstep, NodeSpec, Sent};
use garmentflow_nodes::message::string;
use garmentflow_nodes::Stage;

use super::node::stage_for;

/// How to run the simulated cell.
#[derive(Debug, Clone)]
pub struct CellPlan {
    /// The dataflow file (`dataflow.sim.yml`): its `sim` node is the cell.
    pub dataflow: PathBuf,
    /// Overrides of the sim node's scene (its `GARMENTFLOW_SCENARIO`, `_SEED`, `_GARMENT`).
    pub scenario: Option<String>,
    /// The scene's seed.
    pub seed: Option<u64>,
    /// One catalogue garment for the scene.
    pub garment: Option<String>,
    /// Node ids left out of the run (e.g. `viz`).
    pub without: Vec<String>,
    /// The most simulated time to run, seconds.
    pub seconds: f64,
    /// Simulated seconds the physics goes on after the tree has ended, before the verdict (a
    /// released garment settles, or slides off the peg).
    pub settle: f64,
}

/// What a run came to.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct CellRun {
    /// The tree's last phase (`succeeded`, `failed`, or `halted`: the time ran out first).
    pub phase: String,
    /// The most attempts the tree made at grasping.
    pub attempt: i64,
    /// The tree's last failure, `node: reason` (empty if none).
    pub last_failure: String,
    /// Every failure the tree reported, in order (a repeat of the one before is not listed).
    pub failures: Vec<String>,
    /// The physics saw the region grasped and lifted at some point.
    pub grasped: bool,
    /// The physics' last word: a garment rests on the peg.
    pub hung: bool,
    /// Simulated time the tree succeeded or failed at, seconds (None: the time ran out first).
    pub ended_at: Option<f64>,
    /// Simulated time the run stopped at, seconds.
    pub sim_time: f64,
}

fn is_sim(n: &NodeSpec) -> bool {
    n.args.get(1).is_some_and(|a| a == "sim") && n.args.first().is_some_and(|a| a == "node")
}

/// Runs the plan; `watch` sees every message. Errors name the file and node.
pub fn run_cell(plan: &CellPlan, watch: &mut dyn FnMut(&Sent<'_>)) -> eyre::Result<CellRun> {
    for (what, v) in [("seconds", plan.seconds), ("settle", plan.settle)] {
        if !(v.is_finite() && (0.0..=1e6).contains(&v)) {
            eyre::bail!("--{what} must be between 0 and 1e6 simulated seconds, not {v}");
        }
    }
    let mut flow = Dataflow::from_yaml_file(&plan.dataflow)?;
    let file = plan.dataflow.display().to_string();
    for id in &plan.without {
        if !flow.nodes.iter().any(|n| &n.id == id) {
            eyre::bail!("{file}: no node `{id}` to leave out");
        }
    }
    let sim = flow.nodes.iter_mut().find(|n| is_sim(n)).ok_or_else(|| eyre::eyre!("{file}: no `node sim` node"))?;
    if plan.without.contains(&sim.id) {
        eyre::bail!("{file}: `{}` is the simulated cell; it cannot be left out", sim.id);
    }
    let overrides = [
        ("GARMENTFLOW_SCENARIO", plan.scenario.clone()),
        ("GARMENTFLOW_SEED", plan.seed.map(|s| s.to_string())),
        ("GARMENTFLOW_GARMENT", plan.garment.clone()),
    ];
    for (key, value) in overrides {
        if let Some(v) = value {
            // Flags in the node's args win over its env, so an override there would be lost.
            let flag = format!("--{}", key.trim_start_matches("GARMENTFLOW_").to_lowercase());
            if sim.args.iter().any(|a| *a == flag || a.starts_with(&format!("{flag}="))) {
                eyre::bail!("{file}: node `{}` sets {flag} in its args; change it there", sim.id);
            }
            sim.env.insert(key.into(), v);
        }
    }
    let dir = flow.dir().to_path_buf();
    let mut cell = Lockstep::new(&flow, |n| -> eyre::Result<Option<Box<dyn Stage>>> {
        if plan.without.contains(&n.id) {
            return Ok(None);
        }
        stage_for(n, &dir).map(Some)
    })?;
    let run = RefCell::new(CellRun { phase: "waiting".into(), ..CellRun::default() });
    let limit = Duration::from_secs_f64(plan.seconds.max(0.0));
    let mut observe = |s: &Sent<'_>| {
        let mut run = run.borrow_mut();
        match (s.node, s.output) {
            ("executive", "status") => {
                run.phase = string(s.metadata, "phase").unwrap_or_default();
                if let Some(Parameter::Integer(a)) = s.metadata.get("attempt") {
                    run.attempt = run.attempt.max(*a);
                }
                let (node, reason) = (string(s.metadata, "failed_node"), string(s.metadata, "last_failure"));
                if let (Some(node), Some(reason)) = (node, reason) {
                    let line = format!("{node}: {reason}");
                    if !reason.is_empty() && run.failures.last() != Some(&line) {
                        run.failures.push(line.clone());
                    }
                    if !reason.is_empty() {
                        run.last_failure = line;
                    }
                }
                if run.ended_at.is_none() && matches!(run.phase.as_str(), "succeeded" | "failed") {
                    run.ended_at = Some(s.time.as_secs_f64());
                }
            }
            (_, "outcome") => {
                run.grasped |= matches!(s.metadata.get("grasped"), Some(Parameter::Bool(true)));
                run.hung = matches!(s.metadata.get("hung"), Some(Parameter::Bool(true)));
            }
            _ => {}
        }
        watch(s);
    };
    loop {
        let ended_at = run.borrow().ended_at;
        let end = match ended_at {
            Some(t) => limit.min(Duration::from_secs_f64(t + plan.settle)),
            None => limit,
        };
        if cell.now() >= end {
            break;
        }
        cell.step(&mut observe)?;
    }
    cell.stop(&mut observe)?;
    let mut run = run.into_inner();
    run.sim_time = cell.now().as_secs_f64();
    Ok(run)
}
