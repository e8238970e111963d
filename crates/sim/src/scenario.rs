//! Scenario families (TOML files in `scenarios/`), their seeded layout generators, and start /
//! goal sampling with reachability in the inflated static map.
//!
//! A family file names a `family` (warehouse, office, factory, mall) and holds that family's
//! table, the moving obstacles and the task. Seed `n` of a family always gives the same layout,
//! start, goal and initial obstacles. Warehouse seeds split as in the paper's 500 layouts:
//! 0..350 train, 350..400 validation, 400..500 test (see [`Split`]).

use std::path::Path;

use nav_grid::{Cell, DistanceField, ObstacleCells, OccupancyGrid};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Result, SimError, cfg_err};
use crate::geometry::{Disc, Layout, Rect};

/// Layout knobs of the warehouse family.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WarehouseSpec {
    /// Depth of a shelf block across the aisle, metres.
    pub shelf_depth: f64,
    /// Mean length of a shelf block, metres (varied ±25 % per block).
    pub shelf_length: f64,
    /// Width of the aisles between shelf rows, metres.
    pub aisle_width: f64,
    /// Width of the cross aisles between blocks of a row, metres.
    pub cross_aisle_width: f64,
    /// Free loading zone along the left wall, metres.
    pub loading_zone: f64,
    /// Probability that a shelf block is left out (layout variety).
    pub gap_probability: f64,
}

/// Layout knobs of the office family.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OfficeSpec {
    /// Room side, metres.
    pub room_size: f64,
    /// Width of the central corridor, metres.
    pub corridor_width: f64,
    /// Door gap width, metres.
    pub door_width: f64,
    /// Wall thickness, metres.
    pub wall_thickness: f64,
}

/// Layout knobs of the factory family.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FactorySpec {
    /// Number of machines.
    pub machines: usize,
    /// Machine size range [min, max] per side, metres.
    pub machine_size: [f64; 2],
    /// Width of the AGV lanes kept free between machine rows, metres.
    pub lane_width: f64,
}

/// Layout knobs of the mall family.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MallSpec {
    /// Pillars in the hall.
    pub pillars: usize,
    /// Pillar side, metres.
    pub pillar_size: f64,
    /// Depth of the shop fronts along the top and bottom walls, metres.
    pub shop_depth: f64,
}

/// A static layout read from a map file (family = map).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapSpec {
    /// A ROS map YAML or a Moving AI `.map`, relative to the family file's folder or absolute.
    pub path: String,
    /// Metres per cell for Moving AI maps (ROS maps carry their own resolution).
    pub movingai_resolution: f64,
}

/// The BARN benchmark's static worlds (family = barn): seed `i` is `world_i` of the challenge,
/// its cylinders as discs, start and goal where the challenge's `run.py` puts them
/// ([`nav_grid::barn`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BarnSpec {
    /// Folder holding `barn_cylinders.csv` and `path_files/` (relative to the family file's
    /// folder, or absolute). The built-in `barn` family reads `NAV_BARN_DATA` if set, else
    /// `../shared/data/barn` from the working directory.
    pub data: String,
    /// Free space kept around the cylinder field, metres (Gazebo's world has no walls; ours
    /// ends this far beyond the outermost cylinders, at a wall).
    pub margin: f64,
}

/// The pedestrians' motion model.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PedestrianModel {
    /// Weakly reactive walkers (the default, every result since 2026-12-12): the velocity is set
    /// each step to the preferred walking velocity plus a push from people and the robot of at
    /// most 0.6 m/s. A walker faster than that overcomes the push and walks into a robot that
    /// stands still (a robot that never moves is hit in 63 % of the crowded mall's episodes and
    /// 12 % of the warehouse's), so the planner must keep out of people's way, as with the
    /// robot invisible to the humans of CrowdNav (Chen et al. 2019).
    #[default]
    Repulsion,
    /// The social force model of Helbing and Molnár (1995, Phys. Rev. E 51, 4282) with its
    /// published parameters (see [`crate::world::social_force`]): each pedestrian accelerates
    /// towards its preferred walking velocity with relaxation time τ = 0.5 s and is repelled by
    /// other people and by the robot (treated as another body) with the exponential potential
    /// V₀ e^(−b/σ), V₀ = 2.1 m²/s², σ = 0.3 m, weighted by 0.5 outside its 200° field of view.
    /// People slow down before a robot that stands in their way and cannot stop at once, so a
    /// robot that cuts in closer than their stopping distance is still hit. A robot that never
    /// moves is hit in none of the 100 test episodes of the warehouse, factory or mall.
    SocialForce,
}

