//! The running simulated cell: physics, the arm, the gripper and the garments.
//!
//! The arm is kinematic: it follows each accepted joint path in time (the real arm's controller
//! does the same), and the gripper's mocap body is placed at the flange pose from the UR
//! kinematics every step. The fingers are position-controlled joints that close on the cloth
//! through contacts and stall on it.
//!
//! **Grasping.** MuJoCo's contacts pinch a thin flex poorly (the vertices squeeze out from
//! between the pads), so once the closing fingers have stalled, the cloth vertices caught between
//! the pads are attached to the gripper: each keeps its offset in the tool frame and follows it,
//! until the fingers open again. Whether anything is caught is decided by where the cloth really
//! is between the pads after the physics of the approach, insertion and closing; the rest of the
//! garment hangs from the attached vertices under gravity, drags on the table and drapes over the
//! peg. Limits: attached vertices cannot slip out later (no slip under load), and the pinch does
//! not depend on the grip force.

use std::sync::Arc;

use garmentflow_motion::ur::max_step;
use garmentflow_motion::{Joints, UrModel};
use mujoco_rs::prelude::*;
use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::world::{mjcf, names, CellLayout, PlacedGarment};

/// Something the simulated cell cannot do.
#[derive(Debug, Clone, PartialEq)]
pub enum SimError {
    /// MuJoCo refused the scene.
    Model(String),
    /// A command that cannot be executed.
    Command(String),
    /// A saved state that does not fit this scene.
    State(String),
}

impl std::fmt::Display for SimError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SimError::Model(m) => write!(f, "MuJoCo scene: {m}"),
            SimError::Command(m) => write!(f, "command refused: {m}"),
            SimError::State(m) => write!(f, "saved state: {m}"),
        }
    }
}

impl std::error::Error for SimError {}

/// A garment in the running scene.
#[derive(Debug, Clone)]
pub struct SimGarment {
    /// Its placement (spec, flat mesh, start positions).
    pub placed: PlacedGarment,
    /// Per vertex: the `qpos` address of its three slide joints.
    qpos: Vec<usize>,
    /// Per vertex: their `qvel` address.
    dof: Vec<usize>,
    /// Per vertex: its position when those joints are zero.
    origin: Vec<[f64; 3]>,
    /// Per vertex: within `REGION_REACH` of a region vertex in the flat mesh.
    pub near_region: Vec<bool>,
}

/// Height above the table above which a vertex counts as carried (not lying on the table), m.
pub const RAISED: f64 = 0.05;

/// A flat-mesh distance around the labelled band within which a grasp counts as on the region.
pub const REGION_REACH: f64 = 0.03;

/// A vertex held at a point: by the gripper (offset in the tool frame) or by a scenario's hand
/// (a point in the base frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Hold {
    /// Garment index.
    pub garment: usize,
    /// Vertex index in the garment.
    pub vertex: usize,
    /// Offset in the tool frame (gripper) or target in the base frame (hand).
    pub at: [f64; 3],
}

/// A timed joint path being played out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct ArmMotion {
    id: u64,
    waypoints: Vec<Joints>,
    /// Time at which each waypoint is reached, from the motion's start.
    times: Vec<f64>,
    elapsed: f64,
}

/// The part of the cell's state outside MuJoCo's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct CellState {
    joints: Joints,
    motion: Option<ArmMotion>,
    arm_command: u64,
    gripper_target: f64,
    gripper_force: f64,
    gripper_command: u64,
    grip: Vec<Hold>,
    hand: Vec<Hold>,
    squeeze_time: f64,
}

/// A saved state: MuJoCo's integration state and the cell's own; restorable into a cell built
/// from the same scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimState {
    /// Degrees of freedom of the scene it came from (checked on restore).
    pub nq: usize,
    /// MuJoCo's `mjSTATE_INTEGRATION` state.
    pub physics: Vec<f64>,
    cell: CellState,
}

/// The arm's state as a robot controller reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmReading {
    /// Joint angles.
    pub joints: Joints,
    /// A motion is being played.
    pub busy: bool,
    /// The last accepted motion's id.
    pub command_id: u64,
}

/// The gripper's state as its firmware reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperReading {
    /// Gap between the pads, metres.
    pub width: f64,
    /// The fingers are still moving towards the target.
    pub busy: bool,
    /// The last accepted command's id.
    pub command_id: u64,
}

