//! The gripper driver against the firmware peer on a pseudo-terminal: moves and their replies,
//! stalling on an object, refused commands, a mute firmware and an unplugged line.

use std::thread;
use std::time::{Duration, Instant};

use garmentflow_drivers::peer::gripper::GripperPeer;
use garmentflow_drivers::{DriverError, GripperConfig, GripperDriver};

fn open(peer: &GripperPeer) -> GripperDriver {
    GripperDriver::open(&GripperConfig {
        device: peer.device.clone(),
        baud: 115200,
        timeout: Duration::from_millis(300),
    })
    .unwrap_or_else(|e| panic!("{e}"))
}

fn until_idle(d: &mut GripperDriver, id: u64) -> garmentflow_drivers::GripperReading {
    let start = Instant::now();
    loop {
        let s = d.state().unwrap();
        if s.command_id == id && !s.busy {
            return s;
        }
        assert!(start.elapsed() < Duration::from_secs(5), "still moving: {s:?}");
        thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn closing_on_a_garment_stalls_at_its_thickness_and_opening_returns() {
    let peer = GripperPeer::start(Some(0.003)).unwrap();
    let mut d = open(&peer);
    let s = d.state().unwrap();
    assert_eq!((s.command_id, s.busy, s.fault.clone()), (0, false, None));
    assert!((s.width - 0.085).abs() < 1e-9);
    d.command(1, 0.0, 40.0).unwrap();
    assert!(d.state().unwrap().busy);
    let held = until_idle(&mut d, 1);
    assert!((held.width - 0.003).abs() < 1e-5, "{held:?}");
    d.command(2, 0.085, 40.0).unwrap();
    assert!((until_idle(&mut d, 2).width - 0.085).abs() < 1e-5);
    assert!(peer.requests().iter().any(|r| r == "MOVE 1 0.00 40.0"));
}

#[test]
fn closing_on_nothing_closes_fully_and_stop_holds_the_fingers() {
    let peer = GripperPeer::start(None).unwrap();
    let mut d = open(&peer);
    d.command(1, 0.0, 20.0).unwrap();
    assert!(until_idle(&mut d, 1).width.abs() < 1e-9);
    d.command(2, 0.085, 20.0).unwrap();
    thread::sleep(Duration::from_millis(200));
    d.stop(3).unwrap();
    let stopped = until_idle(&mut d, 3);
    assert!(stopped.width > 0.0 && stopped.width < 0.085, "{stopped:?}");
}

#[test]
fn out_of_range_commands_are_refused_by_driver_or_firmware() {
    let peer = GripperPeer::start(None).unwrap();
    let mut d = open(&peer);
    assert!(matches!(d.command(1, f64::NAN, 10.0), Err(DriverError::Refused(_))));
    let err = d.command(2, 0.5, 10.0).unwrap_err();
    assert_eq!(err.to_string(), "refused: width or force out of range");
}

#[test]
fn a_mute_firmware_times_out_and_an_unplugged_line_disconnects() {
    let peer = GripperPeer::start(None).unwrap();
    let mut d = open(&peer);
    peer.mute(true);
    let start = Instant::now();
    assert!(matches!(d.state(), Err(DriverError::Timeout(_))));
    assert!(start.elapsed() >= Duration::from_millis(300));
    peer.mute(false);
    d.state().unwrap_or_else(|e| panic!("answers again: {e}"));
    peer.hang_up();
    let err = d.state().unwrap_err();
    assert!(matches!(err, DriverError::Disconnected(_) | DriverError::Timeout(_)), "{err}");
}

#[test]
fn a_missing_device_or_baud_rate_is_a_connect_error() {
    let cfg =
        GripperConfig { device: "/dev/no-such-gripper".into(), baud: 115200, timeout: Duration::from_millis(100) };
    let err = GripperDriver::open(&cfg).map(|_| ()).unwrap_err();
    assert!(err.to_string().starts_with("cannot connect: /dev/no-such-gripper:"), "{err}");
    let peer = GripperPeer::start(None).unwrap();
    let cfg = GripperConfig { device: peer.device.clone(), baud: 12345, timeout: Duration::from_millis(100) };
    assert!(GripperDriver::open(&cfg)
        .map(|_| ())
        .unwrap_err()
        .to_string()
        .contains("baud rate 12345 is not supported"));
}