/// Moving obstacles.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// Pedestrians (discs walking between random waypoints).
    pub pedestrians: usize,
    /// Pedestrian radius, metres.
    pub pedestrian_radius: f64,
    /// Pedestrian preferred speed range [min, max], m/s.
    pub pedestrian_speed: [f64; 2],
    /// Probability of pausing (1-3 s) on reaching a waypoint.
    pub pause_probability: f64,
    /// How pedestrians move and react to the robot (`"repulsion"`, the default, or
    /// `"social_force"`); see [`PedestrianModel`].
    #[serde(default)]
    pub pedestrian_model: PedestrianModel,
    /// Vehicles (forklifts, AGVs: boxes shuttling along lanes).
    pub vehicles: usize,
    /// Vehicle size [length, width], metres.
    pub vehicle_size: [f64; 2],
    /// Vehicle speed, m/s.
    pub vehicle_speed: f64,
}

/// The navigation task.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// Start-goal distance range [min, max], metres (8-14 as DESIGN.md).
    pub distance: [f64; 2],
    /// Extra clearance beyond the robot radius for start and goal, metres.
    pub clearance: f64,
    /// The family's own time limit, seconds, replacing `sim.episode.timeout` (BARN: 100 s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timeout: Option<f64>,
    /// The family's own success radius, metres, replacing `sim.episode.goal_radius` (BARN: 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_radius: Option<f64>,
}

/// Seed ranges of the train / validation / test split.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Split {
    /// Training layouts: seeds 0..train.
    pub train: u64,
    /// Validation layouts: the next `val` seeds.
    pub val: u64,
    /// Test layouts: the next `test` seeds.
    pub test: u64,
}

/// Which part of a family's seeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Subset {
    /// Training seeds.
    Train,
    /// Validation seeds.
    Val,
    /// Test seeds.
    Test,
}

impl Split {
    /// The seeds of `subset`.
    pub fn seeds(&self, subset: Subset) -> std::ops::Range<u64> {
        match subset {
            Subset::Train => 0..self.train,
            Subset::Val => self.train..self.train + self.val,
            Subset::Test => self.train + self.val..self.train + self.val + self.test,
        }
    }
}

/// A scenario family as written in `scenarios/<name>.toml`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    /// Family: warehouse, office, factory or mall.
    pub family: String,
    /// World width, metres.
    pub width: f64,
    /// World height, metres.
    pub height: f64,
    /// Warehouse layout (family = warehouse).
    pub warehouse: Option<WarehouseSpec>,
    /// Office layout (family = office).
    pub office: Option<OfficeSpec>,
    /// Factory layout (family = factory).
    pub factory: Option<FactorySpec>,
    /// Mall layout (family = mall).
    pub mall: Option<MallSpec>,
    /// Map file (family = map); `width` and `height` are then taken from the map.
    pub map: Option<MapSpec>,
    /// BARN worlds (family = barn); `width` and `height` are then taken from the data.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub barn: Option<BarnSpec>,
    /// Moving obstacles.
    pub obstacles: ObstacleSpec,
    /// Start and goal.
    pub task: TaskSpec,
    /// Seed split.
    pub split: Split,
}

