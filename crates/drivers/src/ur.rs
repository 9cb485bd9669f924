//! The UR arm driver: URScript programs on the secondary interface (30002, or 30003) and the
//! robot's state from RTDE (30004, protocol 2) read by a background thread.

use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

use crate::error::DriverError;
use crate::rtde::{self, decode, kind, DataType, TextMessage, Value};
use crate::urscript;

/// The RTDE outputs the driver subscribes to, in recipe order.
pub const OUTPUTS: [&str; 9] = [
    "timestamp",
    "actual_q",
    "actual_qd",
    "actual_TCP_pose",
    "robot_mode",
    "safety_mode",
    "runtime_state",
    urscript::ID_REGISTER,
    urscript::BUSY_REGISTER,
];

/// `robot_mode` when the arm is powered and released.
pub const ROBOT_MODE_RUNNING: i32 = 7;
/// `runtime_state` while a program runs.
pub const RUNTIME_PLAYING: u32 = 2;

/// Where the controller is and how the driver talks to it.
#[derive(Debug, Clone)]
pub struct UrConfig {
    /// Controller address.
    pub host: String,
    /// URScript port: 30002 (secondary, 10 Hz state) or 30003 (real-time).
    pub script_port: u16,
    /// RTDE port (30004).
    pub rtde_port: u16,
    /// RTDE output frequency, Hz (≤ 125 on CB3, ≤ 500 on e-Series).
    pub frequency: f64,
    /// Connect timeout, and the longest the state may be silent before it counts as lost.
    pub timeout: Duration,
}

impl Default for UrConfig {
    fn default() -> Self {
        Self {
            host: "192.168.1.10".into(),
            script_port: 30002,
            rtde_port: 30004,
            frequency: 125.0,
            timeout: Duration::from_millis(500),
        }
    }
}

/// One RTDE sample of the arm.
#[derive(Debug, Clone, PartialEq)]
pub struct UrState {
    /// Controller time, seconds.
    pub timestamp: f64,
    /// Joint angles, rad.
    pub joints: [f64; 6],
    /// Joint speeds, rad/s.
    pub joint_speeds: [f64; 6],
    /// TCP pose `[x, y, z, rx, ry, rz]`.
    pub tcp: [f64; 6],
    /// `robot_mode` (7 = running).
    pub robot_mode: i32,
    /// `safety_mode` (1 normal, 2 reduced, 3 protective stop, 5 safeguard stop, 6/7 emergency stop, 8 violation, 9 fault).
    pub safety_mode: i32,
    /// `runtime_state` (1 stopped, 2 playing, ...).
    pub runtime_state: u32,
    /// The id of the last motion program that started.
    pub command_id: i64,
    /// A motion program is moving the arm.
    pub busy: bool,
}

impl UrState {
    /// Why the arm cannot move, if it cannot.
    pub fn fault(&self) -> Option<String> {
        let safety = match self.safety_mode {
            1 | 2 => None,
            3 => Some("protective stop"),
            4 => Some("recovery mode"),
            5 => Some("safeguard stop"),
            6 => Some("system emergency stop"),
            7 => Some("robot emergency stop"),
            8 => Some("safety violation"),
            9 => Some("safety fault"),
            _ => Some("unknown safety mode"),
        };
        match (safety, self.robot_mode) {
            (Some(s), _) => Some(format!("{s} (safety mode {})", self.safety_mode)),
            (None, ROBOT_MODE_RUNNING) => None,
            (None, m) => Some(format!("robot not running (robot mode {m})")),
        }
    }

    /// The state in a data package's values (after its recipe id), decoded with the recipe's
    /// `types`.
    pub fn from_data(types: &[DataType], bytes: &[u8]) -> Result<Self, DriverError> {
        Self::from_values(&decode(types, bytes)?)
    }

