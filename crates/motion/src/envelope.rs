//! The safety envelope: every motion command is checked against it before it can reach a
//! driver, and refused with a reason when it leaves it.

use std::path::Path;

use garmentflow_types::config_file::{parse_yaml_text, read_text};
use garmentflow_types::InputError;
use nalgebra::{Isometry3, Matrix4, Vector3};
use serde::Deserialize;

use crate::ur::{Joints, UrModel};

/// Limits a commanded motion must respect (robot base frame, metres, seconds, radians).
#[derive(Debug, Clone, PartialEq)]
pub struct Envelope {
    /// The arm the envelope is for: its kinematics place the links the clearance is checked on
    /// (`arm:` in `config/safety.yaml`, the one place the arm model is named).
    pub arm: UrModel,
    /// The box the tool centre point must stay inside: min corner.
    pub workspace_min: Vector3<f64>,
    /// Max corner of the tool box.
    pub workspace_max: Vector3<f64>,
    /// Height of the table top.
    pub table_z: f64,
    /// Every joint origin and the flange stay this far above the table; only the fingertips may
    /// come closer (down to the table itself).
    pub table_clearance: f64,
    /// Flange to fingertips, along the flange's Z.
    pub tool_length: f64,
    /// Fastest allowed tool speed, m/s.
    pub max_linear_speed: f64,
    /// Fastest allowed joint speed, rad/s.
    pub max_joint_speed: f64,
    /// Joint limits, radians.
    pub joint_limits: [(f64, f64); 6],
}

/// Why a command was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    /// The tool centre point would leave the workspace box.
    OutsideWorkspace {
        /// Where the tool would be.
        tcp: Vector3<f64>,
    },
    /// A part of the arm would come closer to the table than allowed.
    TooCloseToTable {
        /// Which part: `joint 1` … `joint 6`, `flange` or `fingertips`.
        part: String,
        /// Its height.
        z: f64,
    },
    /// A joint would leave its limits.
    JointLimit {
        /// Joint index, 1-based.
        joint: usize,
        /// The commanded angle.
        angle: f64,
    },
    /// The motion would be faster than allowed.
    TooFast {
        /// What is too fast (`tool` or `joint N`).
        what: String,
        /// Its speed.
        speed: f64,
        /// The limit.
        limit: f64,
    },
    /// No joint solution reaches the pose within the limits.
    Unreachable,
    /// A straight-line motion would need a jump in the joints (a branch change or singularity).
    Discontinuous {
        /// Fraction of the line where the jump happens.
        at: f64,
        /// The joint step there, radians.
        step: f64,
    },
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::OutsideWorkspace { tcp } => {
                write!(f, "tool at [{:.3}, {:.3}, {:.3}] m would leave the workspace", tcp.x, tcp.y, tcp.z)
            }
            Refusal::TooCloseToTable { part, z } => write!(f, "{part} at z = {z:.3} m would be too close to the table"),
            Refusal::JointLimit { joint, angle } => write!(f, "joint {joint} at {angle:.3} rad is outside its limits"),
            Refusal::TooFast { what, speed, limit } => {
                write!(f, "{what} speed {speed:.3} exceeds the limit {limit:.3}")
            }
            Refusal::Unreachable => f.write_str("no joint solution reaches the pose within the limits"),
            Refusal::Discontinuous { at, step } => {
                write!(f, "the straight line needs a joint jump of {step:.3} rad at {:.0} % of its length", at * 100.0)
            }
        }
    }
}

impl std::error::Error for Refusal {}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEnvelope {
    arm: String,
    workspace: RawBox,
    table_z: f64,
    table_clearance: f64,
    tool_length: f64,
    max_linear_speed: f64,
    max_joint_speed: f64,
    joint_limits: [[f64; 2]; 6],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBox {
    min: [f64; 3],
    max: [f64; 3],
}

impl Envelope {
    /// Reads the envelope from YAML (`config/safety.yaml`); errors name the file and line.
    pub fn from_yaml_file(path: &Path) -> Result<Self, InputError> {
        Self::from_yaml_str(&read_text(path)?, path)
    }

