//! `nav-sim`: a headless, deterministic 2D simulator of a differential-drive robot among
//! shelves, walls, machines, people and vehicles, with a planar lidar, the paper's composite
//! reward (eq. 4-6), seeded scenario families and a Gymnasium-style environment.
//!
//! rapier2d holds the bodies and reports the robot's overlaps after each move (an overlap is a
//! collision; in practice the clearance rule d_obs ≤ d_min fires first, and rapier is the
//! independent check, tested to agree step for step on overlap); the lidar and the clearance
//! d_obs are computed exactly by our own geometry (a bucket grid over the static rectangles and
//! discs plus analytic tests against moving discs and boxes), which
//! `nav bench sim` measures against rapier's query pipeline in the same run. The environment
//! is a pure function of (scenario, seed, actions): the same inputs give bit-identical
//! trajectories. Observations are `nav-grid` local maps plus a low-dimensional state.
//!
//! # Quick start
//!
//! ```
//! use nav_grid::{LocalMapConfig, ScanGeometry};
//! use nav_sim::{Environment, NavEnv, ScenarioSpec, SimConfig};
//! let spec = ScenarioSpec::load("office")?; // or warehouse, factory, mall, a TOML file
//! let mut env = NavEnv::new(SimConfig::default(), spec, ScanGeometry::default(), LocalMapConfig::default())?;
//! env.reset(0)?;
//! let step = env.step(7); // a discrete action; `step_command(v, ω)` takes a continuous one
//! assert_eq!(env.obs_map().len(), 4 * 64 * 64);
//! assert!(step.reward.is_finite() && !step.terminated);
//! # Ok::<(), nav_sim::SimError>(())
//! ```
//!
//! More in `crates/sim/examples/` (`cargo run --release -p nav-sim --example random_policy`).

pub mod config;
pub mod contact;
pub mod env;
pub mod error;
pub mod geometry;
pub mod guidance;
pub mod observe;
pub mod policy;
pub mod raster;
pub mod safety;
pub mod scenario;
pub mod world;

pub use config::{
    ActionConfig, EpisodeConfig, MoverMode, RewardConfig, RewardMode, RobotConfig, SimConfig,
};
pub use contact::{CollisionContact, Obstacle, STANDING_SPEED, at_fault};
pub use env::{
    AUX_LEN, AUX_MIRROR_SIGN, Environment, Event, Info, NavEnv, RewardTerms, Step, VecEnv,
};
pub use error::{Result, SimError};
pub use geometry::{Disc, Layout, Obb, Rect};
pub use guidance::{GeodesicField, GuidanceConfig, GuidanceMode, ProgressMeasure};
pub use observe::Observer;
pub use policy::{
    EpisodeRecord, Policy, run_episode, run_episode_task, run_episodes, run_episodes_tasks,
};
pub use safety::{Shield, ShieldConfig};
pub use scenario::{
    BarnSpec, MapSpec, PedestrianModel, Scenario, ScenarioSpec, Split, Subset, grid_rects,
    map_rects,
};
pub use world::{World, unicycle};
