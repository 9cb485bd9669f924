//! The acting side of the cell as nodes: the executive (the behaviour tree), the robot (UR
//! driver) and the gripper (serial driver), and the messages between them.
//!
//! | message | payload | metadata |
//! |---|---|---|
//! | `robot_command` | Float64 joint waypoints, 6 per row | `command_id`, `kind` (`joint` / `linear` / `stop`), `duration` (s), `flange` (`[x, y, z, rx, ry, rz]`) |
//! | `robot_state` | Float64 `[q1 … q6]` | `command_id`, `busy`, `fault` (empty: none), `refused_id` / `refused` (the last refused motion, 0 / empty: none) |
//! | `gripper_command` | Float64 `[width m, force N]` | `command_id` |
//! | `gripper_state` | Float64 `[width m]` | `command_id`, `busy`, `fault` |
//! | `status` | UInt8, empty | `phase`, `active` (list), `attempt`, `last_failure`, `failed_node` |

use std::path::Path;
use std::time::{Duration, Instant};

use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_config::hardware::{gripper_from_file, RobotSettings};
use garmentflow_drivers::{DriverError, GripperConfig, GripperDriver, UrDriver};
use garmentflow_executive::config::pose_to_ur;
use garmentflow_executive::{
    Command, Executive, ExecutiveConfig, GripperCommand, GripperState, MotionCommand, MoveKind, Perception, RobotState,
};
use garmentflow_motion::ur::max_step;
use garmentflow_motion::{joint_interpolation, Joints};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use crate::message::{frame_id, no_grasp, string, Outbox, Payload};
use crate::Stage;

const COMMAND_ID: &str = "command_id";

pub(crate) fn floats<'a>(data: &'a DoraArray, what: &str) -> eyre::Result<&'a [f64]> {
    data.try_into().map_err(|e| eyre::eyre!("{what} is not Float64: {e}"))
}

fn flag(m: &MetadataParameters, key: &str) -> bool {
    matches!(m.get(key), Some(Parameter::Bool(true)))
}

fn fault_of(m: &MetadataParameters) -> Option<String> {
    string(m, "fault").filter(|f| !f.is_empty())
}

fn id_of(m: &MetadataParameters) -> eyre::Result<u64> {
    match m.get(COMMAND_ID) {
        Some(Parameter::Integer(i)) if *i >= 0 => Ok(*i as u64),
        _ => eyre::bail!("metadata lacks a non-negative `{COMMAND_ID}`"),
    }
}

/// A command as its message.
pub fn command_message(c: &Command) -> (&'static str, MetadataParameters, Payload) {
    let mut m = MetadataParameters::new();
    match c {
        Command::Motion(mc) => {
            m.insert(COMMAND_ID.into(), Parameter::Integer(mc.id as i64));
            let kind = if mc.kind == MoveKind::Joint { "joint" } else { "linear" };
            m.insert("kind".into(), Parameter::String(kind.into()));
            m.insert("duration".into(), Parameter::Float(mc.duration));
            m.insert("flange".into(), Parameter::ListFloat(pose_to_ur(&mc.flange).to_vec()));
            ("robot_command", m, Payload::F64(mc.waypoints.iter().flatten().copied().collect()))
        }
        Command::Stop => {
            m.insert("kind".into(), Parameter::String("stop".into()));
            ("robot_command", m, Payload::F64(Vec::new()))
        }
        Command::Gripper(g) => {
            m.insert(COMMAND_ID.into(), Parameter::Integer(g.id as i64));
            ("gripper_command", m, Payload::F64(vec![g.width, g.force]))
        }
    }
}

