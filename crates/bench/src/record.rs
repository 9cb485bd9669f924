//! Trial records: one JSON line per trial, appended as each finishes, read back for resuming
//! and for the report.

use std::collections::BTreeSet;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::BenchError;

/// Which benchmark a trial belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Benchmark {
    /// Table II: one grasp and lift, judged by the physics.
    Grasping,
    /// Table III: the whole task, judged by whether the garment rests on the peg.
    Hanging,
}

/// What a trial came to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Grasping: the region was held and lifted; hanging: the garment rests on the peg.
    Success,
    /// Anything else ([`FailureClass`] says what).
    Failure,
}

/// Why a trial failed, in the paper's terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureClass {
    /// Perception found no region (or the point model no point): nothing was tried.
    NothingFound,
    /// The perceived grasp could not be reached inside the safety envelope.
    Unreachable,
    /// The fingers closed on nothing.
    NotGrasped,
    /// Cloth was held, but not the structural region.
    WrongPart,
    /// The region was held but slipped out while lifted or carried.
    Dropped,
    /// The garment was released on the peg and did not stay there.
    FellOffPeg,
    /// The simulated time ran out before the task ended.
    TimedOut,
}

impl FailureClass {
    /// Every class, in the order tables list them.
    pub const ALL: [FailureClass; 7] = [
        FailureClass::NothingFound,
        FailureClass::Unreachable,
        FailureClass::NotGrasped,
        FailureClass::WrongPart,
        FailureClass::Dropped,
        FailureClass::FellOffPeg,
        FailureClass::TimedOut,
    ];

    /// The class in words, as the tables print it.
    pub fn words(self) -> &'static str {
        match self {
            FailureClass::NothingFound => "perception found nothing",
            FailureClass::Unreachable => "unreachable",
            FailureClass::NotGrasped => "not grasped",
            FailureClass::WrongPart => "grasped the wrong part",
            FailureClass::Dropped => "dropped while lifted or carried",
            FailureClass::FellOffPeg => "fell off the peg",
            FailureClass::TimedOut => "timed out",
        }
    }
}

/// Wall-clock and simulated time a trial took.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Timings {
    /// Wall-clock seconds of this trial's own work (for grasping: its share of the scene's
    /// build and perception plus its own grasp).
    pub wall_s: f64,
    /// Simulated seconds.
    pub sim_s: f64,
}

/// One trial, as one JSON line of a result file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// Which benchmark.
    pub benchmark: Benchmark,
    /// The method: a grasp strategy (`ours`, `only-centering`, …) for grasping, `ours` for
    /// hanging.
    pub method: String,
    /// The initial configuration: `fd`, `cr1` … `cr4` (grasping), `fd` or `cr` (hanging).
    pub configuration: String,
    /// The scene's garments, `+`-joined.
    pub garment: String,
    /// The scene's seed.
    pub seed: u64,
    /// The region profile perception ran with.
    pub profile: String,
    /// What the trial came to.
    pub outcome: Outcome,
    /// Why it failed (absent on success).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<FailureClass>,
    /// What happened, in words.
    pub note: String,
    /// Time taken.
    pub timings: Timings,
    /// The code's revision (`git describe --always --dirty`).
    pub revision: String,
    /// The `garmentflow` command line that reruns this trial alone and prints its record.
    pub command: String,
    /// Hanging: the tree's account of the run (phase, attempts, failures) beside the physics'.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<serde_json::Value>,
}

/// What identifies a trial across runs: a resumed run skips the keys already recorded.
pub type TrialKey = (Benchmark, String, String, String, u64, String);

impl TrialRecord {
    /// The trial's identity.
    pub fn key(&self) -> TrialKey {
        (
            self.benchmark,
            self.method.clone(),
            self.configuration.clone(),
            self.garment.clone(),
            self.seed,
            self.profile.clone(),
        )
    }

    /// Whether it succeeded.
    pub fn success(&self) -> bool {
        self.outcome == Outcome::Success
    }
}

/// Reads a result file. A last line cut short (a run killed while writing) is left out; any
/// other line that is not a record is an error naming the file and line.
pub fn read_records(path: &Path) -> Result<Vec<TrialRecord>, BenchError> {
    let text = std::fs::read_to_string(path).map_err(|e| BenchError::Results {
        path: path.to_path_buf(),
        what: format!("cannot read: {e}"),
        source: Some(e),
    })?;
    let complete = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    let mut records = Vec::with_capacity(lines.len());
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<TrialRecord>(line) {
            Ok(r) => records.push(r),
            Err(_) if i + 1 == lines.len() && !complete => {} // cut short by a kill
            Err(e) => {
                return Err(BenchError::Results {
                    path: path.to_path_buf(),
                    what: format!("line {}: not a trial record: {e}", i + 1),
                    source: None,
                })
            }
        }
    }
    Ok(records)
}

/// Where a run's records go: appended to a file one line at a time, or printed on stdout.
pub enum ResultsSink {
    /// A result file, opened for appending.
    File {
        /// Its path.
        path: PathBuf,
        /// The open file.
        file: std::fs::File,
    },
    /// Standard output (`--results -`): one line per record and nothing else.
    Stdout,
}

