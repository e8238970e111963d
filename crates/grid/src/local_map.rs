//! The robot-centred, robot-frame local map: a `C x S x S` f32 tensor (S = 64 by default,
//! 0.1 m cells, so it sees 3.2 m around the robot), the CNN's input.
//!
//! Frame and layout: the robot sits at the centre of the window facing +x. Cell (col `c`,
//! row `r`) has its centre at robot-frame `x = (c + 0.5 - S/2)·res`, `y = (r + 0.5 - S/2)·res`:
//! columns grow forward, rows grow to the robot's left, row 0 is the bottom (the robot's right
//! edge of the window), as every grid here. The tensor is `[channel][row][col]`, row-major.
//!
//! Channels (chosen and ordered by [`LocalMapConfig::channels`]), all in [0, 1]:
//! - `occupancy`: the current scan: 1 at beam end points, 0 on the free space the beams crossed,
//!   `unknown_value` (0.5) where no beam reached or outside the field of view;
//! - `previous_occupancy`: the previous scan's end points re-projected into the current robot
//!   frame (1 there, 0 elsewhere), so that moving obstacles show as displacement between the two
//!   occupancy channels; on the first step of an episode it equals the current end points;
//! - `goal`: a Gaussian bump (peak 1, `goal_sigma` metres) at the goal when it lies inside the
//!   window, else at the point where the bearing to the goal leaves the window (its border);
//!   optionally with a path drawn in it (cells at [`PATH_VALUE`], see
//!   [`LocalMapBuilder::build_with_path_into`]);
//! - `robot`: the robot's footprint disc (1 inside, 0 outside).
//!
//! Free space is rasterised with a per-cell lookup table (each cell's nearest beam and its
//! distance from the robot, computed once per scan geometry): a cell is free when it is nearer
//! than its beam's range less half a cell. This costs one branch-free pass over the S² cells
//! instead of a Bresenham walk per beam, and it leaves no gaps between diverging beams
//! (`cargo bench -p nav-grid`: the whole 4-channel map takes 11.6 µs where a per-beam
//! Bresenham rasteriser of the occupancy channel alone takes 19.4 µs, same run).

use crate::distance::ObstacleCells;
use crate::error::{GridError, Result};
use crate::grid::{OccupancyGrid, Pose2};
use crate::scan::{Scan, ScanGeometry, cast_scan};

/// Value of a path cell in the `goal` channel (below the goal bump's peak of 1, so the two
/// stay apart).
pub const PATH_VALUE: f32 = 0.5;

/// What one local-map channel encodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Channel {
    /// Current scan: 1 occupied, 0 free, `unknown_value` unknown.
    Occupancy,
    /// End points of the scan `previous_lag` steps back, in the current frame.
    PreviousOccupancy,
    /// Goal position (Gaussian) or its bearing on the border.
    Goal,
    /// Robot footprint.
    Robot,
}

/// Local map settings (`[local_map]` in the config).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocalMapConfig {
    /// Window side in cells, even (default 64).
    pub size: usize,
    /// Cell size in metres (default 0.1).
    pub resolution: f32,
    /// Channels in tensor order (default occupancy, previous_occupancy, goal, robot).
    pub channels: Vec<Channel>,
    /// Standard deviation of the goal bump in metres (default 0.3).
    pub goal_sigma: f32,
    /// Value of unknown cells in the occupancy channel (default 0.5).
    pub unknown_value: f32,
    /// How many builds back the `previous_occupancy` channel looks, in steps (default 1, one
    /// control period). At 0.1 s a step, a walker at 1 m/s moves one cell between consecutive
    /// scans; a longer lag makes motion span several cells. Early in an episode, before that
    /// many scans exist, the oldest scan of the episode is shown.
    #[serde(
        default = "default_previous_lag",
        skip_serializing_if = "is_default_previous_lag"
    )]
    pub previous_lag: usize,
}

/// Largest `previous_lag` accepted, in steps.
pub const MAX_PREVIOUS_LAG: usize = 100;

fn default_previous_lag() -> usize {
    1
}

fn is_default_previous_lag(lag: &usize) -> bool {
    *lag == default_previous_lag()
}

