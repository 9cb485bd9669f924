//! Straight-line Cartesian motion (the insertion): the tool moves along a line at constant
//! orientation change, and every intermediate pose must have a joint solution continuous with
//! the previous one and inside the envelope.

use nalgebra::Isometry3;

use crate::envelope::{Envelope, Refusal};
use crate::ur::{max_step, Joints, UrModel};

/// Where a straight move from `from` to `to` first reaches height `floor`: `to` itself when it is
/// not below the floor (or `from` already is, which is the envelope's to refuse); otherwise the
/// point of the line at the floor, with `to`'s orientation. An insertion that would end under the
/// table top stops on it, on its approach line rather than beside it.
pub fn stop_at_floor(from: &Isometry3<f64>, to: &Isometry3<f64>, floor: f64) -> Isometry3<f64> {
    let (a, b) = (from.translation.vector, to.translation.vector);
    if b.z >= floor || a.z < floor {
        return *to;
    }
    let s = (a.z - floor) / (a.z - b.z); // in [0, 1): a above or on the floor, b below it
    let mut end = *to;
    end.translation.vector = a + (b - a) * s;
    end.translation.vector.z = floor; // exact, whatever the rounding
    end
}

/// Joint waypoints for moving the flange in a straight line from `start` (joints) to `goal`,
/// sampled every `step` metres (at least one segment). A joint jump larger than `max_jump`
/// radians between neighbouring samples is refused as a discontinuity.
pub fn straight_line(
    model: &UrModel,
    envelope: &Envelope,
    start: &Joints,
    goal: &Isometry3<f64>,
    step: f64,
    max_jump: f64,
) -> Result<Vec<Joints>, Refusal> {
    envelope.check_joints(model, start)?;
    let from = model.forward(start);
    let length = (goal.translation.vector - from.translation.vector).norm();
    let angle = from.rotation.angle_to(&goal.rotation);
    // Rotation counts as motion too: 1 rad ≈ 0.1 m of tool travel for the sampling density.
    let segments = (((length + 0.1 * angle) / step.max(1e-4)).ceil() as usize).max(1);
    let mut path = vec![*start];
    let mut q = *start;
    for k in 1..=segments {
        let t = k as f64 / segments as f64;
        let pose = from.lerp_slerp(goal, t);
        let next = model.nearest(&pose, &q, &envelope.joint_limits).ok_or(Refusal::Unreachable)?;
        let jump = max_step(&next, &q);
        if jump > max_jump {
            return Err(Refusal::Discontinuous { at: t, step: jump });
        }
        envelope.check_joints(model, &next)?;
        path.push(next);
        q = next;
    }
    Ok(path)
}
