//! The BARN benchmark (Perille, Truong, Xiao & Stone, "Benchmarking Metric Ground Navigation",
//! SSRR 2020), as the ICRA BARN Challenge runs it: 300 static worlds of identical cylinders and,
//! per world, the generator's reference path across its 30 x 30 grid.
//!
//! Data: a folder with `barn_cylinders.csv` (`world_idx,cylinder_idx,x_m,y_m,radius_m`, every
//! cylinder of every `world_{i}.world`, world frame, metres) and `path_files/path_{i}.npy`
//! (NumPy v1.0, `<i8`, shape (N, 2): rows (r, c) of grid cells), as in `../shared/data/barn`.
//!
//! The challenge's conventions, taken from its `run.py` (Daffan/the-barn-challenge): the robot
//! starts at [`INIT_POSITION`] (world frame, facing +y), the goal is [`GOAL_OFFSET`] from it,
//! the time limit is 100 s, a path cell (x, y) maps to (0.15·x − 4.575, 0.15·y + 5.075)
//! ([`path_cell_to_world`]), and the optimal time of the score is the length of
//! start → mapped path → goal over 2 m/s ([`reference_length`], [`score_2024`]).

use std::path::Path;

use crate::error::{GridError, Result};

/// Start pose in the world frame: x, y (metres), heading (radians), as the challenge's `run.py`.
pub const INIT_POSITION: [f64; 3] = [-2.0, 3.0, 1.57];
/// Goal relative to the start position, metres (`run.py`'s `GOAL_POSITION`).
pub const GOAL_OFFSET: [f64; 2] = [0.0, 10.0];
/// Time limit of an episode, seconds.
pub const TIME_LIMIT: f64 = 100.0;
/// Success radius around the goal, metres (`run.py` stops when the robot is within 1 m).
pub const GOAL_RADIUS: f64 = 1.0;
/// Distance the robot must move from the start before the clock of the score starts, metres.
pub const START_DISTANCE: f64 = 0.1;
/// Number of worlds.
pub const WORLDS: usize = 300;
/// Cell size of the BARN grid (the cylinder lattice), metres.
pub const CELL: f64 = 0.15;
/// Half extents (length, width) of the Jackal's footprint rectangle in the challenge's costmap
/// settings, metres (`footprint: [[-0.21, -0.165], [-0.21, 0.165], [0.21, 0.165], [0.21,
/// -0.165]]`, Daffan/the-barn-challenge `jackal_helper/configs/params/costmap_common_params.yaml`).
pub const JACKAL_HALF_EXTENTS: [f64; 2] = [0.21, 0.165];

/// Radius of the disc that circumscribes the Jackal's footprint, metres (≈ 0.267): the disc
/// robot of our simulator that is never smaller than the Jackal.
pub fn jackal_radius() -> f64 {
    JACKAL_HALF_EXTENTS[0].hypot(JACKAL_HALF_EXTENTS[1])
}

/// Name of the score formula's version, written into every result that carries the score.
pub const SCORE_VERSION: &str =
    "barn-2024: success * OT / clip(AT, 2 OT, 8 OT), OT = reference length / 2 m/s";

/// The goal in the world frame, metres.
pub fn goal() -> [f64; 2] {
    [
        INIT_POSITION[0] + GOAL_OFFSET[0],
        INIT_POSITION[1] + GOAL_OFFSET[1],
    ]
}

/// A cylinder of a world: centre (world frame) and radius, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder {
    /// Centre x, metres.
    pub x: f64,
    /// Centre y, metres.
    pub y: f64,
    /// Radius, metres.
    pub radius: f64,
}

