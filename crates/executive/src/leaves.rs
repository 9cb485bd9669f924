//! The leaves of the garment-hanging tree, small and reusable: perception waits, pose arithmetic,
//! arm and gripper moves, and the checks after a lift. Each reads its settings through ports, so
//! the tree file (and through it `config/executive.yaml`) decides every number.

use std::time::Duration;

use garmentflow_behaviors::{Ctx, Leaf, LeafKind, PortSpec, Registry, Status};
use garmentflow_motion::ur::joint_cost;
use garmentflow_motion::{joint_interpolation, path_duration, stop_at_floor, straight_line, Joints};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::cell::{Cell, MoveKind, Perception, Target};

/// Joint moves are sampled this finely for the envelope check, radians.
const JOINT_SAMPLE: f64 = 0.05;

/// All leaves of the executive, by XML ID.
pub fn registry() -> Registry<Cell> {
    let mut r = Registry::new();
    let pose_in = |name, what| PortSpec::input::<Target>(name, what);
    r.register(
        "WaitForGrasp",
        LeafKind::Action,
        vec![
            PortSpec::output::<Target>("grasp", "the grasp pose of the first fresh frame"),
            PortSpec::input::<i64>("max_misses", "frames without a region before failing").with_default("{max_misses}"),
        ],
        || WaitForGrasp { start: 0, misses: 0 },
    );
    r.register(
        "ApproachPose",
        LeafKind::Action,
        vec![
            pose_in("pose", "the pose to approach"),
            PortSpec::input::<f64>("distance", "metres back along the pose's Z"),
            PortSpec::output::<Target>("approach", "the pose moved back"),
        ],
        || ApproachPose,
    );
    r.register(
        "InsertionPose",
        LeafKind::Action,
        vec![
            pose_in("pose", "the perceived grasp pose"),
            PortSpec::input::<f64>("depth", "metres on along the pose's Z").with_default("{insert_depth}"),
            PortSpec::output::<Target>("out", "where the insertion ends: never under the table top"),
        ],
        || InsertionPose,
    );
    r.register(
        "SymmetricGrasp",
        LeafKind::Action,
        vec![
            pose_in("pose", "a grasp pose"),
            PortSpec::output::<Target>("out", "the pose or its half-turn about Z, whichever the arm reaches nearer"),
        ],
        || SymmetricGrasp,
    );
    r.register(
        "Translate",
        LeafKind::Action,
        vec![
            pose_in("pose", "the pose to move"),
            PortSpec::input::<f64>("x", "metres along the base X").with_default("0"),
            PortSpec::input::<f64>("y", "metres along the base Y").with_default("0"),
            PortSpec::input::<f64>("z", "metres along the base Z").with_default("0"),
            PortSpec::input::<bool>("point_down", "also turn the tool to point straight down, keeping its heading")
                .with_default("false"),
            PortSpec::output::<Target>("out", "the moved pose"),
        ],
        || Translate,
    );
    let timeout =
        || PortSpec::input::<u64>("timeout_ms", "longest the move may take").with_default("{motion_timeout_ms}");
    r.register(
        "MoveToJoints",
        LeafKind::Action,
        vec![
            PortSpec::input::<Vec<f64>>("joints", "six joint angles, radians"),
            PortSpec::input::<f64>("speed", "joint speed, rad/s"),
            timeout(),
        ],
        || Motion::new(Goal::Joints),
    );
    r.register(
        "MoveJoint",
        LeafKind::Action,
        vec![pose_in("target", "tool pose to reach"), PortSpec::input::<f64>("speed", "joint speed, rad/s"), timeout()],
        || Motion::new(Goal::JointToPose),
    );
    r.register(
        "MoveJointBeforeLine",
        LeafKind::Action,
        vec![
            pose_in("target", "tool pose to reach"),
            pose_in(
                "line_to",
                "the pose a straight line goes to next: reach the target in a configuration it can start from",
            ),
            PortSpec::input::<f64>("speed", "joint speed, rad/s"),
            timeout(),
        ],
        || Motion::new(Goal::JointBeforeLine),
    );
    r.register(
        "MoveLinear",
        LeafKind::Action,
        vec![pose_in("target", "tool pose to reach"), PortSpec::input::<f64>("speed", "tool speed, m/s"), timeout()],
        || Motion::new(Goal::Line),
    );
    r.register(
        "OpenGripper",
        LeafKind::Action,
        vec![
            PortSpec::input::<f64>("width", "opening, metres").with_default("{open_width}"),
            PortSpec::input::<f64>("force", "force limit, newtons").with_default("{grip_force}"),
            timeout(),
        ],
        || Gripper { close: false, id: 0, deadline: Duration::ZERO },
    );
    r.register(
        "CloseGripper",
        LeafKind::Action,
        vec![PortSpec::input::<f64>("force", "force limit, newtons").with_default("{grip_force}"), timeout()],
        || Gripper { close: true, id: 0, deadline: Duration::ZERO },
    );
    r.register(
        "IsHolding",
        LeafKind::Condition,
        vec![
            PortSpec::input::<f64>("min_width", "narrower than this holds nothing, m").with_default("{held_min_width}")
        ],
        || IsHolding,
    );
    r.register(
        "RegionLeft",
        LeafKind::Action,
        vec![
            pose_in("grasp", "where the region was grasped"),
            PortSpec::input::<f64>("radius", "a region this close to it has slipped back, m")
                .with_default("{slip_radius}"),
        ],
        || RegionLeft { start: 0 },
    );
    r.register(
        "CurrentPose",
        LeafKind::Action,
        vec![PortSpec::output::<Target>("pose", "the tool pose from the measured joints")],
        || CurrentPose,
    );
    r.register(
        "IsHanging",
        LeafKind::Condition,
        vec![
            PortSpec::input::<u64>("held_ms", "the check must have said hanging this long without a break")
                .with_default("{hang_held_ms}"),
            PortSpec::input::<u64>("max_age_ms", "an older reading is none").with_default("{hang_max_age_ms}"),
        ],
        || IsHanging,
    );
    r.register(
        "GiveUp",
        LeafKind::Action,
        vec![
            PortSpec::input::<String>("reason", "said in the status"),
            PortSpec::input::<bool>("end_task", "also end the whole task, whatever retries enclose this")
                .with_default("false"),
        ],
        || GiveUp,
    );
    r
}

