//! The acting side's messages, each encoded and decoded here and nowhere else.
//!
//! | message | payload | metadata |
//! |---|---|---|
//! | `robot_command` | Float64 joint waypoints, 6 per row | `command_id`, `kind` (`joint` / `linear` / `stop`), `duration` (s), `flange` (`[x, y, z, rx, ry, rz]`) |
//! | `robot_state` | Float64 `[q1 … q6]` | `command_id`, `busy`, `fault` (empty: none), `refused_id` / `refused` (the last refused motion, 0 / empty: none) |
//! | `gripper_command` | Float64 `[width m, force N]` | `command_id` |
//! | `gripper_state` | Float64 `[width m]` | `command_id`, `busy`, `fault` |
//! | `status` | UInt8, empty | `phase`, `active` (list), `attempt`, `last_failure`, `failed_node` |
//! | `outcome` | UInt8, empty | `sim_time`, `held_vertices`, `on_region`, `lifted`, `grasped`, `hung` |
//! | `hang` | UInt8, empty | the depth frame's keys, `hanging`, `cloth_points`, `held_ms` |
//! | `garment` | Float64 `[x, y, z]` per vertex, base frame | `triangles` (list, 3 vertex indices each), `sim_time` |

use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_executive::{
    Command, ExecutiveStatus, GripperCommand, GripperState, HangState, MotionCommand, MoveKind, RobotState,
};
use garmentflow_motion::ur::{pose_from_ur, pose_to_ur};
use garmentflow_motion::Joints;

use super::{floats, integer, string};
use crate::runtime::Payload;

const COMMAND_ID: &str = "command_id";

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

/// A command as its message: the output it goes to (`robot_command` or `gripper_command`), its
/// metadata and payload.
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
pub fn read_robot_command(m: &MetadataParameters, data: &DoraArray) -> eyre::Result<Command> {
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
        Some(Parameter::ListFloat(p)) if p.len() == 6 => pose_from_ur(&[p[0], p[1], p[2], p[3], p[4], p[5]]),
        _ => eyre::bail!("robot_command lacks a 6-number `flange`"),
    };
    Ok(Command::Motion(MotionCommand { id: id_of(m)?, kind, waypoints, duration, flange }))
}

/// A `gripper_command` message back into a command.
pub fn read_gripper_command(m: &MetadataParameters, data: &DoraArray) -> eyre::Result<GripperCommand> {
    let v = floats(data, "gripper_command")?;
    let [width, force] = v else { eyre::bail!("gripper_command has {} numbers, not 2", v.len()) };
    Ok(GripperCommand { id: id_of(m)?, width: *width, force: *force })
}

fn device_metadata(command_id: u64, busy: bool, fault: &Option<String>) -> MetadataParameters {
    let mut m = MetadataParameters::new();
    m.insert(COMMAND_ID.into(), Parameter::Integer(command_id as i64));
    m.insert("busy".into(), Parameter::Bool(busy));
    m.insert("fault".into(), Parameter::String(fault.clone().unwrap_or_default()));
    m
}

/// A `robot_state` message: the joints, the device keys and the last refused motion (0 / empty:
/// none), which is reported beside the state rather than as a fault.
pub fn robot_state_message(s: &RobotState) -> (MetadataParameters, Payload) {
    let mut m = device_metadata(s.command_id, s.busy, &s.fault);
    let (id, reason) = s.refused.clone().unwrap_or_default();
    m.insert("refused_id".into(), Parameter::Integer(id as i64));
    m.insert("refused".into(), Parameter::String(reason));
    (m, Payload::F64(s.joints.to_vec()))
}

/// A `robot_state` message back into the state.
pub fn read_robot_state(m: &MetadataParameters, data: &DoraArray) -> eyre::Result<RobotState> {
    let v = floats(data, "robot_state")?;
    let joints: Joints = v.try_into().map_err(|_| eyre::eyre!("robot_state has {} numbers, not 6", v.len()))?;
    let refused = match (m.get("refused_id"), string(m, "refused")) {
        (Some(Parameter::Integer(id)), Some(reason)) if *id > 0 && !reason.is_empty() => Some((*id as u64, reason)),
        _ => None,
    };
    Ok(RobotState { joints, busy: flag(m, "busy"), command_id: id_of(m)?, fault: fault_of(m), refused })
}

/// A `gripper_state` message.
pub fn gripper_state_message(s: &GripperState) -> (MetadataParameters, Payload) {
    (device_metadata(s.command_id, s.busy, &s.fault), Payload::F64(vec![s.width]))
}

