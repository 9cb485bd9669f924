//! The `sim` node: the simulated cell in place of the camera, the robot and the gripper.
//!
//! It answers the executive's `robot_command` and `gripper_command` exactly as the robot and
//! gripper nodes do (the same checks against the envelope, the same state messages) and sends
//! the camera's `image` and `depth` with the camera node's metadata, so the rest of the dataflow
//! runs unchanged. Each `tick` advances the physics by the tick's period of simulated time; when
//! the physics is slower than real time the whole cell simply runs slower (the executive waits on
//! the states it is sent, not on the clock). Camera frames are rendered every 1/fps of simulated
//! time, stamped with the simulated time.
//!
//! | input | payload | |
//! |---|---|---|
//! | `tick` | timer | advances the simulation by `period` |
//! | `robot_command` | as the robot node's `command` | |
//! | `gripper_command` | as the gripper node's `command` | |
//!
//! | output | payload | metadata |
//! |---|---|---|
//! | `image` | UInt8 RGB, 640×480 | camera metadata, `encoding` `rgb8` |
//! | `depth` | UInt16 mm | camera metadata, `encoding` `mono16` |
//! | `robot_state` | as the robot node's `state` | |
//! | `gripper_state` | as the gripper node's `state` | |
//! | `outcome` | UInt8, empty | `sim_time`, `held_vertices`, `on_region`, `lifted`, `grasped`, `hung` |
//!
//! Changes of the outcome are logged; `GARMENTFLOW_SIM_TRACE=1` also logs every accepted motion
//! (waypoints, duration, joint steps) and, once per simulated second, the tool position and the
//! full grasp and hang outcomes.

use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_config::hardware::RobotSettings;
use garmentflow_executive::{Command, MotionCommand};
use garmentflow_motion::ur::max_step;
use garmentflow_sim::render::render;
use garmentflow_sim::rng::Rng;
use garmentflow_sim::scenario::Scenario;
use garmentflow_sim::{CellLayout, SimCell};

use crate::cell::{check_motion, parse_gripper_command, parse_robot_command, robot_state_metadata, state_metadata};
use crate::message::{depth_metadata, Outbox, Payload, ENCODING};
use crate::Stage;

/// What the sim node is built from.
#[derive(Debug, Clone)]
pub struct SimSettings {
    /// `config/sim.yaml`.
    pub layout: std::path::PathBuf,
    /// `config/robot.yaml` (its envelope and kinematics check every motion).
    pub robot: std::path::PathBuf,
    /// Scenario name (`fd`, `cr1` … `cr4`).
    pub scenario: String,
    /// Scenario seed.
    pub seed: u64,
    /// A catalogue garment for every garment of the scene (None: the scenario's choice).
    pub garment: Option<String>,
    /// Simulated seconds per tick.
    pub period: f64,
    /// Lift height a grasp is judged at (executive.yaml's `lift_height`).
    pub lift_height: f64,
}

/// The simulated cell as a node.
pub struct SimNode {
    cell: SimCell,
    robot: RobotSettings,
    period: f64,
    lift_height: f64,
    next_frame: f64,
    frames: u64,
    noise: Rng,
    /// The last refused motion and why (reported beside the state, as the robot node does).
    refused: Option<(u64, String)>,
    gripper_error: Option<String>,
    /// The last outcome line logged (one line per change, in `dora logs`).
    logged: String,
    /// `GARMENTFLOW_SIM_TRACE` is set.
    trace: bool,
}

impl SimNode {
    /// Builds and settles the scene.
    pub fn open(s: &SimSettings) -> eyre::Result<Self> {
        let layout = CellLayout::from_yaml_file(&s.layout).map_err(|e| eyre::eyre!("{e}"))?;
        let robot = RobotSettings::from_file(&s.robot).map_err(|e| eyre::eyre!("{e}"))?;
        if !(s.period.is_finite() && s.period > 0.0 && s.period <= 1.0) {
            eyre::bail!("sim period must be in (0, 1] s, got {}", s.period);
        }
        let scenario = Scenario::named(&s.scenario, s.seed, s.garment.as_deref()).map_err(|e| eyre::eyre!("{e}"))?;
        let cell = scenario.build(&layout).map_err(|e| eyre::eyre!("{e}"))?;
        eprintln!(
            "sim: scene {} (seed {}) with {} ready at t = {:.2} s",
            s.scenario,
            s.seed,
            cell.garments().iter().map(|g| g.placed.spec.name.as_str()).collect::<Vec<_>>().join(", "),
            cell.time()
        );
        Ok(Self {
            next_frame: cell.time(),
            cell,
            robot,
            period: s.period,
            lift_height: s.lift_height,
            frames: 0,
            noise: Rng::new(s.seed ^ 0xD435),
            refused: None,
            gripper_error: None,
            logged: String::new(),
            trace: std::env::var_os("GARMENTFLOW_SIM_TRACE").is_some(),
        })
    }

