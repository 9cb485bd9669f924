//! The control plane on a running simulated cell: `garmentflow sim run --cell NAME` serves the
//! executive's requests over iceoryx2, and `garmentflow cell …` from another process pauses the
//! carry, holds it, and resumes it; the task then ends as it would have, the garment on the peg.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

/// `garmentflow cell <action> --cell <cell> --json`: its exit code and the reply.
fn cell(action: &str, name: &str) -> (i32, serde_json::Value) {
    let out = Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .args(["cell", action, "--cell", name, "--json"])
        .output()
        .unwrap();
    let code = out.status.code().unwrap_or(-1);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let reply = serde_json::from_str(stdout.trim()).unwrap_or(serde_json::Value::Null);
    if reply.is_null() {
        return (code, serde_json::json!({ "stderr": String::from_utf8_lossy(&out.stderr) }));
    }
    (code, reply)
}

/// A child process killed if the test fails before it is waited for.
struct Run(Option<std::process::Child>);

impl Run {
    fn wait_with_output(mut self) -> std::process::Output {
        self.0.take().unwrap().wait_with_output().unwrap()
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        if let Some(mut child) = self.0.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// `garmentflow sim run` of the simulated cell (HSV on the blue collar, no visual log) serving
/// the control plane as `name`, with `args` and a transcript.
fn sim_run(name: &str, args: &[&str], transcript: &Path) -> Run {
    let flow = repo().join("dataflow.sim.yml");
    let hsv = repo().join("config/regions/collar.yaml");
    Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .args(["sim", "run", "--dataflow", flow.to_str().unwrap(), "--profile", hsv.to_str().unwrap()])
        .args(["--without", "viz", "--cell", name])
        .args(args)
        .arg("--transcript")
        .arg(transcript)
        .current_dir(repo())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map(|c| Run(Some(c)))
        .unwrap()
}

fn phase(reply: &serde_json::Value) -> &str {
    reply["status"]["phase"].as_str().unwrap_or_default()
}

#[test]
fn a_cell_that_is_not_running_is_a_clear_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .args(["cell", "status", "--cell", &format!("nobody-{}", std::process::id())])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no cell named `nobody-"), "{err}");
}

#[test]
fn an_operator_pauses_the_carry_the_arm_holds_still_and_the_resumed_task_hangs_the_garment() {
    let name = format!("test-pause-{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("gf-control-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let transcript = dir.join("transcript.jsonl");
    let run = sim_run(&name, &["--seconds", "90"], &transcript);

    // Wait for the carry across the rod: the garment held, high above the table; a watcher
    // follows the published status from the first answer on.
    let start = Instant::now();
    let mut watcher = None;
    loop {
        let (code, reply) = cell("status", &name);
        let active = reply["status"]["active"].as_array().cloned().unwrap_or_default();
        if code == 0 && watcher.is_none() {
            let w = Command::new(env!("CARGO_BIN_EXE_garmentflow"))
                .args(["cell", "watch", "--cell", &name, "--json"])
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap();
            watcher = Some(w);
        }
        if code == 0 && active.iter().any(|a| a == "OverHook") {
            break;
        }
        assert!(!matches!(phase(&reply), "succeeded" | "failed"), "ended before the carry: {reply}");
        assert!(start.elapsed() < Duration::from_secs(240), "no carry within 240 s: {reply}");
        std::thread::sleep(Duration::from_millis(20));
    }
    let (code, reply) = cell("pause", &name);
    assert_eq!((code, phase(&reply)), (0, "paused"), "{reply}");
    let (code, again) = cell("pause", &name);
    assert_eq!(code, 2, "a paused cell refuses a second pause: {again}");
    assert!(again["message"].as_str().unwrap().contains("cannot pause a task that is paused"), "{again}");
    std::thread::sleep(Duration::from_secs(2));
    let (code, reply) = cell("status", &name);
    assert_eq!((code, phase(&reply)), (0, "paused"), "{reply}");
    let (code, reply) = cell("resume", &name);
    assert_eq!((code, phase(&reply)), (0, "running"), "{reply}");

    let out = run.wait_with_output();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("succeeded"), "the resumed task ends as it would have: {stdout}");
    assert!(stdout.contains("hangs on the peg"), "and the physics agrees: {stdout}");
    let watched = watcher.unwrap().wait_with_output().unwrap();
    assert!(watched.status.success(), "the watcher ends with the task: {}", String::from_utf8_lossy(&watched.stderr));
    let phases: Vec<String> = String::from_utf8_lossy(&watched.stdout)
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["phase"].as_str().unwrap().to_string())
        .collect();
    let at = |p: &str| phases.iter().position(|x| x == p).unwrap_or_else(|| panic!("no {p} in {phases:?}"));
    assert!(at("running") < at("paused") && at("paused") < at("succeeded"), "{phases:?}");
    assert_eq!(phases.last().map(String::as_str), Some("succeeded"));

    // The transcript: the tick that paused sent one arm command, a stop (a tick's commands go
    // out before its status); the ticks after it that still said paused sent none, and the
    // arm's joints (once it came to rest) did not change.
    let text = std::fs::read_to_string(&transcript).unwrap();
    let mut phase = String::new();
    let mut tick_commands: Vec<String> = Vec::new();
    let mut pause_tick = None;
    let mut while_paused = Vec::new();
    let mut joints = Vec::new();
    for line in text.lines() {
        let m: serde_json::Value = serde_json::from_str(line).unwrap();
        let (node, output) = (m["node"].as_str().unwrap(), m["output"].as_str().unwrap());
        let text_of = |key: &str| m["metadata"][key].as_str().unwrap_or_default().to_string();
        match (node, output) {
            ("executive", "robot_command") => tick_commands.push(text_of("kind")),
            ("executive", "status") => {
                // A tick's commands belong to the status it sends after them.
                let now = if text_of("phase").contains("\"paused\"") { "paused" } else { "other" };
                let commands = std::mem::take(&mut tick_commands);
                if now == "paused" && phase != "paused" && pause_tick.is_none() {
                    pause_tick = Some(commands);
                } else if now == "paused" {
                    while_paused.extend(commands);
                }
                phase = now.to_string();
            }
            ("sim", "robot_state") if phase == "paused" => {
                joints.push(m["data"]["fnv1a"].as_str().unwrap().to_string())
            }
            _ => {}
        }
    }
    let pause_tick = pause_tick.expect("no paused status in the transcript");
    assert_eq!(pause_tick, ["String(\"stop\")"], "the pausing tick's arm commands");
    assert!(while_paused.is_empty(), "arm commands while paused: {while_paused:?}");
    assert!(joints.len() > 20, "the cell ran on while paused: {} arm states", joints.len());
    let still = &joints[3..];
    assert!(still.iter().all(|j| j == &still[0]), "the arm moved while paused");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `garmentflow cell <args…> --cell <cell> --json`, run in the repository (a relative profile
/// path is the asker's).
fn cell_in_repo(args: &[&str], name: &str) -> (i32, serde_json::Value) {
    let out = Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .arg("cell")
        .args(args)
        .args(["--cell", name, "--json"])
        .current_dir(repo())
        .output()
        .unwrap();
    let reply = serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim()).unwrap_or_else(
        |_| serde_json::json!({ "stderr": String::from_utf8_lossy(&out.stderr), "stdout": String::from_utf8_lossy(&out.stdout) }),
    );
    (out.status.code().unwrap_or(-1), reply)
}

#[test]
fn an_operator_switches_a_shirt_cell_to_the_waistband_and_perception_finds_nothing_from_then_on() {
    let name = format!("test-profile-{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("gf-profile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let transcript = dir.join("transcript.jsonl");
    let run = sim_run(&name, &["--seconds", "120", "--settle", "1"], &transcript);

    // Once the tree acts on the collar's perception (it found a grasp): pause, switch the
    // region, resume.
    let start = Instant::now();
    loop {
        let (code, reply) = cell("status", &name);
        let active = reply["status"]["active"].as_array().cloned().unwrap_or_default();
        if code == 0 && active.iter().any(|a| a == "PreGrasp") {
            break;
        }
        assert!(!matches!(phase(&reply), "succeeded" | "failed"), "ended before the grasp: {reply}");
        assert!(start.elapsed() < Duration::from_secs(240), "the cell never ran: {reply}");
        std::thread::sleep(Duration::from_millis(20));
    }
    let (code, reply) = cell("pause", &name);
    assert_eq!((code, phase(&reply)), (0, "paused"), "{reply}");
    // The tree's outline, every node with its UID in BT.CPP's order, as the monitor draws it.
    let (code, reply) = cell("tree", &name);
    let tree = reply["tree"].as_array().cloned().unwrap_or_default();
    assert!(code == 0 && tree.len() > 50, "{reply}");
    let uids: Vec<u64> = tree.iter().map(|n| n["uid"].as_u64().unwrap()).collect();
    assert_eq!(uids, (1..=tree.len() as u64).collect::<Vec<_>>(), "UIDs from 1 in tree order");
    assert_eq!((tree[0]["depth"].as_u64(), tree[1]["depth"].as_u64()), (Some(0), Some(1)));
    assert!(tree.iter().any(|n| n["name"] == "Perceive"), "{reply}");
    let (code, reply) = cell_in_repo(&["profile", "Cargo.toml"], &name);
    assert_eq!(code, 2, "a file that is no profile is refused: {reply}");
    assert!(reply["message"].as_str().unwrap().contains("cannot switch to"), "{reply}");
    // Regions to choose between must be segmented from the same image.
    let mixed = "config/regions/collar.yaml,config/regions/collar-learned.yaml";
    let (code, reply) = cell_in_repo(&["profile", mixed], &name);
    assert_eq!(code, 2, "{reply}");
    assert!(reply["message"].as_str().unwrap().contains("must be segmented from the same image"), "{reply}");
    let (code, reply) = cell_in_repo(&["profile", "config/regions/nowhere.yaml"], &name);
    assert_eq!(code, 1, "a file that does not exist never leaves the asker: {reply}");
    let (code, reply) = cell("status", &name);
    assert!(code == 0 && reply["status"]["profile"].is_null(), "the refusals changed nothing: {reply}");
    let (code, reply) = cell_in_repo(&["profile", "config/regions/waistband.yaml"], &name);
    assert_eq!(code, 0, "{reply}");
    let waistband = repo().join("config/regions/waistband.yaml").display().to_string();
    assert_eq!(reply["status"]["profile"].as_str(), Some(waistband.as_str()), "{reply}");
    // The cell keeps running while paused: its perception nodes take the switch at their next frame.
    std::thread::sleep(Duration::from_secs(1));
    let (code, reply) = cell("resume", &name);
    assert_eq!((code, phase(&reply)), (0, "running"), "{reply}");
    std::thread::sleep(Duration::from_secs(3));
    let (code, reply) = cell("stop", &name);
    assert_eq!((code, phase(&reply)), (0, "halted"), "{reply}");
    assert_eq!(reply["status"]["cell"].as_str(), Some(name.as_str()), "the reply names the cell: {reply}");

    let out = run.wait_with_output();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stdout.contains("tree halted"), "the run ends with the stop: {stdout}");
    assert!(stderr.contains("segmenter: region profile now"), "{stderr}");

    // The grasp poses: found on the collar before the pause, none (every frame a `no_grasp`)
    // once the tree ran again.
    let text = std::fs::read_to_string(&transcript).unwrap();
    let (mut state, mut before, mut after) = ("running", Vec::new(), Vec::new());
    for line in text.lines() {
        let m: serde_json::Value = serde_json::from_str(line).unwrap();
        match (m["node"].as_str().unwrap(), m["output"].as_str().unwrap()) {
            ("executive", "status") => {
                let phase = m["metadata"]["phase"].as_str().unwrap_or_default();
                state = match (state, phase.contains("\"paused\"")) {
                    ("running", true) => "paused",
                    ("paused", false) => "resumed",
                    (s, _) => s,
                };
            }
            ("pose", "grasp_pose") => {
                let found = m["metadata"].get("no_grasp").is_none();
                match state {
                    "running" => before.push(found),
                    "resumed" => after.push(found),
                    _ => {}
                }
            }
            _ => {}
        }
    }
    assert!(before.iter().any(|&f| f), "the collar was found before the switch: {before:?}");
    assert!(after.len() >= 10, "perception ran on after the switch: {} frames", after.len());
    assert!(after.iter().all(|&f| !f), "a grasp found after the switch to the waistband: {after:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
