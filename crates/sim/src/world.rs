//! The simulated cell's layout (`config/sim.yaml`) and the MuJoCo scene built from it.
//!
//! The scene, in the robot base frame (metres, z up): the table top is the plane `z = table_z`
//! (an infinite plane for contacts, the configured rectangle for the camera); the peg is a post
//! with a horizontal rod (square bars); the gripper is a mocap body placed at the flange every step with two
//! position-controlled fingers sliding along the tool's X (the arm's links are not in the MJCF:
//! they would not collide with anything; the camera draws them from the UR kinematics); each
//! garment is a MuJoCo flex (one body with three slide joints per vertex, inextensible edges).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use garmentflow_motion::Envelope;
use garmentflow_types::config_file::{parse_yaml_text, read_text};
pub use garmentflow_types::Peg;
use garmentflow_types::{CameraModel, InputError};
use serde::Deserialize;

use crate::garment::{GarmentMesh, GarmentSpec};

/// The table: its top height and the rectangle the camera sees.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Table {
    /// Height of the top, metres: the envelope's `table_z` (`config/safety.yaml` states it once
    /// for the cell; a `z:` here is refused).
    #[serde(skip)]
    pub z: f64,
    /// Centre of the rectangle, `[x, y]`.
    pub centre: [f64; 2],
    /// Size of the rectangle, `[x, y]`.
    pub size: [f64; 2],
}

/// The parallel gripper on the flange.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gripper {
    /// Flange to fingertips, metres: the envelope's `tool_length` (stated once, in
    /// `config/safety.yaml`).
    #[serde(skip)]
    pub tool_length: f64,
    /// Finger length (the fingers end at the fingertips).
    pub finger_length: f64,
    /// Pad size: `[along the closing axis, across, along the approach]`.
    pub pad: [f64; 3],
    /// The fingers' stroke: their widest opening, metres (the executive commands at most this).
    pub max_width: f64,
    /// Finger speed, m/s.
    pub speed: f64,
    /// Pad friction coefficient.
    pub friction: f64,
}

/// The RealSense error model.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthNoise {
    /// Sub-pixel disparity accuracy (D435i: 0.08).
    pub subpixel: f64,
    /// Stereo baseline, metres (D435i: 0.05).
    pub baseline: f64,
    /// Depth change between neighbouring pixels beyond which the pixel is lost (a hole), metres.
    pub edge_hole_step: f64,
}

/// Where a scene's garments must come to rest for the scene to count (`landing:`): every
/// garment's region, at its centroid, on the table the camera sees and inside the ring around the
/// arm's base axis where the arm reaches every approach a grasp may take. An operator puts down
/// again a garment that lands elsewhere; a scene whose region lies out of reach tests the cell's
/// layout, not a grasp method.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Landing {
    /// Nearest the base axis, metres (horizontal).
    pub min_radius: f64,
    /// Farthest from the base axis, metres (horizontal).
    pub max_radius: f64,
    /// Drops per scene (the first included) before the scene is refused.
    pub max_drops: u32,
}

impl Landing {
    /// Is the horizontal point `[x, y]` inside the ring?
    pub fn in_reach(&self, x: f64, y: f64) -> bool {
        (self.min_radius..=self.max_radius).contains(&x.hypot(y))
    }
}

/// MuJoCo's constraint solver (both solve the same convex problem; they differ in cost).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Solver {
    /// Newton's method: few iterations, each factorising the constraint Hessian.
    Newton,
    /// Conjugate gradient: more, far cheaper iterations (MuJoCo's advice for large models such
    /// as cloth with thousands of degrees of freedom).
    Cg,
}

impl Solver {
    /// The MJCF `solver` attribute.
    pub fn mjcf_name(self) -> &'static str {
        match self {
            Solver::Newton => "Newton",
            Solver::Cg => "CG",
        }
    }
}

