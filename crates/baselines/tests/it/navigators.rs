//! The A* navigator and DWA as policies in the simulator: hand-made rooms, a wall ahead, an
//! unreachable goal, and generated warehouses.

use nav_baselines::{AstarNavigator, BaselinesConfig, Dwa, PlanError};
use nav_sim::{
    Environment, Event, Layout, NavEnv, Policy, Rect, Scenario, ScenarioSpec, run_episode,
};

#[derive(serde::Deserialize)]
struct Files {
    sim: nav_sim::SimConfig,
    lidar: nav_grid::ScanGeometry,
    local_map: nav_grid::LocalMapConfig,
    baselines: BaselinesConfig,
}

fn files() -> Files {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/default.toml");
    toml::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn env(f: &Files) -> NavEnv {
    NavEnv::new(
        f.sim.clone(),
        ScenarioSpec::load("office").unwrap(),
        f.lidar,
        f.local_map.clone(),
    )
    .unwrap()
}

/// A walled room `w x h` with extra rectangles, no moving obstacles.
fn room(w: f64, h: f64, extra: Vec<Rect>, start: [f64; 3], goal: [f64; 2]) -> Scenario {
    let t = 0.2;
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
        layout: Layout::new(w, h, rects),
        lanes: vec![],
        start,
        goal,
        shortest_path: ((goal[0] - start[0]).powi(2) + (goal[1] - start[1]).powi(2)).sqrt(),
        obstacles: template.obstacles,
        timeout: None,
        goal_radius: None,
        reference_length: None,
    }
}

fn run_on(policy: &mut dyn Policy, e: &mut NavEnv, sc: Scenario) -> (Event, f64, usize) {
    e.reset_scenario(sc, 1).unwrap();
    policy.reset(e).unwrap();
    let mut min_d = f64::INFINITY;
    loop {
        let a = policy.act(e);
        let st = e.step(a);
        min_d = min_d.min(st.info.d_obs);
        if let Some(ev) = st.info.event {
            return (ev, min_d, (st.info.t / 0.1).round() as usize);
        }
    }
}

#[test]
fn both_reach_the_goal_in_an_empty_room() {
    let f = files();
    let mut e = env(&f);
    let sc = room(12.0, 8.0, vec![], [1.5, 1.5, 0.0], [10.0, 6.5]);
    let mut a = AstarNavigator::new(f.baselines.astar.clone(), f.sim.clone());
    let (ev, d, steps) = run_on(&mut a, &mut e, sc.clone());
    assert_eq!(ev, Event::Success, "astar");
    assert!(d > 0.3, "astar kept {d} m from the walls");
    // 9.9 m at 0.8 m/s is 12.4 s; allow for the initial turn and the approach.
    assert!(steps < 250, "astar took {steps} steps");
    let mut w = Dwa::new(f.baselines.dwa.clone(), f.sim.clone());
    let (ev, _, steps) = run_on(&mut w, &mut e, sc);
    assert_eq!(ev, Event::Success, "dwa");
    assert!(steps < 300, "dwa took {steps} steps");
}

/// A* goes round; DWA (known limitation, in the issue note) stalls at the wall's convex
/// corner, where every forward arc of the discrete action set grazes the corner within the
/// horizon and turning in place is the best-scored admissible command.
#[test]
fn astar_goes_around_a_wall_in_the_way() {
    let f = files();
    let mut e = env(&f);
    // A wall across most of the room between start and goal; the way round is at the top.
    let sc = room(
        12.0,
        8.0,
        vec![Rect::new(5.8, 0.0, 0.4, 6.0)],
        [2.0, 2.0, 0.0],
        [10.0, 2.0],
    );
    let mut p = AstarNavigator::new(f.baselines.astar.clone(), f.sim.clone());
    let (ev, d, _) = run_on(&mut p, &mut e, sc);
    let pose = e.world().unwrap().robot.pose;
    assert_eq!(ev, Event::Success, "ended at {pose:?}");
    assert!(d > f.sim.reward.d_min);
    assert!(p.replans() == 0, "a static wall needs no replanning");
}