/// A `robot_command` message back into a command.
pub fn parse_robot_command(m: &MetadataParameters, data: &DoraArray) -> eyre::Result<Command> {
    let kind = string(m, "kind").ok_or_else(|| eyre::eyre!("robot_command lacks `kind`"))?;
    if kind == "stop" {
        return Ok(Command::Stop);
    }
    let kind = match kind.as_str() {
        "joint" => MoveKind::Joint,
        "linear" => MoveKind::Linear,
        other => eyre::bail!("robot_command kind `{other}` is not joint, linear or stop"),
    };
    let values = floats(data, "robot_command")?;
    if values.is_empty() || values.len() % 6 != 0 {
        eyre::bail!("robot_command has {} numbers, not a multiple of 6", values.len());
    }
    let waypoints: Vec<Joints> = values.chunks(6).map(|c| [c[0], c[1], c[2], c[3], c[4], c[5]]).collect();
    let duration = match m.get("duration") {
        Some(Parameter::Float(d)) => *d,
        _ => eyre::bail!("robot_command lacks `duration`"),
    };
    let flange = match m.get("flange") {
        Some(Parameter::ListFloat(p)) if p.len() == 6 => {
            garmentflow_executive::config::pose_from_ur(&[p[0], p[1], p[2], p[3], p[4], p[5]])
        }
        _ => eyre::bail!("robot_command lacks a 6-number `flange`"),
    };
    Ok(Command::Motion(MotionCommand { id: id_of(m)?, kind, waypoints, duration, flange }))
}

/// A device state's metadata (the gripper's; the robot's adds its refusal).
pub(crate) fn state_metadata(command_id: u64, busy: bool, fault: &Option<String>) -> MetadataParameters {
    let mut m = MetadataParameters::new();
    m.insert(COMMAND_ID.into(), Parameter::Integer(command_id as i64));
    m.insert("busy".into(), Parameter::Bool(busy));
    m.insert("fault".into(), Parameter::String(fault.clone().unwrap_or_default()));
    m
}

/// The executive node: ticks the tree on `tick`, takes in poses and states, sends commands and
/// its status.
pub struct ExecutiveNode {
    executive: Executive,
    start: Instant,
    /// The simulated clock of the last lockstep tick (None under dora: wall time counts).
    clock: Option<Duration>,
    /// The last status line logged (one line per change, in `dora logs`).
    logged: String,
}

impl ExecutiveNode {
    /// Loads `config/executive.yaml` and the tree it names.
    pub fn open(config: &Path) -> eyre::Result<Self> {
        let config = ExecutiveConfig::from_yaml_file(config).map_err(|e| eyre::eyre!("{e}"))?;
        let executive = Executive::new(config).map_err(|e| eyre::eyre!("{e}"))?;
        Ok(Self { executive, start: Instant::now(), clock: None, logged: String::new() })
    }

    fn now(&self) -> Duration {
        self.clock.unwrap_or_else(|| self.start.elapsed())
    }

    fn flush(&mut self, out: &mut Outbox) {
        for c in self.executive.cell.take_commands() {
            let (output, m, p) = command_message(&c);
            out.send(output, m, p);
        }
        let s = self.executive.status();
        let failure = s.last_failure.as_ref().map(|f| format!("; last failure: {}: {}", f.node, f.reason));
        let line = format!(
            "{} [{}] attempt {}{}",
            s.phase.as_str(),
            s.active.join(", "),
            s.attempt,
            failure.unwrap_or_default()
        );
        if line != self.logged {
            eprintln!("executive: {line}");
            self.logged = line;
        }
        let mut m = MetadataParameters::new();
        m.insert("phase".into(), Parameter::String(s.phase.as_str().into()));
        m.insert("active".into(), Parameter::ListString(s.active));
        m.insert("attempt".into(), Parameter::Integer(s.attempt as i64));
        let (node, reason) = s.last_failure.map(|f| (f.node, f.reason)).unwrap_or_default();
        m.insert("failed_node".into(), Parameter::String(node));
        m.insert("last_failure".into(), Parameter::String(reason));
        out.send("status", m, Payload::U8(Vec::new()));
    }
}

