//! The dataflow nodes of the cell: thin dora-rs adapters around the operator cores.
//!
//! Every node is a [`Stage`]: it turns one input message into zero or more output messages.
//! [`run_stage`] connects a stage to dora (receive, call, send); the same stage runs under the
//! daemon, under dora's integration-testing mode, or directly in tests. Messages are described
//! in `ARCHITECTURE.md`.

pub mod camera;
pub mod cell;
pub mod join;
pub mod latency;
pub mod launch;
pub mod lockstep;
pub mod message;
pub mod pipeline;
pub mod recording;
pub mod segmenter;
pub mod sim;
pub mod viz;

use std::time::Duration;

use dora_node_api::{DoraNode, Event, EventStream, IntoArrow, MetadataParameters};

pub use launch::{build_stage, ports, run_node, NodeSettings, NODES};
pub use message::{Outbox, Payload};

/// A node's behaviour: one input in, outputs into the outbox.
pub trait Stage {
    /// Handles input `id`. An error is logged and the message dropped; the node keeps running,
    /// because one bad frame must not stop the cell.
    fn on_input(
        &mut self,
        id: &str,
        metadata: &MetadataParameters,
        data: &dora_node_api::DoraArray,
        out: &mut Outbox,
    ) -> eyre::Result<()>;

    /// Whether the stage has nothing more to send (a replay that played its last frame); the
    /// node then idles until the dataflow stops (see [`linger`]).
    fn finished(&self) -> bool {
        false
    }

    /// Called once when the dataflow stops, before the node exits (the executive halts its tree,
    /// the robot stops the arm); what it queues is still sent.
    fn on_stop(&mut self, _out: &mut Outbox) {}
}

/// Runs `stage` on the node's events until the dataflow stops, sending whatever it produces.
pub fn run_stage(mut stage: Box<dyn Stage>, mut node: DoraNode, mut events: EventStream) -> eyre::Result<()> {
    let mut out = Outbox::default();
    let mut stopping = false;
    loop {
        // A stop can arrive before inputs already queued: keep handling them until the stream
        // ends, with a deadline in case it does not.
        let event = if stopping { events.recv_timeout(Duration::from_secs(5)) } else { events.recv() };
        let Some(event) = event else { break };
        match event {
            Event::Input { id, metadata, data } => {
                if let Err(e) = stage.on_input(id.as_str(), &metadata.parameters, &data, &mut out) {
                    eprintln!("warning: {} input `{id}`: {e:#}", node.id());
                }
                for (output, params, payload) in out.drain() {
                    send(&mut node, output, params, payload)?;
                }
                if stage.finished() {
                    linger(&mut events);
                    break;
                }
            }
            Event::Stop(_) if !stopping => {
                stopping = true;
                stage.on_stop(&mut out);
                for (output, params, payload) in out.drain() {
                    // The daemon may already refuse outputs while stopping; that is not an error.
                    if let Err(e) = send(&mut node, output, params, payload) {
                        eprintln!("warning: {} while stopping: {e:#}", node.id());
                    }
                }
            }
            Event::Stop(_) => {}
            _ if stage.finished() => {
                linger(&mut events);
                break;
            }
            Event::InputClosed { .. } | Event::InputRecovered { .. } | Event::NodeRestarted { .. } => {}
            Event::Error(e) => eprintln!("warning: {}: {e}", node.id()),
            _ => {}
        }
    }
    Ok(())
}

/// Keeps a source node that has sent everything alive until the dataflow stops. A node that
/// exits while downstream nodes still hold or queue its messages can lose them (measured with
/// dora 1.1: a burst replayed by an exiting node lost frames), so sources end with the dataflow
/// (`dora stop`, Ctrl-C or `dora run --stop-after`).
pub fn linger(events: &mut EventStream) {
    loop {
        match events.recv() {
            Some(Event::Stop(_)) | None => return,
            Some(_) => {}
        }
    }
}

/// Metadata key of the wall-clock time an output was handed to dora, ns since the Unix epoch
/// (Integer): a recorder's receive time minus it is the hop's latency (`garmentflow latency`).
pub const SENT_NS: &str = "sent_ns";

/// Sends one payload as output `output`, stamped with [`SENT_NS`].
pub fn send(node: &mut DoraNode, output: String, mut params: MetadataParameters, payload: Payload) -> eyre::Result<()> {
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    params.insert(SENT_NS.into(), dora_node_api::Parameter::Integer(now.as_nanos() as i64));
    let sent = match payload {
        Payload::U8(v) => node.send_output(output.into(), params, v.into_arrow()),
        Payload::U16(v) => node.send_output(output.into(), params, v.into_arrow()),
        Payload::U32(v) => node.send_output(output.into(), params, v.into_arrow()),
        Payload::F64(v) => node.send_output(output.into(), params, v.into_arrow()),
    };
    sent.map_err(|e| eyre::eyre!("sending an output: {e}"))
}
