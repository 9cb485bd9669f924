//! The whole of `dataflow.yml` under the real dora CLI, with the protocol peers in place of the
//! hardware: one recorded frame (looping) in place of the D435i, `garmentflow peer ur` for the
//! controller and `garmentflow peer gripper` for the gripper firmware. The scene does not change
//! when the arm lifts, so every lift-check sees the collar still on the table: the tree must go
//! through perceive → pre-grasp → insert → grasp → lift → lift-check, recover, retry, and give up
//! after its attempts, and it must say why.

#[path = "support/dora.rs"]
mod support;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use dora_node_api::Parameter;
use garmentflow_nodes::recording::read_recording;
use serde_yaml::Value;
use support::{in_order, repo, run_dora, visited, write_with_recorder};

/// A running peer and the lines it printed (`key value`).
struct Peer {
    child: Child,
    lines: Vec<(String, String)>,
}

impl Peer {
    fn start(args: &[&str], lines: usize) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_garmentflow"))
            .args(args)
            .current_dir(repo())
            .stdin(Stdio::null()) // the peer serves on whatever its standard input
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let lines = (0..lines)
            .map(|_| {
                let mut l = String::new();
                out.read_line(&mut l).unwrap();
                let (k, v) = l.trim().split_once(' ').unwrap_or_else(|| panic!("peer said `{l}`"));
                (k.to_string(), v.to_string())
            })
            .collect();
        Self { child, lines }
    }

    fn get(&self, key: &str) -> &str {
        &self.lines.iter().find(|(k, _)| k == key).unwrap().1
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill(); // a peer serves until killed
        let _ = self.child.wait();
    }
}

/// `dataflow.yml` run from the test binary, with the peers, the recorded camera and a recorder.
fn dataflow(dir: &Path, ur: &Peer, gripper: &Peer) -> PathBuf {
    let root = repo();
    let port = |k: &str| ur.get(k).rsplit_once(':').unwrap().1.to_string();
    let robot = std::fs::read_to_string(root.join("config/robot.yaml"))
        .unwrap()
        .replace("host: 192.168.1.10", "host: 127.0.0.1")
        .replace("script_port: 30002", &format!("script_port: {}", port("script")))
        .replace("rtde_port: 30004", &format!("rtde_port: {}", port("rtde")))
        .replace("safety: safety.yaml", &format!("safety: {}", root.join("config/safety.yaml").display()));
    std::fs::write(dir.join("robot.yaml"), robot).unwrap();
    std::fs::write(
        dir.join("gripper.yaml"),
        // A loaded machine (the suite runs beside it) can delay the pty by more than 300 ms.
        format!("device: {}\nbaud: 115200\ntimeout_ms: 1000\n", gripper.get("device")),
    )
    .unwrap();
    let executive = std::fs::read_to_string(root.join("config/executive.yaml"))
        .unwrap()
        .replace("attempts: 3", "attempts: 2")
        .replace("tree: ../behaviors", &format!("tree: {}/behaviors", root.display()))
        .replace("safety: safety.yaml", &format!("safety: {}", root.join("config/safety.yaml").display()));
    std::fs::write(dir.join("executive.yaml"), executive).unwrap();

    let bin = env!("CARGO_BIN_EXE_garmentflow");
    // One frame, looping: the scene never changes.
    let scenes = root.join("tests/recordings/tilted");
    // The peg camera sees an empty peg (a recorded frame of a shirt that slid off).
    let peg_frames = dir.join("peg");
    std::fs::create_dir_all(peg_frames.join("depth")).unwrap();
    std::fs::copy(root.join("operators/hang-check/tests/data/fallen.png"), peg_frames.join("depth/000000.png"))
        .unwrap();
    let doc: Value = serde_yaml::from_str(&std::fs::read_to_string(root.join("dataflow.yml")).unwrap()).unwrap();
    let mut nodes = doc["nodes"].as_sequence().unwrap().clone();
    for node in &mut nodes {
        let m = node.as_mapping_mut().unwrap();
        m.remove("build");
        if m.get("id").and_then(Value::as_str) == Some("peg-camera") {
            m.remove("env");
            let args = format!(
                "node camera --frames {} --camera {} --loop",
                peg_frames.display(),
                root.join("config/peg_camera.yaml").display()
            );
            m.insert("args".into(), args.into());
            m.insert("path".into(), bin.into());
            continue;
        }
        if m.get("id").and_then(Value::as_str) == Some("hang-check") {
            let env = m.get_mut("env").and_then(Value::as_mapping_mut).unwrap();
            for (key, file) in
                [("GARMENTFLOW_CAMERA", "peg_camera.yaml"), ("GARMENTFLOW_HANG_CHECK", "hang_check.yaml")]
            {
                env.insert(key.into(), root.join("config").join(file).display().to_string().into());
            }
            m.insert("path".into(), bin.into());
            continue;
        }
        if m.get("id").and_then(Value::as_str) == Some("camera") {
            m.remove("env");
            let args = format!(
                "node camera --frames {} --camera {} --loop",
                scenes.display(),
                scenes.join("camera.yaml").display()
            );
            m.insert("args".into(), args.into());
            m.insert("inputs".into(), serde_yaml::from_str("{tick: dora/timer/millis/200}").unwrap());
        }
        m.insert("path".into(), bin.into());
        if let Some(env) = m.get_mut("env").and_then(Value::as_mapping_mut) {
            for (key, path) in [
                ("GARMENTFLOW_PROFILE", root.join("config/regions/collar.yaml")),
                ("GARMENTFLOW_CAMERA", scenes.join("camera.yaml")),
                ("GARMENTFLOW_EXECUTIVE", dir.join("executive.yaml")),
                ("GARMENTFLOW_ROBOT", dir.join("robot.yaml")),
                ("GARMENTFLOW_GRIPPER", dir.join("gripper.yaml")),
            ] {
                if env.contains_key(key) {
                    env.insert(key.into(), path.display().to_string().into());
                }
            }
        }
    }
    write_with_recorder(nodes, dir, &["executive/status", "robot/state"], "dataflow.yml")
}

