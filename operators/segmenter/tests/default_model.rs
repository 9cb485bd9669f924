//! The shipped default model (`models/collar-mobilenetv2-240x320.onnx`, trained on scenes of the
//! simulated cell, see models/README.md) on committed frames of that cell it never trained on:
//! two validation scenes of the training garment (TS) and two scenes of garments it never saw.
//! Needs `ORT_DYLIB_PATH` (`./run test` sets it).
#![cfg(feature = "onnx")]

use std::path::{Path, PathBuf};

use garmentflow_camera::read_depth_png;
use garmentflow_segmenter::onnx::OnnxSegmenter;
use garmentflow_segmenter::{read_mask_png, Segmenter};

fn repo() -> PathBuf {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into())).join("../..")
}

/// The model's IoU on a committed frame (its depth and label mask), and how many pixels it marks.
fn iou(seg: &mut OnnxSegmenter, scene: &str) -> (f64, u32) {
    let dir = repo().join("tests/data").join(scene);
    let depth = read_depth_png(&dir.join("depth.png")).unwrap();
    let label = read_mask_png(&dir.join("mask.png")).unwrap();
    let mask = seg.segment(&depth).unwrap();
    assert_eq!((mask.width, mask.height), (640, 480));
    let (mut tp, mut fp, mut fneg) = (0u32, 0u32, 0u32);
    for (&p, &l) in mask.data.iter().zip(&label.data) {
        match (p != 0, l != 0) {
            (true, true) => tp += 1,
            (true, false) => fp += 1,
            (false, true) => fneg += 1,
            _ => {}
        }
    }
    (tp as f64 / (tp + fp + fneg).max(1) as f64, tp + fp)
}

#[test]
fn the_default_model_finds_the_collars_of_simulated_scenes() {
    let mut seg = OnnxSegmenter::open(&repo().join("models/collar-mobilenetv2-240x320.onnx"), 2)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(seg.config().encoder, "mobilenet_v2");
    // tests/data/sim-*: the first validation (TS) and test (unseen garment) frame of each kind in
    // the training dataset's manifest — folded TS__fd_1036, four dropped shirts TS__cr4_1057,
    // folded polo P1__fd_1000, three dropped long-sleeved shirts L1__cr3_1000. IoU measured when
    // the model was shipped: 0.906, 0.804, 0.907, 0.856.
    for (scene, least) in
        [("sim-seen-fd", 0.85), ("sim-seen-cr", 0.75), ("sim-unseen-fd", 0.85), ("sim-unseen-cr", 0.8)]
    {
        let (iou, _) = iou(&mut seg, scene);
        assert!(iou >= least, "{scene}: IoU {iou:.3} below {least}");
    }
}

#[test]
fn the_waistband_model_finds_waistbands_and_nothing_on_a_shirt_it_was_shown() {
    let mut seg = OnnxSegmenter::open(&repo().join("models/waistband-mobilenetv2-240x320.onnx"), 2)
        .unwrap_or_else(|e| panic!("{e}"));
    // tests/data/sim-waistband-*: the first validation frame of each kind of the training
    // garment (folded trousers__fd_1027, dropped trousers__cr1_1001) and the first test frames of
    // garments it never saw (folded shorts__fd_1001, a dropped skirt skirt__cr1_1005). IoU
    // measured when the model was shipped: 0.954, 0.786, 0.917, 0.649.
    for (scene, least) in [
        ("sim-waistband-seen-fd", 0.9),
        ("sim-waistband-seen-cr", 0.7),
        ("sim-waistband-unseen-fd", 0.85),
        ("sim-waistband-unseen-cr", 0.6),
    ] {
        let (iou, _) = iou(&mut seg, scene);
        assert!(iou >= least, "{scene}: IoU {iou:.3} below {least}");
    }
    // The folded TS of tests/data/sim-seen-fd, a validation frame of the collar model: its
    // collar is no waistband (TS scenes were the training's negatives; 0 pixels when shipped).
    let (_, marked) = iou(&mut seg, "sim-seen-fd");
    assert!(marked < 200, "{marked} pixels of a shirt taken for a waistband");
}
