//! `garmentflow monitor` driven in a pseudo-terminal, as an operator at a second terminal would:
//! it draws a running simulated cell (its tree with the running leaf, the arm), and its keys
//! pause, resume and stop the cell; `q` quits.

use std::io::{Read, Write};
use std::num::NonZeroU16;
use std::os::fd::{FromRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

/// A pseudo-terminal of `cols` × `rows`: the master end, and the slave end for a child.
fn pty(cols: u16, rows: u16) -> (std::fs::File, OwnedFd) {
    // SAFETY: plain libc calls on descriptors this function owns; every result is checked.
    unsafe {
        let master = libc::posix_openpt(libc::O_RDWR | libc::O_NOCTTY);
        assert!(master >= 0, "posix_openpt: {}", std::io::Error::last_os_error());
        assert_eq!(libc::grantpt(master), 0, "grantpt");
        assert_eq!(libc::unlockpt(master), 0, "unlockpt");
        let mut name = [0 as libc::c_char; 128];
        assert_eq!(libc::ptsname_r(master, name.as_mut_ptr(), name.len()), 0, "ptsname_r");
        let slave = libc::open(name.as_ptr(), libc::O_RDWR | libc::O_NOCTTY);
        assert!(slave >= 0, "open the slave: {}", std::io::Error::last_os_error());
        let size = libc::winsize { ws_row: rows, ws_col: cols, ws_xpixel: 0, ws_ypixel: 0 };
        assert_eq!(libc::ioctl(slave, libc::TIOCSWINSZ, &size), 0, "TIOCSWINSZ");
        (std::fs::File::from_raw_fd(master), OwnedFd::from_raw_fd(slave))
    }
}

/// `garmentflow cell status --cell <cell> --json`: its exit code and the phase.
fn phase(cell: &str) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .args(["cell", "status", "--cell", cell, "--json"])
        .output()
        .unwrap();
    let reply: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null);
    (out.status.code().unwrap_or(-1), reply["status"]["phase"].as_str().unwrap_or_default().to_string())
}

/// Waits up to `within` for `done`, polling; whether it came.
fn wait_for(within: Duration, mut done: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    while !done() {
        if start.elapsed() > within {
            return false;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    true
}

#[test]
fn the_monitor_shows_a_running_cell_and_its_keys_pause_resume_and_stop_it() {
    let cell = format!("test-monitor-{}", std::process::id());
    let flow = repo().join("dataflow.sim.yml");
    let hsv = repo().join("config/regions/collar.yaml");
    // Killed if the test fails before it ends.
    struct Run(std::process::Child);
    impl Drop for Run {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let mut run = Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .args(["sim", "run", "--dataflow", flow.to_str().unwrap(), "--profile", hsv.to_str().unwrap()])
        .args(["--without", "viz", "--seconds", "120", "--settle", "1", "--cell", &cell])
        .current_dir(repo())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map(Run)
        .unwrap();
    assert!(wait_for(Duration::from_secs(120), || phase(&cell).0 == 0), "the cell never answered");

    let (mut master, slave) = pty(120, 40);
    let mut monitor = Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .args(["monitor", "--cell", &cell])
        .stdin(Stdio::from(slave.try_clone().unwrap()))
        .stdout(Stdio::from(slave.try_clone().unwrap()))
        .stderr(Stdio::from(slave))
        .spawn()
        .map(Run)
        .unwrap();
    // The terminal the monitor draws on, as a terminal would show it (ratatui redraws only the
    // cells that changed, so the raw stream is no text to search).
    let terminal =
        Arc::new(Mutex::new(vt100::Parser::new(NonZeroU16::new(40).unwrap(), NonZeroU16::new(120).unwrap(), 0)));
    let reader = {
        let terminal = terminal.clone();
        let mut master = master.try_clone().unwrap();
        std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            // Ends when the monitor exits and the slave closes (EIO).
            while let Ok(n @ 1..) = master.read(&mut buf) {
                terminal.lock().unwrap().process(&buf[..n]);
            }
        })
    };
    let screen = || terminal.lock().unwrap().screen().contents();
    let seen = |text: &str| screen().contains(text);
    assert!(
        wait_for(Duration::from_secs(30), || seen(" tree ") && seen("joints (deg)") && seen("attempt")),
        "no drawn view:\n{}",
        screen()
    );
    let marked = || screen().lines().any(|l| l.trim_start_matches('│').starts_with("> "));
    assert!(wait_for(Duration::from_secs(60), marked), "no running leaf marked:\n{}", screen());

    master.write_all(b"p").unwrap();
    assert!(wait_for(Duration::from_secs(10), || phase(&cell).1 == "paused"), "no pause from the key: {}", screen());
    assert!(wait_for(Duration::from_secs(10), || seen("pause: done")), "no pause on the screen: {}", screen());
    master.write_all(b"r").unwrap();
    assert!(wait_for(Duration::from_secs(10), || phase(&cell).1 == "running"), "no resume from the key: {}", screen());
    master.write_all(b"s").unwrap();
    assert!(wait_for(Duration::from_secs(10), || seen("press s again")), "no stop confirmation asked:\n{}", screen());
    assert_eq!(phase(&cell).1, "running", "one `s` stops nothing");
    master.write_all(b"s").unwrap();
    assert!(wait_for(Duration::from_secs(10), || phase(&cell).1 == "halted"), "no stop from the key: {}", screen());
    assert!(wait_for(Duration::from_secs(10), || seen("halted")), "no halted on the screen: {}", screen());
    master.write_all(b"q").unwrap();
    let start = Instant::now();
    let status = loop {
        if let Some(s) = monitor.0.try_wait().unwrap() {
            break s;
        }
        assert!(start.elapsed() < Duration::from_secs(10), "the monitor did not quit on `q`");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success(), "the monitor exits 0 on `q`: {status:?}");
    drop(master);
    let _ = reader.join();
    assert!(run.0.wait().unwrap().success(), "the stopped run ends");
    // The terminal was given back: the monitor left the alternate screen it drew on.
    assert!(!terminal.lock().unwrap().screen().alternate_screen(), "the alternate screen was not left");
}

#[test]
fn the_monitor_of_a_cell_that_is_not_running_says_so() {
    let out = Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .args(["monitor", "--cell", &format!("nobody-{}", std::process::id())])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no cell named `nobody-"), "{err}");
}