#[test]
fn the_hardware_dataflow_runs_the_tree_against_the_protocol_peers() {
    let dir = std::env::temp_dir().join(format!("gf-dora-cell-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ur = Peer::start(&["peer", "ur"], 2);
    let gripper = Peer::start(&["peer", "gripper", "--object-width", "0.003"], 1);
    let flow = dataflow(&dir, &ur, &gripper);
    let logs = run_dora(&flow, &dir, "45s");

    let messages = read_recording(&dir.join("run.mcap")).unwrap();
    let text = |m: &dora_node_api::MetadataParameters, k: &str| match m.get(k) {
        Some(Parameter::String(s)) => s.clone(),
        _ => String::new(),
    };
    let statuses: Vec<_> = messages.iter().filter(|m| m.topic == "executive/status").collect();
    assert!(!statuses.is_empty(), "no status recorded:\n{logs}");
    let visited = visited(&statuses);
    let mut max_attempt = 0;
    for s in &statuses {
        if let Some(Parameter::Integer(a)) = s.metadata.get("attempt") {
            max_attempt = max_attempt.max(*a);
        }
    }
    let mut failures: Vec<String> = Vec::new();
    for s in &statuses {
        let f = format!("{}: {}", text(&s.metadata, "failed_node"), text(&s.metadata, "last_failure"));
        if failures.last() != Some(&f) {
            failures.push(f);
        }
    }
    let last = statuses.last().unwrap();
    let phase = text(&last.metadata, "phase");
    let attempt_order =
        ["Perceive", "PreGrasp", "Insert", "Grasp", "Lift", "RegionLeftTable", "OpenToRetry", "RetreatHome"];
    let at = in_order(&visited, &attempt_order);
    assert_eq!(
        at,
        attempt_order.len(),
        "the first attempt's nodes in order; visited {visited:?}, failures {failures:?}"
    );
    assert_eq!(max_attempt, 2, "a second attempt ran; visited {visited:?}");
    assert_eq!(phase, "failed", "visited {visited:?}, last failure {:?}", text(&last.metadata, "last_failure"));
    assert_eq!(text(&last.metadata, "failed_node"), "GiveUp");
    let slipped =
        statuses.iter().any(|s| text(&s.metadata, "last_failure").starts_with("slipped: the region is still at"));
    assert!(slipped, "the lift-check saw the collar still on the table");
    // The arm moved through the driver: command ids rose and the arm was busy in between.
    let states: Vec<_> = messages.iter().filter(|m| m.topic == "robot/state").collect();
    let ids: Vec<i64> = states
        .iter()
        .filter_map(|s| match s.metadata.get("command_id") {
            Some(Parameter::Integer(i)) => Some(*i),
            _ => None,
        })
        .collect();
    assert!(ids.windows(2).all(|w| w[0] <= w[1]) && *ids.last().unwrap() >= 8, "command ids {:?}", ids.last());
    assert!(states.iter().any(|s| matches!(s.metadata.get("busy"), Some(Parameter::Bool(true)))));
    std::fs::remove_dir_all(&dir).unwrap();
}