/// A `gripper_state` message back into the state.
pub fn read_gripper_state(m: &MetadataParameters, data: &DoraArray) -> eyre::Result<GripperState> {
    let v = floats(data, "gripper_state")?;
    let [width] = v else { eyre::bail!("gripper_state has {} numbers, not 1", v.len()) };
    Ok(GripperState { width: *width, busy: flag(m, "busy"), command_id: id_of(m)?, fault: fault_of(m) })
}

/// The executive's `status`, as a receiver reads it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StatusMessage {
    /// `waiting`, `running`, `paused`, `succeeded`, `failed` or `halted`.
    pub phase: String,
    /// The running leaves.
    pub active: Vec<String>,
    /// The attempt under way.
    pub attempt: i64,
    /// The leaf that failed last (empty: none).
    pub failed_node: String,
    /// Why (empty: none).
    pub last_failure: String,
}

impl StatusMessage {
    /// One line, as the executive logs it: `phase [active, ...] attempt n; last failure: ...`.
    pub fn line(&self) -> String {
        let failure = (!self.last_failure.is_empty()).then(|| format!("{}: {}", self.failed_node, self.last_failure));
        garmentflow_executive::status_line(&self.phase, &self.active, self.attempt, failure.as_deref())
    }
}

/// The executive's `status` message (the payload is empty: it is all metadata).
pub fn status_message(s: &ExecutiveStatus) -> (MetadataParameters, Payload) {
    let mut m = MetadataParameters::new();
    m.insert("phase".into(), Parameter::String(s.phase.as_str().into()));
    m.insert("active".into(), Parameter::ListString(s.active.clone()));
    m.insert("attempt".into(), Parameter::Integer(s.attempt as i64));
    let (node, reason) = s.last_failure.clone().map(|f| (f.node, f.reason)).unwrap_or_default();
    m.insert("failed_node".into(), Parameter::String(node));
    m.insert("last_failure".into(), Parameter::String(reason));
    (m, Payload::U8(Vec::new()))
}

/// A `status` message back into its fields (missing ones empty).
pub fn read_status(m: &MetadataParameters) -> StatusMessage {
    StatusMessage {
        phase: string(m, "phase").unwrap_or_default(),
        active: match m.get("active") {
            Some(Parameter::ListString(a)) => a.clone(),
            _ => Vec::new(),
        },
        attempt: integer(m, "attempt").unwrap_or(0),
        failed_node: string(m, "failed_node").unwrap_or_default(),
        last_failure: string(m, "last_failure").unwrap_or_default(),
    }
}

/// The hang check's `hang` message for one depth frame (all metadata), keeping the frame's keys.
pub fn hang_message(s: &HangState, frame: &MetadataParameters) -> (MetadataParameters, Payload) {
    let mut m = super::frame_metadata(frame);
    m.insert("hanging".into(), Parameter::Bool(s.hanging));
    m.insert("cloth_points".into(), Parameter::Integer(s.cloth_points.min(i64::MAX as u64) as i64));
    m.insert("table_points".into(), Parameter::Integer(s.table_points.min(i64::MAX as u64) as i64));
    m.insert("held_ms".into(), Parameter::Integer(s.held.as_millis().min(i64::MAX as u128) as i64));
    (m, Payload::U8(Vec::new()))
}

/// A `hang` message back into its fields; every one must be there but `table_points` (0 when
/// absent, as in recordings from before it was sent).
pub fn read_hang(m: &MetadataParameters) -> eyre::Result<HangState> {
    let hanging = match m.get("hanging") {
        Some(Parameter::Bool(b)) => *b,
        _ => eyre::bail!("hang message lacks a boolean `hanging`"),
    };
    let count = |key: &str| match integer(m, key) {
        Some(v) if v >= 0 => Ok(v as u64),
        _ => eyre::bail!("hang message lacks a non-negative integer `{key}`"),
    };
    Ok(HangState {
        hanging,
        cloth_points: count("cloth_points")?,
        // Absent in recordings made before the hang check counted the table: none counted.
        table_points: if m.contains_key("table_points") { count("table_points")? } else { 0 },
        held: std::time::Duration::from_millis(count("held_ms")?),
    })
}

/// What the physics says happened: the simulated cell's `outcome` (never read by the tree).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Outcome {
    /// Simulated time, seconds.
    pub sim_time: f64,
    /// Garment vertices held by the fingers.
    pub held_vertices: i64,
    /// Some of them lie on the structural region.
    pub on_region: bool,
    /// How far the held garment was lifted, metres.
    pub lifted: f64,
    /// The region is grasped and lifted: a grasp success.
    pub grasped: bool,
    /// A garment rests on the peg.
    pub hung: bool,
    /// Vertices touching the rod, of the garment with the most there (0: none on it).
    pub on_rod: i64,
    /// The fraction of that garment raised off the table (resting on the peg needs half).
    pub raised: f64,
}

