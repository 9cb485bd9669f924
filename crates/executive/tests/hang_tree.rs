//! The hanging tree against a scripted cell: an arm that follows the commanded waypoints, a
//! gripper that closes on the garment when the fingertips are at it, a garment that can be
//! scripted to slip out during the lift, and a camera that reports where the region is.

use std::path::Path;
use std::time::Duration;

use garmentflow_executive::{
    Command, Executive, ExecutiveConfig, GripperState, HangState, MoveKind, Perception, Phase, RobotState,
};
use garmentflow_motion::Joints;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

const TICK: Duration = Duration::from_millis(50);
/// The scripted arm advances this many waypoints per tick.
const WAYPOINTS_PER_TICK: usize = 8;

fn config() -> ExecutiveConfig {
    ExecutiveConfig::from_yaml_file(
        &Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
            .join("../../config/executive.yaml"),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// The garment: a region point that follows the fingers while held.
#[derive(Clone)]
struct Garment {
    region: Point3<f64>,
    yaw: f64,
    held: bool,
    on_hook: bool,
}

struct ScriptedCell {
    joints: Joints,
    path: Vec<Joints>,
    motion_id: u64,
    width: f64,
    gripper_id: u64,
    gripper_busy: u32,
    garment: Option<Garment>,
    /// Grasps that slip out during the lift before one holds.
    slips: u32,
    /// Hangs after which the garment slides off the peg, half a second after the release.
    slides_off: u32,
    /// Where a garment that slid off lands (None: out of sight, off the table).
    lands_at: Option<Point3<f64>>,
    /// Carries during which the garment drops out of the fingers, on the way to the waypoint.
    drops: u32,
    /// The tick the garment was released on the hook.
    released_at: Option<u64>,
    /// The hang check publishes every this many ticks (0: never).
    hang_every: u64,
    /// The tick since which the hang check has said "hanging".
    hanging_since: Option<u64>,
    /// The camera publishes every this many ticks (0: never).
    camera_every: u64,
    /// The arm's pose when the current grasp closed (to tell a lift).
    grasped_at_z: f64,
    commands: Vec<Command>,
    tool_length: f64,
    hook: Isometry3<f64>,
    ticks: u64,
}

impl ScriptedCell {
    fn new(config: &ExecutiveConfig, garment: Option<Garment>, slips: u32) -> Self {
        Self {
            joints: config.home,
            path: Vec::new(),
            motion_id: 0,
            width: 0.0,
            gripper_id: 0,
            gripper_busy: 0,
            garment,
            slips,
            slides_off: 0,
            lands_at: Some(Point3::new(0.45, 0.2, 0.01)),
            drops: 0,
            released_at: None,
            hang_every: 3,
            hanging_since: None,
            camera_every: 3,
            grasped_at_z: 0.0,
            commands: Vec::new(),
            tool_length: config.envelope.tool_length,
            hook: config.hook,
            ticks: 0,
        }
    }

    fn tool(&self, exec: &Executive) -> Isometry3<f64> {
        exec.cell.model().forward(&self.joints) * Translation3::new(0.0, 0.0, self.tool_length)
    }

    /// Applies the executive's commands, advances the world one tick and feeds the inputs back.
    fn step(&mut self, exec: &mut Executive) {
        for c in exec.cell.take_commands() {
            match &c {
                Command::Motion(m) => {
                    self.motion_id = m.id;
                    self.path = m.waypoints.clone();
                }
                Command::Gripper(g) => {
                    self.gripper_id = g.id;
                    self.gripper_busy = 2;
                    if g.width > 0.0 {
                        self.width = g.width;
                        let at_hook = (self.tool(exec).translation.vector - self.hook.translation.vector).norm() < 0.02;
                        if let Some(garment) = &mut self.garment {
                            if garment.held {
                                garment.held = false;
                                garment.on_hook = at_hook;
                                self.released_at = Some(self.ticks);
                                if !at_hook {
                                    garment.region.z = 0.01; // falls back onto the table
                                }
                            }
                        }
                    } else {
                        let tip = self.tool(exec).translation.vector;
                        let caught = self.garment.as_mut().filter(|g| (g.region.coords - tip).norm() < 0.015);
                        match caught {
                            Some(g) => {
                                g.held = true;
                                self.width = 0.003;
                                self.grasped_at_z = tip.z;
                            }
                            None => self.width = 0.0,
                        }
                    }
                }
                Command::Stop => self.path.clear(),
            }
            self.commands.push(c);
        }
        let n = self.path.len().min(WAYPOINTS_PER_TICK);
        if let Some(&q) = self.path[..n].last() {
            self.joints = q;
        }
        self.path.drain(..n);
        self.gripper_busy = self.gripper_busy.saturating_sub(1);
        let tip = self.tool(exec).translation.vector;
        let moving = !self.path.is_empty();
        if let Some(g) = self.garment.as_mut().filter(|g| g.held && self.drops > 0) {
            // Past the lift, on the way up to the waypoint.
            if moving && tip.z > self.grasped_at_z + 0.45 {
                self.drops -= 1;
                g.held = false;
                g.region = Point3::new(0.45, 0.2, 0.01); // drops onto the table
                self.width = 0.0;
            }
        }
        let ticks = self.ticks;
        if let (Some(g), Some(at)) = (self.garment.as_mut(), self.released_at) {
            if g.on_hook && self.slides_off > 0 && ticks >= at + 10 {
                self.slides_off -= 1;
                g.on_hook = false;
                self.released_at = None;
                match self.lands_at {
                    Some(p) => g.region = p,
                    None => self.garment = None,
                }
            }
        }
        let slips = &mut self.slips;
        if let Some(g) = self.garment.as_mut().filter(|g| g.held) {
            if tip.z > self.grasped_at_z + 0.05 && *slips > 0 {
                *slips -= 1;
                g.held = false;
                g.region.z = 0.01; // falls back onto the table
                self.width = 0.0;
            } else {
                g.region = Point3::from(tip);
            }
        }
        self.ticks += 1;
        exec.cell.set_robot(RobotState {
            joints: self.joints,
            busy: !self.path.is_empty(),
            command_id: self.motion_id,
            fault: None,
            refused: None,
        });
        exec.cell.set_gripper(GripperState {
            width: self.width,
            busy: self.gripper_busy > 0,
            command_id: self.gripper_id,
            fault: None,
        });
        if self.hang_every > 0 && self.ticks.is_multiple_of(self.hang_every) {
            let hanging = self.garment.as_ref().is_some_and(|g| g.on_hook);
            let since = if hanging { *self.hanging_since.get_or_insert(self.ticks) } else { self.ticks };
            if !hanging {
                self.hanging_since = None;
            }
            let held = TICK * (self.ticks - since) as u32;
            // The tick time the executive will be ticked at next (`run` ticks after each step).
            let now = TICK * (self.ticks - 1) as u32;
            exec.set_hang(
                HangState { hanging, cloth_points: if hanging { 5000 } else { 20 }, table_points: 0, held },
                now,
            );
        }
        if self.camera_every > 0 && self.ticks.is_multiple_of(self.camera_every) {
            let frame_id = self.ticks.to_string();
            exec.cell.add_perception(match &self.garment {
                Some(g) if !g.on_hook => Perception::Grasp {
                    frame_id,
                    pose: Isometry3::from_parts(
                        g.region.coords.into(),
                        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), g.yaw)
                            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
                    ),
                },
                _ => Perception::NoGrasp { frame_id, reason: "empty mask".into() },
            });
        }
    }
}