/// The built-in families (the files of `scenarios/`, embedded so every command works anywhere).
pub const BUILTIN: &[(&str, &str)] = &[
    ("warehouse", include_str!("../scenarios/warehouse.toml")),
    ("office", include_str!("../scenarios/office.toml")),
    ("factory", include_str!("../scenarios/factory.toml")),
    ("mall", include_str!("../scenarios/mall.toml")),
    ("barn", include_str!("../scenarios/barn.toml")),
];

impl ScenarioSpec {
    /// Parses a family file's text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let spec: Self = toml::from_str(text).map_err(|e| SimError::Scenario {
            path: path.into(),
            reason: e.to_string(),
        })?;
        spec.validate().map_err(|e| match e {
            SimError::Config { key, reason } => SimError::Scenario {
                path: path.into(),
                reason: format!("field `{key}`: {reason}"),
            },
            other => other,
        })?;
        Ok(spec)
    }

    /// Loads a family by built-in name (`warehouse`, ...) or from a `.toml` path.
    pub fn load(name_or_path: &str) -> Result<Self> {
        if let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            let mut spec = Self::parse(text, Path::new(&format!("<builtin {name_or_path}>")))?;
            if let (Some(b), Some(dir)) = (spec.barn.as_mut(), std::env::var_os("NAV_BARN_DATA")) {
                b.data = Path::new(&dir).display().to_string();
            }
            return Ok(spec);
        }
        let path = Path::new(name_or_path);
        let text = std::fs::read_to_string(path).map_err(|err| SimError::Io {
            path: path.into(),
            err,
        })?;
        let mut spec = Self::parse(&text, path)?;
        // Map and data paths are relative to the family file's folder.
        let rel = |p: &mut String| {
            if Path::new(p.as_str()).is_relative() {
                *p = path
                    .parent()
                    .unwrap_or(Path::new("."))
                    .join(p.as_str())
                    .display()
                    .to_string();
            }
        };
        if let Some(m) = spec.map.as_mut() {
            rel(&mut m.path);
        }
        if let Some(b) = spec.barn.as_mut() {
            rel(&mut b.data);
        }
        Ok(spec)
    }

    /// A `map` family for a map file, with the moving obstacles and task of `template`
    /// (how `nav generalize --maps DIR` turns any folder of maps into test scenarios).
    pub fn from_map(map: &Path, template: &ScenarioSpec) -> Self {
        Self {
            family: "map".into(),
            width: 5.0,
            height: 5.0,
            warehouse: None,
            office: None,
            factory: None,
            mall: None,
            barn: None,
            map: Some(MapSpec {
                path: map.display().to_string(),
                movingai_resolution: 1.0,
            }),
            obstacles: template.obstacles.clone(),
            task: template.task.clone(),
            split: Split {
                train: 0,
                val: 0,
                test: 100,
            },
        }
    }

    /// Range checks of every field; errors name the field.
    pub fn validate(&self) -> Result<()> {
        let pos = |k: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(cfg_err(k, format!("{v} must be positive and finite")))
            }
        };
        if !["warehouse", "office", "factory", "mall", "map", "barn"]
            .contains(&self.family.as_str())
        {
            return Err(cfg_err(
                "family",
                format!(
                    "unknown family `{}` (warehouse, office, factory, mall, map, barn)",
                    self.family
                ),
            ));
        }
        if let Some(b) = &self.barn
            && !(b.margin.is_finite() && (0.0..=20.0).contains(&b.margin))
        {
            return Err(cfg_err(
                "barn.margin",
                format!("{} m must be in 0..=20", b.margin),
            ));
        }
        for (k, v) in [
            ("task.timeout", self.task.timeout),
            ("task.goal_radius", self.task.goal_radius),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err(cfg_err(k, format!("{v} must be positive and finite")));
            }
        }
        if let Some(m) = &self.map {
            pos("map.movingai_resolution", m.movingai_resolution)?;
        }
        for (k, v) in [("width", self.width), ("height", self.height)] {
            if !(v.is_finite() && (5.0..=500.0).contains(&v)) {
                return Err(cfg_err(k, format!("{v} m must be in 5..=500")));
            }
        }
        let present = match self.family.as_str() {
            "warehouse" => self.warehouse.is_some(),
            "office" => self.office.is_some(),
            "factory" => self.factory.is_some(),
            "map" => self.map.is_some(),
            "barn" => self.barn.is_some(),
            _ => self.mall.is_some(),
        };
        if !present {
            return Err(cfg_err(
                self.family.clone(),
                format!("family `{}` needs a [{}] table", self.family, self.family),
            ));
        }
        let pos = |k: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(cfg_err(k, format!("{v} must be positive and finite")))
            }
        };
        if let Some(w) = &self.warehouse {
            pos("warehouse.shelf_depth", w.shelf_depth)?;
            pos("warehouse.shelf_length", w.shelf_length)?;
            pos("warehouse.aisle_width", w.aisle_width)?;
            pos("warehouse.cross_aisle_width", w.cross_aisle_width)?;
            if !(w.loading_zone.is_finite()
                && w.loading_zone >= 0.0
                && w.loading_zone < self.width / 2.0)
            {
                return Err(cfg_err(
                    "warehouse.loading_zone",
                    "must be in [0, width / 2)",
                ));
            }
            if !(0.0..1.0).contains(&w.gap_probability) {
                return Err(cfg_err("warehouse.gap_probability", "must be in [0, 1)"));
            }
        }
        if let Some(o) = &self.office {
            pos("office.room_size", o.room_size)?;
            pos("office.corridor_width", o.corridor_width)?;
            pos("office.door_width", o.door_width)?;
            pos("office.wall_thickness", o.wall_thickness)?;
            if o.door_width >= o.room_size {
                return Err(cfg_err(
                    "office.door_width",
                    "must be smaller than room_size",
                ));
            }
        }
        if let Some(f) = &self.factory {
            pos("factory.lane_width", f.lane_width)?;
            if !(f.machine_size[0] > 0.0
                && f.machine_size[0] <= f.machine_size[1]
                && f.machine_size[1].is_finite())
            {
                return Err(cfg_err(
                    "factory.machine_size",
                    "must be [min, max] with 0 < min <= max",
                ));
            }
        }
        if let Some(m) = &self.mall {
            pos("mall.pillar_size", m.pillar_size)?;
            pos("mall.shop_depth", m.shop_depth)?;
        }
        let o = &self.obstacles;
        pos("obstacles.pedestrian_radius", o.pedestrian_radius)?;
        if !(o.pedestrian_speed[0] >= 0.0
            && o.pedestrian_speed[0] <= o.pedestrian_speed[1]
            && o.pedestrian_speed[1].is_finite())
        {
            return Err(cfg_err(
                "obstacles.pedestrian_speed",
                "must be [min, max] with 0 <= min <= max",
            ));
        }
        if !(0.0..=1.0).contains(&o.pause_probability) {
            return Err(cfg_err("obstacles.pause_probability", "must be in [0, 1]"));
        }
        pos("obstacles.vehicle_speed", o.vehicle_speed)?;
        pos(
            "obstacles.vehicle_size",
            o.vehicle_size[0].min(o.vehicle_size[1]),
        )?;
        if o.pedestrians > 500 || o.vehicles > 100 {
            return Err(cfg_err(
                "obstacles",
                "at most 500 pedestrians and 100 vehicles",
            ));
        }
        let t = &self.task;
        if !(t.distance[0] > 0.0 && t.distance[0] <= t.distance[1] && t.distance[1].is_finite()) {
            return Err(cfg_err(
                "task.distance",
                "must be [min, max] with 0 < min <= max",
            ));
        }
        if !(t.clearance.is_finite() && t.clearance >= 0.0) {
            return Err(cfg_err("task.clearance", "must be finite and non-negative"));
        }
        Ok(())
    }
}

