//! ROS `map_server` maps: a YAML description plus a PGM (P2/P5) or PNG image.
//!
//! Pixel rule (nav2 `map_io.cpp`, which agrees with ROS1 on every 8-bit map we have seen):
//! grey value `v` (mean of the colour channels for colour images), `p = (255 - v) / 255`
//! (`v / 255` when `negate` is set); `p >= occupied_thresh` is occupied, `p <= free_thresh`
//! is free, anything else unknown. A pixel with alpha < 255 is unknown (nav2). Image row 0 is
//! the top of the picture, grid row 0 the bottom, so rows are flipped on load and save.
//! `mode: scale` keeps the trinary classification (this crate stores no probabilities);
//! `mode: raw` reads `v` as an occupancy percentage (0..=100, anything else unknown).

use std::path::{Path, PathBuf};

use yaml_rust2::{Yaml, YamlLoader};

use crate::error::{GridError, Result};
use crate::grid::{Cell, OccupancyGrid, Pose2};

/// How pixel values are turned into cells (`mode` in the YAML).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapMode {
    /// Thresholds classify each pixel as occupied, free or unknown (the default).
    Trinary,
    /// As trinary here; ROS would keep the in-between values as probabilities.
    Scale,
    /// The pixel value is the occupancy in percent.
    Raw,
}

/// The fields of a `map_server` YAML file.
#[derive(Debug, Clone, PartialEq)]
pub struct RosMapMeta {
    /// Image path as written in the YAML (relative to the YAML's folder unless absolute).
    pub image: PathBuf,
    /// Metres per pixel, > 0.
    pub resolution: f64,
    /// Pose of the lower-left pixel's corner: x, y in metres and yaw in radians.
    pub origin: Pose2,
    /// Swap black/white semantics.
    pub negate: bool,
    /// Probability at or above which a pixel is occupied, in (0, 1].
    pub occupied_thresh: f64,
    /// Probability at or below which a pixel is free, in [0, occupied_thresh).
    pub free_thresh: f64,
    /// Interpretation mode.
    pub mode: MapMode,
}

fn num(y: &Yaml) -> Option<f64> {
    match y {
        Yaml::Real(s) => s.parse().ok(),
        Yaml::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

impl RosMapMeta {
    /// Parses the YAML text of a map description; `path` is used in error messages.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let docs = YamlLoader::load_from_str(text).map_err(|e| GridError::Yaml {
            path: path.into(),
            reason: e.to_string(),
        })?;
        let doc = docs.into_iter().next().ok_or_else(|| GridError::Yaml {
            path: path.into(),
            reason: "empty document".into(),
        })?;
        if doc.as_hash().is_none() {
            return Err(GridError::Yaml {
                path: path.into(),
                reason: "top level is not a mapping".into(),
            });
        }
        let field = |name: &'static str| -> Result<&Yaml> {
            let v = &doc[name];
            if v.is_badvalue() || v.is_null() {
                Err(GridError::MissingField {
                    path: path.into(),
                    field: name,
                })
            } else {
                Ok(v)
            }
        };
        let number = |name: &'static str| -> Result<f64> {
            let v =
                num(field(name)?).ok_or_else(|| GridError::invalid(path, name, "not a number"))?;
            if !v.is_finite() {
                return Err(GridError::invalid(path, name, format!("{v} is not finite")));
            }
            Ok(v)
        };
        let image = match field("image")? {
            Yaml::String(s) if !s.trim().is_empty() => PathBuf::from(s.trim()),
            _ => return Err(GridError::invalid(path, "image", "not a file name")),
        };
        let resolution = number("resolution")?;
        if resolution <= 0.0 {
            return Err(GridError::invalid(
                path,
                "resolution",
                format!("{resolution} m/pixel must be positive"),
            ));
        }
        let origin = match field("origin")? {
            Yaml::Array(a) if a.len() == 3 => {
                let mut o = [0.0; 3];
                for (k, v) in a.iter().enumerate() {
                    o[k] = num(v).filter(|x| x.is_finite()).ok_or_else(|| {
                        GridError::invalid(
                            path,
                            "origin",
                            "[x, y, yaw] must be three finite numbers",
                        )
                    })?;
                }
                Pose2::new(o[0], o[1], o[2])
            }
            _ => {
                return Err(GridError::invalid(
                    path,
                    "origin",
                    "must be a list [x, y, yaw]",
                ));
            }
        };
        let negate = match field("negate")? {
            Yaml::Integer(0) | Yaml::Boolean(false) => false,
            Yaml::Integer(1) | Yaml::Boolean(true) => true,
            _ => return Err(GridError::invalid(path, "negate", "must be 0 or 1")),
        };
        let occupied_thresh = number("occupied_thresh")?;
        let free_thresh = number("free_thresh")?;
        if !(0.0..=1.0).contains(&occupied_thresh) {
            return Err(GridError::invalid(
                path,
                "occupied_thresh",
                format!("{occupied_thresh} is not in [0, 1]"),
            ));
        }
        if !(0.0..=1.0).contains(&free_thresh) || free_thresh >= occupied_thresh {
            return Err(GridError::invalid(
                path,
                "free_thresh",
                format!("{free_thresh} must be in [0, occupied_thresh = {occupied_thresh})"),
            ));
        }
        let mode = match &doc["mode"] {
            Yaml::BadValue | Yaml::Null => MapMode::Trinary,
            Yaml::String(s) => match s.as_str() {
                "trinary" => MapMode::Trinary,
                "scale" => MapMode::Scale,
                "raw" => MapMode::Raw,
                other => {
                    return Err(GridError::invalid(
                        path,
                        "mode",
                        format!("`{other}` is not one of trinary, scale, raw"),
                    ));
                }
            },
            _ => return Err(GridError::invalid(path, "mode", "must be a string")),
        };
        Ok(Self {
            image,
            resolution,
            origin,
            negate,
            occupied_thresh,
            free_thresh,
            mode,
        })
    }

    /// The cell a pixel of grey value `v` (0..=255) and alpha `a` becomes.
    pub fn classify(&self, v: f64, alpha: u8) -> Cell {
        if self.mode == MapMode::Raw {
            return match v.round() as i64 {
                x if (0..=100).contains(&x) => {
                    let p = x as f64 / 100.0;
                    if p >= self.occupied_thresh {
                        Cell::Occupied
                    } else if p <= self.free_thresh {
                        Cell::Free
                    } else {
                        Cell::Unknown
                    }
                }
                _ => Cell::Unknown,
            };
        }
        if alpha < 255 {
            return Cell::Unknown;
        }
        let p = if self.negate {
            v / 255.0
        } else {
            (255.0 - v) / 255.0
        };
        if p >= self.occupied_thresh {
            Cell::Occupied
        } else if p <= self.free_thresh {
            Cell::Free
        } else {
            Cell::Unknown
        }
    }
}