/// The whole cell layout, as `config/sim.yaml` gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct CellLayout {
    /// The file it came from (for messages).
    pub source: PathBuf,
    /// The virtual D435i.
    pub camera: CameraModel,
    /// The camera file it was read from.
    pub camera_file: PathBuf,
    /// Physics step, seconds.
    pub timestep: f64,
    /// MuJoCo's constraint solver.
    pub solver: Solver,
    /// Its most iterations per step (it stops earlier once converged).
    pub solver_iterations: u32,

    /// The table.
    pub table: Table,
    /// Where scenes must come to rest (None: anywhere, every first drop counts).
    pub landing: Option<Landing>,
    /// The peg (`peg:`, `config/peg.yaml`: the hang check reads the same file).
    pub peg: Peg,
    /// The gripper.
    pub gripper: Gripper,
    /// Depth noise.
    pub noise: DepthNoise,
    /// Camera frames per simulated second.
    pub fps: f64,
    /// The peg camera (`peg_camera:`), a second depth camera looking at the peg for the hang
    /// check, with its file and frames per simulated second; None: the cell has none.
    pub peg_camera: Option<PegCamera>,
    /// The cell's safety envelope (`safety:`): the arm model, the table's height and the tool
    /// length come from it, and the sim node checks every motion against it.
    pub envelope: Envelope,
    /// Arm joints when the simulation starts (a real arm is wherever it was left; the
    /// executive's first move takes it home).
    pub start_joints: [f64; 6],
    /// How far the region band is drawn proud of the cloth, metres (0: flush, the flex as it
    /// is); see [`crate::render::drawn_vertices`].
    pub region_relief: f64,
}

/// A second depth camera, looking at the peg.
#[derive(Debug, Clone, PartialEq)]
pub struct PegCamera {
    /// Its model (intrinsics, pose).
    pub camera: CameraModel,
    /// The file it was read from.
    pub file: PathBuf,
    /// Frames per simulated second.
    pub fps: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPegCamera {
    camera: PathBuf,
    fps: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLayout {
    camera: PathBuf,
    safety: PathBuf,
    timestep: f64,
    solver: Solver,
    solver_iterations: u32,

    fps: f64,
    #[serde(default)]
    peg_camera: Option<RawPegCamera>,
    start_joints: [f64; 6],
    table: Table,
    #[serde(default)]
    landing: Option<Landing>,
    peg: PathBuf,
    gripper: Gripper,
    noise: DepthNoise,
    #[serde(default)]
    region_relief: f64,
}

impl CellLayout {
    /// Reads `config/sim.yaml` (and the camera file it names, relative to it).
    pub fn from_yaml_file(path: &Path) -> Result<Self, InputError> {
        Self::from_yaml_str(&read_text(path)?, path)
    }

    /// Parses layout YAML read from `path` (the files it names are relative to `path`'s folder).
    pub fn from_yaml_str(text: &str, path: &Path) -> Result<Self, InputError> {
        let (mut raw, text): (RawLayout, _) = parse_yaml_text(text, path)?;
        let err = |key: &str, msg: String| text.error(key, msg);
        let dir = path.parent().unwrap_or(Path::new("."));
        let camera_path = dir.join(&raw.camera);
        let camera = CameraModel::from_yaml_file(&camera_path)?;
        let envelope = Envelope::from_yaml_file(&dir.join(&raw.safety))?;
        let peg = Peg::from_yaml_file(&dir.join(&raw.peg))?;
        let peg_camera = match &raw.peg_camera {
            Some(p) => {
                if !(p.fps.is_finite() && p.fps > 0.0 && p.fps <= raw.fps) {
                    return Err(err("fps", format!("peg_camera fps must be positive and at most fps, not {}", p.fps)));
                }
                let file = dir.join(&p.camera);
                Some(PegCamera { camera: CameraModel::from_yaml_file(&file)?, file, fps: p.fps })
            }
            None => None,
        };
        raw.table.z = envelope.table_z;
        raw.gripper.tool_length = envelope.tool_length;
        let positive = [
            ("timestep", raw.timestep),
            ("fps", raw.fps),
            ("finger_length", raw.gripper.finger_length),
            ("max_width", raw.gripper.max_width),
            ("speed", raw.gripper.speed),
            ("baseline", raw.noise.baseline),
            ("edge_hole_step", raw.noise.edge_hole_step),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(err(key, format!("{key} must be a positive number, not {v}")));
            }
        }
        if !(1..=1000).contains(&raw.solver_iterations) {
            return Err(err(
                "solver_iterations",
                format!("solver_iterations must be 1 to 1000, not {}", raw.solver_iterations),
            ));
        }
        if raw.timestep > 0.02 {
            return Err(err("timestep", format!("timestep {} s is too coarse for cloth (≤ 0.02)", raw.timestep)));
        }
        if raw.gripper.finger_length >= raw.gripper.tool_length {
            return Err(err("finger_length", "finger_length must be shorter than the envelope's tool_length".into()));
        }
        if raw.table.size.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(err("size", "table size must be two positive numbers".into()));
        }
        if let Some(l) = &raw.landing {
            if !(l.min_radius.is_finite()
                && l.max_radius.is_finite()
                && 0.0 <= l.min_radius
                && l.min_radius < l.max_radius)
            {
                return Err(err(
                    "landing",
                    format!("landing needs 0 ≤ min_radius < max_radius, not {} and {}", l.min_radius, l.max_radius),
                ));
            }
            if !(1..=100).contains(&l.max_drops) {
                return Err(err("max_drops", format!("max_drops must be 1 to 100, not {}", l.max_drops)));
            }
        }
        if !(raw.region_relief.is_finite() && (0.0..=0.05).contains(&raw.region_relief)) {
            return Err(err("region_relief", format!("region_relief must be 0 to 0.05 m, not {}", raw.region_relief)));
        }
        if raw.noise.subpixel < 0.0 || raw.gripper.friction < 0.0 {
            return Err(err("friction", "friction and noise must not be negative".into()));
        }
        Ok(Self {
            source: path.to_path_buf(),
            camera,
            camera_file: camera_path,
            timestep: raw.timestep,
            solver: raw.solver,
            solver_iterations: raw.solver_iterations,

            table: raw.table,
            landing: raw.landing,
            peg,
            gripper: raw.gripper,
            noise: raw.noise,
            fps: raw.fps,
            peg_camera,
            envelope,
            start_joints: raw.start_joints,
            region_relief: raw.region_relief,
        })
    }

