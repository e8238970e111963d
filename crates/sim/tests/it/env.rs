//! Kinematics, collisions, lidar, reward terms and episode ends.

use nav_grid::ScanGeometry;
use nav_sim::{Environment, Event, NavEnv, RewardMode, Scenario, ScenarioSpec, World, unicycle};

use crate::{lidar, local_map, paper_sim_cfg, sim_cfg};

#[test]
fn constant_command_traces_the_right_arc() {
    // v = 0.5 m/s, ω = 0.5 rad/s: a circle of radius 1 m; after π/ω = 2π s the robot has
    // turned half a circle and sits 2 m to the left of where it started.
    let mut p = [0.0, 0.0, 0.0];
    let dt = 0.1;
    let steps = (std::f64::consts::PI / 0.5 / dt).round() as usize;
    for _ in 0..steps {
        p = unicycle(p, 0.5, 0.5, dt);
    }
    let t = steps as f64 * dt;
    // Radius v / ω = 1 m.
    let want = [(0.5 * t).sin(), 1.0 - (0.5 * t).cos()];
    assert!(
        (p[0] - want[0]).abs() < 1e-9 && (p[1] - want[1]).abs() < 1e-9,
        "{p:?} vs {want:?}"
    );
    assert!((p[1] - 2.0).abs() < 1e-3);
}

/// An environment of a built-in family with `cfg` and the default lidar and local map.
fn env_of(cfg: nav_sim::SimConfig, family: &str) -> NavEnv {
    NavEnv::new(
        cfg,
        ScenarioSpec::load(family).unwrap(),
        lidar(),
        local_map(),
    )
    .unwrap()
}

fn office_env() -> NavEnv {
    NavEnv::new(
        sim_cfg(),
        ScenarioSpec::load("office").unwrap(),
        lidar(),
        local_map(),
    )
    .unwrap()
}

#[test]
fn driving_into_a_wall_ends_in_collision() {
    let mut cfg = sim_cfg();
    cfg.actions.linear = vec![0.8];
    cfg.actions.angular = vec![0.0];
    let mut env = env_of(cfg, "office");
    env.reset(3).unwrap();
    let mut last = None;
    for _ in 0..2000 {
        let s = env.step(0);
        if s.terminated || s.truncated {
            last = Some(s);
            break;
        }
    }
    let s = last.unwrap();
    assert_eq!(s.info.event, Some(Event::Collision), "{:?}", s.info);
    assert!(s.terminated && !s.truncated);
    assert!(
        s.info.d_obs <= sim_cfg().reward.d_min + 1e-9 || s.info.d_obs < 0.05,
        "d_obs {}",
        s.info.d_obs
    );
    assert_eq!(s.info.terms.col, -sim_cfg().reward.collision_penalty);
}

#[test]
fn try_step_refuses_what_step_would_panic_on() {
    let mut cfg = sim_cfg();
    cfg.actions.linear = vec![0.8];
    cfg.actions.angular = vec![0.0];
    let mut env = env_of(cfg, "office");
    let e = env.try_step(0).unwrap_err();
    assert!(e.to_string().contains("before reset"), "{e}");
    env.reset(3).unwrap();
    assert!(
        env.try_step(1)
            .unwrap_err()
            .to_string()
            .contains("out of 0..1")
    );
    assert!(
        env.try_step_command(f64::NAN, 0.0)
            .unwrap_err()
            .to_string()
            .contains("non-finite")
    );
    let mut ended = false;
    for _ in 0..2000 {
        let s = env.try_step(0).unwrap();
        if s.terminated || s.truncated {
            ended = true;
            break;
        }
    }
    assert!(ended);
    let e = env.try_step(0).unwrap_err();
    assert!(e.to_string().contains("episode ended"), "{e}");
}

/// A walled 8 m x 4 m room without moving obstacles, with extra rectangles and discs, the
/// robot at `start` and the goal in the far corner.
pub(crate) fn test_room(
    extra: Vec<nav_sim::Rect>,
    discs: Vec<nav_sim::Disc>,
    start: [f64; 3],
) -> Scenario {
    use nav_sim::{Layout, Rect};
    let (w, h, t) = (8.0, 4.0, 0.2);
    let mut rects = vec![
        Rect::new(0.0, 0.0, w, t),
        Rect::new(0.0, h - t, w, t),
        Rect::new(0.0, 0.0, t, h),
        Rect::new(w - t, 0.0, t, h),
    ];
    rects.extend(extra);
    let template = ScenarioSpec::load("office").unwrap();
    Scenario {
        family: "test".into(),
        seed: 0,
        layout: Layout::with_discs(w, h, rects, discs),
        lanes: vec![],
        start,
        goal: [7.0, 3.0],
        shortest_path: 6.1,
        obstacles: nav_sim::scenario::ObstacleSpec {
            pedestrians: 0,
            vehicles: 0,
            ..template.obstacles
        },
        timeout: None,
        goal_radius: None,
        reference_length: None,
    }
}