impl Stage for ExecutiveNode {
    fn on_input(&mut self, id: &str, m: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        let cell = &mut self.executive.cell;
        match id {
            "tick" => {
                // Under lockstep the tick carries the simulated clock; under dora, wall time.
                self.clock = crate::lockstep::clock_of(m);
                self.executive.tick(self.now());
                self.flush(out);
            }
            "grasp_pose" => {
                let frame_id = frame_id(m)?;
                let p = match no_grasp(m) {
                    Some(reason) => Perception::NoGrasp { frame_id, reason },
                    None => {
                        let v = floats(data, "grasp_pose")?;
                        let [x, y, z, qx, qy, qz, qw] = v else {
                            eyre::bail!("grasp_pose has {} numbers, not 7", v.len());
                        };
                        let q = UnitQuaternion::from_quaternion(Quaternion::new(*qw, *qx, *qy, *qz));
                        Perception::Grasp { frame_id, pose: Isometry3::from_parts(Translation3::new(*x, *y, *z), q) }
                    }
                };
                cell.add_perception(p);
            }
            "robot_state" => {
                let v = floats(data, "robot_state")?;
                let joints: Joints =
                    v.try_into().map_err(|_| eyre::eyre!("robot_state has {} numbers, not 6", v.len()))?;
                let refused = match (m.get("refused_id"), string(m, "refused")) {
                    (Some(Parameter::Integer(id)), Some(reason)) if *id > 0 && !reason.is_empty() => {
                        Some((*id as u64, reason))
                    }
                    _ => None,
                };
                let (busy, command_id, fault) = (flag(m, "busy"), id_of(m)?, fault_of(m));
                cell.set_robot(RobotState { joints, busy, command_id, fault, refused });
            }
            "gripper_state" => {
                let v = floats(data, "gripper_state")?;
                let [width] = v else { eyre::bail!("gripper_state has {} numbers, not 1", v.len()) };
                let state =
                    GripperState { width: *width, busy: flag(m, "busy"), command_id: id_of(m)?, fault: fault_of(m) };
                cell.set_gripper(state);
            }
            other => eyre::bail!("unexpected input `{other}`"),
        }
        Ok(())
    }

    fn on_stop(&mut self, out: &mut Outbox) {
        self.executive.halt(self.now());
        self.flush(out);
    }
}

/// How often a lost device is tried again, and how long a silent one is waited for.
const RECONNECT: Duration = Duration::from_secs(1);

/// A device connection that is opened again, at most once per `RECONNECT`, while it is down.
struct Link<D> {
    device: Option<D>,
    last_try: Option<Instant>,
    /// Why the device is down, reported as the state's fault until it is up again.
    problem: Option<String>,
}

impl<D> Link<D> {
    fn down() -> Self {
        Self { device: None, last_try: None, problem: None }
    }

    /// Opens the device if it is down and the last try is old enough; true when it just opened.
    fn ensure(&mut self, open: impl FnOnce() -> Result<D, DriverError>) -> bool {
        if self.device.is_some() || self.last_try.is_some_and(|t| t.elapsed() <= RECONNECT) {
            return false;
        }
        self.last_try = Some(Instant::now());
        match open() {
            Ok(d) => {
                self.device = Some(d);
                self.problem = None;
                true
            }
            Err(e) => {
                self.problem = Some(e.to_string());
                false
            }
        }
    }

    /// Drops the device: it is lost.
    fn lose(&mut self, why: &DriverError) {
        self.device = None;
        self.problem = Some(why.to_string());
    }

    /// The fault to report while the device is down.
    fn down_fault(&self) -> Option<String> {
        Some(self.problem.clone().unwrap_or_else(|| "not connected".into()))
    }
}

/// Joint waypoints are checked at least this finely by the robot node, radians.
const CHECK_STEP: f64 = 0.05;

/// Why motion `m` must not be sent to an arm at `joints`, if it must not: the arm reports a
/// fault, the motion does not start at the arm, leaves the envelope anywhere along its joint path
/// (checked every `CHECK_STEP`), is too fast, or its flange target is not where its last waypoint
/// puts the flange. The robot node and the simulated cell both apply it.
pub fn check_motion(
    s: &RobotSettings,
    m: &MotionCommand,
    joints: &Joints,
    fault: Option<String>,
) -> Result<(), String> {
    if let Some(fault) = fault {
        return Err(format!("the arm reports {fault}"));
    }
    let (first, last) = (m.waypoints[0], *m.waypoints.last().unwrap_or(&m.waypoints[0]));
    let off = max_step(&first, joints);
    if off > 0.05 {
        return Err(format!("it starts {off:.3} rad from the arm"));
    }
    s.envelope.check_path(&s.model, &m.waypoints, m.duration).map_err(|r| r.to_string())?;
    for w in m.waypoints.windows(2) {
        for q in joint_interpolation(&w[0], &w[1], CHECK_STEP) {
            s.envelope.check_joints(&s.model, &q).map_err(|r| format!("between waypoints: {r}"))?;
        }
    }
    let end = s.model.forward(&last);
    let gap = (end.translation.vector - m.flange.translation.vector).norm() + end.rotation.angle_to(&m.flange.rotation);
    if gap > 1e-6 {
        return Err(format!("its flange target is {gap:.2e} away from its last waypoint"));
    }
    Ok(())
}

