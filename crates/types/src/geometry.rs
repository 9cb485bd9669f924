//! Points and poses, in metres and unit quaternions.

use nalgebra::{UnitQuaternion, Vector3};

/// A 3-D point or direction in metres.
pub type Point3 = Vector3<f64>;

/// A rigid pose: `p_parent = rotation · p_child + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position of the child frame's origin in the parent frame, metres.
    pub translation: Point3,
    /// Orientation of the child frame in the parent frame.
    pub rotation: UnitQuaternion<f64>,
}

impl Pose {
    /// The identity pose.
    pub fn identity() -> Self {
        Self { translation: Point3::zeros(), rotation: UnitQuaternion::identity() }
    }

    /// Maps a point from the child frame into the parent frame.
    pub fn transform_point(&self, p: &Point3) -> Point3 {
        self.rotation * p + self.translation
    }

    /// The quaternion as `[x, y, z, w]` in the hemisphere `w ≥ 0`, the convention of our outputs.
    pub fn rotation_xyzw(&self) -> [f64; 4] {
        quaternion_xyzw(&self.rotation)
    }
}

/// A unit quaternion as `[x, y, z, w]`, sign chosen so that `w ≥ 0`.
pub fn quaternion_xyzw(q: &UnitQuaternion<f64>) -> [f64; 4] {
    let c = q.coords; // nalgebra stores [i, j, k, w]
    if c.w < 0.0 {
        [-c.x, -c.y, -c.z, -c.w]
    } else {
        [c.x, c.y, c.z, c.w]
    }
}
