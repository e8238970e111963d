//! The moving obstacles: the two pedestrian models (a standing robot is walked into under
//! the unaware one, not under the social force, the default), the variant family files, and the
//! two obstacle modes (replayed crowds do not depend on the robot).

use nav_sim::{Environment, NavEnv, ScenarioSpec};

use crate::env::test_room;
use crate::{lidar, local_map, sim_cfg};

/// One pedestrian walking at 1.3 m/s straight at a robot that stands still, 3 m ahead, under
/// the given model: the smallest clearance over 4 s and the walker's speed one step after it
/// first comes within 0.6 m.
fn walker_meets_a_standing_robot(model: nav_sim::PedestrianModel) -> (f64, f64) {
    let mut sc = test_room(vec![], vec![], [2.0, 2.0, 0.0]);
    sc.obstacles.pedestrians = 1;
    sc.obstacles.pedestrian_model = model;
    let cfg = sim_cfg();
    let mut world = nav_sim::World::new(&sc, &cfg.robot, 7).unwrap();
    world.pedestrians[0] = nav_sim::world::Pedestrian {
        pos: [5.6, 2.0],
        vel: [-1.3, 0.0],
        radius: 0.3,
        speed: 1.3,
        waypoint: [0.5, 2.0],
        pause: 0.0,
    };
    let (mut min_clearance, mut speed_near) = (f64::INFINITY, f64::NAN);
    let mut was_far = true;
    for _ in 0..40 {
        world.step(0.0, 0.0, 0.1);
        min_clearance = min_clearance.min(world.clearance());
        let v = world.pedestrians[0].vel;
        if !was_far && speed_near.is_nan() {
            speed_near = v[0].hypot(v[1]);
        }
        was_far = world.clearance() >= 0.6;
    }
    (min_clearance, speed_near)
}

#[test]
fn unaware_walkers_walk_into_a_standing_robot_and_social_force_ones_do_not() {
    use nav_sim::PedestrianModel;
    let (unaware, _) = walker_meets_a_standing_robot(PedestrianModel::Unaware);
    assert!(unaware <= 0.02, "unaware: min clearance {unaware} m");
    let (social, speed_near) = walker_meets_a_standing_robot(PedestrianModel::SocialForce);
    assert!(social > 0.1, "social force: min clearance {social} m");
    // Inertia: τ = 0.5 s, so a walker does not stop in one 0.1 s step.
    assert!(
        speed_near > 0.3,
        "social force: speed {speed_near} m/s one step after 0.6 m"
    );
}

#[test]
fn the_unaware_variants_change_only_the_pedestrian_model_and_a_typo_is_an_error() {
    use std::path::Path;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/variants");
    for family in ["warehouse", "factory", "mall"] {
        let path = dir.join(format!("{family}-unaware.toml"));
        let variant = ScenarioSpec::load(path.to_str().unwrap()).unwrap();
        assert_eq!(
            variant.obstacles.pedestrian_model,
            nav_sim::PedestrianModel::Unaware
        );
        let mut builtin = ScenarioSpec::load(family).unwrap();
        assert_eq!(
            builtin.obstacles.pedestrian_model,
            nav_sim::PedestrianModel::SocialForce
        );
        builtin.obstacles.pedestrian_model = nav_sim::PedestrianModel::Unaware;
        assert_eq!(
            variant, builtin,
            "{family}: only the pedestrian model may differ"
        );
        // The model's name before 2026-12-24 is still read, as the stress variant.
        let old = std::fs::read_to_string(&path)
            .unwrap()
            .replace("\"unaware\"", "\"repulsion\"");
        assert_eq!(ScenarioSpec::parse(&old, &path).unwrap(), variant);
        let text = std::fs::read_to_string(&path)
            .unwrap()
            .replace("\"unaware\"", "\"unawares\"");
        let err = ScenarioSpec::parse(&text, &path).unwrap_err().to_string();
        assert!(
            err.contains("social_force")
                && err.contains("unaware")
                && err.contains("-unaware.toml"),
            "{err}"
        );
    }
}

/// Collisions of a robot that never moves over the first `n` mall test seeds, under the
/// built-in mall (social force) or its unaware variant.
fn standing_robot_collisions(scenario: &str, n: u64) -> usize {
    let spec = ScenarioSpec::load(scenario).unwrap();
    let seeds = spec.split.seeds(nav_sim::Subset::Test);
    let mut env = NavEnv::new(sim_cfg(), spec, lidar(), local_map()).unwrap();
    let mut hits = 0;
    for seed in seeds.take(n as usize) {
        env.reset(seed).unwrap();
        loop {
            let s = env.step_command(0.0, 0.0);
            if s.terminated || s.truncated {
                hits += usize::from(s.info.event == Some(nav_sim::Event::Collision));
                break;
            }
        }
    }
    hits
}