/// An `outcome` message (all metadata).
pub fn outcome_message(o: &Outcome) -> (MetadataParameters, Payload) {
    let mut m = MetadataParameters::new();
    m.insert("sim_time".into(), Parameter::Float(o.sim_time));
    m.insert("held_vertices".into(), Parameter::Integer(o.held_vertices));
    m.insert("on_region".into(), Parameter::Bool(o.on_region));
    m.insert("lifted".into(), Parameter::Float(o.lifted));
    m.insert("grasped".into(), Parameter::Bool(o.grasped));
    m.insert("hung".into(), Parameter::Bool(o.hung));
    m.insert("on_rod".into(), Parameter::Integer(o.on_rod));
    m.insert("raised".into(), Parameter::Float(o.raised));
    (m, Payload::U8(Vec::new()))
}

/// An `outcome` message back into its fields (missing ones zero / false).
pub fn read_outcome(m: &MetadataParameters) -> Outcome {
    Outcome {
        sim_time: match m.get("sim_time") {
            Some(Parameter::Float(t)) => *t,
            _ => 0.0,
        },
        held_vertices: integer(m, "held_vertices").unwrap_or(0),
        on_region: flag(m, "on_region"),
        lifted: match m.get("lifted") {
            Some(Parameter::Float(l)) => *l,
            _ => 0.0,
        },
        grasped: flag(m, "grasped"),
        hung: flag(m, "hung"),
        on_rod: integer(m, "on_rod").unwrap_or(0),
        raised: match m.get("raised") {
            Some(Parameter::Float(r)) => *r,
            _ => 0.0,
        },
    }
}

/// The simulated garments as the physics has them (`garment`, for the visual log).
#[derive(Debug, Clone, PartialEq)]
pub struct GarmentMessage {
    /// Every vertex, base frame, metres.
    pub vertices: Vec<[f64; 3]>,
    /// The mesh's triangles, indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
}

/// A `garment` message at simulated time `sim_time`.
pub fn garment_message(garment: &GarmentMessage, sim_time: f64) -> (MetadataParameters, Payload) {
    let mut m = MetadataParameters::new();
    let flat = garment.triangles.iter().flatten().map(|&i| i64::from(i)).collect();
    m.insert("triangles".into(), Parameter::ListInt(flat));
    m.insert("sim_time".into(), Parameter::Float(sim_time));
    (m, Payload::F64(garment.vertices.as_flattened().to_vec()))
}

/// Reads a `garment` message; refused unless the payload is whole vertices and every triangle
/// names three of them.
pub fn read_garment(meta: &MetadataParameters, data: &DoraArray) -> eyre::Result<GarmentMessage> {
    let vertices = super::read_points(data, "garment")?;
    let Some(Parameter::ListInt(flat)) = meta.get("triangles") else { eyre::bail!("garment has no `triangles` list") };
    if flat.len() % 3 != 0 {
        eyre::bail!("garment `triangles` holds {} indices, not triples", flat.len());
    }
    let index = |i: i64| u32::try_from(i).ok().filter(|&i| (i as usize) < vertices.len());
    let triangles = flat
        .chunks_exact(3)
        .map(|t| Some([index(t[0])?, index(t[1])?, index(t[2])?]))
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| eyre::eyre!("garment: a triangle names a vertex past its {}", vertices.len()))?;
    Ok(GarmentMessage { vertices, triangles })
}

#[cfg(test)]
mod tests {
    use super::*;
    use garmentflow_executive::Phase;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    #[test]
    fn a_garment_reads_back_and_a_triangle_past_its_vertices_is_refused() {
        let garment = GarmentMessage {
            vertices: vec![[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]],
            triangles: vec![[0, 1, 2]],
        };
        let (m, p) = garment_message(&garment, 2.5);
        assert_eq!(read_garment(&m, &p.into_arrow()).unwrap(), garment);
        let mut bad = m.clone();
        bad.insert("triangles".into(), Parameter::ListInt(vec![0, 1, 3]));
        let e = read_garment(&bad, &Payload::F64(vec![0.0; 9]).into_arrow()).unwrap_err().to_string();
        assert!(e.contains("past its 3"), "{e}");
    }

