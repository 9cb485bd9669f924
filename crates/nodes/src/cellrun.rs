//! The simulated cell's dataflow run in lockstep ([`crate::lockstep`]): the nodes of
//! `dataflow.sim.yml`, built as dora would build them, in one thread on the simulated clock, so
//! that a run is the same every time. `garmentflow sim run` and `garmentflow eval hanging` use it.

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use crate::dataflow::{Dataflow, NodeSpec};
use crate::lockstep::{Lockstep, Sent};
use crate::message::cell::{read_outcome, read_status};
use crate::registry::{env_flags, find, stage_for_spec};
use crate::runtime::{apply_profile, CellOrder, CellPlane, Stage};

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
    /// A region profile for every node the file gives one (`GARMENTFLOW_PROFILE`), e.g.
    /// `config/regions/collar.yaml` to perceive the painted collar by HSV instead of
    /// `dataflow.sim.yml`'s learned U-Net.
    pub profile: Option<PathBuf>,
    /// Node ids left out of the run (e.g. `viz`).
    pub without: Vec<String>,
    /// The most simulated time to run, seconds.
    pub seconds: f64,
    /// Simulated seconds the physics goes on after the tree has ended, before the verdict (a
    /// released garment settles, or slides off the peg).
    pub settle: f64,
    /// Where to write the run's transcript: every message sent, one JSON line each (see
    /// [`transcript_line`]); two runs of the same plan give the same file.
    pub transcript: Option<PathBuf>,
    /// A folder to write the last frame of each of the cell's depth outputs to, as
    /// `<output>.png` (16-bit): `depth.png` (the table camera), `peg_depth.png` (the peg
    /// camera, what the hang check saw at the end).
    pub last_frames: Option<PathBuf>,
    /// Serve the executive's control plane under this name (`garmentflow cell … --cell NAME`
    /// attaches to the run); none by default, so that runs side by side do not collide.
    pub cell: Option<String>,
    /// Write the tree's transitions to this BT.CPP SQLite log (and its `.btlog`); without it the
    /// run writes none, whatever the dataflow's executive sets (runs side by side would share it).
    pub tree_log: Option<PathBuf>,
    /// Tasks to run one after another in the same cell (1: one task). After a task the tree
    /// ends `succeeded`, the simulated operator takes the garment off the peg and the executive
    /// starts its tree afresh on what is left; a task that does not succeed is the last.
    pub tasks: u32,
    /// Replace a transcript, last frames or a visual log already there (refused otherwise,
    /// before the run; the viz node's own `GARMENTFLOW_VIZ_FORCE` is set for it). The tree log
    /// is never replaced: each run appends a session to it.
    pub force: bool,
}

/// What a run came to.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct CellRun {
    /// The tree's last phase (`succeeded`, `failed`, or `halted`: the time ran out first, or an
    /// operator stopped the task with `garmentflow cell stop`, after which the run ends as after
    /// a verdict).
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
    /// At the end, vertices of a garment on the rod (the one with most there; 0: none).
    pub on_rod: i64,
    /// At the end, the fraction of that garment off the table (resting on the peg needs half).
    pub raised: f64,
    /// At the end, the fingers still hold garment vertices.
    pub held: bool,
    /// The hang check's last word (None: it sent nothing, or is not in the dataflow).
    pub seen_hanging: Option<bool>,
    /// Its last counts: cloth points around the rod and on the table around it.
    pub seen_points: Option<[u64; 2]>,
    /// Its counts when the tree ended (the reading its verdict rests on).
    pub points_at_verdict: Option<[u64; 2]>,
    /// Simulated time the tree succeeded or failed at, seconds (None: the time ran out first).
    pub ended_at: Option<f64>,
    /// Simulated time the run stopped at, seconds.
    pub sim_time: f64,
}

impl CellRun {
    /// A run whose tree has not reported yet.
    fn waiting() -> Self {
        CellRun { phase: "waiting".into(), ..CellRun::default() }
    }

    /// One line about the run.
    pub fn summary(&self) -> String {
        let caught = format!("caught on the rod but {:.0}% of it on the table at the end", 100.0 * (1.0 - self.raised));
        let verdict = match (self.hung, self.grasped) {
            (true, _) => "hangs on the peg",
            (false, _) if self.on_rod > 0 && !self.held => caught.as_str(),
            (false, true) => "grasped, not on the peg at the end",
            (false, false) => "never grasped",
        };
        let failure =
            if self.last_failure.is_empty() { String::new() } else { format!("; last failure {}", self.last_failure) };
        format!("{verdict} (tree {} after attempt {} at {:.1} s{failure})", self.phase, self.attempt, self.sim_time)
    }

