//! Moving AI benchmark files: `.map` grids and `.scen` problem lists
//! (N. Sturtevant, "Benchmarks for Grid-Based Pathfinding", 2012).
//!
//! Terrain rule: `.`, `G` and `S` are passable; `@`, `O` (out of bounds), `T` (trees) and `W`
//! (water: "not passable from terrain") are blocked; any other character is an error. Cell
//! `(x, y)` is character `x` of map line `y`, with `(0, 0)` the **top-left** corner; converted
//! to an [`OccupancyGrid`] the rows are flipped (grid row `H - 1 - y`) so that row 0 is at the
//! bottom as everywhere else in this toolkit. A trailing `\r` (CRLF files) is stripped.

use std::path::Path;

use crate::error::{GridError, Result};
use crate::grid::{Cell, OccupancyGrid, Pose2};

/// A Moving AI map, stored as in the file (row 0 = top line).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MovingAiMap {
    width: usize,
    height: usize,
    terrain: Vec<u8>,
}

/// Whether a terrain character is passable for normal-terrain searches.
pub fn is_passable(ch: u8) -> bool {
    matches!(ch, b'.' | b'G' | b'S')
}

fn is_terrain(ch: u8) -> bool {
    matches!(ch, b'.' | b'G' | b'S' | b'@' | b'O' | b'T' | b'W')
}

fn header_value(line: Option<(usize, &str)>, key: &str, path: &Path) -> Result<usize> {
    let (n, line) =
        line.ok_or_else(|| GridError::format(path, 0, format!("missing `{key}` line")))?;
    let mut it = line.split_whitespace();
    match (it.next(), it.next(), it.next()) {
        (Some(k), Some(v), None) if k == key => {
            v.parse::<usize>().ok().filter(|&v| v > 0).ok_or_else(|| {
                GridError::format(
                    path,
                    n,
                    format!("`{key}` must be a positive integer, got `{v}`"),
                )
            })
        }
        _ => Err(GridError::format(
            path,
            n,
            format!("expected `{key} N`, got `{line}`"),
        )),
    }
}

impl MovingAiMap {
    /// Parses the text of a `.map` file; `path` is used in error messages.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        // Trailing newlines end the file; they are not empty map rows.
        let mut lines = text
            .trim_end_matches(['\n', '\r'])
            .split('\n')
            .map(|l| l.strip_suffix('\r').unwrap_or(l))
            .enumerate()
            .map(|(i, l)| (i + 1, l));
        match lines.next() {
            Some((_, l)) if l.split_whitespace().collect::<Vec<_>>() == ["type", "octile"] => {}
            Some((n, l)) => {
                return Err(GridError::format(
                    path,
                    n,
                    format!("expected `type octile`, got `{l}`"),
                ));
            }
            None => return Err(GridError::format(path, 1, "empty file")),
        }
        let height = header_value(lines.next(), "height", path)?;
        let width = header_value(lines.next(), "width", path)?;
        match lines.next() {
            Some((_, "map")) => {}
            Some((n, l)) => {
                return Err(GridError::format(
                    path,
                    n,
                    format!("expected `map`, got `{l}`"),
                ));
            }
            None => return Err(GridError::format(path, 4, "missing `map` line")),
        }
        let cells = width
            .checked_mul(height)
            .filter(|&c| c <= 1 << 28)
            .ok_or_else(|| {
                GridError::format(path, 2, format!("{width} x {height} is too large"))
            })?;
        let mut terrain = Vec::with_capacity(cells);
        let mut rows = 0;
        for (n, line) in lines {
            if rows == height {
                if line.trim().is_empty() {
                    continue;
                }
                return Err(GridError::format(
                    path,
                    n,
                    format!("more than height = {height} map rows"),
                ));
            }
            if line.len() != width {
                return Err(GridError::format(
                    path,
                    n,
                    format!("row has {} characters, width says {width}", line.len()),
                ));
            }
            if let Some(pos) = line.bytes().position(|b| !is_terrain(b)) {
                return Err(GridError::format(
                    path,
                    n,
                    format!(
                        "unknown terrain character {:?} at column {pos}",
                        line.as_bytes()[pos] as char
                    ),
                ));
            }
            terrain.extend_from_slice(line.as_bytes());
            rows += 1;
        }
        if rows != height {
            return Err(GridError::format(
                path,
                4 + rows,
                format!("{rows} map rows, height says {height}"),
            ));
        }
        Ok(Self {
            width,
            height,
            terrain,
        })
    }

    /// Reads and parses a `.map` file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| GridError::io(path, e))?;
        let text = std::str::from_utf8(&bytes)
            .map_err(|e| GridError::format(path, 0, format!("not UTF-8/ASCII: {e}")))?;
        Self::parse(text, path)
    }

    /// Width in cells.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Height in cells.
    pub fn height(&self) -> usize {
        self.height
    }
    /// The terrain character at (x, y), y counted from the top; `None` outside.
    pub fn terrain(&self, x: usize, y: usize) -> Option<u8> {
        (x < self.width && y < self.height).then(|| self.terrain[y * self.width + x])
    }
    /// Whether (x, y) (y from the top) is inside and passable.
    pub fn passable(&self, x: usize, y: usize) -> bool {
        self.terrain(x, y).is_some_and(is_passable)
    }
    /// Row-major passability, row 0 = the file's top line.
    pub fn passable_mask(&self) -> Vec<bool> {
        self.terrain.iter().map(|&c| is_passable(c)).collect()
    }

    /// The grid cell (col, row) of Moving AI coordinates (x, y): row 0 is the bottom.
    pub fn to_grid_cell(&self, x: usize, y: usize) -> (usize, usize) {
        (x, self.height - 1 - y)
    }

    /// As an [`OccupancyGrid`] of `resolution` metres per cell, origin at (0, 0), rows
    /// flipped so row 0 is the bottom. Blocked terrain becomes occupied.
    pub fn to_occupancy(&self, resolution: f64) -> Result<OccupancyGrid> {
        let mut cells = Vec::with_capacity(self.terrain.len());
        for y in (0..self.height).rev() {
            for &c in &self.terrain[y * self.width..(y + 1) * self.width] {
                cells.push(if is_passable(c) {
                    Cell::Free
                } else {
                    Cell::Occupied
                });
            }
        }
        OccupancyGrid::from_cells(self.width, self.height, resolution, Pose2::default(), cells)
    }
}