struct Run {
    phase: Phase,
    failures: Vec<String>,
    attempts_seen: u64,
    ticks: u64,
}

/// Ticks until the task ends (or `limit` ticks), collecting every distinct failure reason.
fn run(exec: &mut Executive, cell: &mut ScriptedCell, limit: u64) -> Run {
    run_from(exec, cell, Duration::ZERO, limit)
}

/// [`run`] on from the caller's clock at `now`.
fn run_from(exec: &mut Executive, cell: &mut ScriptedCell, mut now: Duration, limit: u64) -> Run {
    let mut failures: Vec<String> = Vec::new();
    let mut attempts_seen = 0;
    for t in 0..limit {
        cell.step(exec);
        let phase = exec.tick(now);
        let status = exec.status();
        attempts_seen = attempts_seen.max(status.attempt);
        if let Some(f) = status.last_failure {
            let line = format!("{}: {}", f.node, f.reason);
            if failures.last() != Some(&line) {
                failures.push(line);
            }
        }
        if !matches!(phase, Phase::Running | Phase::Waiting) {
            cell.step(exec); // deliver the last commands
            return Run { phase, failures, attempts_seen, ticks: t };
        }
        now += TICK;
    }
    panic!("still running after {limit} ticks; failures {failures:?}");
}

fn garment_at(x: f64, y: f64, z: f64) -> Option<Garment> {
    Some(Garment { region: Point3::new(x, y, z), yaw: 0.3, held: false, on_hook: false })
}

