//! The safety envelope refuses what leaves it, and straight-line insertions stay on the line.

use std::f64::consts::PI;

use garmentflow_motion::{stop_at_floor, straight_line, Envelope, Refusal, UrModel};
use nalgebra::{Isometry3, Translation3, Vector3};

const M: UrModel = UrModel::UR5;

/// Joints with the tool pointing straight down 0.4 m in front of the robot, 0.25 m above the
/// table: the first inverse-kinematics solution the envelope accepts.
fn down(e: &Envelope) -> [f64; 6] {
    let pose = Isometry3::from_parts(
        Translation3::new(0.4, -0.1, 0.25 + e.tool_length),
        nalgebra::UnitQuaternion::from_euler_angles(PI, 0.0, 0.0),
    );
    M.inverse(&pose, 0.0).into_iter().find(|q| e.check_joints(&M, q).is_ok()).expect("a safe solution")
}

fn envelope() -> Envelope {
    Envelope {
        arm: M,
        workspace_min: Vector3::new(-0.9, -0.9, 0.0),
        workspace_max: Vector3::new(0.9, 0.9, 0.9),
        table_z: 0.0,
        table_clearance: 0.03,
        tool_length: 0.15,
        max_linear_speed: 0.25,
        max_joint_speed: 1.0,
        joint_limits: [(-2.0 * PI, 2.0 * PI); 6],
    }
}

#[test]
fn a_safe_configuration_passes_and_unsafe_ones_are_refused_with_a_reason() {
    let e = envelope();
    let down = down(&e);
    assert!((e.tcp(&M.forward(&down)) - Vector3::new(0.4, -0.1, 0.25)).norm() < 1e-9);

    // Lower the tool through the table: the fingertips (or a link) go below it.
    let tcp = e.tcp(&M.forward(&down));
    let mut low = M.forward(&down);
    low.translation.vector.z -= tcp.z + 0.01;
    let q = M.nearest(&low, &down, &e.joint_limits).unwrap();
    // The workspace box alone would already refuse this; open it to see the table check act.
    let mut open_box = e.clone();
    open_box.workspace_min.z = -1.0;
    assert!(matches!(e.check_joints(&M, &q), Err(Refusal::OutsideWorkspace { .. })));
    match open_box.check_joints(&M, &q) {
        Err(Refusal::TooCloseToTable { .. }) => {}
        other => panic!("expected a table refusal, got {other:?}"),
    }

    let mut limited = e.clone();
    limited.joint_limits[0] = (0.5, 1.0);
    assert!(matches!(limited.check_joints(&M, &down), Err(Refusal::JointLimit { joint: 1, .. })));

    let mut small = e.clone();
    small.workspace_max = Vector3::new(0.1, 0.9, 0.9);
    let refusal = small.check_joints(&M, &down).unwrap_err();
    assert!(matches!(refusal, Refusal::OutsideWorkspace { .. }));
    assert!(refusal.to_string().contains("workspace"));
}

#[test]
fn speeds_are_limited() {
    let e = envelope();
    let from = down(&e);
    let mut to = from;
    to[0] += 0.8; // the tool swings about 0.33 m around the base
    assert!(matches!(e.check_speed(&M, &from, &to, 1.0), Err(Refusal::TooFast { ref what, .. }) if what == "tool"));
    e.check_speed(&M, &from, &to, 3.0).unwrap();
    assert!(matches!(e.check_speed(&M, &from, &to, 0.2), Err(Refusal::TooFast { ref what, .. }) if what == "joint 1"));
    assert!(e.check_speed(&M, &from, &to, 0.0).is_err());
}

