//! The observation pipeline on its own: from a lidar scan, the robot's pose and speed, the
//! goal and the static layout to the local map and the low-dimensional state the policies read.
//! [`crate::NavEnv`] runs it on the simulator's scan; a robot's node (`nav-ros2`) runs the same
//! code on a real scan, so both give a policy the same inputs for the same measurements.

use nav_grid::{LocalMapBuilder, LocalMapConfig, Pose2, Scan};

use crate::config::SimConfig;
use crate::error::Result;
use crate::geometry::Layout;
use crate::guidance::{GeodesicField, GuidanceMode};
use crate::world::wrap;

/// Number of low-dimensional state values: goal distance / 10 m, cos and sin of the goal
/// bearing, v / v_max, previous commanded ω / ω_max. With `sim.guidance.mode` `waypoint` or
/// `path` the distance is the geodesic field's value and the bearing is the waypoint's.
pub const AUX_LEN: usize = 5;

/// Builds observations for one episode at a time: [`Observer::start`] when a goal is set
/// (it computes the guidance field, the episode's global plan), then [`Observer::observe`]
/// after every scan.
#[derive(Debug)]
pub struct Observer {
    cfg: SimConfig,
    builder: LocalMapBuilder,
    field: Option<GeodesicField>,
    map: Vec<f32>,
    aux: [f32; AUX_LEN],
    target: [f64; 2],
    path: Vec<[f64; 2]>,
}

impl Observer {
    /// An observer with the simulator's guidance and robot settings and the local map's
    /// channels and window.
    pub fn new(cfg: &SimConfig, local_map: LocalMapConfig) -> Result<Self> {
        let builder = LocalMapBuilder::new(local_map.clone(), cfg.robot.radius as f32)?;
        Ok(Self {
            cfg: cfg.clone(),
            builder,
            field: None,
            map: vec![0.0; local_map.len()],
            aux: [0.0; AUX_LEN],
            target: [0.0; 2],
            path: Vec::new(),
        })
    }

    /// Starts an episode toward `goal` (metres, layout frame) on `layout`: computes the
    /// guidance field when the configuration needs one and forgets the previous scans.
    pub fn start(&mut self, layout: &Layout, goal: [f64; 2]) {
        self.field = self.cfg.guidance.needs_field().then(|| {
            GeodesicField::compute(layout, goal, self.cfg.robot.radius, &self.cfg.guidance)
        });
        self.builder.reset();
    }

    /// The observation for `scan` taken at `pose` (x, y in metres, θ in radians, layout
    /// frame), with the measured linear velocity `v` (m/s) and the previous commanded ω
    /// `prev_omega_cmd` (rad/s), toward `goal`.
    pub fn observe(
        &mut self,
        scan: &Scan,
        pose: [f64; 3],
        v: f64,
        prev_omega_cmd: f64,
        goal: [f64; 2],
    ) {
        let [x, y, th] = pose;
        let g = &self.cfg.guidance;
        let (target, d) = match (g.mode, &self.field) {
            (GuidanceMode::Waypoint | GuidanceMode::Path, Some(f)) => {
                (f.waypoint([x, y], g.lookahead), f.value([x, y]))
            }
            _ => (goal, ((goal[0] - x).powi(2) + (goal[1] - y).powi(2)).sqrt()),
        };
        self.target = target;
        // The goal channel shows the waypoint (waypoint mode) or the goal and the path ahead
        // (path mode), else the goal.
        let shown = if g.mode == GuidanceMode::Waypoint {
            target
        } else {
            goal
        };
        self.path.clear();
        if let (GuidanceMode::Path, Some(f)) = (g.mode, &self.field) {
            f.descent([x, y], g.path_length, &mut self.path);
        }
        self.builder.build_with_path_into(
            scan,
            Pose2::new(x, y, th),
            (shown[0], shown[1]),
            &self.path,
            &mut self.map,
        );
        let (dx, dy) = (target[0] - x, target[1] - y);
        let bearing = wrap(dy.atan2(dx) - th);
        self.aux = [
            (d / 10.0) as f32,
            bearing.cos() as f32,
            bearing.sin() as f32,
            (v / self.cfg.robot.v_max) as f32,
            (prev_omega_cmd / self.cfg.robot.omega_max) as f32,
        ];
    }

    /// The local map of the last observation (C x S x S).
    pub fn map(&self) -> &[f32] {
        &self.map
    }

    /// The low-dimensional state of the last observation ([`AUX_LEN`] values).
    pub fn aux(&self) -> &[f32] {
        &self.aux
    }

    /// The point the goal inputs of the last observation show: the goal or the guidance
    /// waypoint (metres, layout frame).
    pub fn target(&self) -> [f64; 2] {
        self.target
    }

    /// The guidance field of the current episode, if the configuration computes one.
    pub fn field(&self) -> Option<&GeodesicField> {
        self.field.as_ref()
    }

    /// The guidance path drawn in the goal channel of the last observation (path mode).
    pub fn path(&self) -> &[[f64; 2]] {
        &self.path
    }
}