    fn from_values(v: &[Value]) -> Result<Self, DriverError> {
        let scalar = |i: usize| match v.get(i) {
            Some(Value::Scalar(x)) => Ok(*x),
            _ => Err(DriverError::Protocol(format!("RTDE output {} is not a scalar", OUTPUTS[i]))),
        };
        let six = |i: usize| match v.get(i) {
            Some(Value::Vector(x)) if x.len() == 6 => Ok([x[0], x[1], x[2], x[3], x[4], x[5]]),
            _ => Err(DriverError::Protocol(format!("RTDE output {} is not a 6-vector", OUTPUTS[i]))),
        };
        Ok(Self {
            timestamp: scalar(0)?,
            joints: six(1)?,
            joint_speeds: six(2)?,
            tcp: six(3)?,
            robot_mode: scalar(4)? as i32,
            safety_mode: scalar(5)? as i32,
            runtime_state: scalar(6)? as u32,
            command_id: scalar(7)? as i64,
            busy: scalar(8)? != 0.0,
        })
    }
}

/// What the reader thread last saw.
struct Shared {
    latest: Option<(UrState, Instant)>,
    error: Option<DriverError>,
    messages: Messages,
}

/// The most controller text messages kept unread: a controller that repeats a message every
/// cycle while nobody reads them must not grow the driver without bound.
const MAX_KEPT_MESSAGES: usize = 256;

/// The most packages a request reads while waiting for its reply.
const MAX_PACKAGES_BEFORE_REPLY: usize = 10_000;

/// Controller text messages kept until read: the newest [`MAX_KEPT_MESSAGES`], and how many
/// older ones were dropped unread (said when they are taken, not lost in silence).
#[derive(Debug, Default)]
struct Messages {
    kept: std::collections::VecDeque<TextMessage>,
    dropped: u64,
}

impl Messages {
    fn push(&mut self, m: TextMessage) {
        if self.kept.len() == MAX_KEPT_MESSAGES {
            self.kept.pop_front();
            self.dropped += 1;
        }
        self.kept.push_back(m);
    }

    fn take(&mut self) -> Vec<TextMessage> {
        let mut out = Vec::with_capacity(self.kept.len() + 1);
        if self.dropped > 0 {
            let message = format!("{} older controller messages were dropped unread", self.dropped);
            out.push(TextMessage { message, source: "garmentflow".into(), level: 2 });
            self.dropped = 0;
        }
        out.extend(self.kept.drain(..));
        out
    }
}

/// A connected arm.
pub struct UrDriver {
    config: UrConfig,
    script: TcpStream,
    shared: Arc<Mutex<Shared>>,
    /// URControl version reported by the controller: major, minor, bugfix, build.
    pub controller_version: [u32; 4],
}

fn addr(host: &str, port: u16) -> Result<SocketAddr, DriverError> {
    (host, port)
        .to_socket_addrs()
        .map_err(|e| DriverError::Connect(format!("{host}:{port}: {e}")))?
        .next()
        .ok_or_else(|| DriverError::Connect(format!("{host}:{port}: no address")))
}

fn connect(host: &str, port: u16, timeout: Duration) -> Result<TcpStream, DriverError> {
    let a = addr(host, port)?;
    let s = TcpStream::connect_timeout(&a, timeout).map_err(|e| DriverError::Connect(format!("{a}: {e}")))?;
    s.set_nodelay(true).map_err(|e| DriverError::Connect(e.to_string()))?;
    Ok(s)
}

/// The recipe id and the types of [`OUTPUTS`] from the controller's reply to `SETUP_OUTPUTS`
/// (u8 id, then the types' names, comma-separated); refused unless it matches the request.
pub fn recipe_from_reply(reply: &[u8]) -> Result<(u8, Vec<DataType>), DriverError> {
    let (&recipe, names) = reply.split_first().ok_or_else(|| DriverError::Protocol("empty recipe reply".into()))?;
    let names = String::from_utf8_lossy(names);
    let mut types = Vec::new();
    for (variable, name) in OUTPUTS.iter().zip(names.split(',')) {
        match DataType::from_name(name) {
            Some(t) => types.push(t),
            None => return Err(DriverError::Protocol(format!("RTDE output `{variable}`: {name}"))),
        }
    }
    if types.len() != OUTPUTS.len() || recipe == 0 {
        return Err(DriverError::Protocol(format!("recipe reply `{names}` (id {recipe}) does not match the request")));
    }
    Ok((recipe, types))
}

