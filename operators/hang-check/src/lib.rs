//! Is a garment hanging on the peg? One depth frame, the camera model and the rod give the
//! answer: cloth is what the camera sees in a volume around and below the rod that is not the
//! peg itself. A garment that slid off lies on the table or the floor, below the volume; a
//! garment that hangs fills it.
//!
//! A garment caught on the rod by a corner, most of it lying on the table beside the post, is
//! not hanging either: the check also counts the cloth it sees lying on the table around the
//! rod's footprint, and says "hanging" only while that is at most a stated share of all the
//! cloth it sees there.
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
    /// Where cloth lying on the table is looked for.
    pub table: TableZone,
}

/// The table around the peg: cloth seen there lies on the table rather than hanging.
#[derive(Debug, Clone, PartialEq)]
pub struct TableZone {
    /// The table top's height (base frame).
    pub top_z: f64,
    /// Points up to this far above the top are the table itself (depth noise, calibration).
    pub clearance: f64,
    /// Cloth up to this high above the top lies on it.
    pub height: f64,
    /// How far from the rod's footprint on the table (horizontally, along and across it).
    pub reach: f64,
    /// Frames where more than this share of the cloth seen (on the table and around the rod)
    /// lies on the table say "not hanging"; 1 turns the test off.
    pub max_share: f64,
}

/// What one frame shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HangReading {
    /// Points of the frame inside the volume that are not the peg.
    pub cloth_points: usize,
    /// Points lying on the table around the rod's footprint (not the post).
    pub table_points: usize,
    /// `cloth_points ≥ min_points`, and at most the zone's `max_share` of all the cloth seen
    /// lies on the table.
    pub hanging: bool,
}

impl HangReading {
    /// The share of the cloth seen that lies on the table (0 when none is seen).
    pub fn table_share(&self) -> f64 {
        let all = self.cloth_points + self.table_points;
        if all == 0 {
            0.0
        } else {
            self.table_points as f64 / all as f64
        }
    }
}

impl TableZone {
    /// Checks the zone's numbers.
    pub fn validate(&self) -> Result<(), HangCheckError> {
        let zone = [self.clearance, self.height, self.reach];
        if !self.top_z.is_finite() || zone.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(HangCheckError::BadVolume(
                "the table zone's height, clearance and reach must be finite and not negative",
            ));
        }
        if self.height <= self.clearance {
            return Err(HangCheckError::BadVolume("the table zone must reach higher than its clearance"));
        }
        if !(0.0..=1.0).contains(&self.max_share) {
            return Err(HangCheckError::BadVolume("the table zone's max_share must lie between 0 and 1"));
        }
        Ok(())
    }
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
        self.table.validate()?;
        let t = &self.table;
        if self.rod_start.z - self.below <= t.top_z + t.height {
            return Err(HangCheckError::BadVolume("the volume around the rod must stop above the table zone"));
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

    /// Whether a base-frame point is cloth lying on the table around the rod's footprint.
    pub fn on_table(&self, p: &Point3) -> bool {
        RodFrame::of(self).on_table(self, p)
    }
}

/// The rod's axis, length and across direction, worked out once per frame rather than per pixel.
struct RodFrame {
    along_unit: Vector3<f64>,
    length: f64,
    across_unit: Option<Vector3<f64>>,
    bar: f64,
    /// The rod seen from above: its horizontal direction (none for a vertical rod) and length.
    footprint_unit: Option<Vector3<f64>>,
    footprint: f64,
}

