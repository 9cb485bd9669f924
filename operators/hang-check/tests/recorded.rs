//! The check on frames the simulated cell's peg camera took at the end of two lockstep runs:
//! one where the shirt stayed on the peg, one where it slid off (`garmentflow sim run
//! --last-frames DIR`; tests/data/README.md gives the commands).

use std::path::{Path, PathBuf};

use garmentflow_hang_check::{check, HangVolume, TableZone};
use garmentflow_types::png_io::read_gray16_into;
use garmentflow_types::{CameraModel, DepthImage, Peg, Point3};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

fn config(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config").join(name)
}

fn depth(name: &str) -> DepthImage<'static> {
    let mut raw = vec![0u16; 424 * 240];
    read_gray16_into(&data(name), 424, 240, &mut raw).unwrap_or_else(|e| panic!("{e}"));
    DepthImage::new(424, 240, raw).unwrap()
}

/// The volume the frames are checked with: config/peg.yaml's rod (table at z 0) and numbers as in the
/// shipped config/hang_check.yaml, stated here (the file itself is read, and checked on these
/// frames, by garmentflow-config's tests).
fn shipped_volume() -> HangVolume {
    let peg = Peg::from_yaml_file(&config("peg.yaml")).unwrap();
    let (a, b) = peg.rod(0.0);
    HangVolume {
        rod_start: Point3::from(a),
        rod_end: Point3::from(b),
        radius: peg.radius,
        bar_clearance: 0.01,
        across: [-0.15, 0.15],
        below: 0.30,
        above: 0.08,
        beyond_ends: 0.05,
        min_points: 100,
        table: TableZone { top_z: 0.0, clearance: 0.015, height: 0.05, reach: 0.40, max_share: 0.5 },
    }
}

/// Every pixel, no bounding rectangle: what `check` must equal (around the rod, on the table).
fn brute_force(depth: &DepthImage<'_>, camera: &CameraModel, volume: &HangVolume) -> (usize, usize) {
    let points: Vec<Point3> = (0..depth.height)
        .flat_map(|v| (0..depth.width).map(move |u| (u, v)))
        .filter_map(|(u, v)| camera.deproject(u, v, depth.data[(v * depth.width + u) as usize]))
        .map(|p| camera.extrinsics.transform_point(&p))
        .collect();
    let around = points.iter().filter(|p| volume.holds_cloth(p)).count();
    (around, points.iter().filter(|p| volume.on_table(p)).count())
}

#[test]
fn a_shirt_on_the_peg_is_seen_hanging_and_one_that_slid_off_is_not() {
    let camera = CameraModel::from_yaml_file(&config("peg_camera.yaml")).unwrap();
    let volume = shipped_volume();
    let hanging = depth("hanging.png");
    let fallen = depth("fallen.png");
    let on = check(&hanging, &camera, &volume).unwrap();
    let off = check(&fallen, &camera, &volume).unwrap();
    assert!(on.hanging && !off.hanging, "on the peg {on:?}, slid off {off:?}");
    // A wide margin either way: the threshold is not tuned to these two frames.
    assert!(on.cloth_points >= 4 * volume.min_points, "{on:?}");
    assert!(off.cloth_points * 4 <= volume.min_points, "{off:?}");
    assert_eq!((on.cloth_points, on.table_points), brute_force(&hanging, &camera, &volume));
    assert_eq!((off.cloth_points, off.table_points), brute_force(&fallen, &camera, &volume));
    // The shirt that slid off lies on the table beside the post; the one on the peg hangs.
    assert!(off.table_points > volume.min_points, "{off:?}");
    assert!(on.table_share() < volume.table.max_share, "{on:?}");
}

#[test]
fn a_garment_caught_by_a_corner_with_the_rest_on_the_table_is_not_hanging() {
    let camera = CameraModel::from_yaml_file(&config("peg_camera.yaml")).unwrap();
    let volume = shipped_volume();
    let frame = depth("on_the_table.png");
    let caught = check(&frame, &camera, &volume).unwrap();
    // Enough cloth around the rod for the count alone to say "hanging"…
    assert!(caught.cloth_points >= volume.min_points, "{caught:?}");
    // …but most of what the camera sees lies on the table.
    assert!(caught.table_share() > 0.8 && !caught.hanging, "{caught:?}");
    assert_eq!((caught.cloth_points, caught.table_points), brute_force(&frame, &camera, &volume));
}

#[test]
fn a_frame_of_another_size_is_an_error() {
    let camera = CameraModel::from_yaml_file(&config("peg_camera.yaml")).unwrap();
    let small = DepthImage::new(4, 3, vec![500; 12]).unwrap();
    let e = check(&small, &camera, &shipped_volume()).unwrap_err().to_string();
    assert!(e.contains("4x3") && e.contains("424x240"), "{e}");
}