    #[test]
    fn every_cell_message_reads_back_as_it_was_written() {
        let flange =
            Isometry3::from_parts(Translation3::new(0.3, -0.2, 0.5), UnitQuaternion::from_euler_angles(3.0, 0.1, 0.2));
        let motion = Command::Motion(MotionCommand {
            id: 7,
            kind: MoveKind::Linear,
            waypoints: vec![[0.0, -1.5, 1.4, -1.4, -1.57, 0.0], [0.1, -1.4, 1.3, -1.4, -1.57, 0.1]],
            duration: 1.25,
            flange,
        });
        let (output, m, p) = command_message(&motion);
        assert_eq!(output, "robot_command");
        let Command::Motion(back) = read_robot_command(&m, &p.into_arrow()).unwrap() else { panic!("not a motion") };
        let Command::Motion(sent) = &motion else { unreachable!() };
        assert_eq!((back.id, back.kind, &back.waypoints, back.duration), (7, MoveKind::Linear, &sent.waypoints, 1.25));
        assert!(back.flange.rotation.angle_to(&flange.rotation) < 1e-12);

        let (_, m, p) = command_message(&Command::Stop);
        assert_eq!(read_robot_command(&m, &p.into_arrow()).unwrap(), Command::Stop);
        let g = GripperCommand { id: 3, width: 0.0, force: 40.0 };
        let (output, m, p) = command_message(&Command::Gripper(g.clone()));
        assert_eq!((output, read_gripper_command(&m, &p.into_arrow()).unwrap()), ("gripper_command", g));

        let robot = RobotState {
            joints: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
            busy: true,
            command_id: 9,
            fault: Some("protective stop".into()),
            refused: Some((10, "it starts 0.2 rad from the arm".into())),
        };
        let (m, p) = robot_state_message(&robot);
        assert_eq!(read_robot_state(&m, &p.into_arrow()).unwrap(), robot);
        let hang = HangState {
            hanging: true,
            cloth_points: 1234,
            table_points: 56,
            held: std::time::Duration::from_millis(1500),
        };
        let (m, _) = hang_message(&hang, &MetadataParameters::new());
        assert_eq!(read_hang(&m).unwrap(), hang);
        let mut partial = m.clone();
        partial.remove("held_ms");
        assert!(read_hang(&partial).unwrap_err().to_string().contains("held_ms"));
        let mut older = m.clone();
        older.remove("table_points");
        assert_eq!(read_hang(&older).unwrap(), HangState { table_points: 0, ..hang }, "a recording from before");
        older.insert("table_points".into(), Parameter::String("many".into()));
        assert!(read_hang(&older).unwrap_err().to_string().contains("table_points"));

        let idle = RobotState { fault: None, refused: None, busy: false, ..robot };
        let (m, p) = robot_state_message(&idle);
        assert_eq!(read_robot_state(&m, &p.into_arrow()).unwrap(), idle);
        let hand = GripperState { width: 0.085, busy: false, command_id: 4, fault: None };
        let (m, p) = gripper_state_message(&hand);
        assert_eq!(read_gripper_state(&m, &p.into_arrow()).unwrap(), hand);

        let status =
            ExecutiveStatus { phase: Phase::Running, active: vec!["Lift".into()], attempt: 2, last_failure: None };
        let mut read = read_status(&status_message(&status).0);
        assert_eq!(read.line(), "running [Lift] attempt 2");
        (read.failed_node, read.last_failure) = ("Grasp".into(), "nothing held".into());
        assert_eq!(read.line(), "running [Lift] attempt 2; last failure: Grasp: nothing held");
        let o = Outcome {
            sim_time: 3.5,
            held_vertices: 12,
            on_region: true,
            lifted: 0.41,
            grasped: true,
            hung: false,
            on_rod: 7,
            raised: 0.44,
        };
        assert_eq!(read_outcome(&outcome_message(&o).0), o);
    }

    #[test]
    fn malformed_commands_and_states_are_refused_with_the_reason() {
        let mut m = MetadataParameters::new();
        m.insert("kind".into(), Parameter::String("joint".into()));
        let err = read_robot_command(&m, &Payload::F64(vec![0.0; 7]).into_arrow()).unwrap_err();
        assert!(err.to_string().contains("not a multiple of 6"), "{err}");
        m.insert("kind".into(), Parameter::String("dance".into()));
        assert!(read_robot_command(&m, &Payload::F64(vec![0.0; 6]).into_arrow()).is_err());
        let err = read_robot_state(&MetadataParameters::new(), &Payload::F64(vec![0.0; 5]).into_arrow()).unwrap_err();
        assert!(err.to_string().contains("not 6"), "{err}");
        let err = read_gripper_state(&MetadataParameters::new(), &Payload::F64(vec![0.01]).into_arrow()).unwrap_err();
        assert!(err.to_string().contains("command_id"), "{err}");
    }
}
