//! The shipped default model (`models/collar-mobilenetv2-240x320.onnx`, trained on synthetic
//! scenes, see models/README.md) on the committed test scenes, which come from the same renderer
//! family but were never trained on: it must find their collars. Needs `ORT_DYLIB_PATH`
//! (`./run test` sets it).
#![cfg(feature = "onnx")]

use std::path::{Path, PathBuf};

use garmentflow_camera::read_depth_png;
use garmentflow_segmenter::onnx::OnnxSegmenter;
use garmentflow_segmenter::{read_mask_png, Segmenter};

fn repo() -> PathBuf {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into())).join("../..")
}

#[test]
fn the_default_model_finds_the_collars_of_the_test_scenes() {
    let mut seg = OnnxSegmenter::open(&repo().join("models/collar-mobilenetv2-240x320.onnx"), 2)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(seg.config().encoder, "mobilenet_v2");
    // Measured when the model was shipped: 0.850, 0.763, 0.693 (tilted 20°, beyond the ±10° of
    // training) and 0.273 (6 % dropout and 70 holes in the collar, far more than in training).
    // The labels include small false-positive blobs, which count against the model.
    for (scene, least) in [("sample", 0.8), ("scene-two-collars", 0.7), ("scene-tilted", 0.6), ("scene-holes", 0.2)] {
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
        let iou = tp as f64 / (tp + fp + fneg) as f64;
        assert!(iou >= least, "{scene}: IoU {iou:.3} below {least} (tp {tp}, fp {fp}, fn {fneg})");
    }
}