#[test]
fn dwa_stops_before_a_wall_across_its_way() {
    let f = files();
    let mut e = env(&f);
    // Facing a wall 1 m ahead, the goal 0.6 m behind it, the way round long: the heading term
    // pulls straight at the wall and only the clearance check keeps DWA off it.
    let sc = room(
        10.0,
        8.0,
        vec![Rect::new(3.0, 0.0, 0.3, 7.0)],
        [1.75, 3.0, 0.0],
        [3.9, 3.0],
    );
    let mut w = Dwa::new(f.baselines.dwa.clone(), f.sim.clone());
    e.reset_scenario(sc, 1).unwrap();
    w.reset(&e).unwrap();
    let mut min_d = f64::INFINITY;
    for _ in 0..60 {
        let st = e.step(w.act(&e));
        min_d = min_d.min(st.info.d_obs);
        assert_ne!(st.info.event, Some(Event::Collision));
        if st.info.event.is_some() {
            break;
        }
    }
    assert!(
        min_d > f.sim.reward.d_min + 0.02,
        "closest approach {min_d} m"
    );
}

#[test]
fn an_unreachable_goal_is_a_typed_failure_not_a_panic() {
    let f = files();
    let mut e = env(&f);
    let sc = room(
        10.0,
        6.0,
        vec![Rect::new(4.8, 0.0, 0.4, 6.0)],
        [2.0, 3.0, 0.0],
        [8.0, 3.0],
    );
    let mut a = AstarNavigator::new(f.baselines.astar.clone(), f.sim.clone());
    let (ev, d, _) = run_on(&mut a, &mut e, sc.clone());
    assert_eq!(ev, Event::Timeout);
    assert!(d > f.sim.reward.d_min);
    assert_eq!(a.last_error(), Some(&PlanError::NoPath));
    let mut w = Dwa::new(f.baselines.dwa.clone(), f.sim.clone());
    let (ev, _, _) = run_on(&mut w, &mut e, sc);
    assert_eq!(ev, Event::Timeout);
    assert_eq!(w.last_error(), Some(&PlanError::NoPath));
}

/// A wall across the room with one doorway 0.8 m wide: no cell of it keeps the A* navigator's
/// full inflation (radius 0.25 + 0.2 m), so the path is planned on the map inflated less
/// (`min_inflation_margin`); with the ladder off the goal is unreachable, as it was before.
#[test]
fn a_doorway_narrower_than_the_full_inflation_is_passed() {
    let f = files();
    let mut e = env(&f);
    let sc = room(
        10.0,
        6.0,
        vec![Rect::new(4.8, 0.0, 0.4, 2.6), Rect::new(4.8, 3.4, 0.4, 2.6)],
        [2.0, 3.0, 0.0],
        [8.0, 3.0],
    );
    let mut a = AstarNavigator::new(f.baselines.astar.clone(), f.sim.clone());
    let (ev, d, _) = run_on(&mut a, &mut e, sc.clone());
    assert_eq!(ev, Event::Success, "astar: {:?}", a.last_error());
    assert!(d > f.sim.reward.d_min, "astar came within {d} m");
    let mut w = Dwa::new(f.baselines.dwa.clone(), f.sim.clone());
    w.reset(&e).unwrap();
    assert_eq!(w.last_error(), None, "dwa has a path");
    let mut off = f.baselines.astar.clone();
    off.min_inflation_margin = off.inflation_margin;
    let mut a = AstarNavigator::new(off, f.sim.clone());
    let (ev, _, _) = run_on(&mut a, &mut e, sc);
    assert_eq!(ev, Event::Timeout);
    assert_eq!(a.last_error(), Some(&PlanError::NoPath));
}

