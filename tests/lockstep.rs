//! The simulated cell's dataflow run in lockstep (`garmentflow sim run`, `garmentflow eval
//! hanging`): the nodes of `dataflow.sim.yml` in one process on the simulated clock — the same
//! stages dora runs, so the same perception, tree and physics — message for message the same
//! every run.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
        .join("../..")
        .canonicalize()
        .unwrap()
}

fn garmentflow_in(dir: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_garmentflow"));
    c.args(args).current_dir(dir).env_remove("GARMENTFLOW_SIM_TRACE");
    c
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gf-lockstep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn text(out: &Output) -> (String, String) {
    (String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn the_simulated_cell_runs_the_same_every_time() {
    // Two runs, the second started elsewhere (the dataflow's paths are its folder's), and with a
    // variable in this process's environment that the dataflow's own env must win over.
    let elsewhere = temp("elsewhere");
    let flow = repo().join("dataflow.sim.yml");
    // HSV on the painted collar: its perception is the same on every machine to the pixel.
    let hsv = repo().join("config/regions/collar.yaml");
    let args = [
        "sim",
        "run",
        "--dataflow",
        flow.to_str().unwrap(),
        "--profile",
        hsv.to_str().unwrap(),
        "--without",
        "viz",
        "--seconds",
        "10",
    ];
    let first = garmentflow_in(&repo(), &args).output().unwrap();
    let second = garmentflow_in(&elsewhere, &args).env("GARMENTFLOW_GARMENT", "D2").output().unwrap();
    let (out, err) = text(&first);
    assert!(first.status.success(), "{err}");
    assert_eq!(text(&first), text(&second), "two lockstep runs differ");
    // The folded shirt's collar is grasped and lifted 0.4 m on the first try, by the tree's own
    // steps, before the 10 s are up.
    let order = ["[PreGrasp] attempt 1", "[Insert] attempt 1", "[Grasp] attempt 1", "[Lift] attempt 1"];
    let at: Vec<usize> = order.iter().map(|s| err.find(s).unwrap_or_else(|| panic!("no `{s}` in\n{err}"))).collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "{err}");
    assert!(err.contains("lifted: grasp succeeded"), "{err}");
    assert!(out.starts_with("grasped, not on the peg at the end (tree halted after attempt 1 at 10.0 s)"), "{out}");
    let _ = std::fs::remove_dir_all(&elsewhere);
}

#[test]
fn a_hanging_trial_reports_the_whole_task() {
    let json = temp("hanging").join("trials.jsonl");
    let args = ["eval", "hanging", "--garments", "TS", "--configs", "fd", "--seconds", "40", "--settle", "5"];
    let args = [&args[..], &["--profile", "config/regions/collar.yaml"]].concat();
    let out = garmentflow_in(&repo(), &args).args(["--results", json.to_str().unwrap()]).output().unwrap();
    let (stdout, err) = text(&out);
    assert!(out.status.success(), "{err}");
    assert!(stdout.contains("| initial config. | TS | overall |\n|---|---|---|\n| fd |"), "{stdout}");
    let text = std::fs::read_to_string(&json).unwrap();
    let doc: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    let trial = &doc;
    assert_eq!((&trial["garment"], &trial["configuration"], &trial["seed"]), (&"TS".into(), &"fd".into(), &1.into()));
    // The tree ran to its end on its first attempt; the physics saw the collar lifted.
    let run = &trial["run"];
    assert_eq!(
        (&run["phase"], &run["attempt"], &run["grasped"]),
        (&"succeeded".into(), &1.into(), &true.into()),
        "{doc}"
    );
    let ended = run["ended_at"].as_f64().unwrap();
    assert!((run["sim_time"].as_f64().unwrap() - (ended + 5.0)).abs() < 0.06, "settles 5 s after the end: {doc}");
    // Carried over the rod, released beyond it, the arm gone home: the shirt still hangs there
    // 5 s later, by the physics' account, and the table counts it.
    assert_eq!(trial["outcome"], "success", "{doc}");
    assert!(stdout.contains("| fd | 1/1 | 100 % (1/1) [21–100] |"), "{stdout}");
    // The tree's verdict rests on the hang check, and agrees with the physics'.
    assert!(stdout.contains("equals the physics' (on the peg or not) in 1/1 runs"), "{stdout}");
    let _ = std::fs::remove_dir_all(json.parent().unwrap());
}

#[test]
fn bad_dataflows_and_choices_are_refused_with_the_file_and_the_reason() {
    let dir = temp("bad");
    let run = |flow: &Path, extra: &[&str]| {
        let mut args = vec!["sim", "run", "--dataflow", flow.to_str().unwrap(), "--seconds", "1"];
        args.extend_from_slice(extra);
        let out = garmentflow_in(&repo(), &args).output().unwrap();
        assert!(!out.status.success(), "{:?}", text(&out));
        text(&out).1
    };
    let malformed = dir.join("malformed.yml");
    std::fs::write(&malformed, "nodes:\n  - id: sim\n    inputs: [unclosed\n").unwrap();
    let err = run(&malformed, &[]);
    assert!(err.contains("malformed.yml:"), "{err}");

    let dangling = dir.join("dangling.yml");
    let sim = std::fs::read_to_string(repo().join("dataflow.sim.yml")).unwrap();
    std::fs::write(&dangling, sim.replace("source: pose/grasp_pose", "source: posture/grasp_pose")).unwrap();
    let err = run(&dangling, &[]);
    assert!(err.contains("dangling.yml") && err.contains("no node sends `posture/grasp_pose`"), "{err}");

    // The cell's hardware dataflow has no simulated cell to run.
    let err = run(&repo().join("dataflow.yml"), &[]);
    assert!(err.contains("dataflow.yml: no `node sim` node"), "{err}");

    let err = run(&repo().join("dataflow.sim.yml"), &["--without", "camera"]);
    assert!(err.contains("no node `camera` to leave out"), "{err}");

    // A node whose settings are wrong is named with the reason.
    let wrong = dir.join("wrong.yml");
    let absolute = sim.replace(" config/", &format!(" {}/config/", repo().display()));
    std::fs::write(&wrong, absolute.replace("GARMENTFLOW_SCENARIO: fd", "GARMENTFLOW_SCENARIO: cr9")).unwrap();
    let err = run(&wrong, &["--without", "viz"]);
    assert!(err.contains("wrong.yml: node `sim`") && err.contains("cr9"), "{err}");

    // A region profile that is not there, and one for a dataflow whose nodes read none.
    let err = run(&repo().join("dataflow.sim.yml"), &["--profile", "config/regions/nowhere.yaml"]);
    assert!(err.contains("config/regions/nowhere.yaml: no such region profile"), "{err}");
    let unprofiled = dir.join("unprofiled.yml");
    std::fs::write(&unprofiled, absolute.replace("GARMENTFLOW_PROFILE:", "GARMENTFLOW_UNUSED:")).unwrap();
    let err = run(&unprofiled, &["--profile", "config/regions/collar.yaml"]);
    assert!(err.contains("unprofiled.yml: no node reads a region profile"), "{err}");

    // Regions to choose between must be segmented from the same image.
    let err = run(
        &repo().join("dataflow.sim.yml"),
        &["--profile", "config/regions/collar.yaml,config/regions/collar-learned.yaml"],
    );
    assert!(
        err.contains("node `segmenter`")
            && err.contains("collar.yaml: segments the RGB image and")
            && err.contains("collar-learned.yaml the depth image"),
        "{err}"
    );

    let out = garmentflow_in(&repo(), &["eval", "hanging", "--garments", "XX"]).output().unwrap();
    assert!(!out.status.success() && text(&out).1.contains("no garment `XX` in the catalogue"), "{:?}", text(&out));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_cell_perceives_with_the_learned_segmenter_and_the_tree_reports_the_fall_it_sees() {
    // The dataflow's own profile: the shipped U-Net, whose segmenter node sees only the depth
    // image. On this seed the tree takes the folded shirt by its collar and hangs it; the shirt
    // slides off the rod after the release. The hang check sees the rod empty, the tree takes
    // the shirt from the table again and hangs it, it slides off again, and the tree ends
    // `failed` naming the fall — never `succeeded` with the shirt off the peg.
    // Needs ORT_DYLIB_PATH (`./run test`).
    let args = ["sim", "run", "--without", "viz", "--seconds", "90", "--seed", "2"];
    let out = garmentflow_in(&repo(), &args).output().unwrap();
    let (stdout, err) = text(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("lifted: grasp succeeded"), "the collar was never lifted\n{err}");
    assert!(err.contains("a garment hangs on the peg"), "the shirt was never on the peg\n{err}");
    assert!(err.contains("last failure: HangCheck: fell off the peg"), "the hang check missed the fall\n{err}");
    assert!(
        stdout.starts_with("grasped, not on the peg at the end (tree failed after attempt 2")
            && stdout.contains("last failure HangCheck: fell off the peg"),
        "{stdout}"
    );
}

#[test]
fn the_predicted_point_baselines_run_in_the_dataflow() {
    // dataflow.sim.yml with the segmenter → … → pose chain replaced by the one `predicted-point`
    // node under the id `pose`: the executive takes its grasp poses as it takes the pose node's.
    let dir = temp("predicted-point");
    let sim = std::fs::read_to_string(repo().join("dataflow.sim.yml")).unwrap();
    let absolute = sim.replace(" config/", &format!(" {}/config/", repo().display()));
    let doc: serde_yaml::Value = serde_yaml::from_str(&absolute).unwrap();
    let chain = ["segmenter", "clusterer", "skeletoniser", "surface-variation", "pose", "viz"];
    let mut nodes: Vec<serde_yaml::Value> = doc["nodes"]
        .as_sequence()
        .unwrap()
        .iter()
        .filter(|n| !chain.contains(&n["id"].as_str().unwrap()))
        .cloned()
        .collect();
    let model = repo().join("models/collar-point-mobilenetv2-240x320.onnx");
    for baseline in ["predicted-point", "predicted-point-o"] {
        let node = format!(
            "id: pose\npath: {bin}\nargs: node predicted-point --baseline {baseline}\nenv:\n  \
             GARMENTFLOW_PROFILE: {root}/config/regions/collar-learned.yaml\n  GARMENTFLOW_CAMERA: {root}/config/camera.yaml\n  \
             GARMENTFLOW_POINT_MODEL: {model}\ninputs:\n  depth: sim/depth\noutputs: [grasp_pose]\n",
            bin = env!("CARGO_BIN_EXE_garmentflow"),
            root = repo().display(),
            model = model.display()
        );
        nodes.retain(|n| n["id"].as_str() != Some("pose"));
        nodes.push(serde_yaml::from_str(&node).unwrap());
        let mut out = serde_yaml::Mapping::new();
        out.insert("nodes".into(), serde_yaml::Value::Sequence(nodes.clone()));
        let flow = dir.join(format!("{baseline}.yml"));
        std::fs::write(&flow, serde_yaml::to_string(&out).unwrap()).unwrap();
        let args = ["sim", "run", "--dataflow", flow.to_str().unwrap(), "--seconds", "2"];
        let run = garmentflow_in(&repo(), &args).output().unwrap();
        let (stdout, err) = text(&run);
        assert!(run.status.success(), "{baseline}: {err}");
        // The tree took a predicted point as its grasp and moved to it.
        assert!(err.contains("[PreGrasp] attempt 1"), "{baseline}: the tree never moved to a grasp\n{err}");
        assert!(stdout.contains("tree halted after attempt"), "{baseline}: {stdout}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn trousers_are_grasped_by_the_waistband_and_hung_by_it_and_the_waistband_is_not_on_shirts() {
    // The waistband's profile (HSV on the green-painted band) with the same tree and operators.
    let args = ["sim", "run", "--without", "viz", "--garment", "trousers", "--scenario", "cr1", "--seed", "1"];
    let out = garmentflow_in(&repo(), &args).args(["--profile", "config/regions/waistband.yaml"]).output().unwrap();
    let (stdout, err) = text(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("on the region, lifted: grasp succeeded (trousers)"), "the waistband was never lifted\n{err}");
    assert!(err.contains("a garment hangs on the peg (trousers)"), "{err}");
    // By the physics' account, and the tree says so too (its hang check saw them on the rod).
    assert!(stdout.starts_with("hangs on the peg (tree succeeded after attempt 1"), "{stdout}");

    // On a folded shirt the waistband's segmenter finds nothing, frame after frame.
    let args = ["sim", "run", "--without", "viz", "--garment", "TS", "--seconds", "20"];
    let out = garmentflow_in(&repo(), &args).args(["--profile", "config/regions/waistband.yaml"]).output().unwrap();
    let (stdout, err) = text(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("Perceive: no region visible in 10 frames") && err.contains("empty mask"), "{err}");
    assert!(stdout.starts_with("never grasped (tree failed after attempt 3"), "{stdout}");
}

#[test]
fn a_mixed_pile_is_cleared_region_by_region_in_successive_tasks() {
    // A shirt and a pair of trousers dropped together; the segmenter looks for collars and
    // waistbands in every frame and sends the region it finds most of, each frame naming its
    // profile so that the clusterer, surface variation and pose use that region's parameters.
    // Two tasks in a row: after the first hangs a garment, the operator takes it off the peg and
    // the tree starts again on what is left.
    let profiles = "config/regions/collar.yaml,config/regions/waistband.yaml";
    let args = ["sim", "run", "--without", "viz", "--garment", "TS,trousers", "--scenario", "cr2", "--seed", "3"];
    let out = garmentflow_in(&repo(), &args).args(["--profile", profiles, "--tasks", "2"]).output().unwrap();
    let (stdout, err) = text(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("scene cr2 (seed 3) with TS, trousers"), "{err}");
    assert!(err.contains("segmenter: frame sim000000: region collar (collar 2167 px, waistband 1193 px)"), "{err}");
    // The first task hangs the shirt by its collar; it is taken off the peg.
    let (first, second) = err.split_once("executive: a new task").expect("a second task");
    assert!(first.contains("lifted: grasp succeeded (TS)") && first.contains("hangs on the peg (TS)"), "{first}");
    assert!(first.contains("the operator takes TS off the peg"), "{first}");
    // The second finds only the trousers' waistband, takes it and hangs the trousers.
    assert!(second.contains("region waistband (collar"), "the waistband was never chosen\n{second}");
    assert!(second.contains("on the region, lifted: grasp succeeded (trousers)"), "{second}");
    assert!(second.contains("a garment hangs on the peg (trousers)"), "{second}");
    let lines: Vec<&str> = stdout.lines().collect();
    assert!(lines[0].starts_with("task 1: hangs on the peg (tree succeeded"), "{stdout}");
    assert!(lines[1].starts_with("task 2: hangs on the peg (tree succeeded"), "{stdout}");
}

#[test]
fn trousers_are_hung_by_the_waistband_that_the_shipped_model_finds_in_depth() {
    // config/regions/waistband-learned.yaml: the waistband U-Net (models/README.md) sees the depth
    // image only. Needs ORT_DYLIB_PATH (`./run test`).
    let args = ["sim", "run", "--without", "viz", "--garment", "trousers", "--scenario", "cr1", "--seed", "1"];
    let profile = ["--profile", "config/regions/waistband-learned.yaml"];
    let out = garmentflow_in(&repo(), &args).args(profile).output().unwrap();
    let (stdout, err) = text(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("on the region, lifted: grasp succeeded (trousers)"), "{err}");
    assert!(stdout.starts_with("hangs on the peg (tree succeeded after attempt 1"), "{stdout}");
}
