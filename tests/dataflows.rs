//! The dataflow files: every garmentflow node is one this binary provides, wired with exactly
//! its ports, and the replay dataflow is the hardware one's perception part with a recorded camera.

use std::path::Path;

use serde_yaml::Value;

fn load(name: &str) -> Vec<Value> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(name);
    let doc: Value = serde_yaml::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    doc["nodes"].as_sequence().unwrap().clone()
}

fn keys(map: &Value) -> Vec<String> {
    map.as_mapping().map_or(Vec::new(), |m| m.keys().map(|k| k.as_str().unwrap().to_string()).collect())
}

#[test]
fn garmentflow_nodes_are_wired_with_their_ports() {
    for file in ["dataflow.yml", "dataflow.replay.yml"] {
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
            let (inputs, outputs) =
                garmentflow_nodes::ports(name).unwrap_or_else(|| panic!("{file}: unknown node {name}"));
            let mut declared_in = keys(&node["inputs"]);
            declared_in.sort();
            let mut expected_in: Vec<String> = inputs.iter().map(|s| s.to_string()).collect();
            expected_in.sort();
            assert_eq!(declared_in, expected_in, "{file}: inputs of {name}");
            let declared_out: Vec<&str> =
                node["outputs"].as_sequence().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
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

/// The nodes that act on the cell; a perception-only dataflow leaves them out.
const ACTING: [&str; 3] = ["executive", "robot", "gripper"];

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
