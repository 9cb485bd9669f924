//! The node code driven in-process (no daemon) over the replay recording: every stage's real
//! `on_input`, messages passed as the Arrow arrays dora would deliver. The dataflow's poses must
//! equal the one-shot pipeline's (`GraspEstimate`, what `garmentflow grasp` prints) bit for bit.

use std::path::{Path, PathBuf};

use dora_node_api::{DoraArray, IntoArrow, MetadataParameters, Parameter};
use garmentflow_nodes::registry;
use garmentflow_nodes::runtime::{Outbox, RegionFollower, Stage, REGION_PROFILE};
use garmentflow_perception::{GraspEstimate, GraspParams, Strategy};

fn repo() -> PathBuf {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into())).join("../..")
}

type Message = (String, MetadataParameters, DoraArray);

/// Feeds messages to a stage, returning what it sent (output id, metadata, data).
fn feed(stage: &mut dyn Stage, inputs: Vec<(&str, MetadataParameters, DoraArray)>) -> Vec<Message> {
    let mut out = Outbox::default();
    let mut sent = Vec::new();
    // As the runtime does: the stage takes the region each frame names before handling it.
    let mut region = RegionFollower::default();
    for (id, meta, data) in inputs {
        region.follow(stage, &meta).unwrap();
        stage.on_input(id, &meta, &data, &mut out).unwrap();
        sent.extend(out.drain().map(|(o, m, p)| (o, m, p.into_arrow())));
    }
    sent
}

fn path_arg(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

fn take<'a>(messages: &'a [Message], output: &str) -> Vec<&'a Message> {
    messages.iter().filter(|m| m.0 == output).collect()
}

fn run_chain(profile: &Path) -> Vec<Message> {
    let rec = repo().join("tests/recordings/scenes");
    let (profile, camera, frames) = (path_arg(profile), path_arg(&rec.join("camera.yaml")), path_arg(&rec));
    let stage = |name: &str| {
        let args: Vec<&str> = match name {
            "camera" => vec!["--frames", &frames, "--camera", &camera],
            "segmenter" | "clusterer" => vec!["--profile", &profile],
            "skeletoniser" => vec![],
            _ => vec!["--profile", &profile, "--camera", &camera],
        };
        registry::stage(name, &args).unwrap()
    };
    let (mut camera, mut segmenter, mut clusterer) = (stage("camera"), stage("segmenter"), stage("clusterer"));
    let (mut skeletoniser, mut sv, mut pose) = (stage("skeletoniser"), stage("surface-variation"), stage("pose"));

    let ticks = (0..5).map(|_| ("tick", MetadataParameters::new(), Vec::<u8>::new().into_arrow())).collect();
    let frames = feed(camera.as_mut(), ticks);
    assert!(camera.finished(), "a once-replay is finished after its frames");
    let as_inputs = |ms: Vec<&Message>, id: &'static str| -> Vec<(&'static str, MetadataParameters, DoraArray)> {
        ms.into_iter().map(|(_, m, d)| (id, m.clone(), d.clone())).collect()
    };
    let mut seg_in = as_inputs(take(&frames, "image"), "image");
    seg_in.extend(as_inputs(take(&frames, "depth"), "depth"));
    let masks = feed(segmenter.as_mut(), seg_in);
    let regions = feed(clusterer.as_mut(), as_inputs(take(&masks, "mask"), "mask"));
    let centres = feed(skeletoniser.as_mut(), as_inputs(take(&regions, "region"), "region"));
    // Interleave per frame as a daemon might: region, then depth, then centre.
    let mut sv_in = Vec::new();
    for ((r, d), c) in take(&regions, "region").into_iter().zip(take(&frames, "depth")).zip(take(&centres, "centre")) {
        sv_in.push(("region", r.1.clone(), r.2.clone()));
        sv_in.push(("depth", d.1.clone(), d.2.clone()));
        sv_in.push(("centre", c.1.clone(), c.2.clone()));
    }
    let regions3d = feed(sv.as_mut(), sv_in);
    feed(pose.as_mut(), as_inputs(take(&regions3d, "grasp_region"), "grasp_region"))
}