/// Reads `barn_cylinders.csv`: the cylinders of every world, indexed by world.
pub fn load_cylinders(csv: &Path) -> Result<Vec<Vec<Cylinder>>> {
    let text = std::fs::read_to_string(csv).map_err(|e| GridError::io(csv, e))?;
    let fmt = |line: usize, reason: String| GridError::Format {
        path: csv.into(),
        line,
        reason,
    };
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == "world_idx,cylinder_idx,x_m,y_m,radius_m" => {}
        _ => {
            return Err(fmt(
                1,
                "expected the header `world_idx,cylinder_idx,x_m,y_m,radius_m`".into(),
            ));
        }
    }
    let mut worlds: Vec<Vec<Cylinder>> = vec![Vec::new(); WORLDS];
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 5 {
            return Err(fmt(i + 1, format!("expected 5 fields, found {}", f.len())));
        }
        let world: usize = f[0]
            .trim()
            .parse()
            .map_err(|_| fmt(i + 1, format!("world index `{}` is not an integer", f[0])))?;
        if world >= WORLDS {
            return Err(fmt(
                i + 1,
                format!("world index {world} is not below {WORLDS}"),
            ));
        }
        let num = |k: usize, what: &str| -> Result<f64> {
            let v: f64 = f[k]
                .trim()
                .parse()
                .map_err(|_| fmt(i + 1, format!("{what} `{}` is not a number", f[k])))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(fmt(i + 1, format!("{what} is not finite")))
            }
        };
        let (x, y, radius) = (num(2, "x_m")?, num(3, "y_m")?, num(4, "radius_m")?);
        if radius <= 0.0 {
            return Err(fmt(i + 1, format!("radius {radius} must be positive")));
        }
        worlds[world].push(Cylinder { x, y, radius });
    }
    if let Some(w) = worlds.iter().position(Vec::is_empty) {
        return Err(fmt(0, format!("world {w} has no cylinder")));
    }
    Ok(worlds)
}

/// Reads a reference path `path_{i}.npy`: NumPy format 1.0, little-endian int64, C order,
/// shape (N, 2); rows (r, c) of BARN grid cells.
pub fn load_path(npy: &Path) -> Result<Vec<(i64, i64)>> {
    let bytes = std::fs::read(npy).map_err(|e| GridError::io(npy, e))?;
    let bad = |reason: String| GridError::InvalidField {
        path: npy.into(),
        field: "npy".into(),
        reason,
    };
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad("not a NumPy .npy file (magic missing)".into()));
    }
    let (major, header_len, start) = match bytes[6] {
        1 => (1, u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            bytes[6],
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(bad(format!("unsupported .npy version {v}"))),
    };
    let header = bytes
        .get(start..start + header_len)
        .ok_or_else(|| bad(format!("header of {header_len} bytes is truncated")))?;
    let header = std::str::from_utf8(header).map_err(|_| bad("header is not text".into()))?;
    let compact: String = header.chars().filter(|c| !c.is_whitespace()).collect();
    if !compact.contains("'descr':'<i8'") {
        return Err(bad(format!(
            "dtype must be little-endian int64 ('<i8'), header: {header}"
        )));
    }
    if !compact.contains("'fortran_order':False") {
        return Err(bad("Fortran-ordered arrays are not supported".into()));
    }
    let shape = compact
        .split("'shape':(")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| bad(format!("no shape in header: {header}")))?;
    let dims: Vec<usize> = shape
        .split(',')
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| bad(format!("shape `({shape})` is not a tuple of integers")))?;
    if dims.len() != 2 || dims[1] != 2 {
        return Err(bad(format!("shape must be (N, 2), found ({shape})")));
    }
    let data = &bytes[start + header_len..];
    let n = dims[0];
    if data.len() != n * 2 * 8 {
        return Err(bad(format!(
            "{} data bytes for shape ({n}, 2) of int64 (version {major})",
            data.len()
        )));
    }
    let v = |k: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&data[8 * k..8 * k + 8]);
        i64::from_le_bytes(b)
    };
    Ok((0..n).map(|i| (v(2 * i), v(2 * i + 1))).collect())
}

/// `run.py`'s `path_coord_to_gazebo_coord`: a path row (x, y) to world metres,
/// (0.15·x − 4.575, 0.15·y + 5.075).
pub fn path_cell_to_world(x: i64, y: i64) -> [f64; 2] {
    let r = CELL / 2.0;
    [
        x as f64 * CELL + (-r - 30.0 * CELL),
        y as f64 * CELL + (r + 5.0),
    ]
}

/// The data folder's inferred link between a path cell (r, c) and the cylinder lattice
/// (`../shared/data/README.md` §3): world x = −4.425 + 0.15·r, y = 5.175 + 0.15·c, the centre
/// of lattice cell k = 29 − r, m = 34 + c. Used to read occupancy along the path; the score uses
/// [`path_cell_to_world`], as the challenge does.
pub fn path_cell_to_lattice_centre(r: i64, c: i64) -> [f64; 2] {
    [-4.425 + CELL * r as f64, 5.175 + CELL * c as f64]
}

