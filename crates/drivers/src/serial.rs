//! A serial line opened raw at a given baud rate, with line reads bounded by a deadline
//! (termios and poll from libc; no other dependency).

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;
use std::time::{Duration, Instant};

use crate::error::DriverError;

fn baud_constant(baud: u32) -> Option<libc::speed_t> {
    Some(match baud {
        9600 => libc::B9600,
        19200 => libc::B19200,
        38400 => libc::B38400,
        57600 => libc::B57600,
        115200 => libc::B115200,
        230400 => libc::B230400,
        460800 => libc::B460800,
        921600 => libc::B921600,
        _ => return None,
    })
}

/// Puts a terminal into raw mode (no echo, no line editing, 8N1) at `baud`.
pub(crate) fn make_raw(file: &File, baud: u32) -> Result<(), String> {
    let speed = baud_constant(baud).ok_or_else(|| format!("baud rate {baud} is not supported"))?;
    let fd = file.as_raw_fd();
    // SAFETY: `fd` is an open descriptor owned by `file`; `t` is a plain C struct filled by
    // tcgetattr before it is read.
    unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        if libc::tcgetattr(fd, &mut t) != 0 {
            return Err(format!("not a terminal: {}", std::io::Error::last_os_error()));
        }
        libc::cfmakeraw(&mut t);
        t.c_cflag |= libc::CLOCAL | libc::CREAD;
        if libc::cfsetispeed(&mut t, speed) != 0 || libc::cfsetospeed(&mut t, speed) != 0 {
            return Err(format!("cannot set {baud} baud"));
        }
        if libc::tcsetattr(fd, libc::TCSANOW, &t) != 0 {
            return Err(format!("cannot configure the line: {}", std::io::Error::last_os_error()));
        }
    }
    Ok(())
}

/// Waits until `file` is readable or `timeout` passes; `Err` when the other end hung up.
pub(crate) fn wait_readable(file: &File, timeout: Duration) -> Result<bool, DriverError> {
    let mut p = libc::pollfd { fd: file.as_raw_fd(), events: libc::POLLIN, revents: 0 };
    let ms = timeout.as_millis().min(i32::MAX as u128) as i32;
    // SAFETY: one valid pollfd for the duration of the call.
    let n = unsafe { libc::poll(&mut p, 1, ms) };
    if n < 0 {
        let e = std::io::Error::last_os_error();
        return if e.kind() == std::io::ErrorKind::Interrupted {
            Ok(false)
        } else {
            Err(DriverError::Disconnected(e.to_string()))
        };
    }
    if n > 0 && p.revents & libc::POLLIN == 0 && p.revents & (libc::POLLHUP | libc::POLLERR | libc::POLLNVAL) != 0 {
        return Err(DriverError::Disconnected("the line hung up".into()));
    }
    Ok(n > 0 && p.revents & libc::POLLIN != 0)
}

/// A line-oriented serial port.
pub struct SerialLine {
    file: File,
    pending: Vec<u8>,
    name: String,
}

impl SerialLine {
    /// Opens `device` raw at `baud`.
    pub fn open(device: &Path, baud: u32) -> Result<Self, DriverError> {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(libc::O_NOCTTY)
            .open(device)
            .map_err(|e| DriverError::Connect(format!("{}: {e}", device.display())))?;
        make_raw(&file, baud).map_err(|e| DriverError::Connect(format!("{}: {e}", device.display())))?;
        Ok(Self { file, pending: Vec::new(), name: device.display().to_string() })
    }

    /// Writes one line (a `\n` is added).
    pub fn write_line(&mut self, line: &str) -> Result<(), DriverError> {
        let mut bytes = line.as_bytes().to_vec();
        bytes.push(b'\n');
        self.file.write_all(&bytes).map_err(|e| DriverError::Disconnected(format!("{}: {e}", self.name)))
    }

    /// Reads one line (without its `\n`, `\r` dropped) before `timeout` passes.
    pub fn read_line(&mut self, timeout: Duration) -> Result<String, DriverError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(i) = self.pending.iter().position(|&b| b == b'\n') {
                let line: Vec<u8> = self.pending.drain(..=i).collect();
                return Ok(String::from_utf8_lossy(&line).trim_end_matches(['\n', '\r']).to_string());
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(DriverError::Timeout(format!("{}: no reply within {} ms", self.name, timeout.as_millis())));
            }
            if wait_readable(&self.file, left)? {
                let mut buf = [0u8; 256];
                match self.file.read(&mut buf) {
                    Ok(0) => return Err(DriverError::Disconnected(format!("{}: end of file", self.name))),
                    Ok(n) => self.pending.extend_from_slice(&buf[..n]),
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                    Err(e) => return Err(DriverError::Disconnected(format!("{}: {e}", self.name))),
                }
            }
        }
    }

    /// Drops whatever arrived unasked.
    pub fn discard_input(&mut self) {
        self.pending.clear();
        while matches!(wait_readable(&self.file, Duration::ZERO), Ok(true)) {
            let mut buf = [0u8; 256];
            if !matches!(self.file.read(&mut buf), Ok(n) if n > 0) {
                break;
            }
        }
    }
}
