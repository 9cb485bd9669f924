//! The check on frames the simulated cell's peg camera took at the end of two lockstep runs:
//! one where the shirt stayed on the peg, one where it slid off (`garmentflow sim run
//! --last-frames DIR`; tests/data/README.md gives the commands).

use std::path::{Path, PathBuf};

use garmentflow_hang_check::{check, HangVolume};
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

/// The shipped volume (config/hang_check.yaml's numbers over config/peg.yaml, table at z 0).
fn shipped_volume() -> HangVolume {
    let peg = Peg::from_yaml_file(&config("peg.yaml")).unwrap();
    let (a, b) = peg.rod(0.0);
    let text = std::fs::read_to_string(config("hang_check.yaml")).unwrap();
    let value = |key: &str| -> String {
        let line = text.lines().find(|l| l.starts_with(&format!("{key}:"))).unwrap();
        line[key.len() + 1..].split('#').next().unwrap().trim().to_string()
    };
    let number = |key: &str| -> f64 { value(key).parse().unwrap() };
    let across: Vec<f64> =
        value("across").trim_matches(['[', ']']).split(',').map(|x| x.trim().parse().unwrap()).collect();
    HangVolume {
        rod_start: Point3::from(a),
        rod_end: Point3::from(b),
        radius: peg.radius,
        bar_clearance: number("bar_clearance"),
        across: [across[0], across[1]],
        below: number("below"),
        above: number("above"),
        beyond_ends: number("beyond_ends"),
        min_points: number("min_points") as usize,
    }
}

/// Every pixel, no bounding rectangle: what `check` must equal.
fn brute_force(depth: &DepthImage<'_>, camera: &CameraModel, volume: &HangVolume) -> usize {
    (0..depth.height)
        .flat_map(|v| (0..depth.width).map(move |u| (u, v)))
        .filter_map(|(u, v)| camera.deproject(u, v, depth.data[(v * depth.width + u) as usize]))
        .filter(|p| volume.holds_cloth(&camera.extrinsics.transform_point(p)))
        .count()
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
    assert_eq!(on.cloth_points, brute_force(&hanging, &camera, &volume));
    assert_eq!(off.cloth_points, brute_force(&fallen, &camera, &volume));
}

#[test]
fn a_frame_of_another_size_is_an_error() {
    let camera = CameraModel::from_yaml_file(&config("peg_camera.yaml")).unwrap();
    let small = DepthImage::new(4, 3, vec![500; 12]).unwrap();
    let e = check(&small, &camera, &shipped_volume()).unwrap_err().to_string();
    assert!(e.contains("4x3") && e.contains("424x240"), "{e}");
}
