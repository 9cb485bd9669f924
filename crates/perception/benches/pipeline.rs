//! Each stage and the whole post-processing on the committed 640×480 sample scene
//! (`tests/data/sample`, a collar mask of 10–20 k pixels). Single-threaded: one core.
//!
//! Run: `cargo bench -p garmentflow-perception --bench pipeline`

use std::path::Path;

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use garmentflow_camera::load_depth_frame;
use garmentflow_clusterer::{dilate_3x3, extract_largest_cluster, ClusterLabels};
use garmentflow_perception::{GraspEstimate, GraspParams, Stages, Strategy};
use garmentflow_pose::grasp_pose;
use garmentflow_segmenter::read_mask_png;
use garmentflow_skeletoniser::{skeleton_centre, skeletonize};
use garmentflow_surface_variation::{
    best_by_surface_variation, deproject_region, nearest_by_scan, radius_outlier_removal, voxel_down_sample,
};

fn stages(c: &mut Criterion) {
    let scene = Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap_or(env!("CARGO_MANIFEST_DIR").into()))
        .join("../../tests/data/sample");
    let frame = load_depth_frame(&scene.join("depth.png"), &scene.join("camera.yaml")).expect("sample scene");
    let mask = read_mask_png(&scene.join("mask.png")).expect("sample mask");
    let (depth, camera) = (&frame.depth, &frame.camera);
    let params = GraspParams::default();
    let s = Stages::compute(depth, &mask, camera, &params).expect("the sample has a grasp");
    eprintln!(
        "sample: {} mask px, cluster {} px, region {} px, skeleton {} px, cloud {} -> {} -> {} points",
        mask.count(),
        s.cluster_pixels,
        s.region.count(),
        s.skeleton.count(),
        s.cloud.raw_points,
        s.cloud.voxel_points,
        s.cloud.points.len()
    );

    let mut g = c.benchmark_group("stage");
    g.bench_function("cluster_labels", |b| {
        b.iter(|| ClusterLabels::compute(black_box(&mask), params.cluster_distance))
    });
    let clustering = extract_largest_cluster(&mask, params.cluster_distance).unwrap();
    g.bench_function("cluster_largest_and_dilate", |b| {
        b.iter(|| extract_largest_cluster(black_box(&mask), params.cluster_distance))
    });
    g.bench_function("dilate", |b| b.iter(|| dilate_3x3(black_box(&clustering.cluster))));
    g.bench_function("skeletonize", |b| b.iter(|| skeletonize(black_box(&s.region))));
    g.bench_function("skeleton_centre", |b| b.iter(|| skeleton_centre(black_box(&s.skeleton))));
    g.bench_function("deproject", |b| b.iter(|| deproject_region(depth, camera, black_box(&s.region))));
    let raw = deproject_region(depth, camera, &s.region);
    g.bench_function("voxel_down_sample", |b| b.iter(|| voxel_down_sample(black_box(&raw), params.cloud.voxel_size)));
    let voxels = voxel_down_sample(&raw, params.cloud.voxel_size);
    g.bench_function("radius_outlier_removal", |b| {
        b.iter(|| {
            radius_outlier_removal(black_box(&voxels), params.cloud.outlier_radius, params.cloud.outlier_min_points)
        })
    });
    g.bench_function("surface_variation_candidates", |b| {
        b.iter(|| {
            let candidates = nearest_by_scan(black_box(&s.cloud.points), &s.cloud.centre_point, params.candidates);
            best_by_surface_variation(&s.cloud.index_around_centre(), &candidates, params.neighbourhood)
        })
    });
    let best =
        best_by_surface_variation(&s.cloud.index_around_centre(), &s.cloud.candidates, params.neighbourhood).unwrap();
    let point = s.cloud.points[best.index as usize];
    g.bench_function("pose", |b| b.iter(|| grasp_pose(black_box(&point), &best.pca, &camera.extrinsics, 0.05)));
    g.finish();

    let mut g = c.benchmark_group("post_processing");
    for strategy in
        [Strategy::Ours, Strategy::OnlyCentering { seed: 0 }, Strategy::Centroid, Strategy::OnlySurfaceVariation]
    {
        g.bench_function(strategy.name(), |b| {
            b.iter(|| GraspEstimate::compute(depth, black_box(&mask), camera, strategy, &params).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, stages);
criterion_main!(benches);
