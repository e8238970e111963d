//! Guidance from the static map (`[sim.guidance]`): a geodesic distance field to the goal,
//! computed once per episode on the layout's static geometry (walls, shelves, machines; never
//! the moving obstacles), and what the agent may read from it.
//!
//! The field is what the A* baseline plans on (the static map and the goal), so giving it to
//! the learned planner keeps the comparison fair (DESIGN.md, "the learned planner may use what
//! the A* baseline uses"). Two uses, each a config key:
//! - `progress = "geodesic"`: R_dist = φ(p_{t−1}) − φ(p_t) with φ the field instead of the
//!   Euclidean goal distance. This is potential-based shaping (Ng, Harada & Russell 1999), so it
//!   keeps the optimal policy, but it stops punishing every detour round a shelf block;
//! - `mode = "waypoint"`: the goal channel of the local map and the bearing of the
//!   low-dimensional state point at a waypoint `lookahead` metres down the field (the goal
//!   itself once it is nearer), and the distance value is φ, as a pure-pursuit follower of an
//!   A* path sees its carrot.
//!
//! The field is a Dijkstra over the 0.1 m raster of the layout ([`crate::geometry::PLAN_RES`]),
//! 8-connected without corner cutting, through cells whose clearance is at least the robot
//! radius. A step into a cell whose clearance `c` is under `radius + inflation` costs
//! `1 + wall_cost · (radius + inflation − c) / inflation` times its length, so the field's
//! shortest paths keep to the middle of aisles like an inflated costmap. Values are metres
//! (weighted near walls), read with bilinear interpolation between cell centres.

use nav_grid::{Cell, DistanceField, ObstacleCells};

use crate::error::{Result, check_ranges};
use crate::geometry::Layout;
use crate::geometry::PLAN_RES;

/// What the observation's goal inputs point at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GuidanceMode {
    /// The goal itself: goal channel at the goal, bearing to the goal, Euclidean distance
    /// (the paper's observation).
    None,
    /// A waypoint `lookahead` metres down the geodesic field; the distance value is geodesic.
    Waypoint,
    /// As the paper's goal channel, with the field's descent path from the robot drawn in it
    /// (up to `path_length` metres); the bearing is the waypoint's and the distance geodesic,
    /// as with `waypoint`.
    Path,
}

/// How R_dist measures progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProgressMeasure {
    /// Decrease of the straight-line goal distance (the paper's eq. 4).
    Euclidean,
    /// Decrease of the geodesic field (potential-based shaping).
    Geodesic,
}

/// `[sim.guidance]`: static-map guidance of the learned planner.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GuidanceConfig {
    /// Goal inputs of the observation (`none`: the paper's; `waypoint`).
    pub mode: GuidanceMode,
    /// Progress measure of R_dist (`euclidean`: the paper's; `geodesic`).
    pub progress: ProgressMeasure,
    /// Waypoint distance from the robot along the field, metres (1.5).
    pub lookahead: f64,
    /// Length of the path drawn in the goal channel with `mode = "path"`, metres (absent: 3).
    #[serde(default = "default_path_length")]
    pub path_length: f64,
    /// Band beyond the robot radius where the field's step cost rises, metres (0.2).
    pub inflation: f64,
    /// Extra step cost at the inner edge of the band (0 = plain geodesic distance).
    pub wall_cost: f64,
}

fn default_path_length() -> f64 {
    3.0
}

impl Default for GuidanceConfig {
    /// No guidance (the paper's observation and reward): what a configuration written before
    /// this section existed means.
    fn default() -> Self {
        Self {
            mode: GuidanceMode::None,
            progress: ProgressMeasure::Euclidean,
            lookahead: 1.5,
            path_length: default_path_length(),
            inflation: 0.2,
            wall_cost: 4.0,
        }
    }
}

impl GuidanceConfig {
    /// Range checks; errors name `prefix.<field>`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        check_ranges(
            prefix,
            &[
                ("lookahead", self.lookahead, 0.1, 100.0, ""),
                ("path_length", self.path_length, 0.0, 100.0, ""),
                ("inflation", self.inflation, 0.0, 10.0, ""),
                ("wall_cost", self.wall_cost, 0.0, 1000.0, ""),
            ],
        )
    }

    /// Whether an episode needs the geodesic field.
    pub fn needs_field(&self) -> bool {
        self.mode != GuidanceMode::None || self.progress == ProgressMeasure::Geodesic
    }
}

