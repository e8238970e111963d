//! A top-down raster picture of a scene: the layout (dark grey), vehicle lanes (light grey),
//! vehicles (orange), pedestrians (blue), the robot (green, with a heading dot) and the goal
//! (red). `nav scenario render`, `nav render --out x.png` and the Python package's
//! `render_mode="rgb_array"` draw with it. Plain RGB bytes, no image library: the callers
//! wrap or encode them.

use crate::scenario::Scenario;
use crate::world::World;

/// An RGB image, row 0 at the top (y grows down in pixels, up in the world).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Raster {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width * height * 3` bytes, row-major.
    pub rgb: Vec<u8>,
}

impl Raster {
    fn put(&mut self, x: f64, y: f64, ppm: f64, c: [u8; 3]) {
        let (px, py) = ((x * ppm) as i64, self.height as i64 - 1 - (y * ppm) as i64);
        if px >= 0 && py >= 0 && (px as u32) < self.width && (py as u32) < self.height {
            let i = 3 * (py as usize * self.width as usize + px as usize);
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    fn disc(&mut self, c: [f64; 2], r: f64, ppm: f64, col: [u8; 3]) {
        let mut y = c[1] - r;
        while y <= c[1] + r {
            let mut x = c[0] - r;
            while x <= c[0] + r {
                if (x - c[0]).hypot(y - c[1]) <= r {
                    self.put(x, y, ppm, col);
                }
                x += 0.5 / ppm;
            }
            y += 0.5 / ppm;
        }
    }
}

/// Draws scenario `sc` with the movers of `w` at `ppm` pixels per metre, the robot (radius
/// `radius`, metres) at `robot` (x, y, θ), or at the scenario's start when `None`.
pub fn draw(sc: &Scenario, w: &World, robot: Option<[f64; 3]>, radius: f64, ppm: f64) -> Raster {
    let (wp, hp) = (
        (sc.layout.width * ppm).ceil() as u32,
        (sc.layout.height * ppm).ceil() as u32,
    );
    let mut img = Raster {
        width: wp,
        height: hp,
        rgb: vec![255; wp as usize * hp as usize * 3],
    };
    for l in &sc.lanes {
        let n = ((l[2] - l[0]).hypot(l[3] - l[1]) * ppm) as usize;
        for k in 0..n {
            let t = k as f64 / n.max(1) as f64;
            img.put(
                l[0] + (l[2] - l[0]) * t,
                l[1] + (l[3] - l[1]) * t,
                ppm,
                [200, 200, 200],
            );
        }
    }
    for r in &sc.layout.rects {
        // Whole pixels whose centres lie inside the rectangle.
        let (x0, x1) = (
            (r.min[0] * ppm).round() as i64,
            (r.max[0] * ppm).round() as i64,
        );
        let (y0, y1) = (
            (r.min[1] * ppm).round() as i64,
            (r.max[1] * ppm).round() as i64,
        );
        for py in y0..y1.max(y0 + 1) {
            for px in x0..x1.max(x0 + 1) {
                img.put(
                    (px as f64 + 0.5) / ppm,
                    (py as f64 + 0.5) / ppm,
                    ppm,
                    [40, 40, 40],
                );
            }
        }
    }
    for d in &sc.layout.discs {
        img.disc(d.c, d.r, ppm, [40, 40, 40]);
    }
    for v in &w.vehicles {
        let s = v.shape;
        let r = s.half[0].max(s.half[1]);
        let mut y = s.c[1] - r;
        while y <= s.c[1] + r {
            let mut x = s.c[0] - r;
            while x <= s.c[0] + r {
                if s.distance([x, y]) == 0.0 {
                    img.put(x, y, ppm, [240, 140, 20]);
                }
                x += 0.5 / ppm;
            }
            y += 0.5 / ppm;
        }
    }
    for p in &w.pedestrians {
        img.disc(p.pos, p.radius, ppm, [40, 90, 220]);
    }
    let pose = robot.unwrap_or(sc.start);
    img.disc([pose[0], pose[1]], radius, ppm, [20, 170, 60]);
    let h = [
        pose[0] + radius * 1.8 * pose[2].cos(),
        pose[1] + radius * 1.8 * pose[2].sin(),
    ];
    img.disc(h, radius * 0.3, ppm, [20, 120, 40]);
    img.disc(sc.goal, 0.3, ppm, [220, 30, 30]);
    img
}
