//! The simulator's state as the ROS 2 messages a robot would publish: what the bags record
//! and what the tests feed the controller.

use nav_grid::{Cell, Scan};
use nav_sim::Layout;
use nav_sim::world::RobotState;

use crate::msgs::{
    Header, LaserScan, MapMetaData, OccupancyGrid, Odometry, Point, Pose, PoseStamped,
    PoseWithCovariance, Quaternion, Time, Transform, TransformStamped, Twist, TwistWithCovariance,
    Vector3,
};

/// A scan in the `frame` frame: the beams of its geometry, no return as +inf (REP 117).
pub fn scan_msg(scan: &Scan, stamp: Time, frame: &str, scan_time: f32) -> LaserScan {
    let g = &scan.geometry;
    LaserScan {
        header: Header {
            stamp,
            frame_id: frame.into(),
        },
        angle_min: g.angle_min(),
        angle_max: g.angle(g.rays - 1),
        angle_increment: g.angle_increment(),
        time_increment: 0.0,
        scan_time,
        range_min: 0.0,
        range_max: g.range_max,
        ranges: (0..g.rays)
            .map(|i| {
                if scan.is_hit(i) {
                    scan.ranges[i]
                } else {
                    f32::INFINITY
                }
            })
            .collect(),
        intensities: Vec::new(),
    }
}

/// Odometry of `robot` (pose in `odom`, twist in `base_link`).
pub fn odom_msg(robot: &RobotState, stamp: Time) -> Odometry {
    Odometry {
        header: Header {
            stamp,
            frame_id: "odom".into(),
        },
        child_frame_id: "base_link".into(),
        pose: PoseWithCovariance {
            pose: pose(robot.pose),
            ..Default::default()
        },
        twist: TwistWithCovariance {
            twist: Twist::planar(robot.v, robot.omega),
            ..Default::default()
        },
    }
}

/// The pose (x, y, θ) as a `geometry_msgs/Pose`.
pub fn pose(p: [f64; 3]) -> Pose {
    Pose {
        position: Point {
            x: p[0],
            y: p[1],
            z: 0.0,
        },
        orientation: Quaternion::from_yaw(p[2]),
    }
}

/// The transform placing `child` at (x, y, θ) in `parent`.
pub fn transform(parent: &str, child: &str, p: [f64; 3], stamp: Time) -> TransformStamped {
    TransformStamped {
        header: Header {
            stamp,
            frame_id: parent.into(),
        },
        child_frame_id: child.into(),
        transform: Transform {
            translation: Vector3 {
                x: p[0],
                y: p[1],
                z: 0.0,
            },
            rotation: Quaternion::from_yaw(p[2]),
        },
    }
}

/// The layout rasterised at `res` metres as map_server publishes a map: 100 blocked, 0 free,
/// origin at (0, 0) of the `map` frame.
pub fn map_msg(layout: &Layout, res: f64, stamp: Time) -> OccupancyGrid {
    let g = layout.rasterise(res);
    OccupancyGrid {
        header: Header {
            stamp,
            frame_id: "map".into(),
        },
        info: MapMetaData {
            map_load_time: stamp,
            resolution: res as f32,
            width: g.width() as u32,
            height: g.height() as u32,
            origin: Pose::default(),
        },
        data: g
            .cells()
            .iter()
            .map(|c| match c {
                Cell::Free => 0,
                Cell::Occupied => 100,
                Cell::Unknown => -1,
            })
            .collect(),
    }
}

/// A goal at (x, y) of the `map` frame.
pub fn goal_msg(goal: [f64; 2], stamp: Time) -> PoseStamped {
    PoseStamped {
        header: Header {
            stamp,
            frame_id: "map".into(),
        },
        pose: pose([goal[0], goal[1], 0.0]),
    }
}
