//! The learned segmenter end to end, with the real tools: recordings → `garmentflow label` →
//! PyTorch training (a few steps, `training/`) → ONNX export → the Rust `OnnxSegmenter` through
//! ONNX Runtime. Rust's preprocessing must equal the training's bit for bit and its logits must
//! match Python's onnxruntime within 1e-4. The point model of the Predicted-Point baselines
//! (`--task point`) takes the same path, from the recordings' tagged points to Rust's peak.
//!
//! Needs the training venv and the ONNX Runtime library: `./run test` sets `GARMENTFLOW_PYTHON`
//! and `ORT_DYLIB_PATH` (see `training/README.md`).

use std::path::{Path, PathBuf};
use std::process::Command;

use garmentflow_segmenter::onnx::{preprocess, OnnxSegmenter};
use garmentflow_segmenter::point::{peak, OnnxPointModel};
use garmentflow_segmenter::Segmenter;
use garmentflow_types::png_io::{write_gray16, write_rgb8};
use garmentflow_types::DepthImage;

const W: u32 = 64;
const H: u32 = 48;

fn repo() -> PathBuf {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
        .join("../..")
        .canonicalize()
        .unwrap()
}

fn python() -> PathBuf {
    PathBuf::from(
        std::env::var_os("GARMENTFLOW_PYTHON")
            .expect("GARMENTFLOW_PYTHON is not set: run the tests with ./run test, which makes the training venv"),
    )
}

