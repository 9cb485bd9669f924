//! The benchmarks: the paper's Table II (grasping) and Table III (hanging) in the simulated cell.
//!
//! A benchmark run is a list of trials, each written as one JSON line ([`record::TrialRecord`])
//! the moment it finishes, so that a killed run loses only the trials in flight and `--resume`
//! carries on where it stopped. Every record holds the command that reruns that trial alone.
//! [`report`] turns result files into the paper's tables with 95 % Wilson intervals, paired
//! comparisons (McNemar's exact test on the shared scenes) and charts.
//!
//! The binary only parses arguments and prints; everything here is library code with tests.

pub mod grasping;
pub mod hanging;
pub mod progress;
pub mod record;
pub mod report;
pub mod stats;
pub mod workers;

/// Why a benchmark could not run or a result file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A configuration or input file is unusable.
    #[error(transparent)]
    Input(#[from] garmentflow_types::InputError),
    /// A result file could not be read or written.
    #[error("{path}: {what}")]
    Results {
        /// The result file.
        path: std::path::PathBuf,
        /// What went wrong.
        what: String,
        /// The underlying error.
        #[source]
        source: Option<std::io::Error>,
    },
    /// A benchmark choice is not valid.
    #[error("{0}")]
    Choice(String),
    /// A trial could not be set up (the scene or the cell failed, not the method).
    #[error("{0}")]
    Trial(String),
}
