//! What the A* navigator and DWA share: the static planning map of a scenario, global paths in
//! world coordinates, lidar points in the world frame, action selection, and the robot model
//! used to roll commands forward.

use nav_grid::{Cell, DistanceField, DistanceScratch, ObstacleCells, OccupancyGrid, Pose2};
use nav_sim::{Environment, Layout, SimConfig};

use crate::astar::{Astar, AstarConfig, PlanError};

/// Cell size of the planning map, metres (the scenarios' own planning resolution).
pub const PLAN_RES: f64 = 0.1;

/// How much less each further inflation of the planning ladder keeps ([`global_plan`]), metres.
pub const INFLATION_STEP: f64 = 0.05;

/// The static map of a scenario, inflated, ready for planning.
#[derive(Debug, Clone)]
pub struct StaticMap {
    /// Rasterised layout.
    pub grid: OccupancyGrid,
    /// Distance to the nearest static obstacle per cell, metres.
    pub dist: DistanceField,
    /// Free after inflation.
    pub free: Vec<bool>,
    /// Inflation radius used, metres.
    pub inflation: f64,
    cfg: AstarConfig,
}

impl StaticMap {
    /// Rasterises `layout` at [`PLAN_RES`] and inflates by `inflation` metres.
    pub fn new(layout: &Layout, inflation: f64, cfg: AstarConfig) -> Self {
        let grid = layout.rasterise(PLAN_RES);
        let dist = DistanceField::compute(&grid, ObstacleCells::Occupied);
        let free = dist.keeps_clearance(&grid, inflation);
        Self {
            grid,
            dist,
            free,
            inflation,
            cfg,
        }
    }

    /// Inflates the same rasterised layout by `inflation` metres instead (the distance field
    /// is kept, only the free mask is recomputed).
    pub fn reinflate(&mut self, inflation: f64) {
        self.free = self.dist.keeps_clearance(&self.grid, inflation);
        self.inflation = inflation;
    }

    /// Grid width in cells.
    pub fn width(&self) -> usize {
        self.grid.width()
    }

    /// Grid height in cells.
    pub fn height(&self) -> usize {
        self.grid.height()
    }

    /// The cell of world point `p`, clamped to the grid.
    pub fn cell(&self, p: [f64; 2]) -> (usize, usize) {
        let c = (p[0] / PLAN_RES)
            .floor()
            .clamp(0.0, self.width() as f64 - 1.0) as usize;
        let r = (p[1] / PLAN_RES)
            .floor()
            .clamp(0.0, self.height() as f64 - 1.0) as usize;
        (c, r)
    }

    /// The centre of cell `c`.
    pub fn centre(c: (usize, usize)) -> [f64; 2] {
        [(c.0 as f64 + 0.5) * PLAN_RES, (c.1 as f64 + 0.5) * PLAN_RES]
    }

    /// The free cell (in `free`) nearest to `c` within `max_cells` (breadth first), if any:
    /// a robot that drifted into the inflation zone still gets a path out.
    pub fn nearest_free(
        free: &[bool],
        w: usize,
        h: usize,
        c: (usize, usize),
        max_cells: usize,
    ) -> Option<(usize, usize)> {
        if free[c.1 * w + c.0] {
            return Some(c);
        }
        let mut best: Option<((usize, usize), usize)> = None;
        for r in 1..=max_cells as i64 {
            for dy in -r..=r {
                for dx in -r..=r {
                    if dx.abs() != r && dy.abs() != r {
                        continue;
                    }
                    let (x, y) = (c.0 as i64 + dx, c.1 as i64 + dy);
                    if x < 0 || y < 0 || x as usize >= w || y as usize >= h {
                        continue;
                    }
                    if free[y as usize * w + x as usize] {
                        let d2 = (dx * dx + dy * dy) as usize;
                        if best.is_none_or(|b| d2 < b.1) {
                            best = Some(((x as usize, y as usize), d2));
                        }
                    }
                }
            }
            if best.is_some() {
                return best.map(|b| b.0);
            }
        }
        None
    }

    /// A path from `from` to `to` (world points) through the cells of `free` (the inflated
    /// static map, possibly with costmap obstacles added), as world waypoints starting at
    /// `from` and ending at `to`.
    pub fn plan(
        &self,
        free: &[bool],
        from: [f64; 2],
        to: [f64; 2],
        smooth: bool,
    ) -> Result<Vec<[f64; 2]>, PlanError> {
        let (w, h) = (self.width(), self.height());
        let s = Self::nearest_free(free, w, h, self.cell(from), 10).ok_or(PlanError::Blocked {
            what: "start",
            x: self.cell(from).0,
            y: self.cell(from).1,
        })?;
        let g = Self::nearest_free(free, w, h, self.cell(to), 10).ok_or(PlanError::Blocked {
            what: "goal",
            x: self.cell(to).0,
            y: self.cell(to).1,
        })?;
        let mut astar = Astar::new(w, h, free.to_vec(), self.cfg);
        let path = astar.plan(s, g)?;
        let cells = if smooth {
            astar.smooth(&path)
        } else {
            path.cells
        };
        let mut pts = vec![from];
        pts.extend(cells.iter().skip(1).map(|&c| Self::centre(c)));
        if pts.len() >= 2 {
            pts.pop();
        }
        pts.push(to);
        Ok(pts)
    }
}