/// Length of the challenge's reference path, metres: the start, the path's cells mapped by
/// [`path_cell_to_world`], then the goal, summed straight segment by segment (`run.py`).
pub fn reference_length(path: &[(i64, i64)]) -> f64 {
    let mut pts = vec![[INIT_POSITION[0], INIT_POSITION[1]]];
    pts.extend(path.iter().map(|&(x, y)| path_cell_to_world(x, y)));
    pts.push(goal());
    pts.windows(2)
        .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
        .sum()
}

/// The 2024 BARN score of one episode: `success · OT / clip(AT, 2·OT, 8·OT)`, with OT the
/// optimal time (reference length / 2 m/s) and AT the actual time, seconds. At most 0.5.
pub fn score_2024(success: bool, optimal_time: f64, actual_time: f64) -> f64 {
    if !success || optimal_time <= 0.0 {
        return 0.0;
    }
    optimal_time / actual_time.clamp(2.0 * optimal_time, 8.0 * optimal_time)
}

/// Side of the BARN obstacle field in cells.
pub const FIELD: usize = 30;

/// The 30 x 30 obstacle field of a world in path coordinates: `field[r][c]` is occupied when a
/// cylinder is centred on lattice cell (k = 29 − r, m = 34 + c), the inferred convention of
/// [`path_cell_to_lattice_centre`]. Cells enclosed by occupied ones (the generator omits the
/// cylinders whose eight neighbours are all filled) count as occupied.
pub fn field_grid(cylinders: &[Cylinder]) -> [[bool; FIELD]; FIELD] {
    let mut g = [[false; FIELD]; FIELD];
    for cyl in cylinders {
        for (r, row) in g.iter_mut().enumerate() {
            for (c, cell) in row.iter_mut().enumerate() {
                let p = path_cell_to_lattice_centre(r as i64, c as i64);
                if (cyl.x - p[0]).abs() < 1e-6 && (cyl.y - p[1]).abs() < 1e-6 {
                    *cell = true;
                }
            }
        }
    }
    // Fill interiors: a free cell whose 8 neighbours (inside the field) are all occupied.
    let snapshot = g;
    for (r, row) in g.iter_mut().enumerate().take(FIELD - 1).skip(1) {
        for (c, cell) in row.iter_mut().enumerate().take(FIELD - 1).skip(1) {
            *cell |= (r - 1..=r + 1)
                .all(|rr| (c - 1..=c + 1).all(|cc| (rr, cc) == (r, c) || snapshot[rr][cc]));
        }
    }
    g
}

/// The five difficulty metrics of Perille et al. (2020), averaged over the cells of the
/// reference path (tortuosity: of the whole path), in cells of the 30 x 30 field (0.15 m).
/// Computed here from the world's cylinders, not read from the BARN metric files (which are
/// not in `../shared/data`); the generator computed them on its configuration-space grid,
/// we on the occupancy grid of [`field_grid`], so the values are comparable in kind, not equal.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Difficulty {
    /// Distance to the closest obstacle: Euclidean, to the nearest occupied cell (cells).
    pub closest_obstacle: f64,
    /// Average visibility: free cells seen along the 8 compass directions before an obstacle,
    /// averaged over the directions that meet one inside the field (cells).
    pub visibility: f64,
    /// Dispersion: of 16 rays (compass and the 8 between them) reaching 3 cells, how often
    /// consecutive rays differ in whether they meet an obstacle (0-16).
    pub dispersion: f64,
    /// Characteristic dimension: the shortest free width through the cell over the vertical,
    /// horizontal and two diagonal axes (cells).
    pub characteristic_dimension: f64,
    /// Tortuosity: the path's length over its start-to-end distance (≥ 1).
    pub tortuosity: f64,
}