#[test]
fn driving_into_a_cylinder_collides_at_the_first_overlapping_step() {
    let mut cfg = sim_cfg();
    cfg.actions.linear = vec![0.8];
    cfg.actions.angular = vec![0.0];
    let cyl = nav_sim::Disc {
        c: [4.0, 2.0],
        r: 0.075,
    };
    let sc = test_room(vec![], vec![cyl], [1.0, 2.0, 0.0]);
    let mut env = NavEnv::new(
        cfg.clone(),
        ScenarioSpec::load("office").unwrap(),
        lidar(),
        local_map(),
    )
    .unwrap();
    env.reset_scenario(sc, 0).unwrap();
    // The lidar sees the cylinder straight ahead: 4 − 1 − 0.075 m.
    // Beam 180 of 360 points along the heading (angles from −π).
    let ahead = env.scan().ranges[180];
    assert!((f64::from(ahead) - 2.925).abs() < 0.01, "beam 180: {ahead}");
    let mut prev = f64::INFINITY;
    let s = loop {
        let s = env.step(0);
        if s.terminated || s.truncated {
            break s;
        }
        prev = s.info.d_obs;
    };
    assert_eq!(s.info.event, Some(Event::Collision));
    // Stopped at the first step whose clearance is at or below d_min, not later.
    assert!(
        s.info.d_obs <= cfg.reward.d_min && prev > cfg.reward.d_min,
        "{prev} -> {}",
        s.info.d_obs
    );
    assert!(
        s.info.pose[0] < 4.0 - 0.075 - 0.25 + 0.08 + 1e-9,
        "{:?}",
        s.info.pose
    );
}

#[test]
fn fast_lidar_agrees_with_rapier_query_pipeline() {
    for family in ["warehouse", "office", "factory", "mall"] {
        let spec = ScenarioSpec::load(family).unwrap();
        for seed in [1u64, 2] {
            let sc = Scenario::generate(&spec, seed, 0.25).unwrap();
            let mut w = World::new(&sc, &sim_cfg().robot, seed).unwrap();
            for _ in 0..5 {
                w.step(0.4, 0.3, 0.1);
            }
            w.step(0.0, 0.0, 0.1);
            let mut a = lidar().empty_scan();
            let mut b = lidar().empty_scan();
            w.scan(&mut a, 0.0);
            w.scan_rapier(&mut b);
            let bad = a
                .ranges
                .iter()
                .zip(&b.ranges)
                .filter(|(x, y)| (**x - **y).abs() > 2e-3)
                .count();
            assert_eq!(bad, 0, "{family} seed {seed}: {bad} beams differ");
        }
    }
}

#[test]
fn lidar_sees_a_known_wall() {
    let spec = ScenarioSpec::load("office").unwrap();
    let sc = Scenario::generate(&spec, 0, 0.25).unwrap();
    let mut w = World::new(&sc, &sim_cfg().robot, 0).unwrap();
    w.robot.pose = [5.0, sc.layout.height / 2.0, -std::f64::consts::FRAC_PI_2];
    let geo = ScanGeometry {
        rays: 4,
        fov: std::f32::consts::TAU,
        range_max: 30.0,
    };
    let mut s = geo.empty_scan();
    w.scan(&mut s, 0.0);
    // Beam 2 points along the heading (straight down): the corridor's lower wall is at
    // cy0 = (H - 2.4) / 2 minus 0.15 of thickness, unless a door is there.
    let wall_top = (sc.layout.height - 2.4) / 2.0;
    let want = sc.layout.height / 2.0 - wall_top;
    let got = s.ranges[2] as f64;
    assert!((got - want).abs() < 1e-4 || got > want, "{got} vs {want}");
}