#[test]
fn both_succeed_in_most_generated_warehouses() {
    let f = files();
    let mut e = NavEnv::new(
        f.sim.clone(),
        ScenarioSpec::load("warehouse").unwrap(),
        f.lidar,
        f.local_map.clone(),
    )
    .unwrap();
    let mut a = AstarNavigator::new(f.baselines.astar.clone(), f.sim.clone());
    let mut w = Dwa::new(f.baselines.dwa.clone(), f.sim.clone());
    let (mut sa, mut sw) = (0, 0);
    for seed in 400..420 {
        sa += usize::from(run_episode(&mut e, &mut a, seed).unwrap().event == Event::Success);
        sw += usize::from(run_episode(&mut e, &mut w, seed).unwrap().event == Event::Success);
    }
    // Measured on these 20 test layouts: A* 18-19, DWA 16-17; a broken follower gets ~0.
    assert!(sa >= 15, "astar {sa}/20");
    assert!(sw >= 13, "dwa {sw}/20");
    let _ = e.num_actions();
}

/// Runs MPPI through the episode runner (continuous commands through `step_command`).
fn run_mppi(
    e: &mut NavEnv,
    sc: Scenario,
    cfg: nav_baselines::MppiConfig,
    f: &Files,
) -> nav_sim::EpisodeRecord {
    let mut m = nav_baselines::Mppi::new(cfg, f.sim.clone());
    e.reset_scenario(sc, 1).unwrap();
    m.reset(e).unwrap();
    let mut rec_min = f64::INFINITY;
    let mut commands = Vec::new();
    loop {
        let (v, w) = m.command(e).expect("continuous by default");
        assert!((0.0..=f.sim.robot.v_max).contains(&v) && w.abs() <= f.sim.robot.omega_max);
        commands.push((v, w));
        let st = e.step_command(v, w);
        rec_min = rec_min.min(st.info.d_obs);
        if let Some(ev) = st.info.event {
            return nav_sim::EpisodeRecord {
                seed: 1,
                event: ev,
                steps: commands.len(),
                time: st.info.t,
                path_length: 0.0,
                shortest_path: 0.0,
                straight_distance: 0.0,
                ret: 0.0,
                poses: vec![st.info.pose],
                commands,
                d_obs: vec![rec_min],
                goal_dist: vec![st.info.goal_dist],
                decision_ms: vec![],
                reference_length: None,
                at_fault: None,
                collided_with: None,
            };
        }
    }
}

#[test]
fn mppi_reaches_the_goal_in_an_empty_room_without_touching_a_wall() {
    let f = files();
    let mut e = env(&f);
    let sc = room(12.0, 8.0, vec![], [1.5, 1.5, 0.0], [10.0, 6.5]);
    let rec = run_mppi(&mut e, sc, f.baselines.mppi.clone(), &f);
    assert_eq!(rec.event, Event::Success, "{:?}", rec.poses);
    assert!(rec.d_obs[0] > 0.2, "closest approach {} m", rec.d_obs[0]);
    // 9.9 m at 0.8 m/s is 12.4 s; allow for the initial turn and the approach.
    assert!(rec.steps < 250, "{} steps", rec.steps);
    // Continuous commands: not confined to the 15 discrete pairs.
    let off_grid = rec
        .commands
        .iter()
        .filter(|c| (0..f.sim.num_actions()).all(|a| f.sim.action(a) != **c))
        .count();
    assert!(
        off_grid > rec.steps / 2,
        "{off_grid} of {} off the grid",
        rec.steps
    );
}

#[test]
fn mppi_never_collides_with_a_wall_across_its_way() {
    let f = files();
    let mut e = env(&f);
    // The goal 0.6 m behind a wall 1 m ahead; the way round is long: the path critics pull
    // round it, the obstacle critic keeps it off the wall.
    let sc = room(
        10.0,
        8.0,
        vec![Rect::new(3.0, 0.0, 0.3, 7.0)],
        [1.75, 3.0, 0.0],
        [3.9, 3.0],
    );
    let rec = run_mppi(&mut e, sc, f.baselines.mppi.clone(), &f);
    assert_ne!(rec.event, Event::Collision);
    assert!(
        rec.d_obs[0] > f.sim.reward.d_min,
        "closest approach {} m",
        rec.d_obs[0]
    );
}