/// [`Difficulty`] of a world from its cylinders and reference path.
pub fn difficulty(cylinders: &[Cylinder], path: &[(i64, i64)]) -> Difficulty {
    let g = field_grid(cylinders);
    let n = FIELD as i64;
    let occ =
        |r: i64, c: i64| (0..n).contains(&r) && (0..n).contains(&c) && g[r as usize][c as usize];
    let inside = |r: i64, c: i64| (0..n).contains(&r) && (0..n).contains(&c);
    let occupied: Vec<(i64, i64)> = (0..n)
        .flat_map(|r| (0..n).map(move |c| (r, c)))
        .filter(|&(r, c)| occ(r, c))
        .collect();
    let closest = |r: i64, c: i64| {
        occupied
            .iter()
            .map(|&(a, b)| (((a - r).pow(2) + (b - c).pow(2)) as f64).sqrt())
            .fold((n as f64 - 1.0) / 2.0, f64::min)
    };
    let visibility = |r: i64, c: i64| {
        let (mut total, mut count) = (0.0, 0);
        for (dr, dc) in [
            (-1, -1),
            (-1, 0),
            (-1, 1),
            (0, -1),
            (0, 1),
            (1, -1),
            (1, 0),
            (1, 1),
        ] {
            let (mut rr, mut cc, mut seen) = (r, c, 0.0);
            while inside(rr, cc) && !occ(rr, cc) {
                seen += 1.0;
                rr += dr;
                cc += dc;
            }
            if inside(rr, cc) {
                total += seen;
                count += 1;
            }
        }
        if count == 0 {
            n as f64
        } else {
            total / f64::from(count)
        }
    };
    let dispersion = |r: i64, c: i64| {
        const RAYS: [(i64, i64); 16] = [
            (0, 1),
            (1, 2),
            (1, 1),
            (2, 1),
            (1, 0),
            (2, -1),
            (1, -1),
            (1, -2),
            (0, -1),
            (-2, -1),
            (-1, -1),
            (-1, -2),
            (-1, 0),
            (-2, 1),
            (-1, 1),
            (-1, 2),
        ];
        let hits: Vec<bool> = RAYS
            .iter()
            .map(|&(dr, dc)| {
                let step = if dr.abs() == 2 || dc.abs() == 2 { 2 } else { 1 };
                let (mut rr, mut cc, mut reach) = (r, c, 0);
                while reach < 3 {
                    rr += dr;
                    cc += dc;
                    reach += step;
                    if !inside(rr, cc) {
                        return false;
                    }
                    if occ(rr, cc) {
                        return true;
                    }
                }
                false
            })
            .collect();
        (0..16).filter(|&i| hits[i] != hits[(i + 1) % 16]).count() as f64
    };
    let width = |r: i64, c: i64| {
        [(0, 1), (1, 1), (1, 0), (1, -1)]
            .iter()
            .map(|&(dr, dc): &(i64, i64)| {
                let step = if dr != 0 && dc != 0 {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                };
                let mut w = 0.0;
                for s in [1, -1] {
                    let (mut rr, mut cc) = (r + s * dr, c + s * dc);
                    while inside(rr, cc) && !occ(rr, cc) {
                        w += step;
                        rr += s * dr;
                        cc += s * dc;
                    }
                }
                w
            })
            .fold(f64::INFINITY, f64::min)
    };
    let m = path.len().max(1) as f64;
    let mean = |f: &dyn Fn(i64, i64) -> f64| path.iter().map(|&(r, c)| f(r, c)).sum::<f64>() / m;
    let arc: f64 = path
        .windows(2)
        .map(|w| (((w[1].0 - w[0].0).pow(2) + (w[1].1 - w[0].1).pow(2)) as f64).sqrt())
        .sum();
    let chord = match (path.first(), path.last()) {
        (Some(a), Some(b)) => (((b.0 - a.0).pow(2) + (b.1 - a.1).pow(2)) as f64).sqrt(),
        _ => 0.0,
    };
    Difficulty {
        closest_obstacle: mean(&closest),
        visibility: mean(&visibility),
        dispersion: mean(&dispersion),
        characteristic_dimension: mean(&width),
        tortuosity: if chord > 0.0 { arc / chord } else { 1.0 },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_score_on_hand_made_cases() {
        // OT = 5 s: anything at or below 10 s scores the maximum 0.5.
        assert_eq!(score_2024(true, 5.0, 7.0), 0.5);
        assert_eq!(score_2024(true, 5.0, 10.0), 0.5);
        assert!((score_2024(true, 5.0, 20.0) - 0.25).abs() < 1e-12);
        // Beyond 8 OT the score stays at 1/8.
        assert!((score_2024(true, 5.0, 40.0) - 0.125).abs() < 1e-12);
        assert!((score_2024(true, 5.0, 99.0) - 0.125).abs() < 1e-12);
        // A failure scores 0 whatever its time.
        assert_eq!(score_2024(false, 5.0, 7.0), 0.0);
    }

    #[test]
    fn the_run_py_mapping_and_the_goal() {
        assert_eq!(goal(), [-2.0, 13.0]);
        let p = path_cell_to_world(0, 0);
        assert!((p[0] + 4.575).abs() < 1e-12 && (p[1] - 5.075).abs() < 1e-12);
        let q = path_cell_to_world(10, 29);
        assert!((q[0] - (1.5 - 4.575)).abs() < 1e-12 && (q[1] - (4.35 + 5.075)).abs() < 1e-12);
        // A straight path up one column: start → first cell → ... → goal.
        let path: Vec<(i64, i64)> = (0..30).map(|c| (16, c)).collect();
        let first = path_cell_to_world(16, 0);
        let want = ((first[0] + 2.0).powi(2) + (first[1] - 3.0).powi(2)).sqrt()
            + 29.0 * CELL
            + ((first[0] + 2.0).powi(2) + (13.0 - path_cell_to_world(16, 29)[1]).powi(2)).sqrt();
        assert!((reference_length(&path) - want).abs() < 1e-9);
    }

    #[test]
    fn difficulty_of_hand_made_fields() {
        // An empty field and a straight path along row 15: nothing near, nothing to see.
        let straight: Vec<(i64, i64)> = (0..30).map(|c| (15, c)).collect();
        let d = difficulty(&[], &straight);
        assert_eq!(d.tortuosity, 1.0);
        assert_eq!(d.dispersion, 0.0);
        assert_eq!(d.closest_obstacle, 14.5);
        // Two walls of cylinders at rows 13 and 17 either side of the path: a corridor 3 cells
        // wide (rows 14-16), obstacles 2 cells from the path.
        let mut cyl = Vec::new();
        for c in 0..30 {
            for r in [13, 17] {
                let p = path_cell_to_lattice_centre(r, c);
                cyl.push(Cylinder {
                    x: p[0],
                    y: p[1],
                    radius: 0.075,
                });
            }
        }
        // Away from the field's ends, where rays leave the field.
        let inner: Vec<(i64, i64)> = (5..25).map(|c| (15, c)).collect();
        let d = difficulty(&cyl, &inner);
        assert_eq!(d.closest_obstacle, 2.0);
        // Across the corridor the free width is 2 cells (rows 14 and 16 beside row 15).
        assert_eq!(d.characteristic_dimension, 2.0);
        // Sideways the walls are met after 1 free cell past the start cell (2 counted with it);
        // along the corridor no obstacle is met, so those directions do not count.
        assert_eq!(d.visibility, 2.0);
        // Rays up to 3 cells: all but the two along the corridor meet a wall: 4 changes.
        assert_eq!(d.dispersion, 4.0);
        // A detour raises tortuosity above 1.
        let bent = [(15, 0), (16, 1), (15, 2)];
        assert!((difficulty(&cyl, &bent).tortuosity - std::f64::consts::SQRT_2).abs() < 1e-12);
    }

    #[test]
    fn malformed_files_are_rejected_with_their_name() {
        let dir = std::env::temp_dir().join(format!("nav-barn-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("c.csv");
        std::fs::write(
            &csv,
            "world_idx,cylinder_idx,x_m,y_m,radius_m\n0,0,abc,1,0.075\n",
        )
        .unwrap();
        let e = load_cylinders(&csv).map(|_| ()).unwrap_err().to_string();
        assert!(e.contains("c.csv:2") && e.contains("x_m"), "{e}");
        let npy = dir.join("p.npy");
        std::fs::write(&npy, b"not numpy").unwrap();
        let e = load_path(&npy).map(|_| ()).unwrap_err().to_string();
        assert!(e.contains("p.npy") && e.contains("magic"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
