//! The UR driver against the controller peer on loopback: RTDE handshake and recipe, the state
//! stream, URScript motions acknowledged through the registers, faults, disconnects, timeouts.

use std::f64::consts::FRAC_PI_2;
use std::thread;
use std::time::{Duration, Instant};

use garmentflow_drivers::peer::ur::UrPeer;
use garmentflow_drivers::{DriverError, UrConfig, UrDriver};
use garmentflow_motion::UrModel;

const HOME: [f64; 6] = [2.0, -1.3, 1.4, -1.67, -FRAC_PI_2, 0.0];

fn config(peer: &UrPeer) -> UrConfig {
    UrConfig {
        host: "127.0.0.1".into(),
        script_port: peer.script_addr.port(),
        rtde_port: peer.rtde_addr.port(),
        frequency: 125.0,
        timeout: Duration::from_millis(300),
    }
}

/// Polls `f` until it returns `Some` or `limit` passes.
fn wait_for<T>(limit: Duration, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let start = Instant::now();
    while start.elapsed() < limit {
        if let Some(v) = f() {
            return Some(v);
        }
        thread::sleep(Duration::from_millis(5));
    }
    None
}

#[test]
fn the_handshake_sets_up_the_recipe_and_the_state_streams() {
    let peer = UrPeer::start(UrModel::UR5, HOME).unwrap();
    let driver = UrDriver::connect(&config(&peer)).unwrap();
    assert_eq!(driver.controller_version[..3], [3, 15, 7]);
    let first = driver.wait_state_after(0.0).unwrap();
    assert_eq!(first.joints, HOME);
    assert_eq!((first.robot_mode, first.safety_mode, first.busy), (7, 1, false));
    assert_eq!(first.fault(), None);
    let later = driver.wait_state_after(first.timestamp + 0.05).unwrap();
    assert!(later.timestamp > first.timestamp);
    // TCP pose is the flange's forward kinematics.
    let f = UrModel::UR5.forward(&HOME).translation.vector;
    assert!((later.tcp[0] - f.x).abs() < 1e-9 && (later.tcp[2] - f.z).abs() < 1e-9);
}

#[test]
fn a_movej_is_acknowledged_runs_and_ends_at_its_target() {
    let peer = UrPeer::start(UrModel::UR5, HOME).unwrap();
    let mut driver = UrDriver::connect(&config(&peer)).unwrap();
    let mut goal = HOME;
    goal[0] += 0.3;
    driver.move_joints(42, &goal, 1.0, 1.0).unwrap();
    let running =
        wait_for(Duration::from_secs(2), || driver.state().ok().filter(|s| s.command_id == 42 && s.busy)).unwrap();
    assert!(running.joint_speeds[0] > 0.5, "joint 1 moves at the commanded speed: {:?}", running.joint_speeds);
    let done =
        wait_for(Duration::from_secs(3), || driver.state().ok().filter(|s| s.command_id == 42 && !s.busy)).unwrap();
    assert!((done.joints[0] - goal[0]).abs() < 1e-9);
    assert!(peer.programs()[0].contains("movej([2.300000, -1.300000"));
}

#[test]
fn a_movel_reaches_the_flange_pose_and_stop_halts_a_motion() {
    let peer = UrPeer::start(UrModel::UR5, HOME).unwrap();
    let mut driver = UrDriver::connect(&config(&peer)).unwrap();
    let start = UrModel::UR5.forward(&HOME);
    let (t, r) = (start.translation.vector, start.rotation.scaled_axis());
    let target = [t.x, t.y, t.z + 0.05, r.x, r.y, r.z];
    driver.move_linear(1, &target, 0.5, 0.25).unwrap();
    let done =
        wait_for(Duration::from_secs(3), || driver.state().ok().filter(|s| s.command_id == 1 && !s.busy)).unwrap();
    assert!((done.tcp[2] - (t.z + 0.05)).abs() < 1e-6, "{:?}", done.tcp);

    let mut far = done.joints;
    far[0] -= 1.0;
    driver.move_joints(2, &far, 1.0, 0.2).unwrap();
    wait_for(Duration::from_secs(2), || driver.state().ok().filter(|s| s.command_id == 2 && s.busy)).unwrap();
    driver.stop(2.0).unwrap();
    let stopped = wait_for(Duration::from_secs(2), || driver.state().ok().filter(|s| !s.busy)).unwrap();
    thread::sleep(Duration::from_millis(100));
    let after = driver.state().unwrap();
    assert_eq!(after.joints, stopped.joints, "the arm stays where it stopped");
    assert!((after.joints[0] - far[0]).abs() > 0.5, "it stopped short of the goal");
}

