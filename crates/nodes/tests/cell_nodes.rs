//! The executive, robot and gripper nodes in-process (no daemon), their real `on_input`, wired as
//! in `dataflow.yml`, against the controller peer on loopback and the gripper firmware peer on a
//! pseudo-terminal. A scripted camera reports the collar until the gripper has closed on it and
//! then no region (the collar was carried away), and a scripted hang check sees the garment on
//! the peg once the fingers have opened again, so the run goes through the whole tree.

use std::path::{Path, PathBuf};
use std::thread;
use std::time::{Duration, Instant};

use dora_node_api::{DoraArray, IntoArrow, MetadataParameters, Parameter};
use garmentflow_drivers::peer::gripper::GripperPeer;
use garmentflow_drivers::peer::ur::UrPeer;
use garmentflow_executive::HangState;
use garmentflow_motion::UrModel;
use garmentflow_nodes::message::cell::hang_message;
use garmentflow_nodes::registry;
use garmentflow_nodes::runtime::{Outbox, Stage};

fn repo() -> PathBuf {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into())).join("../..")
}

type Message = (String, MetadataParameters, DoraArray);

fn feed(stage: &mut dyn Stage, id: &str, meta: MetadataParameters, data: DoraArray) -> Vec<Message> {
    let mut out = Outbox::default();
    stage.on_input(id, &meta, &data, &mut out).unwrap_or_else(|e| panic!("{id}: {e:#}"));
    out.drain().map(|(o, m, p)| (o, m, p.into_arrow())).collect()
}

fn tick() -> (MetadataParameters, DoraArray) {
    (MetadataParameters::new(), Vec::<u8>::new().into_arrow())
}

