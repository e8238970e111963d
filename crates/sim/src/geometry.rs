//! Static geometry: axis-aligned rectangles (walls, shelves, machines, partitions) with a bucket
//! grid for exact ray casts and clearance queries, and moving-obstacle shapes (discs, oriented
//! boxes) with analytic ray and distance tests. Metres, world frame.
//!
//! Why not only rapier's query pipeline: for 360 beams per step the bucket walk (visiting the
//! few 1 m cells a beam crosses and slab-testing the rectangles registered there) is exact and
//! cheaper than a BVH query per beam; `nav bench sim` measures both in the same run and the
//! tests check that they agree.

use nav_grid::{Cell, OccupancyGrid, Pose2};

/// Resolution of the raster of a layout used for reachability, free-space sampling and the
/// guidance field, metres.
pub const PLAN_RES: f64 = 0.1;

/// An axis-aligned rectangle `[min, max]` in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Lower-left corner (x, y).
    pub min: [f64; 2],
    /// Upper-right corner (x, y).
    pub max: [f64; 2],
}

impl Rect {
    /// A rectangle from its corner and size (metres).
    pub fn new(x: f64, y: f64, w: f64, h: f64) -> Self {
        Self {
            min: [x, y],
            max: [x + w, y + h],
        }
    }
    /// Centre (x, y).
    pub fn centre(&self) -> [f64; 2] {
        [
            (self.min[0] + self.max[0]) / 2.0,
            (self.min[1] + self.max[1]) / 2.0,
        ]
    }
    /// Half extents.
    pub fn half(&self) -> [f64; 2] {
        [
            (self.max[0] - self.min[0]) / 2.0,
            (self.max[1] - self.min[1]) / 2.0,
        ]
    }
    /// Distance from point p to the rectangle (0 inside).
    #[inline]
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        let dx = (self.min[0] - p[0]).max(0.0).max(p[0] - self.max[0]);
        let dy = (self.min[1] - p[1]).max(0.0).max(p[1] - self.max[1]);
        (dx * dx + dy * dy).sqrt()
    }
    /// Ray parameter of the entry into the rectangle along unit direction d (0 if inside).
    #[inline]
    pub fn ray(&self, o: [f64; 2], inv: [f64; 2]) -> Option<f64> {
        let mut t0 = 0.0f64;
        let mut t1 = f64::INFINITY;
        for k in 0..2 {
            let a = (self.min[k] - o[k]) * inv[k];
            let b = (self.max[k] - o[k]) * inv[k];
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            // NaN (0 · ∞ for a ray along a face) must not widen the interval.
            if lo > t0 {
                t0 = lo;
            }
            if hi < t1 {
                t1 = hi;
            }
            if lo.is_nan() || hi.is_nan() {
                let inside = o[k] >= self.min[k] && o[k] <= self.max[k];
                if !inside {
                    return None;
                }
            }
        }
        (t0 <= t1).then_some(t0)
    }
}

/// A static disc obstacle (a pillar, a BARN cylinder): centre and radius, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disc {
    /// Centre (x, y), metres.
    pub c: [f64; 2],
    /// Radius, metres.
    pub r: f64,
}

impl Disc {
    /// Euclidean distance from `p` to the disc (0 inside).
    #[inline]
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        (((p[0] - self.c[0]).powi(2) + (p[1] - self.c[1]).powi(2)).sqrt() - self.r).max(0.0)
    }
}

/// The static world: its bounds and obstacles (rectangles, and discs), indexed by a uniform
/// bucket grid.
#[derive(Debug, Clone)]
pub struct Layout {
    /// Width of the world in metres (x from 0).
    pub width: f64,
    /// Height of the world in metres (y from 0).
    pub height: f64,
    /// Obstacle rectangles (outer walls included).
    pub rects: Vec<Rect>,
    /// Disc obstacles (none in the generated families; the BARN cylinders).
    pub discs: Vec<Disc>,
    cell: f64,
    nx: usize,
    ny: usize,
    buckets: Vec<Vec<u32>>,
}

impl Layout {
    /// Builds the index for `rects` inside a `width x height` world (metres).
    pub fn new(width: f64, height: f64, rects: Vec<Rect>) -> Self {
        Self::with_discs(width, height, rects, Vec::new())
    }

