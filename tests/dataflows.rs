//! The dataflow files: every garmentflow node is one this binary provides, wired with exactly
//! its ports, the replay dataflow is the hardware one's perception part with a recorded camera,
//! and the simulated one is the hardware one with the sim node in place of camera, robot and gripper.

use std::path::Path;

use serde_yaml::Value;

fn load(name: &str) -> Vec<Value> {
    let path = Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
        .join("../..")
        .join(name);
    let doc: Value = serde_yaml::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    doc["nodes"].as_sequence().unwrap().clone()
}

fn keys(map: &Value) -> Vec<String> {
    map.as_mapping().map_or(Vec::new(), |m| m.keys().map(|k| k.as_str().unwrap().to_string()).collect())
}

#[test]
fn garmentflow_nodes_are_wired_with_their_ports() {
    for file in ["dataflow.yml", "dataflow.replay.yml", "dataflow.sim.yml"] {
        let mut seen = 0;
        for node in load(file) {
            if node["path"].as_str() != Some("target/release/garmentflow") {
                continue;
            }
            let args = node["args"].as_str().unwrap();
            let name = args.strip_prefix("node ").unwrap().split_whitespace().next().unwrap();
            if name == "record" || name == "replay" {
                continue; // their ports are whatever the recording holds
            }
            let decl = garmentflow_nodes::registry::find(name).unwrap_or_else(|e| panic!("{file}: {e}"));
            let inputs: Vec<&str> = decl.inputs.iter().map(|p| p.name).collect();
            let outputs: Vec<&str> = decl.outputs.iter().map(|p| p.name).collect();
            let mut declared_in = keys(&node["inputs"]);
            declared_in.sort();
            if name == "viz" {
                // The visual log takes whichever of its inputs the dataflow has.
                for input in &declared_in {
                    assert!(inputs.contains(&input.as_str()), "{file}: viz has no input {input}");
                }
                assert!(declared_in.iter().any(|i| i == "depth"), "{file}: viz without depth");
            } else {
                let mut expected_in: Vec<String> = inputs.iter().map(|s| s.to_string()).collect();
                expected_in.sort();
                assert_eq!(declared_in, expected_in, "{file}: inputs of {name}");
            }
            let declared_out: Vec<&str> = node["outputs"]
                .as_sequence()
                .map_or(Vec::new(), |outs| outs.iter().map(|v| v.as_str().unwrap()).collect());
            assert_eq!(declared_out, outputs, "{file}: outputs of {name}");
            seen += 1;
        }
        assert!(seen >= 5, "{file}: only {seen} garmentflow nodes");
    }
}

/// A node without what may differ between the files: build commands and the camera model path.
fn comparable(node: &Value) -> Value {
    let mut n = node.clone();
    let m = n.as_mapping_mut().unwrap();
    m.remove("build");
    if let Some(env) = m.get_mut("env").and_then(Value::as_mapping_mut) {
        env.remove("GARMENTFLOW_CAMERA");
    }
    n
}

/// The nodes that act on the cell and check what it did (the peg camera and the hang check), and
/// the visual log that shows them; a perception-only dataflow leaves them out.
const ACTING: [&str; 6] = ["peg-camera", "hang-check", "executive", "robot", "gripper", "viz"];

#[test]
fn replay_dataflow_equals_the_hardware_one_but_for_the_camera() {
    let (hw, replay) = (load("dataflow.yml"), load("dataflow.replay.yml"));
    let perception: Vec<&Value> = hw.iter().filter(|n| !ACTING.contains(&n["id"].as_str().unwrap_or(""))).collect();
    assert_eq!(hw.len(), perception.len() + ACTING.len(), "dataflow.yml has every acting node");
    assert_eq!(perception.len(), replay.len());
    for (a, b) in perception.into_iter().zip(&replay) {
        assert_eq!(a["id"], b["id"]);
        if a["id"].as_str() == Some("camera") {
            // Same ports: a recording stands in for the live camera.
            assert_eq!(keys(&a["inputs"]), keys(&b["inputs"]));
            assert_eq!(a["outputs"], b["outputs"]);
        } else {
            assert_eq!(comparable(a), comparable(b), "node {:?}", a["id"]);
        }
    }
}

/// The hardware nodes the sim node stands in for, and where their outputs went.
const SIMULATED: [(&str, &str); 6] = [
    // The peg camera first: its name contains the table camera's.
    ("peg-camera/depth", "sim/peg_depth"),
    ("camera/image", "sim/image"),
    ("camera/depth", "sim/depth"),
    ("robot/state", "sim/robot_state"),
    ("gripper/state", "sim/gripper_state"),
    // The simulated cell perceives with the shipped model, trained on its own frames; a hardware
    // cell starts from the painted collar (HSV) until its own recordings have trained one.
    ("config/regions/collar.yaml", "config/regions/collar-learned.yaml"),
];

