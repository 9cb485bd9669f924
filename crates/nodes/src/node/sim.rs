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
//! Its ports and arguments are declared in [`SimNode`] (the table in `crates/nodes/README.md`).
//!
//! Changes of the outcome are logged; `GARMENTFLOW_SIM_TRACE=1` also logs every accepted motion
//! (waypoints, duration, joint steps) and, once per simulated second, the tool position and the
//! full grasp and hang outcomes.

use std::convert::Infallible;
use std::path::PathBuf;

use dora_node_api::{DoraArray, MetadataParameters, Parameter};
use garmentflow_executive::{ExecutiveConfig, GripperState, MotionCommand, RobotState};
use garmentflow_motion::ur::max_step;
use garmentflow_motion::{Envelope, Joints};
use garmentflow_sim::render::{fixed_triangles, moving_triangles, sensor_depth_into, Raster, Triangle};
use garmentflow_types::rng::Rng;
use garmentflow_sim::scenario::Scenario;
use garmentflow_sim::world::DepthNoise;
use garmentflow_sim::{CellLayout, SimCell};
use garmentflow_types::CameraModel;

use crate::arm::{Arm, ArmError, ArmGate};
use crate::message::cell::{
    garment_message, gripper_state_message, outcome_message, read_gripper_command, read_robot_command, robot_state_message, GarmentMessage, Outcome,
};
use crate::message::{depth_metadata, ENCODING};
use crate::runtime::{BuildContext, Launch, Node, Outbox, Port, Stage};

/// The node's declaration.
pub struct SimNode;

/// Arguments of `garmentflow node sim`.
#[derive(clap::Args, Debug)]
pub struct SimArgs {
    /// The simulated cell's layout (config/sim.yaml), with the safety envelope it names.
    #[arg(long, env = "GARMENTFLOW_SIM")]
    sim: PathBuf,
    /// The executive's configuration: a grasp is judged at its `lift_height` (0.4 m without it).
    #[arg(long, env = "GARMENTFLOW_EXECUTIVE")]
    executive: Option<PathBuf>,
    /// The scene: fd, cr1, cr2, cr3 or cr4.
    #[arg(long, env = "GARMENTFLOW_SCENARIO", default_value = "fd")]
    scenario: String,
    /// The scene's seed.
    #[arg(long, env = "GARMENTFLOW_SEED", default_value_t = 1)]
    seed: u64,
    /// One catalogue garment (TS, S1 ... D2; trousers, shorts, skirt) for every garment of the
    /// scene, or a comma-separated pool each garment is drawn from (`TS,trousers`: a mixed pile).
    #[arg(long, env = "GARMENTFLOW_GARMENT")]
    garment: Option<String>,
    /// Simulated milliseconds per tick.
    #[arg(long, default_value_t = 20.0)]
    sim_step_ms: f64,
}