#[test]
fn reward_terms_match_hand_computation() {
    // The paper's reward (eq. 4-6, Euclidean progress).
    let cfg = paper_sim_cfg();
    let mut env = env_of(cfg.clone(), "office");
    env.reset(5).unwrap();
    let goal = env.scenario().unwrap().goal;
    let p0 = env.world().unwrap().robot.pose;
    let d0 = ((goal[0] - p0[0]).powi(2) + (goal[1] - p0[1]).powi(2)).sqrt();
    let a = 2 * 5 + 4; // v = 0.8, ω = +1.0
    let s = env.step(a);
    let d1 = s.info.goal_dist;
    assert!((s.info.terms.dist - (d0 - d1)).abs() < 1e-12);
    assert!(
        (s.info.terms.smooth - (-cfg.reward.eta * 1.0)).abs() < 1e-12,
        "ω from 0 to 1 rad/s"
    );
    let col = if s.info.d_obs <= cfg.reward.d_safe {
        -cfg.reward.mu / s.info.d_obs
    } else {
        0.0
    };
    assert!((s.info.terms.col - col).abs() < 1e-12);
    let r = cfg.reward.lambda_dist * s.info.terms.dist
        + cfg.reward.lambda_col * col
        + cfg.reward.lambda_smooth * s.info.terms.smooth;
    assert!((s.reward - r).abs() < 1e-9, "{} vs {r}", s.reward);
    // Acceleration limits: one step of 0.1 s reaches at most 0.2 m/s and 0.4 rad/s.
    assert!(
        (s.info.v - 0.2).abs() < 1e-12 && (s.info.omega - 0.4).abs() < 1e-12,
        "{:?}",
        s.info
    );
    // The same action again: no smoothness penalty.
    let s2 = env.step(a);
    assert_eq!(s2.info.terms.smooth, 0.0);
    // The default's time cost (0.05 a step) is one more term of the sum.
    let mut timed = cfg.clone();
    timed.reward.time_cost = sim_cfg().reward.time_cost;
    assert_eq!(timed.reward.time_cost, 0.05);
    let mut env = env_of(timed, "office");
    env.reset(5).unwrap();
    let t = env.step(a);
    assert_eq!(t.info.terms.time, -0.05);
    assert!(
        (t.reward - (r - 0.05)).abs() < 1e-9,
        "{} vs {}",
        t.reward,
        r - 0.05
    );
}

#[test]
fn plain_reward_has_no_shaping() {
    let mut cfg = paper_sim_cfg();
    cfg.reward.mode = RewardMode::Plain;
    let lambda = cfg.reward.lambda_dist;
    let mut env = env_of(cfg, "office");
    env.reset(5).unwrap();
    let s = env.step(14);
    // The shaping terms are measured (reported for Figure 2's common reward), not paid:
    // progress at the composite reward's scale (lambda_dist), nothing else before the end.
    assert!(s.info.terms.smooth < 0.0, "{:?}", s.info.terms);
    assert!((s.reward - lambda * s.info.terms.dist).abs() < 1e-12);
}

#[test]
fn timeout_truncates_and_does_not_terminate() {
    let mut cfg = sim_cfg();
    cfg.episode.timeout = 1.0;
    let mut env = env_of(cfg, "office");
    env.reset(7).unwrap();
    let mut steps = 0;
    loop {
        let s = env.step(2); // stand still, ω = 0
        steps += 1;
        if s.terminated || s.truncated {
            assert!(s.truncated && !s.terminated, "{:?}", s.info.event);
            assert_eq!(s.info.event, Some(Event::Timeout));
            break;
        }
    }
    assert_eq!(steps, 10);
}

#[test]
fn observation_has_the_configured_shape_and_range() {
    let mut env = office_env();
    env.reset(1).unwrap();
    assert_eq!(env.obs_map().len(), 4 * 64 * 64);
    assert_eq!(env.obs_aux().len(), nav_sim::AUX_LEN);
    assert!(env.obs_map().iter().all(|v| (0.0..=1.0).contains(v)));
    assert_eq!(env.num_actions(), 15);
}

fn guided_env(mode: nav_sim::GuidanceMode) -> NavEnv {
    let mut cfg = sim_cfg();
    cfg.guidance.mode = mode;
    cfg.guidance.progress = nav_sim::ProgressMeasure::Geodesic;
    env_of(cfg, "warehouse")
}

