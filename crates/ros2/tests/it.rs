//! The controller against `nav eval`: fed the messages a robot would publish from the
//! simulator, it must choose every command `nav eval` chooses, for the committed CNN-DQN and
//! for A*, on warehouse and mall seeds; and its faults (stale scans, a bad scan, the goal
//! reached, frames) behave as docs/ros2.md says. The same check over a real DDS is
//! scripts/ros2-check.sh.

use std::path::{Path, PathBuf};

use nav_experiments::config::{Config, load_with_profile};
use nav_experiments::eval::{Method, policy_factory};
use nav_ros2::convert::{goal_msg, map_msg, odom_msg, scan_msg, transform};
use nav_ros2::msgs::Time;
use nav_ros2::{Controller, ControllerConfig, Decision, Ros2Error, StopReason};
use nav_sim::scenario::PLAN_RES;
use nav_sim::{Environment, NavEnv, run_episode};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn config() -> Config {
    load_with_profile(None, None, &[]).expect("the default configuration")
}

fn env(cfg: &Config, family: &str) -> NavEnv {
    let spec = nav_experiments::runner::load_family(family).expect("family");
    NavEnv::new(cfg.sim.clone(), spec, cfg.lidar, cfg.local_map.clone()).expect("env")
}

fn controller(cfg: &Config, method: Method, seed: u64) -> Controller {
    controller_of(
        cfg,
        method,
        &root().join("policies/cnn-dqn.safetensors"),
        seed,
    )
}

fn controller_of(cfg: &Config, method: Method, policy: &Path, seed: u64) -> Controller {
    let factory = policy_factory(method, Some(policy), cfg).expect("policy");
    let mut c = ControllerConfig::new(cfg.sim.clone(), cfg.lidar, cfg.local_map.clone());
    c.seed = seed;
    Controller::new(c, factory().expect("policy")).expect("controller")
}

/// Publishes the robot's state of `env` to the controller and returns its decision.
fn decide(ctl: &mut Controller, env: &NavEnv) -> Result<Option<Decision>, Ros2Error> {
    let t = Time::from_secs(env.time());
    ctl.set_odom(odom_msg(&Environment::robot(env).expect("robot"), t));
    ctl.on_scan(&scan_msg(env.scan(), t, "base_link", 0.1), env.time())
}

fn start(ctl: &mut Controller, env: &NavEnv) {
    let sc = env.scenario().expect("scenario");
    ctl.set_map(&map_msg(&sc.layout, PLAN_RES, Time::default()))
        .expect("map");
    ctl.set_goal(&goal_msg(sc.goal, Time::default()))
        .expect("goal");
}

fn same_commands_as_nav_eval(method: Method, family: &str, seeds: &[u64]) {
    let policy = root().join("policies/cnn-dqn.safetensors");
    same_commands_of(method, &policy, family, seeds);
}

/// The commands of `policy` through the controller, equal to `nav eval`'s, episode by episode.
fn same_commands_of(method: Method, policy: &Path, family: &str, seeds: &[u64]) -> Vec<(f64, f64)> {
    let cfg = config();
    let mut all = Vec::new();
    for &seed in seeds {
        let mut e = env(&cfg, family);
        let mut p = policy_factory(method, Some(policy), &cfg).expect("policy")().expect("policy");
        let want = run_episode(&mut e, p.as_mut(), seed).expect("episode");
        let mut e = env(&cfg, family);
        e.reset(seed).expect("reset");
        let mut ctl = controller_of(&cfg, method, policy, seed);
        start(&mut ctl, &e);
        let mut got = Vec::new();
        loop {
            let Some(Decision::Drive(v, w)) = decide(&mut ctl, &e).expect("decision") else {
                panic!("{family} seed {seed}: no command at step {}", got.len());
            };
            got.push((v, w));
            let s = e.step_command(v, w);
            if s.terminated || s.truncated {
                assert_eq!(s.info.event, Some(want.event), "{family} seed {seed}");
                break;
            }
        }
        assert_eq!(
            got, want.commands,
            "{family} seed {seed}: the commands differ"
        );
        all.extend(got);
    }
    all
}

