//! The paper's benchmark scenes, seeded and reproducible.
//!
//! - `fd`: one garment lying flat, its hem folded up, the collar visible.
//! - `cr1` … `cr4`: one to four garments, each held by a random point 0.4 m above the table and
//!   dropped, crumpling as they land (on each other).
//!
//! A scene is built once and saved; every grasp method is then tried from the same saved state.

use std::f64::consts::PI;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::cell::{SimCell, SimError};
use crate::garment::{GarmentSpec, LAYER_GAP};
use crate::world::{CellLayout, PlacedGarment};
use garmentflow_types::rng::Rng;

/// Which kind of scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// One folded garment.
    Folded,
    /// `n` garments dropped from a random held point.
    Crumpled(usize),
}

/// A scene to build: kind, seed and garments.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// What kind.
    pub kind: Kind,
    /// Seed of every random choice.
    pub seed: u64,
    /// The garments (as many as the kind needs; the first for `fd`).
    pub garments: Vec<GarmentSpec>,
}

/// Height the crumpled garments are dropped from, metres (the paper's protocol).
pub const DROP_HEIGHT: f64 = 0.4;
/// Simulated seconds a dropped garment hangs from its held point before release.
const HANG_TIME: f64 = 0.8;
/// Simulated seconds for a scene to settle.
const SETTLE_TIME: f64 = 1.5;

impl Kind {
    /// Parses `fd`, `cr1` … `cr4`.
    pub fn parse(name: &str) -> Result<Self, SimError> {
        match name {
            "fd" => Ok(Kind::Folded),
            "cr1" | "cr2" | "cr3" | "cr4" => Ok(Kind::Crumpled(name[2..].parse().unwrap_or(1))),
            other => Err(SimError::Command(format!("unknown scenario `{other}`: fd, cr1, cr2, cr3 or cr4"))),
        }
    }

    /// The name (`fd`, `cr1` …).
    pub fn name(&self) -> String {
        match self {
            Kind::Folded => "fd".into(),
            Kind::Crumpled(n) => format!("cr{n}"),
        }
    }

    /// How many garments the scene holds.
    pub fn garment_count(&self) -> usize {
        match self {
            Kind::Folded => 1,
            Kind::Crumpled(n) => *n,
        }
    }
}

fn place(spec: &GarmentSpec, pose: &Isometry3<f64>, fold_at: Option<f64>) -> Result<PlacedGarment, SimError> {
    let mesh = spec.mesh().map_err(|e| SimError::Model(e.to_string()))?;
    let start = mesh
        .vertices
        .iter()
        .map(|v| {
            let mut p = Vector3::from(*v);
            // Folding the hem up: mirror it about the fold line, on top of the front.
            if let Some(f) = fold_at {
                if p.y < f {
                    p.y = 2.0 * f - p.y;
                    p.z = 3.0 * LAYER_GAP + (LAYER_GAP - p.z) + 0.004;
                }
            }
            // The garment's own origin is the middle of its outline.
            p.y -= spec.length / 2.0;
            let q = pose * Point3::from(p);
            [q.x, q.y, q.z]
        })
        .collect();
    Ok(PlacedGarment { spec: spec.clone(), mesh, start })
}

impl Scenario {
    /// A scenario from its name, a seed and the garment catalogue: `fd` takes `garment` (or
    /// TS), `crN` draws N garments from the catalogue's shirts with the seed.
    pub fn named(name: &str, seed: u64, garment: Option<&str>) -> Result<Self, SimError> {
        let kind = Kind::parse(name)?;
        let shirts: Vec<GarmentSpec> =
            crate::garment::catalogue().into_iter().filter(|g| g.cut == crate::garment::Cut::Shirt).collect();
        let pick = |name: &str| {
            crate::garment::by_name(name)
                .ok_or_else(|| SimError::Command(format!("no garment `{name}` in the catalogue")))
        };
        let mut rng = Rng::new(seed ^ 0x5CE7E);
        let garments = match (kind, garment) {
            (_, Some(g)) => vec![pick(g)?; kind.garment_count()],
            (Kind::Folded, None) => vec![pick("TS")?],
            (Kind::Crumpled(n), None) => (0..n).map(|_| shirts[rng.below(shirts.len())].clone()).collect(),
        };
        Ok(Self { kind, seed, garments })
    }

    /// Builds and settles the scene; the arm waits at home with the gripper open.
    pub fn build(&self, layout: &CellLayout) -> Result<SimCell, SimError> {
        let mut rng = Rng::new(self.seed);
        let table_z = layout.table.z;
        // Garments land in the part of the table in front of the robot, clear of the peg.
        let (cx, cy) = (0.55, 0.0);
        match self.kind {
            Kind::Folded => {
                let g = &self.garments[0];
                let yaw = rng.range(-0.5, 0.5) + PI / 2.0;
                let pose = Isometry3::from_parts(
                    Translation3::new(cx + rng.range(-0.05, 0.05), cy + rng.range(-0.05, 0.05), table_z + 0.01),
                    UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
                );
                let placed = place(g, &pose, Some(g.length * 0.3))?;
                let mut cell = SimCell::new(layout.clone(), vec![placed])?;
                cell.advance(SETTLE_TIME * 0.6);
                Ok(cell)
            }
            Kind::Crumpled(n) => {
                let mut placed = Vec::with_capacity(n);
                let mut holds = Vec::with_capacity(n);
                for (i, g) in self.garments.iter().take(n).enumerate() {
                    // Each garment starts flat and level, at its own height so that none start
                    // interpenetrating; a random vertex is held at the drop height.
                    let yaw = rng.range(-PI, PI);
                    let (hx, hy) = (cx + rng.range(-0.08, 0.08), cy + rng.range(-0.08, 0.08));
                    let pose = Isometry3::from_parts(
                        Translation3::new(0.0, 0.0, table_z + DROP_HEIGHT + 0.05 * i as f64),
                        UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
                    );
                    let mut p = place(g, &pose, None)?;
                    let v = rng.below(p.start.len());
                    let offset = [hx - p.start[v][0], hy - p.start[v][1]];
                    for q in &mut p.start {
                        q[0] += offset[0];
                        q[1] += offset[1];
                    }
                    holds.push((i, v, [hx, hy, table_z + DROP_HEIGHT]));
                    placed.push(p);
                }
                let mut cell = SimCell::new(layout.clone(), placed)?;
                for (i, v, at) in holds {
                    cell.hold(i, v, at);
                }
                cell.advance(HANG_TIME);
                cell.release_hand();
                cell.advance(SETTLE_TIME);
                Ok(cell)
            }
        }
    }
}
