//! The stepper gripper's driver. The firmware speaks ASCII lines over a serial port:
//!
//! | host → gripper | gripper → host | meaning |
//! |---|---|---|
//! | `MOVE <id> <width_mm> <force_N>` | `OK <id>` or `ERR <id> <reason>` | move the fingers to a width (0 closes until they stall) |
//! | `STOP <id>` | `OK <id>` | stop the fingers |
//! | `STATUS` | `STATE <id> <width_mm> <busy 0/1> <fault or ->` | the last accepted command, the opening, moving or not |
//!
//! Anything else is answered `ERR 0 <reason>`. Every request gets exactly one reply line.

use std::path::PathBuf;
use std::time::Duration;

use crate::error::DriverError;
use crate::serial::SerialLine;

/// Where the gripper is connected.
#[derive(Debug, Clone)]
pub struct GripperConfig {
    /// Serial device (e.g. `/dev/ttyACM0`).
    pub device: PathBuf,
    /// Baud rate.
    pub baud: u32,
    /// Longest wait for a reply.
    pub timeout: Duration,
}

/// A `STATE` reply.
#[derive(Debug, Clone, PartialEq)]
pub struct GripperReading {
    /// The last command the firmware accepted.
    pub command_id: u64,
    /// Finger opening, metres.
    pub width: f64,
    /// The fingers are moving.
    pub busy: bool,
    /// A firmware fault (stall without object, driver error), if any.
    pub fault: Option<String>,
}

impl GripperReading {
    /// Parses a `STATE` line.
    pub fn parse(line: &str) -> Result<Self, DriverError> {
        let bad = || DriverError::Protocol(format!("malformed STATE line `{line}`"));
        let mut parts = line.splitn(5, ' ');
        if parts.next() != Some("STATE") {
            return Err(bad());
        }
        let command_id = parts.next().and_then(|s| s.parse().ok()).ok_or_else(bad)?;
        let width_mm: f64 =
            parts.next().and_then(|s| s.parse().ok()).filter(|w: &f64| w.is_finite()).ok_or_else(bad)?;
        let busy = match parts.next() {
            Some("0") => false,
            Some("1") => true,
            _ => return Err(bad()),
        };
        let fault = match parts.next() {
            Some("-") => None,
            Some(f) if !f.is_empty() => Some(f.to_string()),
            _ => return Err(bad()),
        };
        Ok(Self { command_id, width: width_mm / 1000.0, busy, fault })
    }
}

/// A connected gripper.
pub struct GripperDriver {
    line: SerialLine,
    timeout: Duration,
}

impl GripperDriver {
    /// Opens the port and checks that the firmware answers.
    pub fn open(config: &GripperConfig) -> Result<Self, DriverError> {
        let mut line = SerialLine::open(&config.device, config.baud)?;
        line.discard_input();
        let mut d = Self { line, timeout: config.timeout };
        d.state()?;
        Ok(d)
    }

    fn request(&mut self, line: &str) -> Result<String, DriverError> {
        // A reply that came after an earlier timeout must not be taken for this one's.
        self.line.discard_input();
        self.line.write_line(line)?;
        self.line.read_line(self.timeout)
    }

    fn expect_ok(&mut self, id: u64, request: &str) -> Result<(), DriverError> {
        let reply = self.request(request)?;
        let ok = format!("OK {id}");
        if reply == ok {
            return Ok(());
        }
        match reply.strip_prefix(&format!("ERR {id} ")) {
            Some(reason) => Err(DriverError::Refused(reason.to_string())),
            None => Err(DriverError::Protocol(format!("`{request}` answered `{reply}`"))),
        }
    }

    /// Moves the fingers to `width` metres with at most `force` newtons.
    pub fn command(&mut self, id: u64, width: f64, force: f64) -> Result<(), DriverError> {
        if !(width.is_finite() && width >= 0.0 && force.is_finite() && force > 0.0) {
            return Err(DriverError::Refused(format!("width {width} m / force {force} N")));
        }
        self.expect_ok(id, &format!("MOVE {id} {:.2} {:.1}", width * 1000.0, force))
    }

    /// Stops the fingers.
    pub fn stop(&mut self, id: u64) -> Result<(), DriverError> {
        self.expect_ok(id, &format!("STOP {id}"))
    }

    /// Asks for the state.
    pub fn state(&mut self) -> Result<GripperReading, DriverError> {
        let reply = self.request("STATUS")?;
        GripperReading::parse(&reply)
    }
}
