//! `garmentflow grasp` as a user runs it: exit codes, the JSON contract and error messages.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use garmentflow_types::png_io::{write_gray16, write_gray8};

const CAMERA: &str = "image_width: 64\nimage_height: 48\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [400.0, 0.0, 32.0, 0.0, 400.0, 24.0, 0.0, 0.0, 1.0]\ndistortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n";

struct Scratch(PathBuf);
impl Scratch {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("gf-cli-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}
impl Drop for Scratch {
    fn drop(&mut self) {
        std::fs::remove_dir_all(&self.0).ok();
    }
}

fn grasp(depth: &Path, mask: &Path, camera: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .arg("grasp")
        .arg("--depth")
        .arg(depth)
        .arg("--mask")
        .arg(mask)
        .arg("--camera")
        .arg(camera)
        .args(extra)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A 64×48 scene: a bumpy surface at ~0.5 m and a mask band of `band` rows.
fn scene(
    s: &Scratch,
    band: std::ops::Range<u32>,
    depth_value: impl Fn(u32, u32) -> u16,
) -> (PathBuf, PathBuf, PathBuf) {
    let (w, h) = (64, 48);
    let depth: Vec<u16> = (0..h).flat_map(|v| (0..w).map(move |u| (u, v))).map(|(u, v)| depth_value(u, v)).collect();
    let mask: Vec<u8> = (0..h)
        .flat_map(|v| (0..w).map(move |u| (u, v)))
        .map(|(u, v)| if band.contains(&v) && u > 8 && u < 56 { 255 } else { 0 })
        .collect();
    let (d, m, c) = (s.path("depth.png"), s.path("mask.png"), s.path("camera.yaml"));
    write_gray16(&d, w, h, &depth).unwrap();
    write_gray8(&m, w, h, &mask).unwrap();
    std::fs::write(&c, CAMERA).unwrap();
    (d, m, c)
}

fn bumpy(u: u32, v: u32) -> u16 {
    (500.0 + 8.0 * ((u as f64) * 0.4).sin() * ((v as f64) * 0.3).cos()) as u16
}

#[test]
fn prints_the_documented_json_for_every_strategy() {
    let s = Scratch::new("ok");
    let (d, m, c) = scene(&s, 18..30, bumpy);
    for strategy in ["ours", "only-centering", "only-surface-variation", "centroid"] {
        let out = grasp(&d, &m, &c, &["--strategy", strategy, "--seed", "3"]);
        assert!(out.status.success(), "{strategy}: {}", stderr(&out));
        let text = String::from_utf8(out.stdout).unwrap();
        assert_eq!(text.lines().count(), 1, "one JSON object on one line");
        let j: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(j["strategy"], strategy);
        assert_eq!(j["cluster_pixels"], 47 * 12);
        assert!(j["skeleton_pixels"].as_u64().unwrap() > 0);
        assert_eq!(j["center_px"].as_array().unwrap().len(), 2);
        for key in ["position_camera", "position", "approach", "closing"] {
            assert_eq!(j["grasp"][key].as_array().unwrap().len(), 3, "{key}");
        }
        let q: Vec<f64> = j["grasp"]["rotation_xyzw"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        assert!((q.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-9 && q[3] >= 0.0);
        assert_eq!(j["pre_grasp"]["rotation_xyzw"], j["grasp"]["rotation_xyzw"]);
        // Identity extrinsics: world = camera frame.
        assert_eq!(j["grasp"]["position"], j["grasp"]["position_camera"]);
        assert!(j.get("debug").is_none());
    }
    let out = grasp(&d, &m, &c, &["--debug"]);
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["debug"]["candidates"].as_array().unwrap().len(), 50);
    assert_eq!(j["debug"]["neighbourhood"].as_array().unwrap().len(), 50);
}

#[test]
fn no_grasp_exits_2_with_one_line() {
    let s = Scratch::new("nograsp");
    let (d, m, c) = scene(&s, 0..0, bumpy);
    let out = grasp(&d, &m, &c, &[]);
    assert_eq!((out.status.code(), stderr(&out).as_str()), (Some(2), "error: empty mask\n"));

    let (d, m, c) = scene(&s, 18..30, |_, _| 0);
    let out = grasp(&d, &m, &c, &[]);
    assert_eq!((out.status.code(), stderr(&out).as_str()), (Some(2), "error: no valid depth in cluster\n"));

    // Depth on a sparse checkerboard of single pixels 6 px apart: every point is an outlier.
    let (d, m, c) = scene(&s, 18..30, |u, v| if u % 6 == 0 && v % 6 == 0 { 500 } else { 0 });
    let out = grasp(&d, &m, &c, &[]);
    assert_eq!(
        (out.status.code(), stderr(&out).as_str()),
        (Some(2), "error: no points left after radius outlier removal\n")
    );
    assert!(out.stdout.is_empty());
}

#[test]
fn bad_inputs_exit_1_naming_the_file() {
    let s = Scratch::new("bad");
    let (d, m, c) = scene(&s, 18..30, bumpy);
    let check = |out: Output, needles: &[&str]| {
        let e = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{e}");
        assert_eq!(e.lines().count(), 1, "one line: {e}");
        assert!(e.starts_with("error: "), "{e}");
        for n in needles {
            assert!(e.contains(n), "'{n}' missing from: {e}");
        }
    };
    check(grasp(&s.path("missing.png"), &m, &c, &[]), &["missing.png"]);

    // Depth that is 8-bit, or the mask as depth.
    check(grasp(&m, &m, &c, &[]), &["mask.png", "16-bit"]);

    // Size mismatch between mask and depth.
    let small = s.path("small.png");
    write_gray8(&small, 32, 48, &[0; 32 * 48]).unwrap();
    check(grasp(&d, &small, &c, &[]), &["small.png", "32x48", "64x48"]);

    // Camera size different from the depth image.
    let cam2 = s.path("cam640.yaml");
    std::fs::write(&cam2, CAMERA.replace("image_width: 64", "image_width: 640")).unwrap();
    check(grasp(&d, &m, &cam2, &[]), &["depth.png", "640x48"]);

    // Malformed YAML, and an unknown key: the line is named.
    let bad = s.path("bad.yaml");
    std::fs::write(&bad, CAMERA.replace("distortion_model: plumb_bob", "distortion_model: [plumb_bob")).unwrap();
    check(grasp(&d, &m, &bad, &[]), &["bad.yaml:"]);
    std::fs::write(&bad, CAMERA.replace("image_height: 48", "image_height: 48\nfocal_length: 3")).unwrap();
    check(grasp(&d, &m, &bad, &[]), &["bad.yaml:3:", "focal_length"]);

    // Corrupt PNG.
    let corrupt = s.path("corrupt.png");
    let mut bytes = std::fs::read(&d).unwrap();
    bytes.truncate(bytes.len() / 2);
    std::fs::write(&corrupt, bytes).unwrap();
    check(grasp(&corrupt, &m, &c, &[]), &["corrupt.png"]);

    // A strategy that does not exist.
    let out = grasp(&d, &m, &c, &["--strategy", "nearest"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("nearest"));
}

/// `garmentflow grasp` with `args` after `grasp` (no mask unless given).
fn grasp_with(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_garmentflow")).arg("grasp").args(args).output().unwrap()
}

fn repo_file(rel: &str) -> String {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
        .join("../..")
        .join(rel)
        .display()
        .to_string()
}

fn position(j: &serde_json::Value) -> [f64; 3] {
    let p = j["grasp"]["position"].as_array().unwrap();
    [0, 1, 2].map(|k| p[k].as_f64().unwrap())
}

#[test]
fn the_learned_models_perceive_a_simulated_frame_from_its_depth() {
    // A frame of the simulated cell (the folded TS) and its HSV label; the shipped models on the
    // depth alone. Needs ORT_DYLIB_PATH (`./run test` sets it).
    let (depth, mask) = (repo_file("tests/data/sim-seen-fd/depth.png"), repo_file("tests/data/sim-seen-fd/mask.png"));
    let (camera, model) = (repo_file("config/camera.yaml"), repo_file("models/collar-mobilenetv2-240x320.onnx"));
    let point_model = repo_file("models/collar-point-mobilenetv2-240x320.onnx");
    let common = ["--depth", depth.as_str(), "--camera", camera.as_str()];
    let run = |extra: &[&str]| {
        let out = grasp_with(&[&common[..], extra].concat());
        assert!(out.status.success(), "{extra:?}: {}", stderr(&out));
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    // The U-Net's region gives a grasp on the collar: within 6 cm of the labelled mask's, on the
    // table's cloth (a few millimetres to a few centimetres up).
    let labelled = position(&run(&["--mask", &mask]));
    let learned = run(&["--model", &model]);
    let p = position(&learned);
    let off = (0..3).map(|k| (p[k] - labelled[k]).powi(2)).sum::<f64>().sqrt();
    assert!(off < 0.06, "learned {p:?} vs labelled {labelled:?}: {off} m");
    assert!((0.0..0.05).contains(&p[2]), "{p:?}");
    assert!(learned["cluster_pixels"].as_u64().unwrap() > 1000, "{learned}");

    // The Predicted-Point baselines: the same point, B1 straight down, B2 along the patch's PCA.
    let b1 = run(&["--strategy", "predicted-point", "--point-model", &point_model]);
    let b2 = run(&["--strategy", "predicted-point-o", "--point-model", &point_model]);
    assert_eq!(
        (b1["strategy"].as_str(), b2["strategy"].as_str()),
        (Some("predicted-point"), Some("predicted-point-o"))
    );
    assert_eq!(b1["depth_px"], b2["depth_px"]);
    assert!(b1["probability"].as_f64().unwrap() >= 0.5, "{b1}");
    let approach = |j: &serde_json::Value| j["grasp"]["approach"][2].as_f64().unwrap();
    assert!((approach(&b1) + 1.0).abs() < 1e-9, "B1 approaches straight down: {b1}");
    assert!(approach(&b2) > -1.0 + 1e-6 && approach(&b2) < -0.7, "B2 follows the cloth: {b2}");
    let off = (0..3).map(|k| (position(&b1)[k] - labelled[k]).powi(2)).sum::<f64>().sqrt();
    assert!(off < 0.06, "the predicted point {:?} vs the labelled grasp {labelled:?}", position(&b1));

    // What is missing or wrong is named, with exit 1.
    let fails = |extra: &[&str], needle: &str| {
        let out = grasp_with(&[&common[..], extra].concat());
        let e = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{extra:?}: {e}");
        assert!(e.contains(needle), "'{needle}' missing from: {e}");
    };
    fails(&[], "needs the region: --mask, --model or --profile");
    fails(&["--strategy", "predicted-point"], "needs --point-model");
    fails(&["--model", "nowhere.onnx"], "nowhere.json");
    // A segmenter is not a point model: the sidecar's format says so.
    fails(&["--strategy", "predicted-point-o", "--point-model", &model], "collar-mobilenetv2-240x320");
}

#[test]
fn a_region_profile_chooses_the_segmenter_the_strategy_and_the_parameters() {
    let s = Scratch::new("profile");
    let (d, m, c) = scene(&s, 18..30, bumpy);
    // The mask-files variant finds `<dir>/<frame>.png`, the frame named by the depth file.
    std::fs::create_dir_all(s.path("masks")).unwrap();
    std::fs::copy(&m, s.path("masks/depth.png")).unwrap();
    let profile = |name: &str, extra: &str| {
        let p = s.path(name);
        std::fs::write(&p, format!("region: collar\nsegmenter:\n  variant: mask-files\n  dir: masks\n{extra}"))
            .unwrap();
        p
    };
    let run = |args: &[&std::ffi::OsStr]| {
        let out = Command::new(env!("CARGO_BIN_EXE_garmentflow"))
            .arg("grasp")
            .arg("--depth")
            .arg(&d)
            .arg("--camera")
            .arg(&c)
            .args(args)
            .output()
            .unwrap();
        assert!(out.status.success(), "{args:?}: {}", stderr(&out));
        String::from_utf8(out.stdout).unwrap()
    };
    let by_mask = run(&["--mask".as_ref(), m.as_os_str()]);
    let plain = profile("plain.yaml", "");
    assert_eq!(run(&["--profile".as_ref(), plain.as_os_str()]), by_mask, "a profile of defaults is the defaults");

    // The profile's strategy and parameters replace the defaults; --strategy still wins.
    let centroid = profile("centroid.yaml", "surface_variation:\n  strategy: centroid\n");
    let by_centroid = run(&["--mask".as_ref(), m.as_os_str(), "--strategy".as_ref(), "centroid".as_ref()]);
    assert_eq!(run(&["--profile".as_ref(), centroid.as_os_str()]), by_centroid);
    let overridden = run(&["--profile".as_ref(), centroid.as_os_str(), "--strategy".as_ref(), "ours".as_ref()]);
    assert_eq!(overridden, by_mask);
    let few = profile("few.yaml", "surface_variation:\n  candidates: 5\n");
    let j: serde_json::Value =
        serde_json::from_str(&run(&["--profile".as_ref(), few.as_os_str(), "--debug".as_ref()])).unwrap();
    assert_eq!(j["debug"]["candidates"].as_array().unwrap().len(), 5, "the profile's candidates");

    // An HSV profile needs the RGB image, and says so.
    let hsv = s.path("hsv.yaml");
    std::fs::write(&hsv, "region: collar\nsegmenter:\n  variant: hsv\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .args(["grasp", "--depth"])
        .arg(&d)
        .arg("--camera")
        .arg(&c)
        .arg("--profile")
        .arg(&hsv)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("needs the RGB image (--rgb)"), "{}", stderr(&out));
}

#[test]
fn the_overlay_is_a_picture_of_the_frame_with_what_perception_found_on_it() {
    // The sample scene (640×480, its collar mask): the picture is the frame with a legend strip
    // under it, the grasp point drawn green where it projects and the skeleton yellow.
    let s = Scratch::new("overlay");
    let (depth, mask, camera) = (
        repo_file("tests/data/sample/depth.png"),
        repo_file("tests/data/sample/mask.png"),
        repo_file("tests/data/sample/camera.yaml"),
    );
    let picture = s.path("pictures/grasp.png");
    let out = grasp(Path::new(&depth), Path::new(&mask), Path::new(&camera), &["--overlay", picture.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let png = garmentflow_types::png_io::read_png(&picture).unwrap();
    assert_eq!((png.width, png.height), (640, 480 + 72), "the frame and the legend strip under it");
    let garmentflow_types::png_io::Samples::U8(rgb) = png.samples else { panic!("8-bit RGB") };
    let cam = garmentflow_types::CameraModel::from_yaml_file(Path::new(&camera)).unwrap();
    let p = &j["grasp"]["position_camera"];
    let [x, y, z] = [0, 1, 2].map(|k| p[k].as_f64().unwrap());
    let (u, v) = ((cam.fx * x / z + cam.cx).round() as usize, (cam.fy * y / z + cam.cy).round() as usize);
    let at = |u: usize, v: usize| [0, 1, 2].map(|c| rgb[3 * (v * 640 + u) + c]);
    assert_eq!(at(u, v), [40, 220, 60], "the grasp point at ({u}, {v})");
    let yellow = (0..480 * 640).filter(|i| at(i % 640, i / 640) == [255, 220, 0]).count();
    assert!(yellow > 100, "the skeleton ({} pixels in the JSON) is drawn: {yellow}", j["skeleton_pixels"]);
    // The picture is not replaced by a second run unless told to, and the refusal comes first.
    let drawn = std::fs::read(&picture).unwrap();
    let args = ["--overlay", picture.to_str().unwrap(), "--strategy", "centroid"];
    let out = grasp(Path::new(&depth), Path::new(&mask), Path::new(&camera), &args);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("grasp.png: already exists: pass --force"), "{}", stderr(&out));
    assert!(out.stdout.is_empty(), "perception ran before the refusal");
    assert_eq!(std::fs::read(&picture).unwrap(), drawn);
    let out = grasp(Path::new(&depth), Path::new(&mask), Path::new(&camera), &[&args[..], &["--force"]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    assert_ne!(std::fs::read(&picture).unwrap(), drawn, "--force replaces it");
    // A picture that cannot be written is an error naming the file, after nothing was printed.
    let blocked = s.path("pictures/grasp.png/inside.png");
    let out = grasp(Path::new(&depth), Path::new(&mask), Path::new(&camera), &["--overlay", blocked.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("grasp.png"), "{}", stderr(&out));
    assert!(out.stdout.is_empty());
}