impl Node for SimNode {
    const NAME: &'static str = "sim";
    const ABOUT: &'static str =
        "The simulated cell (MuJoCo cloth, a virtual D435i, the arm and gripper) in place of camera, robot and gripper.";
    const INPUTS: &'static [Port] = &[
        Port { name: "tick", payload: "timer", about: "advances the physics by one step of simulated time" },
        Port { name: "robot_command", payload: "Float64 6 × waypoints", about: "as the robot node's `command`" },
        Port { name: "gripper_command", payload: "Float64 [width, force]", about: "as the gripper node's `command`" },
    ];
    const OUTPUTS: &'static [Port] = &[
        Port { name: "image", payload: "UInt8 W×H×3", about: "RGB, `encoding: rgb8`, the camera's metadata" },
        Port { name: "depth", payload: "UInt16 W×H", about: "raw depth, `encoding: mono16`" },
        Port {
            name: "peg_depth",
            payload: "UInt16 W×H",
            about: "the peg camera's raw depth (`peg_camera` in the layout; none without), `mono16`",
        },
        Port { name: "robot_state", payload: "Float64 [q1 … q6]", about: "as the robot node's `state`" },
        Port { name: "gripper_state", payload: "Float64 [width]", about: "as the gripper node's `state`" },
        Port {
            name: "outcome",
            payload: "UInt8, empty",
            about: "what the physics says: `sim_time`, `held_vertices`, `on_region`, `lifted`, `grasped`, `hung`, `on_rod`, `raised`",
        },
        Port {
            name: "garment",
            payload: "Float64 V × 3",
            about: "every garment's vertices, base frame, with `triangles`, every third camera frame (the visual log)",
        },
    ];
    type Args = SimArgs;

    fn build(args: SimArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        // The grasp is judged at the executive's lift height when its file is given.
        let lift_height = match &args.executive {
            Some(path) => ExecutiveConfig::from_yaml_file(&ctx.path(path))?.lift_height,
            None => 0.4,
        };
        let settings = SimSettings {
            layout: ctx.path(&args.sim),
            scenario: args.scenario,
            seed: args.seed,
            garment: args.garment,
            period: args.sim_step_ms / 1000.0,
            lift_height,
        };
        Ok(Launch::Stage(Box::new(SimStage::open(settings)?)))
    }

    fn check(args: &SimArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        let layout_file = ctx.path(&args.sim);
        let layout = CellLayout::from_yaml_file(&layout_file)?;
        Scenario::named(&args.scenario, args.seed, args.garment.as_deref())?;
        let mut read = vec![layout_file.clone(), layout.camera_file.clone()];
        read.extend(layout.peg_camera.as_ref().map(|p| p.file.clone()));
        layout.envelope.check_joints(&layout.envelope.arm, &layout.start_joints).map_err(|refusal| {
            eyre::eyre!("{}: start_joints are outside the safety envelope: {refusal}", layout_file.display())
        })?;
        if let Some(path) = &args.executive {
            let path = ctx.path(path);
            let executive = ExecutiveConfig::from_yaml_file(&path)?;
            if executive.open_width > layout.gripper.max_width {
                eyre::bail!(
                    "{}: gripper open_width {} m is wider than the simulated gripper's stroke {} m ({})",
                    path.display(),
                    executive.open_width,
                    layout.gripper.max_width,
                    layout_file.display()
                );
            }
            if executive.envelope != layout.envelope {
                eyre::bail!(
                    "{} and {} name different safety envelopes: the cell has one",
                    path.display(),
                    layout_file.display()
                );
            }
            read.push(path);
        }
        Ok(read)
    }
}

/// What the sim node is built from.
#[derive(Debug, Clone)]
pub struct SimSettings {
    /// `config/sim.yaml`.
    pub layout: PathBuf,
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

/// The garments' mesh goes out with every third camera frame: enough to watch the cloth move,
/// a third of the frames' traffic.
const GARMENT_EVERY: u64 = 3;

/// The simulated cell as a stage.
pub struct SimStage {
    cell: SimCell,
    /// The layout's envelope: every motion is checked against it, with its arm's kinematics.
    envelope: Envelope,
    period: f64,
    lift_height: f64,
    next_frame: f64,
    frames: u64,
    noise: Rng,
    /// The table camera's picture, and the peg camera's, each with the fixed scene drawn once.
    raster: Raster,
    peg_raster: Option<Raster>,
    /// The moving triangles as the cell is now (kept to reuse the allocation), and whether they
    /// are up to date: both cameras may draw after the same step.
    moving: Vec<Triangle>,
    moving_drawn: bool,
    /// When the peg camera's next frame is due, how many it has sent, its own noise.
    next_peg_frame: f64,
    peg_frames: u64,
    peg_noise: Rng,
    /// The arm's command path, shared with the robot node.
    gate: ArmGate,
    gripper_error: Option<String>,
    /// The last outcome line logged (one line per change, in `dora logs`).
    logged: String,
    /// `GARMENTFLOW_SIM_TRACE` is set.
    trace: bool,
}

/// The simulated cell's arm, as the command path sees it.
struct SimArm<'a> {
    cell: &'a mut SimCell,
    trace: bool,
}

impl Arm for SimArm<'_> {
    fn reading(&mut self) -> Result<(Joints, Option<String>), ArmError> {
        Ok((self.cell.joints(), None))
    }

    fn execute(&mut self, m: &MotionCommand) -> Result<(), ArmError> {
        self.cell.command_arm(m.id, &m.waypoints, m.duration)?;
        if self.trace {
            eprintln!("sim trace: {}", describe_motion(m));
        }
        Ok(())
    }

    fn stop(&mut self) -> Result<(), ArmError> {
        self.cell.stop_arm();
        Ok(())
    }
}

