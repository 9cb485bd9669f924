//! `garmentflow record` and `garmentflow replay`: write a modified dataflow (a recorder added, or
//! a node replaced by its recording) next to the original — hidden, `.<name>.<pid>.record.yml`, so that
//! its relative paths mean what they mean in the original — run it with the dora CLI, and remove
//! it when the run ends;
//! `garmentflow compare` (and `replay --check`): two recordings compared frame by frame.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use super::{create_parent, same_file};
use clap::Args;
use garmentflow_nodes::recording::read_attachment;
use garmentflow_recording::compare::{compare as compare_recordings, Comparison, Tolerance};
use serde_yaml::{Mapping, Value};

/// Arguments of `garmentflow record`.
#[derive(Args)]
pub struct RecordArgs {
    /// The dataflow to run and record.
    dataflow: PathBuf,
    /// The MCAP file to write.
    #[arg(short, long)]
    output: PathBuf,
    /// Replace an --output recording that already exists (refused otherwise, before the run).
    #[arg(long)]
    force: bool,
    /// Only these outputs (`node/output`, repeatable); default: every output of every node.
    #[arg(long = "topic")]
    topics: Vec<String>,
    /// Passed to `dora run --stop-after` (e.g. 30s).
    #[arg(long)]
    stop_after: Option<String>,
    /// Play the recorded camera in a loop (`--loop` on every `node camera --frames` node), for a
    /// run longer than its folder's frames (e.g. latency over hundreds of frames).
    #[arg(long = "loop")]
    looping: bool,
}

/// Arguments of `garmentflow replay`.
#[derive(Args)]
pub struct ReplayArgs {
    /// The MCAP recording.
    recording: PathBuf,
    /// The node whose recorded outputs replace it.
    #[arg(long)]
    replace: String,
    /// The dataflow to run; default: the one attached to the recording, run (written, hidden)
    /// in the folder of the dataflow it was recorded from, so that its relative paths hold; in
    /// the current folder when that folder is not on this machine (it says so).
    #[arg(long)]
    dataflow: Option<PathBuf>,
    /// Record the replayed run's outputs to this MCAP file (compare it with the recording).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Replace an --output recording that already exists (refused otherwise, before the run).
    /// `--check` without --output records to out/<recording>.replay.mcap, the check's own file,
    /// replaced by the next check.
    #[arg(long)]
    force: bool,
    /// Passed to `dora run --stop-after` (e.g. 30s).
    #[arg(long)]
    stop_after: Option<String>,
    /// The replay's timing: 1 as recorded, 0.5 half speed (slower replays leave dora's queues
    /// room; a regression test replays at 0.5).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// After the run, compare the outputs of the nodes downstream of the replaced one that the
    /// recording holds with the recording, frame by frame: exit 1 on any difference (a missing
    /// frame included), 2 when the check cannot run. The replayed run is recorded to --output,
    /// or to out/<recording>.replay.mcap.
    #[arg(long)]
    check: bool,
    /// With --check: only these outputs (`node/output`, repeatable).
    #[arg(long = "topic", requires = "check")]
    topics: Vec<String>,
    #[command(flatten)]
    tolerance: ToleranceArgs,
}

/// How close values must be to agree.
#[derive(Args)]
pub struct ToleranceArgs {
    /// The largest absolute difference between two values (and two floats of metadata) that
    /// still agrees, for every topic (default: exact; integers in metadata are always exact).
    #[arg(long, default_value_t = 0.0)]
    tolerance: f64,
    /// One topic's own tolerance, `node/output=VALUE` (repeatable), e.g.
    /// `pose/grasp_pose=1e-9`.
    #[arg(long = "tolerance-of", value_parser = topic_tolerance)]
    tolerance_of: Vec<(String, f64)>,
}

fn topic_tolerance(s: &str) -> Result<(String, f64), String> {
    let (topic, value) = s.split_once('=').ok_or_else(|| format!("`{s}` is not node/output=VALUE"))?;
    let value: f64 = value.parse().map_err(|_| format!("`{value}` is not a number"))?;
    if !(value.is_finite() && value >= 0.0) || !topic.contains('/') {
        return Err(format!("`{s}`: a topic node/output and a tolerance ≥ 0"));
    }
    Ok((topic.to_string(), value))
}