#[test]
fn guidance_modes_change_only_the_goal_inputs() {
    use nav_sim::GuidanceMode;
    let s = local_map().size;
    let goal_plane = |e: &NavEnv| e.obs_map()[2 * s * s..3 * s * s].to_vec();
    let mut plain = env_of(paper_sim_cfg(), "warehouse");
    let (mut wp, mut path) = (
        guided_env(GuidanceMode::Waypoint),
        guided_env(GuidanceMode::Path),
    );
    for e in [&mut plain, &mut wp, &mut path] {
        e.reset(7).unwrap();
    }
    // The occupancy channels are the same whatever the guidance.
    assert_eq!(plain.obs_map()[..2 * s * s], wp.obs_map()[..2 * s * s]);
    assert_eq!(plain.obs_map()[..2 * s * s], path.obs_map()[..2 * s * s]);
    // Path mode: the paper's goal plane plus a connected line of path cells from the robot.
    let (g0, gp) = (goal_plane(&plain), goal_plane(&path));
    let marked: Vec<usize> = (0..s * s)
        .filter(|&i| gp[i] == nav_grid::PATH_VALUE && g0[i] < nav_grid::PATH_VALUE)
        .collect();
    assert!(marked.len() >= 20, "{} path cells", marked.len());
    assert!(
        (0..s * s).all(|i| gp[i] >= g0[i]),
        "the goal bump stays in the path plane"
    );
    // The path starts next to the robot (the window centre).
    let near = marked.iter().any(|&i| {
        let (r, c) = ((i / s) as f64, (i % s) as f64);
        ((r - s as f64 / 2.0).powi(2) + (c - s as f64 / 2.0).powi(2)).sqrt() < 4.0
    });
    assert!(near, "a path cell within 4 cells of the robot");
    // Waypoint mode: the bump sits 1.5 m from the robot, inside the window.
    let gw = goal_plane(&wp);
    let peak = (0..s * s).max_by(|&a, &b| gw[a].total_cmp(&gw[b])).unwrap();
    let (r, c) = ((peak / s) as f64 + 0.5, (peak % s) as f64 + 0.5);
    let d = ((r - s as f64 / 2.0).powi(2) + (c - s as f64 / 2.0).powi(2)).sqrt() * 0.1;
    assert!(
        (1.3..1.8).contains(&d),
        "waypoint bump {d} m from the robot"
    );
    // Guided distance input: geodesic, at least the straight distance.
    assert!(wp.obs_aux()[0] >= plain.obs_aux()[0] - 1e-6);
}

#[test]
fn geodesic_progress_pays_for_going_round_a_shelf() {
    // Along a whole greedy-descent drive the geodesic progress terms sum to the field's value
    // at the start, whatever detours the way takes; the Euclidean terms sum to the straight
    // distance. Drive the waypoint with a simple pursuit law on an empty warehouse.
    let mut env = guided_env(nav_sim::GuidanceMode::Waypoint);
    env.reset(11).unwrap();
    let start = env.scenario().unwrap().start;
    let phi0 = env.field().unwrap().value([start[0], start[1]]);
    let mut sum = 0.0;
    for _ in 0..600 {
        let aux = env.obs_aux();
        let bearing = aux[2].atan2(aux[1]);
        let a = if bearing.abs() > 0.4 {
            if bearing > 0.0 { 4 } else { 0 }
        } else {
            7 + (bearing * 4.0).round().clamp(-2.0, 2.0) as usize
        };
        let st = env.step(a);
        sum += st.info.terms.dist;
        if st.info.event.is_some() {
            break;
        }
    }
    let end = env.world().unwrap().robot.pose;
    let phi1 = env.field().unwrap().value([end[0], end[1]]);
    assert!(
        (sum - (phi0 - phi1)).abs() < 1e-9,
        "{sum} vs {phi0} - {phi1}"
    );
}

/// The default simulator with the shield's rollout check alone (no progress check), its action
/// count and the index of full speed straight ahead.
fn shielded_cfg() -> (nav_sim::SimConfig, usize, usize) {
    let mut cfg = sim_cfg();
    cfg.shield = nav_sim::ShieldConfig {
        horizon: 0.6,
        margin: 0.05,
        ..Default::default()
    };
    let straight = 2 * cfg.actions.angular.len() + 2;
    assert_eq!(cfg.action(straight), (0.8, 0.0));
    let na = cfg.num_actions();
    (cfg, na, straight)
}

