//! A gripper firmware peer on a pseudo-terminal: it answers the line protocol of
//! [`crate::gripper`] and moves its fingers at a fixed speed, stalling at the object's width when
//! one is between them. It can be muted (no replies) or hung up to test timeouts and disconnects.

use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::FromRawFd;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

use crate::serial::{make_raw, wait_readable};

/// Finger speed, metres per second.
const SPEED: f64 = 0.05;
/// Widest opening, metres.
const MAX_WIDTH: f64 = 0.085;

struct Fingers {
    width: f64,
    target: f64,
    command_id: u64,
    /// An object between the fingers of this width stops them.
    object: Option<f64>,
    at: Instant,
    requests: Vec<String>,
}

impl Fingers {
    fn advance(&mut self) {
        let dt = self.at.elapsed().as_secs_f64();
        self.at = Instant::now();
        let stop = match self.object {
            Some(o) if self.target < o && self.width >= o => o,
            _ => self.target,
        };
        let step = SPEED * dt;
        self.width =
            if (stop - self.width).abs() <= step { stop } else { self.width + step * (stop - self.width).signum() };
    }

    fn busy(&self) -> bool {
        let stop = match self.object {
            Some(o) if self.target < o && self.width >= o => o,
            _ => self.target,
        };
        (self.width - stop).abs() > 1e-9
    }

    fn answer(&mut self, line: &str) -> String {
        self.advance();
        self.requests.push(line.to_string());
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["STATUS"] => {
                format!("STATE {} {:.2} {} -", self.command_id, self.width * 1000.0, self.busy() as u8)
            }
            ["MOVE", id, width, force] => match (id.parse::<u64>(), width.parse::<f64>(), force.parse::<f64>()) {
                (Ok(id), Ok(w), Ok(f)) if (0.0..=MAX_WIDTH * 1000.0).contains(&w) && f > 0.0 => {
                    self.command_id = id;
                    self.target = w / 1000.0;
                    format!("OK {id}")
                }
                (Ok(id), _, _) => format!("ERR {id} width or force out of range"),
                _ => "ERR 0 malformed MOVE".into(),
            },
            ["STOP", id] => match id.parse::<u64>() {
                Ok(id) => {
                    self.command_id = id;
                    self.target = self.width;
                    format!("OK {id}")
                }
                Err(_) => "ERR 0 malformed STOP".into(),
            },
            _ => "ERR 0 unknown command".into(),
        }
    }
}

/// A running firmware peer. Dropping it hangs up the line.
pub struct GripperPeer {
    /// The device path the driver opens.
    pub device: PathBuf,
    fingers: Arc<Mutex<Fingers>>,
    muted: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
    master: Arc<Mutex<Option<File>>>,
}

fn open_pty() -> std::io::Result<(File, PathBuf)> {
    // SAFETY: plain libc calls on a descriptor we own; ptsname_r writes at most `buf.len()` bytes.
    unsafe {
        let fd = libc::posix_openpt(libc::O_RDWR | libc::O_NOCTTY);
        if fd < 0 {
            return Err(std::io::Error::last_os_error());
        }
        let master = File::from_raw_fd(fd);
        if libc::grantpt(fd) != 0 || libc::unlockpt(fd) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        let mut buf = [0 as libc::c_char; 128];
        if libc::ptsname_r(fd, buf.as_mut_ptr(), buf.len()) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        let name = std::ffi::CStr::from_ptr(buf.as_ptr()).to_string_lossy().into_owned();
        Ok((master, PathBuf::from(name)))
    }
}

impl GripperPeer {
    /// Starts a peer with the fingers open; `object` is the width of what lies between them.
    pub fn start(object: Option<f64>) -> std::io::Result<Self> {
        let (master, device) = open_pty()?;
        make_raw(&master, 115200).map_err(std::io::Error::other)?;
        let fingers = Arc::new(Mutex::new(Fingers {
            width: MAX_WIDTH,
            target: MAX_WIDTH,
            command_id: 0,
            object,
            at: Instant::now(),
            requests: Vec::new(),
        }));
        let peer = Self {
            device,
            fingers,
            muted: Arc::new(AtomicBool::new(false)),
            stop: Arc::new(AtomicBool::new(false)),
            master: Arc::new(Mutex::new(Some(master))),
        };
        peer.spawn();
        Ok(peer)
    }

    fn spawn(&self) {
        let (fingers, muted, stop, master) =
            (Arc::clone(&self.fingers), Arc::clone(&self.muted), Arc::clone(&self.stop), Arc::clone(&self.master));
        thread::spawn(move || {
            let mut pending = Vec::new();
            while !stop.load(Ordering::Relaxed) {
                let Ok(mut guard) = master.lock() else { return };
                let Some(file) = guard.as_mut() else { return };
                // The slave side may not be open yet (or was closed): poll reports a hang-up then.
                match wait_readable(file, Duration::from_millis(5)) {
                    Ok(true) => {}
                    Ok(false) => {
                        // Let `hang_up` take the lock (std's mutex is not fair).
                        drop(guard);
                        thread::sleep(Duration::from_millis(1));
                        continue;
                    }
                    Err(_) => {
                        drop(guard);
                        thread::sleep(Duration::from_millis(5));
                        continue;
                    }
                }
                let mut buf = [0u8; 256];
                let n = match file.read(&mut buf) {
                    Ok(n) => n,
                    Err(_) => continue,
                };
                pending.extend_from_slice(&buf[..n]);
                while let Some(i) = pending.iter().position(|&b| b == b'\n') {
                    let line: Vec<u8> = pending.drain(..=i).collect();
                    let line = String::from_utf8_lossy(&line).trim().to_string();
                    let reply = fingers.lock().map(|mut f| f.answer(&line)).unwrap_or_default();
                    if !muted.load(Ordering::Relaxed) {
                        let _ = file.write_all(format!("{reply}\n").as_bytes());
                    }
                }
            }
        });
    }

    /// Stops (or resumes) answering.
    pub fn mute(&self, muted: bool) {
        self.muted.store(muted, Ordering::Relaxed);
    }

    /// Closes the line, as an unplugged cable would.
    pub fn hang_up(&self) {
        if let Ok(mut m) = self.master.lock() {
            m.take();
        }
    }

    /// The finger opening now, metres.
    pub fn width(&self) -> f64 {
        self.fingers
            .lock()
            .map(|mut f| {
                f.advance();
                f.width
            })
            .unwrap_or_default()
    }

    /// Every request line received.
    pub fn requests(&self) -> Vec<String> {
        self.fingers.lock().map(|f| f.requests.clone()).unwrap_or_default()
    }
}

impl Drop for GripperPeer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        self.hang_up();
    }
}
