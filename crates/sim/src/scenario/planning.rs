//! The inflated planning grid used for reachability and free-space sampling, and path lengths on it.

use super::*;

/// The inflated planning grid of a layout: free cells keep at least `clearance` metres from
/// obstacles.
pub fn planning_grid(layout: &Layout, clearance: f64) -> (OccupancyGrid, DistanceField) {
    let g = layout.rasterise(PLAN_RES);
    let df = DistanceField::compute(&g, ObstacleCells::Occupied);
    let mut inflated = g.clone();
    let keep = df.keeps_clearance(&g, clearance);
    for (c, ok) in inflated.cells_mut().iter_mut().zip(keep) {
        if !ok {
            *c = Cell::Occupied;
        }
    }
    (inflated, df)
}

/// Shortest 8-connected path length (metres, no corner cutting) from `a` to every cell of the
/// free space of `grid` (Dijkstra with octile steps); `f64::INFINITY` where unreachable.
pub fn path_lengths(grid: &OccupancyGrid, a: (usize, usize)) -> Vec<f64> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let (w, h) = (grid.width(), grid.height());
    let mut dist = vec![f64::INFINITY; w * h];
    let mut heap = BinaryHeap::new();
    let start = a.1 * w + a.0;
    dist[start] = 0.0;
    // Costs in integer millimetres so the heap holds an Ord key.
    heap.push(Reverse((0u64, start)));
    let res = grid.resolution();
    while let Some(Reverse((dmm, i))) = heap.pop() {
        let d = dmm as f64 / 1e6;
        if d > dist[i] + 1e-9 {
            continue;
        }
        let (c, r) = ((i % w) as i64, (i / w) as i64);
        for (dx, dy) in crate::guidance::NEIGHBOURS {
            let (nc, nr) = (c + dx, r + dy);
            if !grid.is_free(nc, nr) {
                continue;
            }
            if dx != 0 && dy != 0 && !(grid.is_free(c + dx, r) && grid.is_free(c, r + dy)) {
                continue;
            }
            let step = if dx != 0 && dy != 0 {
                std::f64::consts::SQRT_2
            } else {
                1.0
            } * res;
            let j = nr as usize * w + nc as usize;
            let nd = d + step;
            if nd < dist[j] - 1e-9 {
                dist[j] = nd;
                heap.push(Reverse(((nd * 1e6) as u64, j)));
            }
        }
    }
    dist
}
