//! Exact Euclidean distance transform (Felzenszwalb & Huttenlocher, "Distance Transforms of
//! Sampled Functions", 2012) and obstacle inflation, both O(cells).
//!
//! The transform is separable: two sweeps over the rows give each cell's vertical distance to
//! the nearest obstacle in its column, then the lower envelope of parabolas along each row gives
//! the exact 2D squared distance. Both passes read and write contiguous memory.

use crate::error::{GridError, Result};
use crate::grid::{Cell, OccupancyGrid, Pose2};

/// Which cells count as obstacles for a distance field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObstacleCells {
    /// Only occupied cells.
    Occupied,
    /// Occupied and unknown cells (conservative planning).
    OccupiedOrUnknown,
}

impl ObstacleCells {
    fn is_obstacle(self, c: Cell) -> bool {
        match self {
            ObstacleCells::Occupied => c == Cell::Occupied,
            ObstacleCells::OccupiedOrUnknown => c != Cell::Free,
        }
    }
}

/// Distance (metres) from each cell centre to the centre of the nearest obstacle cell;
/// 0 on obstacles, `f32::INFINITY` when the grid has no obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceField {
    width: usize,
    height: usize,
    resolution: f64,
    origin: Pose2,
    dist: Vec<f32>,
}

/// Stand-in for "no obstacle" inside the transform (finite so the parabola intersections stay
/// finite); any squared distance this large is reported as infinity.
const FAR: f32 = 1e20;

/// Reusable buffers for [`DistanceField::compute_into`], so repeated transforms allocate nothing.
#[derive(Debug, Default, Clone)]
pub struct DistanceScratch {
    vertical: Vec<u32>,
    f: Vec<f32>,
    v: Vec<usize>,
    z: Vec<f32>,
    out: Vec<f32>,
}

impl DistanceField {
    /// The distance field of `grid` with the given obstacle rule.
    pub fn compute(grid: &OccupancyGrid, obstacles: ObstacleCells) -> Self {
        let mut out = Self {
            width: grid.width(),
            height: grid.height(),
            resolution: grid.resolution(),
            origin: grid.origin(),
            dist: Vec::new(),
        };
        out.compute_into(grid, obstacles, &mut DistanceScratch::default());
        out
    }

    /// Recomputes this field for `grid`, reusing `self`'s storage and `scratch`.
    pub fn compute_into(
        &mut self,
        grid: &OccupancyGrid,
        obstacles: ObstacleCells,
        scratch: &mut DistanceScratch,
    ) {
        let (w, h) = (grid.width(), grid.height());
        self.width = w;
        self.height = h;
        self.resolution = grid.resolution();
        self.origin = grid.origin();
        let cells = grid.cells();
        // Pass 1: per column, the vertical distance (in cells) to the nearest obstacle, as two
        // sweeps over whole rows so that the inner loops run over contiguous memory and
        // vectorise (a per-column walk strides by the row length and was 2x slower).
        let g = &mut scratch.vertical;
        g.resize(w * h, 0);
        const NONE: u32 = u32::MAX / 4;
        for r in 0..h {
            let row = &cells[r * w..(r + 1) * w];
            let (done, rest) = g.split_at_mut(r * w);
            let cur = &mut rest[..w];
            if r == 0 {
                for (v, &cell) in cur.iter_mut().zip(row) {
                    *v = if obstacles.is_obstacle(cell) { 0 } else { NONE };
                }
            } else {
                let prev = &done[(r - 1) * w..];
                for ((v, &cell), &p) in cur.iter_mut().zip(row).zip(prev) {
                    *v = if obstacles.is_obstacle(cell) {
                        0
                    } else {
                        (p + 1).min(NONE)
                    };
                }
            }
        }
        for r in (0..h.saturating_sub(1)).rev() {
            let (head, tail) = g.split_at_mut((r + 1) * w);
            let cur = &mut head[r * w..];
            for (v, &below) in cur.iter_mut().zip(&tail[..w]) {
                *v = (*v).min(below + 1);
            }
        }
        // Pass 2: per row, the lower envelope of the parabolas (x - c)^2 + g(c)^2.
        scratch.f.resize(w, 0.0);
        scratch.v.resize(w, 0);
        scratch.z.resize(w + 1, 0.0);
        scratch.out.resize(w, 0.0);
        self.dist.resize(w * h, 0.0);
        let res = self.resolution as f32;
        for r in 0..h {
            for (f, &gv) in scratch.f.iter_mut().zip(&g[r * w..(r + 1) * w]) {
                *f = if gv >= NONE {
                    FAR
                } else {
                    (gv as f32) * (gv as f32)
                };
            }
            lower_envelope(&scratch.f, &mut scratch.out, &mut scratch.v, &mut scratch.z);
            for (d, &d2) in self.dist[r * w..(r + 1) * w].iter_mut().zip(&scratch.out) {
                *d = if d2 >= FAR * 0.5 {
                    f32::INFINITY
                } else {
                    d2.sqrt() * res
                };
            }
        }
    }

    /// Width in cells.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Height in cells.
    pub fn height(&self) -> usize {
        self.height
    }
    /// Cell size in metres.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }
    /// Row-major distances in metres (row 0 at the bottom).
    pub fn distances(&self) -> &[f32] {
        &self.dist
    }