/// `[local_map]` of the default configuration: 64 x 64 cells of 0.1 m, the four channels.
impl Default for LocalMapConfig {
    fn default() -> Self {
        Self {
            size: 64,
            resolution: 0.1,
            channels: vec![
                Channel::Occupancy,
                Channel::PreviousOccupancy,
                Channel::Goal,
                Channel::Robot,
            ],
            goal_sigma: 0.3,
            unknown_value: 0.5,
            previous_lag: default_previous_lag(),
        }
    }
}

impl LocalMapConfig {
    /// Checks every field; errors name the dotted key under `prefix` (e.g. `local_map.size`).
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let err = |k: &str, reason: String| {
            GridError::Config(nav_core::ConfigError::new(format!("{prefix}.{k}"), reason))
        };
        if self.size < 4 || self.size > 1024 || !self.size.is_multiple_of(2) {
            return Err(err(
                "size",
                format!("{} must be even and in 4..=1024", self.size),
            ));
        }
        if !(self.resolution.is_finite() && self.resolution > 0.0) {
            return Err(err(
                "resolution",
                format!("{} m must be positive and finite", self.resolution),
            ));
        }
        if self.channels.is_empty() {
            return Err(err("channels", "at least one channel is needed".into()));
        }
        for (i, c) in self.channels.iter().enumerate() {
            if self.channels[..i].contains(c) {
                return Err(err("channels", format!("{c:?} appears twice")));
            }
        }
        if !(self.goal_sigma.is_finite() && self.goal_sigma > 0.0) {
            return Err(err(
                "goal_sigma",
                format!("{} m must be positive and finite", self.goal_sigma),
            ));
        }
        if !(0.0..=1.0).contains(&self.unknown_value) {
            return Err(err(
                "unknown_value",
                format!("{} must be in [0, 1]", self.unknown_value),
            ));
        }
        if !(1..=MAX_PREVIOUS_LAG).contains(&self.previous_lag) {
            return Err(err(
                "previous_lag",
                format!(
                    "{} steps must be in 1..={MAX_PREVIOUS_LAG}",
                    self.previous_lag
                ),
            ));
        }
        Ok(())
    }

    /// Number of f32 values in one local map (C·S·S).
    pub fn len(&self) -> usize {
        self.channels.len() * self.size * self.size
    }

    /// Whether the map holds no values (never, for a validated config).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Half the window side in metres (how far the robot sees in the map).
    pub fn half_extent(&self) -> f32 {
        self.size as f32 * self.resolution / 2.0
    }
}

/// A built local map: `C x S x S` values, `[channel][row][col]`.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalMap {
    /// Channel meanings, in order.
    pub channels: Vec<Channel>,
    /// Window side in cells.
    pub size: usize,
    /// Values, `channels.len() * size * size`.
    pub data: Vec<f32>,
}

impl LocalMap {
    /// The `S x S` plane of channel `k`.
    pub fn plane(&self, k: usize) -> &[f32] {
        let n = self.size * self.size;
        &self.data[k * n..(k + 1) * n]
    }
    /// The plane of the first channel of kind `c`, if present.
    pub fn channel(&self, c: Channel) -> Option<&[f32]> {
        self.channels
            .iter()
            .position(|&x| x == c)
            .map(|k| self.plane(k))
    }
}

/// Builds local maps; keeps the last `previous_lag` scans' end points and the geometry tables, so build
/// calls allocate nothing once warmed up. Call [`LocalMapBuilder::reset`] between episodes.
#[derive(Debug, Clone)]
pub struct LocalMapBuilder {
    cfg: LocalMapConfig,
    robot_radius: f32,
    /// Geometry the tables were made for.
    table_geometry: Option<ScanGeometry>,
    /// Per beam: unit direction in the robot frame.
    beam_dir: Vec<(f32, f32)>,
    /// Per cell: nearest beam (`rays`, the sentinel, outside the field of view).
    cell_beam: Vec<u32>,
    /// Per cell: distance of its centre from the robot, plus half a cell (metres).
    cell_dist: Vec<f32>,
    robot_plane: Vec<f32>,
    beam_range: Vec<f32>,
    /// End points (world frame) of the last `previous_lag` scans of the episode, oldest first.
    history: std::collections::VecDeque<Vec<(f64, f64)>>,
    /// Emptied hit buffers, reused so that building allocates nothing once warmed up.
    spare: Vec<Vec<(f64, f64)>>,
    cur_hits: Vec<(f64, f64)>,
    grid_scan: Option<Scan>,
}

