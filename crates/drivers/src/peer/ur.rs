//! A UR controller peer: RTDE (protocol 2: version negotiation, URControl version, output
//! recipes, start/pause, data packages at the recipe's frequency, text messages) on one port and
//! a URScript interpreter for the programs the driver sends (`def … end` with register writes,
//! `movej`, `movel`, `stopj`) on another, with the arm moving at the commanded speed.
//! Faults can be injected: protective stop, lost connection, a silent stream.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::Duration;

use garmentflow_motion::UrModel;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::rtde::{self, kind, DataType, TextMessage, Value};

/// The simulation step, seconds (the CB3's 125 Hz).
const STEP: f64 = 0.008;

#[derive(Debug, Clone, PartialEq)]
enum Op {
    SetInt(usize, i64),
    SetBool(usize, bool),
    MoveJ { q: [f64; 6], v: f64 },
    MoveL { pose: [f64; 6], v: f64 },
    Stop,
}

struct Arm {
    model: UrModel,
    time: f64,
    q: [f64; 6],
    qd: [f64; 6],
    /// Joint goal and speed of the motion under way.
    goal: Option<([f64; 6], f64)>,
    program: VecDeque<Op>,
    int_registers: [i64; 24],
    bool_registers: [bool; 64],
    safety_mode: i32,
    robot_mode: i32,
    programs: Vec<String>,
    messages: Vec<TextMessage>,
}

impl Arm {
    fn step(&mut self) {
        self.time += STEP;
        self.qd = [0.0; 6];
        if self.safety_mode != 1 {
            self.goal = None;
            self.program.clear();
            return;
        }
        loop {
            if let Some((goal, v)) = self.goal {
                let delta: [f64; 6] = std::array::from_fn(|i| goal[i] - self.q[i]);
                let max = delta.iter().fold(0.0f64, |m, d| m.max(d.abs()));
                let step = v * STEP;
                if max <= step {
                    self.q = goal;
                    self.goal = None;
                } else {
                    for ((q, qd), d) in self.q.iter_mut().zip(&mut self.qd).zip(delta) {
                        *q += d * step / max;
                        *qd = d * v / max;
                    }
                    return;
                }
            }
            let Some(op) = self.program.pop_front() else { return };
            match op {
                Op::SetInt(r, v) => self.int_registers[r] = v,
                Op::SetBool(r, v) => self.bool_registers[r - 64] = v,
                Op::MoveJ { q, v } => self.goal = Some((q, v)),
                Op::MoveL { pose, v } => {
                    let flange = Isometry3::from_parts(
                        Translation3::new(pose[0], pose[1], pose[2]),
                        UnitQuaternion::from_scaled_axis(Vector3::new(pose[3], pose[4], pose[5])),
                    );
                    let limits = [(-2.0 * std::f64::consts::TAU, 2.0 * std::f64::consts::TAU); 6];
                    match self.model.nearest(&flange, &self.q, &limits) {
                        Some(q) => {
                            let distance =
                                (flange.translation.vector - self.model.forward(&self.q).translation.vector).norm();
                            let joint = q.iter().zip(&self.q).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                            let seconds = (distance / v).max(STEP);
                            self.goal = Some((q, (joint / seconds).max(1e-6)));
                        }
                        None => {
                            self.fail("movel: target pose unreachable");
                            return;
                        }
                    }
                }
                Op::Stop => self.goal = None,
            }
        }
    }

    fn fail(&mut self, message: &str) {
        self.program.clear();
        self.goal = None;
        self.messages.push(TextMessage { message: message.into(), source: "Controller".into(), level: 1 });
    }