/// How long the closing fingers must have stopped before the caught cloth is attached, seconds.
const STALL_TIME: f64 = 0.15;

/// The simulated cell.
pub struct SimCell {
    /// The layout it was built from.
    pub layout: CellLayout,
    /// The arm's kinematics.
    pub arm: UrModel,
    model: Arc<MjModel>,
    data: MjData<Arc<MjModel>>,
    garments: Vec<SimGarment>,
    tool_mocap: usize,
    finger_qpos: [usize; 2],
    finger_dof: [usize; 2],
    finger_ctrl: [usize; 2],
    state: CellState,
}

fn id(model: &MjModel, kind: MjtObjBase, name: &str) -> Result<usize, SimError> {
    model.name_to_id(kind, name).ok_or_else(|| SimError::Model(format!("the scene has no `{name}`")))
}

impl SimCell {
    /// Builds the scene with `garments` and places the arm at the layout's home.
    pub fn new(layout: CellLayout, garments: Vec<PlacedGarment>) -> Result<Self, SimError> {
        let xml = mjcf(&layout, &garments);
        let model = Arc::new(MjModel::from_xml_string(&xml).map_err(|e| SimError::Model(format!("{e:?}")))?);
        let tool = id(&model, MjtObjBase::mjOBJ_BODY, names::TOOL)?;
        let tool_mocap =
            usize::try_from(model.body_mocapid()[tool]).map_err(|_| SimError::Model("tool is not mocap".into()))?;
        let mut finger_qpos = [0; 2];
        let mut finger_dof = [0; 2];
        let mut finger_ctrl = [0; 2];
        for k in 0..2 {
            let j = id(&model, MjtObjBase::mjOBJ_JOINT, names::FINGERS[k])?;
            finger_qpos[k] = model.jnt_qposadr()[j] as usize;
            finger_dof[k] = model.jnt_dofadr()[j] as usize;
            finger_ctrl[k] = id(&model, MjtObjBase::mjOBJ_ACTUATOR, names::FINGER_ACTUATORS[k])?;
        }
        let mut sim_garments = Vec::with_capacity(garments.len());
        for (i, placed) in garments.into_iter().enumerate() {
            let flex = id(&model, MjtObjBase::mjOBJ_FLEX, &names::garment(i))?;
            let adr = model.flex_vertadr()[flex] as usize;
            let n = model.flex_vertnum()[flex] as usize;
            if n != placed.start.len() {
                return Err(SimError::Model(format!(
                    "garment {i}: {n} flex vertices for {} points",
                    placed.start.len()
                )));
            }
            let mut qpos = Vec::with_capacity(n);
            let mut dof = Vec::with_capacity(n);
            let mut origin = Vec::with_capacity(n);
            for v in 0..n {
                let body = model.flex_vertbodyid()[adr + v] as usize;
                let joint = model.body_jntadr()[body];
                if joint < 0 || model.body_jntnum()[body] != 3 {
                    return Err(SimError::Model(format!("garment {i} vertex {v} is not a 3-dof body")));
                }
                qpos.push(model.jnt_qposadr()[joint as usize] as usize);
                dof.push(model.jnt_dofadr()[joint as usize] as usize);
                origin.push(model.body_pos()[body]);
            }
            let near_region = near_region(&placed);
            sim_garments.push(SimGarment { placed, qpos, dof, origin, near_region });
        }
        let data = MjData::new(model.clone());
        let open = layout.gripper.max_width;
        let state = CellState {
            joints: layout.start_joints,
            motion: None,
            arm_command: 0,
            gripper_target: open,
            gripper_force: 40.0,
            gripper_command: 0,
            grip: Vec::new(),
            hand: Vec::new(),
            squeeze_time: 0.0,
        };
        let arm = layout.envelope.arm;
        let mut cell = Self {
            layout,
            arm,
            model,
            data,
            garments: sim_garments,
            tool_mocap,
            finger_qpos,
            finger_dof,
            finger_ctrl,
            state,
        };
        cell.place_tool();
        cell.data.forward();
        Ok(cell)
    }

    /// The scene's MJCF (what `garmentflow sim world` prints).
    pub fn mjcf(&self) -> String {
        mjcf(&self.layout, &self.garments.iter().map(|g| g.placed.clone()).collect::<Vec<_>>())
    }

