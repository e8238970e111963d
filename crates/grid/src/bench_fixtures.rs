//! Fixtures and naive baselines shared by the benchmarks (`cargo bench -p nav-grid` and
//! `nav bench grid`), so both measure the same thing against the same baseline.

use crate::{Cell, OccupancyGrid, Pose2, Scan};

/// A tiny deterministic generator (PCG-style LCG) for fixtures: uniform in [0, 1).
pub fn lcg(s: &mut u64) -> f64 {
    *s = s
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*s >> 11) as f64 / (1u64 << 53) as f64
}

/// A 30 x 20 m warehouse-like grid at 0.05 m: outer walls and rows of shelves every 3 m.
pub fn shelf_grid() -> OccupancyGrid {
    let mut g = OccupancyGrid::new(600, 400, 0.05, Pose2::default(), Cell::Free)
        .expect("fixed, valid grid size");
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

/// The naive baseline: the occupancy channel alone by one Bresenham walk per beam
/// (`out` is `size x size`, robot at the centre; 1 hit, 0 free, 0.5 unknown).
pub fn naive_bresenham_occupancy(scan: &Scan, out: &mut [f32], size: usize, res: f32) {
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

/// A `w x h` grid at 0.05 m with each cell occupied with probability `density` (seeded).
pub fn random_grid(w: usize, h: usize, density: f64, seed: u64) -> OccupancyGrid {
    let mut s = seed;
    let cells = (0..w * h)
        .map(|_| {
            if lcg(&mut s) < density {
                Cell::Occupied
            } else {
                Cell::Free
            }
        })
        .collect();
    OccupancyGrid::from_cells(w, h, 0.05, Pose2::default(), cells).expect("non-zero size")
}
