//! The cell's control plane on iceoryx2: a running executive answers requests (`status`,
//! `pause`, `resume`, `stop`, `retry`) from any process on the machine and publishes its status,
//! through shared memory and with no broker, beside the dataflow and without a change to it.
//!
//! Services, per cell (`GARMENTFLOW_CELL`, default `cell`):
//!
//! | service | pattern | payload |
//! |---|---|---|
//! | `garmentflow/<cell>/control` | request-response, one server | JSON [`Request`] → JSON [`Reply`] |
//! | `garmentflow/<cell>/control-requested` | event | a client sent a request (wakes the server) |
//! | `garmentflow/<cell>/control-answered` | event | the server answered (wakes the clients) |
//! | `garmentflow/<cell>/status` | publish-subscribe | JSON [`CellStatus`], on every change and every second |
//!
//! The server runs on its own thread (iceoryx2 ports stay on the thread that made them), so a
//! `status` is answered at once from the latest snapshot; a command is handed to the executive,
//! which carries it out at its next tick and answers with what it did.

use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use serde::{Deserialize, Serialize};

/// The cell name when none is given.
pub const DEFAULT_CELL: &str = "cell";

/// The largest request or reply, bytes (a status with the tree's longest failure fits many
/// times over); a longer one is refused, not truncated.
pub const MAX_MESSAGE: usize = 16 * 1024;

/// How long the server waits for the executive to carry out a command before answering that it
/// did not (a dataflow that stopped ticking).
const EXECUTIVE_ANSWER: Duration = Duration::from_secs(2);

/// How often the server thread looks at its stop flag and the status when no request wakes it.
const IDLE_WAKE: Duration = Duration::from_millis(50);

/// The status is published again this often when it has not changed: a watcher that joins late
/// gets it within this time, and one that hears nothing for a few periods knows the cell is gone.
pub const STATUS_HEARTBEAT: Duration = Duration::from_secs(1);

/// What an operator asks of a running cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Request {
    /// Where the task stands.
    Status,
    /// Halt the tree and stop the arm where it is; a gripper move under way goes on (a closed
    /// gripper keeps what it holds).
    Pause,
    /// Go on after a pause, every motion planned anew from the measured joints.
    Resume,
    /// Halt the task for good: the arm stopped, the gripper left as it is, the tree `halted`.
    Stop,
    /// Fail the attempt under way so that the tree starts its next one.
    Retry,
}

impl Request {
    /// Its name on the command line and in the protocol.
    pub fn as_str(self) -> &'static str {
        match self {
            Request::Status => "status",
            Request::Pause => "pause",
            Request::Resume => "resume",
            Request::Stop => "stop",
            Request::Retry => "retry",
        }
    }
}

/// The executive's status as the control plane reports it.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CellStatus {
    /// The cell's name.
    pub cell: String,
    /// `waiting`, `running`, `paused`, `succeeded`, `failed` or `halted`.
    pub phase: String,
    /// The running leaves.
    pub active: Vec<String>,
    /// The attempt under way of the innermost running retry.
    pub attempt: u64,
    /// The last failure, `Node: reason`.
    pub last_failure: Option<String>,
}

impl CellStatus {
    /// One line, as `garmentflow cell status` prints it.
    pub fn line(&self) -> String {
        let line =
            garmentflow_executive::status_line(&self.phase, &self.active, self.attempt, self.last_failure.as_deref());
        format!("{}: {line}", self.cell)
    }
}

/// The answer to a [`Request`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Reply {
    /// Whether the request was carried out.
    pub ok: bool,
    /// What was done, or why not.
    pub message: String,
    /// The status after it.
    pub status: CellStatus,
}