    /// Simulated time, seconds.
    pub fn time(&self) -> f64 {
        self.data.ffi().time
    }

    /// The garments.
    pub fn garments(&self) -> &[SimGarment] {
        &self.garments
    }

    /// The current position of every vertex of garment `g`, base frame.
    pub fn vertices(&self, g: usize) -> Vec<[f64; 3]> {
        (0..self.garments[g].qpos.len()).map(|v| self.vertices_one(g, v)).collect()
    }

    /// Puts every vertex of garment `g` at `positions`, at rest: scene set-up only (an operator
    /// picking a garment up to lay or drop it again), not physics.
    pub fn reposition_garment(&mut self, g: usize, positions: &[[f64; 3]]) -> Result<(), SimError> {
        let n = self.garments.get(g).map(|garment| garment.qpos.len());
        if n != Some(positions.len()) {
            return Err(SimError::Command(format!(
                "garment {g}: {} positions for {} vertices",
                positions.len(),
                n.map_or("no".into(), |n| n.to_string())
            )));
        }
        for (v, p) in positions.iter().enumerate() {
            self.set_vertex(g, v, *p, [0.0; 3]);
        }
        Ok(())
    }

    fn set_vertex(&mut self, g: usize, v: usize, p: [f64; 3], velocity: [f64; 3]) {
        let garment = &self.garments[g];
        // A vertex body's three slide joints are its x, y, z.
        let (a, dof, o) = (garment.qpos[v], garment.dof[v], garment.origin[v]);
        let q = self.data.qpos_mut();
        for k in 0..3 {
            q[a + k] = p[k] - o[k];
        }
        self.data.qvel_mut()[dof..dof + 3].copy_from_slice(&velocity);
    }

    /// The flange pose from the current joints.
    pub fn flange(&self) -> Isometry3<f64> {
        self.arm.forward(&self.state.joints)
    }

    /// The fingertip centre (TCP) pose.
    pub fn tool(&self) -> Isometry3<f64> {
        self.flange() * nalgebra::Translation3::new(0.0, 0.0, self.layout.gripper.tool_length)
    }

    fn place_tool(&mut self) {
        let f = self.flange();
        let (t, r) = (f.translation.vector, f.rotation);
        let m = self.tool_mocap;
        self.data.mocap_pos_mut()[m] = [t.x, t.y, t.z];
        self.data.mocap_quat_mut()[m] = [r.w, r.i, r.j, r.k];
    }

    /// The arm's reading.
    pub fn arm_reading(&self) -> ArmReading {
        ArmReading { joints: self.state.joints, busy: self.state.motion.is_some(), command_id: self.state.arm_command }
    }

    /// Gap between the pads, metres.
    pub fn gripper_width(&self) -> f64 {
        let q = self.data.qpos();
        (self.layout.gripper.max_width - q[self.finger_qpos[0]] - q[self.finger_qpos[1]]).max(0.0)
    }

    fn finger_speed(&self) -> f64 {
        let v = self.data.qvel();
        v[self.finger_dof[0]].abs() + v[self.finger_dof[1]].abs()
    }

    /// The gripper's reading.
    pub fn gripper_reading(&self) -> GripperReading {
        let ctrl = self.data.ctrl();
        let target_q = (self.layout.gripper.max_width - self.state.gripper_target) / 2.0;
        let ramping = (ctrl[self.finger_ctrl[0]] - target_q).abs() > 1e-6;
        // Closing fingers that stalled on something are done once it is caught (STALL_TIME).
        let squeezing = self.gripper_width() > self.state.gripper_target + 1e-3;
        let settled = if squeezing {
            self.state.squeeze_time >= STALL_TIME || !self.state.grip.is_empty()
        } else {
            !ramping && self.finger_speed() < 1e-3
        };
        GripperReading {
            width: self.gripper_width(),
            busy: ramping || !settled,
            command_id: self.state.gripper_command,
        }
    }

