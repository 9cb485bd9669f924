//! Segmenter latency with ONNX Runtime (2 intra-op threads): one 640×480 depth frame in, the mask
//! (or the point model's point) at camera resolution out — preprocessing, inference, upsampling.
//! Always measured: the models shipped in `models/`. Also measured when present: the models in
//! `GARMENTFLOW_BENCH_MODELS` (default `~/.cache/garmentflow/bench-models`), made by
//! `python -m garmentflow_train.bench_models` (untrained ResNet-50 U-Nets, fp32 and int8, too big
//! to ship). Needs `ORT_DYLIB_PATH` (`./run` sets it).

use std::path::{Path, PathBuf};

use criterion::{criterion_group, criterion_main, Criterion};
use garmentflow_camera::read_depth_png;
use garmentflow_segmenter::onnx::{OnnxSegmenter, SEGMENTER_FORMAT};
use garmentflow_segmenter::point::{OnnxPointModel, POINT_FORMAT};
use garmentflow_segmenter::Segmenter;

fn repo() -> PathBuf {
    Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into())).join("../..")
}

fn bench_models() -> PathBuf {
    std::env::var_os("GARMENTFLOW_BENCH_MODELS").map(PathBuf::from).unwrap_or_else(|| {
        PathBuf::from(std::env::var_os("HOME").unwrap_or_default()).join(".cache/garmentflow/bench-models")
    })
}

fn onnx_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "onnx"))
        .collect();
    files.sort();
    Ok(files)
}

fn bench(c: &mut Criterion) {
    let depth = read_depth_png(&repo().join("tests/data/sample/depth.png")).unwrap();
    let mut files = onnx_files(&repo().join("models")).expect("the repository's models/ folder");
    match onnx_files(&bench_models()) {
        Ok(extra) => {
            let shipped: Vec<_> = files.iter().filter_map(|f| f.file_name().map(|n| n.to_owned())).collect();
            files.extend(extra.into_iter().filter(|f| f.file_name().is_none_or(|n| !shipped.iter().any(|s| s == n))));
        }
        Err(e) => eprintln!(
            "note: {}: {e}: measuring the shipped models only; `python -m garmentflow_train.bench_models --out {0}` \
             makes the ResNet-50 ones",
            bench_models().display()
        ),
    }
    let mut g = c.benchmark_group("segmenter");
    g.sample_size(10);
    for f in files {
        let name = f.file_stem().unwrap().to_string_lossy().into_owned();
        let sidecar: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(f.with_extension("json")).unwrap()).unwrap();
        match sidecar["format"].as_str() {
            Some(SEGMENTER_FORMAT) => {
                let mut seg = OnnxSegmenter::open(&f, 2).unwrap_or_else(|e| panic!("{e}"));
                g.bench_function(name, |b| b.iter(|| seg.segment(&depth).unwrap()));
            }
            Some(POINT_FORMAT) => {
                let mut points = OnnxPointModel::open(&f, 2).unwrap_or_else(|e| panic!("{e}"));
                g.bench_function(name, |b| b.iter(|| points.predict(&depth).unwrap()));
            }
            other => panic!("{}: unknown model format {other:?}", f.display()),
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
