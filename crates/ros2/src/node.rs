//! The DDS side of the node: topics, QoS, the loop. Built on `ros2-client` (RustDDS), a
//! pure-Rust ROS 2 client, so no ROS installation is needed; discovery is ROS 2's default
//! (SPDP multicast on `ROS_DOMAIN_ID`, 0 when unset).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, Subscription,
    qos::{Durability, History, WhenFull},
};
use serde::{Serialize, de::DeserializeOwned};

use crate::controller::{Controller, Decision, StopReason};
use crate::error::{Result, Ros2Error};
use crate::msgs::{
    Clock, Header, LaserScan, OccupancyGrid, Odometry, PoseStamped, RosMessage, TfMessage, Time,
    Twist, TwistStamped,
};

/// Topic names (remappable; absolute or relative to the node's namespace).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topics {
    /// `sensor_msgs/LaserScan` in.
    pub scan: String,
    /// `nav_msgs/Odometry` in.
    pub odom: String,
    /// `nav_msgs/OccupancyGrid` in (transient local).
    pub map: String,
    /// `geometry_msgs/PoseStamped` in.
    pub goal: String,
    /// `geometry_msgs/Twist` (or `TwistStamped`) out.
    pub cmd_vel: String,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            scan: "/scan".into(),
            odom: "/odom".into(),
            map: "/map".into(),
            goal: "/goal_pose".into(),
            cmd_vel: "/cmd_vel".into(),
        }
    }
}

/// How the node meets the ROS 2 graph.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeConfig {
    /// Node name (`nav_controller`).
    pub name: String,
    /// DDS domain (`ROS_DOMAIN_ID`).
    pub domain_id: u16,
    /// Topic names.
    pub topics: Topics,
    /// Publish `TwistStamped` (Jazzy's Nav2 default) instead of `Twist`.
    pub stamped: bool,
    /// Take time from `/clock` (`use_sim_time`) instead of the wall clock.
    pub use_sim_time: bool,
    /// Stop after this many seconds of wall time (None: until a signal).
    pub max_wall: Option<f64>,
    /// Where the goal being driven to is kept (`x y` in the map frame), so a restarted node
    /// drives on to it; removed when the goal is reached. None: a restart forgets the goal.
    pub goal_file: Option<std::path::PathBuf>,
}

impl Default for NodeConfig {
    fn default() -> Self {
        Self {
            name: "nav_controller".into(),
            domain_id: std::env::var("ROS_DOMAIN_ID")
                .ok()
                .and_then(|d| d.parse().ok())
                .unwrap_or(0),
            topics: Topics::default(),
            stamped: false,
            use_sim_time: false,
            max_wall: None,
            goal_file: None,
        }
    }
}

fn dds(e: impl std::fmt::Debug) -> Ros2Error {
    Ros2Error::Dds(format!("{e:?}"))
}

fn qos(durability: Durability, depth: usize) -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(durability)
        .history(History::KeepLast { depth })
}

fn topic_name(name: &str) -> Result<Name> {
    let (ns, base) = match name.rfind('/') {
        Some(i) => (&name[..i.max(1)], &name[i + 1..]),
        None => ("/", name),
    };
    let ns = if ns.is_empty() { "/" } else { ns };
    Name::new(ns, base).map_err(|e| Ros2Error::Dds(format!("topic `{name}`: {e:?}")))
}

/// The DDS topic of ROS 2 topic `name` carrying `M`.
fn topic<M: RosMessage>(
    node: &mut Node,
    name: &str,
    q: &QosProfile,
) -> Result<ros2_client::dds::rustdds::Topic> {
    node.create_topic(
        &topic_name(name)?,
        MessageTypeName::new(M::PACKAGE, M::NAME),
        q,
    )
    .map_err(dds)
}

fn subscribe<M: RosMessage + DeserializeOwned + 'static>(
    node: &mut Node,
    name: &str,
    q: QosProfile,
) -> Result<Subscription<M>> {
    let t = topic::<M>(node, name, &q)?;
    node.create_subscription::<M>(&t, None).map_err(dds)
}

fn advertise<M: RosMessage + Serialize>(
    node: &mut Node,
    name: &str,
    q: QosProfile,
) -> Result<Publisher<M>> {
    let t = topic::<M>(node, name, &q)?;
    node.create_publisher::<M>(&t, None).map_err(dds)
}