impl ToleranceArgs {
    fn tolerance(&self) -> Result<Tolerance, String> {
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(format!("--tolerance must be a number ≥ 0, not {}", self.tolerance));
        }
        Ok(Tolerance {
            default: self.tolerance,
            topics: self.tolerance_of.iter().cloned().collect(),
            ..Tolerance::default()
        })
    }
}

/// Arguments of `garmentflow compare` (exit 0: they agree; 1: they differ; 2: the comparison
/// could not run — an unreadable file, a topic neither holds, nothing to compare).
#[derive(Args)]
pub struct CompareArgs {
    /// The recording that is right (e.g. a run recorded before a change).
    expected: PathBuf,
    /// The recording to check against it (e.g. `replay --output` after the change).
    got: PathBuf,
    /// Only these topics (`node/output`, repeatable); default: every topic of either recording.
    #[arg(long = "topic")]
    topics: Vec<String>,
    #[command(flatten)]
    tolerance: ToleranceArgs,
}

fn fail(message: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(1)
}

/// A check that could not run: exit 2, apart from 1 for recordings that differ (as `cmp` does).
fn cannot_check(message: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(2)
}

/// The nodes fed by `node`'s outputs, directly or through others (itself excluded).
fn downstream_of(doc: &Value, node: &str) -> std::collections::BTreeSet<String> {
    let list = doc["nodes"].as_sequence().cloned().unwrap_or_default();
    let sources = |n: &Value| -> Vec<String> {
        let Some(inputs) = n["inputs"].as_mapping() else { return Vec::new() };
        inputs
            .values()
            .filter_map(|v| v.as_str().or_else(|| v["source"].as_str()))
            .filter_map(|s| s.split('/').next().map(str::to_string))
            .collect()
    };
    let mut reached: std::collections::BTreeSet<String> = std::collections::BTreeSet::new();
    let mut frontier = vec![node.to_string()];
    while let Some(from) = frontier.pop() {
        for n in &list {
            let id = n["id"].as_str().unwrap_or_default();
            if id != node && !reached.contains(id) && sources(n).contains(&from) {
                reached.insert(id.to_string());
                frontier.push(id.to_string());
            }
        }
    }
    reached
}

fn absolute(p: &Path) -> PathBuf {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}

fn load(path: &Path) -> Result<Value, String> {
    let text = garmentflow_types::config_file::read_text(path).map_err(|e| e.to_string())?;
    let doc: Value = garmentflow_types::config_file::parse_yaml(&text, path).map_err(|e| e.to_string())?;
    if !doc["nodes"].is_sequence() {
        return Err(format!("{}: no `nodes` list: not a dora dataflow", path.display()));
    }
    Ok(doc)
}

fn nodes(doc: &mut Value) -> &mut Vec<Value> {
    doc.get_mut("nodes").and_then(Value::as_sequence_mut).expect("checked by load")
}

/// Every `node/output` the dataflow declares.
fn all_outputs(doc: &Value) -> Vec<String> {
    let mut out = Vec::new();
    for node in doc["nodes"].as_sequence().into_iter().flatten() {
        let id = node["id"].as_str().unwrap_or_default();
        for o in node["outputs"].as_sequence().into_iter().flatten() {
            if let Some(o) = o.as_str() {
                out.push(format!("{id}/{o}"));
            }
        }
    }
    out
}

fn recorder_node(output: &Path, dataflow: Option<&Path>, topics: &[String], force: bool) -> Value {
    let exe = std::env::current_exe().unwrap_or_else(|_| PathBuf::from("garmentflow"));
    let mut args = format!("node record --output {}", absolute(output).display());
    if let Some(d) = dataflow {
        args += &format!(" --dataflow {}", absolute(d).display());
    }
    if force {
        args += " --force";
    }
    let mut inputs = Mapping::new();
    for t in topics {
        let mut input = Mapping::new();
        input.insert("source".into(), t.clone().into());
        input.insert("queue_size".into(), 100.into());
        // Lossless: dora blocks the sender instead of dropping a frame (dora-rs/dora#3397).
        input.insert("queue_policy".into(), "backpressure".into());
        inputs.insert(t.replacen('/', ".", 1).into(), Value::Mapping(input));
    }
    let mut node = Mapping::new();
    node.insert("id".into(), "record".into());
    node.insert("path".into(), exe.display().to_string().into());
    node.insert("args".into(), args.into());
    node.insert("inputs".into(), Value::Mapping(inputs));
    Value::Mapping(node)
}

