//! Is a garment hanging on the peg? One depth frame, the camera model and the rod give the
//! answer: cloth is what the camera sees in a volume around and below the rod that is not the
//! peg itself. A garment that slid off lies on the table or the floor, below the volume; a
//! garment that hangs fills it.
//!
//! The check is per frame; whether the answer held long enough is the caller's (the
//! `hang-check` node counts how long it has said yes without a break).

use garmentflow_types::{CameraModel, DepthImage, Point3};
use nalgebra::Vector3;

/// Where to look, in the robot base frame (metres).
#[derive(Debug, Clone, PartialEq)]
pub struct HangVolume {
    /// The rod's axis, from the post's top to the rod's free end. The post stands under
    /// `rod_start`.
    pub rod_start: Point3,
    /// The rod's free end.
    pub rod_end: Point3,
    /// Half the bars' thickness (square bars: a bar's points lie within `radius·√2` of its axis).
    pub radius: f64,
    /// Points this much beyond a bar's surface still count as the bar (depth noise, calibration).
    pub bar_clearance: f64,
    /// Where across the rod cloth is looked for, `[near, far]` metres: horizontal offsets from
    /// the rod's axis along `up × rod direction` (for a rod along +x, +y). A garment hangs on
    /// either side; a range on one side leaves out where something else (an arm) may stand.
    pub across: [f64; 2],
    /// How far below the rod's axis.
    pub below: f64,
    /// How far above it (cloth draped over the rod rises above the axis).
    pub above: f64,
    /// How far past the rod's ends along its axis.
    pub beyond_ends: f64,
    /// Frames with at least this many cloth points in the volume say "hanging".
    pub min_points: usize,
}

/// What one frame shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HangReading {
    /// Points of the frame inside the volume that are not the peg.
    pub cloth_points: usize,
    /// `cloth_points ≥ min_points`.
    pub hanging: bool,
}

/// A frame the check cannot read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HangCheckError {
    /// The frame is not the camera model's size.
    #[error("the depth frame is {got_w}x{got_h} but the camera model is {want_w}x{want_h}")]
    SizeMismatch {
        /// The frame's width.
        got_w: u32,
        /// The frame's height.
        got_h: u32,
        /// The camera model's width.
        want_w: u32,
        /// The camera model's height.
        want_h: u32,
    },
    /// The volume has a non-finite or negative extent, or a rod of no length.
    #[error("the hang-check volume is not usable: {0}")]
    BadVolume(&'static str),
}

impl HangVolume {
    /// Checks the volume's numbers (a caller reading them from a file reports the error there).
    pub fn validate(&self) -> Result<(), HangCheckError> {
        let finite = self.rod_start.iter().chain(self.rod_end.iter()).all(|c| c.is_finite());
        if !finite {
            return Err(HangCheckError::BadVolume("the rod's ends must be finite"));
        }
        if (self.rod_end - self.rod_start).norm() < 1e-6 {
            return Err(HangCheckError::BadVolume("the rod has no length"));
        }
        let extents = [self.radius, self.bar_clearance, self.below, self.above, self.beyond_ends];
        if extents.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(HangCheckError::BadVolume("radius, clearance and extents must be finite and not negative"));
        }
        let [near, far] = self.across;
        if !(near.is_finite() && far.is_finite() && near < far) {
            return Err(HangCheckError::BadVolume("across must be two finite offsets, near before far"));
        }
        let bar = self.radius * std::f64::consts::SQRT_2 + self.bar_clearance;
        if near.abs().max(far.abs()) <= bar {
            return Err(HangCheckError::BadVolume("across must extend past the rod's surface"));
        }
        Ok(())
    }

    /// Whether a base-frame point is cloth in the volume: inside it and clear of the bars.
    pub fn holds_cloth(&self, p: &Point3) -> bool {
        RodFrame::of(self).holds_cloth(self, p)
    }
}

/// The rod's axis, length and across direction, worked out once per frame rather than per pixel.
struct RodFrame {
    along_unit: Vector3<f64>,
    length: f64,
    across_unit: Option<Vector3<f64>>,
    bar: f64,
}

impl RodFrame {
    fn of(v: &HangVolume) -> Self {
        let axis = v.rod_end - v.rod_start;
        let length = axis.norm();
        let along_unit = axis / length;
        // Horizontal, perpendicular to the rod (none for a vertical rod: every offset is 0).
        let across_unit = Vector3::z().cross(&along_unit).try_normalize(1e-9);
        Self { along_unit, length, across_unit, bar: v.radius * std::f64::consts::SQRT_2 + v.bar_clearance }
    }

    fn holds_cloth(&self, v: &HangVolume, p: &Point3) -> bool {
        let d = p - v.rod_start;
        let along = d.dot(&self.along_unit);
        if along < -v.beyond_ends || along > self.length + v.beyond_ends {
            return false;
        }
        let height = d.z;
        if height < -v.below || height > v.above {
            return false;
        }
        let across = self.across_unit.map_or(0.0, |a| d.dot(&a));
        if across < v.across[0] || across > v.across[1] {
            return false;
        }
        // The rod: distance from its axis (within its length).
        let radial = (d - self.along_unit * along.clamp(0.0, self.length)).norm();
        if radial <= self.bar {
            return false;
        }
        // The post: a vertical bar down from the rod's start.
        let horizontal_to_post = Vector3::new(d.x, d.y, 0.0).norm();
        !(horizontal_to_post <= self.bar && height <= 0.0)
    }
}

