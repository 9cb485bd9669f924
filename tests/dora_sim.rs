//! The whole of `dataflow.sim.yml` under the real dora CLI: the simulated cell (a folded shirt),
//! the real perception (here HSV on the rendered blue collar, whose run is the same on every
//! machine; the file's learned segmenter is `tests/lockstep.rs`'s), the behaviour tree and
//! MuJoCo physics.
//! The tree must run through the grasp, the lift-check, the hang and the hang check, the physics
//! must agree that the collar was grasped and lifted 0.4 m, the tree's verdict on the hang must be
//! the physics' (`succeeded` with the shirt on the peg, or the fall seen when it slid off: under
//! dora the run is real time, so not the same every time), and the visual log must hold the run.
//! An operator pauses the carry through the control plane (iceoryx2) for 2 s and resumes it.

#[path = "support/dora.rs"]
mod support;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use dora_node_api::Parameter;
use garmentflow_nodes::control::{ControlClient, Request};
use garmentflow_nodes::recording::read_recording;
use serde_yaml::Value;
use support::{in_order, repo, run_dora, visited, write_with_recorder};

/// `dataflow.sim.yml` run from the test binary, with absolute configuration paths, a recorder,
/// and the executive's control plane named `cell`.
fn dataflow(dir: &Path, cell: &str) -> PathBuf {
    let root = repo();
    let bin = env!("CARGO_BIN_EXE_garmentflow");
    let doc: Value = serde_yaml::from_str(&std::fs::read_to_string(root.join("dataflow.sim.yml")).unwrap()).unwrap();
    let mut nodes = doc["nodes"].as_sequence().unwrap().clone();
    for node in &mut nodes {
        let m = node.as_mapping_mut().unwrap();
        m.remove("build");
        m.insert("path".into(), bin.into());
        if m.get("id").and_then(Value::as_str) == Some("executive") {
            let env = m.get_mut("env").and_then(Value::as_mapping_mut).expect("the executive has an env");
            env.insert("GARMENTFLOW_CELL".into(), cell.into());
        }
        if let Some(env) = m.get_mut("env").and_then(Value::as_mapping_mut) {
            for (key, value) in env.iter_mut() {
                let rel = value.as_str().unwrap_or_default();
                if key.as_str() == Some("GARMENTFLOW_PROFILE") {
                    *value = root.join("config/regions/collar.yaml").display().to_string().into();
                } else if key.as_str().is_some_and(|k| k != "GARMENTFLOW_SCENARIO") && rel.starts_with("config/") {
                    *value = root.join(rel).display().to_string().into();
                }
            }
        }
    }
    write_with_recorder(nodes, dir, &["executive/status", "sim/outcome"], "dataflow.sim.yml")
}