#[test]
fn shield_keeps_a_wall_seeking_policy_off_the_wall() {
    // A "policy" that always prefers full speed straight ahead, then the other actions in
    // index order: alone it drives into a wall of the office; through the shield it never
    // collides in 300 steps (the shield turns or stops it).
    let (cfg, na, straight) = shielded_cfg();
    let scores: Vec<f32> = (0..na)
        .map(|a| if a == straight { 10.0 } else { -(a as f32) })
        .collect();
    let mut env = env_of(cfg.clone(), "office");
    let mut shield = nav_sim::Shield::new(cfg.shield.clone());
    let mut off = nav_sim::Shield::new(nav_sim::ShieldConfig::default());
    // Without the shield: a collision.
    env.reset(3).unwrap();
    let mut unshielded = None;
    for _ in 0..2000 {
        let a = off.choose(&env, &scores);
        assert_eq!(
            a, straight,
            "a disabled shield returns the best-scored action"
        );
        if let Some(e) = env.step(a).info.event {
            unshielded = Some(e);
            break;
        }
    }
    assert_eq!(unshielded, Some(Event::Collision));
    // With it: none, and the preferred action is kept whenever it is clear.
    env.reset(3).unwrap();
    let mut kept = 0;
    for _ in 0..300 {
        let a = shield.choose(&env, &scores);
        kept += usize::from(a == straight);
        let s = env.step(a);
        assert_ne!(s.info.event, Some(Event::Collision), "{:?}", s.info);
        if s.info.event.is_some() {
            break;
        }
    }
    assert!(kept > 0, "the clear preferred action is executed");
}

#[test]
fn a_continuous_command_passes_the_shield_when_clear_else_the_nearest_clear_action() {
    // Full speed with a slight left turn, always: alone it hits the office's walls; through
    // `choose_command` it never collides, the command is executed unchanged whenever its own
    // rollout is clear, and otherwise the executed command is the discrete action nearest to
    // it among those `unsafe_actions` lets through.
    let (cfg, na, _) = shielded_cfg();
    let want = (0.8, 0.1);
    let mut env = env_of(cfg.clone(), "office");
    let mut shield = nav_sim::Shield::new(cfg.shield.clone());
    let mut off = nav_sim::Shield::new(nav_sim::ShieldConfig::default());
    env.reset(3).unwrap();
    let mut unshielded = None;
    for _ in 0..2000 {
        assert_eq!(off.choose_command(&env, want), want);
        if let Some(e) = env.step_command(want.0, want.1).info.event {
            unshielded = Some(e);
            break;
        }
    }
    assert_eq!(unshielded, Some(Event::Collision));
    env.reset(3).unwrap();
    let (mut kept, mut replaced) = (0, 0);
    let near = |a: usize| {
        let (v, w) = cfg.action(a);
        ((v - want.0) / cfg.robot.v_max).powi(2) + ((w - want.1) / cfg.robot.omega_max).powi(2)
    };
    for _ in 0..300 {
        let mask = shield.unsafe_actions(&env);
        let got = shield.choose_command(&env, want);
        if got == want {
            kept += 1;
        } else {
            replaced += 1;
            let all = (1u64 << na) - 1;
            if mask != all {
                let best = (0..na)
                    .filter(|a| mask & (1 << a) == 0)
                    .min_by(|&a, &b| near(a).total_cmp(&near(b)).then(a.cmp(&b)))
                    .unwrap();
                assert_eq!(got, cfg.action(best), "mask {mask:015b}");
            }
        }
        let s = env.step_command(got.0, got.1);
        assert_ne!(s.info.event, Some(Event::Collision), "{:?}", s.info);
        if s.info.event.is_some() {
            break;
        }
    }
    assert!(kept > 0 && replaced > 0, "kept {kept}, replaced {replaced}");
}