/// What can go wrong on the control plane.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// The name cannot name a cell.
    #[error("`{0}` is not a cell name: 1 to 64 letters, digits, `-` or `_`")]
    BadName(String),
    /// No executive of that name runs on this machine.
    #[error("no cell named `{0}` is running on this machine (no iceoryx2 service garmentflow/{0}/control)")]
    NoCell(String),
    /// Another executive already serves that name.
    #[error("a cell named `{0}` is already running on this machine: give this one another name (GARMENTFLOW_CELL)")]
    Taken(String),
    /// The cell did not answer in time: whether it acted is not known.
    #[error(
        "cell `{cell}` did not answer within {ms} ms: whether it acted is not known (ask `garmentflow cell status`)"
    )]
    NoAnswer {
        /// The cell.
        cell: String,
        /// How long was waited.
        ms: u128,
    },
    /// A message that is not the protocol's.
    #[error("cell `{cell}`: malformed message: {reason}")]
    Malformed {
        /// The cell.
        cell: String,
        /// What was wrong.
        reason: String,
    },
    /// iceoryx2 refused an operation.
    #[error("cell `{cell}`: iceoryx2: {what}")]
    Ipc {
        /// The cell.
        cell: String,
        /// The operation and iceoryx2's error.
        what: String,
    },
}

/// Checks a cell name (it becomes part of service names).
pub fn check_cell_name(cell: &str) -> Result<(), ControlError> {
    let ok =
        (1..=64).contains(&cell.len()) && cell.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
    if ok {
        Ok(())
    } else {
        Err(ControlError::BadName(cell.to_string()))
    }
}

fn service_name(cell: &str, service: &str) -> Result<ServiceName, ControlError> {
    ServiceName::new(&format!("garmentflow/{cell}/{service}"))
        .map_err(|e| ControlError::Ipc { cell: cell.into(), what: format!("service name: {e:?}") })
}

fn ipc(cell: &str, what: &str) -> impl Fn(&dyn std::fmt::Debug) -> ControlError {
    let (cell, what) = (cell.to_string(), what.to_string());
    move |e| ControlError::Ipc { cell: cell.clone(), what: format!("{what}: {e:?}") }
}

/// Where a request handed to the executive stands: the server gives up on one that the
/// executive has not taken in time, and the executive never carries out one given up on (the
/// client was told it was not done).
const HANDED: u8 = 0;
const TAKEN: u8 = 1;
const GIVEN_UP: u8 = 2;

/// A request handed to the executive; answer it once it is carried out (or refused).
pub struct PendingRequest {
    /// What is asked.
    pub request: Request,
    answer: mpsc::SyncSender<Reply>,
    state: Arc<AtomicU8>,
}

impl PendingRequest {
    /// Sends the answer back to the client (a client that gave up waiting is no error).
    pub fn answer(self, reply: Reply) {
        let _ = self.answer.send(reply);
    }
}

/// The executive's end: a thread serving the cell's services.
pub struct ControlServer {
    cell: String,
    latest: Arc<Mutex<CellStatus>>,
    requests: mpsc::Receiver<PendingRequest>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl ControlServer {
    /// Creates the services of `cell` and starts serving them. Fails if the name is bad or
    /// another executive already serves it.
    pub fn start(cell: &str) -> Result<Self, ControlError> {
        check_cell_name(cell)?;
        let latest =
            Arc::new(Mutex::new(CellStatus { cell: cell.into(), phase: "waiting".into(), ..Default::default() }));
        let (to_executive, requests) = mpsc::sync_channel(16);
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = mpsc::channel();
        let thread = {
            let (name, latest, stop) = (cell.to_string(), latest.clone(), stop.clone());
            std::thread::Builder::new()
                .name(format!("control {cell}"))
                .spawn(move || match ServerPorts::open(&name) {
                    Ok(ports) => {
                        let _ = ready_tx.send(Ok(()));
                        ports.serve(&latest, &to_executive, &stop);
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                    }
                })
                .map_err(|e| ControlError::Ipc { cell: cell.into(), what: format!("thread: {e}") })?
        };
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Self { cell: cell.into(), latest, requests, stop, thread: Some(thread) }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => Err(ControlError::Ipc { cell: cell.into(), what: "the server thread ended at start".into() }),
        }
    }

