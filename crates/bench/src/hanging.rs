//! Table III in the simulated cell. Each trial is the whole task — the simulated cell's dataflow
//! (perception, the behaviour tree with its retries, the sim) run in lockstep on one garment of
//! the catalogue, folded (`fd`) or dropped crumpled (`cr`: the `cr1` scenario) — and succeeds
//! when, after the tree has finished and the physics has settled, the garment rests on the peg.
//! Trials run in parallel, one per worker thread.

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::time::Instant;

use garmentflow_nodes::cellrun::{run_cell, CellPlan, CellRun};
use garmentflow_sim::garment::by_name;

use crate::record::{shell_word, Benchmark, FailureClass, Outcome, Timings, TrialKey, TrialRecord};
use crate::BenchError;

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

/// The scenario a hanging configuration is run in.
pub fn scenario_of(config: &str) -> Result<&'static str, BenchError> {
    match config {
        "fd" => Ok("fd"),
        "cr" => Ok("cr1"),
        other => Err(BenchError::Choice(format!("unknown configuration `{other}` (fd or cr)"))),
    }
}

/// The paper's failure class of a run that did not end on the peg, from the tree's and the
/// physics' accounts: the physics saw the region lifted but the tree never got past the carry
/// (dropped), or the tree released it on the peg and it did not stay (fell off); nothing lifted
/// and the tree's last failure says why (nothing perceived, a refused motion, an empty grasp).
pub fn failure_class(run: &CellRun) -> Option<FailureClass> {
    if run.hung {
        return None;
    }
    let said = |words: &[&str]| words.iter().any(|w| run.last_failure.contains(w));
    let fell = run.failures.iter().any(|f| f.contains("fell off the peg") || f.contains("not found after falling"));
    Some(match (run.grasped, run.phase.as_str()) {
        (true, "succeeded") => FailureClass::FellOffPeg,
        (true, _) if fell => FailureClass::FellOffPeg,
        (true, _) if run.ended_at.is_none() => FailureClass::TimedOut,
        (true, _) => FailureClass::Dropped,
        (false, _) if said(&["refused", "unreachable", "no joint solution"]) => FailureClass::Unreachable,
        (false, _) if said(&["closed on nothing", "slipped", "region is still"]) => FailureClass::NotGrasped,
        (false, _) if run.ended_at.is_none() => FailureClass::TimedOut,
        (false, _) => FailureClass::NothingFound,
    })
}

impl HangingEval {
    /// The profile the records name: the override, or the dataflow's own.
    fn profile_name(&self) -> String {
        self.profile
            .as_ref()
            .map_or_else(|| format!("{} (its own)", self.dataflow.display()), |p| p.display().to_string())
    }

    /// The command that reruns one trial and prints its record.
    pub fn command(&self, garment: &str, config: &str, seed: u64) -> String {
        let mut words: Vec<String> = ["garmentflow", "eval", "hanging"].map(String::from).into();
        words.extend(["--dataflow".into(), self.dataflow.display().to_string()]);
        words.extend(["--garments".into(), garment.into(), "--configs".into(), config.into()]);
        words.extend(["--first-seed".into(), seed.to_string(), "--trials".into(), "1".into()]);
        if let Some(p) = &self.profile {
            words.extend(["--profile".into(), p.display().to_string()]);
        }
        words.extend(["--seconds".into(), self.seconds.to_string(), "--settle".into(), self.settle.to_string()]);
        words.extend(["--jobs".into(), "1".into(), "--results".into(), "-".into()]);
        words.iter().map(|w| shell_word(w)).collect::<Vec<_>>().join(" ")
    }