impl SimStage {
    /// Builds and settles the scene.
    pub fn open(s: SimSettings) -> eyre::Result<Self> {
        let layout = CellLayout::from_yaml_file(&s.layout)?;
        if !(s.period.is_finite() && s.period > 0.0 && s.period <= 1.0) {
            eyre::bail!("sim period must be in (0, 1] s, got {}", s.period);
        }
        let scenario = Scenario::named(&s.scenario, s.seed, s.garment.as_deref())?;
        let cell = scenario.build(&layout)?;
        eprintln!(
            "sim: scene {} (seed {}) with {} ready at t = {:.2} s",
            s.scenario,
            s.seed,
            cell.garments().iter().map(|g| g.placed.spec.name.as_str()).collect::<Vec<_>>().join(", "),
            cell.time()
        );
        let fixed = fixed_triangles(&layout);
        Ok(Self {
            raster: Raster::new(&layout.camera, &fixed),
            peg_raster: layout.peg_camera.as_ref().map(|peg| Raster::new(&peg.camera, &fixed)),
            moving: Vec::new(),
            moving_drawn: false,
            next_frame: cell.time(),
            envelope: layout.envelope.clone(),
            period: s.period,
            lift_height: s.lift_height,
            frames: 0,
            noise: Rng::new(s.seed ^ 0xD435),
            next_peg_frame: cell.time(),
            peg_frames: 0,
            peg_noise: Rng::new(s.seed ^ 0x9E6C),
            cell,
            gate: ArmGate::default(),
            gripper_error: None,
            logged: String::new(),
            trace: std::env::var_os("GARMENTFLOW_SIM_TRACE").is_some(),
        })
    }

    /// Every garment's mesh as the physics has it now, one vertex list.
    fn garments(&self) -> GarmentMessage {
        let mut all = GarmentMessage { vertices: Vec::new(), triangles: Vec::new() };
        for (g, garment) in self.cell.garments().iter().enumerate() {
            let offset = all.vertices.len() as u32;
            all.vertices.extend(self.cell.vertices(g));
            let triangles = garment.placed.mesh.triangles.iter();
            all.triangles.extend(triangles.map(|t| t.map(|i| offset + i as u32)));
        }
        all
    }

    fn send_states(&self, out: &mut Outbox) {
        let arm = self.cell.arm_reading();
        let refused = self.gate.refused.clone();
        let state = RobotState { joints: arm.joints, busy: arm.busy, command_id: arm.command_id, fault: None, refused };
        let (m, p) = robot_state_message(&state);
        out.send("robot_state", m, p);
        let g = self.cell.gripper_reading();
        let state =
            GripperState { width: g.width, busy: g.busy, command_id: g.command_id, fault: self.gripper_error.clone() };
        let (m, p) = gripper_state_message(&state);
        out.send("gripper_state", m, p);
    }

    /// The moving triangles as the cell is now, worked out once however many cameras draw.
    fn update_moving(&mut self) {
        if !self.moving_drawn {
            self.moving.clear();
            moving_triangles(&self.cell, &mut self.moving);
            self.moving_drawn = true;
        }
    }

    /// The peg camera's depth frame (`peg_depth`), written in place as the table camera's is.
    fn send_peg_frame(&mut self, out: &mut Outbox) {
        if self.peg_raster.is_none() {
            return;
        }
        self.update_moving();
        let layout = &self.cell.layout;
        let (Some(peg), Some(raster)) = (&layout.peg_camera, &mut self.peg_raster) else { return };
        let (metric, _) = raster.draw(&self.moving);
        let stamp = (self.cell.time() * 1e9) as i64;
        let meta = depth_metadata(&peg.camera, &format!("peg{:06}", self.peg_frames), stamp);
        send_noisy_depth(out, "peg_depth", &peg.camera, &layout.noise, metric, &mut self.peg_noise, meta);
        self.peg_frames += 1;
    }

