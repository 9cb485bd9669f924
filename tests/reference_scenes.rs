//! The binary against the Python reference implementation (`tools/reference/grasp_reference.py`,
//! scikit-image + networkx + scipy) on the committed scenes: `tests/data/<scene>/expected.json`
//! holds the reference's output for each strategy.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

fn close(a: &Value, b: &Value, tol: f64, what: &str) {
    let (a, b) = (a.as_array().unwrap(), b.as_array().unwrap());
    assert_eq!(a.len(), b.len(), "{what}");
    for (x, y) in a.iter().zip(b) {
        let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
        assert!((x - y).abs() <= tol, "{what}: {a:?} vs reference {b:?}");
    }
}

#[test]
fn every_scene_and_strategy_matches_the_reference() {
    let data = Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
        .join("../../tests/data");
    let mut compared = 0;
    for scene in std::fs::read_dir(&data).unwrap() {
        let dir = scene.unwrap().path();
        let Ok(text) = std::fs::read_to_string(dir.join("expected.json")) else { continue };
        let expected: serde_json::Map<String, Value> = serde_json::from_str(&text).unwrap();
        for (key, want) in &expected {
            let (strategy, seed) = key.split_once(':').unwrap_or((key, "0"));
            let out = Command::new(env!("CARGO_BIN_EXE_garmentflow"))
                .args(["grasp", "--strategy", strategy, "--seed", seed])
                .arg("--depth")
                .arg(dir.join("depth.png"))
                .arg("--mask")
                .arg(dir.join("mask.png"))
                .arg("--camera")
                .arg(dir.join("camera.yaml"))
                .output()
                .unwrap();
            let what = format!("{} {key}", dir.display());
            assert!(out.status.success(), "{what}: {}", String::from_utf8_lossy(&out.stderr));
            let got: Value = serde_json::from_slice(&out.stdout).unwrap();
            for exact in ["strategy", "cluster_pixels", "skeleton_pixels", "center_px"] {
                assert_eq!(got[exact], want[exact], "{what}: {exact}");
            }
            // The same cloud point must be chosen: positions agree to rounding.
            close(
                &got["grasp"]["position_camera"],
                &want["grasp"]["position_camera"],
                1e-12,
                &format!("{what} position_camera"),
            );
            close(&got["grasp"]["position"], &want["grasp"]["position"], 1e-12, &format!("{what} position"));
            close(&got["pre_grasp"]["position"], &want["pre_grasp"]["position"], 1e-9, &format!("{what} pre_grasp"));
            // Orientation comes from two different eigen-solvers: agreement to 1e-6.
            for k in ["approach", "closing", "rotation_xyzw"] {
                close(&got["grasp"][k], &want["grasp"][k], 1e-6, &format!("{what} {k}"));
            }
            let (s, r) = (
                got["grasp"]["surface_variation"].as_f64().unwrap(),
                want["grasp"]["surface_variation"].as_f64().unwrap(),
            );
            assert!((s - r).abs() <= 1e-9 * r.abs().max(1e-6), "{what}: surface variation {s} vs {r}");
            compared += 1;
        }
    }
    assert!(compared >= 8, "only {compared} reference outputs found under {}", data.display());
}