#[test]
fn the_cnn_dqn_commands_what_nav_eval_commands() {
    same_commands_as_nav_eval(Method::Dqn, "warehouse", &[400, 401]);
    same_commands_as_nav_eval(Method::Dqn, "mall", &[0]);
}

#[test]
fn a_soft_actor_critics_actor_sends_the_continuous_commands_nav_eval_sends() {
    // An untrained actor of the default network (its head's weights scaled up so that its
    // commands spread over the limits), saved as `nav train --agent sac` saves one: through
    // the controller it sends `nav eval`'s commands, shield included, and they are not the
    // discrete action set's.
    let cfg = config();
    let (actor, _) =
        nav_agents::sac::sac_models(&cfg.model, nav_sim::AUX_LEN).expect("actor model");
    let mut net = nav_cnn::Network::new(&actor, 5).expect("actor");
    let mut count = 0;
    net.visit_params(|_, _, _, _| count += 1);
    net.visit_params_mut(|k, w, _| {
        if k + 2 >= count {
            w.iter_mut().for_each(|x| *x *= 8.0);
        }
    });
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join("ros2-sac-actor.safetensors");
    nav_cnn::checkpoint::save(&net, &path, &[("agent", "sac".to_string())]).expect("save");
    let got = same_commands_of(Method::Dqn, &path, "warehouse", &[400, 401]);
    let discrete: Vec<(f64, f64)> = (0..cfg.sim.num_actions())
        .map(|a| cfg.sim.action(a))
        .collect();
    let continuous = got.iter().filter(|c| !discrete.contains(c)).count();
    assert!(
        continuous > 0,
        "every command is a discrete action: {got:?}"
    );
}

#[test]
fn a_star_commands_what_nav_eval_commands() {
    same_commands_as_nav_eval(Method::Astar, "warehouse", &[400]);
}

#[test]
fn stale_scans_stop_the_robot_after_the_timeout() {
    let cfg = config();
    let mut e = env(&cfg, "warehouse");
    e.reset(400).expect("reset");
    let mut ctl = controller(&cfg, Method::Astar, 400);
    start(&mut ctl, &e);
    assert!(matches!(
        decide(&mut ctl, &e),
        Ok(Some(Decision::Drive(..)))
    ));
    assert_eq!(ctl.check_timeout(0.4), None);
    assert_eq!(
        ctl.check_timeout(0.51),
        Some(Decision::Stop(StopReason::StaleScan))
    );
}

#[test]
fn a_scan_of_a_geometry_the_policy_cannot_use_is_refused_naming_the_field() {
    let cfg = config();
    let mut e = env(&cfg, "warehouse");
    e.reset(400).expect("reset");
    let mut ctl = controller(&cfg, Method::Dqn, 400);
    start(&mut ctl, &e);
    let t = Time::default();
    ctl.set_odom(odom_msg(&Environment::robot(&e).expect("robot"), t));
    let mut scan = scan_msg(e.scan(), t, "base_link", 0.1);
    scan.range_max = 2.0;
    let err = ctl.on_scan(&scan, 0.0).expect_err("refused");
    assert!(err.to_string().starts_with("LaserScan.range_max:"), "{err}");
}

#[test]
fn the_goal_reached_stops_and_drops_the_goal() {
    let cfg = config();
    let mut e = env(&cfg, "warehouse");
    e.reset(400).expect("reset");
    let mut ctl = controller(&cfg, Method::Astar, 400);
    let sc = e.scenario().expect("scenario").clone();
    ctl.set_map(&map_msg(&sc.layout, PLAN_RES, Time::default()))
        .expect("map");
    // A goal 0.1 m from the robot.
    let r = Environment::robot(&e).expect("robot");
    ctl.set_goal(&goal_msg([r.pose[0] + 0.1, r.pose[1]], Time::default()))
        .expect("goal");
    assert_eq!(
        decide(&mut ctl, &e).expect("decision"),
        Some(Decision::Stop(StopReason::GoalReached))
    );
    assert!(!ctl.has_goal());
    assert_eq!(decide(&mut ctl, &e).expect("decision"), None);
}

