//! The cell's control plane on iceoryx2: a running executive answers requests (`status`,
//! `pause`, `resume`, `stop`, `retry`, `profile`) from any process on the machine and publishes
//! its status, through shared memory and with no broker, beside the dataflow and without a change
//! to it; the cell's other nodes follow its orders (switch the region profile, end).
//!
//! Services, per cell (`GARMENTFLOW_CELL`, default `cell`):
//!
//! | service | pattern | payload |
//! |---|---|---|
//! | `garmentflow/<cell>/control` | request-response, one server | JSON [`Request`] → JSON [`Reply`] |
//! | `garmentflow/<cell>/control-requested` | event | a client sent a request (wakes the server) |
//! | `garmentflow/<cell>/control-answered` | event | the server answered (wakes the clients) |
//! | `garmentflow/<cell>/status` | publish-subscribe | JSON [`CellStatus`], on every change and every second |
//! | `garmentflow/<plane>/orders` | publish-subscribe, history 1 | JSON orders to every node of the dataflow: the region profile, whether to end ([`NodePlane`]) |
//! | `garmentflow/<plane>/stages` | publish-subscribe, a publisher per node | JSON [`StageReport`]: each node's rate and handling time, every second ([`StageWatch`]) |
//! | `garmentflow/<plane>/tap/<input>` | publish-subscribe, history 1 | the latest frame of a tapped input — `depth` (the segmenter's), `mask` (the clusterer's) — read in place ([`TapWatch`], [`TapFrame`]) |
//!
//! The server runs on its own thread (iceoryx2 ports stay on the thread that made them), so a
//! `status` is answered at once from the latest snapshot; a command is handed to the executive,
//! which carries it out at its next tick and answers with what it did.
//!
//! The cell's name is for operators; the nodes of a dataflow meet their executive on services
//! named by the dataflow they share (`<plane>` is `dataflow-<dora's uuid>` under dora, read by
//! every node from the configuration dora starts it with, and the cell's name in process), so
//! no node needs the cell's name, and a second dataflow on the machine never hears the first's
//! orders. The orders service keeps its last message for nodes that subscribe late (a
//! perception node restarted by dora takes the switched profile, not its dataflow's).

use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use serde::{Deserialize, Serialize};

use dora_node_api::{DoraArray, MetadataParameters};

use crate::runtime::{CellOrder, CellPlane, StageReport};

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
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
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
    /// The tree's outline (answered in [`Reply::tree`]).
    Tree,
    /// Switch the cell's region profile: the perception nodes use it from their next frame on.
    Profile {
        /// The profile file, an absolute path on the cell's machine.
        path: String,
    },
}

impl Request {
    /// Its name on the command line and in the protocol.
    pub fn as_str(&self) -> &'static str {
        match self {
            Request::Status => "status",
            Request::Pause => "pause",
            Request::Resume => "resume",
            Request::Stop => "stop",
            Request::Retry => "retry",
            Request::Tree => "tree",
            Request::Profile { .. } => "profile",
        }
    }
}

/// The executive's status as the control plane reports it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CellStatus {
    /// The cell's name.
    pub cell: String,
    /// Where its nodes meet the executive ([`plane_of`]): what a [`StageWatch`] opens.
    #[serde(default)]
    pub plane: String,
    /// `waiting`, `running`, `paused`, `succeeded`, `failed` or `halted`.
    pub phase: String,
    /// The running leaves.
    pub active: Vec<String>,
    /// Their UIDs ([`TreeLine::uid`]): which of several nodes of one name runs.
    #[serde(default)]
    pub active_uids: Vec<u16>,
    /// The attempt under way of the innermost running retry.
    pub attempt: u64,
    /// The last failure, `Node: reason`.
    pub last_failure: Option<String>,
    /// The region profile the operator switched to (`None`: the dataflow's own).
    #[serde(default)]
    pub profile: Option<String>,
    /// The arm's measured joints, radians (none before the first robot state).
    #[serde(default)]
    pub joints: Option<[f64; 6]>,
    /// The fingers' opening, metres.
    #[serde(default)]
    pub gripper_width: Option<f64>,
    /// The latest perception result the executive took in.
    #[serde(default)]
    pub perception: Option<PerceptionSeen>,
}

/// A perception result as the status reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PerceptionSeen {
    /// The camera frame.
    pub frame_id: String,
    /// The grasp, `[x, y, z, qx, qy, qz, qw]` in the robot's base frame (m), if one was found.
    pub grasp: Option<[f64; 7]>,
    /// Why none was found.
    pub no_grasp: Option<String>,
}

