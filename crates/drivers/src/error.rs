//! Driver errors: what went wrong with the connection or the peer, in one line.

/// Why a driver call failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DriverError {
    /// The device could not be reached or opened.
    #[error("cannot connect: {0}")]
    Connect(String),
    /// The connection was lost.
    #[error("disconnected: {0}")]
    Disconnected(String),
    /// The device did not answer in time.
    #[error("timeout: {0}")]
    Timeout(String),
    /// The device answered something the protocol does not allow.
    #[error("protocol error: {0}")]
    Protocol(String),
    /// The device refused the command, or the command cannot be expressed.
    #[error("refused: {0}")]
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
