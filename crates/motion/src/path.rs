//! Timed joint paths: waypoints at equal time steps, the shortest duration that respects given
//! speeds, and the envelope check of a whole path (every waypoint, every segment's speed).

use crate::envelope::{Envelope, Refusal};
use crate::ur::{max_step, Joints, UrModel};

/// Joint-space interpolation from `from` to `to` with no joint moving more than `max_step`
/// radians between neighbouring waypoints (both ends included).
pub fn joint_interpolation(from: &Joints, to: &Joints, max_step_rad: f64) -> Vec<Joints> {
    let segments = ((max_step(from, to) / max_step_rad.max(1e-6)).ceil() as usize).max(1);
    (0..=segments)
        .map(|k| {
            let t = k as f64 / segments as f64;
            std::array::from_fn(|i| from[i] + t * (to[i] - from[i]))
        })
        .collect()
}

/// The shortest duration for `waypoints` (equal time steps) with every joint at most
/// `joint_speed` rad/s and the tool at most `linear_speed` m/s on every segment.
pub fn path_duration(
    model: &UrModel,
    envelope: &Envelope,
    waypoints: &[Joints],
    joint_speed: f64,
    linear_speed: f64,
) -> f64 {
    let segment = waypoints
        .windows(2)
        .map(|w| {
            let tool = (envelope.tcp(&model.forward(&w[1])) - envelope.tcp(&model.forward(&w[0]))).norm();
            (max_step(&w[0], &w[1]) / joint_speed).max(tool / linear_speed)
        })
        .fold(0.0, f64::max);
    segment * waypoints.len().saturating_sub(1) as f64
}

impl Envelope {
    /// Checks a path that runs through `waypoints` at equal time steps in `duration` seconds:
    /// every waypoint inside the envelope, every segment within the speed limits.
    pub fn check_path(&self, model: &UrModel, waypoints: &[Joints], duration: f64) -> Result<(), Refusal> {
        for q in waypoints {
            self.check_joints(model, q)?;
        }
        let step = duration / waypoints.len().saturating_sub(1).max(1) as f64;
        for w in waypoints.windows(2) {
            self.check_speed(model, &w[0], &w[1], step)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;
    use std::path::Path;

    fn envelope() -> Envelope {
        Envelope::from_yaml_file(
            &Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
                .join("../../config/safety.yaml"),
        )
        .unwrap()
    }

    // config/executive.yaml's home: tool down, beside the table.
    const HOME: Joints = [2.0, -1.3, 1.4, -1.67, -FRAC_PI_2, 0.0];

    #[test]
    fn interpolation_bounds_the_joint_step_and_keeps_the_ends() {
        let to = [2.5, -1.2, 1.3, -1.67, -FRAC_PI_2, 0.3];
        let path = joint_interpolation(&HOME, &to, 0.05);
        assert_eq!(path[0], HOME);
        assert_eq!(*path.last().unwrap(), to);
        assert!(path.windows(2).all(|w| max_step(&w[0], &w[1]) <= 0.05 + 1e-12));
        assert_eq!(path.len(), 11, "0.5 rad in steps of at most 0.05");
    }

    #[test]
    fn the_shortest_duration_passes_the_check_and_anything_faster_is_refused() {
        let (model, env) = (UrModel::UR5, envelope());
        let to = [2.5, -1.2, 1.3, -1.67, -FRAC_PI_2, 0.3];
        let path = joint_interpolation(&HOME, &to, 0.05);
        let d = path_duration(&model, &env, &path, env.max_joint_speed, env.max_linear_speed);
        assert!(d > 0.0);
        env.check_path(&model, &path, d * 1.000001).unwrap();
        assert!(matches!(env.check_path(&model, &path, d * 0.9), Err(Refusal::TooFast { .. })));
    }

    #[test]
    fn a_path_through_the_table_is_refused_even_if_its_ends_are_fine() {
        let (model, env) = (UrModel::UR5, envelope());
        let mut low = HOME;
        low[1] = -0.2; // shoulder swung down: the forearm dips below the table
        let path = vec![HOME, low, HOME];
        assert!(matches!(
            env.check_path(&model, &path, 100.0),
            Err(Refusal::TooCloseToTable { .. } | Refusal::OutsideWorkspace { .. })
        ));
    }
}