    /// The layout in the repository's `config/sim.yaml` (for tests and benchmarks).
    pub fn repository_default() -> Result<Self, InputError> {
        let root = Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
            .join("../../config/sim.yaml");
        Self::from_yaml_file(&root)
    }

    /// The rod's axis: from the post top along +X.
    pub fn rod(&self) -> ([f64; 3], [f64; 3]) {
        self.peg.rod(self.table.z)
    }
}

/// A garment placed in the scene: its mesh and its pose (garment frame to base frame).
#[derive(Debug, Clone)]
pub struct PlacedGarment {
    /// The variant.
    pub spec: GarmentSpec,
    /// Its flat mesh.
    pub mesh: GarmentMesh,
    /// Vertex positions in the base frame at the start.
    pub start: Vec<[f64; 3]>,
}

/// Names used in the MJCF, shared with [`crate::cell`].
pub mod names {
    /// The gripper's mocap body.
    pub const TOOL: &str = "tool";
    /// The fingers' slide joints.
    pub const FINGERS: [&str; 2] = ["finger_left", "finger_right"];
    /// The fingers' actuators.
    pub const FINGER_ACTUATORS: [&str; 2] = ["drive_left", "drive_right"];
    /// The flex of garment `i`.
    pub fn garment(i: usize) -> String {
        format!("garment{i}")
    }
}

fn list(values: &[f64]) -> String {
    let mut s = String::new();
    for (i, v) in values.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        let _ = write!(s, "{v:.6}");
    }
    s
}