impl RodFrame {
    fn of(v: &HangVolume) -> Self {
        let axis = v.rod_end - v.rod_start;
        let length = axis.norm();
        let along_unit = axis / length;
        // Horizontal, perpendicular to the rod (none for a vertical rod: every offset is 0).
        let across_unit = Vector3::z().cross(&along_unit).try_normalize(1e-9);
        let flat = Vector3::new(along_unit.x, along_unit.y, 0.0);
        Self {
            along_unit,
            length,
            across_unit,
            bar: v.radius * std::f64::consts::SQRT_2 + v.bar_clearance,
            footprint_unit: flat.try_normalize(1e-9),
            footprint: flat.norm() * length,
        }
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

    fn on_table(&self, v: &HangVolume, p: &Point3) -> bool {
        let t = &v.table;
        let above = p.z - t.top_z;
        if above <= t.clearance || above > t.height {
            return false;
        }
        // Horizontal distance to the rod's footprint (the rod seen from above).
        let d = Vector3::new(p.x - v.rod_start.x, p.y - v.rod_start.y, 0.0);
        let nearest = self.footprint_unit.map_or(Vector3::zeros(), |a| a * d.dot(&a).clamp(0.0, self.footprint));
        if (d - nearest).norm() > t.reach {
            return false;
        }
        // The post's foot is not cloth.
        d.norm() > self.bar
    }
}

impl HangVolume {
    /// The pixel rectangle `(u0, v0, u1, v1)` (inclusive) the bounding boxes of the volume and
    /// the table zone project into, clipped to the image; `None` if the box lies wholly outside the view. The whole
    /// image when a corner lies behind the camera.
    pub fn pixel_bounds(&self, camera: &CameraModel) -> Option<(u32, u32, u32, u32)> {
        let axis = (self.rod_end - self.rod_start).normalize();
        let across = Vector3::z().cross(&axis);
        let across = if across.norm() > 1e-9 { across.normalize() } else { Vector3::x() };
        let length = (self.rod_end - self.rod_start).norm();
        let whole = Some((0, 0, camera.width - 1, camera.height - 1));
        let (mut u0, mut v0, mut u1, mut v1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        let inverse = camera.extrinsics.rotation.inverse();
        let mut corners = Vec::with_capacity(16);
        for along in [-self.beyond_ends, length + self.beyond_ends] {
            for side in self.across {
                for height in [-self.below, self.above] {
                    corners.push(self.rod_start + axis * along + across * side + Vector3::z() * height);
                }
            }
        }
        // The table zone's box: the rod's footprint widened by the reach, clearance to height.
        let t = &self.table;
        let flat = Vector3::new(axis.x, axis.y, 0.0).try_normalize(1e-9).unwrap_or_else(Vector3::x);
        let side = Vector3::z().cross(&flat);
        let foot = Point3::new(self.rod_start.x, self.rod_start.y, t.top_z);
        let footprint = Vector3::new(axis.x, axis.y, 0.0).norm() * length;
        for along in [-t.reach, footprint + t.reach] {
            for sideways in [-t.reach, t.reach] {
                for height in [t.clearance, t.height] {
                    corners.push(foot + flat * along + side * sideways + Vector3::z() * height);
                }
            }
        }
        for corner in corners {
            let p = inverse * (corner - camera.extrinsics.translation);
            if p.z <= 1e-6 {
                return whole;
            }
            let (u, v) = (camera.fx * p.x / p.z + camera.cx, camera.fy * p.y / p.z + camera.cy);
            (u0, v0, u1, v1) = (u0.min(u), v0.min(v), u1.max(u), v1.max(v));
        }
        let (w, h) = (camera.width as f64 - 1.0, camera.height as f64 - 1.0);
        if u1 < 0.0 || v1 < 0.0 || u0 > w || v0 > h {
            return None;
        }
        let clip = |x: f64, max: f64| x.clamp(0.0, max) as u32;
        Some((clip(u0.floor(), w), clip(v0.floor(), h), clip(u1.ceil(), w), clip(v1.ceil(), h)))
    }
}

/// Counts the frame's cloth points in the volume and on the table around the rod (only the
/// pixels their boxes project to are looked at). Pixels without depth are skipped; the frame must be the camera model's size.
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
    let (mut cloth_points, mut table_points) = (0, 0);
    let rod = RodFrame::of(volume);
    if let Some((u0, v0, u1, v1)) = volume.pixel_bounds(camera) {
        for v in v0..=v1 {
            let row = &depth.data[v as usize * depth.width as usize..][..depth.width as usize];
            for u in u0..=u1 {
                if let Some(p) = camera.deproject(u, v, row[u as usize]) {
                    let p = camera.extrinsics.transform_point(&p);
                    if rod.holds_cloth(volume, &p) {
                        cloth_points += 1;
                    } else if rod.on_table(volume, &p) {
                        table_points += 1;
                    }
                }
            }
        }
    }
    let mut reading = HangReading { cloth_points, table_points, hanging: false };
    reading.hanging = cloth_points >= volume.min_points && reading.table_share() <= volume.table.max_share;
    Ok(reading)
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
            table: TableZone { top_z: 0.0, clearance: 0.01, height: 0.05, reach: 0.4, max_share: 0.5 },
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
    fn cloth_on_the_table_is_counted_around_the_rods_footprint_only() {
        let v = volume();
        assert!(v.on_table(&Point3::new(0.0, 0.32 + 0.3, 0.03)), "beside the rod, on the table");
        assert!(v.on_table(&Point3::new(-0.6, 0.32, 0.03)), "behind the post, within reach");
        assert!(!v.on_table(&Point3::new(0.0, 0.32 + 0.3, 0.005)), "the table top itself");
        assert!(!v.on_table(&Point3::new(0.0, 0.32 + 0.3, 0.08)), "above the zone");
        assert!(!v.on_table(&Point3::new(0.0, 0.32 + 0.5, 0.03)), "out of reach across");
        assert!(!v.on_table(&Point3::new(0.7, 0.32, 0.03)), "out of reach past the free end");
        assert!(!v.on_table(&Point3::new(-0.3, 0.32, 0.03)), "the post's foot");
        let between = Point3::new(0.0, 0.32 + 0.1, 0.075);
        assert!(!v.on_table(&between) && !v.holds_cloth(&between), "between the zones: neither");
        let low = Point3::new(0.0, 0.32 + 0.1, 0.03);
        assert!(v.on_table(&low) && !v.holds_cloth(&low), "the zones do not overlap");
    }