    fn value(&self, name: &str) -> Option<(DataType, Value)> {
        let tcp = {
            let f = self.model.forward(&self.q);
            let (t, r) = (f.translation.vector, f.rotation.scaled_axis());
            vec![t.x, t.y, t.z, r.x, r.y, r.z]
        };
        let scalar = |t, x: f64| Some((t, Value::Scalar(x)));
        match name {
            "timestamp" => scalar(DataType::Double, self.time),
            "actual_q" | "target_q" => Some((DataType::Vector6d, Value::Vector(self.q.to_vec()))),
            "actual_qd" => Some((DataType::Vector6d, Value::Vector(self.qd.to_vec()))),
            "actual_TCP_pose" => Some((DataType::Vector6d, Value::Vector(tcp))),
            "robot_mode" => scalar(DataType::Int32, self.robot_mode as f64),
            "safety_mode" => scalar(DataType::Int32, self.safety_mode as f64),
            "runtime_state" => {
                let playing = self.goal.is_some() || !self.program.is_empty();
                scalar(DataType::Uint32, if playing { 2.0 } else { 1.0 })
            }
            _ => {
                if let Some(n) = name.strip_prefix("output_int_register_").and_then(|n| n.parse::<usize>().ok()) {
                    return (n < 24).then(|| (DataType::Int32, Value::Scalar(self.int_registers[n] as f64)));
                }
                let n = name.strip_prefix("output_bit_register_").and_then(|n| n.parse::<usize>().ok())?;
                (64..128)
                    .contains(&n)
                    .then(|| (DataType::Bool, Value::Scalar(self.bool_registers[n - 64] as u8 as f64)))
            }
        }
    }
}

/// Parses one URScript program (the subset the driver writes).
fn parse_program(text: &str) -> Result<Vec<Op>, String> {
    let mut ops = Vec::new();
    let numbers = |s: &str| -> Result<Vec<f64>, String> {
        s.split(',').map(|x| x.trim().parse::<f64>().map_err(|_| format!("`{x}` is not a number"))).collect()
    };
    let keyword = |args: &str, key: &str| -> Result<f64, String> {
        args.split(',')
            .find_map(|a| a.trim().strip_prefix(key).and_then(|r| r.strip_prefix('=')))
            .ok_or(format!("missing {key}="))?
            .trim()
            .parse::<f64>()
            .map_err(|_| format!("bad {key}="))
    };
    for line in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
        if line.starts_with("def ") || line == "end" {
            continue;
        }
        let call =
            |name: &str| line.strip_prefix(name).and_then(|r| r.strip_prefix('(')).and_then(|r| r.strip_suffix(')'));
        if let Some(args) = call("write_output_integer_register") {
            let (r, v) = args.split_once(',').ok_or("register write needs two arguments")?;
            let r: usize = r.trim().parse().map_err(|_| "bad register")?;
            if r >= 24 {
                return Err(format!("integer register {r} does not exist"));
            }
            ops.push(Op::SetInt(r, v.trim().parse().map_err(|_| "bad register value")?));
        } else if let Some(args) = call("write_output_boolean_register") {
            let (r, v) = args.split_once(',').ok_or("register write needs two arguments")?;
            let r: usize = r.trim().parse().map_err(|_| "bad register")?;
            if !(64..128).contains(&r) {
                return Err(format!("boolean register {r} is not an output register"));
            }
            ops.push(Op::SetBool(r, v.trim() == "True"));
        } else if let Some(args) = call("movej") {
            let (list, rest) = args.strip_prefix('[').and_then(|a| a.split_once(']')).ok_or("movej needs [q]")?;
            let q: [f64; 6] = numbers(list)?.try_into().map_err(|_| "movej needs 6 joints")?;
            ops.push(Op::MoveJ { q, v: keyword(rest, "v")? });
        } else if let Some(args) = call("movel") {
            let (list, rest) = args.strip_prefix("p[").and_then(|a| a.split_once(']')).ok_or("movel needs p[...]")?;
            let pose: [f64; 6] = numbers(list)?.try_into().map_err(|_| "movel needs a 6-pose")?;
            ops.push(Op::MoveL { pose, v: keyword(rest, "v")? });
        } else if let Some(args) = call("set_tcp") {
            // The driver's programs set the TCP to the flange; nothing else is supported here.
            if numbers(args.trim_start_matches("p[").trim_end_matches(']'))?.iter().any(|&x| x != 0.0) {
                return Err("only a zero TCP offset is supported".into());
            }
        } else if call("stopj").is_some() {
            ops.push(Op::Stop);
        } else {
            return Err(format!("unknown statement `{line}`"));
        }
    }
    Ok(ops)
}

