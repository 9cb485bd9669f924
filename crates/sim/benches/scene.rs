//! The simulated cell's costs: rendering a frame (the whole scene, and as the sim node does),
//! dropping a garment (`cr1`), and the benchmark scene of the issue: five grasp attempts, each
//! restored from the same dropped state.

use criterion::{criterion_group, criterion_main, Criterion};
use garmentflow_sim::render::{fixed_triangles, moving_triangles, render, sensor_depth_into, Raster};
use garmentflow_sim::scenario::Scenario;
use garmentflow_sim::script::{grasp_at, region_vertex_near};
use garmentflow_sim::CellLayout;
use garmentflow_types::rng::Rng;
use nalgebra::Vector3;

fn bench(c: &mut Criterion) {
    let layout = CellLayout::repository_default().unwrap();
    let mut g = c.benchmark_group("sim");
    g.sample_size(10);
    let fd = Scenario::named("fd", 1, None).unwrap().build(&layout).unwrap();
    let mut rng = Rng::new(0);
    g.bench_function("render 640x480 (fd)", |b| b.iter(|| render(&fd, &mut rng)));
    // What the sim node pays per frame: the fixed scene drawn once, the moving part over it.
    let mut raster = Raster::new(&layout.camera, &fixed_triangles(&layout));
    let mut moving = Vec::new();
    let mut raw = vec![0u16; layout.camera.width as usize * layout.camera.height as usize];
    g.bench_function("render 640x480 (fd), fixed part drawn once", |b| {
        b.iter(|| {
            moving.clear();
            moving_triangles(&fd, &mut moving);
            let (metric, _) = raster.draw(&moving);
            sensor_depth_into(&layout.camera, &layout.noise, metric, &mut rng, &mut raw);
        })
    });
    let drop = Scenario::named("cr1", 3, Some("TS")).unwrap();
    g.bench_function("drop cr1 (TS, 2.3 s simulated)", |b| b.iter(|| drop.build(&layout).unwrap()));
    let mut cell = Scenario::named("fd", 2, None).unwrap().build(&layout).unwrap();
    let saved = cell.save();
    let target = region_vertex_near(&cell, 0, Vector3::new(0.5, 0.0, 0.0)).unwrap();
    g.bench_function("five grasp attempts from one saved state", |b| {
        b.iter(|| {
            for _ in 0..5 {
                cell.restore(&saved).unwrap();
                grasp_at(&mut cell, target).unwrap();
            }
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
