//! Pictures of grids: free white, occupied black, unknown grey; optionally the distance field
//! shaded over free space (dark blue near obstacles to pale yellow far away).

use std::path::Path;

use crate::distance::DistanceField;
use crate::error::{GridError, Result};
use crate::grid::{Cell, OccupancyGrid};

/// Renders `grid` with image row 0 at the top (the grid's highest row), one pixel per cell.
/// With `distance`, free cells are coloured by their clearance, saturating at `max_m` metres.
pub fn render_grid(
    grid: &OccupancyGrid,
    distance: Option<(&DistanceField, f32)>,
) -> image::RgbImage {
    let (w, h) = (grid.width(), grid.height());
    let mut img = image::RgbImage::new(w as u32, h as u32);
    for row in 0..h {
        let y = (h - 1 - row) as u32;
        for col in 0..w {
            let i = row * w + col;
            let px = match grid.cells()[i] {
                Cell::Occupied => [0, 0, 0],
                Cell::Unknown => [128, 128, 128],
                Cell::Free => match distance {
                    Some((df, max_m)) => ramp((df.distances()[i] / max_m).clamp(0.0, 1.0)),
                    None => [255, 255, 255],
                },
            };
            img.put_pixel(col as u32, y, image::Rgb(px));
        }
    }
    img
}

/// A perceptually ordered blue-to-yellow ramp for t in [0, 1].
fn ramp(t: f32) -> [u8; 3] {
    let stops = [
        [48.0, 18.0, 120.0],
        [33.0, 145.0, 140.0],
        [253.0, 231.0, 37.0],
    ];
    let (a, b, u) = if t < 0.5 {
        (stops[0], stops[1], t * 2.0)
    } else {
        (stops[1], stops[2], t * 2.0 - 1.0)
    };
    [0, 1, 2].map(|k| (a[k] + (b[k] - a[k]) * u).round() as u8)
}

/// Saves an RGB image as PNG (format from the extension: `.png`), written atomically.
pub fn save_png(img: &image::RgbImage, path: &Path) -> Result<()> {
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(|e| GridError::Image {
        path: path.into(),
        reason: e.to_string(),
    })?;
    Ok(nav_core::write_atomic(path, &bytes)?)
}
