//! Who caused a collision: the contact between the robot's disc and the nearest obstacle,
//! and nuPlan's at-fault rule adapted to a disc robot.
//!
//! nuPlan counts a collision against the ego vehicle unless the ego was stopped or was struck
//! from behind. A disc has no front or back, so the rule reads the robot's own velocity
//! against the contact: the robot is **not at fault** when it stood still (speed at most
//! [`STANDING_SPEED`]) or when its velocity pointed away from the contact or across it
//! (v · n ≤ 0, n the unit normal from the robot's centre towards the contact point: it was
//! struck from behind or from the side); otherwise (it moved towards the contact) it is at
//! fault. Against static geometry only the robot moves, so such a collision is at fault.
//!
//! The contact point and normal come from parry2d's contact query (`parry2d::query::contact`,
//! the parry2d that rapier2d re-exports, so the types are rapier's) on the real shapes: the
//! robot's ball against a ball (a person, a pillar) or a cuboid (a shelf, a wall, a vehicle).
//! The query runs once per collision, on every obstacle within reach, so it is off the hot
//! path; the clearance that decides *whether* the robot collided stays our own exact geometry.

use rapier2d::parry::query;
use rapier2d::parry::shape::{Ball, Cuboid, Shape};
use rapier2d::prelude::{Pose, Vector};

use crate::world::World;

/// Speed at or below which the robot counts as standing still, m/s.
pub const STANDING_SPEED: f64 = 0.01;

/// What the robot touched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Obstacle {
    /// A wall, shelf, machine or pillar of the layout.
    Static,
    /// A person (index into `World::pedestrians`).
    Pedestrian(usize),
    /// A vehicle (index into `World::vehicles`).
    Vehicle(usize),
}

/// The contact of a collision and its attribution.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CollisionContact {
    /// What the robot touched.
    pub with: Obstacle,
    /// Contact point on the robot's disc, world frame, metres.
    pub point: [f64; 2],
    /// Unit normal from the robot towards the obstacle at the contact.
    pub normal: [f64; 2],
    /// Signed distance between the surfaces, metres (negative: overlap).
    pub distance: f64,
    /// The robot's velocity (vx, vy) when it happened, m/s.
    pub robot_velocity: [f64; 2],
    /// Whether the robot was at fault ([`at_fault`]).
    pub at_fault: bool,
}

/// nuPlan's rule for a disc: at fault unless the robot stood still (|v| ≤
/// [`STANDING_SPEED`]) or its velocity `v` (m/s) pointed away from or across the contact
/// (v · n ≤ 0, `normal` the unit vector from the robot towards the contact).
pub fn at_fault(robot_velocity: [f64; 2], normal: [f64; 2]) -> bool {
    let speed = robot_velocity[0].hypot(robot_velocity[1]);
    speed > STANDING_SPEED && robot_velocity[0] * normal[0] + robot_velocity[1] * normal[1] > 0.0
}

fn v2(p: [f64; 2]) -> Vector {
    Vector::new(p[0] as f32, p[1] as f32)
}

/// How far beyond contact an obstacle is still considered, metres: the collision rule fires at
/// d_obs ≤ d_min, so the touching obstacle is within d_min of the disc.
const REACH: f32 = 0.25;

impl World {
    /// The contact between the robot and the nearest obstacle within 0.25 m of its disc, by
    /// parry2d's contact query, with its attribution; `None` when nothing is that near.
    pub fn collision_contact(&self) -> Option<CollisionContact> {
        let [x, y, th] = self.robot.pose;
        let robot_pose = Pose::new(v2([x, y]), th as f32);
        let robot_ball = Ball::new(self.robot_radius() as f32);
        let mut best: Option<(Obstacle, query::Contact)> = None;
        let mut consider = |with: Obstacle, pose: Pose, shape: &dyn Shape| {
            if let Ok(Some(c)) = query::contact(&robot_pose, &robot_ball, &pose, shape, REACH)
                && best.as_ref().is_none_or(|(_, b)| c.dist < b.dist)
            {
                best = Some((with, c));
            }
        };
        let near = |c: [f64; 2], half: [f64; 2]| {
            (c[0] - x).abs() <= half[0] + 1.0 && (c[1] - y).abs() <= half[1] + 1.0
        };
        for r in &self.layout.rects {
            let (c, h) = (r.centre(), r.half());
            if near(c, h) {
                let cub = Cuboid::new(v2(h));
                consider(Obstacle::Static, Pose::new(v2(c), 0.0), &cub);
            }
        }
        for d in &self.layout.discs {
            if near(d.c, [d.r, d.r]) {
                consider(
                    Obstacle::Static,
                    Pose::new(v2(d.c), 0.0),
                    &Ball::new(d.r as f32),
                );
            }
        }
        for (i, p) in self.pedestrians.iter().enumerate() {
            if near(p.pos, [p.radius, p.radius]) {
                consider(
                    Obstacle::Pedestrian(i),
                    Pose::new(v2(p.pos), 0.0),
                    &Ball::new(p.radius as f32),
                );
            }
        }
        for (i, v) in self.vehicles.iter().enumerate() {
            let s = &v.shape;
            let reach = s.half[0].hypot(s.half[1]);
            if near(s.c, [reach, reach]) {
                let cub = Cuboid::new(v2(s.half));
                consider(
                    Obstacle::Vehicle(i),
                    Pose::new(v2(s.c), s.theta as f32),
                    &cub,
                );
            }
        }
        let (with, c) = best?;
        let robot_velocity = [self.robot.v * th.cos(), self.robot.v * th.sin()];
        let normal = [f64::from(c.normal1.x), f64::from(c.normal1.y)];
        Some(CollisionContact {
            with,
            point: [f64::from(c.point1.x), f64::from(c.point1.y)],
            normal,
            distance: f64::from(c.dist),
            robot_velocity,
            at_fault: at_fault(robot_velocity, normal),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn head_on_is_at_fault() {
        // Driving +x at 0.8 m/s into something on its +x side.
        assert!(at_fault([0.8, 0.0], [1.0, 0.0]));
        // Obliquely towards it (45°) still is.
        let s = std::f64::consts::FRAC_1_SQRT_2;
        assert!(at_fault([0.8, 0.0], [s, s]));
    }

    #[test]
    fn struck_from_behind_or_the_side_is_not() {
        // Driving +x, struck at its back (-x) or exactly at its side (+y).
        assert!(!at_fault([0.8, 0.0], [-1.0, 0.0]));
        assert!(!at_fault([0.8, 0.0], [0.0, 1.0]));
    }

    #[test]
    fn standing_is_never_at_fault() {
        assert!(!at_fault([0.0, 0.0], [1.0, 0.0]));
        assert!(!at_fault([STANDING_SPEED * 0.5, 0.0], [1.0, 0.0]));
        assert!(at_fault([STANDING_SPEED * 2.0, 0.0], [1.0, 0.0]));
    }
}