/// The output recipe of a connection: variable names, their types, the frequency.
type Recipe = Arc<Mutex<Option<(Vec<String>, Vec<DataType>, f64)>>>;

struct Control {
    accept_protocol: AtomicBool,
    frozen: AtomicBool,
    stop: AtomicBool,
    rtde_connections: Mutex<Vec<TcpStream>>,
}

/// A running controller peer on loopback. Dropping it stops its threads.
pub struct UrPeer {
    /// The URScript port's address.
    pub script_addr: SocketAddr,
    /// The RTDE port's address.
    pub rtde_addr: SocketAddr,
    arm: Arc<Mutex<Arm>>,
    control: Arc<Control>,
}

impl UrPeer {
    /// Starts a peer for `model` at joints `q`, on free loopback ports.
    pub fn start(model: UrModel, q: [f64; 6]) -> std::io::Result<Self> {
        let arm = Arc::new(Mutex::new(Arm {
            model,
            time: 0.0,
            q,
            qd: [0.0; 6],
            goal: None,
            program: VecDeque::new(),
            int_registers: [0; 24],
            bool_registers: [false; 64],
            safety_mode: 1,
            robot_mode: 7,
            programs: Vec::new(),
            messages: Vec::new(),
        }));
        let control = Arc::new(Control {
            accept_protocol: AtomicBool::new(true),
            frozen: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            rtde_connections: Mutex::new(Vec::new()),
        });
        let script = TcpListener::bind("127.0.0.1:0")?;
        let rtde = TcpListener::bind("127.0.0.1:0")?;
        let peer = Self { script_addr: script.local_addr()?, rtde_addr: rtde.local_addr()?, arm, control };
        peer.spawn_clock();
        peer.spawn_listener(script, serve_script);
        peer.spawn_listener(rtde, serve_rtde);
        Ok(peer)
    }

    fn spawn_clock(&self) {
        let (arm, control) = (Arc::clone(&self.arm), Arc::clone(&self.control));
        thread::spawn(move || {
            while !control.stop.load(Ordering::Relaxed) {
                if let Ok(mut a) = arm.lock() {
                    a.step();
                }
                thread::sleep(Duration::from_secs_f64(STEP));
            }
        });
    }

    fn spawn_listener(&self, listener: TcpListener, serve: fn(TcpStream, Arc<Mutex<Arm>>, Arc<Control>)) {
        let (arm, control) = (Arc::clone(&self.arm), Arc::clone(&self.control));
        let _ = listener.set_nonblocking(true);
        thread::spawn(move || {
            while !control.stop.load(Ordering::Relaxed) {
                match listener.accept() {
                    Ok((s, _)) => {
                        let _ = s.set_nonblocking(false);
                        let (arm, control) = (Arc::clone(&arm), Arc::clone(&control));
                        thread::spawn(move || serve(s, arm, control));
                    }
                    Err(_) => thread::sleep(Duration::from_millis(2)),
                }
            }
        });
    }

    /// The arm's joints now.
    pub fn joints(&self) -> [f64; 6] {
        self.arm.lock().map(|a| a.q).unwrap_or_default()
    }

    /// Every program received, as text.
    pub fn programs(&self) -> Vec<String> {
        self.arm.lock().map(|a| a.programs.clone()).unwrap_or_default()
    }

    /// Triggers a protective stop (the running program is aborted).
    pub fn protective_stop(&self) {
        if let Ok(mut a) = self.arm.lock() {
            a.safety_mode = 3;
            a.messages.push(TextMessage {
                message: "C153A0: protective stop".into(),
                source: "Safety".into(),
                level: 1,
            });
        }
    }

    /// Refuses (or accepts again) RTDE protocol version 2.
    pub fn refuse_protocol(&self, refuse: bool) {
        self.control.accept_protocol.store(!refuse, Ordering::Relaxed);
    }

