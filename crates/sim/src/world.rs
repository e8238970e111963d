//! The simulated world: rapier2d holds the static cuboids, the moving obstacles (kinematic
//! bodies) and the robot (a kinematic disc whose collider reports contacts with everything);
//! our own code moves the robot (unicycle kinematics with acceleration limits), the pedestrians
//! and the vehicles, casts the lidar and measures the clearance d_obs.

use nav_grid::Scan;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::*;

use crate::config::RobotConfig;
use crate::error::{Result, SimError};
use crate::geometry::{Layout, Obb, ray_disc};
use crate::scenario::{PedestrianModel, Scenario};

/// A walking person: a disc moving towards random visible waypoints, pausing now and then,
/// keeping away from other people and the robot (a social-force-like repulsion).
#[derive(Debug, Clone, PartialEq)]
pub struct Pedestrian {
    /// Position, metres.
    pub pos: [f64; 2],
    /// Velocity, m/s.
    pub vel: [f64; 2],
    /// Radius, metres.
    pub radius: f64,
    /// Preferred speed, m/s.
    pub speed: f64,
    /// Current waypoint.
    pub waypoint: [f64; 2],
    /// Seconds of pause left.
    pub pause: f64,
}

/// A forklift or AGV: a box shuttling along a lane, stopping for the robot ahead of it.
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    /// Box pose and size.
    pub shape: Obb,
    /// Lane (x0, y0, x1, y1).
    pub lane: [f64; 4],
    /// Position along the lane, metres from (x0, y0).
    pub s: f64,
    /// +1 towards (x1, y1), −1 back.
    pub dir: f64,
    /// Speed, m/s.
    pub speed: f64,
    /// Seconds of pause left.
    pub pause: f64,
}

/// The robot's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotState {
    /// Pose x, y (metres), heading (radians).
    pub pose: [f64; 3],
    /// Linear velocity, m/s.
    pub v: f64,
    /// Angular velocity, rad/s.
    pub omega: f64,
}

/// Advances the unicycle `(x, y, θ)` by `dt` seconds at constant (v, ω): the exact arc.
pub fn unicycle(pose: [f64; 3], v: f64, omega: f64, dt: f64) -> [f64; 3] {
    let [x, y, th] = pose;
    if omega.abs() < 1e-9 {
        [x + v * th.cos() * dt, y + v * th.sin() * dt, th]
    } else {
        let th2 = th + omega * dt;
        [
            x + v / omega * (th2.sin() - th.sin()),
            y - v / omega * (th2.cos() - th.cos()),
            wrap(th2),
        ]
    }
}

/// Wraps an angle to (−π, π].
pub fn wrap(a: f64) -> f64 {
    let t = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if t <= -std::f64::consts::PI {
        t + std::f64::consts::TAU
    } else {
        t
    }
}

/// Largest clearance value reported by [`World::clearance`], metres (beyond it d_obs is capped).
pub const D_OBS_CAP: f64 = 5.0;

/// Parameters of [`PedestrianModel::SocialForce`], Helbing and Molnár (1995), Phys. Rev. E 51,
/// 4282, section III: the values they used.
pub mod social_force {
    /// Relaxation time τ, seconds, of the velocity towards the preferred one.
    pub const TAU: f64 = 0.5;
    /// Strength V₀ of the repulsive potential V₀ e^(−b/σ) between bodies, m²/s².
    pub const V0: f64 = 2.1;
    /// Range σ of the repulsive potential, metres (b: the clearance between the bodies).
    pub const SIGMA: f64 = 0.3;
    /// Half-angle of the field of view, radians (2φ = 200°).
    pub const VIEW_HALF_ANGLE: f64 = 100.0 * std::f64::consts::PI / 180.0;
    /// Weight c of a repulsion from a body outside the field of view.
    pub const BEHIND_WEIGHT: f64 = 0.5;
    /// Maximal speed as a multiple of the preferred speed (v_max = 1.3 v₀).
    pub const SPEED_CAP: f64 = 1.3;
    /// Bodies farther than this clearance, metres, are ignored (the force is below 0.1 % of
    /// its value at contact).
    pub const CUTOFF: f64 = 2.0;
}

