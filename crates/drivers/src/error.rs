//! Driver errors: what went wrong with the connection or the peer, in one line.

use std::fmt;

/// Why a driver call failed.
#[derive(Debug, Clone, PartialEq)]
pub enum DriverError {
    /// The device could not be reached or opened.
    Connect(String),
    /// The connection was lost.
    Disconnected(String),
    /// The device did not answer in time.
    Timeout(String),
    /// The device answered something the protocol does not allow.
    Protocol(String),
    /// The device refused the command, or the command cannot be expressed.
    Refused(String),
}

impl DriverError {
    /// Maps an I/O error on `what` (a timeout stays a timeout).
    pub(crate) fn io(what: &'static str) -> impl Fn(std::io::Error) -> DriverError {
        move |e| match e.kind() {
            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut => {
                DriverError::Timeout(format!("{what}: {e}"))
            }
            _ => DriverError::Disconnected(format!("{what}: {e}")),
        }
    }
}

impl fmt::Display for DriverError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DriverError::Connect(m) => write!(f, "cannot connect: {m}"),
            DriverError::Disconnected(m) => write!(f, "disconnected: {m}"),
            DriverError::Timeout(m) => write!(f, "timeout: {m}"),
            DriverError::Protocol(m) => write!(f, "protocol error: {m}"),
            DriverError::Refused(m) => write!(f, "refused: {m}"),
        }
    }
}

impl std::error::Error for DriverError {}
