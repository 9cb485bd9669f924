//! The hop of one 640×480 depth frame (UInt16, 614 KB) from one stage to the next, three ways:
//!
//! * in process: the payload handed on as the Arrow array dora delivers and read back as a
//!   borrowed slice — what the lockstep runner and the in-process tests do;
//! * iceoryx2: a publish-subscribe hop through shared memory between two threads (the same
//!   mechanism as between processes), woken by an event; measured as a round trip, the frame one
//!   way and an 8-byte acknowledgement back;
//! * a tap: the frame onto the cell's depth tap, as the segmenter shows every input it gets;
//! * dora: not here (it needs the daemon) — `garmentflow latency` reads each hop from a recorded
//!   dataflow's `sent_ns` stamps (see the README).

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use garmentflow_nodes::runtime::Payload;
use iceoryx2::prelude::*;

const WIDTH: usize = 640;
const HEIGHT: usize = 480;

fn frame() -> Vec<u16> {
    (0..WIDTH * HEIGHT).map(|i| 600 + (i % 97) as u16).collect()
}

fn in_process(c: &mut Criterion) {
    let depth = frame();
    c.bench_function("depth frame hop, in process (Arrow array, borrowed read)", |b| {
        b.iter(|| {
            let array = Payload::U16(depth.clone()).into_arrow();
            let read: &[u16] = (&array).try_into().expect("UInt16");
            black_box(read[WIDTH * HEIGHT / 2])
        })
    });
}

/// The far end: receives each frame, checks its size and acknowledges it with its middle value.
fn echo(node: Node<ipc::Service>, prefix: String, stop: std::sync::Arc<std::sync::atomic::AtomicBool>) {
    let name = |s: &str| ServiceName::new(&format!("{prefix}/{s}")).expect("a valid service name");
    let frames = node.service_builder(&name("frame")).publish_subscribe::<[u16]>().open_or_create().unwrap();
    let subscriber = frames.subscriber_builder().create().unwrap();
    let acks = node.service_builder(&name("ack")).publish_subscribe::<u64>().open_or_create().unwrap();
    let publisher = acks.publisher_builder().create().unwrap();
    let wake = node.service_builder(&name("frame-ready")).event().open_or_create().unwrap();
    let listener = wake.listener_builder().create().unwrap();
    let done = node.service_builder(&name("ack-ready")).event().open_or_create().unwrap();
    let notifier = done.notifier_builder().create().unwrap();
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        listener.timed_wait(|_| {}, Duration::from_millis(50)).unwrap();
        while let Some(sample) = subscriber.receive().unwrap() {
            let payload = sample.payload();
            assert_eq!(payload.len(), WIDTH * HEIGHT);
            publisher.send_copy(payload[WIDTH * HEIGHT / 2] as u64).unwrap();
            notifier.notify().unwrap();
        }
    }
}

fn iceoryx2_hop(c: &mut Criterion) {
    let prefix = format!("garmentflow-bench-{}", std::process::id());
    let name = |s: &str| ServiceName::new(&format!("{prefix}/{s}")).expect("a valid service name");
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let frames = node.service_builder(&name("frame")).publish_subscribe::<[u16]>().open_or_create().unwrap();
    let publisher = frames.publisher_builder().initial_max_slice_len(WIDTH * HEIGHT).create().unwrap();
    let acks = node.service_builder(&name("ack")).publish_subscribe::<u64>().open_or_create().unwrap();
    let subscriber = acks.subscriber_builder().create().unwrap();
    let wake = node.service_builder(&name("frame-ready")).event().open_or_create().unwrap();
    let notifier = wake.notifier_builder().create().unwrap();
    let done = node.service_builder(&name("ack-ready")).event().open_or_create().unwrap();
    let listener = done.listener_builder().create().unwrap();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let far = {
        let (prefix, stop) = (prefix.clone(), stop.clone());
        std::thread::spawn(move || echo(NodeBuilder::new().create::<ipc::Service>().unwrap(), prefix, stop))
    };
    std::thread::sleep(Duration::from_millis(200)); // the far end's ports connect
    let depth = frame();
    c.bench_function("depth frame round trip, iceoryx2 (two threads, shared memory)", |b| {
        b.iter_custom(|n| {
            let start = Instant::now();
            for _ in 0..n {
                let sample = publisher.loan_slice_uninit(WIDTH * HEIGHT).unwrap().write_from_slice(&depth);
                sample.send().unwrap();
                notifier.notify().unwrap();
                let mut waits = 0;
                let ack = loop {
                    if let Some(a) = subscriber.receive().unwrap() {
                        break *a.payload();
                    }
                    waits += 1;
                    assert!(waits <= 10, "no acknowledgement within 10 s: the far end is gone");
                    listener.timed_wait(|_| {}, Duration::from_secs(1)).unwrap();
                };
                black_box(ack);
            }
            start.elapsed()
        })
    });
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    far.join().unwrap();
}

/// The control plane's `status` round trip: `garmentflow cell status`'s request to a running
/// executive's server thread and its answer (the executive's own thread is not involved).
fn control_status(c: &mut Criterion) {
    use garmentflow_nodes::control::{CellStatus, ControlClient, ControlServer, Request};
    let cell = format!("bench-{}", std::process::id());
    let server = ControlServer::start(&cell, None).expect("the control plane starts");
    server.set_status(CellStatus {
        phase: "running".into(),
        active: vec!["OverHook".into()],
        attempt: 1,
        ..Default::default()
    });
    let client = ControlClient::connect(&cell).expect("the client attaches");
    c.bench_function("control plane status round trip (iceoryx2 request-response, two threads)", |b| {
        b.iter(|| black_box(client.request(Request::Status, Duration::from_secs(5)).expect("an answer")))
    });
}

/// A segmenter's depth input onto the cell's tap (`garmentflow cell tap depth`): the frame
/// copied into a shared-memory sample, what every tapped frame costs its node.
fn depth_tap(c: &mut Criterion) {
    use dora_node_api::{MetadataParameters, Parameter};
    use garmentflow_nodes::control::NodePlane;
    use garmentflow_nodes::runtime::CellPlane;
    let cell = format!("bench-tap-{}", std::process::id());
    let mut plane = NodePlane::open(&cell, None).expect("the plane opens");
    let mut meta = MetadataParameters::new();
    meta.insert("width".into(), Parameter::Integer(WIDTH as i64));
    meta.insert("height".into(), Parameter::Integer(HEIGHT as i64));
    meta.insert("frame_id".into(), Parameter::String("sim000001".into()));
    let array = Payload::U16(frame()).into_arrow();
    c.bench_function("depth frame onto its tap (iceoryx2 sample)", |b| b.iter(|| plane.tap("depth", &meta, &array)));
}

criterion_group!(benches, in_process, iceoryx2_hop, control_status, depth_tap);
criterion_main!(benches);