    /// The tree's verdict agrees with the physics': `succeeded` exactly when a garment rests on
    /// the peg.
    pub fn verdict_agrees(&self) -> bool {
        (self.phase == "succeeded") == self.hung
    }

    /// Takes in what the executive and the sim say.
    fn observe(&mut self, s: &Sent<'_>) {
        match (s.node, s.output) {
            ("executive", "status") => {
                let status = read_status(s.metadata);
                self.phase = status.phase;
                self.attempt = self.attempt.max(status.attempt);
                if !status.last_failure.is_empty() {
                    let line = format!("{}: {}", status.failed_node, status.last_failure);
                    if self.failures.last() != Some(&line) {
                        self.failures.push(line.clone());
                    }
                    self.last_failure = line;
                }
                if self.ended_at.is_none() && matches!(self.phase.as_str(), "succeeded" | "failed" | "halted") {
                    self.ended_at = Some(s.time.as_secs_f64());
                    self.points_at_verdict = self.seen_points;
                }
            }
            (_, "hang") => {
                if let Ok(h) = crate::message::cell::read_hang(s.metadata) {
                    self.seen_hanging = Some(h.hanging);
                    self.seen_points = Some([h.cloth_points, h.table_points]);
                }
            }
            (_, "outcome") => {
                let outcome = read_outcome(s.metadata);
                self.grasped |= outcome.grasped;
                self.hung = outcome.hung;
                self.on_rod = outcome.on_rod;
                self.raised = outcome.raised;
                self.held = outcome.held_vertices > 0;
            }
            _ => {}
        }
    }
}

/// Sets `key` in `node`'s env, refusing a node whose args give the same setting as a flag (flags
/// win over env, so the override would be lost).
fn override_env(node: &mut NodeSpec, key: &str, value: String, file: &str) -> eyre::Result<()> {
    // Only a garmentflow node turns a variable into a flag its args could give instead.
    let decl = node.node_name().and_then(|name| find(name).ok());
    let flag = decl.and_then(|d| env_flags(d).into_iter().find(|(var, _)| var == key)).map(|(_, flag)| flag);
    if let Some(flag) = flag.filter(|f| node.gives_flag(f)) {
        eyre::bail!("{file}: node `{}` sets {flag} in its args; change it there", node.id);
    }
    node.env.insert(key.into(), value);
    Ok(())
}

/// Points every node that reads a region profile at `profile` (one file or a comma-separated
/// list, each resolved against the working directory, as a command-line path is, not the
/// dataflow's folder).
fn override_profile(flow: &mut Dataflow, profile: &std::path::Path, file: &str) -> eyre::Result<()> {
    let mut absolute = Vec::new();
    for one in crate::runtime::split_profiles(profile) {
        let path = std::path::absolute(&one).map_err(|e| eyre::eyre!("{}: {e}", one.display()))?;
        if !path.is_file() {
            eyre::bail!("{}: no such region profile", one.display());
        }
        absolute.push(path.display().to_string());
    }
    if absolute.is_empty() {
        eyre::bail!("--profile names no region profile");
    }
    let key = "GARMENTFLOW_PROFILE";
    let mut any = false;
    for n in flow.nodes.iter_mut().filter(|n| n.env.contains_key(key)) {
        override_env(n, key, absolute.join(","), file)?;
        any = true;
    }
    if !any {
        eyre::bail!("{file}: no node reads a region profile ({key}) to override");
    }
    Ok(())
}

/// Runs the plan's one task (its last, when it has several). Errors name the file and node.
pub fn run_cell(plan: &CellPlan) -> eyre::Result<CellRun> {
    let mut tasks = run_tasks(plan)?;
    tasks.pop().ok_or_else(|| eyre::eyre!("no task ran"))
}