/// Fails the node with a port error.
macro_rules! input {
    ($ctx:expr, $t:ty, $name:literal) => {
        match $ctx.input::<$t>($name) {
            Ok(v) => v,
            Err(e) => return $ctx.fail(e),
        }
    };
}

/// How far under the table top a perceived grasp may lie and still count as on it, metres: a few
/// times the D435i's depth noise at the table (about 1 mm at 0.65 m).
const TABLE_NOISE: f64 = 0.005;

/// How far above the table top the fingertips stop when a pose is put on the table, metres: a
/// tenth of a millimetre keeps the kinematics' rounding off it.
const ON_TABLE: f64 = 1e-4;

/// Waits for a perception result newer than its start; succeeds with a grasp, fails after
/// `max_misses` consecutive frames without one.
struct WaitForGrasp {
    start: u64,
    misses: i64,
}

impl Leaf<Cell> for WaitForGrasp {
    fn tick(&mut self, ctx: &mut Ctx<'_, Cell>) -> Status {
        let max_misses = input!(ctx, i64, "max_misses");
        let (latest, count) = ctx.world.perception();
        if ctx.is_starting() {
            self.start = count;
            self.misses = 0;
            return Status::Running;
        }
        if count == self.start {
            return Status::Running;
        }
        self.start = count;
        match latest.cloned() {
            Some(Perception::Grasp { mut pose, .. }) => {
                // Depth noise puts a point on cloth lying flat a fraction of a millimetre under
                // the table top, which the envelope refuses; lift such a point onto the table.
                // Deeper is a calibration fault, left for the envelope to refuse.
                let table_z = ctx.world.config.envelope.table_z;
                let z = &mut pose.translation.vector.z;
                if *z < table_z + ON_TABLE && *z >= table_z - TABLE_NOISE {
                    *z = table_z + ON_TABLE;
                }
                match ctx.output("grasp", Target(pose)) {
                    Ok(()) => Status::Success,
                    Err(e) => ctx.fail(e),
                }
            }
            Some(Perception::NoGrasp { frame_id, reason }) => {
                self.misses += 1;
                if self.misses >= max_misses {
                    ctx.fail(format!("no region visible in {} frames (frame {frame_id}: {reason})", self.misses))
                } else {
                    Status::Running
                }
            }
            None => Status::Running,
        }
    }
}

