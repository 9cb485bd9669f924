//! Scripted arm motions on the simulated cell, for tests and benchmarks that exercise the physics
//! without the behaviour tree: straight tool lines solved by the UR inverse kinematics, and the
//! paper's grasp (pre-grasp 50 mm above, insertion, closing, 0.4 m lift).

use std::f64::consts::PI;

use garmentflow_motion::{stop_at_floor, Joints};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::cell::{SimCell, SimError};

const LIMITS: [(f64, f64); 6] = [(-2.0 * PI, 2.0 * PI); 6];

/// The flange pose that puts the fingertips at `p`, pointing down, closing along `yaw`.
pub fn flange_at(cell: &SimCell, p: Vector3<f64>, yaw: f64) -> Isometry3<f64> {
    let rot = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw) * UnitQuaternion::from_euler_angles(PI, 0.0, 0.0);
    Isometry3::from_parts(Translation3::from(p), rot) * Translation3::new(0.0, 0.0, -cell.layout.gripper.tool_length)
}

/// Moves the fingertips along a straight line to `p` at `speed` m/s (1 cm samples) and steps the
/// cell until the arm arrives.
pub fn move_to(cell: &mut SimCell, id: u64, p: Vector3<f64>, yaw: f64, speed: f64) -> Result<(), SimError> {
    let from = cell.tool().translation.vector;
    let n = ((p - from).norm() / 0.01).ceil().max(1.0) as usize;
    let mut path: Vec<Joints> = vec![cell.joints()];
    for k in 1..=n {
        let q = from + (p - from) * (k as f64 / n as f64);
        let last = *path.last().unwrap_or(&cell.joints());
        let sol = cell
            .arm
            .nearest(&flange_at(cell, q, yaw), &last, &LIMITS)
            .ok_or_else(|| SimError::Command(format!("{:.3?} is out of the arm's reach", q.as_slice())))?;
        path.push(sol);
    }
    let duration = (p - from).norm() / speed;
    cell.command_arm(id, &path, duration)?;
    if !cell.settle_devices(duration + 5.0) {
        return Err(SimError::Command("the arm did not arrive".into()));
    }
    Ok(())
}

/// The paper's grasp at `p`: pre-grasp 50 mm above, insertion 2 mm below `p` at 5 cm/s, closing,
/// and a 0.4 m lift at 15 cm/s.
pub fn grasp_at(cell: &mut SimCell, p: Vector3<f64>) -> Result<(), SimError> {
    move_to(cell, 1, p + Vector3::new(0.0, 0.0, 0.05), 0.0, 0.5)?;
    move_to(cell, 2, p + Vector3::new(0.0, 0.0, -0.002), 0.0, 0.05)?;
    cell.command_gripper(1, 0.0, 40.0)?;
    if !cell.settle_devices(3.0) {
        return Err(SimError::Command("the gripper did not settle".into()));
    }
    move_to(cell, 3, p + Vector3::new(0.0, 0.0, 0.4), 0.0, 0.15)
}

/// The region vertex of garment `g` nearest `target` within the arm's comfortable reach (0.7 m
/// from the base axis), if any.
pub fn region_vertex_near(cell: &SimCell, g: usize, target: Vector3<f64>) -> Option<Vector3<f64>> {
    let v = cell.vertices(g);
    let mesh = &cell.garments()[g].placed.mesh;
    (0..v.len())
        .filter(|&k| mesh.region[k] && v[k][0].hypot(v[k][1]) < 0.7)
        .map(|k| Vector3::from(v[k]))
        .min_by(|a, b| (a - target).norm().total_cmp(&(b - target).norm()))
}

