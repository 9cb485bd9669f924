//! `garmentflow label` on synthetic recordings: white garments with a blue-painted collar (and a
//! stray blue speck), as folders and as an MCAP recording.

use std::path::{Path, PathBuf};
use std::process::Command;

use dora_node_api::{MetadataParameters, Parameter};
use garmentflow_nodes::recording::{Recorder, Values};
use garmentflow_types::png_io::{read_png, write_gray16, write_rgb8, Samples};

const W: u32 = 32;
const H: u32 = 24;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gf-label-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// RGB of frame `k`: white, a blue collar rectangle moving with `k`, one blue speck.
fn rgb(k: u32) -> Vec<u8> {
    let mut v = vec![255u8; (3 * W * H) as usize];
    let mut paint = |u: u32, w: u32| {
        let i = (3 * (w * W + u)) as usize;
        v[i..i + 3].copy_from_slice(&[30, 60, 200]);
    };
    for w in 5..10 {
        for u in (4 + k)..(14 + k) {
            paint(u, w);
        }
    }
    paint(28, 20);
    v
}

/// The collar rectangle of frame `k` (the speck is gone after opening).
fn collar(k: u32) -> Vec<u8> {
    (0..H)
        .flat_map(|w| (0..W).map(move |u| if (5..10).contains(&w) && (4 + k..14 + k).contains(&u) { 255 } else { 0 }))
        .collect()
}

fn depth(k: u32) -> Vec<u16> {
    (0..W * H).map(|i| 700 + (i % 50) as u16 + k as u16).collect()
}

fn recordings(root: &Path, garments: &[&str], frames: u32) {
    for g in garments {
        for sub in ["rgb", "depth"] {
            std::fs::create_dir_all(root.join(g).join(sub)).unwrap();
        }
        for k in 0..frames {
            write_rgb8(&root.join(g).join(format!("rgb/{k:04}.png")), W, H, &rgb(k)).unwrap();
            write_gray16(&root.join(g).join(format!("depth/{k:04}.png")), W, H, &depth(k)).unwrap();
        }
    }
}

fn label(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .arg("label")
        .args(args)
        .current_dir(
            Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into())).join("../.."),
        )
        .output()
        .unwrap()
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap()
}