#[test]
fn dataflow_nodes_reproduce_the_pipeline_on_every_recorded_frame() {
    let poses = run_chain(&repo().join("config/regions/collar.yaml"));
    let names = ["sample", "scene-holes", "scene-two-collars"];
    assert_eq!(poses.len(), names.len());
    let rec = repo().join("tests/recordings/scenes");
    let camera = garmentflow_types::CameraModel::from_yaml_file(&rec.join("camera.yaml")).unwrap();
    for ((output, meta, data), name) in poses.iter().zip(names) {
        assert_eq!(output, "grasp_pose");
        assert_eq!(meta.get("frame_id"), Some(&Parameter::String(name.into())));
        let got: &[f64] = data.try_into().unwrap();
        let scene = repo().join("tests/data").join(name);
        let depth = garmentflow_camera::read_depth_png(&scene.join("depth.png")).unwrap();
        let mask = garmentflow_segmenter::read_mask_png(&scene.join("mask.png")).unwrap();
        let e = GraspEstimate::compute(&depth, &mask, &camera, Strategy::Ours, &GraspParams::default()).unwrap();
        let t = e.pose.grasp.translation;
        let q = e.pose.rotation_xyzw();
        assert_eq!(got, &[t.x, t.y, t.z, q[0], q[1], q[2], q[3]], "{name}");
        let pre = e.pose.pre_grasp.translation;
        match meta.get("pre_grasp") {
            Some(Parameter::ListFloat(p)) => assert_eq!(&p[..3], &[pre.x, pre.y, pre.z]),
            other => panic!("pre_grasp metadata: {other:?}"),
        }
    }
}

#[test]
fn a_region_the_profile_does_not_see_is_reported_as_no_grasp() {
    // The waistband profile looks for a green tag: the blue collars are not found.
    let poses = run_chain(&repo().join("config/regions/waistband.yaml"));
    assert_eq!(poses.len(), 3);
    for (_, meta, data) in &poses {
        assert_eq!(meta.get("no_grasp"), Some(&Parameter::String("empty mask".into())));
        assert_eq!(data.len(), 0);
    }
}

#[test]
fn with_several_profiles_each_frame_takes_the_region_found_and_every_stage_follows_it() {
    // Waistband first: the stages start on its parameters (80 candidates), the segmenter finds
    // only blue collars, and every frame names the collar's profile from the mask on — so the
    // poses are the collar profile's alone, bit for bit, and say whose they are.
    let (collar, waistband) = (repo().join("config/regions/collar.yaml"), repo().join("config/regions/waistband.yaml"));
    let alone = run_chain(&collar);
    let both = run_chain(Path::new(&format!("{},{}", waistband.display(), collar.display())));
    assert_eq!(both.len(), alone.len());
    for ((_, m, d), (_, m_alone, d_alone)) in both.iter().zip(&alone) {
        assert_eq!(m.get(REGION_PROFILE), Some(&Parameter::String(collar.display().to_string())));
        assert_eq!(m.get("no_grasp"), None);
        let (got, want): (&[f64], &[f64]) = (d.try_into().unwrap(), d_alone.try_into().unwrap());
        assert_eq!((got, m.get("pre_grasp")), (want, m_alone.get("pre_grasp")));
    }
}

