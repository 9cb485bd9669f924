//! Arguments that several nodes take, each with the environment variable a dataflow sets once
//! for all its nodes (in the `&cell` anchor of `dataflow.yml`). A node flattens the ones it
//! needs into its own clap `Args`; a flag given in a node's `args` wins over the variable.

use std::path::PathBuf;

use garmentflow_config::hardware::RobotSettings;
use garmentflow_config::RegionProfile;
use garmentflow_types::CameraModel;

use crate::runtime::{split_profiles, BuildContext};

/// The region profile, or several: the cell then chooses the region per frame.
#[derive(clap::Args, Debug, Clone)]
pub struct ProfileArg {
    /// Region profile (config/regions/<region>.yaml): the stage's variant and parameters. Several,
    /// comma-separated (`collar.yaml,waistband.yaml`): the segmenter picks, per frame, the region
    /// it finds most of, and the other stages follow the region each frame names; they start on
    /// the first.
    #[arg(long, env = "GARMENTFLOW_PROFILE")]
    pub profile: PathBuf,
}

impl ProfileArg {
    /// The profile files named, in order, taken from the dataflow's folder when relative.
    pub fn paths(&self, ctx: &BuildContext) -> Vec<PathBuf> {
        split_profiles(&self.profile).iter().map(|p| ctx.path(p)).collect()
    }

    /// Reads and checks every profile named; the first, which the stage starts on.
    pub fn load(&self, ctx: &BuildContext) -> eyre::Result<RegionProfile> {
        let mut all = self.load_all(ctx)?;
        Ok(all.remove(0).1)
    }

    /// Reads and checks every profile named, with its file.
    pub fn load_all(&self, ctx: &BuildContext) -> eyre::Result<Vec<(PathBuf, RegionProfile)>> {
        let paths = self.paths(ctx);
        if paths.is_empty() {
            eyre::bail!("GARMENTFLOW_PROFILE / --profile names no region profile");
        }
        paths.into_iter().map(|p| Ok((p.clone(), RegionProfile::from_file(&p)?))).collect()
    }

    /// Reads and checks every profile named; the files read.
    pub fn check(&self, ctx: &BuildContext) -> eyre::Result<Vec<PathBuf>> {
        Ok(self.load_all(ctx)?.into_iter().map(|(p, _)| p).collect())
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