/// `approach` = `pose` moved `distance` back along its own Z (the pre-grasp).
struct ApproachPose;
impl Leaf<Cell> for ApproachPose {
    fn tick(&mut self, ctx: &mut Ctx<'_, Cell>) -> Status {
        let Target(pose) = input!(ctx, Target, "pose");
        let d = input!(ctx, f64, "distance");
        ctx.output("approach", Target(pose * Translation3::new(0.0, 0.0, -d)))
            .map_or_else(|e| ctx.fail(e), |_| Status::Success)
    }
}

/// `out` = `pose` moved `depth` on along its own Z, past the cloth's surface so that the pads
/// straddle the fold, but stopping on its approach line just above the table top.
struct InsertionPose;
impl Leaf<Cell> for InsertionPose {
    fn tick(&mut self, ctx: &mut Ctx<'_, Cell>) -> Status {
        let Target(pose) = input!(ctx, Target, "pose");
        let depth = input!(ctx, f64, "depth");
        let floor = ctx.world.config.envelope.table_z + ON_TABLE;
        let end = stop_at_floor(&pose, &(pose * Translation3::new(0.0, 0.0, depth)), floor);
        ctx.output("out", Target(end)).map_or_else(|e| ctx.fail(e), |_| Status::Success)
    }
}

/// A parallel gripper grasps the same with its fingers swapped: of `pose` and `pose` turned half
/// a turn about its approach axis, keep the one the arm reaches with the smaller joint motion.
struct SymmetricGrasp;
impl Leaf<Cell> for SymmetricGrasp {
    fn tick(&mut self, ctx: &mut Ctx<'_, Cell>) -> Status {
        let Target(pose) = input!(ctx, Target, "pose");
        let Some(start) = ctx.world.robot().map(|r| r.joints) else {
            return ctx.fail("no robot state yet");
        };
        let turned = pose * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
        let cost = |p: &Isometry3<f64>| {
            joint_path_to(ctx.world, p, &start, None).map(|path| joint_cost(path.last().unwrap_or(&start), &start))
        };
        let chosen = match (cost(&pose), cost(&turned)) {
            (Ok(a), Ok(b)) if b < a => turned,
            (Err(_), Ok(_)) => turned,
            _ => pose, // the later moves report why it cannot be reached
        };
        ctx.output("out", Target(chosen)).map_or_else(|e| ctx.fail(e), |_| Status::Success)
    }
}

/// `out` = `pose` shifted by `(x, y, z)` in the base frame.
struct Translate;
impl Leaf<Cell> for Translate {
    fn tick(&mut self, ctx: &mut Ctx<'_, Cell>) -> Status {
        let Target(mut pose) = input!(ctx, Target, "pose");
        let shift = Vector3::new(input!(ctx, f64, "x"), input!(ctx, f64, "y"), input!(ctx, f64, "z"));
        pose.translation.vector += shift;
        if input!(ctx, bool, "point_down") {
            pose.rotation = pointing_down(&pose.rotation);
        }
        ctx.output("out", Target(pose)).map_or_else(|e| ctx.fail(e), |_| Status::Success)
    }
}

/// The tool orientation pointing straight down (Z = −Z of the base) whose closing axis X keeps
/// the heading of `r`'s X in the table plane (or of its Y when X is vertical).
fn pointing_down(r: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    let (x, y) = (r * Vector3::x(), r * Vector3::y());
    let heading =
        if x.xy().norm() > 1e-6 { x.xy() } else { y.xy().yx().component_mul(&nalgebra::Vector2::new(1.0, -1.0)) };
    let yaw = heading.y.atan2(heading.x);
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
}