/// Every motion that left the executive lies inside the envelope, waypoint by waypoint.
fn assert_all_inside(exec: &Executive, cell: &ScriptedCell) {
    let c = &exec.cell.config;
    for cmd in &cell.commands {
        if let Command::Motion(m) = cmd {
            for q in &m.waypoints {
                c.envelope
                    .check_joints(&c.model, q)
                    .unwrap_or_else(|r| panic!("motion {} left the envelope: {r}", m.id));
            }
            c.envelope.check_path(&c.model, &m.waypoints, m.duration).unwrap();
        }
    }
}

#[test]
fn the_first_grasp_slips_the_second_holds_and_the_garment_is_hung() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(0.5, 0.05, 0.01), 1);
    let r = run(&mut exec, &mut cell, 20_000);
    assert_eq!(r.phase, Phase::Succeeded, "failures: {:?}", r.failures);
    assert_eq!(r.attempts_seen, 2);
    assert_eq!(r.failures, ["GripperHolds: gripper closed on nothing (0.0 mm)"]);
    assert!(cell.garment.as_ref().unwrap().on_hook, "the garment hangs on the hook");
    assert_all_inside(&exec, &cell);

    // Between the attempts: the gripper opened and the arm went home before the second insert.
    let linear: Vec<usize> = cell
        .commands
        .iter()
        .enumerate()
        .filter(|(_, c)| matches!(c, Command::Motion(m) if m.kind == MoveKind::Linear))
        .map(|(i, _)| i)
        .collect();
    // insert, lift, back-off, insert, lift, over-hook, onto-hook, retreat, back over the rod
    assert_eq!(linear.len(), 9, "{:?}", cell.commands.len());
    let between = &cell.commands[linear[1] + 1..linear[3]];
    assert!(matches!(between[0], Command::Gripper(ref g) if g.width == config.open_width));
    let home = between.iter().any(|c| matches!(c, Command::Motion(m) if m.waypoints.last() == Some(&config.home)));
    assert!(home, "the arm retreats home between attempts");
    // The pre-grasp is 50 mm back along the approach (straight down here) from the grasp.
    let pre_grasp = cell
        .commands
        .iter()
        .find_map(|c| match c {
            Command::Motion(m) if m.kind == MoveKind::Joint => m.waypoints.last(),
            _ => None,
        })
        .unwrap();
    let tip = exec.cell.model().forward(pre_grasp) * Translation3::new(0.0, 0.0, config.envelope.tool_length);
    assert!((tip.translation.vector - Vector3::new(0.5, 0.05, 0.06)).norm() < 1e-6, "{}", tip.translation.vector);
}

