//! `garmentflow latency`: per-output latencies of a recorded run (see `garmentflow record`).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use garmentflow_nodes::latency::frame_latencies;
use garmentflow_nodes::recording::read_recording;

/// Arguments of `garmentflow latency`.
#[derive(Args)]
pub struct LatencyArgs {
    /// An MCAP recording made with `garmentflow record` (or a `record` node).
    recording: PathBuf,
    /// The output every other is measured from.
    #[arg(long, default_value = "camera/depth")]
    from: String,
}

/// Prints one line per output: frames, median, 90th percentile and maximum in milliseconds.
pub fn run(args: &LatencyArgs) -> ExitCode {
    let messages = match read_recording(&args.recording) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: {}: {e:#}", args.recording.display());
            return ExitCode::from(1);
        }
    };
    let rows = frame_latencies(&messages, &args.from);
    if rows.is_empty() {
        eprintln!("error: {}: no frame has both `{}` and another output", args.recording.display(), args.from);
        return ExitCode::from(1);
    }
    println!(
        "{:<32} {:>6} {:>10} {:>10} {:>10}",
        format!("after {}", args.from),
        "frames",
        "median ms",
        "p90 ms",
        "max ms"
    );
    for r in rows {
        println!("{:<32} {:>6} {:>10.2} {:>10.2} {:>10.2}", r.topic, r.frames, r.median_ms, r.p90_ms, r.max_ms);
    }
    ExitCode::SUCCESS
}
