//! The `robot` node: a UR arm over URScript (port 30002) and RTDE (30004). Every command passes
//! the motion gate once more ([`crate::arm`]) before it becomes URScript; the state goes out on
//! each `tick`.

use std::path::PathBuf;

use std::time::Instant;

use dora_node_api::{DoraArray, MetadataParameters};
use garmentflow_config::hardware::RobotSettings;
use garmentflow_drivers::{DriverError, UrDriver};
use garmentflow_executive::{MotionCommand, MoveKind, RobotState};
use garmentflow_motion::ur::{max_step, pose_to_ur};
use garmentflow_motion::Joints;

use crate::args::RobotArg;
use crate::arm::{Arm, ArmError, ArmGate};
use crate::link::{Link, RECONNECT};
use crate::message::cell::{read_robot_command, robot_state_message};
use crate::runtime::{BuildContext, Launch, Node, Outbox, Port, Stage};

/// The node's declaration.
pub struct RobotNode;

/// Arguments of `garmentflow node robot`.
#[derive(clap::Args, Debug)]
pub struct RobotArgs {
    #[command(flatten)]
    robot: RobotArg,
}

impl Node for RobotNode {
    const NAME: &'static str = "robot";
    const ABOUT: &'static str = "A UR arm (URScript + RTDE): gated commands in, the measured state out.";
    const INPUTS: &'static [Port] = &[
        Port { name: "tick", payload: "timer", about: "reads and sends the state; reconnects a lost arm" },
        Port { name: "command", payload: "Float64 6 × waypoints", about: "the executive's `robot_command`" },
    ];
    const OUTPUTS: &'static [Port] = &[Port {
        name: "state",
        payload: "Float64 [q1 … q6]",
        about: "`command_id`, `busy`, `fault`, `refused_id`, `refused`",
    }];
    type Args = RobotArgs;

    fn build(args: RobotArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        Ok(Launch::Stage(Box::new(RobotStage::open(args.robot.load(ctx)?))))
    }

    fn check(args: &RobotArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        Ok(vec![args.robot.check(ctx)?])
    }
}

/// The robot node's stage: commands in (checked against the envelope once more), state out on
/// `tick`.
pub struct RobotStage {
    settings: RobotSettings,
    link: Link<UrDriver>,
    /// When the driver last gave a good state.
    last_good: Instant,
    joints: Joints,
    gate: ArmGate,
    /// The link was lost, perhaps with a program running and no one watching it: the arm is
    /// stopped first thing when the link is back.
    stop_owed: bool,
}

/// The connected arm, as the command path sees it.
struct UrArm<'a> {
    driver: Option<&'a mut UrDriver>,
    settings: &'a RobotSettings,
}

impl Arm for UrArm<'_> {
    fn reading(&mut self) -> Result<(Joints, Option<String>), ArmError> {
        let state = self.driver.as_ref().ok_or(ArmError::NotConnected)?.state()?;
        Ok((state.joints, state.fault()))
    }

    fn execute(&mut self, m: &MotionCommand) -> Result<(), ArmError> {
        let s = self.settings;
        let id = u32::try_from(m.id).map_err(|_| ArmError::IdOutOfRange(m.id))?;
        let (first, last) = (m.waypoints[0], *m.waypoints.last().unwrap_or(&m.waypoints[0]));
        let seconds = m.duration.max(1e-3);
        let driver = self.driver.as_mut().ok_or(ArmError::NotConnected)?;
        match m.kind {
            MoveKind::Joint => {
                let v = max_step(&first, &last) / seconds;
                driver.move_joints(id, &last, s.joint_acceleration, v.max(1e-3))
            }
            MoveKind::Linear => {
                let from = s.envelope.arm.forward(&first).translation.vector;
                let v = (m.flange.translation.vector - from).norm() / seconds;
                driver.move_linear(id, &pose_to_ur(&m.flange), s.linear_acceleration, v.max(1e-4))
            }
        }
        .map_err(ArmError::from)
    }

    fn stop(&mut self) -> Result<(), ArmError> {
        let driver = self.driver.as_mut().ok_or(ArmError::NotConnected)?;
        Ok(driver.stop(self.settings.stop_deceleration)?)
    }
}

impl RobotStage {
    /// Connects to the arm `settings` name (a failed connection is retried on ticks).
    pub fn open(settings: RobotSettings) -> Self {
        let mut node = Self {
            settings,
            link: Link::down(),
            last_good: Instant::now(),
            joints: [0.0; 6],
            gate: ArmGate::default(),
            stop_owed: false,
        };
        node.connect();
        node
    }

    fn connect(&mut self) {
        let config = &self.settings.driver;
        if self.link.ensure(|| UrDriver::connect(config)) {
            self.last_good = Instant::now();
            if self.stop_owed {
                match self.link.device.as_mut().map(|d| d.stop(self.settings.stop_deceleration)) {
                    Some(Ok(())) => self.stop_owed = false,
                    // Still owed: the link goes down again and the stop is the next try's first.
                    Some(Err(e)) => {
                        eprintln!("warning: robot: stopping the arm after the link came back: {e}");
                        self.link.lose(&e);
                    }
                    None => {}
                }
            }
        }
    }
}

impl Stage for RobotStage {
    fn on_input(&mut self, id: &str, m: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        match id {
            "command" => {
                let command = read_robot_command(m, data)?;
                let s = &self.settings;
                let mut arm = UrArm { driver: self.link.device.as_mut(), settings: s };
                match self.gate.command(&s.envelope, command, &mut arm) {
                    Ok(()) => {}
                    // The controller's script connection broke: the link is lost as when the
                    // stream breaks, and the arm is owed a stop when it is back.
                    Err(ArmError::Driver(e @ (DriverError::Disconnected(_) | DriverError::Protocol(_)))) => {
                        eprintln!("warning: robot: {e}");
                        self.link.lose(&e);
                        self.stop_owed = true;
                    }
                    Err(e) => eprintln!("warning: robot: {e}"),
                }
            }
            "tick" => {
                let state = self.link.device.as_ref().map(UrDriver::state);
                let (busy, command_id, fault) = match state {
                    Some(Ok(s)) => {
                        self.joints = s.joints;
                        self.last_good = Instant::now();
                        (s.busy, u64::try_from(s.command_id).unwrap_or(0), s.fault())
                    }
                    Some(Err(e)) => {
                        // A lost or garbled stream, or one silent for long (a half-open connection):
                        // connect again.
                        let lost = matches!(e, DriverError::Disconnected(_) | DriverError::Protocol(_));
                        if lost || self.last_good.elapsed() > RECONNECT {
                            self.link.lose(&e);
                            self.stop_owed = true;
                        }
                        (false, self.gate.accepted, Some(e.to_string()))
                    }
                    None => {
                        self.connect();
                        (false, self.gate.accepted, self.link.down_fault())
                    }
                };
                let state = RobotState { joints: self.joints, busy, command_id, fault, refused: self.gate.refused.clone() };
                let (m, p) = robot_state_message(&state);
                out.send("state", m, p);
            }
            other => eyre::bail!("unexpected input `{other}`"),
        }
        Ok(())
    }

    fn on_stop(&mut self, _out: &mut Outbox) {
        // The arm stops with the dataflow, whatever the executive managed to send.
        if let Some(d) = self.link.device.as_mut() {
            let _ = d.stop(self.settings.stop_deceleration);
        }
    }
}