    /// The cell's name.
    pub fn cell(&self) -> &str {
        &self.cell
    }

    /// Updates the status the server answers and publishes (published when it changes).
    pub fn set_status(&self, mut status: CellStatus) {
        status.cell = self.cell.clone();
        if let Ok(mut latest) = self.latest.lock() {
            *latest = status;
        }
    }

    /// The commands that came in since the last call, oldest first.
    pub fn take_requests(&self) -> Vec<PendingRequest> {
        self.requests
            .try_iter()
            .filter(|p| p.state.compare_exchange(HANDED, TAKEN, Ordering::AcqRel, Ordering::Acquire).is_ok())
            .collect()
    }
}

impl Drop for ControlServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

type ControlService = iceoryx2::service::port_factory::request_response::PortFactory<ipc::Service, [u8], (), [u8], ()>;

/// The request-response service of `cell`, opened or created with the same settings at both
/// ends (iceoryx2 refuses to open a service whose settings differ).
fn control_service(node: &Node<ipc::Service>, cell: &str, create: bool) -> Result<ControlService, ControlError> {
    let builder = node
        .service_builder(&service_name(cell, "control")?)
        .request_response::<[u8], [u8]>()
        .max_servers(1)
        .max_clients(16)
        .max_active_requests_per_client(1);
    if create {
        builder.open_or_create().map_err(|e| ipc(cell, "control service")(&e))
    } else {
        builder.open().map_err(|e| match e {
            iceoryx2::service::builder::request_response::RequestResponseOpenError::DoesNotExist => {
                ControlError::NoCell(cell.into())
            }
            e => ipc(cell, "control service")(&e),
        })
    }
}

type StatusService = iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], ()>;

/// The status service of `cell`, with the same settings at both ends.
fn status_service(node: &Node<ipc::Service>, cell: &str) -> Result<StatusService, ControlError> {
    node.service_builder(&service_name(cell, "status")?)
        .publish_subscribe::<[u8]>()
        .max_publishers(1)
        .subscriber_max_buffer_size(4)
        .open_or_create()
        .map_err(|e| ipc(cell, "status service")(&e))
}

