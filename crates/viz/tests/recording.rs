//! The visual log writes a real rerun recording: read back with rerun's own decoder, it holds
//! every entity that was logged; bad input is refused with what was wrong.

use garmentflow_types::CameraModel;
use garmentflow_viz::{blueprint_entities, recorded_entities, CellLog};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};

fn camera() -> CameraModel {
    let path = std::path::Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
        .join("../../config/camera.yaml");
    CameraModel::from_yaml_file(&path).unwrap()
}

#[test]
fn a_logged_cycle_reads_back_with_every_entity() {
    let dir = std::env::temp_dir().join(format!("garmentflow-viz-{}", std::process::id()));
    let path = dir.join("nested/cell.rrd");
    let cam = camera();
    let (w, h) = (cam.width, cam.height);
    {
        let mut log = CellLog::open(path.to_str().unwrap()).unwrap();
        log.camera(&cam).unwrap();
        log.at_frame(1, 1_000_000_000);
        let n = (w * h) as usize;
        log.depth(w, h, &vec![700u16; n], cam.depth_scale).unwrap();
        log.rgb(w, h, &vec![200u8; 3 * n]).unwrap();
        let mut mask = vec![0u8; n];
        mask[n / 2..n / 2 + 40].fill(255);
        log.mask("mask", w, h, &mask).unwrap();
        log.mask("region", w, h, &mask).unwrap();
        log.mask("skeleton", w, h, &mask).unwrap();
        log.centre(320.0, 240.0).unwrap();
        let cloud = [[0.0, 0.0, 0.6], [0.01, 0.0, 0.6], [0.0, 0.01, 0.61]];
        log.cloud(&cloud, &[0.01, 0.05, 0.03], &[0, 1, 2], &[1, 2], 1).unwrap();
        let frames: Vec<Isometry3<f64>> = (1..=6).map(|k| Isometry3::translation(0.0, 0.0, 0.1 * k as f64)).collect();
        log.arm(&frames).unwrap();
        log.garment(&cloud, &[[0, 1, 2]]).unwrap();
        log.phase("running").unwrap();
        log.text("tree/active", "Insert", false).unwrap();
        let grasp = Isometry3::from_parts(Translation3::new(0.5, 0.0, 0.01), UnitQuaternion::identity());
        log.grasp(&grasp, Some(Point3::new(0.5, 0.0, 0.06))).unwrap();
        log.tool(&grasp, &[0.0; 6]).unwrap();
        log.gripper(0.085).unwrap();
        log.text("tree/status", "running [Insert] attempt 1", false).unwrap();
        log.text("sim/outcome", "held 2 vertices on the region", false).unwrap();
        log.flush().unwrap();
    }
    let found = recorded_entities(&path).unwrap();
    for e in [
        "/world/camera",
        "/world/camera/depth",
        "/world/camera/rgb",
        "/world/camera/mask",
        "/world/camera/region",
        "/world/camera/centre",
        "/world/camera/skeleton",
        "/world/cloud",
        "/world/cloud/points",
        "/world/cloud/candidates",
        "/world/cloud/neighbourhood",
        "/world/cloud/grasp_point",
        "/world/arm/j1",
        "/world/arm/j1/j2/j3/j4/j5/j6",
        "/world/arm/links",
        "/world/garment",
        "/tree/phase",
        "/tree/active",
        "/world/grasp",
        "/world/grasp/axes",
        "/world/grasp/pre_grasp",
        "/world/tool",
        "/robot/joints/q1",
        "/robot/gripper_width",
        "/tree/status",
        "/sim/outcome",
    ] {
        assert!(found.contains(e), "{e} missing from the recording: {found:?}");
    }
    // It opens laid out: the recording carries its blueprint.
    let layout = blueprint_entities(&path).unwrap();
    assert!(layout.iter().any(|e| e.starts_with("/viewport")), "no blueprint: {layout:?}");
    assert!(layout.len() > 5, "the blueprint's views and containers: {layout:?}");
    // Not a recording: an error naming the file.
    let junk = dir.join("junk.rrd");
    std::fs::write(&junk, b"not a recording").unwrap();
    let e = recorded_entities(&junk).unwrap_err().to_string();
    assert!(e.contains("junk.rrd"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn wrong_sizes_and_unwritable_targets_are_refused_with_the_reason() {
    let dir = std::env::temp_dir().join(format!("garmentflow-viz-bad-{}", std::process::id()));
    let log = CellLog::open(dir.join("a.rrd").to_str().unwrap()).unwrap();
    let e = log.depth(4, 3, &[1, 2, 3], 0.001).unwrap_err().to_string();
    assert!(e.contains("3 values") && e.contains("4×3"), "{e}");
    let e = log.rgb(2, 2, &[0; 4]).unwrap_err().to_string();
    assert!(e.contains("12 expected"), "{e}");
    let cloud = [[0.0, 0.0, 0.6]];
    let e = log.cloud(&cloud, &[0.1, 0.2], &[0], &[0], 0).unwrap_err().to_string();
    assert!(e.contains("2 surface variations for 1 points"), "{e}");
    let e = log.cloud(&cloud, &[0.1], &[0], &[3], 0).unwrap_err().to_string();
    assert!(e.contains("past its 1 points"), "{e}");
    let e = log.garment(&cloud, &[[0, 0, 1]]).unwrap_err().to_string();
    assert!(e.contains("past its 1 vertices"), "{e}");
    drop(log);
    // A file where a folder must go.
    let blocker = dir.join("file");
    std::fs::write(&blocker, b"x").unwrap();
    let target = blocker.join("cell.rrd");
    let e = CellLog::open(target.to_str().unwrap()).err().expect("cannot write under a file").to_string();
    assert!(e.contains(&blocker.display().to_string()), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