/// One node of the tree's outline, as [`Request::Tree`] answers it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TreeLine {
    /// The node's UID (BT.CPP's numbering).
    pub uid: u16,
    /// Depth below the root (0).
    pub depth: usize,
    /// The node's type.
    pub id: String,
    /// Its name (what [`CellStatus::active`] lists for a running leaf).
    pub name: String,
}

impl TreeLine {
    /// Whether `status` has this node running.
    pub fn is_running(&self, status: &CellStatus) -> bool {
        status.active_uids.contains(&self.uid)
    }
}

impl CellStatus {
    /// One line, as `garmentflow cell status` prints it.
    pub fn line(&self) -> String {
        let line =
            garmentflow_executive::status_line(&self.phase, &self.active, self.attempt, self.last_failure.as_deref());
        match &self.profile {
            Some(p) => format!("{}: {line} (profile {p})", self.cell),
            None => format!("{}: {line}", self.cell),
        }
    }
}

/// The answer to a [`Request`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reply {
    /// Whether the request was carried out.
    pub ok: bool,
    /// What was done, or why not.
    pub message: String,
    /// The status after it.
    pub status: CellStatus,
    /// The tree's outline, answering [`Request::Tree`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tree: Option<Vec<TreeLine>>,
}

impl Reply {
    /// A reply with no tree.
    pub fn new(ok: bool, message: impl Into<String>, status: CellStatus) -> Self {
        Self { ok, message: message.into(), status, tree: None }
    }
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

/// An iceoryx2 node for `cell`'s ports. iceoryx2 logs at warning level by default (a line on
/// every start that it found no config file, which is normal): only errors are shown, unless
/// `IOX2_LOG_LEVEL` asks for more.
fn iceoryx2_node(cell: &str) -> Result<Node<ipc::Service>, ControlError> {
    static QUIET: std::sync::Once = std::sync::Once::new();
    QUIET.call_once(|| set_log_level_from_env_or(LogLevel::Error));
    NodeBuilder::new().create::<ipc::Service>().map_err(|e| ipc(cell, "node")(&e))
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
    plane: String,
    latest: Arc<Mutex<CellStatus>>,
    orders: Arc<Mutex<Orders>>,
    tree: Arc<Mutex<Vec<TreeLine>>>,
    requests: mpsc::Receiver<PendingRequest>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl ControlServer {
    /// Creates the services of `cell` and starts serving them; its orders go to the nodes of
    /// `dataflow` (dora's id; `None` in process), on the services [`plane_of`] names. Fails if
    /// the name is bad or another executive already serves it.
    pub fn start(cell: &str, dataflow: Option<&str>) -> Result<Self, ControlError> {
        check_cell_name(cell)?;
        let latest =
            Arc::new(Mutex::new(CellStatus { cell: cell.into(), phase: "waiting".into(), ..Default::default() }));
        let orders = Arc::new(Mutex::new(Orders::default()));
        let tree = Arc::new(Mutex::new(Vec::new()));
        let (to_executive, requests) = mpsc::sync_channel(16);
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = mpsc::channel();
        let plane = plane_of(cell, dataflow);
        let thread = {
            let shared = Shared { latest: latest.clone(), orders: orders.clone(), tree: tree.clone() };
            let (name, plane, stop) = (cell.to_string(), plane.clone(), stop.clone());
            std::thread::Builder::new()
                .name(format!("control {cell}"))
                .spawn(move || match ServerPorts::open(&name, &plane) {
                    Ok(ports) => {
                        let _ = ready_tx.send(Ok(()));
                        ports.serve(&shared, &to_executive, &stop);
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                    }
                })
                .map_err(|e| ControlError::Ipc { cell: cell.into(), what: format!("thread: {e}") })?
        };
        match ready_rx.recv() {
            Ok(Ok(())) => {
                Ok(Self { cell: cell.into(), plane, latest, orders, tree, requests, stop, thread: Some(thread) })
            }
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

    /// Updates the status the server answers and publishes (published when it changes);
    /// returns it as published, named by the cell.
    pub fn set_status(&self, mut status: CellStatus) -> CellStatus {
        status.cell = self.cell.clone();
        status.plane = self.plane.clone();
        if let Ok(mut latest) = self.latest.lock() {
            *latest = status.clone();
        }
        status
    }

    /// Sets the tree's outline, which `tree` requests are answered with.
    pub fn set_tree(&self, outline: Vec<TreeLine>) {
        if let Ok(mut tree) = self.tree.lock() {
            *tree = outline;
        }
    }

    /// Orders the cell's nodes to switch to the region profile `path` (checked by the caller).
    pub fn order_profile(&self, path: &str) {
        if let Ok(mut orders) = self.orders.lock() {
            orders.profile = Some(path.to_string());
        }
    }

    /// Orders the cell's nodes to end (the task was stopped): the dataflow ends once all have.
    pub fn order_end(&self) {
        if let Ok(mut orders) = self.orders.lock() {
            orders.end = true;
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

/// What the server thread shares with the executive.
struct Shared {
    latest: Arc<Mutex<CellStatus>>,
    orders: Arc<Mutex<Orders>>,
    tree: Arc<Mutex<Vec<TreeLine>>>,
}

/// What the executive orders the nodes of its dataflow, as one message: the whole of it each
/// time, so that a node that joins late needs only the last.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
struct Orders {
    /// The region profile to use, when the operator switched it.
    profile: Option<String>,
    /// Whether to end.
    end: bool,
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

/// The orders service of `cell`, with the same settings at both ends (a node may create it before
/// its executive starts).
/// Where a cell's nodes meet its executive: the dataflow under dora, the cell in process.
pub fn plane_of(cell: &str, dataflow: Option<&str>) -> String {
    match dataflow {
        Some(id) => format!("dataflow-{id}"),
        None => cell.to_string(),
    }
}

fn orders_service(node: &Node<ipc::Service>, plane: &str) -> Result<StatusService, ControlError> {
    let cell = plane;
    node.service_builder(&service_name(plane, "orders")?)
        .publish_subscribe::<[u8]>()
        .max_publishers(1)
        .max_subscribers(64)
        .max_nodes(128)
        .history_size(1)
        .subscriber_max_buffer_size(2)
        .open_or_create()
        .map_err(|e| ipc(cell, "orders service")(&e))
}

/// The stage-report service of `cell`: a publisher per node.
fn stages_service(node: &Node<ipc::Service>, plane: &str) -> Result<StatusService, ControlError> {
    let cell = plane;
    node.service_builder(&service_name(plane, "stages")?)
        .publish_subscribe::<[u8]>()
        .max_publishers(64)
        .max_subscribers(8)
        .max_nodes(128)
        .subscriber_max_buffer_size(4)
        .open_or_create()
        .map_err(|e| ipc(cell, "stages service")(&e))
}

/// The largest stage report, bytes.
const MAX_REPORT: usize = 1024;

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
    orders: iceoryx2::port::publisher::Publisher<ipc::Service, [u8], ()>,
    orders_failing: std::cell::Cell<bool>,
}

impl ServerPorts {
    fn open(cell: &str, plane: &str) -> Result<Self, ControlError> {
        let node = iceoryx2_node(cell)?;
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
        let orders = orders_service(&node, plane)?
            .publisher_builder()
            .initial_max_slice_len(MAX_MESSAGE)
            .create()
            .map_err(|e| ipc(cell, "orders publisher")(&e))?;
        let orders_failing = std::cell::Cell::new(false);
        Ok(Self { cell: cell.into(), _node: node, server, requested, answered, status, orders, orders_failing })
    }

    /// Publishes the orders when they changed since `sent`; hands the last ones to nodes that
    /// subscribed since.
    fn publish_orders(&self, orders: &Mutex<Orders>, sent: &mut Option<Orders>) {
        let now = orders.lock().map(|o| o.clone()).unwrap_or_default();
        if sent.as_ref() != Some(&now) {
            let bytes = serde_json::to_vec(&now).expect("orders serialise");
            let published = match self.orders.loan_slice_uninit(bytes.len()) {
                Ok(sample) => sample.write_from_slice(&bytes).send().map(|_| ()).map_err(|e| format!("{e:?}")),
                Err(e) => Err(format!("{e:?}")),
            };
            match published {
                Ok(()) => *sent = Some(now),
                // Tried again every wake-up; said once.
                Err(e) if !self.orders_failing.replace(true) => {
                    eprintln!("control {}: the nodes cannot be told their orders yet: {e}", self.cell)
                }
                Err(_) => {}
            }
        }
        let _ = self.orders.update_connections();
    }

    fn serve(self, shared: &Shared, to_executive: &mpsc::SyncSender<PendingRequest>, stop: &AtomicBool) {
        let (latest, orders) = (&*shared.latest, &*shared.orders);
        let mut published: Option<(CellStatus, Instant)> = None;
        let mut sent_orders = None;
        while !stop.load(Ordering::Relaxed) {
            self.publish_orders(orders, &mut sent_orders);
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
                let reply = self.handle(active.payload(), shared, to_executive);
                // The orders a command gave go out before its answer: a client told `ok` may
                // count on the nodes having been told.
                self.publish_orders(orders, &mut sent_orders);
                let mut bytes = serde_json::to_vec(&reply).expect("a reply serialises");
                if bytes.len() > MAX_MESSAGE {
                    let message =
                        format!("the reply ({} bytes) exceeds the control plane's {MAX_MESSAGE}", bytes.len());
                    bytes = serde_json::to_vec(&Reply::new(false, message, reply.status)).expect("a reply serialises");
                }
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

    fn handle(&self, payload: &[u8], shared: &Shared, to_executive: &mpsc::SyncSender<PendingRequest>) -> Reply {
        let status = || shared.latest.lock().map(|s| s.clone()).unwrap_or_default();
        let request: Request = match serde_json::from_slice(payload) {
            Ok(r) => r,
            Err(e) => return Reply::new(false, format!("malformed request: {e}"), status()),
        };
        match request {
            Request::Status => return Reply::new(true, "", status()),
            Request::Tree => {
                let tree = shared.tree.lock().map(|t| t.clone()).unwrap_or_default();
                return Reply { tree: Some(tree), ..Reply::new(true, "", status()) };
            }
            _ => {}
        }
        let (answer, answered) = mpsc::sync_channel(1);
        let state = Arc::new(AtomicU8::new(HANDED));
        if to_executive.try_send(PendingRequest { request, answer, state: state.clone() }).is_err() {
            return Reply::new(false, "the executive has too many requests waiting", status());
        }
        if let Ok(reply) = answered.recv_timeout(EXECUTIVE_ANSWER) {
            return reply;
        }
        if state.compare_exchange(HANDED, GIVEN_UP, Ordering::AcqRel, Ordering::Acquire).is_ok() {
            let message = format!(
                "the executive did not take the request within {} s (is the dataflow ticking?); nothing was done",
                EXECUTIVE_ANSWER.as_secs()
            );
            return Reply::new(false, message, status());
        }
        // Taken just now: the executive answers at the tick that carries it out.
        answered
            .recv_timeout(EXECUTIVE_ANSWER)
            .unwrap_or_else(|_| Reply::new(false, "the executive took the request but did not answer", status()))
    }
}

/// A node's end of the orders: what its cell's executive tells the nodes of its dataflow.
pub struct NodePlane {
    plane: String,
    _node: Node<ipc::Service>,
    subscriber: iceoryx2::port::subscriber::Subscriber<ipc::Service, [u8], ()>,
    reports: iceoryx2::port::publisher::Publisher<ipc::Service, [u8], ()>,
    followed: Orders,
    /// A publisher per tapped input, made at its first frame (sized by it); `None` where it
    /// could not be made (said once, not at every frame).
    taps: Vec<(String, Option<iceoryx2::port::publisher::Publisher<ipc::Service, [u8], ()>>)>,
    tap_buffer: Vec<u8>,
}

impl NodePlane {
    /// Listens to the orders of the executive of `dataflow` (dora's id), or in process (`None`)
    /// of the cell `cell`; works before the executive starts.
    pub fn open(cell: &str, dataflow: Option<&str>) -> Result<Self, ControlError> {
        let plane = plane_of(cell, dataflow);
        check_cell_name(&plane)?;
        let node = iceoryx2_node(&plane)?;
        let subscriber =
            orders_service(&node, &plane)?.subscriber_builder().create().map_err(|e| ipc(&plane, "subscriber")(&e))?;
        let reports = stages_service(&node, &plane)?
            .publisher_builder()
            .initial_max_slice_len(MAX_REPORT)
            .create()
            .map_err(|e| ipc(&plane, "stage publisher")(&e))?;
        Ok(Self {
            plane,
            _node: node,
            subscriber,
            reports,
            followed: Orders::default(),
            taps: Vec::new(),
            tap_buffer: Vec::new(),
        })
    }

    fn tap_publisher(
        &mut self,
        name: &str,
        len: usize,
    ) -> Option<&iceoryx2::port::publisher::Publisher<ipc::Service, [u8], ()>> {
        if let Some(k) = self.taps.iter().position(|(n, _)| n == name) {
            return self.taps[k].1.as_ref();
        }
        let made = tap_service(&self._node, &self.plane, name).and_then(|service| {
            service
                .publisher_builder()
                .initial_max_slice_len(len)
                // A larger frame later (another camera mode) gets a larger chunk, not a refusal.
                .allocation_strategy(AllocationStrategy::PowerOfTwo)
                .create()
                .map_err(|e| ipc(&self.plane, "tap publisher")(&e))
        });
        if let Err(e) = &made {
            eprintln!("warning: tap `{name}` on `{}`: {e}", self.plane);
        }
        self.taps.push((name.to_string(), made.ok()));
        self.taps.last().and_then(|(_, p)| p.as_ref())
    }
}

/// A tapped frame's header, before its pixels: width, height, bytes per pixel and the frame id's
/// length (u32 little-endian each), then the frame id (UTF-8, at most [`TAP_FRAME_ID`] bytes).
const TAP_HEADER: usize = 16 + TAP_FRAME_ID;
/// The longest frame id a tap carries (a longer one is cut at a character boundary).
const TAP_FRAME_ID: usize = 48;
/// The largest frame a tap publishes, bytes (a 1280×720 depth frame is 1.8 MB).
const MAX_TAP: usize = 8 << 20;

/// A tapped frame, borrowed from the shared memory it was published in (no copy).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TapFrame<'a> {
    /// Its frame id.
    pub frame_id: &'a str,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// 1 (a mask, 0 / 255) or 2 (raw depth, little-endian UInt16).
    pub bytes_per_pixel: u32,
    /// Row-major pixels, `width × height × bytes_per_pixel` bytes.
    pub pixels: &'a [u8],
}

impl<'a> TapFrame<'a> {
    /// Reads a tap's payload; `None` unless it is a whole frame of the size its header says.
    pub fn parse(payload: &'a [u8]) -> Option<Self> {
        let word = |k: usize| payload.get(4 * k..4 * k + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
        let (width, height, bytes_per_pixel, id_len) = (word(0)?, word(1)?, word(2)?, word(3)? as usize);
        let frame_id = std::str::from_utf8(payload.get(16..16 + id_len.min(TAP_FRAME_ID))?).ok()?;
        let len = (width as usize).checked_mul(height as usize)?.checked_mul(bytes_per_pixel as usize)?;
        let pixels = payload.get(TAP_HEADER..)?.get(..len)?;
        ((1..=2).contains(&bytes_per_pixel) && payload.len() == TAP_HEADER + len).then_some(Self {
            frame_id,
            width,
            height,
            bytes_per_pixel,
            pixels,
        })
    }

    /// The depth values of a 2-byte frame (`None` for a mask).
    pub fn depth(&self) -> Option<Vec<u16>> {
        (self.bytes_per_pixel == 2)
            .then(|| self.pixels.chunks_exact(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect())
    }
}

/// Writes a tap's header for a frame into the first [`TAP_HEADER`] bytes of `out`.
fn write_tap_header(out: &mut [u8], frame_id: &str, width: u32, height: u32, bytes_per_pixel: u32) {
    let mut cut = frame_id.len().min(TAP_FRAME_ID);
    while !frame_id.is_char_boundary(cut) {
        cut -= 1;
    }
    for (k, v) in [width, height, bytes_per_pixel, cut as u32].into_iter().enumerate() {
        out[4 * k..4 * k + 4].copy_from_slice(&v.to_le_bytes());
    }
    out[16..16 + cut].copy_from_slice(&frame_id.as_bytes()[..cut]);
    out[16 + cut..TAP_HEADER].fill(0);
}

/// The tap service `name` of `plane`: one publisher, the latest frame kept for late readers.
fn tap_service(node: &Node<ipc::Service>, plane: &str, name: &str) -> Result<StatusService, ControlError> {
    node.service_builder(&service_name(plane, &format!("tap/{name}"))?)
        .publish_subscribe::<[u8]>()
        .max_publishers(1)
        .max_subscribers(4)
        .max_nodes(8)
        .history_size(1)
        .subscriber_max_buffer_size(1)
        .subscriber_max_borrowed_samples(1)
        .open_or_create()
        .map_err(|e| ipc(plane, "tap service")(&e))
}

/// A subscription to one of a cell's publish-subscribe services: what the watchers below share
/// (the iceoryx2 node must live as long as its subscriber).
struct Subscription {
    cell: String,
    _node: Node<ipc::Service>,
    subscriber: iceoryx2::port::subscriber::Subscriber<ipc::Service, [u8], ()>,
}

type ReceivedSample = iceoryx2::sample::Sample<ipc::Service, [u8], ()>;

impl Subscription {
    /// Subscribes to the service `service` opens for `cell` (a cell's or a plane's name), after
    /// `check`, which may make sure the cell runs.
    fn open(
        cell: &str,
        check: impl FnOnce(&Node<ipc::Service>) -> Result<(), ControlError>,
        service: impl FnOnce(&Node<ipc::Service>) -> Result<StatusService, ControlError>,
    ) -> Result<Self, ControlError> {
        check_cell_name(cell)?;
        let node = iceoryx2_node(cell)?;
        check(&node)?;
        let subscriber = service(&node)?.subscriber_builder().create().map_err(|e| ipc(cell, "subscriber")(&e))?;
        Ok(Self { cell: cell.into(), _node: node, subscriber })
    }

    /// The next sample already there, if any (never blocks).
    fn receive(&self) -> Result<Option<ReceivedSample>, ControlError> {
        self.subscriber.receive().map_err(|e| ipc(&self.cell, "receive")(&e))
    }

    /// The next sample, waiting up to `timeout` (looking every `poll`).
    fn wait(&self, timeout: Duration, poll: Duration) -> Result<Option<ReceivedSample>, ControlError> {
        let start = Instant::now();
        loop {
            if let Some(sample) = self.receive()? {
                return Ok(Some(sample));
            }
            if start.elapsed() >= timeout {
                return Ok(None);
            }
            std::thread::sleep(poll);
        }
    }
}

/// A reader of one of a running cell's taps: the latest frame of a tapped input, in place.
pub struct TapWatch(Subscription);

impl TapWatch {
    /// Subscribes to tap `name` (`depth`, `mask`) on `plane` (a running cell's
    /// [`CellStatus::plane`]); the latest frame published before is delivered too.
    pub fn open(plane: &str, name: &str) -> Result<Self, ControlError> {
        Subscription::open(plane, |_| Ok(()), |node| tap_service(node, plane, name)).map(Self)
    }

    /// Waits up to `timeout` for the next frame and hands it to `read` where it lies in shared
    /// memory; `None` when none came (or none that is a frame).
    pub fn next<R>(&self, timeout: Duration, read: impl FnOnce(TapFrame<'_>) -> R) -> Result<Option<R>, ControlError> {
        let sample = self.0.wait(timeout, Duration::from_millis(5))?;
        Ok(sample.and_then(|s| TapFrame::parse(s.payload()).map(read)))
    }
}

impl CellPlane for NodePlane {
    fn tap(&mut self, name: &str, metadata: &MetadataParameters, data: &DoraArray) {
        let (Ok((w, h)), Ok(frame)) = (crate::message::size(metadata), crate::message::frame_id(metadata)) else {
            return;
        };
        let pixels = w as usize * h as usize;
        let (bytes, depth) = (<&[u8]>::try_from(data).ok(), <&[u16]>::try_from(data).ok());
        let bytes_per_pixel = match (bytes, depth) {
            (Some(b), _) if b.len() == pixels => 1,
            (_, Some(d)) if d.len() == pixels => 2,
            _ => return,
        };
        let len = TAP_HEADER + pixels * bytes_per_pixel;
        if len > MAX_TAP || self.tap_publisher(name, len).is_none() {
            return;
        }
        // The frame as the tap carries it, in a buffer kept between frames, then one copy into
        // the shared-memory sample (a byte-wise write into the sample itself was 1.3 ms here).
        let mut buffer = std::mem::take(&mut self.tap_buffer);
        buffer.clear();
        buffer.resize(TAP_HEADER, 0);
        write_tap_header(&mut buffer, &frame, w, h, bytes_per_pixel as u32);
        match (bytes, depth) {
            (Some(b), _) if bytes_per_pixel == 1 => buffer.extend_from_slice(b),
            (_, Some(d)) => buffer.extend(d.iter().flat_map(|v| v.to_le_bytes())),
            _ => {}
        }
        if let Some(publisher) = self.tap_publisher(name, len) {
            // No sample to loan (every chunk held by slow readers) skips this frame: the next
            // one is shown instead.
            if let Ok(sample) = publisher.loan_slice_uninit(len) {
                let _ = sample.write_from_slice(&buffer).send();
            }
        }
        self.tap_buffer = buffer;
    }

    fn report(&mut self, report: &StageReport) {
        let bytes = serde_json::to_vec(report).expect("a report serialises");
        if bytes.len() > MAX_REPORT {
            return;
        }
        if let Ok(sample) = self.reports.loan_slice_uninit(bytes.len()) {
            // A report nobody reads is no error.
            let _ = sample.write_from_slice(&bytes).send();
        }
    }

    fn poll(&mut self) -> Vec<CellOrder> {
        // A viewer that subscribed since gets each tap's latest frame (the history) now, also
        // while no frames come (a paused cell): a send would do it otherwise.
        for publisher in self.taps.iter().filter_map(|(_, p)| p.as_ref()) {
            let _ = publisher.update_connections();
        }
        let mut given = Vec::new();
        loop {
            let sample = match self.subscriber.receive() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(e) => {
                    eprintln!("warning: orders on `{}`: {e:?}", self.plane);
                    break;
                }
            };
            let orders: Orders = match serde_json::from_slice(sample.payload()) {
                Ok(o) => o,
                Err(e) => {
                    eprintln!("warning: orders on `{}`: malformed: {e}", self.plane);
                    continue;
                }
            };
            if let Some(p) = orders.profile.as_ref().filter(|p| self.followed.profile.as_ref() != Some(p)) {
                given.push(CellOrder::SwitchProfile(p.into()));
            }
            if orders.end && !self.followed.end {
                given.push(CellOrder::End);
            }
            self.followed = orders;
        }
        given
    }
}

/// A watcher of the reports of a cell's stages ([`StageReport`], each node's every second).
pub struct StageWatch(Subscription);

impl StageWatch {
    /// Subscribes to the stage reports on `plane` (a running cell's [`CellStatus::plane`]).
    pub fn open(plane: &str) -> Result<Self, ControlError> {
        Subscription::open(plane, |_| Ok(()), |node| stages_service(node, plane)).map(Self)
    }

    /// The reports that came since the last call (never blocks); one that is not a report is
    /// skipped.
    pub fn drain(&self) -> Result<Vec<StageReport>, ControlError> {
        let mut reports = Vec::new();
        while let Some(sample) = self.0.receive()? {
            if let Ok(r) = serde_json::from_slice(sample.payload()) {
                reports.push(r);
            }
        }
        Ok(reports)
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
        let node = iceoryx2_node(cell)?;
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
pub struct StatusWatch(Subscription);

impl StatusWatch {
    /// Subscribes to the status of the running cell `cell`; [`ControlError::NoCell`] when none runs.
    pub fn open(cell: &str) -> Result<Self, ControlError> {
        // The cell runs: its control service is there.
        let runs = |node: &Node<ipc::Service>| control_service(node, cell, false).map(|_| ());
        Subscription::open(cell, runs, |node| status_service(node, cell)).map(Self)
    }

    fn parse(&self, sample: &ReceivedSample) -> Result<CellStatus, ControlError> {
        serde_json::from_slice(sample.payload())
            .map_err(|e| ControlError::Malformed { cell: self.0.cell.clone(), reason: e.to_string() })
    }

    /// The latest status published since the last call, if any (never blocks).
    pub fn latest(&self) -> Result<Option<CellStatus>, ControlError> {
        let mut latest = None;
        while let Some(sample) = self.0.receive()? {
            latest = Some(self.parse(&sample)?);
        }
        Ok(latest)
    }

    /// The next status published, waiting up to `timeout` ([`ControlError::NoAnswer`] after
    /// it: a running cell publishes at least every [`STATUS_HEARTBEAT`]).
    pub fn next(&self, timeout: Duration) -> Result<CellStatus, ControlError> {
        // Status comes at most 20 times a second: a 20 ms look costs nothing here.
        match self.0.wait(timeout, Duration::from_millis(20))? {
            Some(sample) => self.parse(&sample),
            None => Err(ControlError::NoAnswer { cell: self.0.cell.clone(), ms: timeout.as_millis() }),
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
            assert!(matches!(ControlServer::start(bad, None), Err(ControlError::BadName(_))), "{bad:?}");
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
        let _first = ControlServer::start(&cell, None).unwrap();
        let e = ControlServer::start(&cell, None).err().expect("one executive per cell");
        assert!(matches!(e, ControlError::Taken(_)), "{e}");
    }

    #[test]
    fn status_is_answered_from_the_latest_snapshot_and_commands_by_the_executive() {
        let cell = unique("roundtrip");
        let server = ControlServer::start(&cell, None).unwrap();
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
                    p.answer(Reply::new(true, "paused", status));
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

    /// Polls `watch` until it gives orders or `within` passes.
    fn orders_within(watch: &mut NodePlane, within: Duration) -> Vec<CellOrder> {
        let start = Instant::now();
        loop {
            let given = watch.poll();
            if !given.is_empty() || start.elapsed() > within {
                return given;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    #[test]
    fn a_tapped_frame_is_read_in_place_by_a_viewer_that_joins_later() {
        use dora_node_api::Parameter;
        let cell = unique("taps");
        let mut node = NodePlane::open(&cell, Some("flow-t")).unwrap();
        let plane = plane_of(&cell, Some("flow-t"));
        let mut meta = MetadataParameters::new();
        meta.insert(crate::message::WIDTH.into(), Parameter::Integer(4));
        meta.insert(crate::message::HEIGHT.into(), Parameter::Integer(3));
        meta.insert(crate::message::FRAME_ID.into(), Parameter::String("sim000042".into()));
        let depth: Vec<u16> = (0..12).map(|v| 700 + v).collect();
        node.tap("depth", &meta, &crate::runtime::Payload::U16(depth.clone()).into_arrow());
        // The viewer joins after the frame went out: the tap kept it, and hands it over at the
        // node's next look at its plane.
        let viewer = TapWatch::open(&plane, "depth").unwrap();
        node.poll();
        let seen = viewer
            .next(Duration::from_secs(5), |f| (f.frame_id.to_string(), f.width, f.height, f.bytes_per_pixel, f.depth()))
            .unwrap();
        assert_eq!(seen, Some(("sim000042".into(), 4, 3, 2, Some(depth))));
        // A mask on its own tap; a frame whose size its metadata contradicts is not shown.
        let mask_viewer = TapWatch::open(&plane, "mask").unwrap();
        node.tap(
            "mask",
            &meta,
            &crate::runtime::Payload::U8(vec![0, 255, 0, 255, 0, 0, 0, 0, 255, 255, 0, 0]).into_arrow(),
        );
        node.tap("mask", &meta, &crate::runtime::Payload::U8(vec![255; 5]).into_arrow());
        let mask = mask_viewer.next(Duration::from_secs(5), |f| f.pixels.to_vec()).unwrap();
        assert_eq!(mask.as_deref(), Some(&[0, 255, 0, 255, 0, 0, 0, 0, 255, 255, 0, 0][..]));
        assert_eq!(mask_viewer.next(Duration::from_millis(200), |_| ()).unwrap(), None, "the bad frame was shown");
        // A payload that is not a whole frame does not parse.
        assert_eq!(TapFrame::parse(&[1, 0, 0, 0]), None);
    }

    #[test]
    fn nodes_follow_the_orders_of_their_own_dataflow_and_a_late_node_gets_the_last_ones() {
        let cell = unique("orders");
        let mut early = NodePlane::open(&cell, Some("flow-a")).unwrap();
        let mut stranger = NodePlane::open(&cell, Some("flow-b")).unwrap();
        let server = ControlServer::start(&cell, Some("flow-a")).unwrap();
        assert!(orders_within(&mut early, Duration::from_millis(300)).is_empty(), "nothing ordered yet");

        server.order_profile("/cell/config/regions/waistband.yaml");
        let given = orders_within(&mut early, Duration::from_secs(5));
        assert_eq!(given, [CellOrder::SwitchProfile("/cell/config/regions/waistband.yaml".into())]);

        // A node that joins after the order (restarted by dora) gets it all the same.
        let mut late = NodePlane::open(&cell, Some("flow-a")).unwrap();
        let given = orders_within(&mut late, Duration::from_secs(5));
        assert_eq!(given, [CellOrder::SwitchProfile("/cell/config/regions/waistband.yaml".into())]);

        server.order_end();
        assert_eq!(
            orders_within(&mut early, Duration::from_secs(5)),
            [CellOrder::End],
            "the profile is not given twice"
        );
        assert_eq!(orders_within(&mut late, Duration::from_secs(5)), [CellOrder::End]);
        assert!(
            orders_within(&mut stranger, Duration::from_millis(300)).is_empty(),
            "a node of another dataflow under the same cell name follows none of it"
        );
    }
}
