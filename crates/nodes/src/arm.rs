//! One robot-command path for every arm: the robot node (a UR over URScript) and the sim node
//! (the simulated cell's arm) both take a `robot_command` through [`ArmGate::command`], so the
//! motion gate, the refusal bookkeeping and the reply are the same whichever arm moves.

use garmentflow_drivers::DriverError;
use garmentflow_executive::{Command, MotionCommand};
use garmentflow_motion::{check_motion, Envelope, GateRefusal, Joints, Motion};
use garmentflow_sim::SimError;

/// Why a robot command was not carried out.
#[derive(Debug, thiserror::Error)]
pub enum ArmError {
    /// The gate refused the motion (kept in [`ArmGate::refused`] until the next one passes).
    #[error("command {id} refused: {refusal}")]
    Refused {
        /// The motion's id.
        id: u64,
        /// Why.
        refusal: GateRefusal,
    },
    /// A gripper command came on the arm's input.
    #[error("a gripper command on robot_command")]
    NotAnArmCommand,
    /// No arm is connected (the link is down).
    #[error("not connected")]
    NotConnected,
    /// The command's id does not fit the controller's integer register.
    #[error("command id {0} is beyond u32")]
    IdOutOfRange(u64),
    /// The hardware arm's driver failed.
    #[error(transparent)]
    Driver(#[from] DriverError),
    /// The simulated arm refused or failed.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// What the command path needs of an arm.
pub trait Arm {
    /// The measured joints and the fault the arm reports, if any, when a motion arrives.
    fn reading(&mut self) -> Result<(Joints, Option<String>), ArmError>;
    /// Starts a motion that passed the gate.
    fn execute(&mut self, m: &MotionCommand) -> Result<(), ArmError>;
    /// Stops the arm where it is.
    fn stop(&mut self) -> Result<(), ArmError>;
}

/// The refusal and acceptance bookkeeping of one arm's commands.
#[derive(Debug, Default)]
pub struct ArmGate {
    /// The last refused motion and why, until the next accepted one (reported beside the state,
    /// not as a fault: the arm can still move).
    pub refused: Option<(u64, String)>,
    /// The last motion the arm accepted.
    pub accepted: u64,
}

impl ArmGate {
    /// Carries out `command` on `arm`: a stop at once; a motion only after it passes the gate
    /// (the `envelope`, with its arm's kinematics) from the arm's measured joints, else it is
    /// recorded as refused.
    pub fn command(&mut self, envelope: &Envelope, command: Command, arm: &mut dyn Arm) -> Result<(), ArmError> {
        match command {
            Command::Stop => arm.stop(),
            Command::Gripper(_) => Err(ArmError::NotAnArmCommand),
            Command::Motion(m) => {
                let (joints, fault) = arm.reading()?;
                let motion = Motion { waypoints: &m.waypoints, duration: m.duration, flange: &m.flange };
                if let Err(refusal) = check_motion(&envelope.arm, envelope, motion, &joints, fault.as_deref()) {
                    self.refused = Some((m.id, refusal.to_string()));
                    return Err(ArmError::Refused { id: m.id, refusal });
                }
                arm.execute(&m)?;
                self.accepted = m.id;
                self.refused = None;
                Ok(())
            }
        }
    }
}
