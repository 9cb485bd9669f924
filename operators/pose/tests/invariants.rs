//! Pose invariants as property tests: orthonormal, right-handed, approach away from the camera,
//! and consistent with the quaternion, for random regions and camera placements.

use garmentflow_pose::{grasp_axes_camera, grasp_pose, top_down_pose};
use garmentflow_types::{Pca, Point3, Pose};
use nalgebra::{UnitQuaternion, Vector3};
use proptest::prelude::*;

fn region(centre: Point3, spread: [f64; 3], tilt: [f64; 3], n: usize, seed: u64) -> Vec<Point3> {
    let rot = UnitQuaternion::from_euler_angles(tilt[0], tilt[1], tilt[2]);
    let mut s = seed | 1;
    let mut r = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    (0..n).map(|_| centre + rot * Vector3::new(r() * spread[0], r() * spread[1], r() * spread[2])).collect()
}

proptest! {
    #[test]
    fn grasp_frames_are_proper_rotations_pointing_away_from_the_camera(
        cx in -0.3f64..0.3, cy in -0.3f64..0.3, cz in 0.3f64..1.2,
        sx in 0.005f64..0.08, sy in 0.005f64..0.08, sz in 0.0f64..0.01,
        t0 in -3.2f64..3.2, t1 in -3.2f64..3.2, t2 in -3.2f64..3.2,
        e0 in -3.2f64..3.2, e1 in -3.2f64..3.2, e2 in -3.2f64..3.2,
        tx in -1.0f64..1.0, ty in -1.0f64..1.0, tz in 0.0f64..1.5,
        seed in any::<u64>(),
    ) {
        let centre = Point3::new(cx, cy, cz);
        let pts = region(centre, [sx, sy, sz], [t0, t1, t2], 50, seed);
        let pca = Pca::of(&pts).unwrap();
        let [x, y, z] = grasp_axes_camera(&centre, &pca);
        prop_assert!((x.norm() - 1.0).abs() < 1e-9 && (y.norm() - 1.0).abs() < 1e-9 && (z.norm() - 1.0).abs() < 1e-9);
        prop_assert!(x.dot(&y).abs() < 1e-9 && y.dot(&z).abs() < 1e-9 && x.dot(&z).abs() < 1e-9);
        prop_assert!((x.cross(&y) - z).norm() < 1e-9, "right-handed");
        prop_assert!(z.dot(&centre) >= 0.0, "approach points away from the camera");
        prop_assert!(y.x > 0.0 || (y.x.abs() < 1e-9 && y.y >= 0.0));

        let ext = Pose { translation: Vector3::new(tx, ty, tz), rotation: UnitQuaternion::from_euler_angles(e0, e1, e2) };
        let g = grasp_pose(&centre, &pca, &ext, 0.05);
        prop_assert!((g.grasp.translation - ext.transform_point(&centre)).norm() < 1e-12);
        prop_assert!((g.approach - ext.rotation * z).norm() < 1e-9);
        prop_assert!((g.closing - ext.rotation * x).norm() < 1e-9);
        prop_assert!((g.grasp.rotation * Vector3::z() - g.approach).norm() < 1e-9, "quaternion agrees with the axes");
        prop_assert!(((g.grasp.translation - g.pre_grasp.translation).norm() - 0.05).abs() < 1e-12);
        prop_assert!(g.rotation_xyzw()[3] >= 0.0);
        // The camera sits at the extrinsics' origin: approaching moves away from it.
        let cam = ext.translation;
        prop_assert!((g.grasp.translation - cam).dot(&g.approach) > 0.0);
    }
}

#[test]
fn a_flat_patch_seen_from_above_is_approached_straight_down() {
    // Camera 0.75 m above the base looking down (180° about X); a horizontal patch on the table,
    // long along the camera's x.
    let ext = Pose {
        translation: Vector3::new(0.5, 0.0, 0.75),
        rotation: UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
    };
    let centre = Point3::new(0.02, -0.01, 0.7);
    let pts = region(centre, [0.08, 0.02, 0.0], [0.0, 0.0, 0.0], 50, 3);
    let g = grasp_pose(&centre, &Pca::of(&pts).unwrap(), &ext, 0.05);
    assert!((g.approach - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9, "{:?}", g.approach);
    assert!((g.grasp.translation - Vector3::new(0.52, 0.01, 0.05)).norm() < 1e-12);
    assert!((g.pre_grasp.translation - Vector3::new(0.52, 0.01, 0.10)).norm() < 1e-12);
}

#[test]
fn the_fixed_top_down_grasp_ignores_the_cloth_and_the_camera_tilt() {
    // A tilted camera: the fixed grasp still goes straight down, closing along the base's X.
    let ext = Pose {
        translation: Vector3::new(0.4, -0.1, 0.8),
        rotation: UnitQuaternion::from_euler_angles(std::f64::consts::PI - 0.3, 0.1, 0.2),
    };
    let p = Point3::new(0.01, 0.03, 0.72);
    let g = top_down_pose(&p, &ext, 0.05);
    let r = g.grasp.rotation;
    assert!((r * Vector3::z() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12, "approach {:?}", r * Vector3::z());
    assert!((r * Vector3::x() - Vector3::x()).norm() < 1e-12, "closing {:?}", r * Vector3::x());
    assert!((g.approach - r * Vector3::z()).norm() < 1e-12 && (g.closing - r * Vector3::x()).norm() < 1e-12);
    assert!((g.grasp.translation - ext.transform_point(&p)).norm() < 1e-12);
    assert!((g.pre_grasp.translation - (g.grasp.translation + Vector3::new(0.0, 0.0, 0.05))).norm() < 1e-12);
}