    /// Stops (or resumes) sending data packages without closing the connection.
    pub fn freeze(&self, frozen: bool) {
        self.control.frozen.store(frozen, Ordering::Relaxed);
    }

    /// Closes every RTDE connection, as a controller reboot or a pulled cable would.
    pub fn drop_rtde_connections(&self) {
        if let Ok(mut c) = self.control.rtde_connections.lock() {
            for s in c.drain(..) {
                let _ = s.shutdown(Shutdown::Both);
            }
        }
    }
}

impl Drop for UrPeer {
    fn drop(&mut self) {
        self.control.stop.store(true, Ordering::Relaxed);
        self.drop_rtde_connections();
    }
}

/// The script port: programs in, a periodic state package out (as the controller sends).
fn serve_script(stream: TcpStream, arm: Arc<Mutex<Arm>>, control: Arc<Control>) {
    if let Ok(mut out) = stream.try_clone() {
        let control = Arc::clone(&control);
        thread::spawn(move || {
            // A primary-interface robot state package: u32 size, u8 type 16, then sub-packages.
            let mut package = 12u32.to_be_bytes().to_vec();
            package.extend_from_slice(&[16, 0, 0, 0, 0, 0, 0, 0]);
            while !control.stop.load(Ordering::Relaxed) && out.write_all(&package).is_ok() {
                thread::sleep(Duration::from_millis(100));
            }
        });
    }
    let mut program = String::new();
    for line in BufReader::new(stream).lines() {
        let Ok(line) = line else { return };
        program.push_str(&line);
        program.push('\n');
        if line.trim_end() != "end" {
            continue;
        }
        let text = std::mem::take(&mut program);
        let Ok(mut a) = arm.lock() else { return };
        a.programs.push(text.clone());
        match parse_program(&text) {
            Ok(ops) => {
                // A new program replaces the running one.
                a.goal = None;
                a.program = ops.into();
            }
            Err(e) => a.fail(&format!("compile error: {e}")),
        }
    }
}

/// The RTDE port.
fn serve_rtde(stream: TcpStream, arm: Arc<Mutex<Arm>>, control: Arc<Control>) {
    if let Ok(c) = stream.try_clone() {
        if let Ok(mut list) = control.rtde_connections.lock() {
            list.push(c);
        }
    }
    let Ok(writer) = stream.try_clone() else { return };
    let writer = Arc::new(Mutex::new(writer));
    let mut reader = stream;
    let recipe: Recipe = Arc::new(Mutex::new(None));
    let streaming = Arc::new(AtomicBool::new(false));
    let reply = |kind: u8, payload: &[u8]| {
        writer.lock().map(|mut w| rtde::write_package(&mut *w, kind, payload).is_ok()).unwrap_or(false)
    };
    while let Ok(p) = rtde::read_package(&mut reader) {
        let ok = match p.kind {
            kind::REQUEST_PROTOCOL_VERSION => {
                let v = p.payload.get(..2).map(|b| u16::from_be_bytes([b[0], b[1]]));
                let accept = v == Some(rtde::PROTOCOL_VERSION) && control.accept_protocol.load(Ordering::Relaxed);
                reply(kind::REQUEST_PROTOCOL_VERSION, &[accept as u8])
            }
            kind::GET_URCONTROL_VERSION => {
                let v: Vec<u8> = [3u32, 15, 7, 106331].iter().flat_map(|x| x.to_be_bytes()).collect();
                reply(kind::GET_URCONTROL_VERSION, &v)
            }
            kind::SETUP_OUTPUTS if p.payload.len() >= 8 => {
                let frequency = f64::from_be_bytes(p.payload[..8].try_into().unwrap_or([0; 8]));
                let names: Vec<String> =
                    String::from_utf8_lossy(&p.payload[8..]).split(',').map(str::to_string).collect();
                let a = arm.lock().ok();
                let types: Vec<Option<DataType>> =
                    names.iter().map(|n| a.as_ref().and_then(|a| a.value(n)).map(|(t, _)| t)).collect();
                drop(a);
                let text: Vec<&str> = types.iter().map(|t| t.map_or("NOT_FOUND", DataType::name)).collect();
                let valid = types.iter().all(Option::is_some) && frequency > 0.0 && frequency <= 125.0;
                if valid {
                    if let Ok(mut r) = recipe.lock() {
                        *r = Some((names, types.into_iter().flatten().collect(), frequency));
                    }
                }
                let mut out = vec![if valid { 1 } else { 0 }];
                out.extend_from_slice(text.join(",").as_bytes());
                reply(kind::SETUP_OUTPUTS, &out)
            }
            kind::SETUP_INPUTS => {
                // No input registers are offered: every requested input is NOT_FOUND.
                let n = String::from_utf8_lossy(&p.payload).split(',').count();
                let mut out = vec![0u8];
                out.extend_from_slice(vec!["NOT_FOUND"; n].join(",").as_bytes());
                reply(kind::SETUP_INPUTS, &out)
            }
            kind::START => {
                let ready = recipe.lock().map(|r| r.is_some()).unwrap_or(false);
                if ready && !streaming.swap(true, Ordering::Relaxed) {
                    stream_data(
                        Arc::clone(&writer),
                        Arc::clone(&arm),
                        Arc::clone(&control),
                        Arc::clone(&recipe),
                        Arc::clone(&streaming),
                    );
                }
                reply(kind::START, &[ready as u8])
            }
            kind::PAUSE => {
                streaming.store(false, Ordering::Relaxed);
                reply(kind::PAUSE, &[1])
            }
            _ => {
                let m = TextMessage {
                    message: format!("unknown package type {}", p.kind),
                    source: "RTDE".into(),
                    level: 1,
                };
                reply(kind::TEXT_MESSAGE, &m.encode())
            }
        };
        if !ok {
            break;
        }
    }
    streaming.store(false, Ordering::Relaxed);
}

