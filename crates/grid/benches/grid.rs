//! Benchmarks of the two hot kernels of `nav-grid`, each beside a baseline in the same run:
//! - local map (4 x 64 x 64) from a 360-ray scan, against a naive per-beam Bresenham
//!   rasteriser of the occupancy channel alone (budget: under 20 µs);
//! - exact distance transform of a 512 x 512 map with 10 % random obstacles (budget: 5 ms).

// Test and benchmark code: a panic is how a failure is reported.
#![allow(clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nav_grid::bench_fixtures::{naive_bresenham_occupancy, random_grid, shelf_grid};
use nav_grid::{
    DistanceField, DistanceScratch, LocalMapBuilder, LocalMapConfig, ObstacleCells, Pose2,
    ScanGeometry, cast_scan,
};

fn bench(c: &mut Criterion) {
    let cfg = LocalMapConfig::default();
    let geo = ScanGeometry {
        rays: 360,
        fov: std::f32::consts::TAU,
        range_max: 8.0,
    };
    let grid = shelf_grid();
    let pose = Pose2::new(12.3, 4.6, 0.4);
    let mut scan = geo.empty_scan();
    cast_scan(&grid, pose, &geo, ObstacleCells::Occupied, &mut scan);
    let mut builder = LocalMapBuilder::new(cfg.clone(), 0.25).unwrap();
    let mut out = vec![0.0f32; cfg.len()];
    let mut g = c.benchmark_group("local_map");
    g.bench_function("ours_4ch_64x64_360rays", |b| {
        b.iter(|| builder.build_into(black_box(&scan), black_box(pose), (20.0, 9.0), &mut out))
    });
    let mut plane = vec![0.0f32; 64 * 64];
    g.bench_function("naive_bresenham_occupancy_only", |b| {
        b.iter(|| naive_bresenham_occupancy(black_box(&scan), &mut plane, 64, 0.1))
    });
    g.finish();

    let map = random_grid(512, 512, 0.1, 7);
    let mut df = DistanceField::compute(&map, ObstacleCells::Occupied);
    let mut scratch = DistanceScratch::default();
    c.bench_function("distance_transform_512x512", |b| {
        b.iter(|| df.compute_into(black_box(&map), ObstacleCells::Occupied, &mut scratch))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
