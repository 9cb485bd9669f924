//! The simulated cell on scripted motions: scenes settle and repeat from their seed, states
//! restore exactly, the cloth keeps its shape, grasps are detected where the fingers really closed
//! on the region, and a garment laid over or carried across the peg and released hangs on it.

use garmentflow_sim::render::{render, tag_point};
use garmentflow_sim::scenario::Scenario;
use garmentflow_sim::script::{self, region_vertex_near};
use garmentflow_sim::{CellLayout, SimCell};
use garmentflow_types::rng::Rng;
use nalgebra::Vector3;

fn layout() -> CellLayout {
    CellLayout::repository_default().unwrap()
}

fn region_vertex(cell: &SimCell) -> Vector3<f64> {
    region_vertex_near(cell, 0, Vector3::new(0.5, 0.0, 0.0)).expect("a reachable region vertex")
}

fn grasp_at(cell: &mut SimCell, p: Vector3<f64>) {
    script::grasp_at(cell, p).unwrap();
}

#[test]
fn a_folded_scene_settles_on_the_table_and_repeats_from_its_seed() {
    let l = layout();
    let a = Scenario::named("fd", 4, None).unwrap().build(&l).unwrap();
    let b = Scenario::named("fd", 4, None).unwrap().build(&l).unwrap();
    let c = Scenario::named("fd", 5, None).unwrap().build(&l).unwrap();
    assert_eq!(a.vertices(0), b.vertices(0), "same seed, same scene");
    assert_ne!(a.vertices(0), c.vertices(0), "another seed, another scene");
    assert!(a.garment_kinetic_energy() < 1e-3, "settled: {} J", a.garment_kinetic_energy());
    for p in a.vertices(0) {
        assert!(p[2] > -0.003 && p[2] < 0.06, "a vertex at height {}", p[2]);
    }
    let (fa, fb) = (render(&a, &mut Rng::new(1)), render(&b, &mut Rng::new(1)));
    assert_eq!(fa, fb, "same scene, same seed: the same frame");
}

#[test]
fn the_camera_sees_the_garment_at_its_depth_and_the_collar_in_blue() {
    let l = layout();
    let cell = Scenario::named("fd", 2, None).unwrap().build(&l).unwrap();
    let f = render(&cell, &mut Rng::new(9));
    let cam = &l.camera;
    // Project the region vertex: the pixel is blue and its depth is the camera's height above it.
    let p = region_vertex(&cell);
    let e = &cam.extrinsics;
    let pc = e.rotation.inverse() * (p - e.translation);
    let (u, v) = ((cam.fx * pc.x / pc.z + cam.cx).round() as usize, (cam.fy * pc.y / pc.z + cam.cy).round() as usize);
    let mut blue = 0;
    let mut depths = Vec::new();
    for dv in 0..5 {
        for du in 0..5 {
            let k = (v + dv - 2) * cam.width as usize + (u + du - 2);
            let [r, g, b] = [f.rgb[3 * k], f.rgb[3 * k + 1], f.rgb[3 * k + 2]];
            if b as i32 > r as i32 + 60 && b as i32 > g as i32 + 40 {
                blue += 1;
            }
            if f.depth[k] > 0 {
                depths.push(f.depth[k] as f64 * cam.depth_scale);
            }
        }
    }
    assert!(blue >= 8, "only {blue} of 25 pixels around the collar are blue");
    let mean = depths.iter().sum::<f64>() / depths.len() as f64;
    // The band is drawn `region_relief` nearer than the cloth it is sewn on.
    let drawn = pc.z - l.region_relief;
    assert!((mean - drawn).abs() < 0.01, "depth {mean} m where the collar is drawn {drawn} m away");
    // Noise: neighbouring table pixels differ (σ ≈ 2 mm at 0.75 m) but stay within a few σ.
    let table: Vec<u16> = (0..50).map(|k| f.depth[20 * cam.width as usize + 300 + k]).collect();
    assert!(table.iter().any(|&d| d != table[0]), "noise-free depth");
    assert!(table.iter().all(|&d| (d as f64 - 750.0).abs() < 15.0), "table depth {table:?}");
}

