//! Benchmarks of the two hot kernels of `nav-grid`, each beside a baseline in the same run:
//! - local map (4 x 64 x 64) from a 360-ray scan, against a naive per-beam Bresenham
//!   rasteriser of the occupancy channel alone (budget: under 20 µs);
//! - exact distance transform of a 512 x 512 map with 10 % random obstacles (budget: 5 ms).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nav_grid::{
    Cell, Channel, DistanceField, DistanceScratch, LocalMapBuilder, LocalMapConfig, ObstacleCells,
    OccupancyGrid, Pose2, ScanGeometry, cast_scan,
};

fn lcg(s: &mut u64) -> f64 {
    *s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*s >> 11) as f64 / (1u64 << 53) as f64
}

fn warehouse() -> OccupancyGrid {
    // 30 x 20 m at 0.05 m with shelf rows every 3 m and random clutter.
    let mut g = OccupancyGrid::new(600, 400, 0.05, Pose2::default(), Cell::Free).unwrap();
    for r in 0..400 {
        for c in 0..600 {
            let shelf = (r / 20) % 3 == 1 && (c % 120) > 10;
            let wall = r == 0 || c == 0 || r == 399 || c == 599;
            if shelf || wall {
                g.set(c, r, Cell::Occupied);
            }
        }
    }
    g
}

fn naive_bresenham(scan: &nav_grid::Scan, out: &mut [f32], size: usize, res: f32) {
    out.fill(0.5);
    let h = size as i32 / 2;
    for i in 0..scan.geometry.rays {
        let a = scan.geometry.angle(i);
        let r = scan.ranges[i].min(scan.geometry.range_max);
        let (x1, y1) = (
            h + (r * a.cos() / res).floor() as i32,
            h + (r * a.sin() / res).floor() as i32,
        );
        let (mut x, mut y) = (h, h);
        let (dx, dy) = ((x1 - x).abs(), -(y1 - y).abs());
        let (sx, sy) = (if x < x1 { 1 } else { -1 }, if y < y1 { 1 } else { -1 });
        let mut err = dx + dy;
        loop {
            if x < 0 || y < 0 || x >= size as i32 || y >= size as i32 {
                break;
            }
            if x == x1 && y == y1 {
                if scan.is_hit(i) {
                    out[y as usize * size + x as usize] = 1.0;
                }
                break;
            }
            let k = y as usize * size + x as usize;
            if out[k] != 1.0 {
                out[k] = 0.0;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
        }
    }
}

fn bench(c: &mut Criterion) {
    let cfg = LocalMapConfig {
        size: 64,
        resolution: 0.1,
        channels: vec![Channel::Occupancy, Channel::PreviousOccupancy, Channel::Goal, Channel::Robot],
        goal_sigma: 0.3,
        unknown_value: 0.5,
    };
    let geo = ScanGeometry { rays: 360, fov: std::f32::consts::TAU, range_max: 8.0 };
    let grid = warehouse();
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
        b.iter(|| naive_bresenham(black_box(&scan), &mut plane, 64, 0.1))
    });
    g.finish();

    let mut s = 7u64;
    let cells = (0..512 * 512)
        .map(|_| if lcg(&mut s) < 0.1 { Cell::Occupied } else { Cell::Free })
        .collect();
    let map = OccupancyGrid::from_cells(512, 512, 0.05, Pose2::default(), cells).unwrap();
    let mut df = DistanceField::compute(&map, ObstacleCells::Occupied);
    let mut scratch = DistanceScratch::default();
    c.bench_function("distance_transform_512x512", |b| {
        b.iter(|| df.compute_into(black_box(&map), ObstacleCells::Occupied, &mut scratch))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
