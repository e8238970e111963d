//! [`OccupancyGrid`]: a 2D tri-state map with a metric frame (ROS `map_server` conventions).

use crate::error::{GridError, Result};

/// A 2D pose: position in metres, heading in radians counter-clockwise from +x.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Pose2 {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// Heading, radians, counter-clockwise from +x.
    pub theta: f64,
}

impl Pose2 {
    /// A pose from its parts (metres, metres, radians).
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    /// Maps a point given in this pose's frame into the parent frame.
    pub fn transform_point(&self, px: f64, py: f64) -> (f64, f64) {
        let (s, c) = self.theta.sin_cos();
        (self.x + c * px - s * py, self.y + s * px + c * py)
    }

    /// Maps a point given in the parent frame into this pose's frame.
    pub fn inverse_transform_point(&self, wx: f64, wy: f64) -> (f64, f64) {
        let (s, c) = self.theta.sin_cos();
        let (dx, dy) = (wx - self.x, wy - self.y);
        (c * dx + s * dy, -s * dx + c * dy)
    }
}

/// The state of one grid cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Cell {
    /// Known free space.
    Free = 0,
    /// Known obstacle.
    Occupied = 1,
    /// Never observed.
    Unknown = 2,
}

/// Counts of each cell state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CellCounts {
    /// Free cells.
    pub free: usize,
    /// Occupied cells.
    pub occupied: usize,
    /// Unknown cells.
    pub unknown: usize,
}

/// A row-major occupancy grid. Row 0 is the bottom row (smallest y), column 0 the left
/// (smallest x), exactly as ROS `nav_msgs/OccupancyGrid`.
///
/// `origin` is the world pose of the outer corner of cell (0, 0); the centre of cell
/// (col `i`, row `j`) is `origin ⊕ ((i + 0.5)·res, (j + 0.5)·res)`, rotated by `origin.theta`.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    width: usize,
    height: usize,
    resolution: f64,
    origin: Pose2,
    cells: Vec<Cell>,
}