    /// Parses envelope YAML read from `path`, with the same checks.
    pub fn from_yaml_str(text: &str, path: &Path) -> Result<Self, InputError> {
        let (raw, text): (RawEnvelope, _) = parse_yaml_text(text, path)?;
        let err = |key: &str, msg: &str| text.error(key, msg);
        let arm = match raw.arm.as_str() {
            "ur5" => UrModel::UR5,
            "ur5e" => UrModel::UR5E,
            other => return Err(err("arm", &format!("arm `{other}` is not known (ur5, ur5e)"))),
        };
        // NaN compares false, so it is refused too.
        if (0..3).any(|k| raw.workspace.min[k].partial_cmp(&raw.workspace.max[k]) != Some(std::cmp::Ordering::Less)) {
            return Err(err("workspace", "workspace min must be below max on every axis"));
        }
        for (key, v) in [
            ("table_clearance", raw.table_clearance),
            ("tool_length", raw.tool_length),
            ("max_linear_speed", raw.max_linear_speed),
            ("max_joint_speed", raw.max_joint_speed),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(err(key, &format!("{key} must be a non-negative number")));
            }
        }
        if raw.joint_limits.iter().any(|[lo, hi]| lo.partial_cmp(hi) != Some(std::cmp::Ordering::Less)) {
            return Err(err("joint_limits", "every joint limit must be [low, high] with low < high"));
        }
        Ok(Self {
            arm,
            workspace_min: Vector3::from(raw.workspace.min),
            workspace_max: Vector3::from(raw.workspace.max),
            table_z: raw.table_z,
            table_clearance: raw.table_clearance,
            tool_length: raw.tool_length,
            max_linear_speed: raw.max_linear_speed,
            max_joint_speed: raw.max_joint_speed,
            joint_limits: raw.joint_limits.map(|[lo, hi]| (lo, hi)),
        })
    }

    /// The tool centre point (fingertips) for a flange pose.
    pub fn tcp(&self, flange: &Isometry3<f64>) -> Vector3<f64> {
        flange.transform_point(&nalgebra::Point3::new(0.0, 0.0, self.tool_length)).coords
    }

    /// Checks a joint configuration: limits, workspace box and table clearance of every part.
    pub fn check_joints(&self, model: &UrModel, q: &Joints) -> Result<(), Refusal> {
        for (i, (&a, &(lo, hi))) in q.iter().zip(&self.joint_limits).enumerate() {
            if !(lo..=hi).contains(&a) {
                return Err(Refusal::JointLimit { joint: i + 1, angle: a });
            }
        }
        let frames = model.frames(q);
        let flange = frames[5];
        let tcp = self.tcp(&flange);
        if (0..3).any(|k| tcp[k] < self.workspace_min[k] || tcp[k] > self.workspace_max[k]) {
            return Err(Refusal::OutsideWorkspace { tcp });
        }
        let floor = self.table_z + self.table_clearance;
        // Frame i's origin lies on joint i + 2's axis; the last one is the flange.
        for (i, f) in frames.iter().enumerate() {
            let z = f.translation.vector.z;
            if z < floor {
                let part = if i == 5 { "flange".to_string() } else { format!("joint {}", i + 2) };
                return Err(Refusal::TooCloseToTable { part, z });
            }
        }
        if tcp.z < self.table_z {
            return Err(Refusal::TooCloseToTable { part: "fingertips".into(), z: tcp.z });
        }
        Ok(())
    }

    /// Checks the speeds of a move from `from` to `to` taking `seconds`.
    pub fn check_speed(&self, model: &UrModel, from: &Joints, to: &Joints, seconds: f64) -> Result<(), Refusal> {
        if seconds.is_nan() || seconds <= 0.0 {
            return Err(Refusal::TooFast { what: "move".into(), speed: f64::INFINITY, limit: 0.0 });
        }
        // Paths are timed to run exactly at a limit; rounding must not refuse them.
        let over = |speed: f64, limit: f64| speed > limit * (1.0 + 1e-9);
        for i in 0..6 {
            let speed = (to[i] - from[i]).abs() / seconds;
            if over(speed, self.max_joint_speed) {
                return Err(Refusal::TooFast { what: format!("joint {}", i + 1), speed, limit: self.max_joint_speed });
            }
        }
        let (a, b) = (self.tcp(&model.forward(from)), self.tcp(&model.forward(to)));
        let speed = (b - a).norm() / seconds;
        if over(speed, self.max_linear_speed) {
            return Err(Refusal::TooFast { what: "tool".into(), speed, limit: self.max_linear_speed });
        }
        Ok(())
    }
}

impl UrModel {
    /// The base-frame pose of every joint frame 1…6 (frame 6 is the flange).
    pub fn frames(&self, q: &Joints) -> [Isometry3<f64>; 6] {
        let mut m = Matrix4::identity();
        let mut out = [Isometry3::identity(); 6];
        for i in 0..6 {
            m *= self.link_transform(i, q[i]);
            out[i] = crate::ur::to_isometry(&m);
        }
        out
    }
}