#[test]
fn a_protective_stop_is_reported_as_a_fault_with_its_message() {
    let peer = UrPeer::start(UrModel::UR5, HOME).unwrap();
    let mut driver = UrDriver::connect(&config(&peer)).unwrap();
    let mut goal = HOME;
    goal[0] += 1.0;
    driver.move_joints(5, &goal, 1.0, 0.5).unwrap();
    wait_for(Duration::from_secs(2), || driver.state().ok().filter(|s| s.busy)).unwrap();
    peer.protective_stop();
    let faulted = wait_for(Duration::from_secs(2), || driver.state().ok().filter(|s| s.fault().is_some())).unwrap();
    assert_eq!(faulted.fault().unwrap(), "protective stop (safety mode 3)");
    let messages = wait_for(Duration::from_secs(1), || Some(driver.take_messages()).filter(|m| !m.is_empty())).unwrap();
    assert!(messages[0].message.contains("protective stop"));
    let before = peer.joints();
    thread::sleep(Duration::from_millis(100));
    assert_eq!(peer.joints(), before, "the arm does not move while stopped");
}

#[test]
fn a_refused_protocol_version_or_an_unknown_variable_fails_the_connect() {
    let peer = UrPeer::start(UrModel::UR5, HOME).unwrap();
    peer.refuse_protocol(true);
    let err = UrDriver::connect(&config(&peer)).map(|_| ()).unwrap_err();
    assert_eq!(err.to_string(), "protocol error: the controller refused RTDE protocol version 2");
    let mut c = config(&peer);
    c.rtde_port = 1; // nothing listens there
    assert!(matches!(UrDriver::connect(&c), Err(DriverError::Connect(_))));
    peer.refuse_protocol(false);
    let mut c = config(&peer);
    c.frequency = 500.0; // more than a CB3 streams
    let err = UrDriver::connect(&c).map(|_| ()).unwrap_err();
    assert!(err.to_string().contains("does not match the request"), "{err}");
}

#[test]
fn a_lost_connection_and_a_silent_stream_are_errors_not_stale_states() {
    let peer = UrPeer::start(UrModel::UR5, HOME).unwrap();
    let driver = UrDriver::connect(&config(&peer)).unwrap();
    driver.wait_state_after(0.0).unwrap();
    peer.freeze(true);
    let err = wait_for(Duration::from_secs(2), || driver.state().err()).unwrap();
    assert!(matches!(err, DriverError::Timeout(_)), "{err}");
    peer.freeze(false);
    wait_for(Duration::from_secs(2), || driver.state().ok()).unwrap();

    peer.drop_rtde_connections();
    let err = wait_for(Duration::from_secs(2), || driver.state().err()).unwrap();
    assert!(matches!(err, DriverError::Disconnected(_)), "{err}");
    // A new connection works again.
    let again = UrDriver::connect(&config(&peer)).unwrap();
    again.wait_state_after(0.0).unwrap();
}

#[test]
fn non_finite_targets_never_reach_the_controller() {
    let peer = UrPeer::start(UrModel::UR5, HOME).unwrap();
    let mut driver = UrDriver::connect(&config(&peer)).unwrap();
    let err = driver.move_joints(1, &[f64::NAN; 6], 1.0, 1.0).unwrap_err();
    assert!(matches!(err, DriverError::Refused(_)));
    thread::sleep(Duration::from_millis(50));
    assert!(peer.programs().is_empty());
}