/// Where a motion leaf goes.
#[derive(Clone, Copy)]
enum Goal {
    /// `joints`, in joint space.
    Joints,
    /// `target`, in joint space, through the IK solution nearest the current joints.
    JointToPose,
    /// `target`, in joint space, through the nearest IK solution from which a straight line to
    /// `line_to` needs no branch change (an arm that arrives with its elbow nearly straight
    /// cannot carry on along a line that straightens it further).
    JointBeforeLine,
    /// `target`, along a straight tool line.
    Line,
}

/// The joint-space path to the IK solution nearest `start` whose whole interpolated path stays
/// inside the envelope; the error names why the nearest solution cannot be used.
fn joint_path_to(
    cell: &Cell,
    tool: &Isometry3<f64>,
    start: &Joints,
    line_to: Option<&Isometry3<f64>>,
) -> Result<Vec<Joints>, String> {
    let c = &cell.config;
    let (model, envelope) = (&c.model, &c.envelope);
    let solutions = model.ranked(&cell.flange_for(tool), start, &envelope.joint_limits);
    let mut first_refusal = None;
    let mut without_line = None;
    for q in solutions {
        let path = joint_interpolation(start, &q, JOINT_SAMPLE);
        match path.iter().try_for_each(|w| envelope.check_joints(model, w)) {
            Ok(()) => {
                let line_fits = line_to.is_none_or(|goal| {
                    straight_line(model, envelope, &q, &cell.flange_for(goal), c.line_step, c.max_joint_jump).is_ok()
                });
                if line_fits {
                    return Ok(path);
                }
                without_line.get_or_insert(path);
            }
            Err(r) => {
                first_refusal.get_or_insert(r);
            }
        }
    }
    // No configuration starts the line: the nearest one, and the line's own check says why.
    if let Some(path) = without_line {
        return Ok(path);
    }
    let t = tool.translation.vector;
    Err(match first_refusal {
        Some(r) => format!("refused: {r}"),
        None => format!("unreachable: no joint solution for the tool at [{:.3}, {:.3}, {:.3}]", t.x, t.y, t.z),
    })
}

/// An arm motion: plans and queues it on start, then runs until the driver reports it done.
struct Motion {
    goal: Goal,
    id: u64,
    end: Joints,
    deadline: Duration,
}

impl Motion {
    fn new(goal: Goal) -> Self {
        Self { goal, id: 0, end: [0.0; 6], deadline: Duration::ZERO }
    }

    /// The path and its duration, or why there is none.
    fn plan(&self, ctx: &Ctx<'_, Cell>, start: &Joints) -> Result<(MoveKind, Vec<Joints>, f64), String> {
        let cell = &*ctx.world;
        let (model, envelope) = (&cell.config.model, &cell.config.envelope);
        let speed = ctx.input::<f64>("speed").map_err(|e| e.to_string())?;
        if !(speed.is_finite() && speed > 0.0) {
            return Err(format!("speed {speed} is not positive"));
        }
        let joint_goal = |q: Joints| {
            let path = joint_interpolation(start, &q, JOINT_SAMPLE);
            let duration = path_duration(model, envelope, &path, speed, envelope.max_linear_speed);
            (MoveKind::Joint, path, duration)
        };
        match self.goal {
            Goal::Joints => {
                let v = ctx.input::<Vec<f64>>("joints").map_err(|e| e.to_string())?;
                let q: Joints =
                    v.try_into().map_err(|v: Vec<f64>| format!("joints: 6 angles needed, {} given", v.len()))?;
                Ok(joint_goal(q))
            }
            Goal::JointToPose | Goal::JointBeforeLine => {
                let Target(tool) = ctx.input::<Target>("target").map_err(|e| e.to_string())?;
                let line_to = match self.goal {
                    Goal::JointBeforeLine => Some(ctx.input::<Target>("line_to").map_err(|e| e.to_string())?.0),
                    _ => None,
                };
                let path = joint_path_to(cell, &tool, start, line_to.as_ref())?;
                let duration = path_duration(model, envelope, &path, speed, envelope.max_linear_speed);
                Ok((MoveKind::Joint, path, duration))
            }
            Goal::Line => {
                let Target(tool) = ctx.input::<Target>("target").map_err(|e| e.to_string())?;
                let flange = cell.flange_for(&tool);
                let c = &cell.config;
                let path = straight_line(model, envelope, start, &flange, c.line_step, c.max_joint_jump)
                    .map_err(|r| format!("refused: {r}"))?;
                let duration = path_duration(model, envelope, &path, envelope.max_joint_speed, speed);
                Ok((MoveKind::Linear, path, duration))
            }
        }
    }
}