/// Config files for the peers in a temp folder (the shipped safety and executive files beside).
fn configs(tag: &str, ur: &UrPeer, gripper: &GripperPeer) -> (PathBuf, Configs) {
    let dir = std::env::temp_dir().join(format!("gf-cell-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(repo().join("config/safety.yaml"), dir.join("safety.yaml")).unwrap();
    let robot = std::fs::read_to_string(repo().join("config/robot.yaml"))
        .unwrap()
        .replace("host: 192.168.1.10", "host: 127.0.0.1")
        .replace("script_port: 30002", &format!("script_port: {}", ur.script_addr.port()))
        .replace("rtde_port: 30004", &format!("rtde_port: {}", ur.rtde_addr.port()));
    std::fs::write(dir.join("robot.yaml"), robot).unwrap();
    std::fs::write(
        dir.join("gripper.yaml"),
        format!("device: {}\nbaud: 115200\ntimeout_ms: 300\n", gripper.device.display()),
    )
    .unwrap();
    let text = |p: PathBuf| p.to_string_lossy().into_owned();
    let configs = Configs {
        executive: text(repo().join("config/executive.yaml")),
        robot: text(dir.join("robot.yaml")),
        gripper: text(dir.join("gripper.yaml")),
    };
    (dir, configs)
}

/// The three nodes' configuration files.
struct Configs {
    executive: String,
    robot: String,
    gripper: String,
}

impl Configs {
    fn stage(&self, name: &str) -> Box<dyn Stage> {
        let file = match name {
            "executive" => &self.executive,
            "robot" => &self.robot,
            _ => &self.gripper,
        };
        registry::stage(name, &[&format!("--{name}"), file]).unwrap_or_else(|e| panic!("{name}: {e:#}"))
    }
}

fn grasp_message(frame: u64, visible: bool) -> (MetadataParameters, DoraArray) {
    let mut m = MetadataParameters::new();
    m.insert("frame_id".into(), Parameter::String(frame.to_string()));
    if !visible {
        m.insert("no_grasp".into(), Parameter::String("empty mask".into()));
        return (m, Vec::<f64>::new().into_arrow());
    }
    // Tool straight down (180° about X), at the collar on the table.
    (m, vec![0.5, 0.05, 0.02, 1.0, 0.0, 0.0, 0.0].into_arrow())
}

#[test]
fn the_nodes_grasp_lift_and_hang_against_the_protocol_peers() {
    let config = garmentflow_executive::ExecutiveConfig::from_yaml_file(&repo().join("config/executive.yaml")).unwrap();
    let ur = UrPeer::start(UrModel::UR5, config.home).unwrap();
    let gripper = GripperPeer::start(Some(0.003)).unwrap();
    let (dir, configs) = configs("hang", &ur, &gripper);
    let mut executive = configs.stage("executive");
    let mut robot = configs.stage("robot");
    let mut hand = configs.stage("gripper");

    let start = Instant::now();
    let mut frame = 0;
    let mut closed = false;
    // The peg camera's part: once the fingers open again after the grasp, the garment hangs.
    let mut released: Option<Instant> = None;
    let mut phases = Vec::new();
    let mut commands = Vec::new();
    while start.elapsed() < Duration::from_secs(90) {
        for (_, m, d) in feed(robot.as_mut(), "tick", tick().0, tick().1) {
            feed(executive.as_mut(), "robot_state", m, d);
        }
        for (_, m, d) in feed(hand.as_mut(), "tick", tick().0, tick().1) {
            let width: &[f64] = (&d).try_into().unwrap();
            closed |= width[0] < 0.01;
            if closed && width[0] > 0.08 && released.is_none() {
                released = Some(Instant::now());
            }
            feed(executive.as_mut(), "gripper_state", m, d);
        }
        frame += 1;
        if frame % 3 == 0 {
            let (m, d) = grasp_message(frame, !closed);
            feed(executive.as_mut(), "grasp_pose", m, d);
            let held = released.map_or(Duration::ZERO, |t| t.elapsed());
            let hang = HangState {
                hanging: released.is_some(),
                cloth_points: if released.is_some() { 3000 } else { 0 },
                table_points: 0,
                held,
            };
            let (m, d) = hang_message(&hang, &MetadataParameters::new());
            feed(executive.as_mut(), "hang", m, d.into_arrow());
        }
        let mut done = None;
        for (output, m, d) in feed(executive.as_mut(), "tick", tick().0, tick().1) {
            match output.as_str() {
                "robot_command" => {
                    commands.push(m.clone());
                    feed(robot.as_mut(), "command", m, d);
                }
                "gripper_command" => {
                    feed(hand.as_mut(), "command", m, d);
                }
                "status" => {
                    let Some(Parameter::String(phase)) = m.get("phase") else { panic!("status without phase") };
                    if phases.last() != Some(phase) {
                        phases.push(phase.clone());
                    }
                    if phase == "succeeded" || phase == "failed" {
                        done = Some((phase.clone(), m.get("last_failure").cloned()));
                    }
                }
                other => panic!("unexpected output {other}"),
            }
        }
        if let Some((phase, failure)) = done {
            assert_eq!(phase, "succeeded", "last failure: {failure:?}");
            break;
        }
        thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(phases.last().map(String::as_str), Some("succeeded"), "phases {phases:?}");
    // The arm ended at home and the fingers open: the garment was released on the hook.
    let home_error = ur.joints().iter().zip(&config.home).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(home_error < 0.02, "the arm ends at home ({home_error} rad off)");
    assert!((gripper.width() - config.open_width).abs() < 1e-3, "released");
    // URScript programs carried the commands: joint moves and straight lines.
    let programs = ur.programs();
    assert!(programs.iter().any(|p| p.contains("movel(p[")) && programs.iter().any(|p| p.contains("movej([")));
    assert_eq!(programs.len(), commands.len(), "every command became one program");

    // Stopping the dataflow stops the arm.
    let mut out = Outbox::default();
    robot.on_stop(&mut out);
    thread::sleep(Duration::from_millis(100));
    assert!(ur.programs().last().unwrap().contains("stopj("));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_robot_node_refuses_a_command_outside_the_envelope_and_says_so() {
    // (The refusal is reported beside the state, not as a fault: the arm can still move.)
    let config = garmentflow_executive::ExecutiveConfig::from_yaml_file(&repo().join("config/executive.yaml")).unwrap();
    let ur = UrPeer::start(UrModel::UR5, config.home).unwrap();
    let gripper = GripperPeer::start(None).unwrap();
    let (dir, configs) = configs("refuse", &ur, &gripper);
    let mut robot = configs.stage("robot");
    thread::sleep(Duration::from_millis(100));
    // A joint move that swings the shoulder down through the table, sent directly.
    let mut low = config.home;
    low[1] = 0.3;
    let mut m = MetadataParameters::new();
    m.insert("command_id".into(), Parameter::Integer(9));
    m.insert("kind".into(), Parameter::String("joint".into()));
    m.insert("duration".into(), Parameter::Float(10.0));
    m.insert("flange".into(), Parameter::ListFloat(vec![0.0; 6]));
    let path: Vec<f64> = config.home.iter().chain(low.iter()).copied().collect();
    feed(robot.as_mut(), "command", m, path.into_arrow());
    let state = feed(robot.as_mut(), "tick", tick().0, tick().1);
    assert_eq!(state[0].1.get("refused_id"), Some(&Parameter::Integer(9)));
    let Some(Parameter::String(reason)) = state[0].1.get("refused") else { panic!("no refusal") };
    assert!(!reason.is_empty());
    assert_eq!(state[0].1.get("fault"), Some(&Parameter::String(String::new())), "a refusal is not a fault");
    thread::sleep(Duration::from_millis(50));
    assert!(ur.programs().is_empty(), "nothing reached the controller");
    std::fs::remove_dir_all(dir).unwrap();
}