    /// Plays a joint path: `waypoints` from the current joints, taking `duration` seconds.
    /// Refused when it does not start at the arm or carries non-finite numbers.
    pub fn command_arm(&mut self, id: u64, waypoints: &[Joints], duration: f64) -> Result<(), SimError> {
        let first = waypoints.first().ok_or_else(|| SimError::Command("a motion without waypoints".into()))?;
        if waypoints.iter().flatten().any(|v| !v.is_finite()) || !duration.is_finite() || duration < 0.0 {
            return Err(SimError::Command("non-finite waypoint or duration".into()));
        }
        let off = max_step(first, &self.state.joints);
        if off > 0.05 {
            return Err(SimError::Command(format!("the motion starts {off:.3} rad from the arm")));
        }
        let mut path = vec![self.state.joints];
        path.extend_from_slice(waypoints);
        let steps: Vec<f64> = path.windows(2).map(|w| max_step(&w[0], &w[1])).collect();
        let total: f64 = steps.iter().sum();
        let mut times = vec![0.0];
        let mut t = 0.0;
        for s in steps {
            t += if total > 0.0 { duration * s / total } else { duration / (path.len() - 1) as f64 };
            times.push(t);
        }
        self.state.motion = Some(ArmMotion { id, waypoints: path, times, elapsed: 0.0 });
        self.state.arm_command = id;
        Ok(())
    }

    /// Stops the arm where it is.
    pub fn stop_arm(&mut self) {
        self.state.motion = None;
    }

    /// Moves the fingers to `width` (0: close until they stall on the cloth) with `force`.
    pub fn command_gripper(&mut self, id: u64, width: f64, force: f64) -> Result<(), SimError> {
        if !(width.is_finite() && force.is_finite() && force >= 0.0) {
            return Err(SimError::Command("non-finite gripper width or force".into()));
        }
        let max = self.layout.gripper.max_width;
        if !(0.0..=max + 1e-9).contains(&width) {
            return Err(SimError::Command(format!("gripper width {width} outside 0…{max}")));
        }
        if width > self.gripper_width() + 1e-3 {
            // Opening lets go of whatever is held.
            self.state.grip.clear();
        }
        self.state.gripper_target = width;
        self.state.gripper_force = force;
        self.state.gripper_command = id;
        self.state.squeeze_time = 0.0;
        Ok(())
    }

    /// Holds garment `g`'s vertex `v` at `at` (base frame): a scenario's hand.
    pub fn hold(&mut self, g: usize, v: usize, at: [f64; 3]) {
        self.state.hand.retain(|h| !(h.garment == g && h.vertex == v));
        self.state.hand.push(Hold { garment: g, vertex: v, at });
    }

    /// Lets go of everything the hand holds.
    pub fn release_hand(&mut self) {
        self.state.hand.clear();
    }

    /// The vertices the gripper holds.
    pub fn gripped(&self) -> &[Hold] {
        &self.state.grip
    }

    fn advance_arm(&mut self, dt: f64) {
        let Some(m) = self.state.motion.as_mut() else { return };
        m.elapsed += dt;
        let end = *m.times.last().unwrap_or(&0.0);
        if m.elapsed >= end {
            self.state.joints = *m.waypoints.last().unwrap_or(&self.state.joints);
            self.state.motion = None;
            return;
        }
        let k = m.times.partition_point(|&t| t <= m.elapsed).clamp(1, m.times.len() - 1);
        let (t0, t1) = (m.times[k - 1], m.times[k]);
        let a = if t1 > t0 { (m.elapsed - t0) / (t1 - t0) } else { 1.0 };
        let (q0, q1) = (m.waypoints[k - 1], m.waypoints[k]);
        self.state.joints = std::array::from_fn(|i| q0[i] + a * (q1[i] - q0[i]));
    }

    fn advance_gripper(&mut self, dt: f64) {
        let g = &self.layout.gripper;
        let target_q = ((g.max_width - self.state.gripper_target) / 2.0).clamp(0.0, g.max_width / 2.0);
        let step = g.speed / 2.0 * dt;
        for k in 0..2 {
            let c = self.finger_ctrl[k];
            let ctrl = &mut self.data.ctrl_mut()[c];
            *ctrl += (target_q - *ctrl).clamp(-step, step);
        }
        let closing = self.gripper_width() > self.state.gripper_target + 1e-3;
        if closing && self.finger_speed() < 2e-3 && self.state.grip.is_empty() {
            self.state.squeeze_time += dt;
            if self.state.squeeze_time >= STALL_TIME {
                self.catch_cloth();
            }
        } else if !closing {
            self.state.squeeze_time = 0.0;
        }
    }

