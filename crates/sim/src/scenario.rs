//! The paper's benchmark scenes, seeded and reproducible.
//!
//! - `fd`: one garment lying flat, its hem folded up, the collar visible.
//! - `cr1` … `cr4`: one to four garments, each held by a random point 0.4 m above the table and
//!   dropped, crumpling as they land (on each other).
//!
//! With a landing zone in the layout (`landing:`), a garment whose region comes to rest outside
//! it is put down again (laid anew, or dropped again) until every region is in the arm's reach.
//!
//! A scene is built once and saved; every grasp method is then tried from the same saved state.

use std::f64::consts::PI;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::cell::{SimCell, SimError};
use crate::garment::{Cut, GarmentSpec, LAYER_GAP};
use crate::world::{CellLayout, Landing, PlacedGarment};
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
/// Where garments are laid or dropped: the part of the table in front of the robot, clear of the peg.
const DROP_AT: [f64; 2] = [0.55, 0.0];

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
    // The garment's own origin: the middle of its outline. A folded waistband garment is centred
    // by its folded outline instead, as an operator lays it: by the full outline, the trousers'
    // band lay at the table's near edge, out of the arm's reach (fd seed 1: put down three
    // times, then no joint solution). Shirts keep the layout their benchmark scenes were made with.
    let middle = match (spec.cut, fold_at) {
        (Cut::Shirt, _) | (_, None) => spec.length / 2.0,
        (_, Some(f)) => (f + spec.length) / 2.0,
    };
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
            p.y -= middle;
            let q = pose * Point3::from(p);
            [q.x, q.y, q.z]
        })
        .collect();
    Ok(PlacedGarment { spec: spec.clone(), mesh, start })
}

impl Scenario {
    /// A scenario from its name, a seed and the garment catalogue. `garment` is one catalogue
    /// name or a comma-separated pool of them (`TS,trousers`: a mixed pile): with one garment,
    /// every garment of the scene is that one; with a pool, each is drawn from it with the seed.
    /// Without, `fd` is TS and `crN` draws N garments from the catalogue's shirts.
    pub fn named(name: &str, seed: u64, garment: Option<&str>) -> Result<Self, SimError> {
        let kind = Kind::parse(name)?;
        let pick = |name: &str| {
            crate::garment::by_name(name.trim())
                .ok_or_else(|| SimError::Command(format!("no garment `{}` in the catalogue", name.trim())))
        };
        let pool: Vec<GarmentSpec> = match garment {
            Some(names) => names.split(',').map(pick).collect::<Result<_, _>>()?,
            None => crate::garment::catalogue().into_iter().filter(|g| g.cut == Cut::Shirt).collect(),
        };
        let mut rng = Rng::new(seed ^ 0x5CE7E);
        let garments = match (kind, garment) {
            _ if pool.len() == 1 => vec![pool[0].clone(); kind.garment_count()],
            (Kind::Folded, None) => vec![pick("TS")?],
            _ => (0..kind.garment_count()).map(|_| pool[rng.below(pool.len())].clone()).collect(),
        };
        Ok(Self { kind, seed, garments })
    }

    /// Builds and settles the scene; the arm waits at home with the gripper open.
    pub fn build(&self, layout: &CellLayout) -> Result<SimCell, SimError> {
        self.build_counted(layout).map(|(cell, _)| cell)
    }

    /// [`Scenario::build`], and how many drops it took. With a landing zone in the layout, a
    /// garment whose region comes to rest outside it is picked up and put down again — laid
    /// anew (`fd`) or dropped again from its held point (`crN`, the other garments left where
    /// they lie) — as an operator setting up the scene would, until every region is in the zone.
    /// A scene that lands there at once is the seed's scene as it was before the zone existed.
    pub fn build_counted(&self, layout: &CellLayout) -> Result<(SimCell, u32), SimError> {
        let mut rng = Rng::new(self.seed);
        let table_z = layout.table.z;
        let mut cell = match self.kind {
            Kind::Folded => {
                let placed = self.laid(&mut rng, table_z)?;
                let mut cell = SimCell::new(layout.clone(), vec![placed])?;
                cell.advance(SETTLE_TIME * 0.6);
                cell
            }
            Kind::Crumpled(n) => {
                let drops = (0..n).map(|g| self.held(g, g, &mut rng, table_z)).collect::<Result<Vec<_>, _>>()?;
                let (placed, holds): (Vec<_>, Vec<_>) = drops.into_iter().map(|(p, v, at)| (p, (v, at))).unzip();
                let mut cell = SimCell::new(layout.clone(), placed)?;
                for (g, (v, at)) in holds.into_iter().enumerate() {
                    cell.hold(g, v, at);
                }
                Self::fall(&mut cell);
                cell
            }
        };
        let Some(landing) = layout.landing else {
            return Ok((cell, 1));
        };
        let mut drops = 1;
        loop {
            let strays: Vec<usize> = (0..cell.garments().len()).filter(|&g| !landed(&cell, g, &landing)).collect();
            if strays.is_empty() {
                return Ok((cell, drops));
            }
            if drops >= landing.max_drops {
                let which = strays
                    .iter()
                    .map(|g| format!("garment {g} ({})", self.garments[*g].name))
                    .collect::<Vec<_>>()
                    .join(", ");
                return Err(SimError::Command(format!(
                    "{} seed {}: put down {drops} time(s), the region of {which} still lies off the table or \
                     outside {}–{} m of the arm's base axis (landing: in {})",
                    self.kind.name(),
                    self.seed,
                    landing.min_radius,
                    landing.max_radius,
                    layout.source.display()
                )));
            }
            match self.kind {
                Kind::Folded => {
                    let placed = self.laid(&mut rng, table_z)?;
                    cell.reposition_garment(0, &placed.start)?;
                    cell.advance(SETTLE_TIME * 0.6);
                }
                Kind::Crumpled(_) => {
                    for (slot, &g) in strays.iter().enumerate() {
                        let (placed, v, at) = self.held(g, slot, &mut rng, table_z)?;
                        cell.reposition_garment(g, &placed.start)?;
                        cell.hold(g, v, at);
                    }
                    Self::fall(&mut cell);
                }
            }
            drops += 1;
        }
    }

