//! The `gripper` node: the stepper gripper over its serial line; commands in, state out on
//! each `tick`.

use std::path::PathBuf;

use dora_node_api::{DoraArray, MetadataParameters};
use garmentflow_config::hardware::gripper_from_file;
use garmentflow_drivers::{DriverError, GripperConfig, GripperDriver};
use garmentflow_executive::GripperState;

use crate::link::Link;
use crate::message::cell::{gripper_state_message, read_gripper_command};
use crate::runtime::{BuildContext, Launch, Node, Outbox, Port, Stage};

/// The node's declaration.
pub struct GripperNode;

/// Arguments of `garmentflow node gripper`.
#[derive(clap::Args, Debug)]
pub struct GripperArgs {
    /// The gripper's serial line (config/gripper.yaml).
    #[arg(long, env = "GARMENTFLOW_GRIPPER")]
    gripper: PathBuf,
}

impl Node for GripperNode {
    const NAME: &'static str = "gripper";
    const ABOUT: &'static str = "The parallel gripper over its serial line: commands in, the fingers' state out.";
    const INPUTS: &'static [Port] = &[
        Port { name: "tick", payload: "timer", about: "reads and sends the state; reopens a lost port" },
        Port { name: "command", payload: "Float64 [width, force]", about: "the executive's `gripper_command`" },
    ];
    const OUTPUTS: &'static [Port] =
        &[Port { name: "state", payload: "Float64 [width]", about: "`command_id`, `busy`, `fault`" }];
    type Args = GripperArgs;

    fn build(args: GripperArgs, ctx: &BuildContext) -> eyre::Result<Launch> {
        Ok(Launch::Stage(Box::new(GripperStage::open(gripper_from_file(&ctx.path(&args.gripper))?))))
    }

    fn check(args: &GripperArgs, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        let path = ctx.path(&args.gripper);
        gripper_from_file(&path)?;
        Ok(vec![path])
    }
}

/// The gripper node's stage.
pub struct GripperStage {
    config: GripperConfig,
    link: Link<GripperDriver>,
    width: f64,
    /// Why the last command failed, reported as the state's fault until one succeeds.
    command_error: Option<String>,
    accepted: u64,
}

impl GripperStage {
    /// Opens the port `config` names (retried on ticks when it fails).
    pub fn open(config: GripperConfig) -> Self {
        let mut node = Self { config, link: Link::down(), width: 0.0, command_error: None, accepted: 0 };
        node.connect();
        node
    }

    fn connect(&mut self) {
        let config = &self.config;
        self.link.ensure(|| GripperDriver::open(config));
    }
}

impl Stage for GripperStage {
    fn on_input(&mut self, id: &str, m: &MetadataParameters, data: &DoraArray, out: &mut Outbox) -> eyre::Result<()> {
        match id {
            "command" => {
                let c = read_gripper_command(m, data)?;
                let result = match self.link.device.as_mut() {
                    Some(d) => d.command(c.id, c.width, c.force).map_err(|e| e.to_string()),
                    None => Err("not connected".to_string()),
                };
                match result {
                    Ok(()) => {
                        self.accepted = c.id;
                        self.command_error = None;
                    }
                    Err(e) => {
                        eprintln!("warning: gripper: command {}: {e}", c.id);
                        self.command_error = Some(e);
                    }
                }
            }
            "tick" => {
                let reading = self.link.device.as_mut().map(GripperDriver::state);
                let (busy, command_id, fault) = match reading {
                    Some(Ok(r)) => {
                        self.width = r.width;
                        (r.busy, r.command_id, r.fault.or_else(|| self.command_error.clone()))
                    }
                    Some(Err(e)) => {
                        if matches!(e, DriverError::Disconnected(_)) {
                            self.link.lose(&e);
                        }
                        (false, self.accepted, Some(e.to_string()))
                    }
                    None => {
                        self.connect();
                        (false, self.accepted, self.link.down_fault())
                    }
                };
                let (m, p) = gripper_state_message(&GripperState { width: self.width, busy, command_id, fault });
                out.send("state", m, p);
            }
            other => eyre::bail!("unexpected input `{other}`"),
        }
        Ok(())
    }
}