    /// Builds the index for `rects` and `discs` inside a `width x height` world (metres).
    /// Bucket entries below `rects.len()` are rectangles, the rest discs.
    pub fn with_discs(width: f64, height: f64, rects: Vec<Rect>, discs: Vec<Disc>) -> Self {
        let cell = 1.0;
        let nx = (width / cell).ceil().max(1.0) as usize;
        let ny = (height / cell).ceil().max(1.0) as usize;
        let mut buckets = vec![Vec::new(); nx * ny];
        let boxes = rects.iter().map(|r| (r.min, r.max)).chain(
            discs
                .iter()
                .map(|d| ([d.c[0] - d.r, d.c[1] - d.r], [d.c[0] + d.r, d.c[1] + d.r])),
        );
        for (i, (min, max)) in boxes.enumerate() {
            let cx0 = ((min[0] / cell).floor().max(0.0) as usize).min(nx - 1);
            let cx1 = ((max[0] / cell).floor().max(0.0) as usize).min(nx - 1);
            let cy0 = ((min[1] / cell).floor().max(0.0) as usize).min(ny - 1);
            let cy1 = ((max[1] / cell).floor().max(0.0) as usize).min(ny - 1);
            for cy in cy0..=cy1 {
                for cx in cx0..=cx1 {
                    buckets[cy * nx + cx].push(i as u32);
                }
            }
        }
        Self {
            width,
            height,
            rects,
            discs,
            cell,
            nx,
            ny,
            buckets,
        }
    }

    /// Exact distance along the unit direction `d` from `o` to the first rectangle, if within
    /// `max`. Walks the buckets the ray crosses (Amanatides & Woo) and stops as soon as the
    /// nearest hit found lies before the next bucket boundary.
    pub fn ray_cast(&self, o: [f64; 2], d: [f64; 2], max: f64) -> Option<f64> {
        let inv = [1.0 / d[0], 1.0 / d[1]];
        let (mut cx, mut cy) = (
            (o[0] / self.cell).floor() as i64,
            (o[1] / self.cell).floor() as i64,
        );
        let step = [
            if d[0] > 0.0 { 1 } else { -1 },
            if d[1] > 0.0 { 1 } else { -1 },
        ];
        let dt = [inv[0].abs() * self.cell, inv[1].abs() * self.cell];
        let next = |c: i64, k: usize| -> f64 {
            if dt[k].is_infinite() {
                f64::INFINITY
            } else if d[k] > 0.0 {
                ((c + 1) as f64 * self.cell - o[k]) * inv[k].abs()
            } else {
                (o[k] - c as f64 * self.cell) * inv[k].abs()
            }
        };
        let mut tx = next(cx, 0);
        let mut ty = next(cy, 1);
        let mut best = f64::INFINITY;
        let mut t_cell = 0.0;
        loop {
            if cx >= 0 && cy >= 0 && (cx as usize) < self.nx && (cy as usize) < self.ny {
                for &i in &self.buckets[cy as usize * self.nx + cx as usize] {
                    let hit = match self.rects.get(i as usize) {
                        Some(r) => r.ray(o, inv),
                        None => {
                            let dk = &self.discs[i as usize - self.rects.len()];
                            ray_disc(o, d, dk.c, dk.r)
                        }
                    };
                    if let Some(t) = hit
                        && t < best
                    {
                        best = t;
                    }
                }
            }
            let t_exit = tx.min(ty);
            if best <= t_exit || t_cell > max {
                break;
            }
            if tx < ty {
                cx += step[0];
                t_cell = tx;
                tx += dt[0];
            } else {
                cy += step[1];
                t_cell = ty;
                ty += dt[1];
            }
            let outside = cx < -1 || cy < -1 || cx > self.nx as i64 || cy > self.ny as i64;
            if outside {
                break;
            }
        }
        (best <= max).then_some(best)
    }

    /// Distance from `p` to the nearest rectangle, exact when it is below `cap`, else `cap`.
    pub fn distance(&self, p: [f64; 2], cap: f64) -> f64 {
        let r = (cap / self.cell).ceil() as i64;
        let (cx, cy) = (
            (p[0] / self.cell).floor() as i64,
            (p[1] / self.cell).floor() as i64,
        );
        let mut best = cap;
        for y in (cy - r).max(0)..=(cy + r).min(self.ny as i64 - 1) {
            for x in (cx - r).max(0)..=(cx + r).min(self.nx as i64 - 1) {
                for &i in &self.buckets[y as usize * self.nx + x as usize] {
                    let dd = match self.rects.get(i as usize) {
                        Some(r) => r.distance(p),
                        None => self.discs[i as usize - self.rects.len()].distance(p),
                    };
                    if dd < best {
                        best = dd;
                    }
                }
            }
        }
        best
    }

    /// Walkable floor, m²: the area of the cells of [`Layout::rasterise`] at 0.1 m whose centre
    /// lies in no obstacle (the floor a crowd density is measured on).
    pub fn free_area(&self) -> f64 {
        let res = 0.1;
        self.rasterise(res).counts().free as f64 * res * res
    }

