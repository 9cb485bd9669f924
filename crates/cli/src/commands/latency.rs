//! `garmentflow latency`: per-output latencies of a recorded run (see `garmentflow record`): after
//! the camera's frame, and each output's own hop to the recorder.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use garmentflow_nodes::latency::{frame_latencies, hop_latencies, TopicLatency};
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
    // Each output's own hop to the recorder (dora's shared memory for large payloads), from the
    // sender's `sent_ns` stamp.
    let hops = hop_latencies(&messages);
    if rows.is_empty() && hops.is_empty() {
        eprintln!(
            "error: {}: no frame has both `{}` and another output, and no output has a `sent_ns` stamp",
            args.recording.display(),
            args.from
        );
        return ExitCode::from(1);
    }
    if !rows.is_empty() {
        print_table(&format!("after {}", args.from), &rows);
        println!();
    }
    if !hops.is_empty() {
        print_table("hop to the recorder", &hops);
    }
    ExitCode::SUCCESS
}

fn print_table(title: &str, rows: &[TopicLatency]) {
    println!("{title:<32} {:>6} {:>10} {:>10} {:>10}", "frames", "median ms", "p90 ms", "max ms");
    for r in rows {
        println!("{:<32} {:>6} {:>10.2} {:>10.2} {:>10.2}", r.topic, r.frames, r.median_ms, r.p90_ms, r.max_ms);
    }
}