impl ResultsSink {
    /// Opens `path` (`-` for stdout). An existing, non-empty file is refused unless `resume`,
    /// so that no run overwrites or silently mixes into another's results; with `resume` the
    /// keys already recorded come back, and a last line cut short by a kill is removed.
    pub fn open(path: &Path, resume: bool) -> Result<(Self, BTreeSet<TrialKey>), BenchError> {
        if path == Path::new("-") {
            return Ok((ResultsSink::Stdout, BTreeSet::new()));
        }
        let fail = |what: String, source: Option<std::io::Error>| BenchError::Results {
            path: path.to_path_buf(),
            what,
            source,
        };
        let mut done = BTreeSet::new();
        let exists = path.metadata().map(|m| m.len() > 0).unwrap_or(false);
        if exists {
            if !resume {
                return Err(fail(
                    "already holds results: pass --resume to carry on, or choose another file".into(),
                    None,
                ));
            }
            done = read_records(path)?.iter().map(TrialRecord::key).collect();
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| fail(format!("cannot create its folder: {e}"), Some(e)))?;
        }
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| fail(format!("cannot open for appending: {e}"), Some(e)))?;
        if exists {
            // A line cut short by a kill is not a record: it goes, so the next starts a line.
            let bytes = std::fs::read(path).map_err(|e| fail(format!("cannot read: {e}"), Some(e)))?;
            if !bytes.ends_with(b"\n") {
                let keep = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
                file.set_len(keep as u64).map_err(|e| fail(format!("cannot truncate: {e}"), Some(e)))?;
            }
        }
        Ok((ResultsSink::File { path: path.to_path_buf(), file }, done))
    }

    /// Writes one record as one line, at once (a crash loses no finished trial).
    pub fn write(&mut self, record: &TrialRecord) -> Result<(), BenchError> {
        let mut line = serde_json::to_string(record).expect("a record serialises");
        line.push('\n');
        match self {
            ResultsSink::Stdout => {
                let mut out = std::io::stdout().lock();
                out.write_all(line.as_bytes()).and_then(|()| out.flush()).map_err(|e| BenchError::Results {
                    path: "-".into(),
                    what: format!("cannot write: {e}"),
                    source: Some(e),
                })
            }
            ResultsSink::File { path, file } => {
                file.write_all(line.as_bytes()).and_then(|()| file.sync_data()).map_err(|e| BenchError::Results {
                    path: path.clone(),
                    what: format!("cannot write: {e}"),
                    source: Some(e),
                })
            }
        }
    }
}

/// The code's revision: `git describe --always --dirty` in the current folder, or `unknown`.
pub fn revision() -> String {
    std::process::Command::new("git")
        .args(["describe", "--always", "--dirty", "--abbrev=10"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into())
}

/// Quotes a command-line word for a POSIX shell when it needs it.
pub fn shell_word(word: &str) -> String {
    if !word.is_empty() && word.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=,:+".contains(c)) {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', "'\\''"))
    }
}

/// A record for tests: `method` on scene `seed` of `configuration`, with fixed timings.
#[cfg(test)]
pub(crate) fn sample(method: &str, configuration: &str, seed: u64, success: bool) -> TrialRecord {
    TrialRecord {
        benchmark: Benchmark::Grasping,
        method: method.into(),
        configuration: configuration.into(),
        garment: "TS".into(),
        seed,
        profile: "collar.yaml".into(),
        outcome: if success { Outcome::Success } else { Outcome::Failure },
        failure: (!success).then_some(FailureClass::NotGrasped),
        note: "closed on nothing".into(),
        timings: Timings { wall_s: 1.0, sim_s: 2.0 },
        revision: "r1".into(),
        command: "garmentflow eval grasping --results -".into(),
        run: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(seed: u64, outcome: Outcome) -> TrialRecord {
        sample("ours", "fd", seed, outcome == Outcome::Success)
    }

    #[test]
    fn records_append_resume_and_survive_a_cut_short_line() {
        let dir = std::env::temp_dir().join(format!("gf-records-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("r.jsonl");
        let (mut sink, done) = ResultsSink::open(&path, false).unwrap();
        assert!(done.is_empty());
        sink.write(&record(1, Outcome::Success)).unwrap();
        sink.write(&record(2, Outcome::Failure)).unwrap();
        drop(sink);
        // A second run without --resume is refused rather than mixing results.
        let err = ResultsSink::open(&path, false).err().unwrap().to_string();
        assert!(err.contains("r.jsonl") && err.contains("--resume"), "{err}");
        // A run killed in the middle of a line: that line is left out, the rest resume.
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("{\"benchmark\":\"grasp");
        std::fs::write(&path, &text).unwrap();
        let (mut sink, done) = ResultsSink::open(&path, true).unwrap();
        assert_eq!(done.len(), 2);
        assert!(done.contains(&record(2, Outcome::Failure).key()));
        sink.write(&record(3, Outcome::Success)).unwrap();
        drop(sink);
        let back = read_records(&path).unwrap();
        assert_eq!(back, vec![record(1, Outcome::Success), record(2, Outcome::Failure), record(3, Outcome::Success)]);
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn shell_words_are_quoted_only_when_needed() {
        assert_eq!(shell_word("config/regions/collar.yaml"), "config/regions/collar.yaml");
        assert_eq!(shell_word("a b"), "'a b'");
        assert_eq!(shell_word("it's"), "'it'\\''s'");
    }
}