    /// The layout as an occupancy grid of `res` metres per cell (a cell is occupied when its
    /// centre lies inside a rectangle or a disc), origin at (0, 0).
    pub fn rasterise(&self, res: f64) -> OccupancyGrid {
        let w = (self.width / res).ceil().max(1.0) as usize;
        let h = (self.height / res).ceil().max(1.0) as usize;
        let mut g = OccupancyGrid::new(w, h, res, Pose2::default(), Cell::Free)
            .expect("positive size and resolution");
        for r in &self.rects {
            let c0 = ((r.min[0] / res - 0.5).ceil().max(0.0)) as usize;
            let c1 = ((r.max[0] / res - 0.5).floor().min(w as f64 - 1.0)) as i64;
            let r0 = ((r.min[1] / res - 0.5).ceil().max(0.0)) as usize;
            let r1 = ((r.max[1] / res - 0.5).floor().min(h as f64 - 1.0)) as i64;
            for row in r0 as i64..=r1 {
                for col in c0 as i64..=c1 {
                    g.set(col as usize, row as usize, Cell::Occupied);
                }
            }
        }
        for d in &self.discs {
            let c0 = ((d.c[0] - d.r) / res - 0.5).ceil().max(0.0) as i64;
            let c1 = (((d.c[0] + d.r) / res - 0.5).floor()).min(w as f64 - 1.0) as i64;
            let r0 = ((d.c[1] - d.r) / res - 0.5).ceil().max(0.0) as i64;
            let r1 = (((d.c[1] + d.r) / res - 0.5).floor()).min(h as f64 - 1.0) as i64;
            for row in r0..=r1 {
                for col in c0..=c1 {
                    let (x, y) = ((col as f64 + 0.5) * res, (row as f64 + 0.5) * res);
                    if (x - d.c[0]).powi(2) + (y - d.c[1]).powi(2) <= d.r * d.r {
                        g.set(col as usize, row as usize, Cell::Occupied);
                    }
                }
            }
        }
        g
    }
}

/// Ray parameter of the entry into a disc (centre c, radius r) along unit direction d from o.
#[inline]
pub fn ray_disc(o: [f64; 2], d: [f64; 2], c: [f64; 2], r: f64) -> Option<f64> {
    let (fx, fy) = (o[0] - c[0], o[1] - c[1]);
    let b = fx * d[0] + fy * d[1];
    let cc = fx * fx + fy * fy - r * r;
    if cc <= 0.0 {
        return Some(0.0);
    }
    let disc = b * b - cc;
    if disc < 0.0 || b > 0.0 {
        return None;
    }
    Some(-b - disc.sqrt())
}

/// An oriented box: centre, heading (radians), half length along the heading, half width.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obb {
    /// Centre (x, y).
    pub c: [f64; 2],
    /// Heading, radians.
    pub theta: f64,
    /// Half extents (along, across the heading).
    pub half: [f64; 2],
}