fn write_and_run(doc: &Value, path: &Path, origin: &Path, stop_after: Option<&str>) -> ExitCode {
    match run_written(doc, path, origin, stop_after) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => fail(e),
    }
}

/// The line of a written dataflow that names the original it was made from (a replay of a
/// recording runs its attached dataflow in the original's folder, so relative paths hold).
const ORIGIN: &str = "# from: ";

/// The original a written dataflow names on its [`ORIGIN`] line.
fn origin_of(text: &[u8]) -> Option<PathBuf> {
    let text = std::str::from_utf8(text).ok()?;
    text.lines().take_while(|l| l.starts_with('#')).find_map(|l| l.strip_prefix(ORIGIN)).map(PathBuf::from)
}

/// The text of a dataflow written from `origin`: a header naming it, then the YAML.
fn written_text(doc: &Value, origin: &Path) -> Result<String, String> {
    let yaml = serde_yaml::to_string(doc).map_err(|e| e.to_string())?;
    Ok(format!(
        "# written by garmentflow: edit the original, not this file\n{ORIGIN}{}\n{yaml}",
        absolute(origin).display()
    ))
}

fn run_written(doc: &Value, path: &Path, origin: &Path, stop_after: Option<&str>) -> Result<(), String> {
    let text = written_text(doc, origin)?;
    if let Err(e) = std::fs::write(path, text) {
        return Err(format!("{}: cannot write: {e}", path.display()));
    }
    eprintln!("running {} (removed when the run ends)", path.display());
    let mut cmd = Command::new("dora");
    cmd.arg("run").arg(path);
    if let Some(s) = stop_after {
        cmd.args(["--stop-after", s]);
    }
    let status = cmd.spawn().and_then(|mut child| {
        // Ctrl-C reaches dora and this process alike: dora stops the nodes (the recorder closes
        // its file); this process waits for that, then tidies up, instead of dying first.
        let _ignoring = IgnoreInterrupt::new();
        child.wait()
    });
    // dora read the file when it started: it is not kept in the user's folder afterwards.
    let _ = std::fs::remove_file(path);
    match status {
        Ok(status) if status.success() => Ok(()),
        Ok(status) => Err(format!("dora run exited with {status}")),
        Err(e) => Err(format!("cannot run the dora CLI ({e}); install it with ./run setup")),
    }
}

/// Ignores SIGINT while it lives (the child was started before, so it keeps the default).
struct IgnoreInterrupt(libc::sighandler_t);

impl IgnoreInterrupt {
    fn new() -> Self {
        // SAFETY: `signal` swaps the disposition of one signal; no handler code runs.
        Self(unsafe { libc::signal(libc::SIGINT, libc::SIG_IGN) })
    }
}

impl Drop for IgnoreInterrupt {
    fn drop(&mut self) {
        // SAFETY: restores the disposition `new` replaced.
        unsafe { libc::signal(libc::SIGINT, self.0) };
    }
}

/// Where the modified dataflow is written: beside `original`, hidden, `.<stem>.<pid>.<what>.yml`
/// (the process id: two runs of one dataflow do not share the file).
fn written_beside(original: &Path, stem: &str, what: &str) -> PathBuf {
    original.with_file_name(format!(".{stem}.{}.{what}.yml", std::process::id()))
}

/// Adds `--loop` to every replay camera (`node camera --frames …`); false when there is none.
fn loop_cameras(doc: &mut Value) -> bool {
    let mut any = false;
    for node in nodes(doc) {
        let Some(args) = node["args"].as_str().map(str::to_string) else { continue };
        let words: Vec<&str> = args.split_whitespace().collect();
        if words.starts_with(&["node", "camera"]) && words.contains(&"--frames") {
            any = true;
            if !words.contains(&"--loop") {
                node["args"] = Value::from(format!("{args} --loop"));
            }
        }
    }
    any
}

