//! `nav ros2`: the ROS 2 node. Drives a robot with a trained policy or a classic planner
//! through the simulator's own observation pipeline, guidance and shield (`nav-ros2`); see
//! `docs/ros2.md`.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result};
use clap::Args;

use crate::cmd::eval::{MethodArg, policy_factory};
use crate::config::Config;

/// `nav ros2` arguments.
#[derive(Debug, Args)]
pub struct Ros2Args {
    /// Controller that drives.
    #[arg(long, value_enum, default_value_t = MethodArg::Dqn)]
    pub method: MethodArg,
    /// Trained policy checkpoint (safetensors), for `--method dqn`.
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Publish `geometry_msgs/TwistStamped` on cmd_vel (Jazzy's Nav2) instead of `Twist`.
    #[arg(long)]
    pub stamped: bool,
    /// Take time from `/clock` (a simulator's), as ROS 2's `use_sim_time`.
    #[arg(long)]
    pub use_sim_time: bool,
    /// Stop the robot when the last scan is older than this, seconds.
    #[arg(long, default_value_t = 0.5)]
    pub scan_timeout: f64,
    /// Success radius, metres (default: the configuration's `sim.episode.goal_radius`).
    #[arg(long)]
    pub goal_tolerance: Option<f64>,
    /// Topic remapping as ROS does it, `NAME:=TOPIC`, for scan, odom, map, goal_pose and
    /// cmd_vel (`--remap scan:=/front/scan`); repeatable.
    #[arg(long = "remap", value_name = "NAME:=TOPIC")]
    pub remaps: Vec<String>,
    /// DDS domain (default `ROS_DOMAIN_ID`, else 0).
    #[arg(long)]
    pub domain_id: Option<u16>,
    /// Node name.
    #[arg(long, default_value = "nav_controller")]
    pub name: String,
    /// Frames (REP 105).
    #[arg(long, default_value = "base_link")]
    pub base_frame: String,
    /// Odometry frame.
    #[arg(long, default_value = "odom")]
    pub odom_frame: String,
    /// Map frame.
    #[arg(long, default_value = "map")]
    pub map_frame: String,
    /// The seed a sampling planner (MPPI) draws from.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Keep the goal being driven to in this file, so a restarted node drives on to it.
    #[arg(long)]
    pub goal_file: Option<PathBuf>,
    /// Exit after this many seconds (default: run until SIGINT or SIGTERM).
    #[arg(long)]
    pub max_seconds: Option<f64>,
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

/// Runs `nav ros2`.
pub fn run(args: Ros2Args, cfg: &Config) -> Result<()> {
    let mut topics = nav_ros2::Topics::default();
    for r in &args.remaps {
        let (name, topic) = r
            .split_once(":=")
            .ok_or_else(|| crate::bad_input(format!("--remap {r}: expected NAME:=TOPIC")))?;
        let slot = match name.trim_start_matches('/') {
            "scan" => &mut topics.scan,
            "odom" => &mut topics.odom,
            "map" => &mut topics.map,
            "goal_pose" => &mut topics.goal,
            "cmd_vel" => &mut topics.cmd_vel,
            other => {
                return Err(crate::bad_input(format!(
                    "--remap {r}: `{other}` is none of scan, odom, map, goal_pose, cmd_vel"
                )));
            }
        };
        if topic.is_empty() {
            return Err(crate::bad_input(format!("--remap {r}: empty topic")));
        }
        *slot = topic.to_string();
    }
    for (flag, v) in [("--scan-timeout", args.scan_timeout)]
        .into_iter()
        .chain(args.goal_tolerance.map(|g| ("--goal-tolerance", g)))
    {
        if !(v.is_finite() && v > 0.0) {
            return Err(crate::bad_input(format!("{flag} {v}: must be positive")));
        }
    }
    let factory = policy_factory(args.method.into(), args.policy.as_deref(), cfg)
        .context("loading the policy")?;
    let policy = factory().context("building the policy")?;
    let mut c = nav_ros2::ControllerConfig::new(cfg.sim.clone(), cfg.lidar, cfg.local_map.clone());
    c.scan_timeout = args.scan_timeout;
    if let Some(g) = args.goal_tolerance {
        c.goal_tolerance = g;
    }
    c.seed = args.seed;
    c.base_frame = args.base_frame;
    c.odom_frame = args.odom_frame;
    c.map_frame = args.map_frame;
    let ctl = nav_ros2::Controller::new(c, policy)?;
    let mut node = nav_ros2::NodeConfig {
        name: args.name,
        topics,
        stamped: args.stamped,
        use_sim_time: args.use_sim_time,
        max_wall: args.max_seconds,
        goal_file: args.goal_file,
        ..Default::default()
    };
    if let Some(d) = args.domain_id {
        node.domain_id = d;
    }
    // SAFETY: installing a handler that only stores to an atomic, before the DDS threads start.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    nav_ros2::run(ctl, &node, &STOP)?;
    Ok(())
}
