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
use garmentflow_executive::{ExecutiveConfig, HangState};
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

/// A fault put into the peers the first time a leaf of the tree is running.
struct Fault {
    /// The leaf (its `name` in the tree).
    during: &'static str,
    /// What happens to the cell then.
    inject: fn(&UrPeer, &GripperPeer),
}

/// The peers of one run and the configuration the nodes read.
struct Peers {
    config: ExecutiveConfig,
    ur: UrPeer,
    gripper: GripperPeer,
}

/// What a run of the three nodes came to.
#[derive(Default)]
struct Run {
    /// The phases the status went through, in order.
    phases: Vec<String>,
    /// Every failure the status reported (`Node: reason`), in order, repeats left out.
    failures: Vec<String>,
    /// Every robot command the executive sent.
    commands: Vec<MetadataParameters>,
    /// When the fault went in, and how many programs the controller had received by then.
    fault: Option<(Instant, usize)>,
    /// For each motion sent after the fault: when the robot node published the robot state the
    /// executive last had (a stale stream is published with its fault), and that fault.
    moves_after_fault: Vec<(Instant, Option<String>)>,
    /// Stops the executive sent after the fault.
    stops_after_fault: usize,
    /// The programs the controller received before the dataflow's own stop at the end.
    programs: Vec<String>,
}

/// Waits until every command sent has reached the controller as a program (they travel on their
/// own connection); the programs then.
fn programs_after(ur: &UrPeer, commands: usize) -> Vec<String> {
    let start = Instant::now();
    loop {
        let programs = ur.programs();
        if programs.len() >= commands || start.elapsed() > Duration::from_secs(2) {
            return programs;
        }
        thread::sleep(Duration::from_millis(2));
    }
}