impl Leaf<Cell> for Motion {
    fn tick(&mut self, ctx: &mut Ctx<'_, Cell>) -> Status {
        if ctx.is_starting() {
            let timeout = input!(ctx, u64, "timeout_ms");
            let Some(start) = ctx.world.robot().map(|r| r.joints) else {
                return ctx.fail("no robot state yet");
            };
            let (kind, path, duration) = match self.plan(ctx, &start) {
                Ok(p) => p,
                Err(e) => return ctx.fail(e),
            };
            self.end = *path.last().unwrap_or(&start);
            if garmentflow_motion::ur::max_step(&start, &self.end) <= ctx.world.config.joint_tolerance {
                return Status::Success; // already there: nothing to command
            }
            match ctx.world.send_motion(kind, path, duration) {
                Ok(id) => self.id = id,
                Err(e) => return ctx.fail(e),
            }
            self.deadline = ctx.now + Duration::from_millis(timeout);
            return Status::Running;
        }
        // A motion under way whose arm reports a fault is stopped as well: a protective stop has
        // halted it already, but a frozen or dropped stream (reported as a fault by the robot
        // node) leaves an arm that may still move with no one watching it; a stop is always safe.
        let Some(robot) = ctx.world.robot().cloned() else {
            return ctx.fail("robot state lost");
        };
        if let Some(fault) = robot.fault {
            ctx.world.stop_arm();
            return ctx.fail(format!("robot fault: {fault}"));
        }
        if let Some((id, reason)) = robot.refused.filter(|(id, _)| *id == self.id) {
            return ctx.fail(format!("the robot refused motion {id}: {reason}"));
        }
        if robot.command_id >= self.id && !robot.busy {
            let off = garmentflow_motion::ur::max_step(&robot.joints, &self.end);
            return if off <= ctx.world.config.joint_tolerance {
                Status::Success
            } else {
                ctx.fail(format!("motion {} stopped {off:.3} rad short of its target", self.id))
            };
        }
        if ctx.now >= self.deadline {
            ctx.world.stop_arm();
            return ctx.fail(format!("motion {} timed out", self.id));
        }
        Status::Running
    }

    fn halt(&mut self, ctx: &mut Ctx<'_, Cell>) {
        ctx.world.stop_arm();
    }
}

/// Opens to `width` or closes (width 0: the fingers stall on the garment).
struct Gripper {
    close: bool,
    id: u64,
    deadline: Duration,
}

impl Leaf<Cell> for Gripper {
    fn tick(&mut self, ctx: &mut Ctx<'_, Cell>) -> Status {
        if ctx.is_starting() {
            let width = if self.close { 0.0 } else { input!(ctx, f64, "width") };
            let force = input!(ctx, f64, "force");
            let timeout = input!(ctx, u64, "timeout_ms");
            match ctx.world.send_gripper(width, force) {
                Ok(id) => self.id = id,
                Err(e) => return ctx.fail(e),
            }
            self.deadline = ctx.now + Duration::from_millis(timeout);
            return Status::Running;
        }
        match ctx.world.gripper().cloned() {
            Some(g) if g.fault.is_some() => ctx.fail(format!("gripper fault: {}", g.fault.unwrap_or_default())),
            Some(g) if g.command_id >= self.id && !g.busy => Status::Success,
            _ if ctx.now >= self.deadline => ctx.fail(format!("gripper command {} timed out", self.id)),
            _ => Status::Running,
        }
    }
}