#[test]
fn mppi_sampling_is_a_function_of_the_seed() {
    let f = files();
    let mut e = env(&f);
    let sc = room(
        12.0,
        8.0,
        vec![Rect::new(5.0, 2.0, 0.5, 3.0)],
        [1.5, 3.5, 0.0],
        [10.0, 3.5],
    );
    let mut cfg = f.baselines.mppi.clone();
    cfg.batch_size = 200;
    let a = run_mppi(&mut e, sc.clone(), cfg.clone(), &f);
    let b = run_mppi(&mut e, sc.clone(), cfg.clone(), &f);
    assert_eq!(
        a.commands, b.commands,
        "same seed, same commands, bit for bit"
    );
    // Another scenario seed draws other noise.
    let mut other = sc;
    other.seed = 7;
    let mut m = nav_baselines::Mppi::new(cfg, f.sim.clone());
    e.reset_scenario(other, 7).unwrap();
    m.reset(&e).unwrap();
    let first = m.command(&e).unwrap();
    assert_ne!(first, a.commands[0]);
}

/// A controller that never moves, the worst case of a deadlocked planner.
struct Idle;

impl Policy for Idle {
    fn name(&self) -> &str {
        "idle"
    }
    fn reset(&mut self, _env: &dyn Environment) -> nav_sim::Result<()> {
        Ok(())
    }
    fn act(&mut self, env: &dyn Environment) -> usize {
        (0..env.num_actions())
            .find(|&a| env.config().action(a) == (0.0, 0.0))
            .unwrap()
    }
}

/// Nav2's round robin around a controller that never moves: after each 10 s without 0.5 m
/// of progress, clear the costmaps, then spin 1.57 rad at 1 rad/s, then wait 5 s; after six
/// recoveries the goal is aborted and the robot stands.
#[test]
fn a_stuck_controller_gets_nav2_recoveries_then_the_goal_is_aborted() {
    let f = files();
    let mut e = env(&f);
    let mut sc = room(8.0, 4.0, vec![], [1.0, 2.0, 0.0], [7.0, 2.0]);
    sc.timeout = Some(200.0);
    e.reset_scenario(sc, 1).unwrap();
    let cfg = nav_baselines::RecoveryConfig::default();
    let mut p = nav_baselines::Recovering::new(Idle, cfg.clone());
    p.reset(&e).unwrap();
    let (mut spins, mut spin_start, mut turned) = (Vec::new(), None, 0.0);
    let mut last_heading = 0.0;
    for step in 0..1500 {
        let t = e.time();
        let cmd = p.command(&e);
        let s = match cmd {
            Some((v, w)) => e.step_command(v, w),
            None => e.step(p.act(&e)),
        };
        let spinning = cmd.is_some_and(|c| c.1 != 0.0);
        let h = s.info.pose[2];
        if spinning {
            spin_start.get_or_insert(t);
            turned += nav_sim::world::wrap(h - last_heading).abs();
        } else if let Some(t0) = spin_start.take() {
            spins.push((t0, turned));
            turned = 0.0;
        }
        last_heading = h;
        if s.info.event.is_some() {
            panic!("the episode ended at step {step}: {:?}", s.info.event);
        }
    }
    assert_eq!(p.recoveries(), cfg.retries);
    // Recoveries 2 and 5 are spins (clear, spin, wait, clear, spin, wait), each turning
    // about 1.57 rad; each recovery restarts the 10 s progress window when it ends, so the
    // first spin starts at 20 s and the second at 20 + 1.6 (spin) + 10 + 5 (wait) + 10 + 10.
    assert_eq!(spins.len(), 2, "{spins:?}");
    assert!((spins[0].0 - 20.0).abs() < 0.15, "{spins:?}");
    let spin_s = spins[0].1 / cfg.spin_speed;
    assert!(
        (spins[1].0 - (20.0 + spin_s + 35.0)).abs() < 0.4,
        "{spins:?}"
    );
    for (_, a) in &spins {
        assert!((a - cfg.spin_angle).abs() < 0.15, "{spins:?}");
    }
    // Aborted: the last command stands.
    assert_eq!(p.command(&e), Some((0.0, 0.0)));
}