/// Runs the executive, robot and gripper nodes on `peers` until the tree ends or `limit`
/// passes, with the scripted camera and peg check described at the top, and `fault` if any.
fn run_task(peers: &Peers, tag: &str, limit: Duration, fault: Option<Fault>) -> Run {
    let (dir, configs) = configs(tag, &peers.ur, &peers.gripper);
    let mut executive = configs.stage("executive");
    let mut robot = configs.stage("robot");
    let mut hand = configs.stage("gripper");
    // The nodes have read their files.
    let _ = std::fs::remove_dir_all(dir);
    let start = Instant::now();
    let mut frame = 0;
    let mut closed = false;
    // The peg camera's part: once the fingers open again after the grasp, the garment hangs.
    let mut released: Option<Instant> = None;
    let mut run = Run::default();
    let mut last_state: Option<(Instant, Option<String>)> = None;
    while start.elapsed() < limit {
        for (_, m, d) in feed(robot.as_mut(), "tick", tick().0, tick().1) {
            let fault = match m.get("fault") {
                Some(Parameter::String(f)) if !f.is_empty() => Some(f.clone()),
                _ => None,
            };
            last_state = Some((Instant::now(), fault));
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
        let mut ended = false;
        for (output, m, d) in feed(executive.as_mut(), "tick", tick().0, tick().1) {
            match output.as_str() {
                "robot_command" => {
                    let stop = m.get("kind") == Some(&Parameter::String("stop".into()));
                    if run.fault.is_some() && stop {
                        run.stops_after_fault += 1;
                    } else if run.fault.is_some() {
                        run.moves_after_fault.push(last_state.clone().expect("a state before any motion"));
                    }
                    run.commands.push(m.clone());
                    feed(robot.as_mut(), "command", m, d);
                }
                "gripper_command" => {
                    feed(hand.as_mut(), "command", m, d);
                }
                "status" => {
                    let Some(Parameter::String(phase)) = m.get("phase") else { panic!("status without phase") };
                    if run.phases.last() != Some(phase) {
                        run.phases.push(phase.clone());
                    }
                    if let (Some(Parameter::String(node)), Some(Parameter::String(reason))) =
                        (m.get("failed_node"), m.get("last_failure"))
                    {
                        let failure = format!("{node}: {reason}");
                        if !reason.is_empty() && run.failures.last() != Some(&failure) {
                            run.failures.push(failure);
                        }
                    }
                    let active = match m.get("active") {
                        Some(Parameter::ListString(active)) => active.clone(),
                        _ => Vec::new(),
                    };
                    if let Some(f) =
                        fault.as_ref().filter(|f| run.fault.is_none() && active.iter().any(|a| a == f.during))
                    {
                        // The programs after this point are the fault's.
                        let before = programs_after(&peers.ur, run.commands.len()).len();
                        assert_eq!(before, run.commands.len(), "a command never reached the controller");
                        (f.inject)(&peers.ur, &peers.gripper);
                        run.fault = Some((Instant::now(), before));
                    }
                    ended |= phase == "succeeded" || phase == "failed";
                }
                other => panic!("unexpected output {other}"),
            }
        }
        if ended {
            break;
        }
        thread::sleep(Duration::from_millis(20));
    }
    // Stopping the dataflow stops the arm (the test of a whole run checks that stop).
    run.programs = programs_after(&peers.ur, run.commands.len());
    robot.on_stop(&mut Outbox::default());
    run
}

fn peers(gripper_object: Option<f64>) -> Peers {
    let config = ExecutiveConfig::from_yaml_file(&repo().join("config/executive.yaml")).unwrap();
    let ur = UrPeer::start(UrModel::UR5, config.home).unwrap();
    let gripper = GripperPeer::start(gripper_object).unwrap();
    Peers { config, ur, gripper }
}

#[test]
fn the_nodes_grasp_lift_and_hang_against_the_protocol_peers() {
    let peers = peers(Some(0.003));
    let run = run_task(&peers, "hang", Duration::from_secs(90), None);
    assert_eq!(run.phases.last().map(String::as_str), Some("succeeded"), "{:?}: {:?}", run.phases, run.failures);
    // The arm ended at home and the fingers open: the garment was released on the hook.
    let home_error = peers.ur.joints().iter().zip(&peers.config.home).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(home_error < 0.02, "the arm ends at home ({home_error} rad off)");
    assert!((peers.gripper.width() - peers.config.open_width).abs() < 1e-3, "released");
    // URScript programs carried the commands (joint moves and straight lines), and stopping the
    // dataflow stopped the arm.
    thread::sleep(Duration::from_millis(100));
    let programs = peers.ur.programs();
    assert!(programs.iter().any(|p| p.contains("movel(p[")) && programs.iter().any(|p| p.contains("movej([")));
    assert_eq!(programs.len(), run.commands.len() + 1, "every command became one program, and the stop");
    assert!(programs.last().unwrap().contains("stopj("));
}

/// What every fault must come to: the tree reports it by name (`leaf: …says…`); every motion
/// after it was planned from a state measured after it with no fault in it; the arm ends still,
/// inside the envelope. Returns the programs the controller received after the fault.
fn assert_handled(peers: &Peers, run: &Run, leaf: &str, says: &str) -> Vec<String> {
    let Some((at, programs_before)) = run.fault else { panic!("`{leaf}` never ran: {:?}", run.phases) };
    assert!(
        run.failures.iter().any(|f| f.starts_with(&format!("{leaf}: ")) && f.contains(says)),
        "no failure of {leaf} saying `{says}`: {:?}",
        run.failures
    );
    for (measured, fault) in &run.moves_after_fault {
        assert!(*measured > at && fault.is_none(), "a motion planned from a state of {measured:?} ({fault:?})");
    }
    let q = peers.ur.joints();
    thread::sleep(Duration::from_millis(300));
    assert_eq!(peers.ur.joints(), q, "the arm still moves");
    peers.config.envelope.check_joints(&peers.config.model, &q).expect("the arm ends inside the envelope");
    run.programs[programs_before..].to_vec()
}

/// A fault that ends the task: it never succeeded, and ended `failed`.
fn assert_failed(run: &Run) {
    assert!(!run.phases.iter().any(|p| p == "succeeded"), "{:?}", run.phases);
    assert_eq!(run.phases.last().map(String::as_str), Some("failed"), "{:?}", run.phases);
}

#[test]
fn a_protective_stop_during_the_insertion_fails_the_task_and_moves_nothing_more() {
    let peers = peers(Some(0.003));
    let fault = Fault { during: "Insert", inject: |ur, _| ur.protective_stop() };
    let run = run_task(&peers, "protective", Duration::from_secs(30), Some(fault));
    let after = assert_handled(&peers, &run, "Insert", "protective stop");
    assert!(run.stops_after_fault > 0 && after[0].contains("stopj("), "the arm was not stopped: {after:?}");
    assert_failed(&run);
}

#[test]
fn an_rtde_stream_freezing_during_the_lift_stops_the_arm_and_fails_the_task() {
    let peers = peers(Some(0.003));
    let fault = Fault { during: "Lift", inject: |ur, _| ur.freeze(true) };
    let run = run_task(&peers, "freeze", Duration::from_secs(30), Some(fault));
    // The stop goes out on the script connection, which the frozen stream does not hold up.
    let after = assert_handled(&peers, &run, "Lift", "robot fault");
    assert!(run.stops_after_fault > 0 && after[0].contains("stopj("), "the arm was not stopped: {after:?}");
    assert_failed(&run);
}

#[test]
fn the_controller_connection_dropping_during_the_carry_stops_the_arm_when_it_is_back() {
    let peers = peers(Some(0.003));
    let fault = Fault { during: "ToWaypoint", inject: |ur, _| ur.drop_rtde_connections() };
    let run = run_task(&peers, "drop", Duration::from_secs(45), Some(fault));
    // The link comes back by itself; its first program is the stop the lost link owed the arm,
    // and only then does the tree move it again, from fresh states.
    let after = assert_handled(&peers, &run, "ToWaypoint", "robot fault");
    assert!(after.first().is_some_and(|p| p.contains("stopj(")), "after the drop: {after:?}");
    assert!(after[1..].iter().any(|p| p.contains("movel(") || p.contains("movej(")), "no recovery: {after:?}");
}

#[test]
fn the_gripper_hanging_up_or_falling_silent_while_closing_fails_the_task_by_name() {
    let faults: [(&str, Fault); 2] = [
        ("hangup", Fault { during: "Grasp", inject: |_, g| g.hang_up() }),
        ("mute", Fault { during: "Grasp", inject: |_, g| g.mute(true) }),
    ];
    for (tag, fault) in faults {
        let peers = peers(Some(0.003));
        let run = run_task(&peers, tag, Duration::from_secs(60), Some(fault));
        assert_handled(&peers, &run, "Grasp", "gripper fault");
        assert_failed(&run);
    }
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