#[test]
fn the_shields_verdicts_are_the_actions_it_passes_over() {
    // Along a wall-seeking drive through the office: at every state, for random action
    // scores, the shield executes the best-scored action outside `unsafe_actions` (while one
    // is clear); and the verdicts are neither always empty nor always full.
    use rand::{Rng, SeedableRng};
    let (cfg, na, straight) = shielded_cfg();
    let mut env = env_of(cfg.clone(), "office");
    let mut shield = nav_sim::Shield::new(cfg.shield.clone());
    let mut off = nav_sim::Shield::new(nav_sim::ShieldConfig::default());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let (mut mixed, mut steps) = (0, 0);
    for seed in 0..3 {
        env.reset(seed).unwrap();
        for _ in 0..400 {
            assert_eq!(
                off.unsafe_actions(&env),
                0,
                "a disabled shield rejects nothing"
            );
            let mask = shield.unsafe_actions(&env);
            assert_eq!(mask >> na, 0);
            let all = (1u64 << na) - 1;
            mixed += usize::from(mask != 0 && mask != all);
            let scores: Vec<f32> = (0..na).map(|_| rng.random_range(-1.0..1.0)).collect();
            let chosen = shield.choose(&env, &scores);
            if mask != all {
                let best = (0..na)
                    .filter(|a| mask & (1 << a) == 0)
                    .fold(None::<usize>, |b, a| match b {
                        Some(b) if scores[b] >= scores[a] => Some(b),
                        _ => Some(a),
                    })
                    .unwrap();
                assert_eq!(chosen, best, "mask {mask:015b}, scores {scores:?}");
            }
            steps += 1;
            // Full speed ahead unless that is unsafe; then the shield's choice.
            let a = if mask & (1 << straight) == 0 {
                straight
            } else {
                chosen
            };
            if env.step(a).info.event.is_some() {
                break;
            }
        }
    }
    assert!(
        mixed * 10 > steps,
        "{mixed} of {steps} states had a mixed verdict"
    );
}

#[test]
fn progress_check_gets_a_standing_policy_moving() {
    // A "policy" that prefers standing still above all: the shield alone lets it stand (stop
    // is always clear); with the progress check it drives once it has stood for stuck_time,
    // and a new episode starts a new trail.
    let mut cfg = sim_cfg();
    cfg.shield = nav_sim::ShieldConfig {
        horizon: 0.6,
        margin: 0.05,
        stuck_time: 1.0,
        stuck_distance: 0.3,
        ..Default::default()
    };
    cfg.validate("sim").unwrap();
    let na = cfg.num_actions();
    let stop = cfg.actions.angular.len() / 2;
    assert_eq!(cfg.action(stop), (0.0, 0.0));
    let scores: Vec<f32> = (0..na)
        .map(|a| if a == stop { 10.0 } else { -(a as f32) })
        .collect();
    let mut env = env_of(cfg.clone(), "warehouse");
    let mut plain = nav_sim::Shield::new(nav_sim::ShieldConfig {
        stuck_time: 0.0,
        ..cfg.shield.clone()
    });
    env.reset(400).unwrap();
    for _ in 0..30 {
        assert_eq!(plain.choose(&env, &scores), stop);
        env.step(stop);
    }
    let mut shield = nav_sim::Shield::new(cfg.shield.clone());
    for episode in 0..2 {
        env.reset(400 + episode).unwrap();
        let mut first_drive = None;
        for k in 0..40 {
            let a = shield.choose(&env, &scores);
            if cfg.action(a).0 > 0.0 && first_drive.is_none() {
                first_drive = Some(k);
            }
            if env.step(a).info.event.is_some() {
                break;
            }
        }
        // 1 s at dt = 0.1 s: the 11th decision (t = 1.0 s) is the first the check can flag.
        assert_eq!(first_drive, Some(10), "episode {episode}");
    }
    assert!(shield.recoveries() > 0);
    let mut bad = cfg.shield.clone();
    bad.stuck_time = f64::NAN;
    let err = bad.validate("sim.shield").unwrap_err().to_string();
    assert!(err.contains("sim.shield.stuck_time"), "{err}");
}

#[test]
fn mover_speed_makes_the_shield_keep_more_room_from_people() {
    // A policy that always prefers full speed straight ahead, in the crowded mall: with movers
    // assumed to close in at 2 m/s the shield keeps that favourite less often than with every
    // point taken as still, and never collides more.
    let base = {
        let mut c = sim_cfg();
        c.shield = nav_sim::ShieldConfig {
            horizon: 0.6,
            margin: 0.05,
            ..Default::default()
        };
        c
    };
    let na = base.num_actions();
    let straight = 2 * base.actions.angular.len() + 2;
    let scores: Vec<f32> = (0..na)
        .map(|a| if a == straight { 10.0 } else { -(a as f32) })
        .collect();
    let run = |speed: f64| {
        let mut cfg = base.clone();
        cfg.shield.mover_speed = speed;
        cfg.validate("sim").unwrap();
        // Unaware people, who walk into the robot's way (where the margin matters most), 30
        // of them as in the mall of before 2026-12-24.
        let mut spec = ScenarioSpec::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/variants/mall-unaware.toml"
        ))
        .unwrap();
        spec.obstacles.pedestrians = 30;
        let mut env = NavEnv::new(cfg.clone(), spec, lidar(), local_map()).unwrap();
        let mut shield = nav_sim::Shield::new(cfg.shield.clone());
        let (mut kept, mut collisions) = (0, 0);
        for seed in 0..4 {
            env.reset(seed).unwrap();
            for _ in 0..150 {
                let a = shield.choose(&env, &scores);
                kept += usize::from(a == straight);
                match env.step(a).info.event {
                    Some(Event::Collision) => {
                        collisions += 1;
                        break;
                    }
                    Some(_) => break,
                    None => {}
                }
            }
        }
        (kept, collisions)
    };
    let (still, still_col) = run(0.0);
    let (moving, moving_col) = run(2.0);
    assert!(
        moving < still,
        "kept straight {moving} with movers vs {still} without"
    );
    assert!(
        moving_col <= still_col,
        "{moving_col} vs {still_col} collisions"
    );
}

