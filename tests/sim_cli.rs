//! `garmentflow sim`: scenes, their MuJoCo model, and recordings that `garmentflow label` turns
//! into a dataset (the simulated counterpart of the paper's painted-collar videos).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
        .join("../..")
        .canonicalize()
        .unwrap()
}

fn garmentflow(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_garmentflow")).args(args).current_dir(repo()).output().unwrap()
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gf-sim-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn recorded_garments_become_a_labelled_dataset() {
    let rec = temp("rec");
    let out = garmentflow(&["sim", "record", "-o", rec.to_str().unwrap(), "--garments", "TS,C1", "--frames", "3"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for g in ["TS", "C1"] {
        assert_eq!(std::fs::read_dir(rec.join(g).join("rgb")).unwrap().count(), 3);
        assert_eq!(std::fs::read_dir(rec.join(g).join("depth")).unwrap().count(), 3);
        assert_eq!(std::fs::read_dir(rec.join(g).join("point")).unwrap().count(), 3, "the tag's label per frame");
    }
    // Recording the same frames again is refused before anything is simulated; other garments
    // may join the folder, but not frames of another camera.
    let stderr = |out: &std::process::Output| String::from_utf8_lossy(&out.stderr).into_owned();
    let out = garmentflow(&["sim", "record", "-o", rec.to_str().unwrap(), "--garments", "TS", "--frames", "3"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("TS/rgb/000000.png: already exists (as do 8 more of the outputs)"),
        "{}",
        stderr(&out)
    );
    let camera = std::fs::read_to_string(rec.join("camera.yaml")).unwrap();
    std::fs::write(rec.join("camera.yaml"), camera.replace("384.0, 0.0, 320.0", "385.0, 0.0, 320.0")).unwrap();
    let out = garmentflow(&["sim", "record", "-o", rec.to_str().unwrap(), "--garments", "S1", "--frames", "1"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("camera.yaml: holds another camera's calibration"), "{}", stderr(&out));
    assert!(!rec.join("S1").exists(), "a refused recording wrote frames");
    std::fs::write(rec.join("camera.yaml"), camera).unwrap();
    let ds = temp("ds");
    let out = garmentflow(&["label", rec.to_str().unwrap(), "-o", ds.to_str().unwrap(), "--unseen", "C1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // One dataset per folder: labelling into it again needs --force.
    let again = garmentflow(&["label", rec.to_str().unwrap(), "-o", ds.to_str().unwrap(), "--unseen", "C1"]);
    assert_eq!(again.status.code(), Some(1));
    assert!(stderr(&again).contains("already holds files: pass --force"), "{}", stderr(&again));
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ds.join("manifest.json")).unwrap()).unwrap();
    // Every frame shows the blue collar: none is left out for lack of a region.
    assert_eq!(manifest["samples"].as_array().unwrap().len(), 6, "{manifest}");
    assert_eq!(manifest["skipped"].as_u64(), Some(0));
    for s in manifest["samples"].as_array().unwrap() {
        let p = &s["point"];
        assert!(p["u"].is_f64() && p["v"].is_f64() && p["visible"].is_boolean(), "{s}");
    }
    let _ = std::fs::remove_dir_all(&rec);
    let _ = std::fs::remove_dir_all(&ds);
}

#[test]
fn a_scene_is_written_with_its_state_and_its_model_prints() {
    let dir = temp("scene");
    let out = garmentflow(&["sim", "scene", "--scenario", "cr2", "--seed", "4", "-o", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in ["camera.yaml", "rgb/000000.png", "depth/000000.png", "state.json"] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let state = std::fs::read(dir.join("state.json")).unwrap();
    let again = garmentflow(&["sim", "scene", "--scenario", "cr1", "-o", dir.to_str().unwrap()]);
    assert_eq!(again.status.code(), Some(1), "another scene over this one");
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"), "{}", String::from_utf8_lossy(&again.stderr));
    assert_eq!(std::fs::read(dir.join("state.json")).unwrap(), state);
    let out = garmentflow(&["sim", "world", "--scenario", "cr2", "--seed", "4"]);
    let xml = String::from_utf8(out.stdout).unwrap();
    assert_eq!(xml.matches("<flexcomp").count(), 2, "two garments in the model");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn many_scenes_become_recordings_of_what_the_cell_sees() {
    let rec = temp("scenes");
    let r = rec.to_str().unwrap();
    let args = [
        "sim",
        "scenes",
        "-o",
        r,
        "--garments",
        "TS,C1",
        "--scenarios",
        "fd,cr2",
        "--seeds",
        "1",
        "--first-seed",
        "1000",
    ];
    let out = garmentflow(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("4 scenes in "));
    for g in ["TS", "C1"] {
        let mut names: Vec<String> = std::fs::read_dir(rec.join(g).join("depth"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, ["cr2_1000.png", "fd_1000.png"]);
        // The tag is labelled where one garment is in view, not in the two-garment drops.
        let points: Vec<_> = std::fs::read_dir(rec.join(g).join("point")).unwrap().collect();
        assert_eq!(points.len(), 1, "{g}: the fd scene only");
    }
    assert!(rec.join("camera.yaml").is_file());
    // The same frame as `sim scene` renders for that scene.
    let one = temp("one-scene");
    let out = garmentflow(&[
        "sim",
        "scene",
        "--scenario",
        "fd",
        "--seed",
        "1000",
        "--garment",
        "C1",
        "-o",
        one.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let read = |p: PathBuf| std::fs::read(p).unwrap();
    assert_eq!(read(one.join("depth/000000.png")), read(rec.join("C1/depth/fd_1000.png")));
    assert_eq!(read(one.join("point/000000.json")), read(rec.join("C1/point/fd_1000.json")));
    // A bad scenario is refused before anything is built.
    let bad = temp("scenes-bad");
    let out = garmentflow(&["sim", "scenes", "-o", bad.to_str().unwrap(), "--scenarios", "fd,cr9"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown scenario `cr9`"));
    assert!(!bad.exists(), "nothing written");
    for d in [rec, one] {
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn bad_layouts_and_scenes_are_refused_with_the_reason() {
    let dir = temp("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(repo().join("config/sim.yaml")).unwrap();
    let bad = dir.join("sim.yaml");
    std::fs::write(&bad, text.replace("timestep: 0.008", "timestep: 0.5")).unwrap();
    for f in ["camera.yaml", "peg_camera.yaml", "peg.yaml", "safety.yaml"] {
        std::fs::copy(repo().join("config").join(f), dir.join(f)).unwrap();
    }
    let out = garmentflow(&["sim", "--layout", bad.to_str().unwrap(), "world"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1));
    assert!(err.contains("sim.yaml:") && err.contains("timestep"), "{err}");
    std::fs::write(&bad, text.replace("fps: 15", "fps: 15\nspeed_up: 2")).unwrap();
    let err =
        String::from_utf8_lossy(&garmentflow(&["sim", "--layout", bad.to_str().unwrap(), "world"]).stderr).to_string();
    assert!(err.contains("speed_up"), "{err}");
    let out = garmentflow(&["sim", "world", "--scenario", "cr9"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown scenario `cr9`"));
    let out = garmentflow(&["sim", "record", "-o", dir.to_str().unwrap(), "--garments", "kilt"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("no garment `kilt`"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn grasp_strategies_are_scored_by_the_physics_on_the_same_scenes() {
    let json = temp("grasping").with_extension("jsonl");
    let _ = std::fs::remove_file(&json);
    let out = garmentflow(&[
        "eval",
        "grasping",
        "--scenarios",
        "fd",
        "--scenes",
        "2",
        "--strategies",
        "ours,centroid",
        "--results",
        json.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("| method | fd | all |"), "{stdout}");
    assert!(stdout.contains("| Our Method |") && stdout.contains("| centroid of the region"), "{stdout}");
    let text = std::fs::read_to_string(&json).unwrap();
    let trials: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(trials.len(), 4, "two scenes, two strategies: {text}");
    for t in &trials {
        assert!(t["note"].as_str().is_some_and(|n| !n.is_empty()), "{t}");
        assert_eq!(t["benchmark"], "grasping", "{t}");
        assert!(t["revision"].as_str().is_some_and(|r| !r.is_empty()), "{t}");
    }
    // On the folded shirt the collar is in plain view: the paper's method lifts it.
    let ours: Vec<_> = trials.iter().filter(|t| t["method"] == "ours").collect();
    assert!(ours.iter().any(|t| t["outcome"] == "success"), "{text}");
    // A trial's command reruns it alone and prints the same outcome as one JSON line.
    let t = &trials[3];
    let words: Vec<&str> = t["command"].as_str().unwrap().split(' ').skip(1).collect();
    let again = garmentflow(&words);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    let line = String::from_utf8_lossy(&again.stdout);
    let [one] = line.lines().collect::<Vec<_>>()[..] else { panic!("one line: {line}") };
    let rerun: serde_json::Value = serde_json::from_str(one).unwrap();
    for key in ["method", "configuration", "seed", "outcome", "failure", "note"] {
        assert_eq!(rerun[key], t[key], "{key}: {one} vs {t}");
    }
    // Resuming a complete run runs nothing more; a fresh run into the same file is refused.
    let resumed = garmentflow(&[
        "eval",
        "grasping",
        "--scenarios",
        "fd",
        "--scenes",
        "2",
        "--strategies",
        "ours,centroid",
        "--results",
        json.to_str().unwrap(),
        "--resume",
    ]);
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    assert_eq!(std::fs::read_to_string(&json).unwrap(), text, "nothing appended");
    let refused =
        garmentflow(&["eval", "grasping", "--scenarios", "fd", "--scenes", "1", "--results", json.to_str().unwrap()]);
    assert!(
        String::from_utf8_lossy(&refused.stderr).contains("--resume"),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
    // The report reads the file and writes a chart and the page.
    let charts = temp("charts");
    let page = charts.join("results.md");
    let report = garmentflow(&[
        "eval",
        "report",
        json.to_str().unwrap(),
        "--charts",
        charts.to_str().unwrap(),
        "--page",
        page.to_str().unwrap(),
    ]);
    assert!(report.status.success(), "{}", String::from_utf8_lossy(&report.stderr));
    assert!(charts.join("grasping-1.png").is_file());
    let page = std::fs::read_to_string(&page).unwrap();
    assert!(page.contains("## Table II: grasping") && page.contains("![grasping-1](grasping-1.png)"), "{page}");
    let again = garmentflow(&["eval", "report", json.to_str().unwrap(), "--charts", charts.to_str().unwrap()]);
    assert_eq!(again.status.code(), Some(1), "the charts drawn again without --force");
    assert!(String::from_utf8_lossy(&again.stderr).contains("grasping-1.png: already exists"));
    let _ = std::fs::remove_dir_all(&charts);
    let _ = std::fs::remove_file(&json);
    // A profile that cannot segment new scenes, and an unknown strategy.
    let dir = temp("masks");
    std::fs::create_dir_all(&dir).unwrap();
    let collar = std::fs::read_to_string(repo().join("config/regions/collar.yaml")).unwrap();
    let masks = dir.join("masks.yaml");
    std::fs::write(&masks, collar.replace("  variant: hsv", "  variant: mask-files\n  dir: .")).unwrap();
    let out = garmentflow(&["eval", "grasping", "--profile", masks.to_str().unwrap(), "--scenes", "1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("masks.yaml") && err.contains("`hsv` or `onnx`"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
    let out = garmentflow(&["eval", "grasping", "--strategies", "best", "--scenes", "1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("unknown strategy `best`"), "{err}");
    // The Predicted-Point baselines need their model, and a missing one is named.
    let out = garmentflow(&["eval", "grasping", "--strategies", "predicted-point", "--scenes", "1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("needs a point model (--point-model)"), "{err}");
    let out =
        garmentflow(&["eval", "grasping", "--strategies", "predicted-point-o", "--point-model", "models/none.onnx"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("models/none.json"), "{err}");
}

#[test]
fn the_waistband_is_scored_on_waistband_garments_and_a_trial_reruns_with_them() {
    // Table II's layout for the second region: the waistband profile (HSV on the green band) on
    // scenes drawn from the waistband garments.
    let args =
        ["eval", "grasping", "--profile", "config/regions/waistband.yaml", "--garments", "trousers,shorts,skirt"];
    let json = temp("waistband").with_extension("jsonl");
    let _ = std::fs::remove_file(&json);
    let run = [&args[..], &["--scenarios", "fd", "--scenes", "1", "--strategies", "ours", "--results"]].concat();
    let out = garmentflow(&[&run[..], &[json.to_str().unwrap()]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&json).unwrap();
    let t: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    assert!(["trousers", "shorts", "skirt"].contains(&t["garment"].as_str().unwrap()), "{t}");
    let command = t["command"].as_str().unwrap();
    assert!(command.contains("--garments trousers,shorts,skirt"), "{command}");
    // Folded, the band lies in plain view: found and lifted.
    assert_eq!(t["outcome"], "success", "{t}");
    let _ = std::fs::remove_file(&json);
    let out = garmentflow(&["eval", "grasping", "--garments", "TS,kilt", "--scenes", "1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("no garment `kilt`"), "{err}");
}
