//! Segmenter latency with ONNX Runtime (2 intra-op threads): one 640×480 depth frame in, the mask
//! at camera resolution out (preprocessing, inference, upsampling). Models come from
//! `GARMENTFLOW_BENCH_MODELS` (default `~/.cache/garmentflow/bench-models`), made by
//! `python -m garmentflow_train.bench_models` (untrained ResNet-50 U-Nets, fp32 and int8) plus the
//! shipped default model; needs `ORT_DYLIB_PATH` (`./run` sets it).

use std::path::{Path, PathBuf};

use criterion::{criterion_group, criterion_main, Criterion};
use garmentflow_camera::read_depth_png;
use garmentflow_segmenter::onnx::OnnxSegmenter;
use garmentflow_segmenter::Segmenter;

fn models() -> PathBuf {
    std::env::var_os("GARMENTFLOW_BENCH_MODELS").map(PathBuf::from).unwrap_or_else(|| {
        PathBuf::from(std::env::var_os("HOME").unwrap_or_default()).join(".cache/garmentflow/bench-models")
    })
}

fn bench(c: &mut Criterion) {
    let depth = read_depth_png(
        &Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
            .join("../../tests/data/sample/depth.png"),
    )
    .unwrap();
    let dir = models();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| {
            panic!("{}: {e}; make the models with `python -m garmentflow_train.bench_models`", dir.display())
        })
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "onnx"))
        .collect();
    files.sort();
    let mut g = c.benchmark_group("segmenter");
    g.sample_size(10);
    for f in files {
        let mut seg = OnnxSegmenter::open(&f, 2).unwrap_or_else(|e| panic!("{e}"));
        let name = f.file_stem().unwrap().to_string_lossy().into_owned();
        g.bench_function(name, |b| b.iter(|| seg.segment(&depth).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
