//! The moving obstacles: the two pedestrian models (a standing robot is walked into under
//! the weakly reactive one, not under the social force), the variant family files, and the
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
fn weakly_reactive_walkers_walk_into_a_standing_robot_and_social_force_ones_do_not() {
    use nav_sim::PedestrianModel;
    let (repulsion, _) = walker_meets_a_standing_robot(PedestrianModel::Repulsion);
    assert!(repulsion <= 0.02, "repulsion: min clearance {repulsion} m");
    let (social, speed_near) = walker_meets_a_standing_robot(PedestrianModel::SocialForce);
    assert!(social > 0.1, "social force: min clearance {social} m");
    // Inertia: τ = 0.5 s, so a walker does not stop in one 0.1 s step.
    assert!(
        speed_near > 0.3,
        "social force: speed {speed_near} m/s one step after 0.6 m"
    );
}

#[test]
fn the_social_force_variants_change_only_the_pedestrian_model_and_a_typo_is_an_error() {
    use std::path::Path;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/variants");
    for family in ["warehouse", "factory", "mall"] {
        let path = dir.join(format!("{family}-social-force.toml"));
        let variant = ScenarioSpec::load(path.to_str().unwrap()).unwrap();
        assert_eq!(
            variant.obstacles.pedestrian_model,
            nav_sim::PedestrianModel::SocialForce
        );
        let mut builtin = ScenarioSpec::load(family).unwrap();
        assert_eq!(
            builtin.obstacles.pedestrian_model,
            nav_sim::PedestrianModel::Repulsion
        );
        builtin.obstacles.pedestrian_model = nav_sim::PedestrianModel::SocialForce;
        assert_eq!(
            variant, builtin,
            "{family}: only the pedestrian model may differ"
        );
        let text = std::fs::read_to_string(&path)
            .unwrap()
            .replace("social_force", "social");
        let err = ScenarioSpec::parse(&text, &path).unwrap_err().to_string();
        assert!(
            err.contains("social_force") && err.contains("-social-force.toml"),
            "{err}"
        );
    }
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
