//! Static layouts from map files (ROS, Moving AI) and the BARN worlds.

use super::families::walls;
use super::*;

/// The static geometry of a map file: occupied and unknown cells (the robot must not drive into
/// unknown space) merged into rectangles, so the collider count stays small. Runs of blocked
/// cells in a row are extended upwards while the rows above have the same run. Coordinates are
/// the map's own with its origin moved to (0, 0); the origin's yaw is ignored, as most ROS
/// consumers do. Returns (width, height, rectangles) in metres.
pub fn map_rects(path: &Path, movingai_resolution: f64) -> Result<(f64, f64, Vec<Rect>)> {
    let g = nav_grid::load_any_map(path, movingai_resolution)?;
    Ok(grid_rects(&g))
}

/// The static geometry of an occupancy grid, as [`map_rects`] makes it of a map file: blocked
/// (occupied or unknown) cells merged into rectangles, the grid's origin moved to (0, 0).
/// Returns (width, height, rectangles) in metres. Rasterising the result at the grid's own
/// resolution gives back the grid's blocked cells.
pub fn grid_rects(g: &nav_grid::OccupancyGrid) -> (f64, f64, Vec<Rect>) {
    let (w, h, res) = (g.width(), g.height(), g.resolution());
    let blocked = |c: usize, r: usize| g.cells()[r * w + c] != Cell::Free;
    // Open rectangles keyed by their column run: (c0, c1) -> first row.
    let mut open: std::collections::BTreeMap<(usize, usize), usize> = Default::default();
    let mut rects = Vec::new();
    let close = |c0: usize, c1: usize, r0: usize, r1: usize, rects: &mut Vec<Rect>| {
        rects.push(Rect::new(
            c0 as f64 * res,
            r0 as f64 * res,
            (c1 - c0) as f64 * res,
            (r1 - r0) as f64 * res,
        ));
    };
    for r in 0..=h {
        let mut runs = Vec::new();
        if r < h {
            let mut c = 0;
            while c < w {
                if blocked(c, r) {
                    let c0 = c;
                    while c < w && blocked(c, r) {
                        c += 1;
                    }
                    runs.push((c0, c));
                } else {
                    c += 1;
                }
            }
        }
        let keep: std::collections::BTreeSet<(usize, usize)> = runs.iter().copied().collect();
        let ended: Vec<((usize, usize), usize)> = open
            .iter()
            .filter(|(k, _)| !keep.contains(k))
            .map(|(k, v)| (*k, *v))
            .collect();
        for ((c0, c1), r0) in ended {
            open.remove(&(c0, c1));
            close(c0, c1, r0, r, &mut rects);
        }
        for run in runs {
            open.entry(run).or_insert(r);
        }
    }
    (w as f64 * res, h as f64 * res, rects)
}

/// The BARN data of a folder, parsed once per process (the CSV holds all 300 worlds).
pub(super) fn barn_data(dir: &Path) -> Result<std::sync::Arc<Vec<Vec<nav_grid::barn::Cylinder>>>> {
    use std::collections::HashMap;
    use std::sync::{Arc, Mutex, OnceLock};
    type Cache = Mutex<HashMap<std::path::PathBuf, Arc<Vec<Vec<nav_grid::barn::Cylinder>>>>>;
    static CACHE: OnceLock<Cache> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(d) = cache.lock().ok().and_then(|c| c.get(dir).cloned()) {
        return Ok(d);
    }
    let d = Arc::new(nav_grid::barn::load_cylinders(
        &dir.join("barn_cylinders.csv"),
    )?);
    if let Ok(mut c) = cache.lock() {
        c.insert(dir.to_path_buf(), Arc::clone(&d));
    }
    Ok(d)
}