    /// Attaches the vertices between the pads (see the module's notes).
    fn catch_cloth(&mut self) {
        let g = &self.layout.gripper;
        let half_gap = self.gripper_width() / 2.0;
        let tool = self.tool();
        let inverse = tool.inverse();
        let margin = 0.004;
        let mut caught = Vec::new();
        for gi in 0..self.garments.len() {
            for (v, p) in self.vertices(gi).iter().enumerate() {
                let local = inverse * Point3::from(*p);
                let inside = local.x.abs() <= half_gap + margin
                    && local.y.abs() <= g.pad[1] / 2.0 + margin
                    && local.z >= -g.pad[2] - margin
                    && local.z <= margin;
                if inside {
                    caught.push(Hold { garment: gi, vertex: v, at: [local.x, local.y, local.z] });
                }
            }
        }
        self.state.grip = caught;
    }

    fn enforce_holds(&mut self, dt: f64) {
        let tool = self.tool();
        let holds: Vec<([f64; 3], Hold)> = self
            .state
            .grip
            .iter()
            .map(|h| {
                let p = tool * Point3::from(h.at);
                ([p.x, p.y, p.z], *h)
            })
            .chain(self.state.hand.iter().map(|h| (h.at, *h)))
            .collect();
        for (target, h) in holds {
            let now = self.vertices_one(h.garment, h.vertex);
            let v: [f64; 3] = std::array::from_fn(|k| (target[k] - now[k]) / dt);
            // Velocity towards the target, capped so that a jump does not fling the cloth.
            let speed = Vector3::from(v).norm();
            let v = if speed > 2.0 { v.map(|c| c * 2.0 / speed) } else { v };
            self.set_vertex(h.garment, h.vertex, target, v);
        }
    }

    fn vertices_one(&self, g: usize, v: usize) -> [f64; 3] {
        let garment = &self.garments[g];
        let (a, o) = (garment.qpos[v], garment.origin[v]);
        let q = self.data.qpos();
        [o[0] + q[a], o[1] + q[a + 1], o[2] + q[a + 2]]
    }

    /// One physics step.
    pub fn step(&mut self) {
        let dt = self.layout.timestep;
        self.advance_arm(dt);
        self.place_tool();
        self.advance_gripper(dt);
        self.enforce_holds(dt);
        self.data.step();
    }

    /// Steps for `seconds` of simulated time.
    pub fn advance(&mut self, seconds: f64) {
        let n = (seconds / self.layout.timestep).round().max(0.0) as usize;
        for _ in 0..n {
            self.step();
        }
    }

    /// Steps until the arm and gripper are idle or `max_seconds` pass; true when idle.
    pub fn settle_devices(&mut self, max_seconds: f64) -> bool {
        let end = self.time() + max_seconds;
        while self.time() < end {
            if !self.arm_reading().busy && !self.gripper_reading().busy {
                return true;
            }
            self.step();
        }
        false
    }

    /// Saves the whole state.
    pub fn save(&self) -> SimState {
        let spec = MjtState::mjSTATE_INTEGRATION as u32;
        SimState { nq: self.model.nq() as usize, physics: self.data.state(spec).to_vec(), cell: self.state.clone() }
    }

    /// Restores a state saved from a cell built from the same scene.
    pub fn restore(&mut self, s: &SimState) -> Result<(), SimError> {
        if s.nq != self.model.nq() as usize {
            return Err(SimError::State(format!("it has {} degrees of freedom, this scene {}", s.nq, self.model.nq())));
        }
        let spec = MjtState::mjSTATE_INTEGRATION as u32;
        self.data.set_state(&s.physics, spec).map_err(|e| SimError::State(format!("{e:?}")))?;
        self.state = s.cell.clone();
        // No mj_forward here: it would overwrite the solver's warm start, and the next step
        // would then differ from the one the saved run took.
        self.place_tool();
        Ok(())
    }

    /// Total kinetic energy of the garments (J): a settled scene has almost none.
    pub fn garment_kinetic_energy(&self) -> f64 {
        let qv = self.data.qvel();
        let mut e = 0.0;
        for g in &self.garments {
            let m = g.placed.spec.mass / g.qpos.len() as f64;
            for &d in &g.dof {
                e += 0.5 * m * (qv[d] * qv[d] + qv[d + 1] * qv[d + 1] + qv[d + 2] * qv[d + 2]);
            }
        }
        e
    }