impl LocalMapBuilder {
    /// A builder for `cfg` (validated here) and a robot of `robot_radius` metres.
    pub fn new(cfg: LocalMapConfig, robot_radius: f32) -> Result<Self> {
        cfg.validate("local_map")?;
        if !(robot_radius.is_finite() && robot_radius >= 0.0) {
            return Err(GridError::Config(nav_core::ConfigError::new(
                "robot.radius",
                format!("{robot_radius} m must be finite and non-negative"),
            )));
        }
        let s = cfg.size;
        let mut robot_plane = vec![0.0; s * s];
        for r in 0..s {
            for c in 0..s {
                let (x, y) = cell_centre(&cfg, c, r);
                if (x * x + y * y).sqrt() <= robot_radius {
                    robot_plane[r * s + c] = 1.0;
                }
            }
        }
        Ok(Self {
            cfg,
            robot_radius,
            table_geometry: None,
            beam_dir: Vec::new(),
            cell_beam: Vec::new(),
            cell_dist: Vec::new(),
            robot_plane,
            beam_range: Vec::new(),
            history: std::collections::VecDeque::new(),
            spare: Vec::new(),
            cur_hits: Vec::new(),
            grid_scan: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &LocalMapConfig {
        &self.cfg
    }

    /// The robot radius in metres.
    pub fn robot_radius(&self) -> f32 {
        self.robot_radius
    }

    /// Forgets the previous scans (start of an episode).
    pub fn reset(&mut self) {
        while let Some(mut v) = self.history.pop_front() {
            v.clear();
            self.spare.push(v);
        }
    }

    fn ensure_tables(&mut self, geo: &ScanGeometry) {
        if self.table_geometry.as_ref() == Some(geo) {
            return;
        }
        let s = self.cfg.size;
        self.beam_dir = (0..geo.rays)
            .map(|i| {
                let (sn, cs) = geo.angle(i).sin_cos();
                (cs, sn)
            })
            .collect();
        self.cell_beam = vec![geo.rays as u32; s * s];
        self.cell_dist = vec![0.0; s * s];
        let (amin, inc) = (geo.angle_min() as f64, geo.angle_increment() as f64);
        for r in 0..s {
            for c in 0..s {
                let (x, y) = cell_centre(&self.cfg, c, r);
                let i = r * s + c;
                self.cell_dist[i] = (x * x + y * y).sqrt() + 0.5 * self.cfg.resolution;
                let a = (y as f64).atan2(x as f64);
                let mut rel = a - amin;
                if geo.full_circle() {
                    rel = rel.rem_euclid(std::f64::consts::TAU);
                    let k = (rel / inc).round() as i64;
                    self.cell_beam[i] = k.rem_euclid(geo.rays as i64) as u32;
                } else {
                    let k = (rel / inc).round();
                    if k >= 0.0 && (k as usize) < geo.rays {
                        self.cell_beam[i] = k as u32;
                    }
                }
            }
        }
        self.table_geometry = Some(*geo);
    }

    /// Builds the local map of `scan` (taken at world `pose`) with the goal at world (gx, gy)
    /// into `out` (length [`LocalMapConfig::len`]).
    pub fn build_into(&mut self, scan: &Scan, pose: Pose2, goal: (f64, f64), out: &mut [f32]) {
        self.build_with_path_into(scan, pose, goal, &[], out);
    }

    /// [`LocalMapBuilder::build_into`] with a path: each world point of `path` (a polyline
    /// sampled at about the cell size, e.g. a global plan ahead of the robot) marks its cell of
    /// the `goal` channel with [`PATH_VALUE`] where the goal bump is lower.
    pub fn build_with_path_into(
        &mut self,
        scan: &Scan,
        pose: Pose2,
        goal: (f64, f64),
        path: &[[f64; 2]],
        out: &mut [f32],
    ) {
        let s = self.cfg.size;
        let n = s * s;
        assert_eq!(
            out.len(),
            self.cfg.len(),
            "local map output has {} values, config needs {}",
            out.len(),
            self.cfg.len()
        );
        assert_eq!(
            scan.ranges.len(),
            scan.geometry.rays,
            "scan has a range per beam"
        );
        self.ensure_tables(&scan.geometry);
        // End points of this scan, world frame (for the next step's previous channel).
        self.cur_hits.clear();
        let (sn, cs) = pose.theta.sin_cos();
        for (i, &(dx, dy)) in self.beam_dir.iter().enumerate() {
            if scan.is_hit(i) {
                let r = scan.ranges[i] as f64;
                let (lx, ly) = (r * dx as f64, r * dy as f64);
                self.cur_hits
                    .push((pose.x + cs * lx - sn * ly, pose.y + sn * lx + cs * ly));
            }
        }
        for k in 0..self.cfg.channels.len() {
            let plane = &mut out[k * n..(k + 1) * n];
            match self.cfg.channels[k] {
                Channel::Occupancy => self.occupancy_plane(scan, plane),
                Channel::PreviousOccupancy => {
                    plane.fill(0.0);
                    let hits = self.history.front().unwrap_or(&self.cur_hits);
                    for &(wx, wy) in hits {
                        // World -> robot frame with the sin/cos computed once per build.
                        let (dx, dy) = (wx - pose.x, wy - pose.y);
                        let (lx, ly) = (cs * dx + sn * dy, -sn * dx + cs * dy);
                        if let Some(i) = window_index(&self.cfg, lx as f32, ly as f32) {
                            plane[i] = 1.0;
                        }
                    }
                }
                Channel::Goal => {
                    let (lx, ly) = pose.inverse_transform_point(goal.0, goal.1);
                    goal_plane(&self.cfg, lx as f32, ly as f32, plane);
                    for p in path {
                        let (dx, dy) = (p[0] - pose.x, p[1] - pose.y);
                        let (lx, ly) = (cs * dx + sn * dy, -sn * dx + cs * dy);
                        if let Some(i) = window_index(&self.cfg, lx as f32, ly as f32) {
                            plane[i] = plane[i].max(PATH_VALUE);
                        }
                    }
                }
                Channel::Robot => plane.copy_from_slice(&self.robot_plane),
            }
        }
        let fresh = self.spare.pop().unwrap_or_default();
        self.history
            .push_back(std::mem::replace(&mut self.cur_hits, fresh));
        if self.history.len() > self.cfg.previous_lag
            && let Some(mut old) = self.history.pop_front()
        {
            old.clear();
            self.spare.push(old);
        }
    }

    fn occupancy_plane(&mut self, scan: &Scan, plane: &mut [f32]) {
        let unknown = self.cfg.unknown_value;
        let range_max = scan.geometry.range_max;
        // Effective range per beam (no return: free up to the maximum range), plus a sentinel
        // beam of range -1 for cells outside the field of view, so the per-cell pass below is
        // a branch-free gather, compare and select.
        self.beam_range.clear();
        self.beam_range.extend(scan.ranges.iter().map(|&r| {
            if r.is_finite() {
                r.min(range_max)
            } else {
                range_max
            }
        }));
        self.beam_range.push(-1.0);
        let ranges = &self.beam_range[..];
        for ((v, &b), &d) in plane.iter_mut().zip(&self.cell_beam).zip(&self.cell_dist) {
            *v = if d < ranges[b as usize] { 0.0 } else { unknown };
        }
        for (i, &(dx, dy)) in self.beam_dir.iter().enumerate() {
            if scan.is_hit(i) {
                let r = scan.ranges[i];
                if let Some(k) = window_index(&self.cfg, r * dx, r * dy) {
                    plane[k] = 1.0;
                }
            }
        }
    }

    /// Builds into a new [`LocalMap`].
    pub fn build(&mut self, scan: &Scan, pose: Pose2, goal: (f64, f64)) -> LocalMap {
        let mut data = vec![0.0; self.cfg.len()];
        self.build_into(scan, pose, goal, &mut data);
        LocalMap {
            channels: self.cfg.channels.clone(),
            size: self.cfg.size,
            data,
        }
    }

    /// Casts a scan of `geometry` on `grid` from `pose` (occupied cells are obstacles) and
    /// builds the local map from it into `out`.
    pub fn build_from_grid_into(
        &mut self,
        grid: &OccupancyGrid,
        geometry: &ScanGeometry,
        pose: Pose2,
        goal: (f64, f64),
        out: &mut [f32],
    ) {
        let mut scan = self
            .grid_scan
            .take()
            .unwrap_or_else(|| geometry.empty_scan());
        cast_scan(grid, pose, geometry, ObstacleCells::Occupied, &mut scan);
        self.build_into(&scan, pose, goal, out);
        self.grid_scan = Some(scan);
    }
}

/// Robot-frame centre (metres) of window cell (c, r).
fn cell_centre(cfg: &LocalMapConfig, c: usize, r: usize) -> (f32, f32) {
    let h = cfg.size as f32 / 2.0;
    (
        (c as f32 + 0.5 - h) * cfg.resolution,
        (r as f32 + 0.5 - h) * cfg.resolution,
    )
}

/// Flat index of the window cell containing robot-frame point (x, y), if inside.
#[inline]
fn window_index(cfg: &LocalMapConfig, x: f32, y: f32) -> Option<usize> {
    let h = cfg.size as f32 / 2.0;
    let c = (x / cfg.resolution + h).floor();
    let r = (y / cfg.resolution + h).floor();
    if c >= 0.0 && r >= 0.0 && c < cfg.size as f32 && r < cfg.size as f32 {
        Some(r as usize * cfg.size + c as usize)
    } else {
        None
    }
}

fn goal_plane(cfg: &LocalMapConfig, gx: f32, gy: f32, plane: &mut [f32]) {
    plane.fill(0.0);
    let s = cfg.size;
    let res = cfg.resolution;
    // Keep the bump's centre inside the window: project an outside goal onto the border
    // along its bearing (the largest coordinate is clamped to the last cell centre).
    let lim = cfg.half_extent() - 0.5 * res;
    let m = gx.abs().max(gy.abs());
    let (cx, cy) = if m > lim && m > 0.0 {
        (gx * lim / m, gy * lim / m)
    } else {
        (gx, gy)
    };
    let h = s as f32 / 2.0;
    let (fc, fr) = (cx / res + h - 0.5, cy / res + h - 0.5);
    let reach = (3.0 * cfg.goal_sigma / res).ceil() as i64;
    let inv2s2 = 1.0 / (2.0 * cfg.goal_sigma * cfg.goal_sigma);
    let (c0, r0) = (fc.round() as i64, fr.round() as i64);
    for r in (r0 - reach).max(0)..=(r0 + reach).min(s as i64 - 1) {
        for c in (c0 - reach).max(0)..=(c0 + reach).min(s as i64 - 1) {
            let dx = (c as f32 - fc) * res;
            let dy = (r as f32 - fr) * res;
            plane[r as usize * s + c as usize] = (-(dx * dx + dy * dy) * inv2s2).exp();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Cell;

    fn cfg() -> LocalMapConfig {
        LocalMapConfig::default()
    }

    fn geo() -> ScanGeometry {
        ScanGeometry {
            rays: 360,
            fov: std::f32::consts::TAU,
            range_max: 8.0,
        }
    }

    #[test]
    fn wall_ahead_appears_in_front_of_robot() {
        let mut b = LocalMapBuilder::new(cfg(), 0.25).unwrap();
        let mut grid = OccupancyGrid::new(200, 200, 0.05, Pose2::default(), Cell::Free).unwrap();
        for r in 0..200 {
            grid.set(120, r, Cell::Occupied); // wall at x = 6.0 m
        }
        // Robot at (4.5, 5) facing +x: the wall is 1.5 m ahead, i.e. column 32 + 15 = 47.
        let mut out = vec![0.0; cfg().len()];
        b.build_from_grid_into(
            &grid,
            &geo(),
            Pose2::new(4.5, 5.0, 0.0),
            (4.55, 7.05),
            &mut out,
        );
        let m = LocalMap {
            channels: cfg().channels,
            size: 64,
            data: out,
        };
        let occ = m.channel(Channel::Occupancy).unwrap();
        assert_eq!(occ[32 * 64 + 47], 1.0);
        assert_eq!(occ[32 * 64 + 40], 0.0);
        assert_eq!(occ[32 * 64 + 55], 0.5, "behind the wall is unknown");
        assert!(m.data.iter().all(|v| (0.0..=1.0).contains(v)));
        // Goal 2.05 m to the robot's left, 0.05 m ahead: the centre of cell (32, 52).
        let goal = m.channel(Channel::Goal).unwrap();
        let (imax, _) = goal
            .iter()
            .enumerate()
            .fold((0, 0.0), |a, (i, &v)| if v > a.1 { (i, v) } else { a });
        assert_eq!((imax % 64, imax / 64), (32, 52));
        let robot = m.channel(Channel::Robot).unwrap();
        assert_eq!(robot[32 * 64 + 32], 1.0);
        assert_eq!(robot[32 * 64 + 40], 0.0);
    }

    #[test]
    fn rotated_robot_sees_wall_ahead() {
        let mut b = LocalMapBuilder::new(cfg(), 0.25).unwrap();
        let mut grid = OccupancyGrid::new(200, 200, 0.05, Pose2::default(), Cell::Free).unwrap();
        for c in 0..200 {
            grid.set(c, 140, Cell::Occupied); // wall at y = 7.0 m
        }
        let m = {
            let mut out = vec![0.0; cfg().len()];
            b.build_from_grid_into(
                &grid,
                &geo(),
                Pose2::new(5.0, 5.5, std::f64::consts::FRAC_PI_2),
                (0.0, 0.0),
                &mut out,
            );
            out
        };
        // Facing +y, the wall is 1.5 m ahead along the robot's +x: column 47.
        assert_eq!(m[32 * 64 + 47], 1.0);
    }

    #[test]
    fn previous_channel_shows_motion() {
        let mut b = LocalMapBuilder::new(cfg(), 0.25).unwrap();
        let geo = ScanGeometry {
            rays: 4,
            fov: std::f32::consts::TAU,
            range_max: 8.0,
        };
        let mut scan = geo.empty_scan();
        scan.ranges[2] = 1.0; // straight ahead
        let first = b.build(&scan, Pose2::default(), (5.0, 0.0));
        assert_eq!(
            first.channel(Channel::PreviousOccupancy).unwrap()[32 * 64 + 42],
            1.0
        );
        scan.ranges[2] = 2.0; // the obstacle moved 1 m away
        let second = b.build(&scan, Pose2::default(), (5.0, 0.0));
        let prev = second.channel(Channel::PreviousOccupancy).unwrap();
        let occ = second.channel(Channel::Occupancy).unwrap();
        assert_eq!(prev[32 * 64 + 42], 1.0);
        assert_eq!(occ[32 * 64 + 52], 1.0);
        assert_eq!(occ[32 * 64 + 42], 0.0);
    }

    #[test]
    fn previous_lag_shows_the_scan_that_many_steps_back() {
        let lagged = LocalMapConfig {
            previous_lag: 3,
            ..cfg()
        };
        let mut b = LocalMapBuilder::new(lagged, 0.25).unwrap();
        let geo = ScanGeometry {
            rays: 4,
            fov: std::f32::consts::TAU,
            range_max: 8.0,
        };
        // The obstacle straight ahead at 1.0, 1.5, 2.0, 2.5, 3.0 m: columns 42, 47, 52, 57, 62.
        let cols = [42, 47, 52, 57, 62];
        let shown = |b: &mut LocalMapBuilder, k: usize| {
            let mut scan = geo.empty_scan();
            scan.ranges[2] = 1.0 + 0.5 * k as f32;
            let m = b.build(&scan, Pose2::default(), (5.0, 0.0));
            let prev = m.channel(Channel::PreviousOccupancy).unwrap();
            let lit: Vec<usize> = cols
                .iter()
                .copied()
                .filter(|&c| prev[32 * 64 + c] == 1.0)
                .collect();
            lit
        };
        // Before three scans exist, the episode's first scan; then the scan three steps back.
        assert_eq!(shown(&mut b, 0), vec![42]);
        assert_eq!(shown(&mut b, 1), vec![42]);
        assert_eq!(shown(&mut b, 2), vec![42]);
        assert_eq!(shown(&mut b, 3), vec![42]);
        assert_eq!(shown(&mut b, 4), vec![47]);
        // A new episode forgets the old scans.
        b.reset();
        assert_eq!(shown(&mut b, 2), vec![52]);
        assert_eq!(shown(&mut b, 4), vec![52]);
        let mut c = cfg();
        c.previous_lag = 0;
        let e = c.validate("local_map").unwrap_err().to_string();
        assert!(e.contains("local_map.previous_lag"), "{e}");
    }

    #[test]
    fn config_errors_name_the_key() {
        let mut c = cfg();
        c.size = 63;
        assert!(
            c.validate("local_map")
                .unwrap_err()
                .to_string()
                .contains("local_map.size")
        );
        let mut c = cfg();
        c.resolution = -0.1;
        assert!(
            c.validate("local_map")
                .unwrap_err()
                .to_string()
                .contains("local_map.resolution")
        );
        let mut c = cfg();
        c.channels.push(Channel::Goal);
        assert!(c.validate("local_map").is_err());
    }
}