    fn execute(&mut self, command: Command) -> Result<(), String> {
        match command {
            Command::Stop => {
                self.cell.stop_arm();
                Ok(())
            }
            Command::Gripper(_) => Err("a gripper command on robot_command".into()),
            Command::Motion(m) => {
                let joints = self.cell.joints();
                if let Err(reason) = check_motion(&self.robot, &m, &joints, None) {
                    self.refused = Some((m.id, reason.clone()));
                    return Err(format!("command {} refused: {reason}", m.id));
                }
                self.cell.command_arm(m.id, &m.waypoints, m.duration).map_err(|e| e.to_string())?;
                if self.trace {
                    eprintln!("sim trace: {}", describe_motion(&m));
                }
                self.refused = None;
                Ok(())
            }
        }
    }

    fn send_states(&self, out: &mut Outbox) {
        let arm = self.cell.arm_reading();
        let m = robot_state_metadata(arm.command_id, arm.busy, &None, &self.refused);
        out.send("robot_state", m, Payload::F64(arm.joints.to_vec()));
        let g = self.cell.gripper_reading();
        let m = state_metadata(g.command_id, g.busy, &self.gripper_error);
        out.send("gripper_state", m, Payload::F64(vec![g.width]));
    }

    fn send_frame(&mut self, out: &mut Outbox) {
        let frame = render(&self.cell, &mut self.noise);
        let stamp = (self.cell.time() * 1e9) as i64;
        let name = format!("sim{:06}", self.frames);
        let meta = depth_metadata(&self.cell.layout.camera, &name, stamp);
        let mut m = meta.clone();
        m.insert(ENCODING.into(), Parameter::String("rgb8".into()));
        out.send("image", m, Payload::U8(frame.rgb));
        out.send("depth", meta, Payload::U16(frame.depth));
        self.frames += 1;
        // What the physics says happened, for logs and benchmarks (never read by the tree).
        let g = self.cell.grasp_outcome(self.lift_height);
        let hangs = self.cell.hang_outcomes();
        let hung = hangs.iter().any(|h| h.success);
        let on_rod = hangs.iter().map(|h| h.on_rod).sum::<usize>();
        let mut m = MetadataParameters::new();
        m.insert("sim_time".into(), Parameter::Float(self.cell.time()));
        m.insert("held_vertices".into(), Parameter::Integer(g.held_vertices as i64));
        m.insert("on_region".into(), Parameter::Bool(g.on_region));
        m.insert("lifted".into(), Parameter::Float(g.lifted));
        m.insert("grasped".into(), Parameter::Bool(g.success));
        m.insert("hung".into(), Parameter::Bool(hung));
        out.send("outcome", m, Payload::U8(Vec::new()));
        let line = match (g.held_vertices, hung) {
            (_, true) => "a garment hangs on the peg".to_string(),
            (0, false) if on_rod > 0 => format!("nothing held; {on_rod} vertices on the rod, not resting yet"),
            (0, false) => "nothing held".to_string(),
            (n, false) => format!(
                "holding {n} vertices{}{}",
                if g.on_region { " on the region" } else { " off the region" },
                if g.success { ", lifted: grasp succeeded" } else { "" }
            ),
        };
        if self.trace && self.frames.is_multiple_of(15) {
            eprintln!(
                "sim trace: t {:.2} tool {:.3?} {g:?} {hangs:?}",
                self.cell.time(),
                self.cell.tool().translation.vector.as_slice()
            );
        }
        if line != self.logged {
            eprintln!("sim: t = {:.2} s: {line}", self.cell.time());
            self.logged = line;
        }
    }
}

impl Stage for SimNode {
    fn on_input(&mut self, id: &str, m: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        match id {
            "robot_command" => {
                let command = parse_robot_command(m, data)?;
                if let Err(e) = self.execute(command) {
                    eprintln!("warning: sim robot: {e}");
                }
            }
            "gripper_command" => {
                let c = parse_gripper_command(m, data)?;
                self.gripper_error = self.cell.command_gripper(c.id, c.width, c.force).err().map(|e| e.to_string());
            }
            "tick" => {
                let end = self.cell.time() + self.period;
                while self.cell.time() < end - 1e-9 {
                    self.cell.step();
                    if self.cell.time() >= self.next_frame {
                        self.send_frame(out);
                        self.next_frame += 1.0 / self.cell.layout.fps;
                    }
                }
                self.send_states(out);
            }
            other => eyre::bail!("unexpected input `{other}`"),
        }
        Ok(())
    }
}

/// One line on a motion command: enough to tell a slow path (a long duration for few radians)
/// from a wrong one.
fn describe_motion(m: &MotionCommand) -> String {
    let steps: Vec<f64> = m.waypoints.windows(2).map(|w| max_step(&w[0], &w[1])).collect();
    format!(
        "motion {} {:?}: {} waypoints in {:.2} s, largest joint step {:.3} rad, total {:.3} rad, to {:.3?}",
        m.id,
        m.kind,
        m.waypoints.len(),
        m.duration,
        steps.iter().copied().fold(0.0, f64::max),
        steps.iter().sum::<f64>(),
        m.waypoints.last().unwrap_or(&[0.0; 6]),
    )
}