/// Decodes map image bytes (PGM P2/P5 or PNG, any bit depth, grey or colour) into a grid.
/// `path` is used in error messages only.
pub fn decode_image(bytes: &[u8], meta: &RosMapMeta, path: &Path) -> Result<OccupancyGrid> {
    let img_err = |reason: String| GridError::Image {
        path: path.into(),
        reason,
    };
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| img_err(e.to_string()))?;
    if reader.format().is_none() {
        return Err(img_err(
            "unrecognised image format (expected PGM or PNG)".into(),
        ));
    }
    let img = reader.decode().map_err(|e| img_err(e.to_string()))?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return Err(img_err("image has zero size".into()));
    }
    let colour = img.color();
    let channels = colour.channel_count() as usize;
    let has_alpha = colour.has_alpha();
    let colour_channels = if has_alpha { channels - 1 } else { channels };
    // Work in 16-bit so deep PGMs keep their precision; 8-bit values are scaled exactly (x257).
    let px = img.into_rgba16();
    let mut cells = vec![Cell::Unknown; w * h];
    for (y, row) in px.rows().enumerate() {
        // Image row 0 is the top of the picture; grid row 0 is the bottom.
        let gr = h - 1 - y;
        for (x, p) in row.enumerate() {
            let c = p.0;
            let v16 = if colour_channels == 1 {
                c[0] as f64
            } else {
                (c[0] as f64 + c[1] as f64 + c[2] as f64) / 3.0
            };
            let alpha = if has_alpha { (c[3] >> 8) as u8 } else { 255 };
            cells[gr * w + x] = meta.classify(v16 / 257.0, alpha);
        }
    }
    OccupancyGrid::from_cells(w, h, meta.resolution, meta.origin, cells)
}

/// Loads a ROS map from its YAML file (the image path is resolved against the YAML's folder).
pub fn load_ros_map(yaml_path: impl AsRef<Path>) -> Result<(OccupancyGrid, RosMapMeta)> {
    let yaml_path = yaml_path.as_ref();
    let text = std::fs::read_to_string(yaml_path).map_err(|e| GridError::io(yaml_path, e))?;
    let meta = RosMapMeta::parse(&text, yaml_path)?;
    let image_path = if meta.image.is_absolute() {
        meta.image.clone()
    } else {
        yaml_path
            .parent()
            .unwrap_or_else(|| Path::new("."))
            .join(&meta.image)
    };
    let bytes = std::fs::read(&image_path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => GridError::invalid(
            yaml_path,
            "image",
            format!("image file {} does not exist", image_path.display()),
        ),
        _ => GridError::io(&image_path, e),
    })?;
    let grid = decode_image(&bytes, &meta, &image_path)?;
    Ok((grid, meta))
}