#[test]
fn a_corrupted_or_wrong_size_frame_is_refused_by_name_and_the_next_good_one_is_used() {
    // What a camera that garbles frames sends: the recorded frames cut short, stretched, or
    // claiming another size. Each is an error naming the problem (the runtime logs it and goes
    // on) with nothing sent on, so no stage downstream works on half a frame; the next whole
    // frame is segmented as usual.
    let rec = repo().join("tests/recordings/scenes");
    let (camera, frames) = (path_arg(&rec.join("camera.yaml")), path_arg(&rec));
    let profile = path_arg(&repo().join("config/regions/collar.yaml"));
    let mut camera = registry::stage("camera", &["--frames", &frames, "--camera", &camera]).unwrap();
    let mut segmenter = registry::stage("segmenter", &["--profile", &profile]).unwrap();
    let mut clusterer = registry::stage("clusterer", &["--profile", &profile]).unwrap();
    let sent = feed(camera.as_mut(), vec![("tick", MetadataParameters::new(), Vec::<u8>::new().into_arrow())]);
    let (_, meta, image) = take(&sent, "image")[0].clone();
    let bytes: &[u8] = (&image).try_into().unwrap();
    let mut wrong_size = meta.clone();
    wrong_size.insert("width".into(), Parameter::Integer(320));
    let corrupted = [
        ("cut short", meta.clone(), bytes[..bytes.len() / 2].to_vec().into_arrow(), "not 3 × 640 × 480"),
        ("stretched", meta.clone(), [bytes, &bytes[..3 * 640]].concat().into_arrow(), "not 3 × 640 × 480"),
        ("another size", wrong_size, image.clone(), "not 3 × 320 × 480"),
        ("not bytes", meta.clone(), vec![0.5f64; 10].into_arrow(), "UInt8"),
    ];
    for (what, m, data, says) in corrupted {
        let mut out = Outbox::default();
        let e = segmenter.on_input("image", &m, &data, &mut out).expect_err(what);
        assert!(format!("{e:#}").contains(says), "{what}: {e:#}");
        assert_eq!(out.drain().count(), 0, "{what}: something was sent on");
    }
    // A mask of the wrong size is refused by the clusterer the same way.
    let mut out = Outbox::default();
    let mut mask_meta = meta.clone();
    mask_meta.insert("encoding".into(), Parameter::String("mono8".into()));
    let e = clusterer.on_input("mask", &mask_meta, &vec![1u8; 100].into_arrow(), &mut out).expect_err("short mask");
    assert!(format!("{e:#}").contains("100"), "{e:#}");
    assert_eq!(out.drain().count(), 0);
    let masks = feed(segmenter.as_mut(), vec![("image", meta, image)]);
    assert_eq!(take(&masks, "mask").len(), 1, "the next whole frame is segmented");
}

#[test]
fn the_visual_log_and_a_recording_are_not_written_over_unless_the_node_is_told_to() {
    let dir = std::env::temp_dir().join(format!("gf-chain-force-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (log, recording) = (dir.join("cell.rrd"), dir.join("run.mcap"));
    std::fs::write(&log, b"an earlier run's log").unwrap();
    std::fs::write(&recording, b"an earlier run's recording").unwrap();
    let camera = path_arg(&repo().join("config/camera.yaml"));
    let robot = path_arg(&repo().join("config/robot.yaml"));
    let (log_arg, recording_arg) = (path_arg(&log), path_arg(&recording));
    let viz = |extra: &[&str]| {
        let args = [&["--viz", &log_arg, "--camera", &camera, "--robot", &robot][..], extra].concat();
        registry::stage("viz", &args).map(|_| ())
    };
    let e = viz(&[]).expect_err("an existing log");
    assert!(format!("{e:#}").contains("cell.rrd: already exists: set GARMENTFLOW_VIZ_FORCE"), "{e:#}");
    assert!(viz(&["--viz-force=false"]).is_err());
    assert_eq!(std::fs::read(&log).unwrap(), b"an earlier run's log");
    viz(&["--viz-force"]).expect("told to replace it");
    let record = |extra: &[&str]| {
        let args = [&["--output", &recording_arg][..], extra].concat();
        registry::stage("record", &args).map(|_| ())
    };
    let e = record(&[]).expect_err("an existing recording");
    assert!(format!("{e:#}").contains("run.mcap: already exists: pass --force"), "{e:#}");
    assert_eq!(std::fs::read(&recording).unwrap(), b"an earlier run's recording");
    record(&["--force"]).expect("told to replace it");
    std::fs::remove_dir_all(dir).ok();
}