/// World `seed` of the BARN benchmark: its cylinders as discs inside walls `margin` beyond the
/// field, the start and goal of the challenge's `run.py`, its 100 s limit and 1 m success
/// radius unless the family file says otherwise. Layout coordinates are the world frame shifted
/// so that the layout starts at (0, 0).
pub(super) fn barn_world(
    spec: &ScenarioSpec,
    b: &BarnSpec,
    seed: u64,
    robot_radius: f64,
) -> Result<Scenario> {
    use nav_grid::barn;
    let gen_err = |reason: String| SimError::Generation {
        family: spec.family.clone(),
        seed,
        reason,
    };
    if !Path::new(&b.data).join("barn_cylinders.csv").is_file() {
        return Err(SimError::Scenario {
            path: Path::new(&b.data).into(),
            reason: "no barn_cylinders.csv in this folder: set NAV_BARN_DATA to the BARN data \
                     folder (barn_cylinders.csv and path_files/, e.g. ../shared/data/barn) or \
                     point `[barn] data` of a family file at it"
                .into(),
        });
    }
    let worlds = barn_data(Path::new(&b.data))?;
    let cyl = worlds
        .get(seed as usize)
        .ok_or_else(|| gen_err(format!("BARN has worlds 0..{}", barn::WORLDS)))?;
    let path = barn::load_path(&Path::new(&b.data).join(format!("path_files/path_{seed}.npy")))?;
    let (start_w, goal_w) = (
        [barn::INIT_POSITION[0], barn::INIT_POSITION[1]],
        barn::goal(),
    );
    // Bounds: the field, the start and the goal, plus the margin.
    let (mut x0, mut x1, mut y0, mut y1) = (start_w[0], start_w[0], start_w[1], start_w[1]);
    for p in cyl.iter().map(|c| [c.x, c.y]).chain([goal_w]) {
        (x0, x1, y0, y1) = (x0.min(p[0]), x1.max(p[0]), y0.min(p[1]), y1.max(p[1]));
    }
    let wall = 0.2;
    let off = [b.margin + wall - x0, b.margin + wall - y0];
    let (w, h) = (
        x1 - x0 + 2.0 * (b.margin + wall),
        y1 - y0 + 2.0 * (b.margin + wall),
    );
    let discs: Vec<Disc> = cyl
        .iter()
        .map(|c| Disc {
            c: [c.x + off[0], c.y + off[1]],
            r: c.radius,
        })
        .collect();
    let layout = Layout::with_discs(w, h, walls(w, h), discs);
    let start = [
        start_w[0] + off[0],
        start_w[1] + off[1],
        barn::INIT_POSITION[2],
    ];
    let goal = [goal_w[0] + off[0], goal_w[1] + off[1]];
    let goal_radius = spec.task.goal_radius.unwrap_or(barn::GOAL_RADIUS);
    // Shortest path in the inflated static map to the success disc around the goal (the
    // episode ends on entering it, so that is what SPL compares with); a world our robot
    // cannot cross is still an episode (every method fails it): +inf, not an error.
    let (grid, _) = planning_grid(&layout, robot_radius);
    let shortest_path = match grid.world_to_cell(start[0], start[1]) {
        Some(s) if grid.is_free(s.0 as i64, s.1 as i64) => {
            let lens = path_lengths(&grid, s);
            let w = grid.width();
            (0..lens.len())
                .filter(|&i| {
                    let (x, y) = grid.cell_to_world(i % w, i / w);
                    (x - goal[0]).hypot(y - goal[1]) < goal_radius
                })
                .map(|i| lens[i])
                .fold(f64::INFINITY, f64::min)
        }
        _ => f64::INFINITY,
    };
    Ok(Scenario {
        family: spec.family.clone(),
        seed,
        layout,
        lanes: Vec::new(),
        start,
        goal,
        shortest_path,
        obstacles: spec.obstacles.clone(),
        timeout: Some(spec.task.timeout.unwrap_or(barn::TIME_LIMIT)),
        goal_radius: Some(goal_radius),
        reference_length: Some(barn::reference_length(&path)),
    })
}