#[test]
fn continuous_commands_are_clamped_and_the_actions_go_through_them() {
    let cfg = sim_cfg();
    let mut a = env_of(cfg.clone(), "office");
    let mut b = env_of(cfg.clone(), "office");
    a.reset(2).unwrap();
    b.reset(2).unwrap();
    // An action is exactly its (v, ω) pair as a command.
    for k in [7, 13, 2, 9] {
        let (v, w) = cfg.action(k);
        let (sa, sb) = (a.step(k), b.step_command(v, w));
        assert_eq!(sa.info.pose, sb.info.pose);
        assert_eq!(sa.reward.to_bits(), sb.reward.to_bits());
    }
    // Off-grid commands are executed as given; beyond the limits they are clamped.
    let s = b.step_command(0.3, -0.25);
    assert_eq!(s.info.command, (0.3, -0.25));
    let s = b.step_command(5.0, 9.0);
    assert_eq!(s.info.command, (cfg.robot.v_max, cfg.robot.omega_max));
    let s = b.step_command(-1.0, -9.0);
    assert_eq!(s.info.command, (0.0, -cfg.robot.omega_max));
}

/// rapier's report agrees with our clearance: a robot driven into a wall at full speed is
/// reported in contact at the first step at which it overlaps the wall, never before.
#[test]
fn rapier_reports_the_contact_at_the_first_overlapping_step() {
    // (start, a wall instead of a cylinder)
    for (start, wall) in [
        ([1.0, 2.0, 0.0], false),
        ([1.0, 2.0, 0.0], true),
        ([1.3, 2.0, 0.0], false),
    ] {
        let (extra, discs) = if wall {
            (vec![nav_sim::Rect::new(4.0, 1.0, 0.3, 2.0)], vec![])
        } else {
            (
                vec![],
                vec![nav_sim::Disc {
                    c: [4.0, 2.0],
                    r: 0.075,
                }],
            )
        };
        let sc = test_room(extra, discs, start);
        let cfg = sim_cfg();
        let mut world = World::new(&sc, &cfg.robot, 0).unwrap();
        let mut overlapped_at = None;
        let mut contact_at = None;
        for step in 0..100 {
            let contact = world.step(cfg.robot.v_max, 0.0, 0.1);
            if contact && contact_at.is_none() {
                contact_at = Some(step);
            }
            if world.clearance() < 0.0 && overlapped_at.is_none() {
                overlapped_at = Some(step);
            }
            if overlapped_at.is_some() && contact_at.is_some() {
                break;
            }
        }
        assert!(
            overlapped_at.is_some(),
            "the robot never reached the obstacle"
        );
        assert_eq!(
            contact_at, overlapped_at,
            "rapier's contact vs our clearance"
        );
    }
}

