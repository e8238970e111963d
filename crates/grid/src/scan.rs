//! 2D lidar scans in the robot frame, and ray casting of a scan on an [`OccupancyGrid`]
//! (for map-only scenarios and tests; the simulator casts against its physics world).

use crate::distance::ObstacleCells;
use crate::error::{GridError, Result};
use crate::grid::{OccupancyGrid, Pose2};

/// The geometry of a planar lidar: `rays` beams spread over `fov` radians, centred on the
/// robot's heading (+x of the robot frame), each returning at most `range_max` metres.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScanGeometry {
    /// Number of beams (default 360).
    pub rays: usize,
    /// Field of view in radians (default 2π: a full circle).
    pub fov: f32,
    /// Maximum range in metres (default 8.0).
    pub range_max: f32,
}

/// `[lidar]` of the default configuration: 360 beams over the full circle, 8 m range.
impl Default for ScanGeometry {
    fn default() -> Self {
        Self {
            rays: 360,
            fov: std::f32::consts::TAU,
            range_max: 8.0,
        }
    }
}

impl ScanGeometry {
    /// Checks the values; `prefix` is the dotted config path used in the error (e.g. `lidar`).
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let err = |k: &str, reason: String| {
            GridError::Config(nav_core::ConfigError::new(format!("{prefix}.{k}"), reason))
        };
        if self.rays == 0 || self.rays > 100_000 {
            return Err(err("rays", format!("{} must be in 1..=100000", self.rays)));
        }
        if !(self.fov.is_finite() && self.fov > 0.0 && self.fov <= std::f32::consts::TAU + 1e-4) {
            return Err(err("fov", format!("{} rad must be in (0, 2π]", self.fov)));
        }
        if !(self.range_max.is_finite() && self.range_max > 0.0) {
            return Err(err(
                "range_max",
                format!("{} m must be positive and finite", self.range_max),
            ));
        }
        Ok(())
    }

    /// Whether the beams cover the full circle (then the last beam does not repeat the first).
    pub fn full_circle(&self) -> bool {
        self.fov >= std::f32::consts::TAU - 1e-4
    }

    /// Angle of the first beam (radians, robot frame).
    pub fn angle_min(&self) -> f32 {
        if self.full_circle() {
            -std::f32::consts::PI
        } else {
            -self.fov / 2.0
        }
    }

    /// Angle between consecutive beams (radians).
    pub fn angle_increment(&self) -> f32 {
        if self.full_circle() || self.rays == 1 {
            self.fov / self.rays as f32
        } else {
            self.fov / (self.rays - 1) as f32
        }
    }

    /// The angle of beam `i` (radians, robot frame).
    pub fn angle(&self, i: usize) -> f32 {
        self.angle_min() + i as f32 * self.angle_increment()
    }

    /// An empty scan of this geometry (all beams at max range).
    pub fn empty_scan(&self) -> Scan {
        Scan {
            geometry: *self,
            ranges: vec![self.range_max; self.rays],
        }
    }
}

/// One scan: a range per beam in metres; a beam with no return holds `range_max` (or more,
/// or a non-finite value, all treated as "no return").
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    /// Beam layout.
    pub geometry: ScanGeometry,
    /// Ranges in metres, one per beam.
    pub ranges: Vec<f32>,
}

impl Scan {
    /// Whether beam `i` hit something within range.
    pub fn is_hit(&self, i: usize) -> bool {
        let r = self.ranges[i];
        r.is_finite() && r < self.geometry.range_max
    }
}

/// Casts `geometry`'s beams from `pose` through `grid` and writes the first obstacle distance
/// of each beam into `out` (resized as needed). Cells outside the grid are free space.
/// Uses an exact grid traversal (Amanatides & Woo), so a range is the distance to the edge of
/// the first obstacle cell the beam enters.
pub fn cast_scan(
    grid: &OccupancyGrid,
    pose: Pose2,
    geometry: &ScanGeometry,
    obstacles: ObstacleCells,
    out: &mut Scan,
) {
    out.geometry = *geometry;
    out.ranges.resize(geometry.rays, geometry.range_max);
    let res = grid.resolution();
    let (gx, gy) = grid.world_to_grid(pose.x, pose.y);
    let heading = pose.theta - grid.origin().theta;
    let max_cells = geometry.range_max as f64 / res;
    for i in 0..geometry.rays {
        let a = heading + geometry.angle(i) as f64;
        let (dy, dx) = a.sin_cos();
        let t = first_hit(grid, gx, gy, dx, dy, max_cells, obstacles);
        out.ranges[i] = match t {
            Some(t) => (t * res) as f32,
            None => geometry.range_max,
        };
    }
}

