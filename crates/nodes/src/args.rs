//! Arguments that several nodes take, each with the environment variable a dataflow sets once
//! for all its nodes (in the `&cell` anchor of `dataflow.yml`). A node flattens the ones it
//! needs into its own clap `Args`; a flag given in a node's `args` wins over the variable.

use std::path::PathBuf;

use garmentflow_config::hardware::RobotSettings;
use garmentflow_config::RegionProfile;
use garmentflow_types::CameraModel;

use crate::runtime::BuildContext;

/// The region profile.
#[derive(clap::Args, Debug, Clone)]
pub struct ProfileArg {
    /// Region profile (config/regions/<region>.yaml): the stage's variant and parameters.
    #[arg(long, env = "GARMENTFLOW_PROFILE")]
    pub profile: PathBuf,
}

impl ProfileArg {
    /// Reads and checks the profile.
    pub fn load(&self, ctx: &BuildContext) -> eyre::Result<RegionProfile> {
        Ok(RegionProfile::from_file(&ctx.path(&self.profile))?)
    }

    /// Reads and checks the profile; the file read.
    pub fn check(&self, ctx: &BuildContext) -> eyre::Result<PathBuf> {
        self.load(ctx).map(|_| ctx.path(&self.profile))
    }
}

/// The camera model.
#[derive(clap::Args, Debug, Clone)]
pub struct CameraArg {
    /// Camera model (config/camera.yaml): intrinsics, depth scale and the camera's pose.
    #[arg(long, env = "GARMENTFLOW_CAMERA")]
    pub camera: PathBuf,
}

impl CameraArg {
    /// Reads and checks the camera model.
    pub fn load(&self, ctx: &BuildContext) -> eyre::Result<CameraModel> {
        Ok(CameraModel::from_yaml_file(&ctx.path(&self.camera))?)
    }

    /// Reads and checks the camera model; the file read.
    pub fn check(&self, ctx: &BuildContext) -> eyre::Result<PathBuf> {
        self.load(ctx).map(|_| ctx.path(&self.camera))
    }
}

/// The arm: its controller, kinematics and safety envelope.
#[derive(clap::Args, Debug, Clone)]
pub struct RobotArg {
    /// The arm (config/robot.yaml): controller address and the safety envelope it names (the
    /// envelope names the arm model).
    #[arg(long, env = "GARMENTFLOW_ROBOT")]
    pub robot: PathBuf,
}

impl RobotArg {
    /// Reads and checks the arm's settings and its envelope.
    pub fn load(&self, ctx: &BuildContext) -> eyre::Result<RobotSettings> {
        Ok(RobotSettings::from_file(&ctx.path(&self.robot))?)
    }

    /// Reads and checks the arm's settings and envelope (connecting to nothing); the file read.
    pub fn check(&self, ctx: &BuildContext) -> eyre::Result<PathBuf> {
        self.load(ctx).map(|_| ctx.path(&self.robot))
    }
}
