//! `nav bench grid`: the local map, lidar casting and distance field against naive versions.

use super::*;

pub(super) fn grid(args: &BenchArgs, cfg: &Config) -> Result<()> {
    let reps = if args.quick { 30 } else { 300 };
    let grid = shelf_grid();
    let pose = Pose2::new(12.3, 4.6, 0.4);
    let mut scan = cfg.lidar.empty_scan();
    cast_scan(&grid, pose, &cfg.lidar, ObstacleCells::Occupied, &mut scan);
    let mut builder = LocalMapBuilder::new(cfg.local_map.clone(), cfg.sim.robot.radius as f32)?;
    let mut out = vec![0.0f32; cfg.local_map.len()];
    let s = cfg.local_map.size;
    let mut plane = vec![0.0f32; s * s];
    let res = cfg.local_map.resolution;
    let (ours, naive) = interleaved(
        reps,
        20,
        || builder.build_into(black_box(&scan), black_box(pose), (20.0, 9.0), &mut out),
        || naive_bresenham_occupancy(black_box(&scan), &mut plane, s, res),
    );
    let map = random_grid(512, 512, 0.1, 7);
    let mut df = DistanceField::compute(&map, ObstacleCells::Occupied);
    let mut scratch = DistanceScratch::default();
    let mut dt = Vec::new();
    for _ in 0..reps.min(60) {
        let t = Instant::now();
        df.compute_into(black_box(&map), ObstacleCells::Occupied, &mut scratch);
        dt.push(t.elapsed().as_secs_f64() * 1e3);
    }
    dt.sort_by(f64::total_cmp);
    let dt = Samples(dt);
    let channels = cfg.local_map.channels.len();
    if args.json {
        let v = serde_json::json!({
            "local_map_us_median": ours.median(),
            "local_map_us_p99": ours.p99(),
            "naive_bresenham_occupancy_us_median": naive.median(),
            "local_map_speedup_vs_naive": naive.median() / ours.median(),
            "distance_transform_512_ms_median": dt.median(),
            "distance_transform_512_ms_p99": dt.p99(),
            "local_map": format!("{channels} x {s} x {s}, {} rays", cfg.lidar.rays),
        });
        println!("{v}");
    } else {
        println!("| kernel | median | p99 | budget |");
        println!("|---|---|---|---|");
        println!(
            "| local map {channels}x{s}x{s} from {} rays | {:.1} µs | {:.1} µs | 20 µs |",
            cfg.lidar.rays,
            ours.median(),
            ours.p99()
        );
        println!(
            "| baseline: Bresenham occupancy channel only | {:.1} µs | {:.1} µs | |",
            naive.median(),
            naive.p99()
        );
        println!(
            "| distance transform 512 x 512 | {:.2} ms | {:.2} ms | 5 ms |",
            dt.median(),
            dt.p99()
        );
        println!(
            "\nlocal map: {:.2}x faster than the naive single-channel rasteriser (same run)",
            naive.median() / ours.median()
        );
    }
    Ok(())
}