impl OccupancyGrid {
    /// A grid of `width x height` cells of `resolution` metres, all set to `fill`.
    ///
    /// Errors if a dimension is zero or the resolution is not a positive finite number.
    pub fn new(
        width: usize,
        height: usize,
        resolution: f64,
        origin: Pose2,
        fill: Cell,
    ) -> Result<Self> {
        if width == 0 || height == 0 {
            return Err(GridError::InvalidGrid(format!(
                "size {width} x {height} has a zero dimension"
            )));
        }
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(GridError::InvalidGrid(format!(
                "resolution {resolution} m/cell must be positive and finite"
            )));
        }
        if !(origin.x.is_finite() && origin.y.is_finite() && origin.theta.is_finite()) {
            return Err(GridError::InvalidGrid(format!(
                "origin {origin:?} must be finite"
            )));
        }
        let n = width
            .checked_mul(height)
            .ok_or_else(|| GridError::InvalidGrid(format!("size {width} x {height} overflows")))?;
        Ok(Self {
            width,
            height,
            resolution,
            origin,
            cells: vec![fill; n],
        })
    }

    /// A grid from row-major cells (row 0 at the bottom).
    pub fn from_cells(
        width: usize,
        height: usize,
        resolution: f64,
        origin: Pose2,
        cells: Vec<Cell>,
    ) -> Result<Self> {
        let mut g = Self::new(width, height, resolution, origin, Cell::Unknown)?;
        if cells.len() != g.cells.len() {
            return Err(GridError::InvalidGrid(format!(
                "{} cells given for a {width} x {height} grid",
                cells.len()
            )));
        }
        g.cells = cells;
        Ok(g)
    }

    /// Width in cells (number of columns).
    pub fn width(&self) -> usize {
        self.width
    }
    /// Height in cells (number of rows).
    pub fn height(&self) -> usize {
        self.height
    }
    /// Cell size in metres.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }
    /// World pose of the outer corner of cell (0, 0).
    pub fn origin(&self) -> Pose2 {
        self.origin
    }
    /// Row-major cells, row 0 at the bottom.
    pub fn cells(&self) -> &[Cell] {
        &self.cells
    }
    /// Mutable row-major cells, row 0 at the bottom.
    pub fn cells_mut(&mut self) -> &mut [Cell] {
        &mut self.cells
    }

    /// Flat index of (col, row). Panics if out of bounds (a programmer error).
    #[inline]
    pub fn index(&self, col: usize, row: usize) -> usize {
        assert!(
            col < self.width && row < self.height,
            "cell ({col}, {row}) outside a {} x {} grid",
            self.width,
            self.height
        );
        row * self.width + col
    }

    /// The cell at (col, row), or `None` outside the grid.
    #[inline]
    pub fn get(&self, col: i64, row: i64) -> Option<Cell> {
        if col < 0 || row < 0 || col as usize >= self.width || row as usize >= self.height {
            None
        } else {
            Some(self.cells[row as usize * self.width + col as usize])
        }
    }

    /// Sets the cell at (col, row). Panics if out of bounds.
    pub fn set(&mut self, col: usize, row: usize, cell: Cell) {
        let i = self.index(col, row);
        self.cells[i] = cell;
    }

    /// Whether (col, row) is inside and free.
    #[inline]
    pub fn is_free(&self, col: i64, row: i64) -> bool {
        self.get(col, row) == Some(Cell::Free)
    }

    /// The (col, row) of the cell containing world point (x, y) in metres, or `None` outside.
    pub fn world_to_cell(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let (fx, fy) = self.world_to_grid(x, y);
        let (c, r) = (fx.floor(), fy.floor());
        if c < 0.0 || r < 0.0 || c >= self.width as f64 || r >= self.height as f64 {
            None
        } else {
            Some((c as usize, r as usize))
        }
    }

    /// Continuous grid coordinates (in cells, from the origin corner) of world point (x, y).
    pub fn world_to_grid(&self, x: f64, y: f64) -> (f64, f64) {
        let (lx, ly) = self.origin.inverse_transform_point(x, y);
        (lx / self.resolution, ly / self.resolution)
    }

    /// World coordinates (metres) of the centre of cell (col, row).
    pub fn cell_to_world(&self, col: usize, row: usize) -> (f64, f64) {
        self.origin.transform_point(
            (col as f64 + 0.5) * self.resolution,
            (row as f64 + 0.5) * self.resolution,
        )
    }

    /// Size in metres (width, height).
    pub fn extent(&self) -> (f64, f64) {
        (
            self.width as f64 * self.resolution,
            self.height as f64 * self.resolution,
        )
    }

    /// How many cells are free, occupied and unknown.
    pub fn counts(&self) -> CellCounts {
        let mut c = CellCounts::default();
        for &cell in &self.cells {
            match cell {
                Cell::Free => c.free += 1,
                Cell::Occupied => c.occupied += 1,
                Cell::Unknown => c.unknown += 1,
            }
        }
        c
    }

    /// Size in cells of the largest 4-connected component of free cells (0 if none is free).
    pub fn largest_free_component(&self) -> usize {
        let mut label = vec![false; self.cells.len()];
        let mut stack = Vec::new();
        let mut best = 0;
        for start in 0..self.cells.len() {
            if label[start] || self.cells[start] != Cell::Free {
                continue;
            }
            label[start] = true;
            stack.push(start);
            let mut size = 0;
            while let Some(i) = stack.pop() {
                size += 1;
                let (c, r) = (i % self.width, i / self.width);
                let mut visit = |j: usize| {
                    if !label[j] && self.cells[j] == Cell::Free {
                        label[j] = true;
                        stack.push(j);
                    }
                };
                if c > 0 {
                    visit(i - 1);
                }
                if c + 1 < self.width {
                    visit(i + 1);
                }
                if r > 0 {
                    visit(i - self.width);
                }
                if r + 1 < self.height {
                    visit(i + self.width);
                }
            }
            best = best.max(size);
        }
        best
    }

    /// A coarser grid, `factor` cells per side merged into one (resolution times `factor`).
    /// A coarse cell is occupied if any fine cell is, else free if any is free, else unknown;
    /// partial blocks at the top/right edge are merged the same way.
    pub fn downsample(&self, factor: usize) -> Result<Self> {
        if factor == 0 {
            return Err(GridError::InvalidGrid("down-sampling factor 0".into()));
        }
        let (w, h) = (self.width.div_ceil(factor), self.height.div_ceil(factor));
        let mut out = Self::new(
            w,
            h,
            self.resolution * factor as f64,
            self.origin,
            Cell::Unknown,
        )?;
        for r in 0..self.height {
            for c in 0..self.width {
                let src = self.cells[r * self.width + c];
                let dst = &mut out.cells[(r / factor) * w + c / factor];
                *dst = match (*dst, src) {
                    (Cell::Occupied, _) | (_, Cell::Occupied) => Cell::Occupied,
                    (Cell::Free, _) | (_, Cell::Free) => Cell::Free,
                    _ => Cell::Unknown,
                };
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn world_cell_round_trip_with_rotated_origin() {
        let g = OccupancyGrid::new(10, 5, 0.5, Pose2::new(1.0, -2.0, 0.3), Cell::Free).unwrap();
        for r in 0..5 {
            for c in 0..10 {
                let (x, y) = g.cell_to_world(c, r);
                assert_eq!(g.world_to_cell(x, y), Some((c, r)));
            }
        }
        assert_eq!(g.world_to_cell(-100.0, 0.0), None);
    }

    #[test]
    fn row_zero_is_bottom() {
        let g = OccupancyGrid::new(4, 4, 1.0, Pose2::default(), Cell::Free).unwrap();
        assert_eq!(g.world_to_cell(0.5, 0.5), Some((0, 0)));
        assert_eq!(g.world_to_cell(3.5, 0.5), Some((3, 0)));
        assert_eq!(g.world_to_cell(0.5, 3.5), Some((0, 3)));
    }

    #[test]
    fn rejects_bad_dimensions() {
        assert!(OccupancyGrid::new(0, 3, 1.0, Pose2::default(), Cell::Free).is_err());
        assert!(OccupancyGrid::new(3, 3, -1.0, Pose2::default(), Cell::Free).is_err());
        assert!(OccupancyGrid::new(3, 3, f64::NAN, Pose2::default(), Cell::Free).is_err());
    }

    #[test]
    fn components_and_downsample() {
        let mut g = OccupancyGrid::new(5, 3, 1.0, Pose2::default(), Cell::Free).unwrap();
        for r in 0..3 {
            g.set(2, r, Cell::Occupied);
        }
        assert_eq!(g.largest_free_component(), 6);
        let d = g.downsample(2).unwrap();
        assert_eq!((d.width(), d.height()), (3, 2));
        assert_eq!(d.get(1, 0), Some(Cell::Occupied));
        assert_eq!(d.get(0, 0), Some(Cell::Free));
        assert_eq!(d.resolution(), 2.0);
    }
}