fn stream_data(
    writer: Arc<Mutex<TcpStream>>,
    arm: Arc<Mutex<Arm>>,
    control: Arc<Control>,
    recipe: Recipe,
    on: Arc<AtomicBool>,
) {
    thread::spawn(move || {
        let Some((names, types, frequency)) = recipe.lock().ok().and_then(|r| r.clone()) else { return };
        while on.load(Ordering::Relaxed) && !control.stop.load(Ordering::Relaxed) {
            thread::sleep(Duration::from_secs_f64(1.0 / frequency));
            if control.frozen.load(Ordering::Relaxed) {
                continue;
            }
            let (values, messages) = {
                let Ok(mut a) = arm.lock() else { return };
                let values: Vec<Value> = names.iter().filter_map(|n| a.value(n).map(|(_, v)| v)).collect();
                (values, std::mem::take(&mut a.messages))
            };
            let Ok(data) = rtde::encode(&types, &values) else { return };
            let mut package = vec![1u8];
            package.extend(data);
            let Ok(mut w) = writer.lock() else { return };
            for m in messages {
                let _ = rtde::write_package(&mut *w, kind::TEXT_MESSAGE, &m.encode());
            }
            if rtde::write_package(&mut *w, kind::DATA_PACKAGE, &package).is_err() {
                return;
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn programs_parse_into_ops_and_unknown_statements_are_errors() {
        let text = crate::urscript::movej(3, &[0.0, -1.5, 1.5, -1.5, -1.5, 0.0], 1.0, 0.5).unwrap();
        let ops = parse_program(&text).unwrap();
        assert_eq!(ops[0], Op::SetBool(64, true));
        assert_eq!(ops[1], Op::SetInt(0, 3));
        assert_eq!(ops[2], Op::MoveJ { q: [0.0, -1.5, 1.5, -1.5, -1.5, 0.0], v: 0.5 });
        assert_eq!(ops[3], Op::SetBool(64, false));
        assert_eq!(parse_program(&crate::urscript::stopj(2.0)).unwrap()[0], Op::Stop);
        assert!(parse_program("def x():\n  popup(\"hi\")\nend\n").unwrap_err().contains("unknown statement"));
        assert!(parse_program("def x():\n  write_output_integer_register(40, 1)\nend\n").is_err());
    }
}