/// Runs the plan's tasks in a row, each one's account in order (the last one's `sim_time` is the
/// run's end; each earlier one's, when its verdict was taken). Errors name the file and node.
pub fn run_tasks(plan: &CellPlan) -> eyre::Result<Vec<CellRun>> {
    for (what, v) in [("seconds", plan.seconds), ("settle", plan.settle)] {
        if !(v.is_finite() && (0.0..=1e6).contains(&v)) {
            eyre::bail!("--{what} must be between 0 and 1e6 simulated seconds, not {v}");
        }
    }
    if !(1..=100).contains(&plan.tasks) {
        eyre::bail!("--tasks must be between 1 and 100, not {}", plan.tasks);
    }
    let mut flow = Dataflow::from_yaml_file(&plan.dataflow)?;
    let file = plan.dataflow.display().to_string();
    for id in &plan.without {
        if !flow.nodes.iter().any(|n| &n.id == id) {
            eyre::bail!("{file}: no node `{id}` to leave out");
        }
    }
    let sim = flow
        .nodes
        .iter_mut()
        .find(|n| n.node_name() == Some("sim"))
        .ok_or_else(|| eyre::eyre!("{file}: no `node sim` node"))?;
    if plan.without.contains(&sim.id) {
        eyre::bail!("{file}: `{}` is the simulated cell; it cannot be left out", sim.id);
    }
    let depth_outputs: Vec<String> = sim.outputs.iter().filter(|o| o.ends_with("depth")).cloned().collect();
    let overrides = [
        ("GARMENTFLOW_SCENARIO", plan.scenario.clone()),
        ("GARMENTFLOW_SEED", plan.seed.map(|s| s.to_string())),
        ("GARMENTFLOW_GARMENT", plan.garment.clone()),
    ];
    for (key, value) in overrides {
        if let Some(v) = value {
            override_env(sim, key, v, &file)?;
        }
    }
    if plan.force {
        for viz in flow.nodes.iter_mut().filter(|n| n.node_name() == Some("viz")) {
            override_env(viz, "GARMENTFLOW_VIZ_FORCE", "true".into(), &file)?;
        }
    }
    let frame_files =
        plan.last_frames.iter().flat_map(|dir| depth_outputs.iter().map(move |o| dir.join(format!("{o}.png"))));
    garmentflow_types::refuse_existing(plan.transcript.iter().cloned().chain(frame_files), plan.force)?;
    if let Some(profile) = &plan.profile {
        override_profile(&mut flow, profile, &file)?;
    }
    if let Some(cell) = &plan.cell {
        let executive = flow
            .nodes
            .iter_mut()
            .find(|n| n.node_name() == Some("executive"))
            .ok_or_else(|| eyre::eyre!("{file}: no `node executive` node to serve the control plane"))?;
        override_env(executive, "GARMENTFLOW_CELL", cell.clone(), &file)?;
    }
    let executive = flow.nodes.iter_mut().find(|n| n.node_name() == Some("executive"));
    match (&plan.tree_log, executive) {
        (Some(log), Some(executive)) => {
            let absolute = std::path::absolute(log).map_err(|e| eyre::eyre!("{}: {e}", log.display()))?;
            override_env(executive, "GARMENTFLOW_TREE_LOG", absolute.display().to_string(), &file)?;
        }
        (Some(_), None) => eyre::bail!("{file}: no `node executive` node to write a tree log"),
        (None, Some(executive)) => {
            executive.env.remove("GARMENTFLOW_TREE_LOG");
        }
        (None, None) => {}
    }
    let dir = flow.dir().to_path_buf();
    let mut cell = Lockstep::new(&flow, |n| -> eyre::Result<Option<Box<dyn Stage>>> {
        if plan.without.contains(&n.id) {
            return Ok(None);
        }
        stage_for_spec(n, &dir).map(Some)
    })?;
    let mut run = CellRun::waiting();
    let mut transcript = match &plan.transcript {
        Some(path) => Some(std::io::BufWriter::new(
            std::fs::File::create(path).map_err(|e| eyre::eyre!("{}: {e}", path.display()))?,
        )),
        None => None,
    };
    let sim_id = flow.nodes.iter().find(|n| n.node_name() == Some("sim")).map(|n| n.id.clone()).unwrap_or_default();
    let mut last_frames: std::collections::BTreeMap<String, (u32, u32, Vec<u16>)> = Default::default();
    let keep_frames = plan.last_frames.is_some();
    let mut observe = |run: &mut CellRun, transcript: &mut Option<std::io::BufWriter<std::fs::File>>, s: &Sent<'_>| {
        run.observe(s);
        if keep_frames && s.node == sim_id && s.output.ends_with("depth") {
            if let (Ok((w, h)), Ok(values)) = (crate::message::size(s.metadata), <&[u16]>::try_from(s.data)) {
                last_frames.insert(s.output.to_string(), (w, h, values.to_vec()));
            }
        }
        if let Some(w) = transcript.as_mut() {
            // A failed write is reported when the file is flushed below.
            let _ = writeln!(w, "{}", transcript_line(s));
        }
    };
    // The cell's orders (a region profile switched by an operator) reach the stages between steps.
    let mut orders = match &plan.cell {
        Some(cell) => Some(crate::control::NodePlane::open(cell, None)?),
        None => None,
    };
    let limit = Duration::from_secs_f64(plan.seconds);
    // The tasks before the one under way, and when that one started.
    let mut done: Vec<CellRun> = Vec::new();
    let mut task_start = Duration::ZERO;
    loop {
        for order in orders.as_mut().map(|o| o.poll()).unwrap_or_default() {
            // An ordered end needs nothing here: the run ends with the halted task.
            if let CellOrder::SwitchProfile(path) = order {
                for (id, stage) in cell.stages_mut() {
                    if let Some(stage) = stage {
                        // A stage that cannot take it keeps its own and says so in the log.
                        let _ = apply_profile(id, stage, &path);
                    }
                }
                cell.forget_regions();
            }
        }
        let end = match run.ended_at {
            Some(t) => (task_start + limit).min(Duration::from_secs_f64(t + plan.settle)),
            None => task_start + limit,
        };
        if cell.now() >= end {
            if run.phase == "succeeded" && done.len() + 1 < plan.tasks as usize {
                run.sim_time = cell.now().as_secs_f64();
                done.push(std::mem::replace(&mut run, CellRun::waiting()));
                for (id, stage) in cell.stages_mut() {
                    if let Some(stage) = stage {
                        stage.new_task().map_err(|e| eyre::eyre!("{file}: node `{id}`: the next task: {e:#}"))?;
                    }
                }
                task_start = cell.now();
                continue;
            }
            break;
        }
        cell.step(&mut |s| observe(&mut run, &mut transcript, s))?;
    }
    cell.stop(&mut |s| observe(&mut run, &mut transcript, s))?;
    if let (Some(w), Some(path)) = (transcript.as_mut(), &plan.transcript) {
        w.flush().map_err(|e| eyre::eyre!("{}: {e}", path.display()))?;
    }
    if let Some(dir) = &plan.last_frames {
        std::fs::create_dir_all(dir).map_err(|e| eyre::eyre!("{}: {e}", dir.display()))?;
        for (output, (w, h, values)) in &last_frames {
            garmentflow_types::png_io::write_gray16(&dir.join(format!("{output}.png")), *w, *h, values)?;
        }
    }
    run.sim_time = cell.now().as_secs_f64();
    done.push(run);
    Ok(done)
}