/// `garmentflow record`.
pub fn record(args: &RecordArgs) -> ExitCode {
    let mut doc = match load(&args.dataflow) {
        Ok(d) => d,
        Err(e) => return fail(e),
    };
    let topics = if args.topics.is_empty() { all_outputs(&doc) } else { args.topics.clone() };
    let known = all_outputs(&doc);
    if let Some(t) = topics.iter().find(|t| !known.contains(t)) {
        return fail(format!("{}: no node declares output `{t}`", args.dataflow.display()));
    }
    if args.looping && !loop_cameras(&mut doc) {
        return fail(format!("{}: --loop: no replay camera (`node camera --frames`) to loop", args.dataflow.display()));
    }
    if let Err(e) = garmentflow_types::refuse_existing([&args.output], args.force) {
        return fail(e);
    }
    if let Err(e) = create_parent(&args.output) {
        return fail(e);
    }
    let stem = args.dataflow.file_stem().unwrap_or_default().to_string_lossy();
    let written = written_beside(&args.dataflow, &stem, "record");
    // The recording carries the dataflow that ran (with its --loop, say), recorder and all: a
    // replay drops the recorder.
    let recorder = recorder_node(&args.output, Some(&written), &topics, args.force);
    nodes(&mut doc).push(recorder);
    write_and_run(&doc, &written, &args.dataflow, args.stop_after.as_deref())
}

/// Where a recording's attached dataflow runs: beside the original it was recorded from, when
/// that folder is here (its relative paths are the original's), else in the current folder.
fn attached_folder(recording: &Path, attached: &[u8]) -> PathBuf {
    match origin_of(attached) {
        Some(original) if original.parent().is_some_and(Path::is_dir) => original,
        Some(original) => {
            eprintln!(
                "{}: recorded from {}, which is not here: its relative paths are taken from the current folder",
                recording.display(),
                original.display()
            );
            PathBuf::from("dataflow.yml")
        }
        None => PathBuf::from("dataflow.yml"),
    }
}