#[test]
fn folders_become_a_shuffled_dataset_split_by_garment() {
    let dir = scratch("folders");
    recordings(&dir.join("rec"), &["S1", "S2", "TS"], 4);
    let out = dir.join("data");
    let r = label(&[
        dir.join("rec").to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--unseen",
        "TS",
        "--val-fraction",
        "0.25",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let m = manifest(&out);
    assert_eq!(m["counts"], serde_json::json!([6, 2, 4]), "8 seen frames: 2 for validation; TS for testing");
    let samples = m["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 12);
    for s in samples {
        let k: u32 = s["frame"].as_str().unwrap().parse().unwrap();
        assert_eq!(s["split"] == "test", s["garment"] == "TS");
        let mask = read_png(&out.join(s["mask"].as_str().unwrap())).unwrap();
        let Samples::U8(mask) = mask.samples else { panic!("8-bit mask") };
        assert_eq!(mask, collar(k), "{}: the collar, without the speck", s["id"]);
        assert_eq!(s["region_pixels"], 50);
        let d = read_png(&out.join(s["depth"].as_str().unwrap())).unwrap();
        let Samples::U16(d) = d.samples else { panic!("16-bit depth") };
        assert_eq!(d, depth(k));
    }
    // Shuffled: not in recording order, and the same order for the same seed.
    let order: Vec<&str> = samples.iter().map(|s| s["id"].as_str().unwrap()).collect();
    let mut sorted = order.clone();
    sorted.sort();
    assert_ne!(order, sorted);
    let again = dir.join("again");
    assert!(label(&[
        dir.join("rec").to_str().unwrap(),
        "-o",
        again.to_str().unwrap(),
        "--unseen",
        "TS",
        "--val-fraction",
        "0.25"
    ])
    .status
    .success());
    assert_eq!(manifest(&again)["samples"], m["samples"]);

    // Without opening the speck stays in the label.
    let raw = dir.join("raw");
    assert!(label(&[dir.join("rec/S1").to_str().unwrap(), "-o", raw.to_str().unwrap(), "--open", "0"])
        .status
        .success());
    assert_eq!(manifest(&raw)["samples"][0]["region_pixels"], 51);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn an_mcap_recording_is_labelled_like_its_folder() {
    let dir = scratch("mcap");
    let path = dir.join("P1.mcap");
    let mut rec = Recorder::create(&path, None).unwrap();
    for k in 0..3u32 {
        let mut m = MetadataParameters::new();
        m.insert("frame_id".into(), Parameter::String(format!("f{k}")));
        m.insert("width".into(), Parameter::Integer(W as i64));
        m.insert("height".into(), Parameter::Integer(H as i64));
        rec.write("camera/image", 10 * k as u64, &m, Values::U8(&rgb(k))).unwrap();
        rec.write("camera/depth", 10 * k as u64 + 1, &m, Values::U16(&depth(k))).unwrap();
    }
    rec.finish().unwrap();
    let out = dir.join("data");
    let r = label(&[path.to_str().unwrap(), "-o", out.to_str().unwrap(), "--val-fraction", "0"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let m = manifest(&out);
    assert_eq!(m["counts"], serde_json::json!([3, 0, 0]));
    assert!(m["samples"].as_array().unwrap().iter().all(|s| s["garment"] == "P1" && s["region_pixels"] == 50));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn tagged_points_travel_into_the_manifest() {
    let dir = scratch("points");
    let rec = dir.join("rec");
    recordings(&rec, &["TS"], 3);
    std::fs::create_dir_all(rec.join("TS/point")).unwrap();
    for k in 0..3 {
        let json = format!(r#"{{"u": {}.5, "v": 7.25, "visible": {}}}"#, 9 + k, k != 1);
        std::fs::write(rec.join(format!("TS/point/{k:04}.json")), json).unwrap();
    }
    let out = dir.join("data");
    let r = label(&[rec.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    for s in manifest(&out)["samples"].as_array().unwrap() {
        let k: u64 = s["frame"].as_str().unwrap().parse().unwrap();
        assert_eq!(s["point"], serde_json::json!({"u": 9.5 + k as f64, "v": 7.25, "visible": k != 1}), "{}", s["id"]);
    }
    // A broken label names its file and where it is wrong.
    std::fs::write(rec.join("TS/point/0002.json"), r#"{"u": 1, "visible": true}"#).unwrap();
    let r = label(&[rec.to_str().unwrap(), "-o", dir.join("o2").to_str().unwrap()]);
    let e = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1));
    assert!(e.contains("point/0002.json:1:") && e.contains("missing field `v`"), "{e}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_recordings_name_the_file_and_the_problem() {
    let dir = scratch("bad");
    recordings(&dir.join("rec"), &["S1"], 2);
    let err = |args: &[&str]| {
        let r = label(args);
        assert_eq!(r.status.code(), Some(1));
        String::from_utf8_lossy(&r.stderr).trim().to_string()
    };
    let rec = dir.join("rec");
    let out = dir.join("out");
    let e = err(&[rec.to_str().unwrap(), "-o", out.to_str().unwrap(), "--unseen", "XX"]);
    assert!(e.contains("unseen garment `XX` is not in the recordings (S1)"), "{e}");

    std::fs::remove_file(rec.join("S1/rgb/0001.png")).unwrap();
    let e = err(&[rec.to_str().unwrap(), "-o", dir.join("o2").to_str().unwrap()]);
    assert!(e.contains("depth/0001.png: no RGB frame") && e.contains("labels come from the RGB"), "{e}");

    std::fs::write(rec.join("S1/rgb/0001.png"), b"not a png").unwrap();
    let e = err(&[rec.to_str().unwrap(), "-o", dir.join("o3").to_str().unwrap()]);
    assert!(e.contains("rgb/0001.png: not a valid PNG"), "{e}");

    write_gray16(&rec.join("S1/depth/0001.png"), W, H - 1, &vec![0; (W * (H - 1)) as usize]).unwrap();
    write_rgb8(&rec.join("S1/rgb/0001.png"), W, H, &rgb(1)).unwrap();
    let e = err(&[rec.to_str().unwrap(), "-o", dir.join("o4").to_str().unwrap()]);
    assert!(e.contains("rgb/0001.png: RGB is 32x24 but its depth frame is 32x23"), "{e}");

    let ok = dir.join("o5");
    write_gray16(&rec.join("S1/depth/0001.png"), W, H, &depth(1)).unwrap();
    assert!(label(&[rec.to_str().unwrap(), "-o", ok.to_str().unwrap()]).status.success());
    let e = err(&[rec.to_str().unwrap(), "-o", ok.to_str().unwrap()]);
    assert!(e.contains("o5: already holds files: pass --force"), "{e}");
    std::fs::remove_dir_all(dir).unwrap();
}