/// One problem of a `.scen` file (coordinates as in the `.map`: y from the top).
#[derive(Debug, Clone, PartialEq)]
pub struct ScenProblem {
    /// Bucket (floor(optimal_length / 4) in the official files).
    pub bucket: u32,
    /// Map file name as written (resolve by base name).
    pub map_name: String,
    /// Map width the problem was made for.
    pub map_width: usize,
    /// Map height the problem was made for.
    pub map_height: usize,
    /// Start (x, y).
    pub start: (usize, usize),
    /// Goal (x, y).
    pub goal: (usize, usize),
    /// Optimal 8-connected octile length without corner cutting (cells).
    pub optimal_length: f64,
}

/// A parsed `.scen` file.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The problems, in file order.
    pub problems: Vec<ScenProblem>,
}

impl Scenario {
    /// Parses the text of a `.scen` file; `path` is used in error messages.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let mut problems = Vec::new();
        let mut saw_version = false;
        for (i, raw) in text.split('\n').enumerate() {
            let n = i + 1;
            let line = raw.strip_suffix('\r').unwrap_or(raw);
            if line.trim().is_empty() {
                continue;
            }
            if !saw_version {
                let mut it = line.split_whitespace();
                match (it.next(), it.next()) {
                    (Some("version"), Some(v)) if v.parse::<f64>().is_ok() => {
                        saw_version = true;
                        continue;
                    }
                    _ => {
                        return Err(GridError::format(
                            path,
                            n,
                            format!("expected `version N`, got `{line}`"),
                        ));
                    }
                }
            }
            let fields: Vec<&str> = if line.contains('\t') {
                line.split('\t').collect()
            } else {
                line.split_whitespace().collect()
            };
            if fields.len() != 9 {
                return Err(GridError::format(
                    path,
                    n,
                    format!("{} fields, expected 9", fields.len()),
                ));
            }
            let int = |k: usize, name: &str| -> Result<usize> {
                fields[k].trim().parse::<usize>().map_err(|_| {
                    GridError::format(
                        path,
                        n,
                        format!("{name} `{}` is not a non-negative integer", fields[k]),
                    )
                })
            };
            let optimal_length: f64 = fields[8]
                .trim()
                .parse()
                .ok()
                .filter(|x: &f64| x.is_finite() && *x >= 0.0)
                .ok_or_else(|| {
                    GridError::format(
                        path,
                        n,
                        format!(
                            "optimal length `{}` is not a non-negative number",
                            fields[8]
                        ),
                    )
                })?;
            let p = ScenProblem {
                bucket: int(0, "bucket")? as u32,
                map_name: fields[1].trim().to_string(),
                map_width: int(2, "map width")?,
                map_height: int(3, "map height")?,
                start: (int(4, "start x")?, int(5, "start y")?),
                goal: (int(6, "goal x")?, int(7, "goal y")?),
                optimal_length,
            };
            for (what, (x, y)) in [("start", p.start), ("goal", p.goal)] {
                if x >= p.map_width || y >= p.map_height {
                    return Err(GridError::format(
                        path,
                        n,
                        format!(
                            "{what} ({x}, {y}) outside the {} x {} map",
                            p.map_width, p.map_height
                        ),
                    ));
                }
            }
            problems.push(p);
        }
        if !saw_version {
            return Err(GridError::format(
                path,
                1,
                "empty scenario file (no `version` line)",
            ));
        }
        Ok(Self { problems })
    }

    /// Reads and parses a `.scen` file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| GridError::io(path, e))?;
        Self::parse(&text, path)
    }

    /// Checks that every problem names `map_path` (by base name), has its size, and that
    /// start and goal are passable.
    pub fn check_against(
        &self,
        scen_path: &Path,
        map_path: &Path,
        map: &MovingAiMap,
    ) -> Result<()> {
        let want = map_path
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mismatch = |reason: String| GridError::ScenarioMismatch {
            path: scen_path.into(),
            map: map_path.into(),
            reason,
        };
        for (k, p) in self.problems.iter().enumerate() {
            let base = p.map_name.rsplit(['/', '\\']).next().unwrap_or(&p.map_name);
            if base != want {
                return Err(mismatch(format!("problem {k} names map `{}`", p.map_name)));
            }
            if (p.map_width, p.map_height) != (map.width(), map.height()) {
                return Err(mismatch(format!(
                    "problem {k} is for a {} x {} map, the map is {} x {}",
                    p.map_width,
                    p.map_height,
                    map.width(),
                    map.height()
                )));
            }
            for (what, (x, y)) in [("start", p.start), ("goal", p.goal)] {
                if !map.passable(x, y) {
                    return Err(mismatch(format!(
                        "problem {k}: {what} ({x}, {y}) is blocked"
                    )));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MAP: &str = "type octile\nheight 3\nwidth 4\nmap\n.@..\n.T.G\r\nS..W\n";

    #[test]
    fn parses_and_flips() {
        let m = MovingAiMap::parse(MAP, Path::new("t.map")).unwrap();
        assert_eq!((m.width(), m.height()), (4, 3));
        assert!(!m.passable(1, 0) && !m.passable(1, 1) && !m.passable(3, 2));
        assert!(m.passable(3, 1) && m.passable(0, 2));
        let g = m.to_occupancy(1.0).unwrap();
        // Top-left (1, 0) is blocked: grid row 2 (the top), column 1.
        assert_eq!(g.get(1, 2), Some(Cell::Occupied));
        assert_eq!(g.get(0, 0), Some(Cell::Free));
        assert_eq!(g.get(3, 0), Some(Cell::Occupied));
    }

    #[test]
    fn rejects_malformed_maps() {
        for (text, needle) in [
            (
                "type octile\nheight 3\nwidth 4\nmap\n.@..\n.T.G\n",
                "2 map rows",
            ),
            (
                "type octile\nheight 2\nwidth 4\nmap\n.@..\n.T.\n",
                "width says 4",
            ),
            (
                "type octile\nheight 1\nwidth 2\nmap\n.x\n",
                "unknown terrain",
            ),
            ("type hex\nheight 1\nwidth 1\nmap\n.\n", "type octile"),
            ("type octile\nwidth 1\nheight 1\nmap\n.\n", "height"),
            ("", "type octile"),
        ] {
            let e = MovingAiMap::parse(text, Path::new("bad.map"))
                .unwrap_err()
                .to_string();
            assert!(e.contains("bad.map") && e.contains(needle), "{needle}: {e}");
        }
    }

    #[test]
    fn scenario_parse_and_mismatch() {
        let scen = "version 1\n0\tt.map\t4\t3\t0\t2\t3\t1\t3.41421356\n";
        let s = Scenario::parse(scen, Path::new("t.scen")).unwrap();
        assert_eq!(s.problems[0].start, (0, 2));
        let m = MovingAiMap::parse(MAP, Path::new("t.map")).unwrap();
        s.check_against(Path::new("t.scen"), Path::new("dir/t.map"), &m)
            .unwrap();
        let e = s
            .check_against(Path::new("t.scen"), Path::new("other.map"), &m)
            .unwrap_err();
        assert!(e.to_string().contains("names map"), "{e}");
        assert!(
            Scenario::parse(
                "version 1\n0\tt.map\t4\t3\t9\t2\t3\t1\t3.4\n",
                Path::new("t.scen")
            )
            .is_err()
        );
        assert!(Scenario::parse("0\tt.map\t4\t3\t0\t2\t3\t1\t3.4\n", Path::new("t.scen")).is_err());
        assert!(Scenario::parse("version 1\n0\tt.map\t4\n", Path::new("t.scen")).is_err());
    }
}