#[test]
fn the_simulated_cell_runs_the_grasp_lift_and_hang_with_the_real_perception_and_tree() {
    let dir = std::env::temp_dir().join(format!("gf-dora-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cell = format!("test-dora-sim-{}", std::process::id());
    let flow = dataflow(&dir, &cell);
    let operator = std::thread::spawn(move || pause_the_carry(&cell));
    // The tree takes ~30 s of simulated time to its verdict (6 s of it the hang check's wait, 2 s
    // the operator's pause); the margin is for a loaded machine.
    let logs = run_dora(&flow, &dir, "75s");
    let phases = operator.join().unwrap().unwrap_or_else(|e| panic!("the operator: {e}\n{logs}"));
    assert_eq!(phases, ["paused", "paused", "running"], "after pause, 2 s later, after resume");

    let messages = read_recording(&dir.join("run.mcap")).unwrap();
    let statuses: Vec<_> = messages.iter().filter(|m| m.topic == "executive/status").collect();
    let visited = visited(&statuses);
    let order = [
        "Perceive",
        "PreGrasp",
        "Insert",
        "Grasp",
        "Lift",
        "RegionLeftTable",
        "ToWaypoint",
        "OverHook",
        "OntoHook",
        "Release",
        "Retreat",
        "BackOverRod",
        "ReturnHome",
        "LetItHang",
    ];
    let at = in_order(&visited, &order);
    assert_eq!(at, order.len(), "the tree's nodes in order; visited {visited:?}\n{logs}");
    let phase = |m: &dora_node_api::MetadataParameters| match m.get("phase") {
        Some(Parameter::String(s)) => s.clone(),
        _ => String::new(),
    };
    let paused = statuses.iter().filter(|s| phase(&s.metadata) == "paused").count();
    assert!(paused >= 20, "the executive reported the pause for 2 s at 20 Hz: {paused} statuses");
    let failures: Vec<String> = statuses
        .iter()
        .filter_map(|s| match s.metadata.get("last_failure") {
            Some(Parameter::String(f)) if !f.is_empty() => Some(f.clone()),
            _ => None,
        })
        .fold(Vec::new(), |mut all, f| {
            if all.last() != Some(&f) {
                all.push(f);
            }
            all
        });
    // The physics' own account: the collar was held between the pads and lifted 0.4 m.
    let outcomes: Vec<_> = messages.iter().filter(|m| m.topic == "sim/outcome").collect();
    let flag = |m: &dora_node_api::MetadataParameters, k: &str| matches!(m.get(k), Some(Parameter::Bool(true)));
    assert!(outcomes.iter().any(|o| flag(&o.metadata, "grasped")), "the sim never saw the collar lifted\n{logs}");
    let ended = phase(&statuses.last().unwrap().metadata);
    if ended == "succeeded" {
        // The tree's `succeeded` rests on the hang check: the physics must have the shirt on the peg.
        assert!(
            flag(&outcomes.last().unwrap().metadata, "hung"),
            "the tree succeeded, the shirt is not on the peg\n{logs}"
        );
    } else {
        // Otherwise the hang check saw the shirt slide off, and so did the physics: the status
        // that first reports the fall comes after an outcome with nothing on the peg.
        let fell = statuses.iter().find(|s| {
            matches!(s.metadata.get("last_failure"), Some(Parameter::String(f)) if f.starts_with("fell off the peg"))
        });
        let fell = fell.unwrap_or_else(|| panic!("ended {ended} without seeing a fall; failures {failures:?}\n{logs}"));
        let before = outcomes.iter().rev().find(|o| o.log_time <= fell.log_time).expect("an outcome before the fall");
        assert!(!flag(&before.metadata, "hung"), "the check saw a fall while the shirt was on the peg: {failures:?}");
    }
    // Outcomes are stamped with simulated time, which only moves forward.
    let times: Vec<f64> = outcomes
        .iter()
        .filter_map(|o| match o.metadata.get("sim_time") {
            Some(Parameter::Float(t)) => Some(*t),
            _ => None,
        })
        .collect();
    assert!(times.windows(2).all(|w| w[1] > w[0]) && times.len() > 100, "{} outcomes", times.len());

    // The visual log: a rerun recording of the run with the camera, perception, grasp, tool,
    // tree and physics, readable by rerun's own decoder.
    let entities = garmentflow_viz::recorded_entities(&dir.join("out/cell.rrd")).unwrap();
    for e in
        ["/world/camera/depth", "/world/camera/mask", "/world/grasp", "/world/tool", "/tree/status", "/sim/outcome"]
    {
        assert!(entities.contains(e), "{e} missing from out/cell.rrd: {entities:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The operator, from another thread as from another terminal: waits for the carry over the
/// rod, pauses it for 2 s, resumes. Returns the phase after each request.
fn pause_the_carry(cell: &str) -> Result<Vec<String>, String> {
    let start = Instant::now();
    let late =
        |what: &str| if start.elapsed() > Duration::from_secs(70) { Err(format!("no {what} in 70 s")) } else { Ok(()) };
    let client = loop {
        match ControlClient::connect(cell) {
            Ok(c) => break c,
            Err(_) => {
                late("control plane")?;
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    };
    let ask = |r: Request| client.request(r, Duration::from_secs(5)).map_err(|e| e.to_string());
    loop {
        let status = ask(Request::Status)?.status;
        if status.active.iter().any(|a| a == "OverHook") {
            break;
        }
        if matches!(status.phase.as_str(), "succeeded" | "failed") {
            return Err(format!("the task ended before the carry: {}", status.line()));
        }
        late("carry")?;
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut phases = vec![ask(Request::Pause)?.status.phase];
    std::thread::sleep(Duration::from_secs(2));
    phases.push(ask(Request::Status)?.status.phase);
    phases.push(ask(Request::Resume)?.status.phase);
    Ok(phases)
}
