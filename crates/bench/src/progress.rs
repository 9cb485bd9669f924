//! The progress bar of a benchmark run, with each method's running success rate (hidden when
//! stderr is not a terminal; the per-trial lines are printed either way).

use std::collections::BTreeMap;

use indicatif::{ProgressBar, ProgressStyle};

use crate::record::TrialRecord;

/// A run's progress: trials done of all, and successes per method so far.
pub struct Progress {
    bar: ProgressBar,
    tally: BTreeMap<String, (u64, u64)>,
}

impl Progress {
    /// A bar for `total` trials.
    pub fn new(total: u64) -> Self {
        let bar = ProgressBar::new(total);
        bar.set_style(
            ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} eta {eta} · {msg}")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        Self { bar, tally: BTreeMap::new() }
    }

    /// Counts `record` and prints `line` above the bar.
    pub fn record(&mut self, record: &TrialRecord, line: &str) {
        let t = self.tally.entry(record.method.clone()).or_default();
        t.1 += 1;
        if record.success() {
            t.0 += 1;
        }
        self.bar.suspend(|| eprintln!("{line}"));
        self.bar.inc(1);
        let rates: Vec<String> = self.tally.iter().map(|(m, (ok, n))| format!("{m} {ok}/{n}")).collect();
        self.bar.set_message(rates.join(" · "));
    }

    /// Prints a line above the bar (a trial that could not be set up).
    pub fn println(&self, line: &str) {
        self.bar.suspend(|| eprintln!("{line}"));
    }

    /// Removes the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