/// Sends a request and reads packages until the reply of the same type (text messages in
/// between are kept).
fn request(s: &mut TcpStream, kind: u8, payload: &[u8], messages: &mut Messages) -> Result<Vec<u8>, DriverError> {
    rtde::write_package(s, kind, payload).map_err(DriverError::io("RTDE"))?;
    for _ in 0..MAX_PACKAGES_BEFORE_REPLY {
        let p = rtde::read_package(s).map_err(DriverError::io("RTDE"))?;
        if p.kind == kind {
            return Ok(p.payload);
        }
        if p.kind == rtde::kind::TEXT_MESSAGE {
            messages.push(TextMessage::decode(&p.payload)?);
        }
    }
    Err(DriverError::Protocol(format!(
        "no reply to RTDE request `{}` in {MAX_PACKAGES_BEFORE_REPLY} packages",
        kind as char
    )))
}

impl UrDriver {
    /// Connects both interfaces, negotiates RTDE protocol 2, sets up the output recipe and
    /// starts the stream.
    pub fn connect(config: &UrConfig) -> Result<Self, DriverError> {
        let mut rtde = connect(&config.host, config.rtde_port, config.timeout)?;
        rtde.set_read_timeout(Some(config.timeout)).map_err(DriverError::io("RTDE"))?;
        let mut messages = Messages::default();
        let accepted =
            request(&mut rtde, kind::REQUEST_PROTOCOL_VERSION, &rtde::PROTOCOL_VERSION.to_be_bytes(), &mut messages)?;
        if accepted.first() != Some(&1) {
            return Err(DriverError::Protocol("the controller refused RTDE protocol version 2".into()));
        }
        let v = request(&mut rtde, kind::GET_URCONTROL_VERSION, &[], &mut messages)?;
        if v.len() != 16 {
            return Err(DriverError::Protocol(format!("URControl version reply of {} bytes", v.len())));
        }
        let word = |i: usize| u32::from_be_bytes([v[4 * i], v[4 * i + 1], v[4 * i + 2], v[4 * i + 3]]);
        let controller_version = [word(0), word(1), word(2), word(3)];

        let mut setup = config.frequency.to_be_bytes().to_vec();
        setup.extend_from_slice(OUTPUTS.join(",").as_bytes());
        let reply = request(&mut rtde, kind::SETUP_OUTPUTS, &setup, &mut messages)?;
        let (recipe, types) = recipe_from_reply(&reply)?;
        if request(&mut rtde, kind::START, &[], &mut messages)?.first() != Some(&1) {
            return Err(DriverError::Protocol("the controller refused to start the RTDE stream".into()));
        }

        let script = connect(&config.host, config.script_port, config.timeout)?;
        drain(script.try_clone().map_err(DriverError::io("URScript"))?);
        let shared = Arc::new(Mutex::new(Shared { latest: None, error: None, messages }));
        read_stream(rtde, recipe, types, Arc::clone(&shared));
        Ok(Self { config: config.clone(), script, shared, controller_version })
    }

    /// The newest state; an error when the stream failed or has been silent for longer than
    /// the configured timeout.
    pub fn state(&self) -> Result<UrState, DriverError> {
        let shared = self.shared.lock().map_err(|_| DriverError::Protocol("RTDE reader panicked".into()))?;
        if let Some(e) = &shared.error {
            return Err(e.clone());
        }
        match &shared.latest {
            Some((s, at)) if at.elapsed() <= self.config.timeout => Ok(s.clone()),
            Some((_, at)) => Err(DriverError::Timeout(format!("no RTDE data for {} ms", at.elapsed().as_millis()))),
            None => Err(DriverError::Timeout("no RTDE data yet".into())),
        }
    }