    /// Runs every trial not in `done`, handing each record to `each` as it finishes.
    pub fn run(
        &self,
        done: &BTreeSet<TrialKey>,
        revision: &str,
        mut each: impl FnMut(Result<TrialRecord, BenchError>),
    ) -> Result<(), BenchError> {
        for g in &self.garments {
            by_name(g).ok_or_else(|| BenchError::Choice(format!("no garment `{g}` in the catalogue")))?;
        }
        for c in &self.configs {
            scenario_of(c)?;
        }
        let profile = self.profile_name();
        let trials: Vec<(String, String, u64)> = self
            .garments
            .iter()
            .flat_map(|g| {
                self.configs.iter().flat_map(move |c| self.seeds.iter().map(move |&s| (g.clone(), c.clone(), s)))
            })
            .filter(|(g, c, s)| {
                !done.contains(&(Benchmark::Hanging, "ours".into(), c.clone(), g.clone(), *s, profile.clone()))
            })
            .collect();
        crate::workers::each_in_parallel(
            &trials,
            self.jobs,
            |(garment, config, seed)| {
                let started = Instant::now();
                let plan = CellPlan {
                    dataflow: self.dataflow.clone(),
                    scenario: Some(scenario_of(config).expect("checked").to_string()),
                    seed: Some(*seed),
                    garment: Some(garment.clone()),
                    profile: self.profile.clone(),
                    without: vec!["viz".into()],
                    seconds: self.seconds,
                    settle: self.settle,
                    transcript: None,
                    last_frames: None,
                    cell: None,
                    tree_log: None,
                    tasks: 1,
                    force: false,
                };
                let run =
                    run_cell(&plan).map_err(|e| BenchError::Trial(format!("{garment} {config} seed {seed}: {e:#}")))?;
                let failure = failure_class(&run);
                Ok(TrialRecord {
                    benchmark: Benchmark::Hanging,
                    method: "ours".into(),
                    configuration: config.clone(),
                    garment: garment.clone(),
                    seed: *seed,
                    profile: profile.clone(),
                    outcome: if run.hung { Outcome::Success } else { Outcome::Failure },
                    failure,
                    note: run.summary(),
                    timings: Timings { wall_s: started.elapsed().as_secs_f64(), sim_s: run.sim_time },
                    revision: revision.to_string(),
                    command: self.command(garment, config, *seed),
                    run: Some(serde_json::to_value(&run).expect("a run serialises")),
                })
            },
            |_, r| each(r),
        );
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(grasped: bool, hung: bool, phase: &str, failures: &[&str], ended: bool) -> CellRun {
        CellRun {
            phase: phase.into(),
            grasped,
            hung,
            failures: failures.iter().map(|s| s.to_string()).collect(),
            last_failure: failures.last().map_or(String::new(), |s| s.to_string()),
            ended_at: ended.then_some(20.0),
            ..CellRun::default()
        }
    }

    #[test]
    fn runs_are_classed_as_the_paper_counts_failures() {
        assert_eq!(failure_class(&run(true, true, "succeeded", &[], true)), None);
        assert_eq!(failure_class(&run(true, false, "succeeded", &[], true)), Some(FailureClass::FellOffPeg));
        assert_eq!(failure_class(&run(true, false, "failed", &[], true)), Some(FailureClass::Dropped));
        let fell = [
            "HangCheck: fell off the peg (12 cloth points around the rod, 300 on the table around it)",
            "GiveUp: not found after falling",
        ];
        assert_eq!(failure_class(&run(true, false, "failed", &fell, true)), Some(FailureClass::FellOffPeg));
        assert_eq!(failure_class(&run(true, false, "running", &[], false)), Some(FailureClass::TimedOut));
        let refused = ["PreGrasp: command 3 refused: no joint solution reaches the pose"];
        assert_eq!(failure_class(&run(false, false, "failed", &refused, true)), Some(FailureClass::Unreachable));
        let empty = ["GripperHolds: gripper closed on nothing (0.0 mm)"];
        assert_eq!(failure_class(&run(false, false, "failed", &empty, true)), Some(FailureClass::NotGrasped));
        let unseen =
            ["GripperHolds: gripper closed on nothing (0.0 mm)", "WaitForGrasp: no region visible in 10 frames"];
        assert_eq!(failure_class(&run(false, false, "failed", &unseen, true)), Some(FailureClass::NothingFound));
    }
}
