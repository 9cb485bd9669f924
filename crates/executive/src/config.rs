//! `config/executive.yaml`: the tree to run, the configured poses, speeds, attempts and checks.
//! Every value reaches the tree as a blackboard entry, so the tree file refers to them by name.

use std::path::{Path, PathBuf};

use garmentflow_motion::ur::pose_from_ur;
use garmentflow_motion::{Envelope, Joints, UrModel};
use garmentflow_types::config_file::{parse_yaml_text, read_text};
use garmentflow_types::InputError;
use nalgebra::Isometry3;
use serde::Deserialize;

/// The executive's settings, with the files it names already loaded.
#[derive(Debug, Clone)]
pub struct ExecutiveConfig {
    /// The behaviour tree file.
    pub tree: PathBuf,
    /// The arm (the envelope's `arm`: `config/safety.yaml` names it once for the whole cell).
    pub model: UrModel,
    /// The safety envelope (from the `safety` file).
    pub envelope: Envelope,
    /// Tree ticks per second.
    pub tick_hz: f64,
    /// Attempts at perceive … lift-check before giving up.
    pub attempts: i64,
    /// Whole-task attempts: after a garment falls off the peg or out of the fingers, the task
    /// starts again from perceiving the table, at most this many times in all.
    pub task_attempts: i64,
    /// Wait after the arm is home before the hang check, milliseconds.
    pub hang_settle_ms: u64,
    /// The hang check must have seen the garment hanging this long without a break, milliseconds.
    pub hang_held_ms: u64,
    /// A hang-check reading older than this is none, milliseconds.
    pub hang_max_age_ms: u64,
    /// Joint configuration to start from, retreat to between attempts, and end at.
    pub home: Joints,
    /// Pose passed on the way to the hook (fingertips, base frame).
    pub waypoint: Isometry3<f64>,
    /// Where the garment is hung: the hook centre (fingertips, base frame).
    pub hook: Isometry3<f64>,
    /// How far above the hook the garment is carried across the peg before it is lowered onto
    /// the hook, metres (the retreat goes back up there).
    pub hook_clearance: f64,
    /// Metres back along the approach for the pre-grasp.
    pub pre_grasp_offset: f64,
    /// Metres past the perceived point the fingertips go along the approach, so that the pads
    /// straddle the fold (the insertion stops at the table top).
    pub insert_depth: f64,
    /// Metres the grasped garment is lifted.
    pub lift_height: f64,
    /// Joint speed of free moves, rad/s.
    pub joint_speed: f64,
    /// Tool speed of the insertion, m/s.
    pub insert_speed: f64,
    /// Tool speed of lifting and hanging, m/s.
    pub carry_speed: f64,
    /// Gripper opening, metres.
    pub open_width: f64,
    /// Grip force, newtons.
    pub grip_force: f64,
    /// A closed gripper narrower than this holds nothing, metres.
    pub held_min_width: f64,
    /// During the carry, fingers closer than this have let the garment go, metres.
    pub carry_min_width: f64,
    /// After the lift, a region found within this distance of the grasp point means it slipped.
    pub slip_radius: f64,
    /// Consecutive frames without a region before perception gives up.
    pub max_misses: i64,
    /// Longest wait for a grasp pose, milliseconds.
    pub perception_timeout_ms: u64,
    /// Longest a motion may take, milliseconds.
    pub motion_timeout_ms: u64,
    /// A motion has arrived when every joint is within this of its target, radians.
    pub joint_tolerance: f64,
    /// Sampling of straight lines, metres.
    pub line_step: f64,
    /// Largest joint step between line samples before the line counts as discontinuous, radians.
    pub max_joint_jump: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    tree: PathBuf,
    safety: PathBuf,
    tick_hz: f64,
    attempts: i64,
    task_attempts: i64,
    home_joints: [f64; 6],
    waypoint: [f64; 6],
    hook: [f64; 6],
    hook_clearance: f64,
    pre_grasp_offset: f64,
    insert_depth: f64,
    lift_height: f64,
    speeds: RawSpeeds,
    gripper: RawGripper,
    lift_check: RawLiftCheck,
    timeouts: RawTimeouts,
    motion: RawMotion,
    perception: RawPerception,
    hang_check: RawHangCheck,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHangCheck {
    settle_ms: u64,
    held_ms: u64,
    max_age_ms: u64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpeeds {
    joint: f64,
    insert: f64,
    carry: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGripper {
    open_width: f64,
    force: f64,
    held_min_width: f64,
    carry_min_width: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLiftCheck {
    slip_radius: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTimeouts {
    perception_ms: u64,
    motion_ms: u64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMotion {
    joint_tolerance: f64,
    line_step: f64,
    max_joint_jump: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPerception {
    max_misses: i64,
}

impl ExecutiveConfig {
    /// Reads the file; `tree` and `safety` are relative to the file's folder.
    pub fn from_yaml_file(path: &Path) -> Result<Self, InputError> {
        Self::from_yaml_str(&read_text(path)?, path)
    }

    /// Parses executive YAML read from `path` (the files it names are relative to `path`'s folder).
    pub fn from_yaml_str(text: &str, path: &Path) -> Result<Self, InputError> {
        let (raw, text): (Raw, _) = parse_yaml_text(text, path)?;
        let err = |key: &str, msg: String| text.error(key, msg);
        let positive = [
            ("tick_hz", raw.tick_hz),
            ("joint", raw.speeds.joint),
            ("insert", raw.speeds.insert),
            ("carry", raw.speeds.carry),
            ("open_width", raw.gripper.open_width),
            ("force", raw.gripper.force),
            ("slip_radius", raw.lift_check.slip_radius),
            ("lift_height", raw.lift_height),
            ("joint_tolerance", raw.motion.joint_tolerance),
            ("line_step", raw.motion.line_step),
            ("max_joint_jump", raw.motion.max_joint_jump),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(err(key, format!("{key} must be a positive number, not {v}")));
            }
        }
        for (key, v) in [
            ("pre_grasp_offset", raw.pre_grasp_offset),
            ("insert_depth", raw.insert_depth),
            ("held_min_width", raw.gripper.held_min_width),
            ("carry_min_width", raw.gripper.carry_min_width),
            ("hook_clearance", raw.hook_clearance),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(err(key, format!("{key} must be a non-negative number, not {v}")));
            }
        }
        if raw.attempts < 1 {
            return Err(err("attempts", format!("attempts must be at least 1, not {}", raw.attempts)));
        }
        if raw.task_attempts < 1 {
            return Err(err("task_attempts", format!("task_attempts must be at least 1, not {}", raw.task_attempts)));
        }
        if raw.hang_check.max_age_ms == 0 {
            return Err(err("max_age_ms", "max_age_ms must be at least 1: every reading would be too old".into()));
        }
        if raw.perception.max_misses < 1 {
            return Err(err("max_misses", "max_misses must be at least 1".into()));
        }
        let finite = |key: &str, v: &[f64]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(err(key, format!("{key} must be finite numbers")))
            }
        };
        finite("home_joints", &raw.home_joints)?;
        finite("waypoint", &raw.waypoint)?;
        finite("hook", &raw.hook)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let envelope = Envelope::from_yaml_file(&dir.join(&raw.safety))?;
        for (key, speed, limit) in [
            ("joint", raw.speeds.joint, envelope.max_joint_speed),
            ("insert", raw.speeds.insert, envelope.max_linear_speed),
            ("carry", raw.speeds.carry, envelope.max_linear_speed),
        ] {
            if speed > limit {
                return Err(err(key, format!("speeds.{key} {speed} exceeds the safety envelope's {limit}")));
            }
        }
        let tree = dir.join(&raw.tree);
        if !tree.is_file() {
            return Err(err("tree", format!("tree file {} does not exist", tree.display())));
        }
        Ok(Self {
            tree,
            model: envelope.arm,
            envelope,
            tick_hz: raw.tick_hz,
            attempts: raw.attempts,
            task_attempts: raw.task_attempts,
            hang_settle_ms: raw.hang_check.settle_ms,
            hang_held_ms: raw.hang_check.held_ms,
            hang_max_age_ms: raw.hang_check.max_age_ms,
            home: raw.home_joints,
            waypoint: pose_from_ur(&raw.waypoint),
            hook: pose_from_ur(&raw.hook),
            hook_clearance: raw.hook_clearance,
            pre_grasp_offset: raw.pre_grasp_offset,
            insert_depth: raw.insert_depth,
            lift_height: raw.lift_height,
            joint_speed: raw.speeds.joint,
            insert_speed: raw.speeds.insert,
            carry_speed: raw.speeds.carry,
            open_width: raw.gripper.open_width,
            grip_force: raw.gripper.force,
            held_min_width: raw.gripper.held_min_width,
            carry_min_width: raw.gripper.carry_min_width,
            slip_radius: raw.lift_check.slip_radius,
            max_misses: raw.perception.max_misses,
            perception_timeout_ms: raw.timeouts.perception_ms,
            motion_timeout_ms: raw.timeouts.motion_ms,
            joint_tolerance: raw.motion.joint_tolerance,
            line_step: raw.motion.line_step,
            max_joint_jump: raw.motion.max_joint_jump,
        })
    }
}
