//! The last check before a motion reaches an arm, real or simulated: the robot node and the
//! simulated cell both pass every motion through [`check_motion`], so that what the simulated
//! cell accepts is what the hardware would.

use nalgebra::Isometry3;

use crate::envelope::{Envelope, Refusal};
use crate::path::joint_interpolation;
use crate::ur::{max_step, Joints, UrModel};

/// Joint waypoints are checked at least this finely, radians.
pub const CHECK_STEP: f64 = 0.05;

/// The farthest a motion may start from the measured joints, radians (largest joint).
pub const START_TOLERANCE: f64 = 0.05;

/// A motion as an arm receives it: joint waypoints at equal time steps, their duration and the
/// flange pose of the last one.
#[derive(Debug, Clone, Copy)]
pub struct Motion<'a> {
    /// The waypoints, from the arm's joints to the target (at least one).
    pub waypoints: &'a [Joints],
    /// Seconds for the whole path.
    pub duration: f64,
    /// Where the last waypoint puts the flange.
    pub flange: &'a Isometry3<f64>,
}

/// Why a motion must not be sent.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GateRefusal {
    /// The arm reports a fault (a protective stop, a lost connection).
    #[error("the arm reports {0}")]
    Fault(String),
    /// The motion has no waypoints.
    #[error("it has no waypoints")]
    Empty,
    /// It does not start where the arm is.
    #[error("it starts {0:.3} rad from the arm")]
    StartsElsewhere(f64),
    /// A waypoint or segment leaves the envelope or is too fast.
    #[error("{0}")]
    Envelope(Refusal),
    /// The joint path between two waypoints leaves the envelope.
    #[error("between waypoints: {0}")]
    BetweenWaypoints(Refusal),
    /// The flange target is not where the last waypoint puts the flange.
    #[error("its flange target is {0:.2e} away from its last waypoint")]
    FlangeMismatch(f64),
}

/// Why motion `m` must not be sent to an arm at `joints`, if it must not: the arm reports a
/// fault, the motion does not start at the arm, leaves the envelope anywhere along its joint path
/// (checked every [`CHECK_STEP`]), is too fast, or its flange target is not where its last
/// waypoint puts the flange.
pub fn check_motion(
    model: &UrModel,
    envelope: &Envelope,
    m: Motion<'_>,
    joints: &Joints,
    fault: Option<&str>,
) -> Result<(), GateRefusal> {
    if let Some(fault) = fault {
        return Err(GateRefusal::Fault(fault.to_string()));
    }
    let (Some(first), Some(last)) = (m.waypoints.first(), m.waypoints.last()) else {
        return Err(GateRefusal::Empty);
    };
    let off = max_step(first, joints);
    if off > START_TOLERANCE {
        return Err(GateRefusal::StartsElsewhere(off));
    }
    envelope.check_path(model, m.waypoints, m.duration).map_err(GateRefusal::Envelope)?;
    for w in m.waypoints.windows(2) {
        for q in joint_interpolation(&w[0], &w[1], CHECK_STEP) {
            envelope.check_joints(model, &q).map_err(GateRefusal::BetweenWaypoints)?;
        }
    }
    let end = model.forward(last);
    let gap = (end.translation.vector - m.flange.translation.vector).norm() + end.rotation.angle_to(&m.flange.rotation);
    if gap > 1e-6 {
        return Err(GateRefusal::FlangeMismatch(gap));
    }
    Ok(())
}
