//! The seeded layout generators of the built-in families: warehouse, office, factory, mall.

use super::*;

pub(super) fn walls(w: f64, h: f64) -> Vec<Rect> {
    let t = 0.2;
    vec![
        Rect::new(0.0, 0.0, w, t),
        Rect::new(0.0, h - t, w, t),
        Rect::new(0.0, 0.0, t, h),
        Rect::new(w - t, 0.0, t, h),
    ]
}

pub(super) fn warehouse(
    spec: &ScenarioSpec,
    s: &WarehouseSpec,
    rng: &mut ChaCha8Rng,
) -> (Vec<Rect>, Vec<[f64; 4]>) {
    let (w, h) = (spec.width, spec.height);
    let mut rects = walls(w, h);
    let mut lanes = Vec::new();
    let row_pitch = s.shelf_depth + s.aisle_width;
    let mut y = s.aisle_width;
    while y + s.shelf_depth + s.aisle_width <= h {
        let mut x = s.loading_zone.max(1.5);
        while x + 1.0 < w - s.cross_aisle_width {
            let len =
                (s.shelf_length * rng.random_range(0.75..1.25)).min(w - s.cross_aisle_width - x);
            if len < 1.0 {
                break;
            }
            if !rng.random_bool(s.gap_probability) {
                rects.push(Rect::new(x, y, len, s.shelf_depth));
            }
            x += len + s.cross_aisle_width;
        }
        // The aisle above this row is a forklift lane.
        let ly = y + s.shelf_depth + s.aisle_width / 2.0;
        if ly < h - 1.0 {
            lanes.push([s.loading_zone.max(1.5), ly, w - 1.0, ly]);
        }
        y += row_pitch;
    }
    (rects, lanes)
}

pub(super) fn office(
    spec: &ScenarioSpec,
    s: &OfficeSpec,
    rng: &mut ChaCha8Rng,
) -> (Vec<Rect>, Vec<[f64; 4]>) {
    let (w, h) = (spec.width, spec.height);
    let t = s.wall_thickness;
    let mut rects = walls(w, h);
    let cy0 = (h - s.corridor_width) / 2.0;
    let cy1 = cy0 + s.corridor_width;
    // Rooms above and below the corridor; each room has a door onto the corridor.
    let n = ((w - 0.4) / s.room_size).floor().max(1.0) as usize;
    let rw = (w - 0.4) / n as f64;
    for (wall_y, _above) in [(cy0 - t, false), (cy1, true)] {
        for i in 0..n {
            let x0 = 0.2 + i as f64 * rw;
            let door = x0 + rng.random_range(0.3..(rw - s.door_width - 0.3).max(0.31));
            if door > x0 {
                rects.push(Rect::new(x0, wall_y, door - x0, t));
            }
            let after = door + s.door_width;
            if x0 + rw > after {
                rects.push(Rect::new(after, wall_y, x0 + rw - after, t));
            }
        }
    }
    // Partitions between rooms (floor-to-corridor walls), some with a connecting door.
    for i in 1..n {
        let x = 0.2 + i as f64 * rw - t / 2.0;
        for (y0, y1) in [(0.2, cy0 - t), (cy1 + t, h - 0.2)] {
            if rng.random_bool(0.3) && y1 - y0 > s.door_width + 0.6 {
                let d = rng.random_range(y0 + 0.3..y1 - s.door_width - 0.3);
                rects.push(Rect::new(x, y0, t, d - y0));
                rects.push(Rect::new(x, d + s.door_width, t, y1 - d - s.door_width));
            } else {
                rects.push(Rect::new(x, y0, t, y1 - y0));
            }
        }
    }
    (rects, vec![[1.0, h / 2.0, w - 1.0, h / 2.0]])
}

pub(super) fn factory(
    spec: &ScenarioSpec,
    s: &FactorySpec,
    rng: &mut ChaCha8Rng,
) -> (Vec<Rect>, Vec<[f64; 4]>) {
    let (w, h) = (spec.width, spec.height);
    let mut rects = walls(w, h);
    // Two horizontal AGV lanes at 1/3 and 2/3 of the height stay free.
    let lanes: Vec<[f64; 4]> = [h / 3.0, 2.0 * h / 3.0]
        .iter()
        .map(|&y| [1.0, y, w - 1.0, y])
        .collect();
    let mut placed = 0;
    for _ in 0..s.machines * 50 {
        if placed == s.machines {
            break;
        }
        let (mw, mh) = (
            rng.random_range(s.machine_size[0]..=s.machine_size[1]),
            rng.random_range(s.machine_size[0]..=s.machine_size[1]),
        );
        let (x, y) = (
            rng.random_range(1.0..(w - mw - 1.0).max(1.01)),
            rng.random_range(1.0..(h - mh - 1.0).max(1.01)),
        );
        let r = Rect::new(x, y, mw, mh);
        let on_lane = lanes.iter().any(|l| {
            (l[1] - s.lane_width / 2.0 - 0.3) < r.max[1]
                && r.min[1] < (l[1] + s.lane_width / 2.0 + 0.3)
        });
        // Keep at least 1.2 m between machines so the floor stays connected.
        let crowded = rects[4..]
            .iter()
            .any(|o| o.distance(r.centre()) < 1.2 + r.half()[0].max(r.half()[1]));
        if !on_lane && !crowded {
            rects.push(r);
            placed += 1;
        }
    }
    (rects, lanes)
}

pub(super) fn mall(
    spec: &ScenarioSpec,
    s: &MallSpec,
    rng: &mut ChaCha8Rng,
) -> (Vec<Rect>, Vec<[f64; 4]>) {
    let (w, h) = (spec.width, spec.height);
    let mut rects = walls(w, h);
    // Shop fronts along the top and bottom walls with entrance gaps.
    let mut x = 0.2;
    while x < w - 3.0 {
        let shop = rng.random_range(3.0..6.0f64).min(w - 0.2 - x);
        let gap = 1.2;
        for y in [0.2, h - 0.2 - s.shop_depth] {
            rects.push(Rect::new(x, y, shop - gap, s.shop_depth));
        }
        x += shop;
    }
    // Pillars on a jittered grid in the hall.
    let cols = ((s.pillars as f64).sqrt() * (w / h).sqrt()).ceil().max(1.0) as usize;
    let rows = s.pillars.div_ceil(cols).max(1);
    let mut k = 0;
    for r in 0..rows {
        for c in 0..cols {
            if k == s.pillars {
                break;
            }
            let px = (c as f64 + 0.5) * w / cols as f64 + rng.random_range(-0.5..0.5);
            let py = s.shop_depth
                + 1.5
                + (r as f64 + 0.5) * (h - 2.0 * s.shop_depth - 3.0) / rows as f64;
            rects.push(Rect::new(
                px - s.pillar_size / 2.0,
                py - s.pillar_size / 2.0,
                s.pillar_size,
                s.pillar_size,
            ));
            k += 1;
        }
    }
    (rects, Vec::new())
}