    /// Did the gripper grasp garment region and lift it? See [`GraspOutcome`].
    pub fn grasp_outcome(&self, lift_height: f64) -> GraspOutcome {
        let table = self.layout.table.z;
        let mut held = 0;
        let mut on_region = false;
        let mut lowest_held = f64::MAX;
        for h in &self.state.grip {
            held += 1;
            on_region |= self.garments[h.garment].near_region[h.vertex];
            lowest_held = lowest_held.min(self.vertices_one(h.garment, h.vertex)[2]);
        }
        let lifted = if held > 0 { lowest_held - table } else { 0.0 };
        GraspOutcome {
            held_vertices: held,
            on_region,
            lifted,
            success: held > 0 && on_region && lifted >= lift_height - 0.05,
            garment: self.state.grip.first().map(|h| h.garment),
        }
    }

    /// Is garment `g` hanging on the peg: free of the gripper, touching the rod, carried by it
    /// (at least half its vertices [`RAISED`] above the table) and nearly still? The hem may
    /// touch the table: the rod is lower than a garment is long, since the arm cannot carry a
    /// collar higher (see `config/sim.yaml`).
    pub fn hang_outcome(&self, g: usize) -> HangOutcome {
        self.hang_with_energy(g, self.garment_kinetic_energy())
    }

    /// [`SimCell::hang_outcome`] for every garment, the kinetic energy summed once.
    pub fn hang_outcomes(&self) -> Vec<HangOutcome> {
        let energy = self.garment_kinetic_energy();
        (0..self.garments.len()).map(|g| self.hang_with_energy(g, energy)).collect()
    }

    fn hang_with_energy(&self, g: usize, energy: f64) -> HangOutcome {
        let (a, b) = self.layout.rod();
        let (a, b) = (Vector3::from(a), Vector3::from(b));
        // The rod is a square bar: its corners lie √2 × half-thickness from the axis.
        let reach = self.layout.peg.radius * std::f64::consts::SQRT_2 + 0.01;
        let vertices = self.vertices(g);
        let on_rod = vertices.iter().filter(|p| segment_distance(&Vector3::from(**p), &a, &b) <= reach).count();
        let table = self.layout.table.z;
        let lowest = vertices.iter().map(|p| p[2]).fold(f64::MAX, f64::min) - table;
        let raised = vertices.iter().filter(|p| p[2] - table > RAISED).count() as f64 / vertices.len().max(1) as f64;
        let held = self.state.grip.iter().any(|h| h.garment == g);
        let success = !held && on_rod > 0 && raised >= 0.5 && energy < 0.05;
        HangOutcome { on_rod, lowest, raised, held, energy, success }
    }

    /// The current joints.
    pub fn joints(&self) -> Joints {
        self.state.joints
    }

    /// Puts the arm at `joints` at once (scene set-up only, not a motion).
    pub fn teleport_arm(&mut self, joints: Joints) {
        self.state.joints = joints;
        self.state.motion = None;
        self.place_tool();
    }
}

/// What a grasp achieved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspOutcome {
    /// Vertices held between the pads.
    pub held_vertices: usize,
    /// One of them lies on (or within [`REGION_REACH`] of) the region band.
    pub on_region: bool,
    /// Height of the lowest held vertex above the table.
    pub lifted: f64,
    /// Held on the region and lifted to the lift height (5 cm tolerance).
    pub success: bool,
    /// The garment held (of the first held vertex), if any.
    pub garment: Option<usize>,
}

/// What a hang achieved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HangOutcome {
    /// Vertices touching the rod.
    pub on_rod: usize,
    /// Height of the garment's lowest point above the table.
    pub lowest: f64,
    /// Fraction of its vertices more than [`RAISED`] above the table.
    pub raised: f64,
    /// The gripper still holds it.
    pub held: bool,
    /// Kinetic energy of all garments, J.
    pub energy: f64,
    /// Resting on the peg: released, on the rod, mostly off the table, still.
    pub success: bool,
}

fn segment_distance(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
    (p - (a + ab * t)).norm()
}

fn near_region(placed: &PlacedGarment) -> Vec<bool> {
    let m = &placed.mesh;
    let band: Vec<&[f64; 3]> = m.vertices.iter().zip(&m.region).filter(|(_, &r)| r).map(|(v, _)| v).collect();
    m.vertices
        .iter()
        .map(|v| band.iter().any(|b| (0..3).map(|k| (v[k] - b[k]).powi(2)).sum::<f64>() <= REGION_REACH * REGION_REACH))
        .collect()
}