#[test]
fn the_tag_is_seen_on_the_collar_unless_something_hides_it() {
    let l = layout();
    let cell = Scenario::named("fd", 2, None).unwrap().build(&l).unwrap();
    let f = render(&cell, &mut Rng::new(9));
    let tag = f.tags[0];
    assert!(tag.visible, "the folded shirt's collar tag is hidden: {tag:?}");
    // It projects onto the blue band (within a pixel or two: the band is a few pixels wide).
    let w = l.camera.width as usize;
    let near_blue = (-2..=2).flat_map(|dv| (-2..=2).map(move |du| (du, dv))).any(|(du, dv)| {
        let k = (tag.v.round() as i64 + dv) as usize * w + (tag.u.round() as i64 + du) as usize;
        let [r, g, b] = [f.rgb[3 * k], f.rgb[3 * k + 1], f.rgb[3 * k + 2]];
        b as i32 > r as i32 + 60 && b as i32 > g as i32 + 40
    });
    assert!(near_blue, "no blue pixel around the tag at ({:.1}, {:.1})", tag.u, tag.v);
    // A surface 10 cm in front of the camera hides it; an empty view does not.
    let n = w * l.camera.height as usize;
    assert!(!tag_point(&cell, 0, &vec![0.1; n]).visible);
    assert!(!tag_point(&cell, 0, &vec![0.0; n]).visible, "no surface at all: the tag is not seen either");
}

#[test]
fn a_region_relief_draws_the_band_proud_of_the_body_and_leaves_the_physics_alone() {
    let flush = CellLayout { region_relief: 0.0, ..layout() };
    let raised = CellLayout { region_relief: 0.012, ..layout() };
    let a = Scenario::named("fd", 2, None).unwrap().build(&flush).unwrap();
    let b = Scenario::named("fd", 2, None).unwrap().build(&raised).unwrap();
    assert_eq!(a.vertices(0), b.vertices(0), "the relief is drawn, not simulated");
    let (fa, fb) = (render(&a, &mut Rng::new(9)), render(&b, &mut Rng::new(9)));
    assert_eq!(fa.rgb.len(), fb.rgb.len());
    // Median depth of the blue pixels and of the white ones, per frame, millimetres.
    let median = |f: &garmentflow_sim::render::Frame, want_blue: bool| {
        let mut d: Vec<u16> = (0..f.depth.len())
            .filter(|&k| {
                let [r, g, bl] = [f.rgb[3 * k] as i32, f.rgb[3 * k + 1] as i32, f.rgb[3 * k + 2] as i32];
                let blue = bl > r + 60 && bl > g + 40;
                let white = r > 180 && g > 180 && bl > 180;
                f.depth[k] > 0 && if want_blue { blue } else { white }
            })
            .map(|k| f.depth[k])
            .collect();
        d.sort_unstable();
        d[d.len() / 2] as f64
    };
    let (flush_step, raised_step) = (median(&fa, false) - median(&fa, true), median(&fb, false) - median(&fb, true));
    assert!(flush_step.abs() <= 2.0, "a flat band lies flush: {flush_step} mm");
    assert!((raised_step - 12.0).abs() <= 3.0, "the band stands 12 mm proud: {raised_step} mm");
    // The tag rides on the drawn band: still seen, now nearer the camera.
    let (ta, tb) = (fa.tags[0], fb.tags[0]);
    assert!(tb.visible, "{tb:?}");
    assert!((ta.u - tb.u).hypot(ta.v - tb.v) < 15.0, "{ta:?} vs {tb:?}");
}

#[test]
fn a_saved_state_restores_exactly() {
    let l = layout();
    let mut cell = Scenario::named("fd", 3, None).unwrap().build(&l).unwrap();
    let saved = cell.save();
    let json = serde_json::to_string(&saved).unwrap();
    let p = region_vertex(&cell);
    grasp_at(&mut cell, p);
    let first = cell.vertices(0);
    cell.restore(&serde_json::from_str(&json).unwrap()).unwrap();
    grasp_at(&mut cell, p);
    assert_eq!(cell.vertices(0), first, "the same motion from the same state gives the same result");
}

#[test]
fn crumpled_scenes_repeat_and_the_cloth_keeps_its_size() {
    let l = layout();
    let cell = Scenario::named("cr1", 11, Some("S1")).unwrap().build(&l).unwrap();
    let again = Scenario::named("cr1", 11, Some("S1")).unwrap().build(&l).unwrap();
    assert_eq!(cell.vertices(0), again.vertices(0));
    let g = &cell.garments()[0];
    let now = cell.vertices(0);
    let rest = &g.placed.mesh.vertices;
    let (mut worst, mut sum, mut n): (f64, f64, usize) = (0.0, 0.0, 0);
    for t in &g.placed.mesh.triangles {
        for (a, b) in [(t[0], t[1]), (t[1], t[2])] {
            let r = (Vector3::from(rest[a]) - Vector3::from(rest[b])).norm();
            let d = ((Vector3::from(now[a]) - Vector3::from(now[b])).norm() - r).abs() / r;
            worst = worst.max(d);
            sum += d;
            n += 1;
        }
    }
    // The edges are (soft) equality constraints: nearly inextensible.
    assert!(sum / (n as f64) < 0.02, "edges changed length by {:.2} % on average", 100.0 * sum / n as f64);
    assert!(worst < 0.25, "an edge changed length by {:.1} %", worst * 100.0);
    assert!(now.iter().all(|p| p.iter().all(|c| c.is_finite()) && p[2] > -0.01), "a vertex is lost or under the table");
}