/// The failures of a run that name `node`.
fn failures_of<'a>(r: &'a Run, node: &str) -> Vec<&'a String> {
    r.failures.iter().filter(|f| f.starts_with(&format!("{node}: "))).collect()
}

#[test]
fn a_garment_that_slides_off_the_peg_is_found_on_the_table_and_hung_again() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(0.45, -0.1, 0.01), 0);
    cell.slides_off = 1;
    let r = run(&mut exec, &mut cell, 40_000);
    assert_eq!(r.phase, Phase::Succeeded, "{:?}", r.failures);
    let fell = failures_of(&r, "HangCheck");
    assert_eq!(fell.len(), 1, "{:?}", r.failures);
    assert!(fell[0].contains("fell off the peg"), "{fell:?}");
    assert!(cell.garment.as_ref().unwrap().on_hook, "it hangs at the end");
    assert_eq!(cell.joints, config.home, "the arm ends at home");
    assert_all_inside(&exec, &cell);
}

#[test]
fn a_garment_that_keeps_sliding_off_ends_failed_never_succeeded() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(0.45, -0.1, 0.01), 0);
    cell.slides_off = 99;
    let r = run(&mut exec, &mut cell, 40_000);
    assert_eq!(r.phase, Phase::Failed, "{:?}", r.failures);
    assert!(r.failures.last().unwrap().starts_with("HangCheck: fell off the peg"), "{:?}", r.failures);
    assert_eq!(cell.slides_off, 99 - config.task_attempts as u32, "one hang per whole-task attempt");
    assert!(!cell.garment.as_ref().unwrap().on_hook);
}

#[test]
fn a_garment_that_slides_off_out_of_sight_ends_not_found_after_falling() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(0.45, -0.1, 0.01), 0);
    cell.slides_off = 1;
    cell.lands_at = None;
    let r = run(&mut exec, &mut cell, 40_000);
    assert_eq!(r.phase, Phase::Failed);
    assert_eq!(r.failures.last().unwrap(), "GiveUp: not found after falling", "{:?}", r.failures);
    assert_eq!(exec.status().last_failure.unwrap().reason, "not found after falling");
}

#[test]
fn without_a_hang_check_the_task_never_succeeds() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(0.45, -0.1, 0.01), 0);
    cell.hang_every = 0;
    let r = run(&mut exec, &mut cell, 40_000);
    assert_eq!(r.phase, Phase::Failed);
    assert!(failures_of(&r, "HangCheck").iter().all(|f| f.contains("no hang check has arrived")), "{:?}", r.failures);
    assert!(cell.garment.as_ref().unwrap().on_hook, "it does hang: the tree cannot tell, so it does not say so");
}

#[test]
fn a_garment_dropped_during_the_carry_stops_the_carry_and_is_grasped_again() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(0.45, -0.1, 0.01), 0);
    cell.drops = 1;
    let r = run(&mut exec, &mut cell, 40_000);
    assert_eq!(r.phase, Phase::Succeeded, "{:?}", r.failures);
    let dropped = failures_of(&r, "StillHolding");
    assert_eq!(dropped.len(), 1, "{:?}", r.failures);
    assert!(dropped[0].contains("closed on nothing"));
    assert!(cell.commands.contains(&Command::Stop), "the carry was stopped, not finished");
    assert!(cell.garment.as_ref().unwrap().on_hook);
    assert_all_inside(&exec, &cell);
}

#[test]
fn a_garment_never_grasped_is_not_tried_again_as_a_whole_task() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, None, 0);
    let r = run(&mut exec, &mut cell, 20_000);
    assert_eq!(r.phase, Phase::Failed);
    // The gripper opens at the start and once after each failed attempt: no second round.
    let openings = cell.commands.iter().filter(|c| matches!(c, Command::Gripper(_))).count();
    assert_eq!(openings, 1 + config.attempts as usize, "{:?}", r.failures);
    assert_eq!(exec.status().last_failure.unwrap().reason, "no garment grasped and lifted within the attempts");
}