/// A generated scenario: the static layout, the lanes vehicles may use, start and goal.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Family name.
    pub family: String,
    /// Seed it was generated from.
    pub seed: u64,
    /// Static geometry.
    pub layout: Layout,
    /// Vehicle lanes: segments (x0, y0) -> (x1, y1) in free space.
    pub lanes: Vec<[f64; 4]>,
    /// Start pose (x, y, heading).
    pub start: [f64; 3],
    /// Goal position.
    pub goal: [f64; 2],
    /// Length of the shortest 8-connected path from start to goal in the inflated static map, metres.
    pub shortest_path: f64,
    /// The family's obstacle settings.
    pub obstacles: ObstacleSpec,
    /// The family's time limit, seconds, when it has its own (BARN: 100); else the config's.
    pub timeout: Option<f64>,
    /// The family's success radius, metres, when it has its own (BARN: 1); else the config's.
    pub goal_radius: Option<f64>,
    /// BARN: the challenge's reference path length, metres ([`nav_grid::barn::reference_length`]),
    /// whose half is the optimal time of the BARN score; `None` elsewhere.
    pub reference_length: Option<f64>,
}

/// Resolution of the grid used for reachability and free-space sampling, metres.
pub const PLAN_RES: f64 = 0.1;

fn walls(w: f64, h: f64) -> Vec<Rect> {
    let t = 0.2;
    vec![
        Rect::new(0.0, 0.0, w, t),
        Rect::new(0.0, h - t, w, t),
        Rect::new(0.0, 0.0, t, h),
        Rect::new(w - t, 0.0, t, h),
    ]
}