/// A `robot_state` message's metadata: the device keys and the last refused motion (0 / empty:
/// none), which is reported beside the state rather than as a fault.
pub(crate) fn robot_state_metadata(
    command_id: u64,
    busy: bool,
    fault: &Option<String>,
    refused: &Option<(u64, String)>,
) -> MetadataParameters {
    let mut m = state_metadata(command_id, busy, fault);
    let (id, reason) = refused.clone().unwrap_or_default();
    m.insert("refused_id".into(), Parameter::Integer(id as i64));
    m.insert("refused".into(), Parameter::String(reason));
    m
}

/// A `gripper_command` message back into a command.
pub fn parse_gripper_command(m: &MetadataParameters, data: &DoraArray) -> eyre::Result<GripperCommand> {
    let v = floats(data, "gripper_command")?;
    let [width, force] = v else { eyre::bail!("gripper_command has {} numbers, not 2", v.len()) };
    Ok(GripperCommand { id: id_of(m)?, width: *width, force: *force })
}

/// The robot node: commands in (checked against the envelope once more), state out on `tick`.
pub struct RobotNode {
    settings: RobotSettings,
    link: Link<UrDriver>,
    /// When the driver last gave a good state.
    last_good: Instant,
    joints: Joints,
    /// The last refused motion and why, until the next accepted one (not a fault).
    refused: Option<(u64, String)>,
    accepted: u64,
}

impl RobotNode {
    /// Reads `config/robot.yaml` and connects (a failed connection is retried on ticks).
    pub fn open(config: &Path) -> eyre::Result<Self> {
        let settings = RobotSettings::from_file(config).map_err(|e| eyre::eyre!("{e}"))?;
        let mut node = Self {
            settings,
            link: Link::down(),
            last_good: Instant::now(),
            joints: [0.0; 6],
            refused: None,
            accepted: 0,
        };
        node.connect();
        Ok(node)
    }

    fn connect(&mut self) {
        let config = &self.settings.driver;
        if self.link.ensure(|| UrDriver::connect(config)) {
            self.last_good = Instant::now();
        }
    }

    fn check(&self, m: &MotionCommand, state: &garmentflow_drivers::UrState) -> Result<(), String> {
        check_motion(&self.settings, m, &state.joints, state.fault())
    }

    /// Sends a command; a refused motion is recorded in `self.refused`.
    fn execute(&mut self, command: Command) -> Result<(), String> {
        let driver = self.link.device.as_ref().ok_or("not connected")?;
        match command {
            Command::Stop => {
                let a = self.settings.stop_deceleration;
                self.link.device.as_mut().map_or(Ok(()), |d| d.stop(a)).map_err(|e| e.to_string())
            }
            Command::Gripper(_) => Err("a gripper command reached the robot".into()),
            Command::Motion(m) => {
                let state = driver.state().map_err(|e| e.to_string())?;
                if let Err(reason) = self.check(&m, &state) {
                    self.refused = Some((m.id, reason.clone()));
                    return Err(format!("command {} refused: {reason}", m.id));
                }
                let s = &self.settings;
                let id = u32::try_from(m.id).map_err(|_| "command id beyond u32")?;
                let (first, last) = (m.waypoints[0], *m.waypoints.last().unwrap_or(&m.waypoints[0]));
                let seconds = m.duration.max(1e-3);
                let driver = self.link.device.as_mut().ok_or("not connected")?;
                match m.kind {
                    MoveKind::Joint => {
                        let v = max_step(&first, &last) / seconds;
                        driver.move_joints(id, &last, s.joint_acceleration, v.max(1e-3))
                    }
                    MoveKind::Linear => {
                        let from = s.model.forward(&first).translation.vector;
                        let v = (m.flange.translation.vector - from).norm() / seconds;
                        driver.move_linear(id, &pose_to_ur(&m.flange), s.linear_acceleration, v.max(1e-4))
                    }
                }
                .map_err(|e| e.to_string())?;
                self.accepted = m.id;
                self.refused = None;
                Ok(())
            }
        }
    }