#[test]
fn a_grasp_that_holds_at_once_needs_one_attempt() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(0.45, -0.1, 0.01), 0);
    let r = run(&mut exec, &mut cell, 20_000);
    assert_eq!((r.phase, r.attempts_seen), (Phase::Succeeded, 1), "{:?}", r.failures);
    assert!(r.failures.is_empty());
    assert_eq!(cell.joints, config.home, "the arm ends at home");
}

#[test]
fn no_visible_region_gives_up_cleanly_after_the_attempts() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, None, 0);
    let r = run(&mut exec, &mut cell, 20_000);
    assert_eq!(r.phase, Phase::Failed);
    assert_eq!(r.attempts_seen, 3);
    assert!(r.failures[0].starts_with("Perceive: no region visible in 10 frames"), "{:?}", r.failures);
    assert_eq!(r.failures.last().unwrap(), "GiveUp: no garment grasped and lifted within the attempts");
    assert!((cell.joints.iter().zip(&config.home)).all(|(a, b)| (a - b).abs() < 1e-9), "ends at home");
    assert_all_inside(&exec, &cell);
}

#[test]
fn an_unreachable_grasp_is_never_commanded() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(1.4, 0.0, 0.01), 0);
    let r = run(&mut exec, &mut cell, 20_000);
    assert_eq!(r.phase, Phase::Failed);
    assert!(
        r.failures[0].starts_with("PreGrasp: unreachable: no joint solution for the tool at [1.400, 0.000, 0.060]"),
        "{:?}",
        r.failures
    );
    assert_eq!(r.attempts_seen, 3);
    assert_all_inside(&exec, &cell);
}

#[test]
fn a_grasp_below_the_table_is_refused_by_the_envelope() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(0.5, 0.0, -0.04), 0);
    let r = run(&mut exec, &mut cell, 20_000);
    assert_eq!(r.phase, Phase::Failed);
    assert!(
        r.failures[0].starts_with("Insert: refused: tool at [0.500, 0.000, -0.000] m would leave the workspace"),
        "{:?}",
        r.failures
    );
    assert_all_inside(&exec, &cell);
}

#[test]
fn a_grasp_within_the_depth_noise_under_the_table_is_lifted_onto_it() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(0.45, -0.1, -0.0004), 0);
    let r = run(&mut exec, &mut cell, 20_000);
    assert_eq!((r.phase, r.attempts_seen), (Phase::Succeeded, 1), "{:?}", r.failures);
    assert_all_inside(&exec, &cell);
}

#[test]
fn a_silent_camera_times_out_each_attempt() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(0.5, 0.05, 0.01), 0);
    cell.camera_every = 0;
    let r = run(&mut exec, &mut cell, 20_000);
    assert_eq!(r.phase, Phase::Failed);
    assert_eq!(r.failures[0], "PerceptionTimeout: timed out after 10000 ms");
    let seconds = r.ticks as f64 * TICK.as_secs_f64();
    assert!((30.0..40.0).contains(&seconds), "three 10 s timeouts plus the moves, took {seconds} s");
}

#[test]
fn halting_stops_the_arm_mid_motion() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(0.5, 0.05, 0.01), 0);
    let mut now = Duration::ZERO;
    while !exec.status().active.iter().any(|a| a == "Insert") {
        cell.step(&mut exec);
        exec.tick(now);
        now += TICK;
        assert!(now < Duration::from_secs(60));
    }
    cell.step(&mut exec); // the insertion starts
    exec.halt(now);
    assert_eq!(exec.status().phase, Phase::Halted);
    assert!(exec.status().active.is_empty());
    assert_eq!(exec.cell.take_commands(), [Command::Stop]);
    assert_eq!(exec.tick(now + TICK), Phase::Halted, "a halted task stays halted");
    assert!(exec.cell.take_commands().is_empty());
}