    /// The folded garment laid flat near the table's middle, at a random heading.
    fn laid(&self, rng: &mut Rng, table_z: f64) -> Result<PlacedGarment, SimError> {
        let g = &self.garments[0];
        let yaw = rng.range(-0.5, 0.5) + PI / 2.0;
        let pose = Isometry3::from_parts(
            Translation3::new(DROP_AT[0] + rng.range(-0.05, 0.05), DROP_AT[1] + rng.range(-0.05, 0.05), table_z + 0.01),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        );
        place(g, &pose, Some(g.length * 0.3))
    }

    /// Garment `g` flat and level at height slot `slot` (so that garments dropped together do
    /// not start interpenetrating), and a random vertex of it with the point it is held at, at the
    /// drop height.
    fn held(
        &self,
        g: usize,
        slot: usize,
        rng: &mut Rng,
        table_z: f64,
    ) -> Result<(PlacedGarment, usize, [f64; 3]), SimError> {
        let yaw = rng.range(-PI, PI);
        let (hx, hy) = (DROP_AT[0] + rng.range(-0.08, 0.08), DROP_AT[1] + rng.range(-0.08, 0.08));
        let pose = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, table_z + DROP_HEIGHT + 0.05 * slot as f64),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        );
        let mut p = place(&self.garments[g], &pose, None)?;
        let v = rng.below(p.start.len());
        let offset = [hx - p.start[v][0], hy - p.start[v][1]];
        for q in &mut p.start {
            q[0] += offset[0];
            q[1] += offset[1];
        }
        Ok((p, v, [hx, hy, table_z + DROP_HEIGHT]))
    }

    /// The held garments hang, are let go, and settle.
    fn fall(cell: &mut SimCell) {
        cell.advance(HANG_TIME);
        cell.release_hand();
        cell.advance(SETTLE_TIME);
    }
}

/// Has garment `g`'s region come to rest, at its centroid, on the table the camera sees and in
/// the landing zone's ring? (A garment without a region has nothing to reach.)
fn landed(cell: &SimCell, g: usize, landing: &Landing) -> bool {
    let table = &cell.layout.table;
    let region = &cell.garments()[g].placed.mesh.region;
    let vertices = cell.vertices(g);
    let points: Vec<&[f64; 3]> = vertices.iter().zip(region).filter(|(_, r)| **r).map(|(v, _)| v).collect();
    if points.is_empty() {
        return true;
    }
    let n = points.len() as f64;
    let (x, y) = points.iter().fold((0.0, 0.0), |(x, y), p| (x + p[0] / n, y + p[1] / n));
    // The contact plane is unbounded: off the table means off the rectangle the camera sees.
    let on_table =
        (x - table.centre[0]).abs() <= table.size[0] / 2.0 && (y - table.centre[1]).abs() <= table.size[1] / 2.0;
    on_table && landing.in_reach(x, y)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(s: &Scenario) -> Vec<&str> {
        s.garments.iter().map(|g| g.name.as_str()).collect()
    }

    #[test]
    fn a_pool_of_garments_makes_mixed_piles_drawn_from_the_seed() {
        let mut mixed = 0;
        for seed in 1..=20 {
            let s = Scenario::named("cr3", seed, Some("TS, trousers")).unwrap();
            let n = names(&s);
            assert!(n.iter().all(|g| ["TS", "trousers"].contains(g)), "seed {seed}: {n:?}");
            mixed += usize::from(n.contains(&"TS") && n.contains(&"trousers"));
            assert_eq!(s, Scenario::named("cr3", seed, Some("TS,trousers")).unwrap(), "seed {seed} draws again");
        }
        assert!(mixed >= 10, "only {mixed} of 20 piles hold both garments");
        // A folded scene draws its one garment from the pool.
        let folded: Vec<String> = (1..=10)
            .map(|seed| names(&Scenario::named("fd", seed, Some("skirt,shorts")).unwrap())[0].to_string())
            .collect();
        assert!(folded.contains(&"skirt".into()) && folded.contains(&"shorts".into()), "{folded:?}");
    }

    #[test]
    fn one_garment_fills_the_scene_and_no_garment_means_the_shirts() {
        assert_eq!(names(&Scenario::named("cr2", 5, Some("trousers")).unwrap()), ["trousers", "trousers"]);
        assert_eq!(names(&Scenario::named("fd", 5, None).unwrap()), ["TS"]);
        let shirts = Scenario::named("cr4", 5, None).unwrap();
        assert!(shirts.garments.iter().all(|g| g.cut == Cut::Shirt));
        let err = Scenario::named("cr2", 5, Some("TS,kilt")).unwrap_err().to_string();
        assert!(err.contains("no garment `kilt`"), "{err}");
    }
}