fn run(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Frame `k` of garment `g`: a table at 0.75 m, a garment at 0.72 m, its blue collar band 2 cm
/// higher; RGB white with the band blue; some pixels without depth.
fn frame(g: u32, k: u32) -> (Vec<u8>, Vec<u16>) {
    let (top, left) = (6 + (3 * k + g) % 12, 5 + (5 * k + 2 * g) % 20);
    let mut rgb = vec![255u8; (3 * W * H) as usize];
    let mut depth = vec![750u16; (W * H) as usize];
    for v in 0..H {
        for u in 0..W {
            let i = (v * W + u) as usize;
            let garment = (top..top + 16).contains(&v) && (left..left + 24).contains(&u);
            if garment {
                depth[i] = 720;
            }
            if garment && v < top + 4 {
                depth[i] = 700;
                rgb[3 * i..3 * i + 3].copy_from_slice(&[30, 60, 200]);
            }
            if (u * 7 + v * 3 + k).is_multiple_of(97) {
                depth[i] = 0;
            }
        }
    }
    (rgb, depth)
}

fn f32s(path: &Path) -> Vec<f32> {
    std::fs::read(path).unwrap().chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect()
}

#[test]
fn recordings_to_a_trained_model_used_from_rust() {
    let dir = std::env::temp_dir().join(format!("gf-learned-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    for g in 0..3 {
        let garment = dir.join(format!("rec/G{g}"));
        std::fs::create_dir_all(garment.join("rgb")).unwrap();
        std::fs::create_dir_all(garment.join("depth")).unwrap();
        for k in 0..6 {
            let (rgb, depth) = frame(g, k);
            write_rgb8(&garment.join(format!("rgb/{k:04}.png")), W, H, &rgb).unwrap();
            write_gray16(&garment.join(format!("depth/{k:04}.png")), W, H, &depth).unwrap();
        }
    }
    let data = dir.join("data");
    run(Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .args([
            "label",
            dir.join("rec").to_str().unwrap(),
            "-o",
            data.to_str().unwrap(),
            "--unseen",
            "G2",
            "--val-fraction",
            "0.25",
        ])
        .current_dir(repo()));

    let model_dir = dir.join("run");
    let stdout = run(Command::new(python())
        .args(["-m", "garmentflow_train.train", "--data", data.to_str().unwrap(), "--out", model_dir.to_str().unwrap()])
        .args([
            "--encoder",
            "resnet18",
            "--encoder-weights",
            "none",
            "--encoder-depth",
            "3",
            "--decoder-channels",
            "32,16,8",
        ])
        .args(["--size", "32x64", "--epochs", "2", "--batch", "4", "--max-steps", "4", "--threads", "2"])
        .current_dir(repo().join("training")));
    assert!(stdout.contains("ONNX Runtime vs PyTorch max |diff|"), "{stdout}");
    let model = model_dir.join("model.onnx");

    // Python's preprocessing and onnxruntime logits on one depth frame, as raw f32 files.
    let depth_png = data.join("depth/G2__0003.png");
    let script = format!(
        "import json, numpy as np, onnxruntime as ort\nfrom PIL import Image\nfrom garmentflow_train.preprocess import network_input\n\
         cfg = json.load(open({cfg:?}))\nd = np.asarray(Image.open({png:?}), dtype=np.uint16)\nx = network_input(d, cfg)[None]\n\
         x.astype('<f4').tofile({xin:?})\ns = ort.InferenceSession({model:?}, providers=['CPUExecutionProvider'])\n\
         s.run(['logits'], {{'depth': x}})[0].astype('<f4').tofile({logits:?})\n",
        cfg = model.with_extension("json").to_str().unwrap(),
        png = depth_png.to_str().unwrap(),
        xin = dir.join("input.f32").to_str().unwrap(),
        model = model.to_str().unwrap(),
        logits = dir.join("logits.f32").to_str().unwrap(),
    );
    run(Command::new(python()).args(["-c", &script]).current_dir(repo().join("training")));

    let mut seg = OnnxSegmenter::open(&model, 2).unwrap_or_else(|e| panic!("{e}"));
    let depth = garmentflow_camera::read_depth_png(&depth_png).unwrap();
    let input = preprocess(&depth, seg.config());
    assert_eq!(input, f32s(&dir.join("input.f32")), "preprocessing is the training's, bit for bit");
    let logits = seg.logits(&depth).unwrap();
    let reference = f32s(&dir.join("logits.f32"));
    assert_eq!(logits.len(), reference.len());
    let diff = logits.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(diff <= 1e-4, "Rust and Python onnxruntime logits differ by {diff}");
    let mask = seg.segment(&depth).unwrap();
    assert_eq!((mask.width, mask.height), (W, H), "the mask comes back at the camera's resolution");
    let expected = logits.iter().filter(|&&l| l > 0.0).count();
    assert_eq!(mask.count() > 0, expected > 0);

    // The same model as the dataflow's segmenter, chosen by a region profile.
    let collar = std::fs::read_to_string(repo().join("config/regions/collar.yaml")).unwrap();
    let profile = dir.join("learned.yaml");
    let text =
        collar.replace("  variant: hsv", &format!("  variant: onnx\n  model: {}\n  threads: 2", model.display()));
    assert_ne!(text, collar);
    std::fs::write(&profile, text).unwrap();
    let mut node = garmentflow_nodes::registry::stage("segmenter", &["--profile", &profile.to_string_lossy()])
        .unwrap_or_else(|e| panic!("{e:#}"));
    let mut meta = dora_node_api::MetadataParameters::new();
    for (k, v) in [("width", W as i64), ("height", H as i64)] {
        meta.insert(k.into(), dora_node_api::Parameter::Integer(v));
    }
    meta.insert("encoding".into(), dora_node_api::Parameter::String("mono16".into()));
    meta.insert("frame_id".into(), dora_node_api::Parameter::String("G2__0003".into()));
    let mut out = garmentflow_nodes::runtime::Outbox::default();
    use dora_node_api::IntoArrow;
    node.on_input("depth", &meta, &depth.data.to_vec().into_arrow(), &mut out).unwrap();
    let sent: Vec<_> = out.drain().collect();
    assert_eq!(sent.len(), 1);
    let garmentflow_nodes::runtime::Payload::U8(bytes) = &sent[0].2 else { panic!("mono8 mask") };
    let from_node: Vec<u8> = bytes.iter().map(|&b| (b != 0) as u8).collect();
    assert_eq!(from_node, mask.data, "the node sends the segmenter's mask");

    // Table I for the model: seen garments' validation frames and the unseen garment's frames.
    let scores = dir.join("scores.json");
    let table = run(Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .args(["eval", "segmentation", "--model", model.to_str().unwrap(), "--data", data.to_str().unwrap()])
        .args(["--json", scores.to_str().unwrap()])
        .current_dir(repo()));
    assert!(table.starts_with("| | G0 (seen) | G1 (seen) | G2 (unseen) | all |"), "{table}");
    for row in ["| Recall |", "| Precision |", "| IoU |", "| frames |"] {
        assert!(table.contains(row), "{table}");
    }
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&scores).unwrap()).unwrap();
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data.join("manifest.json")).unwrap()).unwrap();
    let all = json["scores"].as_array().unwrap().last().unwrap().clone();
    assert_eq!(all["frames"], manifest["counts"][1].as_u64().unwrap() + manifest["counts"][2].as_u64().unwrap());
    let c = &all["counts"];
    let labelled: u64 = manifest["samples"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["split"] != "train")
        .map(|s| s["region_pixels"].as_u64().unwrap())
        .sum();
    assert_eq!(
        c["true_positive"].as_u64().unwrap() + c["false_negative"].as_u64().unwrap(),
        labelled,
        "every labelled pixel is counted once"
    );

    // A frame of another size is still answered at its own resolution.
    let big = DepthImage::new(2 * W, 2 * H, vec![720; (4 * W * H) as usize]).unwrap();
    assert_eq!(seg.segment(&big).unwrap().data.len(), (4 * W * H) as usize);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_missing_or_bad_sidecar_is_named() {
    let dir = std::env::temp_dir().join(format!("gf-learned-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("m.onnx");
    std::fs::write(&model, b"not a model").unwrap();
    let err = OnnxSegmenter::open(&model, 1).map(|_| ()).unwrap_err().to_string();
    assert!(err.contains("m.json: cannot read file"), "{err}");
    std::fs::write(dir.join("m.json"), "{\"format\": \"x\"}").unwrap();
    let err = OnnxSegmenter::open(&model, 1).map(|_| ()).unwrap_err().to_string();
    assert!(err.contains("m.json:1:") && err.contains("bad sidecar"), "{err}");
    // A sidecar may not make the segmenter allocate an input tensor of any size it claims.
    let huge = r#"{"format": "garmentflow-segmenter/1", "input": {"height": 100000, "width": 100000, "channels": 3},
        "depth": {"scale": 0.001, "near": 0.3, "far": 1.5}, "threshold": 0.5, "encoder": "e",
        "input_name": "depth", "output_name": "logits", "training_data_sha256": ""}"#;
    std::fs::write(dir.join("m.json"), huge).unwrap();
    let err = OnnxSegmenter::open(&model, 1).map(|_| ()).unwrap_err().to_string();
    assert!(err.contains("m.json") && err.contains("input 3x100000x100000 is outside 1..=4096"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_synthetic_recordings_never_mix_with_an_earlier_runs() {
    // Frames of a second run in the folder of a first would be labelled together with the
    // first's stale frames: the folder is refused, or with --force the frame folders replaced
    // (and nothing else in it touched).
    let out = std::env::temp_dir().join(format!("gf-synthetic-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let synthetic = |args: &[&str]| {
        let mut cmd = Command::new(python());
        cmd.current_dir(repo().join("training")).args(["-m", "garmentflow_train.synthetic", "--out"]).arg(&out);
        cmd.args(args);
        cmd
    };
    run(&mut synthetic(&["--frames", "TS=2"]));
    std::fs::write(out.join("notes.txt"), "the operator's").unwrap();
    let again = synthetic(&["--frames", "S1=1"]).output().unwrap();
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(!again.status.success(), "a folder holding frames was written into");
    assert!(err.contains(&format!("{}: already holds files", out.display())) && err.contains("--force"), "{err}");
    assert!(out.join("TS/depth/0001.png").is_file() && !out.join("S1").exists(), "the refused run wrote");
    run(&mut synthetic(&["--frames", "S1=1", "--force"]));
    assert!(out.join("S1/depth/0000.png").is_file(), "the forced run wrote no frames");
    assert!(!out.join("TS/depth").exists() && !out.join("TS/rgb").exists(), "the old frames stayed");
    assert!(out.join("notes.txt").is_file(), "--force removed a file that is not the command's own");
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn tagged_points_to_a_point_model_used_from_rust() {
    let dir = std::env::temp_dir().join(format!("gf-learned-point-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    for g in 0..2 {
        let garment = dir.join(format!("rec/G{g}"));
        for sub in ["rgb", "depth", "point"] {
            std::fs::create_dir_all(garment.join(sub)).unwrap();
        }
        for k in 0..6 {
            let (rgb, depth) = frame(g, k);
            write_rgb8(&garment.join(format!("rgb/{k:04}.png")), W, H, &rgb).unwrap();
            write_gray16(&garment.join(format!("depth/{k:04}.png")), W, H, &depth).unwrap();
            // The tag: the band's middle, hidden in one frame of three.
            let (top, left) = (6 + (3 * k + g) % 12, 5 + (5 * k + 2 * g) % 20);
            let label = format!(r#"{{"u": {}, "v": {}, "visible": {}}}"#, left + 12, top + 2, k % 3 != 1);
            std::fs::write(garment.join(format!("point/{k:04}.json")), label).unwrap();
        }
    }
    let data = dir.join("data");
    run(Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .args(["label", dir.join("rec").to_str().unwrap(), "-o", data.to_str().unwrap(), "--val-fraction", "0.25"])
        .current_dir(repo()));
    // The point model starts from a segmenter of the same network (it already finds the band).
    let train = |task: &str, out: &Path, extra: &[&str]| {
        Command::new(python())
            .args(["-m", "garmentflow_train.train", "--task", task, "--data", data.to_str().unwrap()])
            .args(["--out", out.to_str().unwrap(), "--encoder", "resnet18", "--encoder-weights", "none"])
            .args(["--encoder-depth", "3", "--decoder-channels", "32,16,8", "--size", "32x64"])
            .args(["--epochs", "2", "--batch", "4", "--max-steps", "4", "--threads", "2"])
            .args(extra)
            .current_dir(repo().join("training"))
            .output()
            .unwrap()
    };
    let seg_dir = dir.join("seg");
    assert!(train("segmentation", &seg_dir, &[]).status.success());
    let missing = train("point", &dir.join("bad"), &["--init-from", "/nonexistent/best.pt"]);
    let stderr = String::from_utf8_lossy(&missing.stderr);
    assert!(!missing.status.success() && stderr.contains("--init-from /nonexistent/best.pt"), "{stderr}");
    let model_dir = dir.join("run");
    let init = seg_dir.join("best.pt");
    let out = train("point", &model_dir, &["--init-from", init.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("best val accuracy") && stdout.contains("ONNX Runtime vs PyTorch"), "{stdout}");
    let model = model_dir.join("model.onnx");
    let sidecar: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model.with_extension("json")).unwrap()).unwrap();
    assert_eq!(sidecar["format"], "garmentflow-point/1");
    assert_eq!(sidecar["threshold"], 0.3);
    assert_eq!(sidecar["initialised_from"], init.to_str().unwrap());
    // A second run into the folder would replace this model: refused unless resumed or forced.
    let again = train("point", &model_dir, &[]);
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(!again.status.success() && stderr.contains("already holds a run: pass --resume"), "{stderr}");

    // Python's onnxruntime heatmap for one frame; Rust's logits and peak must agree with it.
    let depth_png = data.join("depth/G1__0004.png");
    let script = format!(
        "import json, numpy as np, onnxruntime as ort\nfrom PIL import Image\nfrom garmentflow_train.preprocess import network_input\n\
         cfg = json.load(open({cfg:?}))\nd = np.asarray(Image.open({png:?}), dtype=np.uint16)\nx = network_input(d, cfg)[None]\n\
         s = ort.InferenceSession({model:?}, providers=['CPUExecutionProvider'])\n\
         s.run(['logits'], {{'depth': x}})[0].astype('<f4').tofile({logits:?})\n",
        cfg = model.with_extension("json").to_str().unwrap(),
        png = depth_png.to_str().unwrap(),
        model = model.to_str().unwrap(),
        logits = dir.join("heatmap.f32").to_str().unwrap(),
    );
    run(Command::new(python()).args(["-c", &script]).current_dir(repo().join("training")));
    let mut points = OnnxPointModel::open(&model, 2).unwrap_or_else(|e| panic!("{e}"));
    let depth = garmentflow_camera::read_depth_png(&depth_png).unwrap();
    let logits = points.logits(&depth).unwrap();
    let reference = f32s(&dir.join("heatmap.f32"));
    let diff = logits.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(diff <= 1e-4, "Rust and Python onnxruntime heatmaps differ by {diff}");
    let (row, col, best) = peak(&logits, 64).unwrap();
    let python_best = reference.iter().copied().fold(f32::MIN, f32::max);
    assert!((best - python_best).abs() <= 1e-4 && (reference[row * 64 + col] - python_best).abs() <= 1e-4);
    // The prediction is that peak at the camera's resolution (32×64 network, 48×64 camera), or
    // nothing below the threshold.
    let probability = 1.0 / (1.0 + (-(best as f64)).exp());
    match points.predict(&depth).unwrap() {
        Some(p) => {
            assert!(probability >= 0.3);
            assert_eq!((p.u, p.v), (col as f64, (row as f64 + 0.5) * 1.5 - 0.5));
            assert!((p.probability - probability).abs() < 1e-12);
        }
        None => assert!(probability < 0.3, "a peak of {probability} is above the threshold"),
    }
    // The baselines in the grasping benchmark: on a simulated folded shirt, each strategy either
    // grasps at the model's point (the physics judges it; an unreachable point is not executed)
    // or reports that the model found no tag.
    let trials_json = dir.join("trials.jsonl");
    let table = run(Command::new(env!("CARGO_BIN_EXE_garmentflow"))
        .args(["eval", "grasping", "--scenarios", "fd", "--scenes", "1", "--jobs", "1"])
        .args(["--strategies", "predicted-point,predicted-point-o", "--point-model", model.to_str().unwrap()])
        .args(["--results", trials_json.to_str().unwrap()])
        .current_dir(repo()));
    assert!(table.contains("| B1: Predicted-Point |") && table.contains("| B2: Predicted-Point-o |"), "{table}");
    let text = std::fs::read_to_string(&trials_json).unwrap();
    let trials: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(trials.len(), 2, "{text}");
    let notes: Vec<&str> = trials.iter().map(|t| t["note"].as_str().unwrap()).collect();
    let no_tag = "no grasp: the point model found no tag";
    assert_eq!(notes[0] == no_tag, notes[1] == no_tag, "one prediction per scene serves both: {notes:?}");
    assert!(notes.iter().all(|n| !n.is_empty()), "{notes:?}");

    // Each loader takes only its own kind of model.
    let err = OnnxSegmenter::open(&model, 1).map(|_| ()).unwrap_err().to_string();
    assert!(err.contains("model.json: format `garmentflow-point/1` is not garmentflow-segmenter/1"), "{err}");
    let default = repo().join("models/collar-mobilenetv2-240x320.onnx");
    let err = OnnxPointModel::open(&default, 1).map(|_| ()).unwrap_err().to_string();
    assert!(err.contains("is not garmentflow-point/1"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