    #[test]
    fn a_frame_with_most_of_its_cloth_on_the_table_is_not_hanging() {
        // A camera 1 m above the peg looking straight down: its centre row crosses the rod.
        let mut camera = CameraModel {
            width: 64,
            height: 64,
            fx: 60.0,
            fy: 60.0,
            cx: 31.5,
            cy: 31.5,
            depth_scale: 0.001,
            distortion_model: "plumb_bob".into(),
            distortion_coefficients: vec![0.0; 5],
            extrinsics: garmentflow_types::Pose::identity(),
        };
        camera.extrinsics.translation = Point3::new(-0.05, 0.32, 1.4);
        camera.extrinsics.rotation =
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let v = volume();
        let frame = |hanging_rows: std::ops::Range<usize>, table_rows: std::ops::Range<usize>| {
            let mut raw = vec![1400u16; 64 * 64];
            for (i, d) in raw.iter_mut().enumerate() {
                let row = i / 64;
                if hanging_rows.contains(&row) {
                    *d = 1100; // 0.30 m above the table, beside the rod
                } else if table_rows.contains(&row) {
                    *d = 1370; // 3 cm above the table
                }
            }
            let depth = DepthImage::new(64, 64, raw).unwrap();
            check(&depth, &camera, &v).unwrap()
        };
        // Rows 34–39 see cloth 0.05–0.15 m across the rod; rows 41–48 the table 0.2–0.4 m across.
        let hung = frame(34..40, 42..43);
        assert!(hung.hanging && hung.cloth_points > 0 && hung.table_points > 0, "{hung:?}");
        let caught = frame(34..36, 41..48);
        assert!(!caught.hanging && caught.cloth_points >= v.min_points, "{caught:?}");
        assert!(caught.table_share() > 0.5);
        let off = HangVolume { table: TableZone { max_share: 1.0, ..v.table.clone() }, ..v.clone() };
        let depth_of_caught = {
            let mut raw = vec![1400u16; 64 * 64];
            for (i, d) in raw.iter_mut().enumerate() {
                let row = i / 64;
                *d = if (34..36).contains(&row) {
                    1100
                } else if (41..48).contains(&row) {
                    1370
                } else {
                    1400
                };
            }
            DepthImage::new(64, 64, raw).unwrap()
        };
        let counted = check(&depth_of_caught, &camera, &off).unwrap();
        assert!(counted.hanging && counted.table_points == caught.table_points, "max_share 1 is off: {counted:?}");
        let depth = DepthImage::new(64, 64, vec![1400u16; 64 * 64]).unwrap();
        let bare = check(&depth, &camera, &off).unwrap();
        assert_eq!((bare.cloth_points, bare.table_points), (0, 0), "the bare table is not cloth");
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
        let mut v = volume();
        v.table.max_share = 1.5;
        assert!(v.validate().is_err());
        let mut v = volume();
        v.table.height = 0.2;
        assert!(v.validate().is_err(), "the table zone would overlap the volume");
    }
}