fn warehouse(
    spec: &ScenarioSpec,
    s: &WarehouseSpec,
    rng: &mut ChaCha8Rng,
) -> (Vec<Rect>, Vec<[f64; 4]>) {
    let (w, h) = (spec.width, spec.height);
    let mut rects = walls(w, h);
    let mut lanes = Vec::new();
    let row_pitch = s.shelf_depth + s.aisle_width;
    let mut y = s.aisle_width;
    while y + s.shelf_depth + s.aisle_width <= h {
        let mut x = s.loading_zone.max(1.5);
        while x + 1.0 < w - s.cross_aisle_width {
            let len =
                (s.shelf_length * rng.random_range(0.75..1.25)).min(w - s.cross_aisle_width - x);
            if len < 1.0 {
                break;
            }
            if !rng.random_bool(s.gap_probability) {
                rects.push(Rect::new(x, y, len, s.shelf_depth));
            }
            x += len + s.cross_aisle_width;
        }
        // The aisle above this row is a forklift lane.
        let ly = y + s.shelf_depth + s.aisle_width / 2.0;
        if ly < h - 1.0 {
            lanes.push([s.loading_zone.max(1.5), ly, w - 1.0, ly]);
        }
        y += row_pitch;
    }
    (rects, lanes)
}

fn office(spec: &ScenarioSpec, s: &OfficeSpec, rng: &mut ChaCha8Rng) -> (Vec<Rect>, Vec<[f64; 4]>) {
    let (w, h) = (spec.width, spec.height);
    let t = s.wall_thickness;
    let mut rects = walls(w, h);
    let cy0 = (h - s.corridor_width) / 2.0;
    let cy1 = cy0 + s.corridor_width;
    // Rooms above and below the corridor; each room has a door onto the corridor.
    let n = ((w - 0.4) / s.room_size).floor().max(1.0) as usize;
    let rw = (w - 0.4) / n as f64;
    for (wall_y, _above) in [(cy0 - t, false), (cy1, true)] {
        for i in 0..n {
            let x0 = 0.2 + i as f64 * rw;
            let door = x0 + rng.random_range(0.3..(rw - s.door_width - 0.3).max(0.31));
            if door > x0 {
                rects.push(Rect::new(x0, wall_y, door - x0, t));
            }
            let after = door + s.door_width;
            if x0 + rw > after {
                rects.push(Rect::new(after, wall_y, x0 + rw - after, t));
            }
        }
    }
    // Partitions between rooms (floor-to-corridor walls), some with a connecting door.
    for i in 1..n {
        let x = 0.2 + i as f64 * rw - t / 2.0;
        for (y0, y1) in [(0.2, cy0 - t), (cy1 + t, h - 0.2)] {
            if rng.random_bool(0.3) && y1 - y0 > s.door_width + 0.6 {
                let d = rng.random_range(y0 + 0.3..y1 - s.door_width - 0.3);
                rects.push(Rect::new(x, y0, t, d - y0));
                rects.push(Rect::new(x, d + s.door_width, t, y1 - d - s.door_width));
            } else {
                rects.push(Rect::new(x, y0, t, y1 - y0));
            }
        }
    }
    (rects, vec![[1.0, h / 2.0, w - 1.0, h / 2.0]])
}