    /// Waits up to the configured timeout for a state newer than `after` (a controller time).
    pub fn wait_state_after(&self, after: f64) -> Result<UrState, DriverError> {
        let start = Instant::now();
        loop {
            match self.state() {
                Ok(s) if s.timestamp > after => return Ok(s),
                Err(e @ DriverError::Disconnected(_)) | Err(e @ DriverError::Protocol(_)) => return Err(e),
                _ if start.elapsed() > self.config.timeout => {
                    return Err(DriverError::Timeout(format!("no RTDE sample after t = {after}")))
                }
                _ => thread::sleep(Duration::from_millis(1)),
            }
        }
    }

    /// Text messages the controller sent since the last call (the newest 256, after a line
    /// saying how many older ones were dropped, if any were).
    pub fn take_messages(&self) -> Vec<TextMessage> {
        self.shared.lock().map(|mut s| s.messages.take()).unwrap_or_default()
    }

    fn send_script(&mut self, program: &str) -> Result<(), DriverError> {
        self.script.write_all(program.as_bytes()).map_err(DriverError::io("URScript"))
    }

    /// `movej` to `q` (rad) at joint acceleration `a` and speed `v`.
    pub fn move_joints(&mut self, id: u32, q: &[f64; 6], a: f64, v: f64) -> Result<(), DriverError> {
        let program = urscript::movej(id, q, a, v)?;
        self.send_script(&program)
    }

    /// `movel` to the flange pose `p` at tool acceleration `a` and speed `v`.
    pub fn move_linear(&mut self, id: u32, p: &[f64; 6], a: f64, v: f64) -> Result<(), DriverError> {
        let program = urscript::movel(id, p, a, v)?;
        self.send_script(&program)
    }

    /// Stops the arm with deceleration `a` (rad/s²).
    pub fn stop(&mut self, a: f64) -> Result<(), DriverError> {
        self.send_script(&urscript::stopj(a))
    }
}

/// The controller streams its own state on the script port; read and drop it so that its
/// buffers never fill.
fn drain(mut s: TcpStream) {
    thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while matches!(s.read(&mut buf), Ok(n) if n > 0) {}
    });
}

fn read_stream(mut rtde: TcpStream, recipe: u8, types: Vec<DataType>, shared: Arc<Mutex<Shared>>) {
    // The reader blocks without a timeout; staleness is judged by `state()`.
    let _ = rtde.set_read_timeout(None);
    thread::spawn(move || loop {
        let result = rtde::read_package(&mut rtde);
        let Ok(mut s) = shared.lock() else { return };
        match result {
            Ok(p) if p.kind == kind::DATA_PACKAGE && p.payload.first() == Some(&recipe) => {
                match UrState::from_data(&types, &p.payload[1..]) {
                    Ok(state) => s.latest = Some((state, Instant::now())),
                    Err(e) => {
                        s.error = Some(e);
                        return;
                    }
                }
            }
            Ok(p) if p.kind == kind::TEXT_MESSAGE => {
                if let Ok(m) = TextMessage::decode(&p.payload) {
                    s.messages.push(m);
                }
            }
            Ok(_) => {}
            Err(e) => {
                s.error = Some(match e.kind() {
                    io::ErrorKind::UnexpectedEof | io::ErrorKind::ConnectionReset => {
                        DriverError::Disconnected("the controller closed the RTDE connection".into())
                    }
                    _ => DriverError::Disconnected(format!("RTDE: {e}")),
                });
                return;
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unread_controller_messages_are_bounded_and_the_dropped_ones_counted() {
        let mut m = Messages::default();
        for k in 0..MAX_KEPT_MESSAGES + 10 {
            m.push(TextMessage { message: format!("m{k}"), source: "controller".into(), level: 3 });
        }
        let taken = m.take();
        assert_eq!(taken.len(), MAX_KEPT_MESSAGES + 1);
        assert_eq!(taken[0].message, "10 older controller messages were dropped unread");
        assert_eq!(taken[1].message, "m10");
        assert_eq!(taken.last().unwrap().message, format!("m{}", MAX_KEPT_MESSAGES + 9));
        assert!(m.take().is_empty(), "taken once");
    }
}
