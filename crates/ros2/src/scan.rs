//! A `sensor_msgs/LaserScan` of any geometry onto the policy's lidar ([`ScanGeometry`]).
//!
//! Ranges follow REP 117: +inf is "no return", −inf "too near to measure" (an obstacle at
//! `range_min`), NaN and values outside [`range_min`, `range_max`] are invalid and dropped. A
//! scan whose beams and mount match the policy's lidar is copied beam for beam; any other is
//! re-binned: each valid return's end point is moved into the robot frame (the laser's mount
//! from TF) and kept, the nearest per policy beam, in the beam whose angle is nearest. A scan is
//! refused, with the field at fault, when re-binning would leave the policy blind where it was
//! trained to see:
//! - its beams must cover the policy's field of view (`angle_min`, `angle_max`);
//! - its spacing must be at most twice the policy's (`angle_increment`), so no policy beam is
//!   more than one beam away from a measured one;
//! - it must see at least `needed_range` metres (`range_max`: the local map's half-diagonal, or
//!   the policy's own range when shorter);
//! - it must see down to the robot's radius (`range_min`).

use nav_grid::{Scan, ScanGeometry};

use crate::error::{Result, Ros2Error};
use crate::msgs::LaserScan;

/// Where the laser sits on the robot: x, y (metres) and yaw (radians) in `base_link`.
pub type Mount = [f64; 3];