impl HangVolume {
    /// The pixel rectangle `(u0, v0, u1, v1)` (inclusive) the volume's bounding box projects
    /// into, clipped to the image; `None` if the box lies wholly outside the view. The whole
    /// image when a corner lies behind the camera.
    pub fn pixel_bounds(&self, camera: &CameraModel) -> Option<(u32, u32, u32, u32)> {
        let axis = (self.rod_end - self.rod_start).normalize();
        let across = Vector3::z().cross(&axis);
        let across = if across.norm() > 1e-9 { across.normalize() } else { Vector3::x() };
        let length = (self.rod_end - self.rod_start).norm();
        let whole = Some((0, 0, camera.width - 1, camera.height - 1));
        let (mut u0, mut v0, mut u1, mut v1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        let inverse = camera.extrinsics.rotation.inverse();
        for along in [-self.beyond_ends, length + self.beyond_ends] {
            for side in self.across {
                for height in [-self.below, self.above] {
                    let corner = self.rod_start + axis * along + across * side + Vector3::z() * height;
                    let p = inverse * (corner - camera.extrinsics.translation);
                    if p.z <= 1e-6 {
                        return whole;
                    }
                    let (u, v) = (camera.fx * p.x / p.z + camera.cx, camera.fy * p.y / p.z + camera.cy);
                    (u0, v0, u1, v1) = (u0.min(u), v0.min(v), u1.max(u), v1.max(v));
                }
            }
        }
        let (w, h) = (camera.width as f64 - 1.0, camera.height as f64 - 1.0);
        if u1 < 0.0 || v1 < 0.0 || u0 > w || v0 > h {
            return None;
        }
        let clip = |x: f64, max: f64| x.clamp(0.0, max) as u32;
        Some((clip(u0.floor(), w), clip(v0.floor(), h), clip(u1.ceil(), w), clip(v1.ceil(), h)))
    }
}

/// Counts the frame's cloth points in the volume (only the pixels its box projects to are
/// looked at). Pixels without depth are skipped; the frame must be the camera model's size.
pub fn check(depth: &DepthImage<'_>, camera: &CameraModel, volume: &HangVolume) -> Result<HangReading, HangCheckError> {
    if (depth.width, depth.height) != (camera.width, camera.height) {
        return Err(HangCheckError::SizeMismatch {
            got_w: depth.width,
            got_h: depth.height,
            want_w: camera.width,
            want_h: camera.height,
        });
    }
    volume.validate()?;
    let mut cloth_points = 0;
    let rod = RodFrame::of(volume);
    if let Some((u0, v0, u1, v1)) = volume.pixel_bounds(camera) {
        for v in v0..=v1 {
            let row = &depth.data[v as usize * depth.width as usize..][..depth.width as usize];
            for u in u0..=u1 {
                if let Some(p) = camera.deproject(u, v, row[u as usize]) {
                    if rod.holds_cloth(volume, &camera.extrinsics.transform_point(&p)) {
                        cloth_points += 1;
                    }
                }
            }
        }
    }
    Ok(HangReading { cloth_points, hanging: cloth_points >= volume.min_points })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn volume() -> HangVolume {
        HangVolume {
            rod_start: Point3::new(-0.3, 0.32, 0.4),
            rod_end: Point3::new(0.2, 0.32, 0.4),
            radius: 0.035,
            bar_clearance: 0.01,
            across: [-0.15, 0.15],
            below: 0.3,
            above: 0.08,
            beyond_ends: 0.05,
            min_points: 10,
        }
    }

    #[test]
    fn the_bars_are_not_cloth_and_the_volume_has_edges() {
        let v = volume();
        assert!(!v.holds_cloth(&Point3::new(0.0, 0.32, 0.4)), "the rod's axis");
        assert!(!v.holds_cloth(&Point3::new(0.0, 0.32 + 0.045, 0.4)), "the rod's face");
        assert!(!v.holds_cloth(&Point3::new(-0.3, 0.32, 0.2)), "the post");
        assert!(v.holds_cloth(&Point3::new(0.0, 0.32 + 0.08, 0.3)), "cloth beside and below the rod");
        assert!(v.holds_cloth(&Point3::new(0.0, 0.32 - 0.08, 0.2)), "on the near side too");
        assert!(!v.holds_cloth(&Point3::new(0.0, 0.32, 0.05)), "too far below: the table");
        assert!(!v.holds_cloth(&Point3::new(0.0, 0.32 + 0.2, 0.3)), "too far across");
        assert!(!v.holds_cloth(&Point3::new(0.3, 0.35, 0.3)), "past the free end");
        assert!(v.holds_cloth(&Point3::new(0.23, 0.35, 0.3)), "within the margin past the end");
        let far_side = HangVolume { across: [0.02, 0.15], ..v };
        assert!(!far_side.holds_cloth(&Point3::new(0.0, 0.32 - 0.08, 0.2)), "the near side is left out");
        assert!(far_side.holds_cloth(&Point3::new(0.0, 0.32 + 0.08, 0.2)));
    }

    #[test]
    fn bad_volumes_are_refused() {
        let mut v = volume();
        v.rod_end = v.rod_start;
        assert_eq!(v.validate(), Err(HangCheckError::BadVolume("the rod has no length")));
        let mut v = volume();
        v.below = f64::NAN;
        assert!(v.validate().is_err());
        let mut v = volume();
        v.across = [-0.03, 0.03];
        assert!(v.validate().is_err());
        let mut v = volume();
        v.across = [0.1, 0.05];
        assert!(v.validate().is_err());
    }
}