#[test]
fn the_task_waits_for_a_healthy_cell_before_it_starts() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    assert_eq!(exec.tick(Duration::ZERO), Phase::Waiting, "no states yet");
    exec.cell.set_robot(RobotState {
        joints: config.home,
        busy: false,
        command_id: 0,
        fault: Some("no RTDE data yet".into()),
        refused: None,
    });
    exec.cell.set_gripper(GripperState { width: 0.085, busy: false, command_id: 0, fault: None });
    assert_eq!(exec.tick(TICK), Phase::Waiting, "the arm reports a fault");
    assert!(exec.cell.take_commands().is_empty());
    exec.cell.set_robot(RobotState { joints: config.home, busy: false, command_id: 0, fault: None, refused: None });
    assert_eq!(exec.tick(TICK * 2), Phase::Running);
    assert!(matches!(exec.cell.take_commands()[..], [Command::Gripper(_)]), "at home already: only the gripper opens");
}

#[test]
fn command_ids_continue_after_those_the_devices_still_hold() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    // A previous run left id 41 in the controller and 40 in the gripper firmware.
    exec.cell.set_robot(RobotState { joints: config.home, busy: false, command_id: 41, fault: None, refused: None });
    exec.cell.set_gripper(GripperState { width: 0.085, busy: false, command_id: 40, fault: None });
    exec.tick(Duration::ZERO);
    match &exec.cell.take_commands()[..] {
        [Command::Gripper(g)] => assert_eq!(g.id, 42),
        other => panic!("{other:?}"),
    }
    // The stale gripper id does not finish the new command.
    exec.tick(TICK);
    assert_eq!(exec.status().active, ["OpenToStart"]);
}

#[test]
fn a_refused_motion_fails_its_leaf_with_the_robot_s_reason() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(0.5, 0.05, 0.01), 0);
    let mut now = Duration::ZERO;
    while !exec.status().active.iter().any(|a| a == "PreGrasp") {
        cell.step(&mut exec);
        exec.tick(now);
        now += TICK;
    }
    let Some(Command::Motion(m)) = exec.cell.take_commands().into_iter().find(|c| matches!(c, Command::Motion(_)))
    else {
        panic!("no motion")
    };
    let state = RobotState {
        joints: config.home,
        busy: false,
        command_id: m.id - 1,
        fault: None,
        refused: Some((m.id, "too fast".into())),
    };
    exec.cell.set_robot(state);
    exec.tick(now);
    let failure = exec.status().last_failure.unwrap();
    assert_eq!(
        (failure.node.as_str(), failure.reason.as_str()),
        ("PreGrasp", format!("the robot refused motion {}: too fast", m.id).as_str())
    );
}

#[test]
fn halting_while_the_gripper_moves_stops_the_arm_too() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(0.5, 0.05, 0.01), 0);
    let mut now = Duration::ZERO;
    while !exec.status().active.iter().any(|a| a == "OpenToStart") {
        cell.step(&mut exec);
        exec.tick(now);
        now += TICK;
    }
    cell.step(&mut exec); // the opening command is taken
    exec.halt(now);
    assert_eq!(exec.cell.take_commands(), [Command::Stop]);
}