#[test]
fn sim_dataflow_equals_the_hardware_one_but_for_the_simulated_devices() {
    let (hw, sim) = (load("dataflow.yml"), load("dataflow.sim.yml"));
    let replaced = ["camera", "peg-camera", "robot", "gripper"];
    let rest: Vec<&Value> = hw.iter().filter(|n| !replaced.contains(&n["id"].as_str().unwrap_or(""))).collect();
    let sim_rest: Vec<&Value> = sim.iter().filter(|n| n["id"].as_str() != Some("sim")).collect();
    assert_eq!(sim.len(), sim_rest.len() + 1, "dataflow.sim.yml has one sim node");
    assert_eq!(rest.len(), sim_rest.len());
    for (a, b) in rest.into_iter().zip(sim_rest) {
        // The hardware node with its device inputs re-sourced from the sim node.
        let mut text = serde_yaml::to_string(&comparable(a)).unwrap();
        for (from, to) in SIMULATED {
            text = text.replace(from, to);
        }
        let expected: Value = serde_yaml::from_str(&text).unwrap();
        let mut b = comparable(b);
        if b["id"].as_str() == Some("viz") {
            // The visual log also shows the physics' account and garment, which only the sim has.
            let inputs = b["inputs"].as_mapping_mut().unwrap();
            assert!(inputs.remove("outcome").is_some(), "the sim's viz logs the outcome");
            assert!(inputs.remove("garment").is_some(), "the sim's viz logs the garment");
        }
        assert_eq!(expected, b, "node {:?}", a["id"]);
    }
    // The sim node answers what the executive sends to the robot and gripper.
    let node = sim.iter().find(|n| n["id"].as_str() == Some("sim")).unwrap();
    assert_eq!(node["inputs"]["robot_command"]["source"].as_str(), Some("executive/robot_command"));
    assert_eq!(node["inputs"]["gripper_command"]["source"].as_str(), Some("executive/gripper_command"));
}

/// `garmentflow config check` passes the shipped cell and reports every problem of a broken one
/// with the file, the line where there is one, and the node.
#[test]
fn config_check_passes_the_shipped_cell_and_names_each_problem() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap();
    let check = |dir: &Path, files: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_garmentflow"))
            .args(["config", "check"])
            .args(files)
            .current_dir(dir)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, stdout, stderr) = check(&root, &["dataflow.yml", "dataflow.sim.yml", "dataflow.replay.yml"]);
    assert_eq!(code, Some(0), "{stdout}{stderr}");
    assert!(stdout.contains("config/executive.yaml") && stdout.contains("hang_garment.xml"), "{stdout}");

    // A copy of the cell with three mistakes in three files.
    let dir = std::env::temp_dir().join(format!("gf-config-check-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("config/regions")).unwrap();
    std::fs::create_dir_all(dir.join("behaviors/trees")).unwrap();
    for f in [
        "camera.yaml",
        "peg_camera.yaml",
        "peg.yaml",
        "hang_check.yaml",
        "executive.yaml",
        "safety.yaml",
        "robot.yaml",
        "gripper.yaml",
        "regions/collar.yaml",
    ] {
        std::fs::copy(root.join("config").join(f), dir.join("config").join(f)).unwrap();
    }
    std::fs::copy(root.join("behaviors/trees/hang_garment.xml"), dir.join("behaviors/trees/hang_garment.xml")).unwrap();
    let sim = std::fs::read_to_string(root.join("config/sim.yaml")).unwrap();
    // The table's height is the envelope's: stating it again is refused.
    std::fs::write(dir.join("config/sim.yaml"), sim.replace("table:\n", "table:\n  z: 0.0\n")).unwrap();
    let flow = std::fs::read_to_string(root.join("dataflow.yml")).unwrap();
    let flow = flow.replace("GARMENTFLOW_GRIPPER: config/gripper.yaml", "GARMENTFLOW_GRIPPER: config/gripper.yml");
    let flow = flow.replacen("      grasp_pose: {source: pose/grasp_pose", "      grasp: {source: pose/grasp_pose", 1);
    std::fs::write(dir.join("dataflow.yml"), flow).unwrap();
    let sim_flow = std::fs::read_to_string(root.join("dataflow.sim.yml")).unwrap();
    std::fs::write(dir.join("dataflow.sim.yml"), sim_flow.replace("collar-learned.yaml", "collar.yaml")).unwrap();
    let (code, stdout, stderr) = check(&dir, &["dataflow.yml", "dataflow.sim.yml"]);
    assert_eq!(code, Some(1), "{stdout}{stderr}");
    let table_line = sim.lines().position(|l| l == "table:").unwrap() + 2;
    for expected in [
        "node `gripper`".to_string(),
        "gripper.yml: cannot read file".to_string(),
        "node `executive`: input `grasp`: node `executive` reads".to_string(),
        format!("node `sim`: ./config/sim.yaml:{table_line}:"),
        "unknown field `z`".to_string(),
        "3 problem(s) found".to_string(),
    ] {
        assert!(stderr.contains(&expected), "`{expected}` missing from:\n{stderr}");
    }
    std::fs::remove_dir_all(dir).ok();
}