fn factory(
    spec: &ScenarioSpec,
    s: &FactorySpec,
    rng: &mut ChaCha8Rng,
) -> (Vec<Rect>, Vec<[f64; 4]>) {
    let (w, h) = (spec.width, spec.height);
    let mut rects = walls(w, h);
    // Two horizontal AGV lanes at 1/3 and 2/3 of the height stay free.
    let lanes: Vec<[f64; 4]> = [h / 3.0, 2.0 * h / 3.0]
        .iter()
        .map(|&y| [1.0, y, w - 1.0, y])
        .collect();
    let mut placed = 0;
    for _ in 0..s.machines * 50 {
        if placed == s.machines {
            break;
        }
        let (mw, mh) = (
            rng.random_range(s.machine_size[0]..=s.machine_size[1]),
            rng.random_range(s.machine_size[0]..=s.machine_size[1]),
        );
        let (x, y) = (
            rng.random_range(1.0..(w - mw - 1.0).max(1.01)),
            rng.random_range(1.0..(h - mh - 1.0).max(1.01)),
        );
        let r = Rect::new(x, y, mw, mh);
        let on_lane = lanes.iter().any(|l| {
            (l[1] - s.lane_width / 2.0 - 0.3) < r.max[1]
                && r.min[1] < (l[1] + s.lane_width / 2.0 + 0.3)
        });
        // Keep at least 1.2 m between machines so the floor stays connected.
        let crowded = rects[4..]
            .iter()
            .any(|o| o.distance(r.centre()) < 1.2 + r.half()[0].max(r.half()[1]));
        if !on_lane && !crowded {
            rects.push(r);
            placed += 1;
        }
    }
    (rects, lanes)
}

fn mall(spec: &ScenarioSpec, s: &MallSpec, rng: &mut ChaCha8Rng) -> (Vec<Rect>, Vec<[f64; 4]>) {
    let (w, h) = (spec.width, spec.height);
    let mut rects = walls(w, h);
    // Shop fronts along the top and bottom walls with entrance gaps.
    let mut x = 0.2;
    while x < w - 3.0 {
        let shop = rng.random_range(3.0..6.0f64).min(w - 0.2 - x);
        let gap = 1.2;
        for y in [0.2, h - 0.2 - s.shop_depth] {
            rects.push(Rect::new(x, y, shop - gap, s.shop_depth));
        }
        x += shop;
    }
    // Pillars on a jittered grid in the hall.
    let cols = ((s.pillars as f64).sqrt() * (w / h).sqrt()).ceil().max(1.0) as usize;
    let rows = s.pillars.div_ceil(cols).max(1);
    let mut k = 0;
    for r in 0..rows {
        for c in 0..cols {
            if k == s.pillars {
                break;
            }
            let px = (c as f64 + 0.5) * w / cols as f64 + rng.random_range(-0.5..0.5);
            let py = s.shop_depth
                + 1.5
                + (r as f64 + 0.5) * (h - 2.0 * s.shop_depth - 3.0) / rows as f64;
            rects.push(Rect::new(
                px - s.pillar_size / 2.0,
                py - s.pillar_size / 2.0,
                s.pillar_size,
                s.pillar_size,
            ));
            k += 1;
        }
    }
    (rects, Vec::new())
}