/// The world of one episode.
pub struct World {
    /// Static geometry.
    pub layout: Layout,
    /// People.
    pub pedestrians: Vec<Pedestrian>,
    /// Vehicles.
    pub vehicles: Vec<Vehicle>,
    /// Robot.
    pub robot: RobotState,
    robot_cfg: RobotConfig,
    physics: PhysicsWorld,
    robot_body: RigidBodyHandle,
    robot_collider: ColliderHandle,
    mover_bodies: Vec<RigidBodyHandle>,
    pause_p: f64,
    pedestrian_model: PedestrianModel,
    /// Whether the movers react to the robot (`sim.episode.movers`).
    movers_react: bool,
    rng: ChaCha8Rng,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("robot", &self.robot)
            .field("pedestrians", &self.pedestrians.len())
            .field("vehicles", &self.vehicles.len())
            .finish()
    }
}

fn v2(p: [f64; 2]) -> Vector {
    Vector::new(p[0] as f32, p[1] as f32)
}

impl World {
    /// Builds the world of `scenario`, placing its moving obstacles from `seed` (bounded tries;
    /// an error if they cannot be placed).
    pub fn new(scenario: &Scenario, robot_cfg: &RobotConfig, seed: u64) -> Result<Self> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xD1CE_0000_0000_0001);
        let layout = scenario.layout.clone();
        let o = &scenario.obstacles;
        let start = [scenario.start[0], scenario.start[1]];
        let gen_err = |reason: String| SimError::Generation {
            family: scenario.family.clone(),
            seed,
            reason,
        };
        // Obstacles are sampled 0.5 m inside the borders: a smaller world has no room.
        if layout.width < 1.5 || layout.height < 1.5 {
            return Err(gen_err(format!(
                "the layout is {:.2} x {:.2} m, too small (at least 1.5 x 1.5 m)",
                layout.width, layout.height
            )));
        }
        let mut pedestrians: Vec<Pedestrian> = Vec::new();
        for k in 0..o.pedestrians {
            let mut placed = None;
            for _ in 0..500 {
                let p = [
                    rng.random_range(0.5..layout.width - 0.5),
                    rng.random_range(0.5..layout.height - 0.5),
                ];
                let clear = layout.distance(p, 1.0) > o.pedestrian_radius + 0.1;
                let away = dist(p, start) > robot_cfg.radius + o.pedestrian_radius + 1.0
                    && dist(p, scenario.goal) > 1.0;
                let apart = pedestrians
                    .iter()
                    .all(|q| dist(p, q.pos) > 2.0 * o.pedestrian_radius + 0.2);
                if clear && away && apart {
                    placed = Some(p);
                    break;
                }
            }
            let pos = placed.ok_or_else(|| {
                gen_err(format!(
                    "cannot place pedestrian {k} of {} (free space too small)",
                    o.pedestrians
                ))
            })?;
            let speed = rng.random_range(o.pedestrian_speed[0]..=o.pedestrian_speed[1]);
            let mut ped = Pedestrian {
                pos,
                vel: [0.0; 2],
                radius: o.pedestrian_radius,
                speed,
                waypoint: pos,
                pause: 0.0,
            };
            ped.waypoint = pick_waypoint(&layout, &ped, &mut rng);
            pedestrians.push(ped);
        }
        let mut vehicles: Vec<Vehicle> = Vec::new();
        if o.vehicles > 0 && scenario.lanes.is_empty() {
            return Err(gen_err(format!(
                "{} vehicles requested but the layout has no lanes",
                o.vehicles
            )));
        }
        for k in 0..o.vehicles {
            let mut placed = None;
            for _ in 0..200 {
                let lane = scenario.lanes[rng.random_range(0..scenario.lanes.len())];
                let len = dist([lane[0], lane[1]], [lane[2], lane[3]]);
                let s = rng.random_range(0.0..len.max(1e-6));
                let v = vehicle_at(lane, s, o.vehicle_size, 1.0, o.vehicle_speed);
                let away = v.shape.distance(start) > robot_cfg.radius + 2.0;
                let apart = vehicles
                    .iter()
                    .all(|w| dist(w.shape.c, v.shape.c) > o.vehicle_size[0] * 2.0);
                let clear = layout.distance(v.shape.c, 2.0) > o.vehicle_size[1] / 2.0 + 0.05;
                if away && apart && clear {
                    placed = Some(v);
                    break;
                }
            }
            vehicles.push(
                placed.ok_or_else(|| {
                    gen_err(format!("cannot place vehicle {k} of {}", o.vehicles))
                })?,
            );
        }
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::ZERO;
        let ground = physics.insert_body(RigidBodyBuilder::fixed());
        for r in &layout.rects {
            let h = r.half();
            let c = r.centre();
            physics.insert_collider(
                ColliderBuilder::cuboid(h[0] as f32, h[1] as f32).translation(v2(c)),
                Some(ground),
            );
        }
        for d in &layout.discs {
            physics.insert_collider(
                ColliderBuilder::ball(d.r as f32).translation(v2(d.c)),
                Some(ground),
            );
        }
        let mut mover_bodies = Vec::new();
        for p in &pedestrians {
            let b = physics
                .insert_body(RigidBodyBuilder::kinematic_position_based().translation(v2(p.pos)));
            physics.insert_collider(ColliderBuilder::ball(p.radius as f32), Some(b));
            mover_bodies.push(b);
        }
        for v in &vehicles {
            let b = physics.insert_body(
                RigidBodyBuilder::kinematic_position_based()
                    .translation(v2(v.shape.c))
                    .rotation(v.shape.theta as f32),
            );
            physics.insert_collider(
                ColliderBuilder::cuboid(v.shape.half[0] as f32, v.shape.half[1] as f32),
                Some(b),
            );
            mover_bodies.push(b);
        }
        let robot_body = physics.insert_body(
            RigidBodyBuilder::kinematic_position_based()
                .translation(v2(start))
                .rotation(scenario.start[2] as f32),
        );
        // Kinematic bodies only touch dynamic ones by default: ask for every pair so that the
        // robot's contacts with walls and kinematic obstacles are reported.
        let robot_collider = physics.insert_collider(
            ColliderBuilder::ball(robot_cfg.radius as f32)
                .active_collision_types(ActiveCollisionTypes::all()),
            Some(robot_body),
        );
        physics.integration_parameters.dt = 0.1;
        // Queries see the world of the last collision detection: run it once now.
        physics.step();
        Ok(Self {
            layout,
            pedestrians,
            vehicles,
            robot: RobotState {
                pose: scenario.start,
                v: 0.0,
                omega: 0.0,
            },
            robot_cfg: robot_cfg.clone(),
            physics,
            robot_body,
            robot_collider,
            mover_bodies,
            pause_p: o.pause_probability,
            pedestrian_model: o.pedestrian_model,
            movers_react: true,
            rng,
        })
    }

    /// Sets whether the moving obstacles react to the robot ([`crate::MoverMode`]; they do
    /// unless told otherwise). Call before the first step.
    pub fn set_mover_mode(&mut self, mode: crate::MoverMode) {
        self.movers_react = mode == crate::MoverMode::Reactive;
    }

    /// Advances everything by `dt` seconds with the robot commanded to (v_cmd, ω_cmd); the
    /// velocities follow within the acceleration limits. Returns whether rapier finds the
    /// robot's disc overlapping anything at the new positions (its narrow phase refreshed after
    /// the move; tested to agree with [`World::clearance`] < 0 step for step). The episode's
    /// collision rule is `contact || clearance ≤ d_min`, so with d_min > 0 the clearance
    /// usually decides first and rapier is the independent check.
    pub fn step(&mut self, v_cmd: f64, w_cmd: f64, dt: f64) -> bool {
        let rc = &self.robot_cfg;
        let dv = (v_cmd - self.robot.v).clamp(-rc.accel_max * dt, rc.accel_max * dt);
        let dw = (w_cmd - self.robot.omega).clamp(-rc.alpha_max * dt, rc.alpha_max * dt);
        self.robot.v = (self.robot.v + dv).clamp(0.0, rc.v_max);
        self.robot.omega = (self.robot.omega + dw).clamp(-rc.omega_max, rc.omega_max);
        self.robot.pose = unicycle(self.robot.pose, self.robot.v, self.robot.omega, dt);
        self.step_pedestrians(dt);
        self.step_vehicles(dt);
        let p = self.robot.pose;
        if let Some(b) = self.physics.bodies.get_mut(self.robot_body) {
            b.set_next_kinematic_position(Pose::new(v2([p[0], p[1]]), p[2] as f32));
        }
        let n_ped = self.pedestrians.len();
        for (k, h) in self.mover_bodies.iter().enumerate() {
            let pose = if k < n_ped {
                Pose::new(v2(self.pedestrians[k].pos), 0.0)
            } else {
                let s = &self.vehicles[k - n_ped].shape;
                Pose::new(v2(s.c), s.theta as f32)
            };
            if let Some(b) = self.physics.bodies.get_mut(*h) {
                b.set_next_kinematic_position(pose);
            }
        }
        self.physics.integration_parameters.dt = dt as f32;
        self.physics.step();
        // rapier's narrow phase runs at the start of `step`, before the kinematic bodies move:
        // refresh it at the new positions so that the contact reported is this step's.
        self.physics.detect_collisions(&(), &());
        // A contact point at distance ≤ 0 is an overlap (the solver's contacts also hold
        // predicted ones up to the prediction distance ahead, which are not collisions).
        self.physics
            .contact_pairs_with(self.robot_collider)
            .any(|c| {
                c.manifolds()
                    .iter()
                    .any(|m| m.points.iter().any(|p| p.dist <= 0.0))
            })
    }

    /// Moves the pedestrians under the scenario's [`PedestrianModel`]: towards their waypoints
    /// at their preferred speed, pushed away from each other and the robot; a step into a wall
    /// is not taken (the pedestrian stops and picks a new waypoint).
    fn step_pedestrians(&mut self, dt: f64) {
        let robot = [self.robot.pose[0], self.robot.pose[1]];
        let rr = self.robot_cfg.radius;
        let n = self.pedestrians.len();
        for i in 0..n {
            let mut p = self.pedestrians[i].clone();
            if p.pause > 0.0 {
                p.pause -= dt;
                p.vel = [0.0; 2];
                self.pedestrians[i] = p;
                continue;
            }
            let to = [p.waypoint[0] - p.pos[0], p.waypoint[1] - p.pos[1]];
            let d = (to[0] * to[0] + to[1] * to[1]).sqrt();
            if d < 0.3 {
                if self.rng.random_bool(self.pause_probability()) {
                    p.pause = self.rng.random_range(1.0..3.0);
                }
                p.waypoint = pick_waypoint(&self.layout, &p, &mut self.rng);
                self.pedestrians[i] = p;
                continue;
            }
            let v = match self.pedestrian_model {
                PedestrianModel::Unaware => self.repulsion_velocity(i, &p, to, d, robot, rr),
                PedestrianModel::SocialForce => {
                    self.social_force_velocity(i, &p, to, d, robot, rr, dt)
                }
            };
            let next = [p.pos[0] + v[0] * dt, p.pos[1] + v[1] * dt];
            if self.layout.distance(next, p.radius + 0.2) > p.radius + 0.02 {
                p.pos = next;
                p.vel = v;
            } else {
                p.vel = [0.0; 2];
                p.waypoint = pick_waypoint(&self.layout, &p, &mut self.rng);
            }
            self.pedestrians[i] = p;
        }
    }

    /// [`PedestrianModel::Unaware`]: the preferred velocity plus a push of at most 0.6 m/s
    /// from every body within 1.5 m, capped at 1.3 times the preferred speed.
    fn repulsion_velocity(
        &self,
        i: usize,
        p: &Pedestrian,
        to: [f64; 2],
        d: f64,
        robot: [f64; 2],
        rr: f64,
    ) -> [f64; 2] {
        let mut v = [to[0] / d * p.speed, to[1] / d * p.speed];
        // Repulsion from other people and the robot within 1.5 m (social-force-like).
        let mut push = |q: [f64; 2], r: f64| {
            let (dx, dy) = (p.pos[0] - q[0], p.pos[1] - q[1]);
            let dd = (dx * dx + dy * dy).sqrt().max(1e-6);
            let gap = dd - p.radius - r;
            if gap < 1.5 {
                let f = 0.6 * (-gap / 0.4).exp();
                v[0] += f * dx / dd;
                v[1] += f * dy / dd;
            }
        };
        for (j, q) in self.pedestrians.iter().enumerate() {
            if j != i {
                push(q.pos, q.radius);
            }
        }
        if self.movers_react {
            push(robot, rr);
        }
        let sp = (v[0] * v[0] + v[1] * v[1]).sqrt();
        let cap = 1.3 * p.speed.max(0.1);
        if sp > cap {
            v = [v[0] / sp * cap, v[1] / sp * cap];
        }
        v
    }

    /// [`PedestrianModel::SocialForce`]: one explicit Euler step of Helbing and Molnár's
    /// equation of motion, dv/dt = (v₀ e − v)/τ + Σ w(φ) (V₀/σ) e^(−b/σ) n, over the other
    /// pedestrians and the robot (b: clearance, n: unit vector away from the body, w: 1 inside
    /// the field of view, c outside), the speed capped at 1.3 v₀.
    #[allow(clippy::too_many_arguments)]
    fn social_force_velocity(
        &self,
        i: usize,
        p: &Pedestrian,
        to: [f64; 2],
        d: f64,
        robot: [f64; 2],
        rr: f64,
        dt: f64,
    ) -> [f64; 2] {
        use social_force as sf;
        let e = [to[0] / d, to[1] / d];
        let mut a = [
            (p.speed * e[0] - p.vel[0]) / sf::TAU,
            (p.speed * e[1] - p.vel[1]) / sf::TAU,
        ];
        let cos_view = sf::VIEW_HALF_ANGLE.cos();
        let mut repel = |q: [f64; 2], r: f64| {
            let (dx, dy) = (p.pos[0] - q[0], p.pos[1] - q[1]);
            let dd = (dx * dx + dy * dy).sqrt().max(1e-6);
            let b = (dd - p.radius - r).max(0.0);
            if b < sf::CUTOFF {
                let n = [dx / dd, dy / dd];
                // The body is in view when it lies within φ of the walking direction.
                let in_view = -(n[0] * e[0] + n[1] * e[1]) >= cos_view;
                let w = if in_view { 1.0 } else { sf::BEHIND_WEIGHT };
                let f = w * sf::V0 / sf::SIGMA * (-b / sf::SIGMA).exp();
                a[0] += f * n[0];
                a[1] += f * n[1];
            }
        };
        for (j, q) in self.pedestrians.iter().enumerate() {
            if j != i {
                repel(q.pos, q.radius);
            }
        }
        if self.movers_react {
            repel(robot, rr);
        }
        let mut v = [p.vel[0] + a[0] * dt, p.vel[1] + a[1] * dt];
        let sp = (v[0] * v[0] + v[1] * v[1]).sqrt();
        let cap = sf::SPEED_CAP * p.speed.max(0.1);
        if sp > cap {
            v = [v[0] / sp * cap, v[1] / sp * cap];
        }
        v
    }

    fn pause_probability(&self) -> f64 {
        self.pause_p
    }

    fn step_vehicles(&mut self, dt: f64) {
        let robot = [self.robot.pose[0], self.robot.pose[1]];
        let rr = self.robot_cfg.radius;
        for v in &mut self.vehicles {
            if v.pause > 0.0 {
                v.pause -= dt;
                continue;
            }
            // Stop while the robot is within a metre ahead of the vehicle.
            let (s, c) = v.shape.theta.sin_cos();
            let ahead = [
                v.shape.c[0] + c * v.dir * (v.shape.half[0] + 0.6),
                v.shape.c[1] + s * v.dir * (v.shape.half[0] + 0.6),
            ];
            if self.movers_react && dist(ahead, robot) < rr + 0.8 {
                continue;
            }
            let len = dist([v.lane[0], v.lane[1]], [v.lane[2], v.lane[3]]);
            v.s += v.dir * v.speed * dt;
            if v.s >= len || v.s <= 0.0 {
                v.s = v.s.clamp(0.0, len);
                v.dir = -v.dir;
                v.pause = 1.0;
            }
            let nv = vehicle_at(
                v.lane,
                v.s,
                [v.shape.half[0] * 2.0, v.shape.half[1] * 2.0],
                v.dir,
                v.speed,
            );
            v.shape = nv.shape;
        }
    }

    /// The robot's disc radius, metres.
    pub fn robot_radius(&self) -> f64 {
        self.robot_cfg.radius
    }

    /// Exact clearance from the robot's disc to the nearest obstacle (static or moving), metres,
    /// capped at [`D_OBS_CAP`]; negative when overlapping.
    pub fn clearance(&self) -> f64 {
        let p = [self.robot.pose[0], self.robot.pose[1]];
        let r = self.robot_cfg.radius;
        let mut d = self.layout.distance(p, D_OBS_CAP + r);
        for q in &self.pedestrians {
            d = d.min(dist(p, q.pos) - q.radius);
        }
        for v in &self.vehicles {
            d = d.min(v.shape.distance(p));
        }
        (d - r).min(D_OBS_CAP)
    }

    /// Casts `scan.geometry`'s beams from the robot into `scan`: static geometry by the bucket
    /// walk, moving obstacles analytically (only the beams within each one's angular span), plus
    /// Gaussian range noise of standard deviation `noise` metres.
    pub fn scan(&mut self, scan: &mut Scan, noise: f64) {
        let geo = scan.geometry;
        scan.ranges.resize(geo.rays, geo.range_max);
        let [x, y, th] = self.robot.pose;
        let o = [x, y];
        let max = geo.range_max as f64;
        let (amin, inc) = (geo.angle_min() as f64, geo.angle_increment() as f64);
        for i in 0..geo.rays {
            let a = th + amin + i as f64 * inc;
            let d = [a.cos(), a.sin()];
            scan.ranges[i] = self.layout.ray_cast(o, d, max).unwrap_or(max) as f32;
        }
        let hit = |centre: [f64; 2],
                   bound: f64,
                   test: &dyn Fn([f64; 2]) -> Option<f64>,
                   ranges: &mut [f32]| {
            let dc = dist(o, centre);
            if dc - bound > max {
                return;
            }
            let beams: Box<dyn Iterator<Item = usize>> = if dc <= bound {
                Box::new(0..geo.rays)
            } else {
                let span = (bound / dc).asin() + inc;
                let phi = (centre[1] - y).atan2(centre[0] - x) - th - amin;
                let lo = ((phi - span) / inc).floor() as i64;
                let hi = ((phi + span) / inc).ceil() as i64;
                let n = geo.rays as i64;
                if geo.full_circle() {
                    Box::new((lo..=hi).map(move |k| k.rem_euclid(n) as usize))
                } else {
                    Box::new((lo.max(0)..=hi.min(n - 1)).map(|k| k as usize))
                }
            };
            for i in beams {
                let a = th + amin + i as f64 * inc;
                if let Some(t) = test([a.cos(), a.sin()])
                    && t < ranges[i] as f64
                {
                    ranges[i] = t as f32;
                }
            }
        };
        for q in &self.pedestrians {
            let (c, r) = (q.pos, q.radius);
            hit(c, r, &|d| ray_disc(o, d, c, r), &mut scan.ranges);
        }
        for v in &self.vehicles {
            let s = v.shape;
            let bound = (s.half[0] * s.half[0] + s.half[1] * s.half[1]).sqrt();
            hit(s.c, bound, &|d| s.ray(o, d), &mut scan.ranges);
        }
        if noise > 0.0 {
            for r in scan.ranges.iter_mut() {
                if (*r as f64) < max {
                    // Box-Muller from the world's own seeded stream.
                    let (u1, u2): (f64, f64) =
                        (self.rng.random_range(1e-12..1.0), self.rng.random());
                    let g = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                    *r = ((*r as f64 + noise * g).clamp(0.0, max)) as f32;
                }
            }
        }
    }

    /// The same scan through rapier's query pipeline (one BVH ray cast per beam, excluding the
    /// robot): the baseline of `nav bench sim` and the oracle of the lidar tests.
    pub fn scan_rapier(&self, scan: &mut Scan) {
        let geo = scan.geometry;
        scan.ranges.resize(geo.rays, geo.range_max);
        let [x, y, th] = self.robot.pose;
        let filter = QueryFilter::default().exclude_rigid_body(self.robot_body);
        let qp = self.physics.query_pipeline_with_filter(filter);
        for i in 0..geo.rays {
            let a = th + geo.angle(i) as f64;
            let ray = Ray::new(
                Vector::new(x as f32, y as f32),
                Vector::new(a.cos() as f32, a.sin() as f32),
            );
            scan.ranges[i] = qp
                .cast_ray(&ray, geo.range_max, true)
                .map_or(geo.range_max, |(_, t)| t);
        }
    }

    /// Runs rapier's physics step alone (for the benchmark's breakdown).
    pub fn physics_step_only(&mut self) {
        self.physics.step();
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

fn vehicle_at(lane: [f64; 4], s: f64, size: [f64; 2], dir: f64, speed: f64) -> Vehicle {
    let len = dist([lane[0], lane[1]], [lane[2], lane[3]]).max(1e-9);
    let u = [(lane[2] - lane[0]) / len, (lane[3] - lane[1]) / len];
    let c = [lane[0] + u[0] * s, lane[1] + u[1] * s];
    Vehicle {
        shape: Obb {
            c,
            theta: u[1].atan2(u[0]),
            half: [size[0] / 2.0, size[1] / 2.0],
        },
        lane,
        s,
        dir,
        speed,
        pause: 0.0,
    }
}

/// A random waypoint visible from the pedestrian with its body's clearance along the way
/// (20 tries; it stays where it is if none is found).
fn pick_waypoint(layout: &Layout, p: &Pedestrian, rng: &mut ChaCha8Rng) -> [f64; 2] {
    for _ in 0..20 {
        let w = [
            rng.random_range(0.5..layout.width - 0.5),
            rng.random_range(0.5..layout.height - 0.5),
        ];
        let d = dist(w, p.pos);
        let steps = (d / 0.25).ceil() as usize;
        let ok = (0..=steps).all(|k| {
            let t = k as f64 / steps.max(1) as f64;
            let q = [
                p.pos[0] + (w[0] - p.pos[0]) * t,
                p.pos[1] + (w[1] - p.pos[1]) * t,
            ];
            layout.distance(q, p.radius + 0.2) > p.radius + 0.1
        });
        if ok {
            return w;
        }
    }
    p.pos
}
