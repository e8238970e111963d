//! The family files: their tables, fields and checks, and the built-in families.

use super::*;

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
    /// The social force model of Helbing and Molnár (1995, Phys. Rev. E 51, 4282) with its
    /// published parameters (see [`crate::world::social_force`]), the robot one more body in
    /// the crowd (as pedsim, pedlab and robot-sf model it): each pedestrian accelerates
    /// towards its preferred walking velocity with relaxation time τ = 0.5 s and is repelled by
    /// other people and by the robot with the exponential potential V₀ e^(−b/σ),
    /// V₀ = 2.1 m²/s², σ = 0.3 m, weighted by 0.5 outside its 200° field of view. People slow
    /// down before a robot that stands in their way and cannot stop at once, so a robot that
    /// cuts in closer than their stopping distance is still hit. The default of every family
    /// with people (DESIGN.md, decisions of 2026-12-24).
    #[default]
    SocialForce,
    /// People who do not see the robot, a stress variant (CrowdNav's "invisible robot", Chen
    /// et al. 2019): the velocity is set each step to the preferred walking velocity plus a
    /// push from people and the robot of at most 0.6 m/s, so a walker faster than that
    /// overcomes the push and walks into a robot that stands still. It was the default of
    /// every result made before 2026-12-24 (then named `repulsion`, which is still read).
    #[serde(alias = "repulsion")]
    Unaware,
}

impl PedestrianModel {
    /// The name used in scenario files and result tables (`social_force`, `unaware`).
    pub fn name(self) -> &'static str {
        match self {
            Self::SocialForce => "social_force",
            Self::Unaware => "unaware",
        }
    }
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
    /// How pedestrians move and react to the robot (`"social_force"`, the default, or
    /// `"unaware"`); see [`PedestrianModel`].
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
    ("warehouse", include_str!("../../scenarios/warehouse.toml")),
    ("office", include_str!("../../scenarios/office.toml")),
    ("factory", include_str!("../../scenarios/factory.toml")),
    ("mall", include_str!("../../scenarios/mall.toml")),
    ("barn", include_str!("../../scenarios/barn.toml")),
];

impl ScenarioSpec {
    /// Parses a family file's text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let spec: Self = toml::from_str(text).map_err(|e| SimError::Scenario {
            path: path.into(),
            reason: e.to_string(),
        })?;
        spec.validate().map_err(|e| match e {
            SimError::Config(nav_core::ConfigError { key, reason }) => SimError::Scenario {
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
