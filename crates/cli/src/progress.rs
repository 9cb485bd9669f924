//! A progress bar for commands that run for minutes (`sim scenes`, `sim record`, `label`): a bar
//! on a terminal, a plain line at every tenth of the way otherwise (logs, CI).

use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Progress through `total` items of one kind.
pub struct Progress {
    bar: ProgressBar,
    what: String,
    total: u64,
    done: AtomicU64,
    plain: bool,
}

impl Progress {
    /// A bar for `total` items of `what` (e.g. "scenes").
    pub fn new(total: u64, what: &str) -> Self {
        let plain = !std::io::stderr().is_terminal();
        let bar = if plain {
            ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden())
        } else {
            ProgressBar::new(total)
        };
        bar.set_style(
            ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg} · eta {eta}")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        bar.set_message(what.to_string());
        Self { bar, what: what.into(), total, done: AtomicU64::new(0), plain }
    }

    /// One more item done (from any thread).
    pub fn inc(&self) {
        self.bar.inc(1);
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        let tenth = |n: u64| n * 10 / self.total.max(1);
        if self.plain && tenth(done) > tenth(done - 1) {
            eprintln!("{}: {done}/{} ({} s)", self.what, self.total, self.bar.elapsed().as_secs());
        }
    }

    /// Prints a line above the bar.
    pub fn println(&self, line: &str) {
        self.bar.suspend(|| println!("{line}"));
    }

    /// Removes the bar (the command prints its own summary).
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