/// `garmentflow replay`.
pub fn replay(args: &ReplayArgs) -> ExitCode {
    // A replay meant as a check that cannot even start says so with 2, never with 1 ("differs").
    let fail = |message: String| if args.check { cannot_check(message) } else { fail(message) };
    let (mut doc, beside) = match &args.dataflow {
        Some(d) => match load(d) {
            Ok(doc) => (doc, d.clone()),
            Err(e) => return fail(e),
        },
        None => match read_attachment(&args.recording, "dataflow.yml") {
            Ok(Some(bytes)) => match serde_yaml::from_slice::<Value>(&bytes) {
                Ok(doc) if doc["nodes"].is_sequence() => (doc, attached_folder(&args.recording, &bytes)),
                _ => return fail(format!("{}: the attached dataflow.yml is not a dataflow", args.recording.display())),
            },
            Ok(None) => return fail(format!("{}: no dataflow attached; pass --dataflow", args.recording.display())),
            Err(e) => return fail(format!("{e:#}")),
        },
    };
    let exe = std::env::current_exe().unwrap_or_else(|_| PathBuf::from("garmentflow"));
    let list = nodes(&mut doc);
    // The recorder of the original run is not part of the replayed cell.
    list.retain(|n| n["id"].as_str() != Some("record"));
    let Some(node) = list.iter_mut().find(|n| n["id"].as_str() == Some(args.replace.as_str())) else {
        let from = args
            .dataflow
            .as_ref()
            .map_or_else(|| format!("{}'s attached dataflow", args.recording.display()), |d| d.display().to_string());
        return fail(format!("{from} has no node `{}`", args.replace));
    };
    let outputs = node["outputs"].clone();
    let mut replacement = Mapping::new();
    replacement.insert("id".into(), args.replace.clone().into());
    replacement.insert("path".into(), exe.display().to_string().into());
    if !(args.speed.is_finite() && args.speed > 0.0) {
        return fail(format!("--speed must be a positive number, not {}", args.speed));
    }
    let tolerance_given = args.tolerance.tolerance != 0.0 || !args.tolerance.tolerance_of.is_empty();
    if tolerance_given && !args.check {
        return fail("--tolerance and --tolerance-of apply to --check: add it".to_string());
    }
    let play = format!(
        "node replay --recording {} --source {} --speed {}",
        absolute(&args.recording).display(),
        args.replace,
        args.speed
    );
    replacement.insert("args".into(), play.into());
    let mut inputs = Mapping::new();
    inputs.insert("tick".into(), "dora/timer/millis/100".into());
    replacement.insert("inputs".into(), Value::Mapping(inputs));
    replacement.insert("outputs".into(), outputs);
    *node = Value::Mapping(replacement);
    let tolerance = match args.tolerance.tolerance() {
        Ok(t) => t,
        Err(e) => return fail(e),
    };
    let stem = args.recording.file_stem().unwrap_or_default().to_string_lossy();
    let output = match (&args.output, args.check) {
        (Some(out), _) => Some(out.clone()),
        (None, true) => Some(PathBuf::from(format!("out/{stem}.replay.mcap"))),
        (None, false) => None,
    };
    // A check's own recording is replaced by the next check (the regression loop is "replay
    // after every change"); a recording the user named is not.
    let replace = args.force || args.output.is_none();
    if let Err(e) = garmentflow_types::refuse_existing(&output, replace) {
        return fail(e.to_string());
    }
    if let Some(out) = &args.output {
        if same_file(out, &args.recording) {
            return fail(format!("{}: the replay would record over the recording it plays", out.display()));
        }
    }
    if let Some(Err(e)) = output.as_deref().map(create_parent) {
        return fail(e);
    }
    let replayed: Vec<String> =
        all_outputs(&doc).into_iter().filter(|t| !t.starts_with(&format!("{}/", args.replace))).collect();
    // What the replay decides: the outputs of the nodes the replaced one feeds, directly or not
    // (others — timers, live sensors — run as they like and are not the replay's to check).
    let downstream = downstream_of(&doc, &args.replace);
    let checked: Vec<String> = if args.topics.is_empty() {
        replayed.iter().filter(|t| t.split('/').next().is_some_and(|n| downstream.contains(n))).cloned().collect()
    } else {
        match args.topics.iter().find(|t| !replayed.contains(t)) {
            Some(t) => {
                return cannot_check(format!("--topic {t}: not an output of the replayed dataflow's other nodes"))
            }
            None => args.topics.clone(),
        }
    };
    // Topics named with --topic are compared as named (one the recording lacks is missing
    // frames); the default set is what the recording holds of the downstream nodes. Settled
    // before the run: a check that cannot be made is refused before dora starts.
    let plan = if args.check {
        let topics = if args.topics.is_empty() { Topics::HeldOf(&checked) } else { Topics::Only(&checked) };
        match plan_check(&args.recording, topics, &tolerance) {
            Ok(plan) => Some(plan),
            Err(e) => return cannot_check(e),
        }
    } else {
        None
    };
    if let Some(out) = &output {
        nodes(&mut doc).push(recorder_node(out, None, &replayed, replace));
    }
    let written = written_beside(&beside, &stem, "replay");
    if let Err(e) = run_written(&doc, &written, &beside, args.stop_after.as_deref()) {
        return fail(e);
    }
    match (&output, plan) {
        (Some(out), Some(plan)) => run_check(&plan, out, &tolerance),
        _ => ExitCode::SUCCESS,
    }
}