#[test]
fn the_carry_arrives_in_a_configuration_that_can_drive_the_line_over_the_rod() {
    // Where the simulated cell's lift ended for the folded P2 polo, the joint solution at the
    // waypoint nearest the arm has the elbow nearly straight, and the line over the rod from
    // there needs a 2.4 rad branch jump. The tree's own three steps from those joints: a plain
    // joint move is refused at the line, the line-aware one gets over the rod.
    let lifted: Joints = [2.368, -2.125, 1.620, -1.066, -1.571, 0.805];
    let dir = std::env::temp_dir().join(format!("gf-carry-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let carry = |to_waypoint: &str| {
        let xml = format!(
            r#"<root BTCPP_format="4"><BehaviorTree ID="Carry"><Sequence>
              <Translate name="OverHookPose" pose="{{hook}}" z="{{hook_clearance}}" out="{{over_hook}}"/>
              {to_waypoint}
              <MoveLinear name="OverHook" target="{{over_hook}}" speed="{{carry_speed}}"/>
            </Sequence></BehaviorTree></root>"#
        );
        let tree = dir.join("carry.xml");
        std::fs::write(&tree, xml).unwrap();
        let mut config = config();
        config.tree = tree;
        let mut exec = Executive::new(config.clone()).unwrap();
        let mut cell = ScriptedCell::new(&config, None, 0);
        cell.joints = lifted;
        let r = run(&mut exec, &mut cell, 2_000);
        assert_all_inside(&exec, &cell);
        r
    };
    let plain = carry(r#"<MoveJoint name="ToWaypoint" target="{waypoint}" speed="{joint_speed}"/>"#);
    assert_eq!(plain.phase, Phase::Failed);
    assert!(
        plain.failures.iter().any(|f| f.starts_with("OverHook: refused: the straight line needs a joint jump")),
        "{:?}",
        plain.failures
    );
    let aware = carry(
        r#"<MoveJointBeforeLine name="ToWaypoint" target="{waypoint}" line_to="{over_hook}" speed="{joint_speed}"/>"#,
    );
    assert_eq!(aware.phase, Phase::Succeeded, "{:?}", aware.failures);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Ticks (from `*now`, one step each) until `until` holds for the executive's status.
fn run_until(exec: &mut Executive, cell: &mut ScriptedCell, now: &mut Duration, until: impl Fn(&Executive) -> bool) {
    for _ in 0..20_000 {
        cell.step(exec);
        exec.tick(*now);
        *now += TICK;
        if until(exec) {
            return;
        }
    }
    panic!("never came; failures: {:?}", exec.status().last_failure);
}

fn running(leaf: &'static str) -> impl Fn(&Executive) -> bool {
    move |e: &Executive| e.status().active.iter().any(|a| a == leaf)
}

/// A fresh task on the scripted cell (a garment that holds at once), ticked until `leaf` runs;
/// returns the caller's clock then.
fn started_until(leaf: &'static str) -> (Executive, ScriptedCell, Duration) {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(0.5, 0.05, 0.01), 0);
    let mut now = Duration::ZERO;
    run_until(&mut exec, &mut cell, &mut now, running(leaf));
    (exec, cell, now)
}

#[test]
fn a_pause_mid_carry_holds_the_arm_and_the_garment_and_resume_plans_from_where_it_stopped() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let mut cell = ScriptedCell::new(&config, garment_at(0.5, 0.05, 0.01), 0);
    let mut now = Duration::ZERO;
    run_until(&mut exec, &mut cell, &mut now, running("OverHook"));
    run_until(&mut exec, &mut cell, &mut now, |_| true); // one tick into the carry line
    exec.pause(now).unwrap();
    assert_eq!(exec.status().phase, Phase::Paused);
    assert!(exec.status().active.is_empty(), "nothing runs while paused");
    cell.step(&mut exec);
    assert_eq!(cell.commands.last(), Some(&Command::Stop), "the arm's last command is a stop");
    let held_at = cell.joints;
    let sent = cell.commands.len();
    // Twenty simulated seconds held: longer than every timeout and wait of the tree.
    for _ in 0..400 {
        cell.step(&mut exec);
        assert_eq!(exec.tick(now), Phase::Paused);
        now += TICK;
    }
    assert_eq!(cell.joints, held_at, "the arm stands still");
    assert_eq!(cell.commands.len(), sent, "nothing is commanded while paused");
    assert!(cell.garment.as_ref().unwrap().held, "the gripper keeps the garment");

    exec.resume(now).unwrap();
    cell.step(&mut exec);
    exec.tick(now);
    cell.step(&mut exec);
    let Some(Command::Motion(m)) = cell.commands[sent..].iter().find(|c| matches!(c, Command::Motion(_))) else {
        panic!("no motion after the resume: {:?}", &cell.commands[sent..]);
    };
    assert_eq!(m.kind, MoveKind::Linear, "the carry line, planned again");
    let first = m.waypoints[0];
    let off = first.iter().zip(&held_at).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(off < 1e-6, "planned from the measured joints, not the stale line (off by {off} rad)");
    let r = run_from(&mut exec, &mut cell, now, 20_000);
    assert_eq!(r.phase, Phase::Succeeded, "{:?}", r.failures);
    assert!(cell.garment.as_ref().unwrap().on_hook);
    assert_all_inside(&exec, &cell);
}

#[test]
fn requests_that_do_not_fit_the_phase_are_refused_and_change_nothing() {
    let config = config();
    let mut exec = Executive::new(config.clone()).unwrap();
    let err = exec.resume(Duration::ZERO).unwrap_err();
    assert_eq!(err.to_string(), "cannot resume a task that is waiting");
    assert!(exec.pause(Duration::ZERO).is_err(), "not started yet");
    let mut cell = ScriptedCell::new(&config, garment_at(0.5, 0.05, 0.01), 0);
    let mut now = Duration::ZERO;
    run_until(&mut exec, &mut cell, &mut now, running("OpenToStart"));
    let e = exec.retry("again").unwrap_err();
    assert!(e.to_string().contains("no attempt is under way"), "outside every retry a retry would end the task: {e}");
    run_until(&mut exec, &mut cell, &mut now, running("Insert"));
    exec.pause(now).unwrap();
    let later = now + Duration::from_secs(3);
    let (frozen, status) = (exec.tree_time(later), exec.status());
    assert_eq!(exec.pause(later).unwrap_err().to_string(), "cannot pause a task that is paused");
    assert_eq!(exec.retry("again").unwrap_err().to_string(), "cannot retry a task that is paused");
    assert_eq!((exec.tree_time(later), exec.status()), (frozen, status), "the refusals changed nothing");
    assert_eq!(frozen, exec.tree_time(now), "the tree's clock stands still while paused");
    exec.halt(later);
    assert_eq!(exec.status().phase, Phase::Halted, "stop ends a paused task halted");
    assert!(exec.resume(later).is_err() && exec.retry("again").is_err());
    assert_eq!(exec.tree_time(later + TICK), frozen + TICK, "after the stop the clock runs again");
    assert_eq!(exec.tick(later + TICK), Phase::Halted, "a halted task is never ticked again");
}

#[test]
fn a_retry_is_not_lost_to_a_pause_before_it_starts() {
    let (mut exec, mut cell, now) = started_until("Lift");
    exec.retry("retry asked for by the operator").unwrap();
    assert!(exec.pause(now).is_err(), "the pause would halt the leaf the retry is to fail");
    cell.step(&mut exec);
    exec.tick(now);
    let failure = exec.status().last_failure.unwrap();
    assert_eq!((failure.node.as_str(), failure.reason.as_str()), ("Lift", "retry asked for by the operator"));
    exec.pause(now).unwrap();
}

#[test]
fn an_operator_retry_fails_the_attempt_under_way_and_the_next_one_succeeds() {
    let (mut exec, mut cell, now) = started_until("Lift");
    exec.retry("retry asked for by the operator").unwrap();
    let r = run_from(&mut exec, &mut cell, now, 20_000);
    assert_eq!(r.phase, Phase::Succeeded, "{:?}", r.failures);
    assert_eq!(r.failures[0], "Lift: retry asked for by the operator");
    assert_eq!(r.attempts_seen, 2, "the retry started attempt 2");
    assert!(cell.garment.as_ref().unwrap().on_hook);
}