#[test]
fn closing_on_the_collar_and_lifting_is_a_successful_grasp() {
    let l = layout();
    let mut cell = Scenario::named("fd", 2, None).unwrap().build(&l).unwrap();
    let p = region_vertex(&cell);
    grasp_at(&mut cell, p);
    let g = cell.grasp_outcome(0.4);
    assert!(g.success, "{g:?}");
    assert!(cell.gripper_width() > 0.002, "the fingers stalled on the cloth: width {}", cell.gripper_width());
    // Opening drops it.
    cell.command_gripper(2, 0.085, 40.0).unwrap();
    cell.advance(1.5);
    assert_eq!(cell.grasp_outcome(0.4).held_vertices, 0);
    let lowest = cell.vertices(0).iter().map(|p| p[2]).fold(f64::MAX, f64::min);
    assert!(lowest < 0.02, "the garment fell back to the table");
}

#[test]
fn closing_on_bare_table_holds_nothing_and_off_region_is_no_success() {
    let l = layout();
    let mut cell = Scenario::named("fd", 2, None).unwrap().build(&l).unwrap();
    // Beside the garment: the fingers close fully on nothing.
    grasp_at(&mut cell, Vector3::new(0.55, -0.3, 0.0));
    let g = cell.grasp_outcome(0.4);
    assert_eq!(g.held_vertices, 0, "{g:?}");
    assert!(cell.gripper_width() < 0.002);
    // On the hem, far from the collar: held but not the region.
    let mut cell = Scenario::named("fd", 2, None).unwrap().build(&l).unwrap();
    let v = cell.vertices(0);
    let collar = region_vertex(&cell);
    let reach = Vector3::new(0.5, 0.0, 0.0);
    let far = (0..v.len())
        .filter(|&k| !cell.garments()[0].near_region[k] && (Vector3::from(v[k]) - collar).norm() > 0.2)
        .min_by(|&a, &b| (Vector3::from(v[a]) - reach).norm().total_cmp(&(Vector3::from(v[b]) - reach).norm()));
    grasp_at(&mut cell, Vector3::from(v[far.unwrap()]));
    let g = cell.grasp_outcome(0.4);
    assert!(g.held_vertices > 0 && !g.on_region && !g.success, "{g:?}");
}

#[test]
fn a_garment_laid_over_the_rod_hangs_on_it_and_one_dropped_beside_it_does_not() {
    let l = layout();
    let (a, b) = l.rod();
    let spec = garmentflow_sim::garment::by_name("TS").unwrap();
    let mesh = spec.mesh().unwrap();
    let place = |dy: f64| {
        // Flat and level just above the rod, its length across the rod, centred on it.
        let start = mesh
            .vertices
            .iter()
            .map(|v| {
                [(a[0] + b[0]) / 2.0 + v[0], a[1] + dy + v[1] - spec.length / 2.0, a[2] + l.peg.radius + 0.01 + v[2]]
            })
            .collect();
        garmentflow_sim::world::PlacedGarment { spec: spec.clone(), mesh: mesh.clone(), start }
    };
    let mut on = SimCell::new(l.clone(), vec![place(0.0)]).unwrap();
    on.advance(3.0);
    let h = on.hang_outcome(0);
    assert!(h.success, "{h:?}");
    let mut off = SimCell::new(l.clone(), vec![place(0.5)]).unwrap();
    off.advance(3.0);
    let h = off.hang_outcome(0);
    assert!(!h.success && h.on_rod == 0 && h.lowest < 0.02 && h.raised < 0.2, "{h:?}");
}

/// The horizontal distance of garment `g`'s region centroid from the arm's base axis.
fn region_radius(cell: &SimCell, g: usize) -> f64 {
    let region = &cell.garments()[g].placed.mesh.region;
    let points: Vec<[f64; 3]> = cell.vertices(g).into_iter().zip(region).filter(|(_, r)| **r).map(|(v, _)| v).collect();
    let n = points.len() as f64;
    let (x, y) = points.iter().fold((0.0, 0.0), |(x, y), p| (x + p[0] / n, y + p[1] / n));
    x.hypot(y)
}

