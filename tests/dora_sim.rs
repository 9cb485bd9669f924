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
use garmentflow_nodes::control::{ControlClient, Request, StageWatch, TapWatch};
use garmentflow_nodes::recording::read_recording;
use garmentflow_nodes::runtime::StageReport;
use support::{in_order, repo, run_dora_in_cell, sim_nodes, visited, write_with_recorder};

/// `dataflow.sim.yml` run from the test binary with a recorder of `topics` (the cell's name
/// comes from the environment of `dora run`).
fn dataflow(dir: &Path, topics: &[&str]) -> PathBuf {
    write_with_recorder(sim_nodes(), dir, topics, "dataflow.sim.yml")
}

#[test]
fn the_simulated_cell_runs_the_grasp_lift_and_hang_with_the_real_perception_and_tree() {
    let dir = std::env::temp_dir().join(format!("gf-dora-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cell = format!("test-dora-sim-{}", std::process::id());
    let flow = dataflow(&dir, &["executive/status", "sim/outcome"]);
    let operator = {
        let cell = cell.clone();
        std::thread::spawn(move || pause_the_carry(&cell))
    };
    // The tree takes ~30 s of simulated time to its verdict (6 s of it the hang check's wait, 2 s
    // the operator's pause); the margin is for a loaded machine.
    let logs = run_dora_in_cell(&flow, &dir, "75s", &cell);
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

    // The visual log: a rerun recording of the run with every stage — the camera, each step of
    // the perception, the grasp, the arm, the garment, the tree and the physics — readable by
    // rerun's own decoder, and the layout it opens with.
    let rrd = dir.join("out/cell.rrd");
    let entities = garmentflow_viz::recorded_entities(&rrd).unwrap();
    let every_stage = [
        "/world/camera/depth",
        "/world/camera/rgb",
        "/world/camera/mask",
        "/world/camera/region",
        "/world/camera/skeleton",
        "/world/camera/centre",
        "/world/cloud/points",
        "/world/cloud/candidates",
        "/world/cloud/neighbourhood",
        "/world/cloud/grasp_point",
        "/world/grasp",
        "/world/grasp/pre_grasp",
        "/world/arm/j1/j2/j3/j4/j5/j6",
        "/world/arm/links",
        "/world/tool",
        "/world/garment",
        "/robot/gripper_width",
        "/tree/phase",
        "/tree/active",
        "/tree/status",
        "/sim/outcome",
    ];
    for e in every_stage {
        assert!(entities.contains(e), "{e} missing from out/cell.rrd: {entities:?}");
    }
    let layout = garmentflow_viz::blueprint_entities(&rrd).unwrap();
    assert!(layout.iter().any(|e| e.starts_with("/viewport")), "out/cell.rrd has no blueprint: {layout:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The operator, from another thread as from another terminal: waits for the carry over the
/// rod, pauses it for 2 s, resumes. Returns the phase after each request.
fn pause_the_carry(cell: &str) -> Result<Vec<String>, String> {
    let client = attach_when_running(cell, "OverHook", Duration::from_secs(70))?;
    let ask = |r: Request| client.request(r, Duration::from_secs(5)).map_err(|e| e.to_string());
    let mut phases = vec![ask(Request::Pause)?.status.phase];
    std::thread::sleep(Duration::from_secs(2));
    phases.push(ask(Request::Status)?.status.phase);
    phases.push(ask(Request::Resume)?.status.phase);
    Ok(phases)
}

#[test]
fn an_operator_switches_the_region_to_the_waistband_and_the_stopped_cell_ends_its_dataflow() {
    let dir = std::env::temp_dir().join(format!("gf-dora-stop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cell = format!("test-dora-stop-{}", std::process::id());
    let flow = dataflow(&dir, &["executive/status", "executive/robot_command", "pose/grasp_pose"]);
    let operator = {
        let cell = cell.clone();
        std::thread::spawn(move || switch_then_stop(&cell))
    };
    let start = Instant::now();
    let logs = run_dora_in_cell(&flow, &dir, "150s", &cell);
    let took = start.elapsed();
    let (switched_ns, reports) = operator.join().unwrap().unwrap_or_else(|e| panic!("the operator: {e}\n{logs}"));
    assert!(
        took < Duration::from_secs(130),
        "the dataflow ran to --stop-after ({took:?}): the stop did not end it\n{logs}"
    );

    let messages = read_recording(&dir.join("run.mcap")).unwrap();
    let text = |m: &dora_node_api::MetadataParameters, key: &str| match m.get(key) {
        Some(Parameter::String(s)) => s.clone(),
        _ => String::new(),
    };
    let last_status = messages.iter().rev().find(|m| m.topic == "executive/status").expect("statuses");
    assert_eq!(text(&last_status.metadata, "phase"), "halted");
    let commands: Vec<String> =
        messages.iter().filter(|m| m.topic == "executive/robot_command").map(|m| text(&m.metadata, "kind")).collect();
    assert_eq!(commands.last().map(String::as_str), Some("stop"), "the arm's last command: {commands:?}");

    // Perception: grasps on the collar before the switch; from the first frame without one after
    // it (frames already in the pipeline may still carry the collar's), none.
    let poses: Vec<(u64, bool)> = messages
        .iter()
        .filter(|m| m.topic == "pose/grasp_pose")
        .map(|m| (m.log_time, !m.metadata.contains_key("no_grasp")))
        .collect();
    assert!(poses.iter().any(|&(t, found)| found && t < switched_ns), "no collar grasp before the switch");
    let after: Vec<&(u64, bool)> = poses.iter().filter(|(t, _)| *t > switched_ns).collect();
    let first_none = after.iter().position(|(_, found)| !found).expect("no frame without a grasp after the switch");
    let (first_none_at, _) = after[first_none];
    assert!(first_none_at - switched_ns < 1_000_000_000, "the switch took over a second to reach the pose node");
    assert!(after[first_none..].iter().all(|(_, found)| !found), "a grasp found on the waistband profile");
    assert!(after.len() - first_none >= 10, "perception ran on after the switch: {} frames", after.len());
    eprintln!(
        "the switch reached the pose node {:.0} ms after its answer, {first_none} frames still on the collar",
        (first_none_at - switched_ns) as f64 / 1e6
    );

    // Every node reported its rate and handling time to the control plane each second.
    for node in ["sim", "segmenter", "clusterer", "skeletoniser", "surface-variation", "pose", "executive"] {
        let mine: Vec<_> = reports.iter().filter(|r| r.node == node).collect();
        assert!(mine.len() >= 2, "{node}: {} reports in the operator's ~3 s", mine.len());
        let rate = mine.iter().map(|r| r.inputs as f64 / r.period_s).fold(0.0, f64::max);
        assert!(rate > 5.0, "{node} handled {rate:.1} inputs/s");
        assert!(mine.iter().all(|r| r.mean_ms <= r.max_ms && r.max_ms < 1000.0), "{node}: {mine:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The operator: once the tree acts on a collar grasp, switches the cell to the waistband
/// profile, lets it run 3 s and stops it. Returns when the switch was answered (ns since the
/// Unix epoch, the recorder's clock) and the stage reports heard from the switch to the stop.
fn switch_then_stop(cell: &str) -> Result<(u64, Vec<StageReport>), String> {
    let client = attach_when_running(cell, "PreGrasp", Duration::from_secs(100))?;
    let ask = |r: Request| client.request(r, Duration::from_secs(5)).map_err(|e| e.to_string());
    let plane = ask(Request::Status)?.status.plane;
    let stages = StageWatch::open(&plane).map_err(|e| e.to_string())?;
    // The taps: the latest depth frame and mask, read in place, and written by the CLI.
    for (name, bytes_per_pixel) in [("depth", 2), ("mask", 1)] {
        let tap = TapWatch::open(&plane, name).map_err(|e| e.to_string())?;
        let seen = tap.next(Duration::from_secs(5), |f| (f.frame_id.to_string(), f.width, f.height, f.bytes_per_pixel));
        match seen.map_err(|e| e.to_string())? {
            Some((id, 640, 480, b)) if b == bytes_per_pixel && id.starts_with("sim") => {}
            other => return Err(format!("the {name} tap showed {other:?}")),
        }
    }
    let png = std::env::temp_dir().join(format!("gf-tap-{}.png", std::process::id()));
    let cli = std::process::Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .args(["cell", "tap", "depth", "--cell", cell, "-o"])
        .arg(&png)
        .output()
        .map_err(|e| e.to_string())?;
    let decoded = garmentflow_types::png_io::read_png(&png).map_err(|e| e.to_string())?;
    let _ = std::fs::remove_file(&png);
    if !cli.status.success() || (decoded.width, decoded.height) != (640, 480) {
        return Err(format!("cell tap depth: {}", String::from_utf8_lossy(&cli.stderr)));
    }
    let path = repo().join("config/regions/waistband.yaml").display().to_string();
    let reply = ask(Request::Profile { path: path.clone() })?;
    if !reply.ok || reply.status.profile.as_deref() != Some(path.as_str()) {
        return Err(format!("the switch: {reply:?}"));
    }
    let switched = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64;
    let mut reports = Vec::new();
    let listening = Instant::now();
    while listening.elapsed() < Duration::from_secs(3) {
        reports.extend(stages.drain().map_err(|e| e.to_string())?);
        std::thread::sleep(Duration::from_millis(100));
    }
    let reply = ask(Request::Stop)?;
    if !reply.ok || reply.status.phase != "halted" {
        return Err(format!("the stop: {reply:?}"));
    }
    reports.extend(stages.drain().map_err(|e| e.to_string())?);
    Ok((switched, reports))
}

/// Attaches to `cell` once its control plane is up and waits until the tree runs `leaf`, both
/// within `within`; an error when the task ends first.
fn attach_when_running(cell: &str, leaf: &str, within: Duration) -> Result<ControlClient, String> {
    let start = Instant::now();
    let late = |what: &str| if start.elapsed() > within { Err(format!("no {what} in {within:?}")) } else { Ok(()) };
    let client = loop {
        match ControlClient::connect(cell) {
            Ok(c) => break c,
            Err(_) => {
                late("control plane")?;
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    };
    loop {
        let status = client.request(Request::Status, Duration::from_secs(5)).map_err(|e| e.to_string())?.status;
        if status.active.iter().any(|a| a == leaf) {
            return Ok(client);
        }
        if matches!(status.phase.as_str(), "succeeded" | "failed") {
            return Err(format!("the task ended before {leaf}: {}", status.line()));
        }
        late(leaf)?;
        std::thread::sleep(Duration::from_millis(50));
    }
}