#[test]
fn frames_from_tf_place_the_robot_and_the_laser() {
    let cfg = config();
    let mut e = env(&cfg, "warehouse");
    e.reset(400).expect("reset");
    let sc = e.scenario().expect("scenario").clone();
    // Reference: the robot as the simulator has it.
    let mut plain = controller(&cfg, Method::Dqn, 400);
    start(&mut plain, &e);
    let want = decide(&mut plain, &e).expect("decision");
    // The same robot, its odometry in an `odom` frame shifted by (1, -2) and turned by 0.3
    // rad from `map`, published as map -> odom on /tf.
    let mut ctl = controller(&cfg, Method::Dqn, 400);
    start(&mut ctl, &e);
    let off = [1.0, -2.0, 0.3];
    ctl.add_transforms(&[transform("map", "odom", off, Time::default())]);
    let mut r = Environment::robot(&e).expect("robot");
    let (c, s) = (off[2].cos(), off[2].sin());
    let (dx, dy) = (r.pose[0] - off[0], r.pose[1] - off[1]);
    r.pose = [c * dx + s * dy, -s * dx + c * dy, r.pose[2] - off[2]];
    ctl.set_odom(odom_msg(&r, Time::default()));
    let got = ctl
        .on_scan(&scan_msg(e.scan(), Time::default(), "base_link", 0.1), 0.0)
        .expect("decision");
    assert_eq!(got, want, "map -> odom");
    // A goal given in `map` with an unknown frame is refused.
    let mut g = goal_msg(sc.goal, Time::default());
    g.header.frame_id = "camera".into();
    let err = ctl.set_goal(&g).expect_err("refused");
    assert!(err.to_string().contains("header.frame_id"), "{err}");
}

#[test]
fn a_map_that_cannot_be_used_is_refused_naming_the_field() {
    let cfg = config();
    let mut ctl = controller(&cfg, Method::Astar, 0);
    let mut e = env(&cfg, "warehouse");
    e.reset(400).expect("reset");
    let layout = e.scenario().expect("scenario").layout.clone();
    let mut m = map_msg(&layout, PLAN_RES, Time::default());
    m.data.pop();
    let err = ctl.set_map(&m).expect_err("refused");
    assert!(err.to_string().starts_with("OccupancyGrid.data:"), "{err}");
    let mut m = map_msg(&layout, PLAN_RES, Time::default());
    m.info.resolution = 0.0;
    let err = ctl.set_map(&m).expect_err("refused");
    assert!(
        err.to_string()
            .starts_with("OccupancyGrid.info.resolution:"),
        "{err}"
    );
}

#[test]
fn a_goal_before_the_map_waits_for_it() {
    let cfg = config();
    let mut e = env(&cfg, "warehouse");
    e.reset(400).expect("reset");
    let sc = e.scenario().expect("scenario").clone();
    let mut ctl = controller(&cfg, Method::Dqn, 400);
    ctl.set_goal(&goal_msg(sc.goal, Time::default()))
        .expect("goal");
    assert_eq!(decide(&mut ctl, &e).expect("decision"), None);
    ctl.set_map(&map_msg(&sc.layout, PLAN_RES, Time::default()))
        .expect("map");
    let mut reference = controller(&cfg, Method::Dqn, 400);
    start(&mut reference, &e);
    assert_eq!(
        decide(&mut ctl, &e).expect("decision"),
        decide(&mut reference, &e).expect("decision")
    );
    let mut bad = goal_msg([f64::NAN, 1.0], Time::default());
    let err = ctl.set_goal(&bad).expect_err("refused");
    assert!(
        err.to_string().starts_with("PoseStamped.pose.position:"),
        "{err}"
    );
    bad.pose.position.x = 1.0;
    bad.header.frame_id = "camera".into();
    assert!(ctl.set_goal(&bad).is_err());
    assert_eq!(ctl.goal_in_map(), Some(sc.goal));
}