#[test]
fn a_garment_landing_out_of_the_arms_reach_is_dropped_again_until_its_region_is_in_reach() {
    let l = layout();
    let zone = l.landing.expect("config/sim.yaml has a landing zone");
    let anywhere = CellLayout { landing: None, ..l.clone() };
    // Seed 3 of cr1: its first drop leaves the collar out of the zone.
    let scene = Scenario::named("cr1", 3, None).unwrap();
    let (first, once) = scene.build_counted(&anywhere).unwrap();
    assert_eq!(once, 1, "without a zone every first drop counts");
    let r = region_radius(&first, 0);
    assert!(!zone.in_reach(r, 0.0), "the first drop's collar is {r:.2} m from the base, inside the zone");
    let (cell, drops) = scene.build_counted(&l).unwrap();
    assert!(drops > 1, "the stray garment was not dropped again");
    let r = region_radius(&cell, 0);
    assert!(zone.in_reach(r, 0.0), "after {drops} drops the collar is {r:.2} m from the base");
    assert!(cell.vertices(0).iter().all(|p| p[2] > -0.01), "a vertex is under the table");
    let (again, same) = scene.build_counted(&l).unwrap();
    assert_eq!((again.vertices(0), same), (cell.vertices(0), drops), "redrops repeat from the seed");
}

#[test]
fn a_scene_that_lands_in_reach_at_once_is_the_same_with_or_without_the_zone() {
    let l = layout();
    let anywhere = CellLayout { landing: None, ..l.clone() };
    // These land in the zone on their first drop (one garment laid, one dropped, three dropped
    // together from their height slots).
    for (name, seed) in [("fd", 1), ("cr1", 1), ("cr3", 10)] {
        let scene = Scenario::named(name, seed, None).unwrap();
        let (cell, drops) = scene.build_counted(&l).unwrap();
        assert_eq!(drops, 1, "{name} seed {seed}");
        let free = scene.build(&anywhere).unwrap();
        for g in 0..cell.garments().len() {
            assert_eq!(cell.vertices(g), free.vertices(g), "{name} seed {seed} garment {g}");
        }
    }
}

#[test]
fn the_landing_ring_is_where_the_arm_takes_every_steep_approach_and_the_lift() {
    // config/sim.yaml's claim, checked with the arm's IK: at each radius of the ring, every
    // azimuth, every approach within 35° of vertical 3 cm above the table, and the tool pointing
    // down 0.4 m above that.
    use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion};
    use std::f64::consts::PI;
    let l = layout();
    let zone = l.landing.unwrap();
    // The joint limits the executive plans within (config/safety.yaml: the elbow ±π).
    let safety = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/safety.yaml");
    let limits = garmentflow_motion::Envelope::from_yaml_file(&safety).unwrap().joint_limits;
    let reaches = |p: Vector3<f64>, tilt: f64, toward: f64| {
        let axis = Unit::new_normalize(Vector3::new(toward.cos(), toward.sin(), 0.0));
        let down = UnitQuaternion::from_euler_angles(PI, 0.0, 0.0);
        let tool = Isometry3::from_parts(Translation3::from(p), UnitQuaternion::from_axis_angle(&axis, tilt) * down);
        let flange = tool * Translation3::new(0.0, 0.0, -l.gripper.tool_length);
        garmentflow_motion::UrModel::UR5.nearest(&flange, &l.start_joints, &limits).is_some()
    };
    for k in 0..=4 {
        let r = zone.min_radius + (zone.max_radius - zone.min_radius) * k as f64 / 4.0;
        for a in 0..24 {
            let az = a as f64 * PI / 12.0;
            let p = Vector3::new(r * az.cos(), r * az.sin(), l.table.z + 0.03);
            for tilt in [0.0, 17.5, 35.0] {
                for t in 0..8 {
                    let toward = t as f64 * PI / 4.0;
                    assert!(
                        reaches(p, f64::to_radians(tilt), toward),
                        "r {r:.2} azimuth {az:.2}: a {tilt}° approach toward {toward:.2}"
                    );
                }
            }
            assert!(reaches(p + Vector3::new(0.0, 0.0, 0.4), 0.0, 0.0), "r {r:.2} azimuth {az:.2}: the lift");
        }
    }
}

#[test]
fn a_landing_zone_that_cannot_be_met_is_refused_with_the_scene_and_the_file() {
    let l = layout();
    let nowhere = garmentflow_sim::world::Landing { min_radius: 0.0, max_radius: 0.01, max_drops: 2 };
    let err = Scenario::named("cr1", 1, None).unwrap().build(&CellLayout { landing: Some(nowhere), ..l }).err();
    let message = err.expect("no garment lands within 1 cm of the base axis").to_string();
    assert!(message.contains("cr1 seed 1: put down 2 time(s)"), "{message}");
    assert!(message.contains("garment 0 ("), "{message}");
    assert!(message.contains("sim.yaml"), "{message}");
}