/// The geodesic distance field to one goal over a layout's static geometry.
#[derive(Debug, Clone)]
pub struct GeodesicField {
    width: usize,
    height: usize,
    res: f64,
    goal: [f64; 2],
    /// Per cell (row-major, row 0 at y = 0): field value, `f64::INFINITY` where unreachable
    /// or blocked.
    dist: Vec<f64>,
}

/// The 8-neighbourhood offsets (col, row) of the planning grids, straight steps first.
pub(crate) const NEIGHBOURS: [(i64, i64); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

impl GeodesicField {
    /// The field of `goal` (world metres) on `layout` for a robot of `radius` metres.
    pub fn compute(layout: &Layout, goal: [f64; 2], radius: f64, cfg: &GuidanceConfig) -> Self {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        let grid = layout.rasterise(PLAN_RES);
        let clearance = DistanceField::compute(&grid, ObstacleCells::Occupied);
        let (w, h, res) = (grid.width(), grid.height(), PLAN_RES);
        let band = radius + cfg.inflation;
        let factor: Vec<f64> = clearance
            .distances()
            .iter()
            .zip(grid.cells())
            .map(|(&c, &cell)| {
                let c = f64::from(c);
                if cell == Cell::Occupied || c < radius {
                    f64::INFINITY
                } else if c >= band || cfg.inflation <= 0.0 {
                    1.0
                } else {
                    1.0 + cfg.wall_cost * (band - c) / cfg.inflation
                }
            })
            .collect();
        let mut dist = vec![f64::INFINITY; w * h];
        let mut heap = BinaryHeap::new();
        let gc = ((goal[0] / res).floor() as i64).clamp(0, w as i64 - 1) as usize;
        let gr = ((goal[1] / res).floor() as i64).clamp(0, h as i64 - 1) as usize;
        let g = gr * w + gc;
        dist[g] = 0.0;
        // Keys in integer micrometres so the heap holds an Ord value.
        heap.push(Reverse((0u64, g)));
        let passable = |c: i64, r: i64| -> bool {
            c >= 0
                && r >= 0
                && (c as usize) < w
                && (r as usize) < h
                && factor[r as usize * w + c as usize].is_finite()
        };
        while let Some(Reverse((_, i))) = heap.pop() {
            let d = dist[i];
            let (c, r) = ((i % w) as i64, (i / w) as i64);
            for (dx, dy) in NEIGHBOURS {
                let (nc, nr) = (c + dx, r + dy);
                if !passable(nc, nr) {
                    continue;
                }
                let diagonal = dx != 0 && dy != 0;
                if diagonal && !(passable(c + dx, r) && passable(c, r + dy)) {
                    continue;
                }
                let j = nr as usize * w + nc as usize;
                let len = if diagonal {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                } * res;
                let nd = d + len * 0.5 * (factor[i].min(1e6) + factor[j]);
                if nd < dist[j] - 1e-12 {
                    dist[j] = nd;
                    heap.push(Reverse(((nd * 1e6) as u64, j)));
                }
            }
        }
        Self {
            width: w,
            height: h,
            res,
            goal,
            dist,
        }
    }

    /// The goal the field leads to.
    pub fn goal(&self) -> [f64; 2] {
        self.goal
    }

    fn cell(&self, c: i64, r: i64) -> f64 {
        if c < 0 || r < 0 || c as usize >= self.width || r as usize >= self.height {
            f64::INFINITY
        } else {
            self.dist[r as usize * self.width + c as usize]
        }
    }

    fn centre(&self, c: i64, r: i64) -> [f64; 2] {
        [(c as f64 + 0.5) * self.res, (r as f64 + 0.5) * self.res]
    }

    /// The field at world point `p`, metres: bilinear between the four surrounding cell
    /// centres that are reachable; where none is, the nearest reachable cell within 0.5 m plus
    /// the straight distance to it; else the straight distance to the goal plus 100 m.
    pub fn value(&self, p: [f64; 2]) -> f64 {
        let gx = p[0] / self.res - 0.5;
        let gy = p[1] / self.res - 0.5;
        let (c0, r0) = (gx.floor() as i64, gy.floor() as i64);
        let (fx, fy) = (gx - c0 as f64, gy - r0 as f64);
        let (mut acc, mut wsum) = (0.0, 0.0);
        for (dc, dr, wt) in [
            (0, 0, (1.0 - fx) * (1.0 - fy)),
            (1, 0, fx * (1.0 - fy)),
            (0, 1, (1.0 - fx) * fy),
            (1, 1, fx * fy),
        ] {
            let v = self.cell(c0 + dc, r0 + dr);
            if v.is_finite() && wt > 0.0 {
                acc += wt * v;
                wsum += wt;
            }
        }
        if wsum > 1e-9 {
            return acc / wsum;
        }
        match self.nearest_reachable(p, 5) {
            Some((c, r)) => {
                let q = self.centre(c, r);
                self.cell(c, r) + ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt()
            }
            None => ((self.goal[0] - p[0]).powi(2) + (self.goal[1] - p[1]).powi(2)).sqrt() + 100.0,
        }
    }

    /// The reachable cell nearest to `p` within `rings` cells, if any.
    fn nearest_reachable(&self, p: [f64; 2], rings: i64) -> Option<(i64, i64)> {
        let (c0, r0) = (
            (p[0] / self.res).floor() as i64,
            (p[1] / self.res).floor() as i64,
        );
        let mut best: Option<((i64, i64), f64)> = None;
        for dr in -rings..=rings {
            for dc in -rings..=rings {
                let (c, r) = (c0 + dc, r0 + dr);
                if self.cell(c, r).is_finite() {
                    let q = self.centre(c, r);
                    let d = (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2);
                    if best.is_none_or(|(_, bd)| d < bd) {
                        best = Some(((c, r), d));
                    }
                }
            }
        }
        best.map(|(c, _)| c)
    }

    /// The field's steepest-descent chain from `p` as cell centres, into `out` (cleared
    /// first): it stops after `length` metres of chain, at the goal (which it then ends with)
    /// or where no neighbour is lower.
    pub fn descent(&self, p: [f64; 2], length: f64, out: &mut Vec<[f64; 2]>) {
        out.clear();
        let Some((mut c, mut r)) = self.nearest_reachable(p, 5) else {
            return;
        };
        let mut len = 0.0;
        let max_steps = (2.0 * length / self.res).ceil() as usize + 2;
        for _ in 0..max_steps {
            if self.cell(c, r) <= 0.0 {
                out.push(self.goal);
                return;
            }
            out.push(self.centre(c, r));
            let Some((nc, nr)) = self.lower_neighbour(c, r) else {
                return;
            };
            len += if nc != c && nr != r {
                std::f64::consts::SQRT_2
            } else {
                1.0
            } * self.res;
            (c, r) = (nc, nr);
            if len > length {
                return;
            }
        }
    }

    /// The lowest 8-neighbour of cell (c, r) below its own value (no corner cutting).
    fn lower_neighbour(&self, c: i64, r: i64) -> Option<(i64, i64)> {
        let mut next = None;
        let mut best = self.cell(c, r);
        for (dx, dy) in NEIGHBOURS {
            let v = self.cell(c + dx, r + dy);
            let diagonal = dx != 0 && dy != 0;
            if diagonal && !(self.cell(c + dx, r).is_finite() && self.cell(c, r + dy).is_finite()) {
                continue;
            }
            if v < best {
                best = v;
                next = Some((c + dx, r + dy));
            }
        }
        next
    }

    /// The point `lookahead` metres (straight-line, from `p`) down the field's steepest
    /// descent from `p`, or the goal when the descent reaches it first. Where `p` has no
    /// reachable cell nearby, the goal.
    pub fn waypoint(&self, p: [f64; 2], lookahead: f64) -> [f64; 2] {
        let Some((mut c, mut r)) = self.nearest_reachable(p, 5) else {
            return self.goal;
        };
        let max_steps = (4.0 * lookahead / self.res).ceil() as usize + 8;
        for _ in 0..max_steps {
            let here = self.cell(c, r);
            if here <= 0.0 {
                return self.goal;
            }
            let mut next = None;
            let mut best = here;
            for (dx, dy) in NEIGHBOURS {
                let v = self.cell(c + dx, r + dy);
                let diagonal = dx != 0 && dy != 0;
                if diagonal
                    && !(self.cell(c + dx, r).is_finite() && self.cell(c, r + dy).is_finite())
                {
                    continue;
                }
                if v < best {
                    best = v;
                    next = Some((c + dx, r + dy));
                }
            }
            let Some((nc, nr)) = next else {
                return self.goal;
            };
            (c, r) = (nc, nr);
            if self.cell(c, r) <= 0.0 {
                return self.goal;
            }
            let q = self.centre(c, r);
            if ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt() >= lookahead {
                return q;
            }
        }
        self.centre(c, r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Rect;

    fn cfg(wall_cost: f64) -> GuidanceConfig {
        GuidanceConfig {
            mode: GuidanceMode::Waypoint,
            progress: ProgressMeasure::Geodesic,
            wall_cost,
            ..GuidanceConfig::default()
        }
    }

    /// A 10 x 6 m room with a wall from y = 0 to y = 4 at x = 5: the way from (2, 1) to (8, 1)
    /// goes over the top of the wall.
    fn walled() -> Layout {
        let mut rects = vec![
            Rect::new(0.0, 0.0, 10.0, 0.2),
            Rect::new(0.0, 5.8, 10.0, 0.2),
            Rect::new(0.0, 0.0, 0.2, 6.0),
            Rect::new(9.8, 0.0, 0.2, 6.0),
        ];
        rects.push(Rect::new(4.9, 0.0, 0.2, 4.0));
        Layout::new(10.0, 6.0, rects)
    }

    #[test]
    fn open_room_field_is_the_straight_distance() {
        let layout = Layout::new(10.0, 10.0, Vec::new());
        let f = GeodesicField::compute(&layout, [5.05, 5.05], 0.25, &cfg(0.0));
        // Octile distance on the 0.1 m grid along an axis equals the Euclidean one.
        let v = f.value([8.05, 5.05]);
        assert!((v - 3.0).abs() < 1e-6, "{v}");
        assert!(f.value([5.05, 5.05]).abs() < 1e-9);
        // Diagonal: octile = Euclidean on the 45° line.
        let d = f.value([7.05, 7.05]);
        assert!((d - 2.0 * std::f64::consts::SQRT_2).abs() < 1e-6, "{d}");
    }

    #[test]
    fn field_goes_round_walls_and_waypoint_leads_there() {
        let layout = walled();
        let f = GeodesicField::compute(&layout, [8.0, 1.0], 0.25, &cfg(0.0));
        let v = f.value([2.0, 1.0]);
        // Round the wall's top corners (4.65, 4.25) and (5.35, 4.25): 4.19 + 0.70 + 4.19 =
        // 9.08 m in the plane (the straight line is 6 m); the 8-connected grid is a little
        // longer.
        assert!(v > 9.08 && v < 9.5, "{v}");
        // The waypoint from (2, 1) heads up-right towards the gap, not into the wall.
        let wp = f.waypoint([2.0, 1.0], 1.5);
        assert!(wp[1] > 1.5, "{wp:?}");
        let dist = ((wp[0] - 2.0).powi(2) + (wp[1] - 1.0).powi(2)).sqrt();
        assert!((1.5..1.7).contains(&dist), "{dist}");
        // Near the goal the waypoint is the goal.
        assert_eq!(f.waypoint([7.5, 1.0], 1.5), [8.0, 1.0]);
        // Values decrease along the waypoint chain.
        let mut p = [2.0, 1.0];
        for _ in 0..20 {
            let q = f.waypoint(p, 0.5);
            assert!(f.value(q) < f.value(p), "{p:?} -> {q:?}");
            p = q;
            if p == [8.0, 1.0] {
                break;
            }
        }
        assert_eq!(p, [8.0, 1.0]);
    }

    #[test]
    fn wall_cost_raises_values_near_walls_only() {
        let layout = walled();
        let plain = GeodesicField::compute(&layout, [8.0, 1.0], 0.25, &cfg(0.0));
        let costly = GeodesicField::compute(&layout, [8.0, 1.0], 0.25, &cfg(4.0));
        // Far from walls the first metre costs the same.
        let (a, b) = (plain.value([8.0, 2.0]), costly.value([8.0, 2.0]));
        assert!((a - b).abs() < 1e-6, "{a} {b}");
        // Next to a wall, stepping in costs more.
        assert!(costly.value([5.45, 1.0]) > plain.value([5.45, 1.0]));
        // Inside a wall there is no cell, but the value is finite (nearest reachable cell).
        assert!(costly.value([4.95, 2.0]).is_finite());
    }

    #[test]
    fn validation_names_the_key() {
        let c = GuidanceConfig {
            lookahead: f64::NAN,
            ..GuidanceConfig::default()
        };
        let e = c.validate("sim.guidance").unwrap_err().to_string();
        assert!(e.contains("sim.guidance.lookahead"), "{e}");
    }
}