#[test]
fn insertion_follows_the_straight_line() {
    let e = envelope();
    let down = down(&e);
    let start = M.forward(&down);
    // 50 mm along the tool's approach axis (its Z), as the insertion after the pre-grasp.
    let approach = start.rotation * Vector3::z();
    let goal = Isometry3::from_parts(Translation3::from(start.translation.vector + 0.05 * approach), start.rotation);
    let path = straight_line(&M, &e, &down, &goal, 0.005, 0.2).unwrap();
    assert!(path.len() >= 11);
    for q in &path {
        let p = M.forward(q).translation.vector - start.translation.vector;
        let off_line = (p - approach * p.dot(&approach)).norm();
        assert!(off_line < 1e-9, "{off_line} m off the line");
    }
    let end = M.forward(path.last().unwrap());
    assert!((end.translation.vector - goal.translation.vector).norm() < 1e-9);

    // A goal out of reach is refused, not approximated: where the line leaves the arm's current
    // branch it is refused as a joint jump, or as unreachable where no branch reaches.
    let far = Isometry3::from_parts(Translation3::new(1.5, 0.0, 0.3), start.rotation);
    let refused = straight_line(&M, &e, &down, &far, 0.005, 0.2);
    assert!(matches!(refused, Err(Refusal::Unreachable | Refusal::Discontinuous { .. })), "{refused:?}");
}

#[test]
fn the_cell_envelope_loads_and_bad_files_name_the_line() {
    let root = std::path::Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
        .join("../..");
    let e = Envelope::from_yaml_file(&root.join("config/safety.yaml")).unwrap();
    assert_eq!((e.max_linear_speed, e.tool_length), (0.25, 0.15));
    let dir = std::env::temp_dir().join(format!("gf-env-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root.join("config/safety.yaml")).unwrap();
    let bad = dir.join("safety.yaml");
    std::fs::write(&bad, text.replace("max_joint_speed: 1.0", "max_joint_sped: 1.0")).unwrap();
    let err = Envelope::from_yaml_file(&bad).unwrap_err().to_string();
    assert!(err.contains("safety.yaml:") && err.contains("max_joint_sped"), "{err}");
    std::fs::write(&bad, text.replace("max_linear_speed: 0.25", "max_linear_speed: -1")).unwrap();
    let err = Envelope::from_yaml_file(&bad).unwrap_err();
    assert_eq!(
        err.location.map(|l| l.0),
        Some(text.lines().position(|l| l.starts_with("max_linear_speed")).unwrap() + 1)
    );
    std::fs::write(&bad, text.replace("arm: ur5 ", "arm: ur10 ")).unwrap();
    let err = Envelope::from_yaml_file(&bad).unwrap_err().to_string();
    assert!(err.contains("safety.yaml:4:") && err.contains("arm `ur10` is not known"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn an_insertion_under_the_table_stops_on_it_along_its_line() {
    let tilted = nalgebra::UnitQuaternion::from_euler_angles(PI - 0.5, 0.0, 0.0);
    let from = Isometry3::from_parts(Translation3::new(0.5, 0.0, 0.01), tilted);
    let along = |d: f64| from * Translation3::new(0.0, 0.0, d);
    // 2 cm on along a tilted approach ends under the table: it stops on the floor, on the line.
    let end = stop_at_floor(&from, &along(0.02), 0.0);
    let (a, b, e) = (from.translation.vector, along(0.02).translation.vector, end.translation.vector);
    assert_eq!(e.z, 0.0);
    assert!(((e - a).cross(&(b - a))).norm() < 1e-12, "{e} is off the line {a} → {b}");
    assert!((e - a).norm() < (b - a).norm());
    assert_eq!(end.rotation, from.rotation);
    // Ending above the floor, or starting under it (the envelope's to refuse), changes nothing.
    assert_eq!(stop_at_floor(&from, &along(0.005), 0.0), along(0.005));
    let under = Isometry3::from_parts(Translation3::new(0.5, 0.0, -0.01), tilted);
    assert_eq!(stop_at_floor(&under, &(under * Translation3::new(0.0, 0.0, 0.02)), 0.0).translation.vector.z, {
        (under * Translation3::new(0.0, 0.0, 0.02)).translation.vector.z
    });
}
