//! UR5 kinematics: forward kinematics at known configurations, and FK∘IK = identity over random
//! reachable poses (every returned solution reaches the pose, and the generating joints are among
//! them away from singularities).

use std::f64::consts::{FRAC_PI_2, PI};

use garmentflow_motion::ur::{max_step, wrap};
use garmentflow_motion::{Joints, UrModel};
use nalgebra::{Isometry3, Vector3};
use proptest::prelude::*;

fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    ((a.translation.vector - b.translation.vector).norm(), a.rotation.angle_to(&b.rotation))
}

#[test]
fn zero_pose_is_the_arm_stretched_along_minus_x() {
    // All joints at 0: the arm lies along the base's −X; in UR's DH frames the flange sits at
    // (a2 + a3, −(d4 + d6), d1 − d5) = (−0.817, −0.191, −0.005) m for the UR5.
    let m = UrModel::UR5;
    let t = m.forward(&[0.0; 6]);
    let expected = Vector3::new(m.a2 + m.a3, -(m.d4 + m.d6), m.d1 - m.d5);
    assert!((t.translation.vector - expected).norm() < 1e-12, "{:?}", t.translation.vector);
}

#[test]
fn unreachable_poses_have_no_solution() {
    let far = Isometry3::translation(2.0, 0.0, 0.3);
    assert!(UrModel::UR5.inverse(&far, 0.0).is_empty());
    let limits = [(-2.0 * PI, 2.0 * PI); 6];
    assert!(UrModel::UR5.nearest(&far, &[0.0; 6], &limits).is_none());
}

fn arb_joints() -> impl Strategy<Value = Joints> {
    prop::array::uniform6(-PI..PI)
}

proptest! {
    #[test]
    fn inverse_solutions_reach_the_pose_and_include_the_generator(q in arb_joints(), e in any::<bool>()) {
        let m = if e { UrModel::UR5E } else { UrModel::UR5 };
        // Stay clear of the wrist (sin q5 = 0) and elbow (sin q3 = 0) singularities.
        prop_assume!(q[4].sin().abs() > 0.05 && q[2].sin().abs() > 0.05);
        let target = m.forward(&q);
        let solutions = m.inverse(&target, q[5]);
        prop_assert!(!solutions.is_empty());
        for s in &solutions {
            let (dp, dr) = pose_error(&m.forward(s), &target);
            prop_assert!(dp < 1e-9 && dr < 1e-9, "FK(IK) off by {dp} m, {dr} rad for {s:?}");
        }
        let generator = q.map(wrap);
        let found = solutions.iter().any(|s| s.iter().zip(&generator).all(|(a, b)| wrap(a - b).abs() < 1e-7));
        prop_assert!(found, "{generator:?} not among {solutions:?}");
    }

    #[test]
    fn nearest_solution_is_the_current_configuration_when_it_already_reaches(q in arb_joints()) {
        prop_assume!(q[4].sin().abs() > 0.05 && q[2].sin().abs() > 0.05);
        let m = UrModel::UR5;
        let limits = [(-2.0 * PI, 2.0 * PI); 6];
        let best = m.nearest(&m.forward(&q), &q, &limits).unwrap();
        prop_assert!(max_step(&best, &q) < 1e-7);
    }
}

#[test]
fn joint_limits_exclude_solutions() {
    let m = UrModel::UR5;
    let q = [0.3, -1.2, 1.4, -1.8, -FRAC_PI_2, 0.2];
    let target = m.forward(&q);
    let tight = [(0.2, 0.4), (-1.3, -1.1), (1.3, 1.5), (-1.9, -1.7), (-1.7, -1.4), (0.1, 0.3)];
    let best = m.nearest(&target, &q, &tight).unwrap();
    assert!(max_step(&best, &q) < 1e-7);
    // The other shoulder branch: a window around it selects it, a window around neither, nothing.
    let other = m
        .inverse(&target, q[5])
        .into_iter()
        .map(|s| q[0] + wrap(s[0] - q[0]))
        .find(|s0| (s0 - q[0]).abs() > 0.1)
        .expect("two shoulder solutions");
    let mut window = [(-PI, PI); 6];
    window[0] = (other - 0.01, other + 0.01);
    let s = m.nearest(&target, &q, &window).unwrap();
    assert!((s[0] - other).abs() < 1e-9);
    window[0] = (q[0] + 0.05, q[0] + 0.06);
    assert!(m.nearest(&target, &q, &window).is_none());
}

#[test]
fn forward_kinematics_keeps_half_turn_orientations() {
    // The tool pointing straight down is a half turn from the base frame; a rotation fitted
    // iteratively from the identity stalls there (the forward pose once came back unrotated, its
    // fingertips 0.3 m off). The pose of the executive's lift in the simulated cell, and yaws.
    let m = UrModel::UR5;
    let lifted: Joints = [
        2.8477424874093877,
        -1.88714717101575,
        1.5106113930703584,
        -1.1942605488495053,
        -FRAC_PI_2,
        1.1620491089252463,
    ];
    let down = m.forward(&lifted);
    assert!((down.rotation * Vector3::z()).z < -0.999, "{down:?}");
    for yaw in [0.0, 0.3, FRAC_PI_2, PI, -2.0] {
        let rot = nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, yaw)
            * nalgebra::UnitQuaternion::from_euler_angles(PI, 0.0, 0.0);
        let target = Isometry3::from_parts(Vector3::new(0.35, 0.01, 0.4).into(), rot);
        let solutions = m.inverse(&target, 0.0);
        assert!(!solutions.is_empty(), "yaw {yaw}");
        for s in &solutions {
            let (dp, dr) = pose_error(&m.forward(s), &target);
            assert!(dp < 1e-9 && dr < 1e-9, "yaw {yaw}: FK(IK) off by {dp} m, {dr} rad for {s:?}");
        }
    }
}