impl Obb {
    fn local(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.theta.sin_cos();
        let (dx, dy) = (p[0] - self.c[0], p[1] - self.c[1]);
        [c * dx + s * dy, -s * dx + c * dy]
    }
    /// Distance from p to the box (0 inside).
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        let l = self.local(p);
        Rect {
            min: [-self.half[0], -self.half[1]],
            max: [self.half[0], self.half[1]],
        }
        .distance(l)
    }
    /// Ray entry parameter along unit direction d from o.
    pub fn ray(&self, o: [f64; 2], d: [f64; 2]) -> Option<f64> {
        let lo = self.local(o);
        let (s, c) = self.theta.sin_cos();
        let ld = [c * d[0] + s * d[1], -s * d[0] + c * d[1]];
        Rect {
            min: [-self.half[0], -self.half[1]],
            max: [self.half[0], self.half[1]],
        }
        .ray(lo, [1.0 / ld[0], 1.0 / ld[1]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` rays (origin in the 10 x 8 m test world, unit direction) from an LCG seeded `seed`.
    fn random_rays(seed: u64, n: usize) -> impl Iterator<Item = ([f64; 2], [f64; 2])> {
        let mut s = seed;
        (0..n).map(move |_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let a = (s >> 11) as f64 / (1u64 << 53) as f64 * std::f64::consts::TAU;
            let o = [
                0.5 + ((s >> 20) % 90) as f64 / 10.0,
                0.5 + ((s >> 30) % 70) as f64 / 10.0,
            ];
            (o, [a.cos(), a.sin()])
        })
    }

    fn brute(l: &Layout, o: [f64; 2], d: [f64; 2], max: f64) -> Option<f64> {
        let inv = [1.0 / d[0], 1.0 / d[1]];
        l.rects
            .iter()
            .filter_map(|r| r.ray(o, inv))
            .filter(|&t| t <= max)
            .fold(None, |a: Option<f64>, t| Some(a.map_or(t, |a| a.min(t))))
    }

    #[test]
    fn bucket_ray_cast_matches_brute_force() {
        let rects = vec![
            Rect::new(3.0, 3.0, 2.0, 0.5),
            Rect::new(7.2, 1.0, 0.3, 6.0),
            Rect::new(0.0, 0.0, 10.0, 0.1),
            Rect::new(1.0, 6.0, 4.0, 1.5),
        ];
        let l = Layout::new(10.0, 8.0, rects);
        for (o, d) in random_rays(1, 5000) {
            let (x, y) = (l.ray_cast(o, d, 8.0), brute(&l, o, d, 8.0));
            match (x, y) {
                (Some(x), Some(y)) => assert!((x - y).abs() < 1e-9, "{o:?} {d:?}: {x} vs {y}"),
                (None, None) => {}
                other => panic!("{o:?} {d:?}: {other:?}"),
            }
        }
        // Axis-parallel beams.
        assert!((l.ray_cast([4.0, 1.0], [0.0, 1.0], 8.0).unwrap() - 2.0).abs() < 1e-12);
        assert!((l.ray_cast([6.0, 2.0], [1.0, 0.0], 8.0).unwrap() - 1.2).abs() < 1e-12);
    }

    #[test]
    fn discs_are_cast_measured_and_rasterised_like_rectangles() {
        let discs: Vec<Disc> = (0..40)
            .map(|k| Disc {
                c: [1.0 + (k % 8) as f64 * 1.1, 1.0 + (k / 8) as f64 * 1.3],
                r: 0.075 + 0.02 * (k % 3) as f64,
            })
            .collect();
        let l = Layout::with_discs(
            10.0,
            8.0,
            vec![Rect::new(0.0, 0.0, 10.0, 0.1)],
            discs.clone(),
        );
        let brute_disc = |o: [f64; 2], d: [f64; 2]| {
            let mut best = brute(&l, o, d, 8.0);
            for k in &discs {
                if let Some(t) = ray_disc(o, d, k.c, k.r).filter(|&t| t <= 8.0) {
                    best = Some(best.map_or(t, |b: f64| b.min(t)));
                }
            }
            best
        };
        for (o, d) in random_rays(7, 5000) {
            match (l.ray_cast(o, d, 8.0), brute_disc(o, d)) {
                (Some(x), Some(y)) => assert!((x - y).abs() < 1e-9, "{o:?} {d:?}: {x} vs {y}"),
                (None, None) => {}
                other => panic!("{o:?} {d:?}: {other:?}"),
            }
            let want = discs
                .iter()
                .map(|k| k.distance(o))
                .fold(l.rects[0].distance(o).min(2.0), f64::min);
            assert!((l.distance(o, 2.0) - want).abs() < 1e-12, "{o:?}");
        }
        // The raster marks the cells whose centres lie inside a disc.
        let g = l.rasterise(0.05);
        let d0 = discs[0];
        assert_eq!(
            g.get(20, 20),
            Some(Cell::Occupied),
            "centre of the first disc"
        );
        let off = ((d0.c[0] + d0.r + 0.06) / 0.05) as i64;
        assert_eq!(g.get(off, 20), Some(Cell::Free));
    }

    #[test]
    fn distances_and_shapes() {
        let l = Layout::new(10.0, 8.0, vec![Rect::new(3.0, 3.0, 2.0, 0.5)]);
        assert!((l.distance([2.0, 3.2], 3.0) - 1.0).abs() < 1e-12);
        assert_eq!(l.distance([9.0, 7.0], 1.0), 1.0);
        assert!((ray_disc([0.0, 0.0], [1.0, 0.0], [3.0, 0.0], 0.5).unwrap() - 2.5).abs() < 1e-12);
        assert!(ray_disc([0.0, 0.0], [-1.0, 0.0], [3.0, 0.0], 0.5).is_none());
        let b = Obb {
            c: [5.0, 0.0],
            theta: std::f64::consts::FRAC_PI_2,
            half: [1.0, 0.5],
        };
        assert!((b.ray([0.0, 0.0], [1.0, 0.0]).unwrap() - 4.5).abs() < 1e-12);
        assert!((b.distance([5.0, 3.0]) - 2.0).abs() < 1e-12);
    }
}