/// One message of a lockstep run as a JSON line: the simulated time (ms), the sender and output,
/// every metadata entry (sorted by key, values in Rust's exact notation) and the data's Arrow
/// type, length and FNV-1a hash of its bytes. Equal lines mean equal messages.
pub fn transcript_line(s: &Sent<'_>) -> String {
    let metadata: std::collections::BTreeMap<&String, String> =
        s.metadata.iter().map(|(k, v)| (k, format!("{v:?}"))).collect();
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            hash = (hash ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    if let Ok(v) = <&[u8]>::try_from(s.data) {
        eat(v);
    } else if let Ok(v) = <&[u16]>::try_from(s.data) {
        v.iter().for_each(|x| eat(&x.to_le_bytes()));
    } else if let Ok(v) = <&[u32]>::try_from(s.data) {
        v.iter().for_each(|x| eat(&x.to_le_bytes()));
    } else if let Ok(v) = <&[f64]>::try_from(s.data) {
        v.iter().for_each(|x| eat(&x.to_le_bytes()));
    }
    serde_json::json!({
        "t_ms": s.time.as_millis() as u64,
        "node": s.node,
        "output": s.output,
        "metadata": metadata,
        "data": { "type": s.data.type_name(), "len": s.data.len(), "fnv1a": format!("{hash:016x}") },
    })
    .to_string()
}