/// The event service `name` of `cell` (the wake-ups either way).
fn event_service(
    node: &Node<ipc::Service>,
    cell: &str,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, ControlError> {
    node.service_builder(&service_name(cell, name)?).event().open_or_create().map_err(|e| ipc(cell, name)(&e))
}

/// The server's iceoryx2 ports, made and used on the server thread.
struct ServerPorts {
    cell: String,
    _node: Node<ipc::Service>,
    server: iceoryx2::port::server::Server<ipc::Service, [u8], (), [u8], ()>,
    requested: iceoryx2::port::listener::Listener<ipc::Service>,
    answered: iceoryx2::port::notifier::Notifier<ipc::Service>,
    status: iceoryx2::port::publisher::Publisher<ipc::Service, [u8], ()>,
}

impl ServerPorts {
    fn open(cell: &str) -> Result<Self, ControlError> {
        let node = NodeBuilder::new().create::<ipc::Service>().map_err(|e| ipc(cell, "node")(&e))?;
        let control = control_service(&node, cell, true)?;
        let server = control.server_builder().initial_max_slice_len(MAX_MESSAGE).create().map_err(|e| match e {
            iceoryx2::service::port_factory::server::ServerCreateError::ExceedsMaxSupportedServers => {
                ControlError::Taken(cell.into())
            }
            e => ipc(cell, "server")(&e),
        })?;
        let event = |name: &str| event_service(&node, cell, name);
        let requested =
            event("control-requested")?.listener_builder().create().map_err(|e| ipc(cell, "listener")(&e))?;
        let answered = event("control-answered")?.notifier_builder().create().map_err(|e| ipc(cell, "notifier")(&e))?;
        let status = status_service(&node, cell)?
            .publisher_builder()
            .initial_max_slice_len(MAX_MESSAGE)
            .create()
            .map_err(|e| ipc(cell, "status publisher")(&e))?;
        Ok(Self { cell: cell.into(), _node: node, server, requested, answered, status })
    }

    fn serve(self, latest: &Mutex<CellStatus>, to_executive: &mpsc::SyncSender<PendingRequest>, stop: &AtomicBool) {
        let mut published: Option<(CellStatus, Instant)> = None;
        while !stop.load(Ordering::Relaxed) {
            if let Err(e) = self.requested.timed_wait(|_| {}, IDLE_WAKE) {
                eprintln!("control {}: waiting for requests: {e:?}", self.cell);
                std::thread::sleep(IDLE_WAKE);
            }
            loop {
                let active = match self.server.receive() {
                    Ok(Some(a)) => a,
                    Ok(None) => break,
                    Err(e) => {
                        eprintln!("control {}: receiving a request: {e:?}", self.cell);
                        break;
                    }
                };
                let reply = self.handle(active.payload(), latest, to_executive);
                let bytes = serde_json::to_vec(&reply).expect("a reply serialises");
                let sent = active
                    .loan_slice_uninit(bytes.len())
                    .map(|r| r.write_from_slice(&bytes))
                    .map_err(|e| format!("{e:?}"))
                    .and_then(|r| r.send().map_err(|e| format!("{e:?}")));
                if let Err(e) = sent {
                    eprintln!("control {}: answering a request: {e}", self.cell);
                }
                let _ = self.answered.notify();
            }
            let now = latest.lock().map(|s| s.clone()).unwrap_or_default();
            let due = match &published {
                Some((last, at)) => last != &now || at.elapsed() >= STATUS_HEARTBEAT,
                None => true,
            };
            if due {
                let bytes = serde_json::to_vec(&now).expect("a status serialises");
                if let Ok(sample) = self.status.loan_slice_uninit(bytes.len()) {
                    let _ = sample.write_from_slice(&bytes).send();
                }
                published = Some((now, Instant::now()));
            }
        }
    }

    fn handle(
        &self,
        payload: &[u8],
        latest: &Mutex<CellStatus>,
        to_executive: &mpsc::SyncSender<PendingRequest>,
    ) -> Reply {
        let status = || latest.lock().map(|s| s.clone()).unwrap_or_default();
        let request: Request = match serde_json::from_slice(payload) {
            Ok(r) => r,
            Err(e) => return Reply { ok: false, message: format!("malformed request: {e}"), status: status() },
        };
        if request == Request::Status {
            return Reply { ok: true, message: String::new(), status: status() };
        }
        let (answer, answered) = mpsc::sync_channel(1);
        let state = Arc::new(AtomicU8::new(HANDED));
        if to_executive.try_send(PendingRequest { request, answer, state: state.clone() }).is_err() {
            return Reply {
                ok: false,
                message: "the executive has too many requests waiting".into(),
                status: status(),
            };
        }
        if let Ok(reply) = answered.recv_timeout(EXECUTIVE_ANSWER) {
            return reply;
        }
        if state.compare_exchange(HANDED, GIVEN_UP, Ordering::AcqRel, Ordering::Acquire).is_ok() {
            return Reply {
                ok: false,
                message: format!(
                    "the executive did not take the request within {} s (is the dataflow ticking?); nothing was done",
                    EXECUTIVE_ANSWER.as_secs()
                ),
                status: status(),
            };
        }
        // Taken just now: the executive answers at the tick that carries it out.
        answered.recv_timeout(EXECUTIVE_ANSWER).unwrap_or_else(|_| Reply {
            ok: false,
            message: "the executive took the request but did not answer".into(),
            status: status(),
        })
    }
}

/// An operator's end: sends requests to a running cell.
pub struct ControlClient {
    cell: String,
    _node: Node<ipc::Service>,
    client: iceoryx2::port::client::Client<ipc::Service, [u8], (), [u8], ()>,
    requested: iceoryx2::port::notifier::Notifier<ipc::Service>,
    answered: iceoryx2::port::listener::Listener<ipc::Service>,
}

impl ControlClient {
    /// Attaches to the running cell `cell`; [`ControlError::NoCell`] when none runs.
    pub fn connect(cell: &str) -> Result<Self, ControlError> {
        check_cell_name(cell)?;
        let node = NodeBuilder::new().create::<ipc::Service>().map_err(|e| ipc(cell, "node")(&e))?;
        let control = control_service(&node, cell, false)?;
        let client = control
            .client_builder()
            .initial_max_slice_len(MAX_MESSAGE)
            .create()
            .map_err(|e| ipc(cell, "client")(&e))?;
        let event = |name: &str| event_service(&node, cell, name);
        let requested =
            event("control-requested")?.notifier_builder().create().map_err(|e| ipc(cell, "notifier")(&e))?;
        let answered = event("control-answered")?.listener_builder().create().map_err(|e| ipc(cell, "listener")(&e))?;
        Ok(Self { cell: cell.into(), _node: node, client, requested, answered })
    }

    /// Sends `request` and waits up to `timeout` for the answer.
    pub fn request(&self, request: Request, timeout: Duration) -> Result<Reply, ControlError> {
        let bytes = serde_json::to_vec(&request).expect("a request serialises");
        let pending = self
            .client
            .loan_slice_uninit(bytes.len())
            .map_err(|e| ipc(&self.cell, "loan")(&e))?
            .write_from_slice(&bytes)
            .send()
            .map_err(|e| ipc(&self.cell, "send")(&e))?;
        self.requested.notify().map_err(|e| ipc(&self.cell, "notify")(&e))?;
        let start = Instant::now();
        loop {
            if let Some(response) = pending.receive().map_err(|e| ipc(&self.cell, "receive")(&e))? {
                let malformed = |reason: String| ControlError::Malformed { cell: self.cell.clone(), reason };
                if response.payload().len() > MAX_MESSAGE {
                    return Err(malformed(format!("a reply of {} bytes", response.payload().len())));
                }
                return serde_json::from_slice(response.payload()).map_err(|e| malformed(e.to_string()));
            }
            let left = timeout.saturating_sub(start.elapsed());
            if left.is_zero() {
                return Err(ControlError::NoAnswer { cell: self.cell.clone(), ms: timeout.as_millis() });
            }
            self.answered.timed_wait(|_| {}, left).map_err(|e| ipc(&self.cell, "wait")(&e))?;
        }
    }
}

/// A watcher of a running cell's published status.
pub struct StatusWatch {
    cell: String,
    _node: Node<ipc::Service>,
    subscriber: iceoryx2::port::subscriber::Subscriber<ipc::Service, [u8], ()>,
}

impl StatusWatch {
    /// Subscribes to the status of the running cell `cell`; [`ControlError::NoCell`] when none runs.
    pub fn open(cell: &str) -> Result<Self, ControlError> {
        check_cell_name(cell)?;
        let node = NodeBuilder::new().create::<ipc::Service>().map_err(|e| ipc(cell, "node")(&e))?;
        control_service(&node, cell, false)?; // the cell runs: its control service is there
        let subscriber =
            status_service(&node, cell)?.subscriber_builder().create().map_err(|e| ipc(cell, "subscriber")(&e))?;
        Ok(Self { cell: cell.into(), _node: node, subscriber })
    }

    /// The next status published, waiting up to `timeout` ([`ControlError::NoAnswer`] after
    /// it: a running cell publishes at least every [`STATUS_HEARTBEAT`]).
    pub fn next(&self, timeout: Duration) -> Result<CellStatus, ControlError> {
        let start = Instant::now();
        loop {
            if let Some(sample) = self.subscriber.receive().map_err(|e| ipc(&self.cell, "receive")(&e))? {
                return serde_json::from_slice(sample.payload())
                    .map_err(|e| ControlError::Malformed { cell: self.cell.clone(), reason: e.to_string() });
            }
            if start.elapsed() >= timeout {
                return Err(ControlError::NoAnswer { cell: self.cell.clone(), ms: timeout.as_millis() });
            }
            // Status comes at most 20 times a second: a short sleep costs nothing here.
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unique(name: &str) -> String {
        format!("test-{name}-{}", std::process::id())
    }

    #[test]
    fn bad_names_are_refused_before_any_service_is_made() {
        for bad in ["", "a/b", "with space", &"x".repeat(65)] {
            assert!(matches!(ControlClient::connect(bad), Err(ControlError::BadName(_))), "{bad:?}");
            assert!(matches!(ControlServer::start(bad), Err(ControlError::BadName(_))), "{bad:?}");
        }
    }

    #[test]
    fn no_cell_of_that_name_is_a_clear_error() {
        let e = ControlClient::connect(&unique("nobody")).err().expect("nothing runs under that name");
        assert!(matches!(e, ControlError::NoCell(_)), "{e}");
        assert!(e.to_string().contains("no cell named"), "{e}");
    }

    #[test]
    fn a_second_server_for_one_cell_is_refused() {
        let cell = unique("taken");
        let _first = ControlServer::start(&cell).unwrap();
        let e = ControlServer::start(&cell).err().expect("one executive per cell");
        assert!(matches!(e, ControlError::Taken(_)), "{e}");
    }

    #[test]
    fn status_is_answered_from_the_latest_snapshot_and_commands_by_the_executive() {
        let cell = unique("roundtrip");
        let server = ControlServer::start(&cell).unwrap();
        server.set_status(CellStatus {
            phase: "running".into(),
            active: vec!["Lift".into()],
            attempt: 1,
            ..Default::default()
        });
        let client = ControlClient::connect(&cell).unwrap();
        let reply = client.request(Request::Status, Duration::from_secs(5)).unwrap();
        assert!(reply.ok);
        assert_eq!((reply.status.cell.as_str(), reply.status.phase.as_str()), (cell.as_str(), "running"));
        assert_eq!(reply.status.active, ["Lift"]);

        // A command waits for the executive: here a thread that plays it.
        let name = cell.clone();
        let executive = std::thread::spawn(move || {
            let start = Instant::now();
            loop {
                if let Some(p) = server.take_requests().into_iter().next() {
                    assert_eq!(p.request, Request::Pause);
                    let status = CellStatus { cell: name, phase: "paused".into(), ..Default::default() };
                    p.answer(Reply { ok: true, message: "paused".into(), status });
                    return server;
                }
                assert!(start.elapsed() < Duration::from_secs(5), "no request reached the executive");
                std::thread::sleep(Duration::from_millis(5));
            }
        });
        let reply = client.request(Request::Pause, Duration::from_secs(5)).unwrap();
        assert_eq!((reply.ok, reply.message.as_str(), reply.status.phase.as_str()), (true, "paused", "paused"));
        let server = executive.join().unwrap();

        // An executive that never takes the request: the server says so instead of hanging.
        let reply = client.request(Request::Stop, Duration::from_secs(5)).unwrap();
        assert!(!reply.ok && reply.message.contains("did not take the request"), "{reply:?}");
        assert!(server.take_requests().is_empty(), "a request given up on is never carried out");

        // The published status: a watcher that joins late hears it within the heartbeat.
        let watch = StatusWatch::open(&cell).unwrap();
        server.set_status(CellStatus { phase: "succeeded".into(), ..Default::default() });
        let start = Instant::now();
        let heard = loop {
            let s = watch.next(STATUS_HEARTBEAT * 3).unwrap();
            if s.phase == "succeeded" || start.elapsed() > STATUS_HEARTBEAT * 3 {
                break s;
            }
        };
        assert_eq!((heard.cell.as_str(), heard.phase.as_str()), (server.cell(), "succeeded"));
        drop(server);
        assert!(
            matches!(watch.next(STATUS_HEARTBEAT * 2), Err(ControlError::NoAnswer { .. })),
            "a stopped cell is silent"
        );
    }
}
