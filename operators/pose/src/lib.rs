//! Pose operator core (paper §III-B-3): the 6-D grasp pose from the PCA of the grasp region.
//!
//! In the camera frame the approach axis `Z` is the region's normal (smallest eigenvector) pointing
//! away from the camera, `Y` is the region's long axis (largest eigenvector) and `X = Y × Z` is the
//! gripper's closing direction. The pose is then mapped into the robot base frame.

use garmentflow_types::geometry::quaternion_xyzw;
use garmentflow_types::{Pca, Point3, Pose};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};

/// The paper's pre-grasp offset: 50 mm back along the approach.
pub const DEFAULT_PRE_GRASP_OFFSET: f64 = 0.05;

/// Below this the sign of `Y.x` is not trusted and `Y.y` decides.
const SIGN_EPSILON: f64 = 1e-9;

/// A grasp pose in the robot base frame, with its camera-frame origin and the pre-grasp pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspPose {
    /// The grasp point in the camera frame, metres.
    pub position_camera: Point3,
    /// The grasp pose in the robot base frame.
    pub grasp: Pose,
    /// Approach direction (the gripper's Z axis) in the base frame.
    pub approach: Point3,
    /// Closing direction (the gripper's X axis) in the base frame.
    pub closing: Point3,
    /// The pre-grasp pose: back along the approach, same orientation.
    pub pre_grasp: Pose,
}

impl GraspPose {
    /// The grasp rotation as `[x, y, z, w]` with `w ≥ 0`.
    pub fn rotation_xyzw(&self) -> [f64; 4] {
        quaternion_xyzw(&self.grasp.rotation)
    }
}

/// The gripper axes `[X, Y, Z]` in the camera frame for a grasp at `point_camera` whose region
/// has principal components `pca`.
pub fn grasp_axes_camera(point_camera: &Point3, pca: &Pca) -> [Point3; 3] {
    let mut z = pca.eigenvectors[0];
    if z.dot(point_camera) < 0.0 {
        z = -z;
    }
    let mut y = pca.eigenvectors[2];
    let flip = if y.x.abs() < SIGN_EPSILON { y.y < 0.0 } else { y.x < 0.0 };
    if flip {
        y = -y;
    }
    [y.cross(&z), y, z]
}

/// A grasp at `point_camera` (camera frame) with a fixed orientation, whatever the cloth does:
/// straight down (the gripper's Z is the base's −Z) and closing along the base's X. The
/// Predicted-Point baseline (B1) grasps this way.
pub fn top_down_pose(point_camera: &Point3, extrinsics: &Pose, pre_grasp_offset: f64) -> GraspPose {
    let (approach, closing) = (Point3::new(0.0, 0.0, -1.0), Point3::new(1.0, 0.0, 0.0));
    let r_world = Matrix3::from_columns(&[closing, approach.cross(&closing), approach]);
    base_frame_pose(point_camera, r_world, extrinsics, pre_grasp_offset)
}

/// The grasp pose for the point `point_camera` (camera frame) with region PCA `pca`, mapped by the
/// camera's `extrinsics` into the base frame; the pre-grasp lies `pre_grasp_offset` metres back
/// along the approach.
pub fn grasp_pose(point_camera: &Point3, pca: &Pca, extrinsics: &Pose, pre_grasp_offset: f64) -> GraspPose {
    let [x, y, z] = grasp_axes_camera(point_camera, pca);
    let r_ext = extrinsics.rotation.to_rotation_matrix();
    let r_world = r_ext.matrix() * Matrix3::from_columns(&[x, y, z]);
    base_frame_pose(point_camera, r_world, extrinsics, pre_grasp_offset)
}

/// The grasp at `point_camera` whose gripper axes in the base frame are `r_world`'s columns.
fn base_frame_pose(
    point_camera: &Point3,
    r_world: Matrix3<f64>,
    extrinsics: &Pose,
    pre_grasp_offset: f64,
) -> GraspPose {
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r_world));
    let position = extrinsics.transform_point(point_camera);
    let approach: Point3 = r_world.column(2).into();
    let closing: Point3 = r_world.column(0).into();
    GraspPose {
        position_camera: *point_camera,
        grasp: Pose { translation: position, rotation },
        approach,
        closing,
        pre_grasp: Pose { translation: position - pre_grasp_offset * approach, rotation },
    }
}