/// The MJCF of the cell with `garments` at their start positions.
pub fn mjcf(layout: &CellLayout, garments: &[PlacedGarment]) -> String {
    let g = &layout.gripper;
    let t = &layout.table;
    let p = &layout.peg;
    let (rod_a, rod_b) = layout.rod();
    let mut x = String::new();
    let _ = writeln!(x, "<mujoco model=\"garmentflow-cell\">");
    let _ = writeln!(
        x,
        "  <option timestep=\"{}\" integrator=\"implicitfast\" cone=\"pyramidal\" solver=\"{}\" iterations=\"{}\" ls_iterations=\"10\"/>",
        layout.timestep,
        layout.solver.mjcf_name(),
        layout.solver_iterations
    );
    let _ = writeln!(x, "  <size memory=\"64M\"/>");
    // Collision classes: geoms are type 1 / affinity 2, garments type 2 / affinity 1, so cloth
    // meets the table, peg and pads but neither other garments nor itself (flex–flex contacts
    // cost ~100× a garment's own simulation here); the geoms do not meet each other.
    let _ = writeln!(x, "  <default><geom contype=\"1\" conaffinity=\"2\"/></default>");
    let _ = writeln!(x, "  <worldbody>");
    let _ = writeln!(x, "    <light pos=\"0.5 0 2\" dir=\"0 0 -1\"/>");
    // The table top: an infinite plane for contacts (cheap: one contact per flex vertex).
    let _ = writeln!(
        x,
        "    <geom name=\"table\" type=\"plane\" pos=\"{} {} {}\" size=\"{} {} 0.01\" friction=\"0.6\" rgba=\"0.55 0.45 0.35 1\"/>",
        t.centre[0],
        t.centre[1],
        t.z,
        t.size[0] / 2.0,
        t.size[1] / 2.0
    );
    // The peg as square bars: flex triangles collide with boxes element-wise, while a capsule
    // meets only the vertex spheres and slips between them.
    let _ = writeln!(
        x,
        "    <geom name=\"post\" type=\"box\" pos=\"{} {} {}\" size=\"{} {} {}\" friction=\"{}\" rgba=\"0.3 0.3 0.3 1\"/>",
        p.post[0],
        p.post[1],
        t.z + p.height / 2.0,
        p.radius,
        p.radius,
        p.height / 2.0,
        p.friction
    );
    let _ = writeln!(
        x,
        "    <geom name=\"rod\" type=\"box\" pos=\"{}\" size=\"{} {} {}\" friction=\"{}\" rgba=\"0.3 0.3 0.3 1\"/>",
        list(&[(rod_a[0] + rod_b[0]) / 2.0, rod_a[1], rod_a[2]]),
        p.rod_length / 2.0,
        p.radius,
        p.radius,
        p.friction
    );
    // The gripper: the palm (no contacts), two fingers with pads at the tips.
    let palm_len = g.tool_length - g.finger_length;
    let finger_z = palm_len + g.finger_length / 2.0;
    let pad_z = g.tool_length - g.pad[2] / 2.0;
    let _ = writeln!(x, "    <body name=\"{}\" mocap=\"true\">", names::TOOL);
    let _ = writeln!(
        x,
        "      <geom name=\"palm\" type=\"box\" pos=\"0 0 {}\" size=\"{} 0.02 {}\" contype=\"0\" conaffinity=\"0\" rgba=\"0.2 0.2 0.2 1\"/>",
        palm_len / 2.0,
        g.max_width / 2.0 + 0.015,
        palm_len / 2.0
    );
    for (side, (joint, sign)) in names::FINGERS.iter().zip([-1.0f64, 1.0]).enumerate() {
        let _ = writeln!(
            x,
            "      <body name=\"finger{side}\" pos=\"{} 0 0\">",
            sign * (g.max_width / 2.0 + g.pad[0] / 2.0)
        );
        let _ = writeln!(
            x,
            "        <joint name=\"{joint}\" type=\"slide\" axis=\"{} 0 0\" range=\"0 {}\" damping=\"20\"/>",
            -sign,
            g.max_width / 2.0
        );
        let _ = writeln!(
            x,
            "        <geom type=\"box\" pos=\"{} 0 {}\" size=\"0.004 0.01 {}\" mass=\"0.05\" contype=\"0\" conaffinity=\"0\" rgba=\"0.25 0.25 0.25 1\"/>",
            sign * 0.006,
            finger_z,
            g.finger_length / 2.0
        );
        let _ = writeln!(
            x,
            "        <geom name=\"pad{side}\" type=\"box\" pos=\"0 0 {}\" size=\"{} {} {}\" mass=\"0.02\" friction=\"{} 0.02 0.001\" condim=\"3\" rgba=\"0.1 0.1 0.1 1\"/>",
            pad_z,
            g.pad[0] / 2.0,
            g.pad[1] / 2.0,
            g.pad[2] / 2.0,
            g.friction
        );
        let _ = writeln!(x, "      </body>");
    }
    let _ = writeln!(x, "    </body>");
    for (i, pg) in garments.iter().enumerate() {
        let s = &pg.spec;
        let points: Vec<f64> = pg.start.iter().flatten().copied().collect();
        let elements: Vec<String> = pg.mesh.triangles.iter().map(|t| format!("{} {} {}", t[0], t[1], t[2])).collect();
        let _ = writeln!(
            x,
            "    <flexcomp name=\"{}\" type=\"direct\" dim=\"2\" radius=\"0.003\" mass=\"{}\" rgba=\"0.9 0.9 0.9 1\" point=\"{}\" element=\"{}\">",
            names::garment(i),
            s.mass,
            list(&points),
            elements.join(" ")
        );
        let _ = writeln!(
            x,
            "      <contact condim=\"3\" friction=\"{} 0.005 0.0001\" selfcollide=\"none\" solref=\"0.01 1\" contype=\"2\" conaffinity=\"1\"/>",
            s.friction
        );
        let _ = writeln!(x, "      <edge equality=\"true\" damping=\"{}\"/>", s.damping);
        let _ = writeln!(x, "    </flexcomp>");
    }
    let _ = writeln!(x, "  </worldbody>");
    let _ = writeln!(x, "  <actuator>");
    for (joint, name) in names::FINGERS.iter().zip(names::FINGER_ACTUATORS) {
        let _ = writeln!(
            x,
            "    <position name=\"{name}\" joint=\"{joint}\" kp=\"400\" ctrlrange=\"0 {}\" forcerange=\"-40 40\"/>",
            g.max_width / 2.0
        );
    }
    let _ = writeln!(x, "  </actuator>");
    let _ = writeln!(x, "</mujoco>");
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_landing(landing: &str) -> Result<CellLayout, InputError> {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/sim.yaml");
        let text = std::fs::read_to_string(&path).unwrap();
        let start = text.find("landing:").unwrap();
        let end = text[start..].find("peg:").unwrap() + start;
        CellLayout::from_yaml_str(&format!("{}{landing}\n{}", &text[..start], &text[end..]), &path)
    }

    #[test]
    fn the_landing_zone_is_read_and_a_ring_that_is_not_one_is_refused() {
        let l = with_landing("landing: {min_radius: 0.2, max_radius: 0.6, max_drops: 5}").unwrap();
        assert_eq!(l.landing, Some(Landing { min_radius: 0.2, max_radius: 0.6, max_drops: 5 }));
        assert!(l.landing.unwrap().in_reach(0.3, 0.3) && !l.landing.unwrap().in_reach(0.7, 0.0));
        assert_eq!(with_landing("").unwrap().landing, None, "no zone: every first drop counts");
        let inverted = with_landing("landing: {min_radius: 0.6, max_radius: 0.2, max_drops: 5}").unwrap_err();
        assert!(inverted.to_string().contains("min_radius < max_radius"), "{inverted}");
        let none = with_landing("landing: {min_radius: 0.2, max_radius: 0.6, max_drops: 0}").unwrap_err();
        assert!(none.to_string().contains("max_drops must be 1 to 100"), "{none}");
    }
}
