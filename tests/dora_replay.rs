//! Record and replay through the real dora CLI (`dora run`, dora-rs-cli 1.1 from PyPI, which
//! `.ci/run` installs): the replay camera's dataflow is recorded to MCAP, and a committed
//! recording replayed in place of the camera must give back exactly the recorded poses.

use std::path::{Path, PathBuf};
use std::process::Command;

use garmentflow_nodes::recording::{read_recording, Recorded};
use garmentflow_nodes::runtime::Payload;

fn repo() -> PathBuf {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// A dataflow for this test: the perception nodes of dataflow.replay.yml run from the test's
/// binary, `camera` as given, and a recorder of `recorded` (`<node>.<output>` inputs).
fn dataflow(dir: &Path, recording: &str, camera: &str, recorded: &[&str], output: &Path) -> PathBuf {
    let bin = env!("CARGO_BIN_EXE_garmentflow");
    let rec = repo().join("tests/recordings").join(recording);
    let profile = repo().join("config/regions/collar.yaml");
    let env = format!(
        "    env:\n      GARMENTFLOW_PROFILE: {}\n      GARMENTFLOW_CAMERA: {}\n",
        profile.display(),
        rec.join("camera.yaml").display()
    );
    let node = |id: &str, args: &str, inputs: &[(&str, &str)], outputs: &[&str]| {
        let mut s = format!("  - id: {id}\n    path: {bin}\n    args: {args}\n{env}");
        if !inputs.is_empty() {
            s += "    inputs:\n";
            for (k, v) in inputs {
                s += &format!("      {k}: {{source: {v}, queue_size: 100, queue_policy: backpressure}}\n");
            }
        }
        if !outputs.is_empty() {
            s += &format!("    outputs: [{}]\n", outputs.join(", "));
        }
        s
    };
    let mut yaml = String::from("nodes:\n");
    yaml += camera;
    yaml += &node("segmenter", "node segmenter", &[("image", "camera/image"), ("depth", "camera/depth")], &["mask"]);
    yaml += &node("clusterer", "node clusterer", &[("mask", "segmenter/mask")], &["region"]);
    yaml += &node("skeletoniser", "node skeletoniser", &[("region", "clusterer/region")], &["centre", "skeleton"]);
    yaml += &node(
        "surface-variation",
        "node surface-variation",
        &[("depth", "camera/depth"), ("region", "clusterer/region"), ("centre", "skeletoniser/centre")],
        &["grasp_region"],
    );
    yaml += &node("pose", "node pose", &[("grasp_region", "surface-variation/grasp_region")], &["grasp_pose"]);
    if !recorded.is_empty() {
        let inputs: Vec<(String, String)> = recorded.iter().map(|r| (r.to_string(), r.replacen('.', "/", 1))).collect();
        let inputs: Vec<(&str, &str)> = inputs.iter().map(|(a, b)| (a.as_str(), b.as_str())).collect();
        yaml += &node("record", &format!("node record --output {}", output.display()), &inputs, &[]);
    }
    let path = dir.join("dataflow.yml");
    std::fs::write(&path, yaml).unwrap();
    path
}

/// A `camera` node running `garmentflow node <args>` on a timer of `tick_ms`.
fn camera_node(args: &str, tick_ms: u32) -> String {
    format!(
        "  - id: camera\n    path: {}\n    args: node {args}\n    inputs:\n      tick: dora/timer/millis/{tick_ms}\n    outputs: [image, depth]\n",
        env!("CARGO_BIN_EXE_garmentflow")
    )
}

/// The replay camera playing recording folder `folder` (`extra`: e.g. `--loop`).
fn folder_camera(folder: &Path, tick_ms: u32, extra: &str) -> String {
    camera_node(
        &format!("camera --frames {} --camera {} {extra}", folder.display(), folder.join("camera.yaml").display()),
        tick_ms,
    )
}

/// One dataflow at a time: two at once on a 2-core machine make dora's data plane drop messages
/// under congestion (dora-rs/dora#3397).
static DORA: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn dora_run(dataflow: &Path) {
    let _one_at_a_time = DORA.lock().unwrap_or_else(|e| e.into_inner());
    let out = Command::new("dora")
        .args(["run", "--stop-after", "8s"])
        .arg(dataflow)
        .current_dir(dataflow.parent().unwrap())
        .output()
        .expect("the dora CLI (pip install dora-rs-cli==1.1.0; .ci/run installs it)");
    assert!(
        out.status.success(),
        "dora run failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn poses(messages: &[Recorded]) -> Vec<(String, Vec<f64>)> {
    messages
        .iter()
        .filter(|m| m.topic == "pose/grasp_pose")
        .map(|m| {
            let frame = match m.metadata.get("frame_id") {
                Some(dora_node_api::Parameter::String(s)) => s.clone(),
                other => panic!("frame_id: {other:?}"),
            };
            let Payload::F64(v) = &m.payload else { panic!("grasp_pose is Float64") };
            (frame, v.clone())
        })
        .collect()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gf-dora-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The committed recordings: a replay folder `tests/recordings/<name>/` and its MCAP recording
/// `tests/recordings/<name>.mcap`, with the number of frames.
const RECORDINGS: [(&str, usize); 2] = [("scenes", 3), ("tilted", 1)];

#[test]
fn committed_recordings_replayed_in_place_of_the_camera_reproduce_their_poses() {
    for (name, frames) in RECORDINGS {
        let dir = scratch(&format!("replay-{name}"));
        let recording = repo().join(format!("tests/recordings/{name}.mcap"));
        let recorded = poses(&read_recording(&recording).unwrap());
        assert_eq!(recorded.len(), frames, "{name}: poses in the committed recording");

        let out = dir.join("replayed.mcap");
        let replay =
            camera_node(&format!("replay --recording {} --source camera --speed 0.5", recording.display()), 100);
        dora_run(&dataflow(&dir, name, &replay, &["pose.grasp_pose"], &out));
        let replayed = poses(&read_recording(&out).unwrap());
        assert_eq!(replayed, recorded, "{name}: poses differ from the recording");
        std::fs::remove_dir_all(dir).ok();
    }
}

#[test]
fn recording_a_run_captures_camera_frames_and_poses() {
    for (name, frames) in RECORDINGS {
        let dir = scratch(&format!("record-{name}"));
        let out = dir.join("run.mcap");
        let folder = repo().join("tests/recordings").join(name);
        let camera = folder_camera(&folder, 100, "");
        dora_run(&dataflow(&dir, name, &camera, &["camera.image", "camera.depth", "pose.grasp_pose"], &out));
        let messages = read_recording(&out).unwrap();
        let count = |t: &str| messages.iter().filter(|m| m.topic == t).count();
        assert_eq!(
            (count("camera/depth"), count("camera/image"), count("pose/grasp_pose")),
            (frames, frames, frames),
            "{name}"
        );
        // Same recording, same poses: the committed recordings were made this way, and are remade
        // with GARMENTFLOW_BLESS=1 cargo test -p garmentflow --test dora_replay recording_a_run
        let committed = repo().join(format!("tests/recordings/{name}.mcap"));
        if std::env::var_os("GARMENTFLOW_BLESS").is_some() {
            std::fs::copy(&out, &committed).unwrap();
        }
        assert_eq!(poses(&messages), poses(&read_recording(&committed).unwrap()), "{name}");
        std::fs::remove_dir_all(dir).ok();
    }
}

/// The dataflows `record` wrote in `dir` that are still there.
fn written_dataflows(dir: &Path) -> Vec<String> {
    let names = std::fs::read_dir(dir).unwrap().filter_map(|e| e.ok()?.file_name().into_string().ok());
    names.filter(|n| n.ends_with(".record.yml")).collect()
}

#[test]
fn record_and_replay_commands_round_trip_a_dataflow() {
    let dir = scratch("commands");
    let folder = repo().join("tests/recordings/scenes");
    let camera = folder_camera(&folder, 200, "");
    let plain = dataflow(&dir, "scenes", &camera, &[], Path::new("unused"));
    let garmentflow = |args: &[&str]| {
        let _one_at_a_time = DORA.lock().unwrap_or_else(|e| e.into_inner());
        let out = Command::new(env!("CARGO_BIN_EXE_garmentflow")).args(args).current_dir(&dir).output().unwrap();
        assert!(out.status.success(), "garmentflow {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    };
    garmentflow(&["record", plain.to_str().unwrap(), "-o", "run.mcap", "--stop-after", "6s"]);
    let left = written_dataflows(&dir);
    assert!(left.is_empty(), "the written dataflow is removed when the run ends: {left:?}");
    let recorded = read_recording(&dir.join("run.mcap")).unwrap();
    assert_eq!(poses(&recorded).len(), 3);
    // Every declared output was recorded.
    for topic in [
        "camera/image",
        "camera/depth",
        "segmenter/mask",
        "clusterer/region",
        "skeletoniser/centre",
        "surface-variation/grasp_region",
    ] {
        assert_eq!(recorded.iter().filter(|m| m.topic == topic).count(), 3, "{topic}");
    }
    // Every output is stamped when it is sent, so the recording gives each hop's latency.
    for m in &recorded {
        let Some(dora_node_api::Parameter::Integer(sent)) = m.metadata.get(garmentflow_nodes::runtime::SENT_NS) else {
            panic!("{} has no sent_ns", m.topic)
        };
        assert!((*sent as u64) <= m.log_time && m.log_time - (*sent as u64) < 5_000_000_000, "{}", m.topic);
    }
    let latency =
        Command::new(env!("CARGO_BIN_EXE_garmentflow")).args(["latency", "run.mcap"]).current_dir(&dir).output();
    let text = String::from_utf8_lossy(&latency.as_ref().unwrap().stdout).into_owned();
    assert!(
        text.contains("hop to the recorder")
            && text.lines().any(|l| l.starts_with("camera/depth") && l.contains(" 3 ")),
        "{text}"
    );
    // Replay from the dataflow attached to the recording.
    garmentflow(&["replay", "run.mcap", "--replace", "camera", "-o", "replayed.mcap", "--stop-after", "6s"]);
    let replayed = read_recording(&dir.join("replayed.mcap")).unwrap();
    assert_eq!(poses(&replayed), poses(&recorded));
    assert!(
        replayed.iter().all(|m| !m.topic.starts_with("camera/")),
        "the replayed node's outputs are not re-recorded"
    );
    // The replay as a regression test: unchanged, every replayed output agrees with the recording…
    let check = |extra: &[&str]| {
        let _one_at_a_time = DORA.lock().unwrap_or_else(|e| e.into_inner());
        let out = Command::new(env!("CARGO_BIN_EXE_garmentflow"))
            .args(["replay", "run.mcap", "--replace", "camera", "--check", "--speed", "0.5", "--stop-after", "6s"])
            .args(extra)
            .current_dir(&dir)
            .output()
            .unwrap();
        (out.status.code(), String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr))
    };
    let (code, text) = check(&[]);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("pose/grasp_pose: 3 frames agree") && text.contains("the recordings agree on"), "{text}");
    assert!(dir.join("out/run.replay.mcap").exists(), "the checked replay is kept under out/");
    // …and one changed parameter (the pre-grasp 6 cm back instead of 5) fails, naming the topic and frame.
    let collar = repo().join("config/regions/collar.yaml");
    let profile = std::fs::read_to_string(&collar).unwrap().replace("pre_grasp_offset: 0.05", "pre_grasp_offset: 0.06");
    std::fs::write(dir.join("changed.yaml"), profile).unwrap();
    let changed = std::fs::read_to_string(&plain)
        .unwrap()
        .replace(&collar.display().to_string(), &dir.join("changed.yaml").display().to_string());
    std::fs::write(dir.join("changed.yml"), changed).unwrap();
    // (the check's own recording, out/run.replay.mcap, is replaced by the next check)
    let (code, text) = check(&["--dataflow", "changed.yml"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("pose/grasp_pose: 3 of 3 frames differ") && text.contains("first at frame 0"), "{text}");
    assert!(
        text.contains("surface-variation/grasp_region: 3 frames agree"),
        "the stages before the pose agree: {text}"
    );
    // A mistyped topic compares nothing: the check cannot run (2), it does not pass.
    let (code, text) = check(&["--topic", "pose/grasp_poses"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("pose/grasp_poses"), "{text}");
    // `record --loop` plays the 3-frame folder round and round: more poses than frames.
    garmentflow(&[
        "record",
        plain.to_str().unwrap(),
        "--loop",
        "-o",
        "looped.mcap",
        "--topic",
        "pose/grasp_pose",
        "--stop-after",
        "4s",
    ]);
    let looped = poses(&read_recording(&dir.join("looped.mcap")).unwrap());
    assert!(looped.len() > 3, "a looping camera gave only {} poses in 4 s", looped.len());
    // A replay check that cannot start exits 2 and names the file, before any dataflow runs.
    let refused = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_garmentflow")).args(args).current_dir(&dir).output().unwrap();
        (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
    };
    let (code, text) = refused(&["replay", "run.mcap", "--replace", "nothing", "--check"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("run.mcap's attached dataflow has no node `nothing`"), "{text}");
    // Recording over a recording is refused before anything runs, and the first stays whole.
    let before = std::fs::read(dir.join("run.mcap")).unwrap();
    let (code, text) = refused(&["record", plain.to_str().unwrap(), "-o", "run.mcap", "--stop-after", "6s"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("run.mcap: already exists: pass --force to replace"), "{text}");
    assert_eq!(std::fs::read(dir.join("run.mcap")).unwrap(), before, "the first recording was touched");
    // So is a replay's named recording, and a replay onto the recording it plays even with --force.
    let (code, text) = refused(&["replay", "run.mcap", "--replace", "camera", "-o", "replayed.mcap"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("replayed.mcap: already exists: pass --force"), "{text}");
    let (code, text) = refused(&["replay", "run.mcap", "--replace", "camera", "-o", "run.mcap", "--force"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("would record over the recording it plays"), "{text}");
    assert_eq!(std::fs::read(dir.join("run.mcap")).unwrap(), before);
    // So does a check that could only be refused after the run (a tolerance for a topic the
    // recording holds but a replay of the camera does not compare: the camera's own output):
    // refused before dora starts, so nothing is recorded.
    let (code, text) = refused(&[
        "replay",
        "run.mcap",
        "--replace",
        "camera",
        "--check",
        "--tolerance-of",
        "camera/depth=0.1",
        "-o",
        "out/never.mcap",
    ]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("--tolerance-of camera/depth: not a compared topic"), "{text}");
    assert!(!dir.join("out/never.mcap").exists(), "the dataflow ran before the check was refused");
    // Ctrl-C, as a terminal sends it (SIGINT to the whole process group): dora stops the nodes,
    // the recorder closes its file, and `record` removes the dataflow it wrote.
    {
        use std::os::unix::process::CommandExt;
        let _one_at_a_time = DORA.lock().unwrap_or_else(|e| e.into_inner());
        let mut child = Command::new(env!("CARGO_BIN_EXE_garmentflow"))
            .args([
                "record",
                plain.to_str().unwrap(),
                "--loop",
                "-o",
                "out/interrupted.mcap",
                "--topic",
                "pose/grasp_pose",
            ])
            .current_dir(&dir)
            .process_group(0)
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_secs(5));
        let group = -(child.id() as i32);
        // SAFETY: sends a signal to the process group the child leads; nothing else is touched.
        assert_eq!(unsafe { libc::kill(group, libc::SIGINT) }, 0, "SIGINT to the process group");
        let ended = (0..300).any(|_| {
            std::thread::sleep(std::time::Duration::from_millis(100));
            child.try_wait().unwrap().is_some()
        });
        if !ended {
            // SAFETY: as above; the run is over either way.
            unsafe { libc::kill(group, libc::SIGKILL) };
        }
        assert!(ended, "record was still running 30 s after Ctrl-C");
    }
    let interrupted = poses(&read_recording(&dir.join("out/interrupted.mcap")).unwrap());
    assert!(!interrupted.is_empty(), "the recording of an interrupted run is complete and readable");
    let left = written_dataflows(&dir);
    assert!(left.is_empty(), "an interrupted record removes its dataflow too: {left:?}");
    std::fs::remove_dir_all(dir).ok();
}

/// The lifecycle a user drives on a cell: `dora up`, `dora start --detach`, `dora list`,
/// `dora stop`, `dora destroy` (coordinator and daemon on loopback).
#[test]
fn dataflow_runs_under_a_coordinator_and_stops_on_request() {
    let dir = scratch("lifecycle");
    let folder = repo().join("tests/recordings/scenes");
    let camera = folder_camera(&folder, 200, "--loop");
    let out = dir.join("run.mcap");
    let df = dataflow(&dir, "scenes", &camera, &["pose.grasp_pose"], &out);
    let _one_at_a_time = DORA.lock().unwrap_or_else(|e| e.into_inner());
    let dora = |args: &[&str]| {
        let o = Command::new("dora").args(args).current_dir(&dir).output().unwrap();
        (o.status.success(), format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr)))
    };
    let (ok, log) = dora(&["up"]);
    assert!(ok, "dora up: {log}");
    let (started, log) = dora(&["start", df.to_str().unwrap(), "--name", "gf-lifecycle", "--detach"]);
    // Let it run: a looping replay at 5 Hz gives a pose every 200 ms.
    std::thread::sleep(std::time::Duration::from_secs(5));
    let (_, listed) = dora(&["list"]);
    let (stopped, stop_log) = dora(&["stop", "--name", "gf-lifecycle"]);
    std::thread::sleep(std::time::Duration::from_secs(2));
    let (destroyed, destroy_log) = dora(&["destroy"]);
    // The coordinator is gone once `dora list` can no longer reach it.
    let gone = (0..50).any(|_| {
        let (_, listed) = dora(&["list"]);
        let unreachable = listed.contains("cannot connect to coordinator");
        if !unreachable {
            std::thread::sleep(std::time::Duration::from_millis(200));
        }
        unreachable
    });
    assert!(started, "dora start: {log}");
    assert!(listed.contains("gf-lifecycle"), "dora list: {listed}");
    assert!(stopped, "dora stop: {stop_log}");
    // dora 1.1's CLI can lose the coordinator's reply to `destroy` as the coordinator exits
    // ("failed to send control request … WS connection closed" after "Destroying coordinator",
    // seen once in CI): the destroy did happen, which is what `gone` checks.
    let lost_reply = destroy_log.contains("Destroying coordinator") && destroy_log.contains("WS connection closed");
    assert!(destroyed || lost_reply, "dora destroy: {destroy_log}");
    assert!(gone, "the coordinator still answers after dora destroy: {destroy_log}");
    // The recorder finished its file on stop, with poses of a looping camera (more than one round).
    let recorded = poses(&read_recording(&out).unwrap());
    assert!(recorded.len() > 3, "only {} poses in 5 s", recorded.len());
    std::fs::remove_dir_all(dir).ok();
}

/// A node that crashes is restarted by dora's `restart_policy`, and the dataflow keeps going.
#[test]
fn a_crashed_node_is_restarted_and_the_dataflow_keeps_going() {
    let dir = scratch("restart");
    let bin = env!("CARGO_BIN_EXE_garmentflow");
    let folder = repo().join("tests/recordings/scenes");
    let out = dir.join("run.mcap");
    // The segmenter fails on its first start (exit 3), then runs normally.
    let yaml = format!(
        "nodes:\n{camera}  - id: segmenter\n    path: /bin/sh\n    args: -c \"if [ ! -e crashed-once ]; then touch crashed-once; exit 3; fi; exec {bin} node segmenter\"\n    restart_policy: on-failure\n    max_restarts: 2\n    env:\n      GARMENTFLOW_PROFILE: {profile}\n    inputs:\n      image: camera/image\n      depth: camera/depth\n    outputs: [mask]\n  - id: record\n    path: {bin}\n    args: node record --output {out}\n    inputs:\n      segmenter.mask: segmenter/mask\n",
        camera = folder_camera(&folder, 200, "--loop"),
        profile = repo().join("config/regions/collar.yaml").display(),
        out = out.display(),
    );
    let df = dir.join("dataflow.yml");
    std::fs::write(&df, yaml).unwrap();
    dora_run(&df);
    assert!(dir.join("crashed-once").exists(), "the segmenter did not run its first, failing start");
    let masks = read_recording(&out).unwrap().iter().filter(|m| m.topic == "segmenter/mask").count();
    assert!(masks > 3, "only {masks} masks after the restart");
    std::fs::remove_dir_all(dir).ok();
}
