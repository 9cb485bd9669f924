//! The `replay` node: a recorded node's outputs, sent again at their recorded timing.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use dora_node_api::{DoraNode, Event, EventStream};

use crate::recording::{read_recording, Recorded};
use crate::runtime::{linger, send, BuildContext, Launch, Node, Port};

/// The node's declaration.
pub struct ReplayNode;

/// Arguments of `garmentflow node replay`.
#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// The MCAP recording to play.
    #[arg(long)]
    recording: PathBuf,
    /// Whose recorded outputs to republish (e.g. camera).
    #[arg(long)]
    source: String,
    /// As fast as possible rather than at the recorded timing.
    #[arg(long)]
    fast: bool,
    /// Timing scale, 1.0 = as recorded, 0.5 = half speed.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
}

impl Node for ReplayNode {
    const NAME: &'static str = "replay";
    const ABOUT: &'static str = "Sends a recorded node's outputs again, under their own names, at the recorded timing.";
    const INPUTS: &'static [Port] =
        &[Port { name: "tick", payload: "timer", about: "the replay starts on its first input" }];
    const OUTPUTS: &'static [Port] =
        &[Port { name: "*", payload: "as recorded", about: "every recorded output of `--source`" }];
    type Args = ReplayArgs;

    fn build(args: ReplayArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        if !(args.speed.is_finite() && args.speed > 0.0) {
            eyre::bail!("--speed must be positive, got {}", args.speed);
        }
        let speed = (!args.fast).then_some(args.speed);
        let recording = ctx.path(&args.recording);
        Ok(Launch::Own(Box::new(move |node, events| run_replay(node, events, &recording, &args.source, speed))))
    }

    fn check(args: &ReplayArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        if !(args.speed.is_finite() && args.speed > 0.0) {
            eyre::bail!("--speed must be positive, got {}", args.speed);
        }
        let recording = ctx.path(&args.recording);
        crate::recording::read_recording(&recording)?;
        Ok(vec![recording])
    }
}

/// The `replay` node: republishes the recorded outputs of node `source` (topics `source/*`) as
/// its own outputs of the same names, at their recorded relative timing or as fast as possible.
/// It starts on its first input (a timer wired as `tick`) and idles after the last message
/// until the dataflow stops. `speed` scales the recorded timing (2.0: twice as fast); `None`
/// sends as fast as possible. dora 1.1's zenoh data plane can drop messages under congestion
/// (dora-rs/dora#3397), which bursts and a loaded machine provoke: regression tests replay slower.
pub fn run_replay(
    mut node: DoraNode,
    mut events: EventStream,
    recording: &Path,
    source: &str,
    speed: Option<f64>,
) -> eyre::Result<()> {
    let prefix = format!("{source}/");
    let messages: Vec<Recorded> =
        read_recording(recording)?.into_iter().filter(|m| m.topic.starts_with(&prefix)).collect();
    if messages.is_empty() {
        eyre::bail!("{}: no recorded outputs of node `{source}`", recording.display());
    }
    // Start on the first input (wire a timer as `tick`): sends made before the other nodes have
    // subscribed would be lost, and dora starts timers once the whole dataflow is up.
    loop {
        match events.recv() {
            Some(Event::Input { .. }) => break,
            Some(Event::Stop(_)) | None => return Ok(()),
            Some(_) => {}
        }
    }
    let (start, first) = (Instant::now(), messages[0].log_time);
    for m in messages {
        if let Some(speed) = speed {
            let due = start + Duration::from_nanos(m.log_time - first).div_f64(speed);
            // Waiting on the event stream lets a stop interrupt the replay.
            while let Some(wait) = due.checked_duration_since(Instant::now()) {
                match events.recv_timeout(wait) {
                    Some(Event::Stop(_)) => return Ok(()),
                    Some(_) => {}
                    None => std::thread::sleep(due.saturating_duration_since(Instant::now())),
                }
            }
        }
        send(&mut node, m.topic[prefix.len()..].to_string(), m.metadata, m.payload)?;
    }
    linger(&mut events);
    Ok(())
}