    fn state_message(&self, command_id: u64, busy: bool, fault: &Option<String>) -> MetadataParameters {
        robot_state_metadata(command_id, busy, fault, &self.refused)
    }
}

impl Stage for RobotNode {
    fn on_input(&mut self, id: &str, m: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        match id {
            "command" => {
                let command = parse_robot_command(m, data)?;
                if let Err(e) = self.execute(command) {
                    eprintln!("warning: robot: {e}");
                }
            }
            "tick" => {
                let state = self.link.device.as_ref().map(UrDriver::state);
                let (busy, command_id, fault) = match state {
                    Some(Ok(s)) => {
                        self.joints = s.joints;
                        self.last_good = Instant::now();
                        (s.busy, u64::try_from(s.command_id).unwrap_or(0), s.fault())
                    }
                    Some(Err(e)) => {
                        // A lost or garbled stream, or one silent for long (a half-open connection):
                        // connect again.
                        let lost = matches!(e, DriverError::Disconnected(_) | DriverError::Protocol(_));
                        if lost || self.last_good.elapsed() > RECONNECT {
                            self.link.lose(&e);
                        }
                        (false, self.accepted, Some(e.to_string()))
                    }
                    None => {
                        self.connect();
                        (false, self.accepted, self.link.down_fault())
                    }
                };
                out.send("state", self.state_message(command_id, busy, &fault), Payload::F64(self.joints.to_vec()));
            }
            other => eyre::bail!("unexpected input `{other}`"),
        }
        Ok(())
    }

    fn on_stop(&mut self, _out: &mut Outbox) {
        // The arm stops with the dataflow, whatever the executive managed to send.
        if let Some(d) = self.link.device.as_mut() {
            let _ = d.stop(self.settings.stop_deceleration);
        }
    }
}

/// The gripper node: commands in, state out on `tick`.
pub struct GripperNode {
    config: GripperConfig,
    link: Link<GripperDriver>,
    width: f64,
    /// Why the last command failed, reported as the state's fault until one succeeds.
    command_error: Option<String>,
    accepted: u64,
}

impl GripperNode {
    /// Reads `config/gripper.yaml` and opens the port (retried on ticks when it fails).
    pub fn open(config: &Path) -> eyre::Result<Self> {
        let config = gripper_from_file(config).map_err(|e| eyre::eyre!("{e}"))?;
        let mut node = Self { config, link: Link::down(), width: 0.0, command_error: None, accepted: 0 };
        node.connect();
        Ok(node)
    }

    fn connect(&mut self) {
        let config = &self.config;
        self.link.ensure(|| GripperDriver::open(config));
    }
}

impl Stage for GripperNode {
    fn on_input(&mut self, id: &str, m: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        match id {
            "command" => {
                let c = parse_gripper_command(m, data)?;
                let result = match self.link.device.as_mut() {
                    Some(d) => d.command(c.id, c.width, c.force).map_err(|e| e.to_string()),
                    None => Err("not connected".to_string()),
                };
                match result {
                    Ok(()) => {
                        self.accepted = c.id;
                        self.command_error = None;
                    }
                    Err(e) => {
                        eprintln!("warning: gripper: command {}: {e}", c.id);
                        self.command_error = Some(e);
                    }
                }
            }
            "tick" => {
                let reading = self.link.device.as_mut().map(GripperDriver::state);
                let (busy, command_id, fault) = match reading {
                    Some(Ok(r)) => {
                        self.width = r.width;
                        (r.busy, r.command_id, r.fault.or_else(|| self.command_error.clone()))
                    }
                    Some(Err(e)) => {
                        if matches!(e, DriverError::Disconnected(_)) {
                            self.link.lose(&e);
                        }
                        (false, self.accepted, Some(e.to_string()))
                    }
                    None => {
                        self.connect();
                        (false, self.accepted, self.link.down_fault())
                    }
                };
                out.send("state", state_metadata(command_id, busy, &fault), Payload::F64(vec![self.width]));
            }
            other => eyre::bail!("unexpected input `{other}`"),
        }
        Ok(())
    }
}