#[test]
fn the_approach_penalty_charges_the_closing_speed_inside_its_distance() {
    // Driving at a cylinder: with κ = 2 every step inside 1 m pays 2·(d_obs,t−1 − d_obs,t)/dt
    // more than without; farther out, and with κ = 0, nothing changes.
    let drive = |kappa: f64| {
        let mut cfg = sim_cfg();
        cfg.actions.linear = vec![0.8];
        cfg.actions.angular = vec![0.0];
        cfg.reward.approach = kappa;
        let cyl = nav_sim::Disc {
            c: [4.0, 2.0],
            r: 0.075,
        };
        let mut env = NavEnv::new(
            cfg,
            ScenarioSpec::load("office").unwrap(),
            lidar(),
            local_map(),
        )
        .unwrap();
        env.reset_scenario(test_room(vec![], vec![cyl], [1.0, 2.0, 0.0]), 0)
            .unwrap();
        let mut steps = Vec::new();
        loop {
            let s = env.step(0);
            let end = s.terminated || s.truncated;
            steps.push(s);
            if end {
                return steps;
            }
        }
    };
    let (plain, shaped) = (drive(0.0), drive(2.0));
    assert_eq!(plain.len(), shaped.len());
    let mut paid = 0;
    // The first step's reference is the clearance at the reset, which no step reports.
    let mut prev = f64::NAN;
    for (k, (a, b)) in plain.iter().zip(&shaped).enumerate() {
        assert_eq!(a.info.pose, b.info.pose, "the penalty changes no motion");
        let d = a.info.d_obs;
        if k > 0 && d <= 1.0 && a.info.event.is_none() {
            let want = -2.0 * ((prev - d) / 0.1).max(0.0);
            assert!(
                (b.info.terms.col - a.info.terms.col - want).abs() < 1e-9,
                "step {k}"
            );
            paid += 1;
        } else if d > 1.0 {
            assert_eq!(a.info.terms.col, b.info.terms.col, "step {k}");
        }
        prev = d;
    }
    assert!(paid >= 5, "{paid} steps inside 1 m");
}

#[test]
fn set_pedestrians_changes_the_next_episodes_crowd_and_refuses_too_many() {
    let mut env = env_of(sim_cfg(), "warehouse");
    let people = |env: &NavEnv| env.world().unwrap().pedestrians.len();
    env.reset(3).unwrap();
    let own = people(&env);
    env.set_pedestrians(own + 20).unwrap();
    // The cached layout 3 is dropped, so the next episode on it has the new crowd.
    env.reset(3).unwrap();
    assert_eq!(people(&env), own + 20);
    env.reset_task(3, Some(1)).unwrap();
    assert_eq!(people(&env), own + 20);
    env.set_pedestrians(0).unwrap();
    env.reset(3).unwrap();
    assert_eq!(people(&env), 0);
    let e = env.set_pedestrians(501).unwrap_err();
    assert!(e.to_string().contains("obstacles.pedestrians"), "{e}");
}

#[test]
fn mover_margin_keeps_room_from_people_and_none_more_from_walls() {
    // The same walk (actions cycling through the set) with `mover_margin` 0 and 0.5 m: in a
    // warehouse without people or vehicles every lidar point is explained by the static map,
    // so the shield's verdicts are the same at every step; among the unaware mall's people,
    // the margin marks more actions unsafe.
    let verdicts = |family: &str, people: usize, extra: f64| {
        let mut cfg = sim_cfg();
        cfg.shield = nav_sim::ShieldConfig {
            horizon: 0.6,
            margin: 0.05,
            mover_margin: extra,
            ..Default::default()
        };
        cfg.validate("sim").unwrap();
        let mut spec = ScenarioSpec::load(&format!(
            "{}/scenarios/{family}.toml",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap();
        spec.obstacles.pedestrians = people;
        spec.obstacles.vehicles = 0;
        let mut env = NavEnv::new(cfg.clone(), spec, lidar(), local_map()).unwrap();
        let mut shield = nav_sim::Shield::new(cfg.shield.clone());
        let na = cfg.num_actions();
        let mut masks = Vec::new();
        for seed in 0..3 {
            env.reset(seed).unwrap();
            for t in 0..120 {
                masks.push(shield.unsafe_actions(&env));
                if env.step(t % na).info.event.is_some() {
                    break;
                }
            }
        }
        masks
    };
    let (walls, walls_extra) = (verdicts("warehouse", 0, 0.0), verdicts("warehouse", 0, 0.5));
    assert_eq!(
        walls, walls_extra,
        "a mover margin changed verdicts on walls"
    );
    assert!(walls.iter().any(|&m| m != 0), "no step near a wall");
    let (people, people_extra) = (
        verdicts("variants/mall-unaware", 88, 0.0),
        verdicts("variants/mall-unaware", 88, 0.5),
    );
    let count = |v: &[u64]| v.iter().map(|m| m.count_ones()).sum::<u32>();
    assert!(
        count(&people_extra) > count(&people),
        "{} unsafe verdicts with the margin against {} without",
        count(&people_extra),
        count(&people)
    );
}
