//! A device connection that comes back by itself: the robot and gripper nodes open their
//! drivers through a [`Link`], which tries again at most once per [`RECONNECT`] while the
//! device is down and reports why it is down as the state's fault meanwhile.

use std::time::{Duration, Instant};

use garmentflow_drivers::DriverError;

/// How often a lost device is tried again, and how long a silent one is waited for.
pub const RECONNECT: Duration = Duration::from_secs(1);

/// A device connection that is opened again, at most once per [`RECONNECT`], while it is down.
pub struct Link<D> {
    /// The open device, if it is up.
    pub device: Option<D>,
    last_try: Option<Instant>,
    /// Why the device is down, reported as the state's fault until it is up again.
    problem: Option<String>,
}

impl<D> Link<D> {
    /// A link not yet opened.
    pub fn down() -> Self {
        Self { device: None, last_try: None, problem: None }
    }

    /// Opens the device if it is down and the last try is old enough; true when it just opened.
    pub fn ensure(&mut self, open: impl FnOnce() -> Result<D, DriverError>) -> bool {
        if self.device.is_some() || self.last_try.is_some_and(|t| t.elapsed() <= RECONNECT) {
            return false;
        }
        self.last_try = Some(Instant::now());
        match open() {
            Ok(d) => {
                self.device = Some(d);
                self.problem = None;
                true
            }
            Err(e) => {
                self.problem = Some(e.to_string());
                false
            }
        }
    }

    /// Drops the device: it is lost.
    pub fn lose(&mut self, why: &DriverError) {
        self.device = None;
        self.problem = Some(why.to_string());
    }

    /// The fault to report while the device is down.
    pub fn down_fault(&self) -> Option<String> {
        Some(self.problem.clone().unwrap_or_else(|| "not connected".into()))
    }
}