/// The inflated planning grid of a layout: free cells keep at least `clearance` metres from
/// obstacles.
pub fn planning_grid(layout: &Layout, clearance: f64) -> (OccupancyGrid, DistanceField) {
    let g = layout.rasterise(PLAN_RES);
    let df = DistanceField::compute(&g, ObstacleCells::Occupied);
    let mut inflated = g.clone();
    for (c, &d) in inflated.cells_mut().iter_mut().zip(df.distances()) {
        if (d as f64) < clearance {
            *c = Cell::Occupied;
        }
    }
    (inflated, df)
}

/// Shortest 8-connected path length (metres, no corner cutting) from `a` to every cell of the
/// free space of `grid` (Dijkstra with octile steps); `f64::INFINITY` where unreachable.
pub fn path_lengths(grid: &OccupancyGrid, a: (usize, usize)) -> Vec<f64> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let (w, h) = (grid.width(), grid.height());
    let mut dist = vec![f64::INFINITY; w * h];
    let mut heap = BinaryHeap::new();
    let start = a.1 * w + a.0;
    dist[start] = 0.0;
    // Costs in integer millimetres so the heap holds an Ord key.
    heap.push(Reverse((0u64, start)));
    let res = grid.resolution();
    while let Some(Reverse((dmm, i))) = heap.pop() {
        let d = dmm as f64 / 1e6;
        if d > dist[i] + 1e-9 {
            continue;
        }
        let (c, r) = ((i % w) as i64, (i / w) as i64);
        for (dx, dy) in crate::guidance::NEIGHBOURS {
            let (nc, nr) = (c + dx, r + dy);
            if !grid.is_free(nc, nr) {
                continue;
            }
            if dx != 0 && dy != 0 && !(grid.is_free(c + dx, r) && grid.is_free(c, r + dy)) {
                continue;
            }
            let step = if dx != 0 && dy != 0 {
                std::f64::consts::SQRT_2
            } else {
                1.0
            } * res;
            let j = nr as usize * w + nc as usize;
            let nd = d + step;
            if nd < dist[j] - 1e-9 {
                dist[j] = nd;
                heap.push(Reverse(((nd * 1e6) as u64, j)));
            }
        }
    }
    dist
}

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
            ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_0000_0000_0000 ^ fxhash(&spec.family));
        let mut task_rng = task.map(|t| {
            let mut r =
                ChaCha8Rng::seed_from_u64(seed ^ 0x7A5C_0000_0000_0004 ^ fxhash(&spec.family));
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

/// A small stable string hash (FNV-1a) so each family has its own seed stream.
fn fxhash(s: &str) -> u64 {
    let mut h = 0xcbf29ce484222325u64;
    for b in s.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

/// The static geometry of a map file: occupied and unknown cells (the robot must not drive into
/// unknown space) merged into rectangles, so the collider count stays small. Runs of blocked
/// cells in a row are extended upwards while the rows above have the same run. Coordinates are
/// the map's own with its origin moved to (0, 0); the origin's yaw is ignored, as most ROS
/// consumers do. Returns (width, height, rectangles) in metres.
pub fn map_rects(path: &Path, movingai_resolution: f64) -> Result<(f64, f64, Vec<Rect>)> {
    let g = nav_grid::load_any_map(path, movingai_resolution)?;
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
    Ok((w as f64 * res, h as f64 * res, rects))
}

/// The BARN data of a folder, parsed once per process (the CSV holds all 300 worlds).
fn barn_data(dir: &Path) -> Result<std::sync::Arc<Vec<Vec<nav_grid::barn::Cylinder>>>> {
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
fn barn_world(spec: &ScenarioSpec, b: &BarnSpec, seed: u64, robot_radius: f64) -> Result<Scenario> {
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