/// Encodes a grid as a binary PGM (P5) with the `map_saver` values: 0 occupied, 254 free,
/// 205 unknown; image row 0 is the grid's top row.
pub fn encode_pgm(grid: &OccupancyGrid) -> Vec<u8> {
    let (w, h) = (grid.width(), grid.height());
    let mut out = format!(
        "P5\n# CREATOR: nav-grid {:.3} m/pix\n{w} {h}\n255\n",
        grid.resolution()
    )
    .into_bytes();
    out.reserve(w * h);
    for y in 0..h {
        let row = h - 1 - y;
        for c in 0..w {
            out.push(match grid.cells()[row * w + c] {
                Cell::Occupied => 0,
                Cell::Free => 254,
                Cell::Unknown => 205,
            });
        }
    }
    out
}

/// Saves `grid` as `<yaml_path>` plus a PGM image beside it (same stem, `.pgm`), with
/// thresholds 0.65 / 0.196 so that loading it back gives the same cells.
pub fn save_ros_map(grid: &OccupancyGrid, yaml_path: impl AsRef<Path>) -> Result<()> {
    let yaml_path = yaml_path.as_ref();
    let pgm_path = yaml_path.with_extension("pgm");
    let image_name = pgm_path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .ok_or_else(|| GridError::invalid(yaml_path, "image", "YAML path has no file name"))?;
    nav_core::write_atomic(&pgm_path, &encode_pgm(grid))?;
    let o = grid.origin();
    let yaml = format!(
        "image: {image_name}\nmode: trinary\nresolution: {}\norigin: [{}, {}, {}]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
        grid.resolution(),
        o.x,
        o.y,
        o.theta
    );
    Ok(nav_core::write_atomic(yaml_path, yaml.as_bytes())?)
}

#[cfg(test)]
mod tests {
    use super::*;

    const YAML: &str = "image: m.pgm\nresolution: 0.05\norigin: [-1, 2.5, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";

    #[test]
    fn parses_fields() {
        let m = RosMapMeta::parse(YAML, Path::new("x.yaml")).unwrap();
        assert_eq!(m.resolution, 0.05);
        assert_eq!(m.origin, Pose2::new(-1.0, 2.5, 0.0));
        assert_eq!(m.mode, MapMode::Trinary);
        assert_eq!(m.classify(0.0, 255), Cell::Occupied);
        assert_eq!(m.classify(89.0, 255), Cell::Occupied);
        assert_eq!(m.classify(205.0, 255), Cell::Unknown);
        assert_eq!(m.classify(206.0, 255), Cell::Free);
        assert_eq!(m.classify(254.0, 0), Cell::Unknown);
    }

    #[test]
    fn rejects_bad_fields() {
        let bad = [
            (YAML.replace("0.05", "-0.05"), "resolution"),
            (YAML.replace("0.05", "0"), "resolution"),
            (YAML.replace("0.05", ".nan"), "resolution"),
            (YAML.replace("image: m.pgm\n", ""), "image"),
            (YAML.replace("[-1, 2.5, 0]", "[1, 2]"), "origin"),
            (YAML.replace("negate: 0", "negate: 3"), "negate"),
            (
                YAML.replace("free_thresh: 0.196", "free_thresh: 0.9"),
                "free_thresh",
            ),
            (format!("{YAML}mode: fancy\n"), "mode"),
        ];
        for (text, field) in bad {
            let e = RosMapMeta::parse(&text, Path::new("bad.yaml")).unwrap_err();
            let msg = e.to_string();
            assert!(
                msg.contains("bad.yaml") && msg.contains(field),
                "{field}: {msg}"
            );
        }
        assert!(RosMapMeta::parse("a: [", Path::new("b.yaml")).is_err());
        assert!(RosMapMeta::parse("- 1\n- 2", Path::new("b.yaml")).is_err());
    }

    #[test]
    fn pgm_round_trip_and_truncation() {
        let meta = RosMapMeta::parse(YAML, Path::new("x.yaml")).unwrap();
        let mut g = OccupancyGrid::new(5, 3, 0.05, meta.origin, Cell::Free).unwrap();
        g.set(0, 0, Cell::Occupied);
        g.set(4, 2, Cell::Unknown);
        let bytes = encode_pgm(&g);
        let back = decode_image(&bytes, &meta, Path::new("m.pgm")).unwrap();
        assert_eq!(back, g);
        let e = decode_image(&bytes[..bytes.len() - 3], &meta, Path::new("m.pgm")).unwrap_err();
        assert!(matches!(e, GridError::Image { .. }), "{e}");
        let p2 = b"P2\n# comment\n3 1\n255\n0 205 254\n";
        let g2 = decode_image(p2, &meta, Path::new("p2.pgm")).unwrap();
        assert_eq!(g2.cells(), &[Cell::Occupied, Cell::Unknown, Cell::Free]);
    }
}