/// All messages waiting on `sub`, oldest first (a malformed one is logged and skipped).
fn drain<M: DeserializeOwned + 'static>(sub: &Subscription<M>, what: &str) -> Vec<M> {
    let mut out = Vec::new();
    loop {
        match sub.take() {
            Ok(Some((m, _))) => out.push(m),
            Ok(None) => return out,
            Err(e) => {
                tracing::warn!("{what}: unreadable message: {e:?}");
                return out;
            }
        }
    }
}

enum CmdOut {
    Plain(Publisher<Twist>),
    Stamped(Publisher<TwistStamped>, String),
}

impl CmdOut {
    fn publish(&self, v: f64, w: f64, stamp: Time) {
        let r = match self {
            CmdOut::Plain(p) => p.publish(Twist::planar(v, w)).map_err(dds),
            CmdOut::Stamped(p, frame) => p
                .publish(TwistStamped {
                    header: Header {
                        stamp,
                        frame_id: frame.clone(),
                    },
                    twist: Twist::planar(v, w),
                })
                .map_err(dds),
        };
        if let Err(e) = r {
            tracing::warn!("cmd_vel: {e}");
        }
    }
}

/// Runs the node until `stop` is set (a signal) or `max_wall` passes; publishes zero velocity
/// on the way out.
pub fn run(mut ctl: Controller, cfg: &NodeConfig, stop: &AtomicBool) -> Result<()> {
    let ctx = Context::with_options(ContextOptions::new().domain_id(cfg.domain_id)).map_err(dds)?;
    let mut node = ctx
        .new_node(
            NodeName::new("/", &cfg.name).map_err(dds)?,
            NodeOptions::new().enable_rosout(false),
        )
        .map_err(dds)?;
    let volatile = qos(Durability::Volatile, 10);
    let latched = qos(Durability::TransientLocal, 1);
    let t = &cfg.topics;
    let scan_sub = subscribe::<LaserScan>(&mut node, &t.scan, volatile.clone())?;
    let odom_sub = subscribe::<Odometry>(&mut node, &t.odom, volatile.clone())?;
    let map_sub = subscribe::<OccupancyGrid>(&mut node, &t.map, latched.clone())?;
    let goal_sub = subscribe::<PoseStamped>(&mut node, &t.goal, volatile.clone())?;
    let tf_sub = subscribe::<TfMessage>(&mut node, "/tf", qos(Durability::Volatile, 100))?;
    let tf_static_sub = subscribe::<TfMessage>(
        &mut node,
        "/tf_static",
        qos(Durability::TransientLocal, 100),
    )?;
    let clock_sub = subscribe::<Clock>(&mut node, "/clock", qos(Durability::Volatile, 10))?;
    let cmd = if cfg.stamped {
        CmdOut::Stamped(
            advertise::<TwistStamped>(&mut node, &t.cmd_vel, volatile.clone())?,
            ctl.config().base_frame.clone(),
        )
    } else {
        CmdOut::Plain(advertise::<Twist>(&mut node, &t.cmd_vel, volatile.clone())?)
    };
    tracing::info!(
        "nav ros2: {} on domain {}, {} -> {}{}",
        ctl.policy_name(),
        cfg.domain_id,
        t.scan,
        t.cmd_vel,
        if cfg.use_sim_time {
            " (use_sim_time)"
        } else {
            ""
        }
    );
    if let Some(g) = cfg.goal_file.as_deref().and_then(read_goal_file) {
        tracing::info!(
            "goal ({:.2}, {:.2}) taken back from the goal file",
            g[0],
            g[1]
        );
        ctl.set_goal_in_map(g);
    }
    let wall0 = Instant::now();
    let period = ctl.config().sim.episode.dt;
    let mut sim_now: Option<f64> = None;
    // The last command and the node-clock time it was published at.
    let mut last: Option<((f64, f64), Time, f64)> = None;
    let wall = || {
        SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_secs_f64())
            .unwrap_or(0.0)
    };
    while !stop.load(Ordering::Relaxed)
        && cfg
            .max_wall
            .is_none_or(|m| wall0.elapsed().as_secs_f64() < m)
    {
        for c in drain(&clock_sub, "/clock") {
            sim_now = Some(c.clock.secs());
        }
        let now = if cfg.use_sim_time {
            sim_now
        } else {
            Some(wall())
        };
        for m in drain(&map_sub, &t.map) {
            if let Err(e) = ctl.set_map(&m) {
                tracing::error!("{}: {e}", t.map);
            }
        }
        for m in drain(&tf_static_sub, "/tf_static")
            .into_iter()
            .chain(drain(&tf_sub, "/tf"))
        {
            ctl.add_transforms(&m.transforms);
        }
        for g in drain(&goal_sub, &t.goal) {
            if let Err(e) = ctl.set_goal(&g) {
                tracing::error!("{}: {e}", t.goal);
            }
            keep_goal(cfg, ctl.goal_in_map());
        }
        for o in drain(&odom_sub, &t.odom) {
            ctl.set_odom(o);
        }
        let scans = drain(&scan_sub, &t.scan);
        let Some(now) = now else {
            std::thread::sleep(Duration::from_millis(1));
            continue;
        };
        let mut decided = false;
        // Only the newest scan is acted on; older ones would be stale commands.
        if let Some(s) = scans.last() {
            let stamp = s.header.stamp;
            match ctl.on_scan(s, now) {
                Ok(Some(Decision::Drive(v, w))) => {
                    cmd.publish(v, w, stamp);
                    last = Some(((v, w), stamp, now));
                    decided = true;
                }
                Ok(Some(Decision::Stop(r))) => {
                    cmd.publish(0.0, 0.0, stamp);
                    if r == StopReason::GoalReached {
                        keep_goal(cfg, None);
                    }
                    last = (r != StopReason::GoalReached).then_some(((0.0, 0.0), stamp, now));
                    decided = true;
                }
                Ok(None) => {}
                Err(e) => {
                    tracing::error!("{}: {e}; stopping", t.scan);
                    cmd.publish(0.0, 0.0, stamp);
                    last = Some(((0.0, 0.0), stamp, now));
                    decided = true;
                }
            }
        }
        if !decided {
            if let Some(Decision::Stop(_)) = ctl.check_timeout(now) {
                let due = last.is_none_or(|(c, _, at)| c != (0.0, 0.0) || now - at >= period);
                if due {
                    if last.is_some_and(|(c, _, _)| c != (0.0, 0.0)) {
                        tracing::warn!(
                            "{}: no scan for {} s: stopping",
                            t.scan,
                            ctl.config().scan_timeout
                        );
                    }
                    let stamp = Time::from_secs(now);
                    cmd.publish(0.0, 0.0, stamp);
                    last = Some(((0.0, 0.0), stamp, now));
                }
            } else if let Some(((v, w), stamp, at)) = last {
                // Hold the command at the control period (a base's watchdog expects it).
                if ctl.has_goal() && now - at >= period - 1e-9 {
                    cmd.publish(v, w, stamp);
                    last = Some(((v, w), stamp, now));
                }
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    cmd.publish(0.0, 0.0, Time::from_secs(sim_now.unwrap_or_else(wall)));
    tracing::info!("nav ros2: stopped, zero velocity published");
    // Give the writer a moment to deliver the last command.
    std::thread::sleep(Duration::from_millis(100));
    Ok(())
}

/// The goal of a goal file (`x y`, map frame), if there is a readable one.
fn read_goal_file(path: &std::path::Path) -> Option<[f64; 2]> {
    let text = std::fs::read_to_string(path).ok()?;
    let v: Vec<f64> = text
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect();
    match v[..] {
        [x, y] if x.is_finite() && y.is_finite() => Some([x, y]),
        _ => {
            tracing::warn!("{}: not `x y`; ignored", path.display());
            None
        }
    }
}

/// Writes (atomically) or removes the goal file.
fn keep_goal(cfg: &NodeConfig, goal: Option<[f64; 2]>) {
    let Some(path) = cfg.goal_file.as_deref() else {
        return;
    };
    let r = match goal {
        Some([x, y]) => {
            nav_core::write_atomic(path, format!("{x} {y}\n").as_bytes()).map_err(|e| e.to_string())
        }
        None => match std::fs::remove_file(path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e.to_string()),
            _ => Ok(()),
        },
    };
    if let Err(e) = r {
        tracing::warn!("goal file {}: {e}", path.display());
    }
}