#[test]
fn a_standing_robot_is_hit_among_unaware_people_and_not_in_the_default_mall() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/variants");
    let unaware = standing_robot_collisions(dir.join("mall-unaware.toml").to_str().unwrap(), 20);
    let default = standing_robot_collisions("mall", 20);
    assert!(
        unaware >= 5,
        "unaware mall: standing robot hit in {unaware} of 20"
    );
    assert_eq!(
        default, 0,
        "default mall: standing robot hit in {default} of 20"
    );
}

/// Pedestrian positions after each step of `steps` steps of one action on mall seed `seed`,
/// until the episode ends.
fn mall_crowd_under(mode: nav_sim::MoverMode, seed: u64, action: usize) -> Vec<Vec<[f64; 2]>> {
    let mut cfg = sim_cfg();
    cfg.episode.movers = mode;
    let mut env = NavEnv::new(
        cfg,
        ScenarioSpec::load("mall").unwrap(),
        lidar(),
        local_map(),
    )
    .unwrap();
    env.reset(seed).unwrap();
    let mut out = Vec::new();
    for _ in 0..150 {
        let s = env.step(action);
        out.push(
            env.world()
                .unwrap()
                .pedestrians
                .iter()
                .map(|p| p.pos)
                .collect(),
        );
        if s.terminated || s.truncated {
            break;
        }
    }
    out
}

#[test]
fn replayed_movers_move_the_same_whatever_the_robot_does_and_reactive_ones_do_not() {
    use nav_sim::MoverMode;
    let cfg = sim_cfg();
    let find = |v: f64| {
        (0..cfg.num_actions())
            .find(|&a| cfg.action(a) == (v, 0.0))
            .unwrap()
    };
    let (stand, ahead) = (find(0.0), find(cfg.robot.v_max));
    let mut reactive_differs = false;
    for seed in 0..4 {
        let (a, b) = (
            mall_crowd_under(MoverMode::Replayed, seed, stand),
            mall_crowd_under(MoverMode::Replayed, seed, ahead),
        );
        let n = a.len().min(b.len());
        assert!(
            n > 5,
            "seed {seed}: episodes of {} and {} steps",
            a.len(),
            b.len()
        );
        assert_eq!(
            a[..n],
            b[..n],
            "replayed, seed {seed}: the crowd depends on the robot"
        );
        let (a, b) = (
            mall_crowd_under(MoverMode::Reactive, seed, stand),
            mall_crowd_under(MoverMode::Reactive, seed, ahead),
        );
        let n = a.len().min(b.len());
        reactive_differs |= a[..n] != b[..n];
    }
    assert!(
        reactive_differs,
        "reactive: the robot never moved anyone in four mall episodes"
    );
}

/// The worked case of docs/metrics.md: a robot at (4, 2) heading +x at 0.4 m/s touches a
/// person of radius 0.3 m whose centre is 0.56 m behind it and 0.1 m to its left (not at fault),
/// or ahead of it (at fault), or while it stands (not at fault); parry2d's contact normal is
/// the direction between the centres, and the point lies on the robot's disc.
#[test]
fn a_collision_is_attributed_by_the_contact_and_the_robots_velocity() {
    let contact_with_person_at = |dx: f64, v: f64| {
        let mut sc = test_room(vec![], vec![], [4.0, 2.0, 0.0]);
        sc.obstacles.pedestrians = 1;
        let mut world = nav_sim::World::new(&sc, &sim_cfg().robot, 7).unwrap();
        world.pedestrians[0].pos = [4.0 + dx, 2.1];
        world.robot.v = v;
        world
            .collision_contact()
            .expect("the person touches the robot")
    };
    let behind = contact_with_person_at(-0.56, 0.4);
    let len = 0.56f64.hypot(0.1);
    assert_eq!(behind.with, nav_sim::Obstacle::Pedestrian(0));
    assert!((behind.normal[0] + 0.56 / len).abs() < 1e-4, "{behind:?}");
    assert!((behind.normal[1] - 0.1 / len).abs() < 1e-4, "{behind:?}");
    let r = sim_cfg().robot.radius;
    assert!(
        (behind.point[0] - (4.0 - r * 0.56 / len)).abs() < 1e-4,
        "{behind:?}"
    );
    assert!(
        (behind.distance - (len - r - 0.3)).abs() < 1e-4,
        "{behind:?}"
    );
    assert!(!behind.at_fault, "struck from behind");
    assert!(contact_with_person_at(0.56, 0.4).at_fault, "head-on");
    assert!(!contact_with_person_at(0.56, 0.0).at_fault, "standing");
    // A wall: the robot drove into it.
    let mut sc = test_room(vec![], vec![], [4.0, 0.46, -std::f64::consts::FRAC_PI_2]);
    sc.obstacles.pedestrians = 0;
    let mut world = nav_sim::World::new(&sc, &sim_cfg().robot, 7).unwrap();
    world.robot.v = 0.4;
    let wall = world.collision_contact().unwrap();
    assert_eq!(wall.with, nav_sim::Obstacle::Static);
    assert!(
        (wall.normal[1] + 1.0).abs() < 1e-5 && wall.at_fault,
        "{wall:?}"
    );
}
