//! Camera → pose through the nodes' real `on_input`, in process (no daemon): what each node
//! spends per frame on the 640×480 sample scene, and the whole chain. Outputs become Arrow arrays
//! as dora would deliver them, so the conversions are counted. The hop cost of dora itself is
//! measured on a real dataflow with `garmentflow latency` (README, Benchmarks).

use std::path::{Path, PathBuf};

use criterion::{criterion_group, criterion_main, Criterion};
use dora_node_api::{DoraArray, IntoArrow, MetadataParameters};
use garmentflow_nodes::registry;
use garmentflow_nodes::runtime::{Outbox, Stage};

fn repo() -> PathBuf {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into())).join("../..")
}

type Message = (String, MetadataParameters, DoraArray);

fn feed(stage: &mut dyn Stage, inputs: &[(&str, &Message)]) -> Vec<Message> {
    let mut out = Outbox::default();
    for (id, (_, meta, data)) in inputs {
        stage.on_input(id, meta, data, &mut out).unwrap();
    }
    out.drain().map(|(o, m, p)| (o, m, p.into_arrow())).collect()
}

fn find<'a>(messages: &'a [Message], output: &str) -> &'a Message {
    messages.iter().find(|m| m.0 == output).unwrap_or_else(|| panic!("no {output}"))
}

fn bench(c: &mut Criterion) {
    let scene = repo().join("tests/recordings/scenes");
    let text = |p: PathBuf| p.to_string_lossy().into_owned();
    let (profile, camera, frames) =
        (text(repo().join("config/regions/collar.yaml")), text(scene.join("camera.yaml")), text(scene.clone()));
    let stage = |name: &str| {
        let args: Vec<&str> = match name {
            "camera" => vec!["--frames", &frames, "--camera", &camera, "--loop"],
            "segmenter" | "clusterer" => vec!["--profile", &profile],
            "skeletoniser" => vec![],
            _ => vec!["--profile", &profile, "--camera", &camera],
        };
        registry::stage(name, &args).unwrap()
    };
    let (mut camera, mut segmenter, mut clusterer) = (stage("camera"), stage("segmenter"), stage("clusterer"));
    let (mut skeletoniser, mut sv, mut pose) = (stage("skeletoniser"), stage("surface-variation"), stage("pose"));
    let tick: Message = ("tick".into(), MetadataParameters::new(), Vec::<u8>::new().into_arrow());

    // One frame through the chain, keeping every message (the first frame is the sample scene).
    let frame = feed(camera.as_mut(), &[("tick", &tick)]);
    let (image, depth) = (find(&frame, "image").clone(), find(&frame, "depth").clone());
    let mask = find(&feed(segmenter.as_mut(), &[("image", &image), ("depth", &depth)]), "mask").clone();
    let region = find(&feed(clusterer.as_mut(), &[("mask", &mask)]), "region").clone();
    let centre = find(&feed(skeletoniser.as_mut(), &[("region", &region)]), "centre").clone();
    let grasp_region =
        find(&feed(sv.as_mut(), &[("region", &region), ("depth", &depth), ("centre", &centre)]), "grasp_region")
            .clone();

    let mut g = c.benchmark_group("nodes");
    g.bench_function("camera (replay: PNG decode)", |b| b.iter(|| feed(camera.as_mut(), &[("tick", &tick)])));
    g.bench_function("segmenter", |b| b.iter(|| feed(segmenter.as_mut(), &[("image", &image), ("depth", &depth)])));
    g.bench_function("clusterer", |b| b.iter(|| feed(clusterer.as_mut(), &[("mask", &mask)])));
    g.bench_function("skeletoniser", |b| b.iter(|| feed(skeletoniser.as_mut(), &[("region", &region)])));
    g.bench_function("surface-variation", |b| {
        b.iter(|| feed(sv.as_mut(), &[("region", &region), ("depth", &depth), ("centre", &centre)]))
    });
    g.bench_function("pose", |b| b.iter(|| feed(pose.as_mut(), &[("grasp_region", &grasp_region)])));
    g.bench_function("segmenter → pose (one frame)", |b| {
        b.iter(|| {
            let mask = feed(segmenter.as_mut(), &[("image", &image), ("depth", &depth)]);
            let region = feed(clusterer.as_mut(), &[("mask", find(&mask, "mask"))]);
            let region = find(&region, "region");
            let centre = feed(skeletoniser.as_mut(), &[("region", region)]);
            let gr = feed(sv.as_mut(), &[("region", region), ("depth", &depth), ("centre", find(&centre, "centre"))]);
            feed(pose.as_mut(), &[("grasp_region", find(&gr, "grasp_region"))])
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