/// The fingers stopped apart: something is between them.
struct IsHolding;
impl Leaf<Cell> for IsHolding {
    fn tick(&mut self, ctx: &mut Ctx<'_, Cell>) -> Status {
        let min = input!(ctx, f64, "min_width");
        match ctx.world.gripper().map(|g| g.width) {
            Some(w) if w >= min => Status::Success,
            Some(w) => ctx.fail(format!("gripper closed on nothing ({:.1} mm)", w * 1e3)),
            None => ctx.fail("no gripper state"),
        }
    }
}

/// A fresh look after the lift: the region must no longer lie where it was grasped.
struct RegionLeft {
    start: u64,
}

impl Leaf<Cell> for RegionLeft {
    fn tick(&mut self, ctx: &mut Ctx<'_, Cell>) -> Status {
        let Target(grasp) = input!(ctx, Target, "grasp");
        let radius = input!(ctx, f64, "radius");
        let (latest, count) = ctx.world.perception();
        if ctx.is_starting() {
            self.start = count;
            return Status::Running;
        }
        if count == self.start {
            return Status::Running;
        }
        match latest {
            Some(Perception::Grasp { pose, .. }) => {
                let d = (pose.translation.vector - grasp.translation.vector).norm();
                if d < radius {
                    let t = pose.translation.vector;
                    ctx.fail(format!("slipped: the region is still at [{:.3}, {:.3}, {:.3}]", t.x, t.y, t.z))
                } else {
                    Status::Success
                }
            }
            _ => Status::Success,
        }
    }
}

/// `pose` = where the fingertips are now, from the measured joints.
struct CurrentPose;
impl Leaf<Cell> for CurrentPose {
    fn tick(&mut self, ctx: &mut Ctx<'_, Cell>) -> Status {
        let Some(q) = ctx.world.robot().map(|r| r.joints) else {
            return ctx.fail("no robot state yet");
        };
        let cell = &*ctx.world;
        let tool = cell.model().forward(&q) * Translation3::new(0.0, 0.0, cell.config.envelope.tool_length);
        ctx.output("pose", Target(tool)).map_or_else(|e| ctx.fail(e), |_| Status::Success)
    }
}

/// Fails with `reason`: the clean end of a branch. With `end_task`, the task ends there (a
/// garment never grasped is not retried as a whole task; one that fell is).
struct GiveUp;
impl Leaf<Cell> for GiveUp {
    fn tick(&mut self, ctx: &mut Ctx<'_, Cell>) -> Status {
        let reason = input!(ctx, String, "reason");
        if input!(ctx, bool, "end_task") {
            ctx.world.end_task(reason.clone());
        }
        ctx.fail(reason)
    }
}

/// The hang check's latest reading: cloth has hung on the peg for `held_ms` without a break,
/// and the reading is fresh.
struct IsHanging;
impl Leaf<Cell> for IsHanging {
    fn tick(&mut self, ctx: &mut Ctx<'_, Cell>) -> Status {
        let held = Duration::from_millis(input!(ctx, u64, "held_ms"));
        let max_age = Duration::from_millis(input!(ctx, u64, "max_age_ms"));
        let Some((state, at)) = ctx.world.hang() else {
            return ctx.fail("no hang check has arrived");
        };
        let age = ctx.now.saturating_sub(at);
        if age > max_age {
            return ctx.fail(format!("the last hang check is {} ms old", age.as_millis()));
        }
        if !state.hanging {
            // "Fell off" also when it is caught on the rod but lies mostly on the table: the
            // counts say which.
            return ctx.fail(format!(
                "fell off the peg ({} cloth points around the rod, {} on the table around it)",
                state.cloth_points, state.table_points
            ));
        }
        if state.held < held {
            return ctx.fail(format!("on the peg for only {} ms", state.held.as_millis()));
        }
        Status::Success
    }
}
