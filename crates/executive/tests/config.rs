//! The shipped configuration and tree load; bad configurations are refused with file and line.

use std::path::{Path, PathBuf};

use garmentflow_behaviors::{nodes_model_xml, Tree};
use garmentflow_executive::{registry, Cell, ExecutiveConfig};

fn root() -> PathBuf {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into())).join("../..")
}

#[test]
fn the_shipped_tree_loads_and_its_nodes_model_is_current() {
    let path = root().join("behaviors/trees/hang_garment.xml");
    let tree = Tree::<Cell>::load(&path, &registry()).unwrap_or_else(|e| panic!("{e}"));
    for id in
        ["WaitForGrasp", "MoveJoint", "MoveLinear", "CloseGripper", "IsHolding", "RegionLeft", "RetryUntilSuccessful"]
    {
        assert!(tree.node_ids().iter().any(|n| n == id), "{id} missing");
    }
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(
        text.contains(&nodes_model_xml(&registry())),
        "the TreeNodesModel in {} is stale: regenerate it with `garmentflow tree model`",
        path.display()
    );
}

/// Writes `config/executive.yaml` with one line replaced into a temp folder beside copies of
/// what it names, and loads it.
fn load_with(find: &str, replace: &str) -> Result<ExecutiveConfig, String> {
    let dir = std::env::temp_dir().join(format!("gf-exec-{}-{}", std::process::id(), find.len() * 31 + replace.len()));
    std::fs::create_dir_all(dir.join("config")).unwrap();
    std::fs::create_dir_all(dir.join("behaviors/trees")).unwrap();
    let text = std::fs::read_to_string(root().join("config/executive.yaml")).unwrap();
    assert!(text.contains(find), "{find}");
    std::fs::write(dir.join("config/executive.yaml"), text.replacen(find, replace, 1)).unwrap();
    std::fs::copy(root().join("config/safety.yaml"), dir.join("config/safety.yaml")).unwrap();
    std::fs::copy(root().join("behaviors/trees/hang_garment.xml"), dir.join("behaviors/trees/hang_garment.xml"))
        .unwrap();
    let result = ExecutiveConfig::from_yaml_file(&dir.join("config/executive.yaml")).map_err(|e| e.to_string());
    std::fs::remove_dir_all(&dir).unwrap();
    result
}

fn line_of(find: &str) -> usize {
    let text = std::fs::read_to_string(root().join("config/executive.yaml")).unwrap();
    text.lines().position(|l| l.contains(find)).unwrap() + 1
}

#[test]
fn the_shipped_configuration_loads() {
    let c = load_with("tick_hz: 20", "tick_hz: 20").unwrap();
    assert_eq!(c.model, garmentflow_motion::UrModel::UR5, "the arm named in safety.yaml");
    assert_eq!((c.attempts, c.lift_height, c.pre_grasp_offset, c.insert_depth), (3, 0.4, 0.05, 0.02));
}

#[test]
fn bad_values_name_the_file_and_line() {
    for (find, replace, message) in [
        ("attempts: 3", "attempts: 0", "attempts must be at least 1"),
        ("  joint: 0.8", "  joint: 2.5", "speeds.joint 2.5 exceeds the safety envelope's 1"),
        ("  insert: 0.05", "  insert: -1", "insert must be a positive number"),
        ("lift_height: 0.4", "lift_height: .nan", "lift_height must be a positive number"),
        ("insert_depth: 0.02", "insert_depth: -0.01", "insert_depth must be a non-negative number"),
    ] {
        let err = load_with(find, replace).unwrap_err();
        let at = format!("executive.yaml:{}:", line_of(find));
        assert!(err.contains(&at) && err.contains(message), "`{err}` should name {at} and say `{message}`");
    }
}

#[test]
fn unknown_keys_and_missing_files_are_errors() {
    let err = load_with("tick_hz: 20", "tick_hz: 20\nspeed_up: true").unwrap_err();
    assert!(
        err.contains(&format!("executive.yaml:{}:", line_of("tick_hz") + 1))
            && err.contains("unknown field `speed_up`"),
        "{err}"
    );
    let err = load_with("tree: ../behaviors/trees/hang_garment.xml", "tree: nowhere.xml").unwrap_err();
    assert!(err.contains("nowhere.xml does not exist"), "{err}");
    let err = load_with("hook: [0.08, 0.40, 0.34, 3.14159, 0.0, 0.0]", "hook: [0.2, 0.5]").unwrap_err();
    assert!(err.contains(&format!("executive.yaml:{}:", line_of("hook:"))), "{err}");
}

#[test]
fn a_tree_with_an_unknown_leaf_is_rejected_at_load() {
    let xml = r#"<root BTCPP_format="4"><BehaviorTree ID="T"><Sequence>
      <Dance speed="3"/></Sequence></BehaviorTree></root>"#;
    let err = Tree::<Cell>::from_xml(xml, Path::new("dance.xml"), &registry()).map(|_| ()).unwrap_err();
    assert_eq!(err.to_string(), "dance.xml:2:7: unknown node `Dance` (not built in, not registered)");
}