    fn send_frame(&mut self, out: &mut Outbox) {
        // What `render` does, with the noisy depth written straight into the frame it is sent in.
        self.update_moving();
        let layout = &self.cell.layout;
        let (metric, rgb) = self.raster.draw(&self.moving);
        let stamp = (self.cell.time() * 1e9) as i64;
        let name = format!("sim{:06}", self.frames);
        let meta = depth_metadata(&layout.camera, &name, stamp);
        let mut m = meta.clone();
        m.insert(ENCODING.into(), Parameter::String("rgb8".into()));
        let sent = out.send_frame::<u8, Infallible>("image", m, rgb.len(), |px| {
            px.copy_from_slice(rgb);
            Ok(())
        });
        let Ok(()) = sent;
        send_noisy_depth(out, "depth", &layout.camera, &layout.noise, metric, &mut self.noise, meta);
        self.frames += 1;
        // What the physics says happened, for logs and benchmarks (never read by the tree).
        let g = self.cell.grasp_outcome(self.lift_height);
        let hangs = self.cell.hang_outcomes();
        let hung = hangs.iter().any(|h| h.success);
        let on_rod = hangs.iter().map(|h| h.on_rod).sum::<usize>();
        let most_on_rod = hangs.iter().max_by_key(|h| h.on_rod);
        let outcome = Outcome {
            sim_time: self.cell.time(),
            held_vertices: g.held_vertices as i64,
            on_region: g.on_region,
            lifted: g.lifted,
            grasped: g.success,
            hung,
            on_rod: most_on_rod.map_or(0, |h| h.on_rod as i64),
            raised: most_on_rod.filter(|h| h.on_rod > 0).map_or(0.0, |h| h.raised),
        };
        let (m, p) = outcome_message(&outcome);
        out.send("outcome", m, p);
        if self.frames % GARMENT_EVERY == 1 {
            let (m, p) = garment_message(&self.garments(), self.cell.time());
            out.send("garment", m, p);
        }
        // Which garment, by its catalogue name: in a mixed pile the log says which was taken.
        let name = |k: usize| self.cell.garments()[k].placed.spec.name.clone();
        let line = match (g.held_vertices, hung) {
            (_, true) => {
                let on_peg: Vec<String> = (0..hangs.len()).filter(|&k| hangs[k].success).map(name).collect();
                format!("a garment hangs on the peg ({})", on_peg.join(", "))
            }
            (0, false) if on_rod > 0 => format!("nothing held; {on_rod} vertices on the rod, not resting yet"),
            (0, false) => "nothing held".to_string(),
            (n, false) => format!(
                "holding {n} vertices{}{} ({})",
                if g.on_region { " on the region" } else { " off the region" },
                if g.success { ", lifted: grasp succeeded" } else { "" },
                g.garment.map(name).unwrap_or_default()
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

/// Where the simulated operator puts a garment taken off the peg: behind the arm's base, out of
/// both cameras' view, on the (unbounded) table plane.
const PUT_AWAY: [f64; 3] = [-3.0, 0.0, 0.0];

impl Stage for SimStage {
    fn new_task(&mut self) -> eyre::Result<()> {
        // The operator takes every garment resting on the peg off it, as between tasks at a real
        // cell; the rest of the pile stays as it lies.
        let hangs = self.cell.hang_outcomes();
        for (g, h) in hangs.iter().enumerate().filter(|(_, h)| h.success) {
            let away: Vec<[f64; 3]> =
                self.cell.vertices(g).iter().map(|v| [v[0] + PUT_AWAY[0], v[1] + PUT_AWAY[1], v[2] + PUT_AWAY[2]]).collect();
            self.cell.reposition_garment(g, &away)?;
            self.moving_drawn = false;
            let name = &self.cell.garments()[g].placed.spec.name;
            eprintln!("sim: t = {:.2} s: the operator takes {name} off the peg ({} vertices on the rod)", self.cell.time(), h.on_rod);
        }
        self.logged.clear();
        Ok(())
    }

    fn on_input(&mut self, id: &str, m: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        match id {
            "robot_command" => {
                let command = read_robot_command(m, data)?;
                let mut arm = SimArm { cell: &mut self.cell, trace: self.trace };
                if let Err(e) = self.gate.command(&self.envelope, command, &mut arm) {
                    eprintln!("warning: sim robot: {e}");
                }
            }
            "gripper_command" => {
                let c = read_gripper_command(m, data)?;
                self.gripper_error = self.cell.command_gripper(c.id, c.width, c.force).err().map(|e| e.to_string());
            }
            "tick" => {
                let end = self.cell.time() + self.period;
                while self.cell.time() < end - 1e-9 {
                    self.cell.step();
                    self.moving_drawn = false;
                    if self.cell.time() >= self.next_frame {
                        self.send_frame(out);
                        self.next_frame += 1.0 / self.cell.layout.fps;
                    }
                    if let Some(fps) = self.cell.layout.peg_camera.as_ref().map(|p| p.fps) {
                        if self.cell.time() >= self.next_peg_frame {
                            self.send_peg_frame(out);
                            self.next_peg_frame += 1.0 / fps;
                        }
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

/// Sends `metric` depth on `output` with the sensor's noise, written straight into the frame's
/// buffer (no copy of the frame).
fn send_noisy_depth(
    out: &mut Outbox,
    output: &str,
    camera: &CameraModel,
    noise: &DepthNoise,
    metric: &[f64],
    rng: &mut Rng,
    meta: MetadataParameters,
) {
    let sent = out.send_frame::<u16, Infallible>(output, meta, metric.len(), |raw| {
        sensor_depth_into(camera, noise, metric, rng, raw);
        Ok(())
    });
    let Ok(()) = sent;
}