    /// Per cell of `grid` (the grid this field was computed on), row-major: whether the cell is
    /// free and its centre at least `clearance` metres from every obstacle cell's centre. The
    /// planners' rule (a cell at exactly `clearance` is usable); [`inflate`] is the costmap
    /// rule, which also blocks the cells at exactly the radius.
    pub fn keeps_clearance(&self, grid: &OccupancyGrid, clearance: f64) -> Vec<bool> {
        self.dist
            .iter()
            .zip(grid.cells())
            .map(|(&d, &c)| c == Cell::Free && f64::from(d) >= clearance)
            .collect()
    }
    /// Distance in metres at (col, row), `None` outside.
    pub fn get(&self, col: i64, row: i64) -> Option<f32> {
        if col < 0 || row < 0 || col as usize >= self.width || row as usize >= self.height {
            None
        } else {
            Some(self.dist[row as usize * self.width + col as usize])
        }
    }
    /// Distance in metres at the cell containing world point (x, y), `None` outside.
    pub fn at_world(&self, x: f64, y: f64) -> Option<f32> {
        let (lx, ly) = self.origin.inverse_transform_point(x, y);
        let (c, r) = (
            (lx / self.resolution).floor(),
            (ly / self.resolution).floor(),
        );
        if !(c.is_finite() && r.is_finite()) {
            return None;
        }
        self.get(c as i64, r as i64)
    }
    /// The largest finite distance, metres (0 if there is none).
    pub fn max_finite(&self) -> f32 {
        self.dist
            .iter()
            .copied()
            .filter(|d| d.is_finite())
            .fold(0.0, f32::max)
    }
}

/// 1D squared distance transform of `f` (values: squared distances or FAR) into `d`.
fn lower_envelope(f: &[f32], d: &mut [f32], v: &mut [usize], z: &mut [f32]) {
    let n = f.len();
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f32::NEG_INFINITY;
    z[1] = f32::INFINITY;
    for q in 1..n {
        let fq = f[q] + (q * q) as f32;
        loop {
            let p = v[k];
            let s = (fq - (f[p] + (p * p) as f32)) / (2 * (q - p)) as f32;
            if s <= z[k] && k > 0 {
                k -= 1;
            } else {
                k += 1;
                v[k] = q;
                z[k] = s;
                z[k + 1] = f32::INFINITY;
                break;
            }
        }
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate().take(n) {
        while z[k + 1] < q as f32 {
            k += 1;
        }
        let p = v[k];
        let dx = q as f32 - p as f32;
        *dq = dx * dx + f[p];
    }
}

/// `grid` with every cell whose centre lies within `radius` metres of an obstacle cell's centre
/// marked occupied (unknown cells stay unknown unless inflated). O(cells) via the distance field.
pub fn inflate(
    grid: &OccupancyGrid,
    radius: f64,
    obstacles: ObstacleCells,
) -> Result<OccupancyGrid> {
    if !(radius.is_finite() && radius >= 0.0) {
        return Err(GridError::InvalidGrid(format!(
            "inflation radius {radius} m must be finite and non-negative"
        )));
    }
    let df = DistanceField::compute(grid, obstacles);
    let mut out = grid.clone();
    // A small epsilon so that a radius of exactly k cells includes cells at distance k.
    let r = radius as f32 + 1e-6 * grid.resolution() as f32;
    for (cell, &d) in out.cells_mut().iter_mut().zip(df.distances()) {
        if d <= r {
            *cell = Cell::Occupied;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute(grid: &OccupancyGrid) -> Vec<f32> {
        let (w, h) = (grid.width(), grid.height());
        let obs: Vec<(usize, usize)> = (0..h)
            .flat_map(|r| (0..w).map(move |c| (c, r)))
            .filter(|&(c, r)| grid.cells()[r * w + c] == Cell::Occupied)
            .collect();
        (0..h)
            .flat_map(|r| (0..w).map(move |c| (c, r)))
            .map(|(c, r)| {
                obs.iter()
                    .map(|&(oc, or)| {
                        let (dx, dy) = (oc as f64 - c as f64, or as f64 - r as f64);
                        (dx * dx + dy * dy).sqrt() as f32 * grid.resolution() as f32
                    })
                    .fold(f32::INFINITY, f32::min)
            })
            .collect()
    }

    proptest::proptest! {
        #[test]
        fn matches_brute_force(w in 1usize..24, h in 1usize..24, seed in 0u64..u64::MAX, density in 0.0f64..0.5) {
            let mut s = seed;
            let cells: Vec<Cell> = (0..w * h).map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                if ((s >> 33) as f64 / (1u64 << 31) as f64) < density { Cell::Occupied } else { Cell::Free }
            }).collect();
            let g = OccupancyGrid::from_cells(w, h, 0.1, Pose2::default(), cells).unwrap();
            let df = DistanceField::compute(&g, ObstacleCells::Occupied);
            for (a, b) in df.distances().iter().zip(brute(&g)) {
                if b.is_infinite() { proptest::prop_assert!(a.is_infinite()); }
                else { proptest::prop_assert!((a - b).abs() <= 1e-5 * (1.0 + b), "{} vs {}", a, b); }
            }
        }
    }

    #[test]
    fn inflation_marks_disc() {
        let mut g = OccupancyGrid::new(11, 11, 0.1, Pose2::default(), Cell::Free).unwrap();
        g.set(5, 5, Cell::Occupied);
        let inf = inflate(&g, 0.2, ObstacleCells::Occupied).unwrap();
        assert_eq!(inf.counts().occupied, 13); // cells within 2 cells: 1 + 4 + 4 + 4
        assert!(inflate(&g, f64::NAN, ObstacleCells::Occupied).is_err());
    }
}