/// Moves the arm in joint space to the joints nearest the current ones that put the fingertips
/// at `tool`, the slowest joint at `speed` rad/s, and steps the cell until it arrives.
pub fn joint_move(cell: &mut SimCell, id: u64, tool: &Isometry3<f64>, speed: f64) -> Result<(), SimError> {
    let flange = tool * Translation3::new(0.0, 0.0, -cell.layout.gripper.tool_length);
    let from = cell.joints();
    let to = cell.arm.nearest(&flange, &from, &LIMITS).ok_or_else(|| {
        SimError::Command(format!("{:.3?} is out of the arm's reach", tool.translation.vector.as_slice()))
    })?;
    let largest = (0..6).map(|k| (to[k] - from[k]).abs()).fold(0.0, f64::max);
    let steps = ((largest / 0.05).ceil() as usize).max(1);
    let path: Vec<Joints> = (0..=steps)
        .map(|s| {
            let t = s as f64 / steps as f64;
            std::array::from_fn(|k| from[k] + (to[k] - from[k]) * t)
        })
        .collect();
    let duration = (largest / speed).max(0.1);
    cell.command_arm(id, &path, duration)?;
    if !cell.settle_devices(duration + 5.0) {
        return Err(SimError::Command("the arm did not arrive".into()));
    }
    Ok(())
}

/// Moves the fingertips along a straight line (position and orientation interpolated) to
/// `tool` at `speed` m/s, and steps the cell until the arm arrives.
pub fn line_move(cell: &mut SimCell, id: u64, tool: &Isometry3<f64>, speed: f64) -> Result<(), SimError> {
    let from = cell.tool();
    let length = (tool.translation.vector - from.translation.vector).norm();
    let n = ((length / 0.005).ceil() as usize).max(1);
    let mut path: Vec<Joints> = vec![cell.joints()];
    for k in 1..=n {
        let pose = from.lerp_slerp(tool, k as f64 / n as f64);
        let flange = pose * Translation3::new(0.0, 0.0, -cell.layout.gripper.tool_length);
        let last = *path.last().expect("the path starts at the current joints");
        let q = cell.arm.nearest(&flange, &last, &LIMITS).ok_or_else(|| {
            SimError::Command(format!("{:.3?} is out of the arm's reach", pose.translation.vector.as_slice()))
        })?;
        path.push(q);
    }
    let duration = (length / speed).max(0.1);
    cell.command_arm(id, &path, duration)?;
    if !cell.settle_devices(duration + 5.0) {
        return Err(SimError::Command("the arm did not arrive".into()));
    }
    Ok(())
}

/// The paper's grasp along a perceived pose, as the executive moves it: a joint move to the
/// pre-grasp, a straight insertion at 5 cm/s to `grasp` and `depth` metres on along its approach
/// (`grasp` put on the table top if perception put it under; the insertion stopping on the
/// table), closing, and a straight lift of `lift` metres at 15 cm/s turning
/// the tool to point down with its heading kept (skipped when the pads caught nothing or cloth
/// off the region: that outcome is already decided). Errors are unreachable poses.
pub fn grasp_along(
    cell: &mut SimCell,
    grasp: &Isometry3<f64>,
    pre_grasp: &Isometry3<f64>,
    depth: f64,
    lift: f64,
) -> Result<(), SimError> {
    let mut on = *grasp;
    on.translation.vector.z = on.translation.vector.z.max(cell.layout.table.z);
    let grasp = stop_at_floor(&on, &(on * Translation3::new(0.0, 0.0, depth)), cell.layout.table.z);
    joint_move(cell, 1, pre_grasp, 0.8)?;
    line_move(cell, 2, &grasp, 0.05)?;
    cell.command_gripper(1, 0.0, 40.0)?;
    if !cell.settle_devices(3.0) {
        return Err(SimError::Command("the gripper did not settle".into()));
    }
    // What the pads hold is fixed once they have closed (it changes only when they open), so
    // a grasp that caught nothing, or caught cloth off the region, has failed whatever the lift
    // does: it is not lifted. The outcome is the same; the 2.7 simulated seconds are saved.
    let caught = cell.grasp_outcome(lift);
    if caught.held_vertices == 0 || !caught.on_region {
        return Ok(());
    }
    let closing = grasp.rotation * Vector3::x();
    let up = flange_at(cell, grasp.translation.vector + Vector3::new(0.0, 0.0, lift), closing.y.atan2(closing.x))
        * Translation3::new(0.0, 0.0, cell.layout.gripper.tool_length);
    line_move(cell, 3, &up, 0.15)
}