/// A global path in world waypoints, or why there is none.
pub type PathResult = Result<Vec<[f64; 2]>, PlanError>;

/// The start of an episode for a planner: the static map of `env`'s scenario, the goal, and
/// the global path from the start (or why there is none). The map is inflated by `radius +
/// margin`; when no path keeps that, by [`INFLATION_STEP`] less at a time down to `radius +
/// min_margin`, and the first inflation with a path is the map's (`StaticMap::inflation`):
/// a doorway narrower than the full inflation is passed at the most room it leaves, where
/// Nav2's planners pass it through the inflation layer's cost gradient. A path that exists at
/// `margin` is exactly the path of a single inflation.
pub fn global_plan(
    env: &dyn Environment,
    policy: &str,
    radius: f64,
    [margin, min_margin]: [f64; 2],
    cfg: AstarConfig,
    smooth: bool,
) -> nav_sim::Result<(StaticMap, [f64; 2], PathResult)> {
    let sc = env.scenario().ok_or_else(|| nav_sim::SimError::Policy {
        policy: policy.into(),
        reason: "reset() before the environment's reset()".into(),
    })?;
    let (from, to) = ([sc.start[0], sc.start[1]], sc.goal);
    let mut map = StaticMap::new(&sc.layout, radius + margin, cfg);
    let mut path = map.plan(&map.free, from, to, smooth);
    let mut m = margin;
    // Tenths of a millimetre absorb the rounding of repeated subtraction.
    while path.is_err() && m > min_margin + 1e-4 {
        m = (m - INFLATION_STEP).max(min_margin);
        map.reinflate(radius + m);
        path = map.plan(&map.free, from, to, smooth);
    }
    Ok((map, to, path))
}

/// The discrete action nearest to the command (v, ω), distances scaled by the limits
/// ([`SimConfig::nearest_action`]).
pub fn nearest_action(cfg: &SimConfig, v: f64, w: f64) -> usize {
    cfg.nearest_action(v, w)
}

pub use nav_sim::safety::{lidar_points, min_distance, rollout};

/// A Euclidean distance field of lidar points on a world-aligned square grid around the robot,
/// rebuilt each decision into the same buffers (DWA's clearance, MPPI's obstacle critic): a
/// lookup per trajectory pose instead of a loop over the points.
#[derive(Debug, Clone, Default)]
pub struct LidarField {
    field: Option<DistanceField>,
    scratch: DistanceScratch,
}

impl LidarField {
    /// The field of `pts` on a grid of `res`-metre cells reaching `reach` metres from `pos` in
    /// each axis (points outside are dropped). Distances are from cell centres, so they can
    /// overstate by up to half a cell diagonal.
    pub fn build(
        &mut self,
        pts: &[[f64; 2]],
        pos: [f64; 2],
        reach: f64,
        res: f64,
    ) -> &DistanceField {
        let n = ((2.0 * reach / res).ceil() as usize).max(4);
        let half = n as f64 * res / 2.0;
        let origin = Pose2::new(pos[0] - half, pos[1] - half, 0.0);
        let mut g = OccupancyGrid::new(n, n, res, origin, Cell::Free).expect("positive size");
        for p in pts {
            let (c, r) = (
                ((p[0] - origin.x) / res).floor(),
                ((p[1] - origin.y) / res).floor(),
            );
            if c >= 0.0 && r >= 0.0 && (c as usize) < n && (r as usize) < n {
                g.set(c as usize, r as usize, Cell::Occupied);
            }
        }
        let field = self
            .field
            .get_or_insert_with(|| DistanceField::compute(&g, ObstacleCells::Occupied));
        field.compute_into(&g, ObstacleCells::Occupied, &mut self.scratch);
        field
    }
}

/// The point `dist` metres ahead along the polyline `path` from its point nearest to `p`,
/// and the index of the segment the nearest point lies on (searching from `from_seg`).
pub fn lookahead_point(
    path: &[[f64; 2]],
    p: [f64; 2],
    from_seg: usize,
    dist: f64,
) -> ([f64; 2], usize) {
    if path.len() < 2 {
        return (path.first().copied().unwrap_or(p), 0);
    }
    let mut best = (f64::INFINITY, from_seg, 0.0);
    for i in from_seg.min(path.len() - 2)..path.len() - 1 {
        let (a, b) = (path[i], path[i + 1]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l2 = dx * dx + dy * dy;
        let t = if l2 > 0.0 {
            (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = [a[0] + t * dx, a[1] + t * dy];
        let d = (q[0] - p[0]).hypot(q[1] - p[1]);
        if d < best.0 - 1e-9 {
            best = (d, i, t);
        }
        // The path is followed forward: stop once the distance grows well past the best.
        if d > best.0 + 2.0 * dist + 1.0 {
            break;
        }
    }
    let (_, mut i, t) = best;
    let mut left = dist;
    let mut start = {
        let (a, b) = (path[i], path[i + 1]);
        [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
    };
    let seg = i;
    loop {
        let b = path[i + 1];
        let l = (b[0] - start[0]).hypot(b[1] - start[1]);
        if l >= left {
            let f = left / l.max(1e-12);
            return (
                [
                    start[0] + f * (b[0] - start[0]),
                    start[1] + f * (b[1] - start[1]),
                ],
                seg,
            );
        }
        left -= l;
        start = b;
        i += 1;
        if i + 1 >= path.len() {
            return (path[path.len() - 1], seg);
        }
    }
}
