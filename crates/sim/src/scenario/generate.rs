//! Generating a scenario from a family and a seed: layout, lanes, start, goal, task variants.

use super::families::{factory, mall, office, warehouse};
use super::maps::barn_world;
use super::*;

impl Scenario {
    /// Generates seed `seed` of `spec`, with start and goal keeping `robot_radius` +
    /// `task.clearance` from obstacles and connected in the static map. Bounded: after 200
    /// tries without a valid pair it returns an error instead of looping.
    pub fn generate(spec: &ScenarioSpec, seed: u64, robot_radius: f64) -> Result<Self> {
        Self::generate_task(spec, seed, None, robot_radius)
    }

    /// Like [`Scenario::generate`], with task variant `task`: the static layout of `seed`, but
    /// start and goal drawn from a stream of their own for each `task` (training on many tasks
    /// per layout). `None` gives exactly `generate(spec, seed, ..)`.
    pub fn generate_task(
        spec: &ScenarioSpec,
        seed: u64,
        task: Option<u64>,
        robot_radius: f64,
    ) -> Result<Self> {
        let mut rng =
            ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_0000_0000_0000 ^ nav_core::fnv1a(&spec.family));
        let mut task_rng = task.map(|t| {
            let mut r = ChaCha8Rng::seed_from_u64(
                seed ^ 0x7A5C_0000_0000_0004 ^ nav_core::fnv1a(&spec.family),
            );
            r.set_stream(t);
            r
        });
        let (rects, lanes) = match spec.family.as_str() {
            "warehouse" => warehouse(
                spec,
                spec.warehouse
                    .as_ref()
                    .ok_or_else(|| cfg_err("warehouse", "missing"))?,
                &mut rng,
            ),
            "office" => office(
                spec,
                spec.office
                    .as_ref()
                    .ok_or_else(|| cfg_err("office", "missing"))?,
                &mut rng,
            ),
            "factory" => factory(
                spec,
                spec.factory
                    .as_ref()
                    .ok_or_else(|| cfg_err("factory", "missing"))?,
                &mut rng,
            ),
            "mall" => mall(
                spec,
                spec.mall
                    .as_ref()
                    .ok_or_else(|| cfg_err("mall", "missing"))?,
                &mut rng,
            ),
            "barn" => {
                let b = spec
                    .barn
                    .as_ref()
                    .ok_or_else(|| cfg_err("barn", "missing"))?;
                return barn_world(spec, b, seed, robot_radius);
            }
            "map" => {
                let m = spec.map.as_ref().ok_or_else(|| cfg_err("map", "missing"))?;
                let (w, h, rects) = map_rects(Path::new(&m.path), m.movingai_resolution)?;
                return Self::finish(
                    spec,
                    seed,
                    robot_radius,
                    Layout::new(w, h, rects),
                    Vec::new(),
                    task_rng.as_mut().unwrap_or(&mut rng),
                );
            }
            other => return Err(cfg_err("family", format!("unknown family `{other}`"))),
        };
        let layout = Layout::new(spec.width, spec.height, rects);
        Self::finish(
            spec,
            seed,
            robot_radius,
            layout,
            lanes,
            task_rng.as_mut().unwrap_or(&mut rng),
        )
    }

    fn finish(
        spec: &ScenarioSpec,
        seed: u64,
        robot_radius: f64,
        layout: Layout,
        lanes: Vec<[f64; 4]>,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self> {
        let (grid, _) = planning_grid(&layout, robot_radius + spec.task.clearance);
        let free: Vec<usize> = grid
            .cells()
            .iter()
            .enumerate()
            .filter(|(_, c)| **c == Cell::Free)
            .map(|(i, _)| i)
            .collect();
        let gen_err = |reason: String| SimError::Generation {
            family: spec.family.clone(),
            seed,
            reason,
        };
        if free.is_empty() {
            return Err(gen_err(
                "no free space for the robot (obstacles too dense or clearance too large)".into(),
            ));
        }
        let w = grid.width();
        // The raster is 0.1 m: confirm clearances against the exact geometry.
        let need = robot_radius + spec.task.clearance;
        for _ in 0..200 {
            let s = free[rng.random_range(0..free.len())];
            let (sx, sy) = grid.cell_to_world(s % w, s / w);
            if layout.distance([sx, sy], need + 0.1) < need {
                continue;
            }
            let lens = path_lengths(&grid, (s % w, s / w));
            let cands: Vec<usize> = free
                .iter()
                .copied()
                .filter(|&g| {
                    let (gx, gy) = grid.cell_to_world(g % w, g / w);
                    let d = ((gx - sx).powi(2) + (gy - sy).powi(2)).sqrt();
                    d >= spec.task.distance[0]
                        && d <= spec.task.distance[1]
                        && lens[g].is_finite()
                        && layout.distance([gx, gy], need + 0.1) >= need
                })
                .collect();
            if cands.is_empty() {
                continue;
            }
            let g = cands[rng.random_range(0..cands.len())];
            let (gx, gy) = grid.cell_to_world(g % w, g / w);
            let heading = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            return Ok(Self {
                family: spec.family.clone(),
                seed,
                layout,
                lanes,
                start: [sx, sy, heading],
                goal: [gx, gy],
                shortest_path: lens[g],
                obstacles: spec.obstacles.clone(),
                timeout: spec.task.timeout,
                goal_radius: spec.task.goal_radius,
                reference_length: None,
            });
        }
        Err(gen_err(format!(
            "no reachable start/goal pair {:?} m apart after 200 tries",
            spec.task.distance
        )))
    }
}