/// The scan mapped onto `geometry`. `needed_range` (metres) is the farthest range the
/// observation uses, `robot_radius` (metres) the nearest that matters.
pub fn map_scan(
    msg: &LaserScan,
    mount: Mount,
    geometry: &ScanGeometry,
    needed_range: f32,
    robot_radius: f32,
) -> Result<Scan> {
    let bad = |field, reason: String| Ros2Error::bad("LaserScan", field, reason);
    let n = msg.ranges.len();
    if n == 0 {
        return Err(bad("ranges", "empty".into()));
    }
    let inc = msg.angle_increment;
    if !(inc.is_finite() && inc > 0.0) {
        return Err(bad(
            "angle_increment",
            format!("{inc} rad must be positive and finite"),
        ));
    }
    if !msg.angle_min.is_finite() {
        return Err(bad("angle_min", format!("{} is not finite", msg.angle_min)));
    }
    let p_inc = geometry.angle_increment();
    if f64::from(inc) > 2.0 * f64::from(p_inc) * (1.0 + 1e-4) {
        return Err(bad(
            "angle_increment",
            format!(
                "{inc} rad is more than twice the policy's {p_inc} rad: beams would be missing"
            ),
        ));
    }
    // The angles the scan covers, each beam standing for half a spacing either side.
    let (s0, s1) = (
        f64::from(msg.angle_min) - f64::from(inc) / 2.0,
        f64::from(msg.angle_min) + (n as f64 - 0.5) * f64::from(inc),
    );
    let tau = std::f64::consts::TAU;
    let slack = f64::from(p_inc) / 2.0 + 1e-4;
    let covered = if geometry.full_circle() {
        s1 - s0 >= tau - slack
    } else {
        // The laser frame's angles of the policy's first and last beam.
        let (p0, p1) = (
            f64::from(geometry.angle_min()) - mount[2],
            f64::from(geometry.angle(geometry.rays - 1)) - mount[2],
        );
        s0 <= p0 + slack && s1 >= p1 - slack
    };
    if !covered {
        return Err(bad(
            "angle_min",
            format!(
                "the beams cover [{:.3}, {:.3}] rad (angle_max {}), the policy's lidar sees {:.3} rad",
                s0, s1, msg.angle_max, geometry.fov
            ),
        ));
    }
    if !(msg.range_max.is_finite() && msg.range_max >= needed_range.min(geometry.range_max)) {
        return Err(bad(
            "range_max",
            format!(
                "{} m is shorter than the {} m the policy's observation reaches",
                msg.range_max,
                needed_range.min(geometry.range_max)
            ),
        ));
    }
    if !(msg.range_min.is_finite() && msg.range_min <= robot_radius) {
        return Err(bad(
            "range_min",
            format!(
                "{} m hides obstacles nearer than the robot's radius ({robot_radius} m)",
                msg.range_min
            ),
        ));
    }
    // REP 117: the range a policy beam reads for one raw value (None: dropped).
    let value = |r: f32| -> Option<f32> {
        if r == f32::NEG_INFINITY {
            Some(msg.range_min)
        } else if r.is_nan() || r == f32::INFINITY || r < msg.range_min || r > msg.range_max {
            None
        } else {
            Some(r)
        }
    };
    let mut out = geometry.empty_scan();
    let same_beams = n == geometry.rays
        && (msg.angle_min - geometry.angle_min()).abs() <= 1e-6
        && (inc - p_inc).abs() <= 1e-7;
    let identity = mount[0] == 0.0 && mount[1] == 0.0 && mount[2] == 0.0;
    if same_beams && identity {
        for (o, &r) in out.ranges.iter_mut().zip(&msg.ranges) {
            if let Some(r) = value(r).filter(|&r| r < geometry.range_max) {
                *o = r;
            }
        }
        return Ok(out);
    }
    let (c, s) = (mount[2].cos(), mount[2].sin());
    let a0 = f64::from(geometry.angle_min());
    for (i, &r) in msg.ranges.iter().enumerate() {
        let Some(r) = value(r) else { continue };
        let a = f64::from(msg.angle_min) + i as f64 * f64::from(inc);
        let (lx, ly) = (f64::from(r) * a.cos(), f64::from(r) * a.sin());
        let (x, y) = (mount[0] + c * lx - s * ly, mount[1] + s * lx + c * ly);
        let (range, angle) = ((x * x + y * y).sqrt() as f32, y.atan2(x));
        if range >= geometry.range_max {
            continue;
        }
        let k = ((angle - a0) / f64::from(p_inc)).round();
        let j = if geometry.full_circle() {
            k.rem_euclid(geometry.rays as f64) as usize
        } else if k < 0.0 || k >= geometry.rays as f64 {
            continue;
        } else {
            k as usize
        };
        if range < out.ranges[j] {
            out.ranges[j] = range;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy() -> ScanGeometry {
        ScanGeometry::default()
    }

    fn scan_of(g: &ScanGeometry, ranges: Vec<f32>) -> LaserScan {
        LaserScan {
            angle_min: g.angle_min(),
            angle_max: g.angle(g.rays - 1),
            angle_increment: g.angle_increment(),
            range_min: 0.05,
            range_max: g.range_max,
            ranges,
            ..Default::default()
        }
    }

    #[test]
    fn the_policys_own_geometry_is_copied_beam_for_beam() {
        let g = policy();
        let mut r: Vec<f32> = (0..g.rays).map(|i| 1.0 + i as f32 * 0.01).collect();
        r[3] = f32::INFINITY;
        r[4] = f32::NAN;
        r[5] = f32::NEG_INFINITY;
        let s = map_scan(&scan_of(&g, r.clone()), [0.0; 3], &g, 4.6, 0.25).expect("maps");
        assert_eq!(s.ranges[0], 1.0);
        assert_eq!(s.ranges[359], r[359]);
        assert!(!s.is_hit(3) && !s.is_hit(4));
        assert_eq!(s.ranges[5], 0.05);
    }

    #[test]
    fn a_finer_scan_keeps_the_nearest_return_of_each_beam() {
        let g = policy();
        let fine = ScanGeometry { rays: 1080, ..g };
        let mut r = vec![f32::INFINITY; 1080];
        r[540] = 2.0; // straight ahead
        r[541] = 1.5; // a third of a degree to the left: the same policy beam
        let s = map_scan(&scan_of(&fine, r), [0.0; 3], &g, 4.6, 0.25).expect("maps");
        assert!((s.ranges[180] - 1.5).abs() < 1e-5, "{}", s.ranges[180]);
        assert_eq!(s.ranges.iter().filter(|&&x| x < 8.0).count(), 1);
    }

    #[test]
    fn a_mounted_laser_is_moved_into_the_robot_frame() {
        let g = policy();
        // The laser 0.2 m ahead of the centre, turned backwards: its beam 0 (−π, i.e. its
        // back) points forward in base_link.
        let mut r = vec![f32::INFINITY; 360];
        r[0] = 1.0;
        let s = map_scan(
            &scan_of(&g, r),
            [0.2, 0.0, std::f64::consts::PI],
            &g,
            4.6,
            0.25,
        )
        .expect("maps");
        assert!((s.ranges[180] - 1.2).abs() < 1e-5, "{}", s.ranges[180]);
    }

    #[test]
    fn scans_that_cannot_be_mapped_are_refused_naming_the_field() {
        let g = policy();
        let field = |m: LaserScan| match map_scan(&m, [0.0; 3], &g, 4.6, 0.25) {
            Err(Ros2Error::BadMessage { field, .. }) => field,
            other => panic!("{other:?}"),
        };
        let ok = scan_of(&g, vec![1.0; 360]);
        let coarse = ScanGeometry { rays: 90, ..g };
        assert_eq!(field(scan_of(&coarse, vec![1.0; 90])), "angle_increment");
        let half = ScanGeometry {
            rays: 180,
            fov: std::f32::consts::PI,
            ..g
        };
        assert_eq!(field(scan_of(&half, vec![1.0; 180])), "angle_min");
        assert_eq!(
            field(LaserScan {
                range_max: 3.0,
                ..ok.clone()
            }),
            "range_max"
        );
        assert_eq!(
            field(LaserScan {
                range_min: 0.4,
                ..ok.clone()
            }),
            "range_min"
        );
        assert_eq!(
            field(LaserScan {
                angle_increment: 0.0,
                ..ok.clone()
            }),
            "angle_increment"
        );
        assert_eq!(
            field(LaserScan {
                ranges: vec![],
                ..ok
            }),
            "ranges"
        );
    }

    #[test]
    fn a_partial_policy_fov_is_covered_by_a_wider_scan() {
        let g = ScanGeometry {
            rays: 181,
            fov: std::f32::consts::PI,
            range_max: 8.0,
        };
        let wide = ScanGeometry {
            rays: 271,
            fov: 270f32.to_radians(),
            range_max: 8.0,
        };
        let mut r = vec![f32::INFINITY; 271];
        r[135] = 3.0;
        let s = map_scan(&scan_of(&wide, r), [0.0; 3], &g, 4.6, 0.25).expect("maps");
        assert!((s.ranges[90] - 3.0).abs() < 1e-5);
    }
}