/// Which topics a check compares.
enum Topics<'a> {
    /// Every topic either recording holds.
    All,
    /// These.
    Only(&'a [String]),
    /// Those of these the expected recording holds (a replay checks what was recorded).
    HeldOf(&'a [String]),
}

/// What a check compares, settled before anything runs: the expected recording and the topics
/// (None: every topic either recording holds). The recordings are decoded when compared, so
/// that a replay does not hold one in memory while dora runs.
struct CheckPlan {
    expected: PathBuf,
    topics: Option<Vec<String>>,
}

fn read_recording(p: &Path) -> Result<Vec<garmentflow_recording::Message>, String> {
    garmentflow_recording::read_file(p)
        .and_then(|bytes| garmentflow_recording::read_messages(&bytes, p))
        .map_err(|e| e.to_string())
}

/// Reads the expected recording and decides what to compare, refusing a check that could only
/// fail to start (nothing of the replayed nodes recorded, a tolerance for a topic not compared)
/// before a replay spends minutes running.
fn plan_check(expected: &Path, topics: Topics, tolerance: &Tolerance) -> Result<CheckPlan, String> {
    let e = read_recording(expected)?;
    let held: std::collections::BTreeSet<String> = e.into_iter().map(|m| m.topic).collect();
    let topics: Option<Vec<String>> = match topics {
        Topics::All => None,
        Topics::Only(list) => Some(list.to_vec()),
        Topics::HeldOf(list) => {
            let kept: Vec<String> = list.iter().filter(|t| held.contains(t.as_str())).cloned().collect();
            if kept.is_empty() {
                return Err(format!(
                    "{}: the recording holds no output of the replayed nodes: nothing to check (record them: \
                     garmentflow record without --topic records every output)",
                    expected.display()
                ));
            }
            Some(kept)
        }
    };
    // With a list, a tolerance must name one of it; with every topic compared, the other
    // recording may hold it, so that is settled by the comparison.
    if let Some(list) = &topics {
        if let Some(t) = tolerance.topics.keys().find(|t| !list.contains(t)) {
            return Err(format!("--tolerance-of {t}: not a compared topic"));
        }
    }
    Ok(CheckPlan { expected: expected.to_path_buf(), topics })
}

/// Compares `got` with the plan's recording, prints the comparison, and exits 1 on any
/// difference (2 when there is nothing to compare).
fn run_check(plan: &CheckPlan, got: &Path, tolerance: &Tolerance) -> ExitCode {
    let expected = plan.expected.display();
    let (e, g) = match (read_recording(&plan.expected), read_recording(got)) {
        (Ok(e), Ok(g)) => (e, g),
        (Err(err), _) | (_, Err(err)) => return cannot_check(err),
    };
    let comparison: Comparison = compare_recordings(&e, &g, plan.topics.as_deref(), tolerance);
    let absent = comparison.absent();
    if !absent.is_empty() {
        return cannot_check(format!(
            "neither {expected} nor {} holds {}: nothing to compare",
            got.display(),
            absent.join(", ")
        ));
    }
    if let Some(t) = tolerance.topics.keys().find(|t| !comparison.topics.iter().any(|c| &c.topic == *t)) {
        return cannot_check(format!("--tolerance-of {t}: not a compared topic"));
    }
    if comparison.frames() == 0 {
        return cannot_check(format!("{expected} and {} hold no frames to compare", got.display()));
    }
    println!("{} against {expected}:\n{comparison}", got.display());
    if comparison.agrees() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

/// `garmentflow compare`.
pub fn compare(args: &CompareArgs) -> ExitCode {
    let tolerance = match args.tolerance.tolerance() {
        Ok(t) => t,
        Err(e) => return cannot_check(e),
    };
    let topics = if args.topics.is_empty() { Topics::All } else { Topics::Only(&args.topics) };
    match plan_check(&args.expected, topics, &tolerance) {
        Ok(plan) => run_check(&plan, &args.got, &tolerance),
        Err(e) => cannot_check(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_written_dataflow_names_its_original_and_a_replay_runs_beside_it_when_it_is_here() {
        let doc: Value = serde_yaml::from_str("nodes:\n  - id: a\n    path: x\n").unwrap();
        let here = std::env::temp_dir().join(format!("gf-origin-{}", std::process::id()));
        std::fs::create_dir_all(&here).unwrap();
        let original = here.join("cell.yml");
        let text = written_text(&doc, &original).unwrap();
        assert_eq!(origin_of(text.as_bytes()), Some(original.clone()));
        let reread: Value = serde_yaml::from_str(&text).unwrap();
        assert_eq!(reread, doc, "the header is comments only");
        assert_eq!(attached_folder(Path::new("run.mcap"), text.as_bytes()), original);
        // Recorded on another machine: the current folder.
        let gone = written_text(&doc, Path::new("/nowhere/at/all/cell.yml")).unwrap();
        assert_eq!(attached_folder(Path::new("run.mcap"), gone.as_bytes()), PathBuf::from("dataflow.yml"));
        // Recorded before the header existed.
        assert_eq!(attached_folder(Path::new("run.mcap"), b"nodes: []\n"), PathBuf::from("dataflow.yml"));
        std::fs::remove_dir_all(here).unwrap();
    }
}