/// Parametric distance (in cells) along unit direction (dx, dy) from (x0, y0) to the first
/// obstacle cell, or `None` within `max_t`.
fn first_hit(
    grid: &OccupancyGrid,
    x0: f64,
    y0: f64,
    dx: f64,
    dy: f64,
    max_t: f64,
    obstacles: ObstacleCells,
) -> Option<f64> {
    let is_obs = |c: i64, r: i64| match grid.get(c, r) {
        Some(cell) => match obstacles {
            ObstacleCells::Occupied => cell == crate::Cell::Occupied,
            ObstacleCells::OccupiedOrUnknown => cell != crate::Cell::Free,
        },
        None => false,
    };
    let (mut c, mut r) = (x0.floor() as i64, y0.floor() as i64);
    if is_obs(c, r) {
        return Some(0.0);
    }
    let step_c = if dx > 0.0 { 1 } else { -1 };
    let step_r = if dy > 0.0 { 1 } else { -1 };
    let inv = |d: f64| {
        if d.abs() < 1e-12 {
            f64::INFINITY
        } else {
            1.0 / d.abs()
        }
    };
    let (dt_c, dt_r) = (inv(dx), inv(dy));
    // Parametric distance to the first column / row boundary; infinite for an axis-parallel
    // beam (never 0 * inf = NaN, which would stall the walk).
    let first = |dt: f64, along: f64, cell: i64, pos: f64| {
        if dt.is_infinite() {
            f64::INFINITY
        } else if along > 0.0 {
            (cell as f64 + 1.0 - pos) * dt
        } else {
            (pos - cell as f64) * dt
        }
    };
    let mut t_c = first(dt_c, dx, c, x0);
    let mut t_r = first(dt_r, dy, r, y0);
    loop {
        let t = if t_c < t_r {
            c += step_c;
            let t = t_c;
            t_c += dt_c;
            t
        } else {
            r += step_r;
            let t = t_r;
            t_r += dt_r;
            t
        };
        if t.is_nan() || t > max_t {
            return None;
        }
        if is_obs(c, r) {
            return Some(t);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Cell;

    #[test]
    fn beam_hits_wall_at_known_distance() {
        let mut g = OccupancyGrid::new(100, 100, 0.1, Pose2::default(), Cell::Free).unwrap();
        for r in 0..100 {
            g.set(80, r, Cell::Occupied); // wall face at x = 8.0 m
        }
        let geo = ScanGeometry {
            rays: 4,
            fov: std::f32::consts::TAU,
            range_max: 8.0,
        };
        let mut scan = geo.empty_scan();
        // Robot at (5.05, 5.05) facing +x; beam 2 of 4 (angle 0) points at the wall.
        cast_scan(
            &g,
            Pose2::new(5.05, 5.05, 0.0),
            &geo,
            ObstacleCells::Occupied,
            &mut scan,
        );
        assert!((scan.ranges[2] - 2.95).abs() < 1e-4, "{:?}", scan.ranges);
        assert!(!scan.is_hit(0)); // facing -x: 5 m of free space then the map edge
        // Facing +y, the wall is at beam 1 (angle -π/2 relative to heading).
        cast_scan(
            &g,
            Pose2::new(5.05, 5.05, std::f64::consts::FRAC_PI_2),
            &geo,
            ObstacleCells::Occupied,
            &mut scan,
        );
        assert!((scan.ranges[1] - 2.95).abs() < 1e-4, "{:?}", scan.ranges);
    }

    #[test]
    fn geometry_validation() {
        let ok = ScanGeometry {
            rays: 360,
            fov: std::f32::consts::TAU,
            range_max: 8.0,
        };
        ok.validate("lidar").unwrap();
        assert!((ok.angle_increment() - std::f32::consts::TAU / 360.0).abs() < 1e-7);
        let e = ScanGeometry {
            range_max: f32::NAN,
            ..ok
        }
        .validate("lidar")
        .unwrap_err();
        assert!(e.to_string().contains("lidar.range_max"));
        assert!(ScanGeometry { rays: 0, ..ok }.validate("lidar").is_err());
    }
}
