//! ROS 2 bags: MCAP files (rosbag2's default storage) with CDR-encoded messages and their
//! `.msg` definitions as `ros2msg` schemas, as rosbag2 writes them, so `ros2 bag play`,
//! Foxglove and any MCAP reader with a ROS 2 decoder open them. Written to `FILE.part` and
//! renamed when finished, so a crash never leaves a truncated bag under the final name.

use std::collections::{BTreeMap, HashMap};
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Result, Ros2Error};
use crate::msgs::RosMessage;

/// The `.msg` files of `msg/` (ROS 2 Jazzy), by `package/Type`.
const MSG_FILES: &[(&str, &str)] = &[
    (
        "builtin_interfaces/Duration",
        include_str!("../msg/builtin_interfaces/Duration.msg"),
    ),
    (
        "builtin_interfaces/Time",
        include_str!("../msg/builtin_interfaces/Time.msg"),
    ),
    (
        "rosgraph_msgs/Clock",
        include_str!("../msg/rosgraph_msgs/Clock.msg"),
    ),
    (
        "std_msgs/Header",
        include_str!("../msg/std_msgs/Header.msg"),
    ),
    (
        "std_msgs/ColorRGBA",
        include_str!("../msg/std_msgs/ColorRGBA.msg"),
    ),
    (
        "geometry_msgs/Point",
        include_str!("../msg/geometry_msgs/Point.msg"),
    ),
    (
        "geometry_msgs/Pose",
        include_str!("../msg/geometry_msgs/Pose.msg"),
    ),
    (
        "geometry_msgs/PoseStamped",
        include_str!("../msg/geometry_msgs/PoseStamped.msg"),
    ),
    (
        "geometry_msgs/PoseWithCovariance",
        include_str!("../msg/geometry_msgs/PoseWithCovariance.msg"),
    ),
    (
        "geometry_msgs/Quaternion",
        include_str!("../msg/geometry_msgs/Quaternion.msg"),
    ),
    (
        "geometry_msgs/Transform",
        include_str!("../msg/geometry_msgs/Transform.msg"),
    ),
    (
        "geometry_msgs/TransformStamped",
        include_str!("../msg/geometry_msgs/TransformStamped.msg"),
    ),
    (
        "geometry_msgs/Twist",
        include_str!("../msg/geometry_msgs/Twist.msg"),
    ),
    (
        "geometry_msgs/TwistStamped",
        include_str!("../msg/geometry_msgs/TwistStamped.msg"),
    ),
    (
        "geometry_msgs/TwistWithCovariance",
        include_str!("../msg/geometry_msgs/TwistWithCovariance.msg"),
    ),
    (
        "geometry_msgs/Vector3",
        include_str!("../msg/geometry_msgs/Vector3.msg"),
    ),
    (
        "nav_msgs/MapMetaData",
        include_str!("../msg/nav_msgs/MapMetaData.msg"),
    ),
    (
        "nav_msgs/OccupancyGrid",
        include_str!("../msg/nav_msgs/OccupancyGrid.msg"),
    ),
    (
        "nav_msgs/Odometry",
        include_str!("../msg/nav_msgs/Odometry.msg"),
    ),
    (
        "sensor_msgs/CompressedImage",
        include_str!("../msg/sensor_msgs/CompressedImage.msg"),
    ),
    (
        "sensor_msgs/Image",
        include_str!("../msg/sensor_msgs/Image.msg"),
    ),
    (
        "sensor_msgs/LaserScan",
        include_str!("../msg/sensor_msgs/LaserScan.msg"),
    ),
    (
        "tf2_msgs/TFMessage",
        include_str!("../msg/tf2_msgs/TFMessage.msg"),
    ),
    (
        "visualization_msgs/Marker",
        include_str!("../msg/visualization_msgs/Marker.msg"),
    ),
    (
        "visualization_msgs/MarkerArray",
        include_str!("../msg/visualization_msgs/MarkerArray.msg"),
    ),
    (
        "visualization_msgs/MeshFile",
        include_str!("../msg/visualization_msgs/MeshFile.msg"),
    ),
    (
        "visualization_msgs/UVCoordinate",
        include_str!("../msg/visualization_msgs/UVCoordinate.msg"),
    ),
];

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
];

/// The `.msg` text of `package/Type`.
pub fn msg_file(name: &str) -> Option<&'static str> {
    MSG_FILES.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// The fields of a `.msg` text: (type with package, name), constants and comments left out.
/// Types without a package are resolved in `package`.
pub fn msg_fields(text: &str, package: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        let mut parts = line.split_whitespace();
        let (Some(ty), Some(name)) = (parts.next(), parts.next()) else {
            continue;
        };
        if name.contains('=') || parts.next().is_some_and(|p| p.starts_with('=')) {
            continue; // a constant
        }
        let base = ty.split('[').next().unwrap_or(ty);
        let base = base.split("<=").next().unwrap_or(base);
        let ty = if PRIMITIVES.contains(&base) || base.contains('/') {
            ty.to_string()
        } else {
            format!("{package}/{ty}")
        };
        out.push((ty, name.to_string()));
    }
    out
}

/// The `ros2msg` schema of `package/Type`: its `.msg` text, then every type it uses, each
/// after a line of 80 `=` and `MSG: package/Type`, as rosbag2 writes it.
pub fn schema(name: &str) -> Result<String> {
    let missing = |n: &str| Ros2Error::Bag {
        path: String::new(),
        reason: format!("no .msg definition for {n}"),
    };
    let top = msg_file(name).ok_or_else(|| missing(name))?;
    let mut order: Vec<String> = Vec::new();
    let mut stack = vec![name.to_string()];
    while let Some(n) = stack.pop() {
        let text = msg_file(&n).ok_or_else(|| missing(&n))?;
        let pkg = n.split('/').next().unwrap_or("");
        let mut deps: Vec<String> = msg_fields(text, pkg)
            .into_iter()
            .map(|(t, _)| t.split('[').next().unwrap_or(&t).to_string())
            .filter(|t| t.contains('/'))
            .collect();
        deps.reverse();
        for d in deps {
            if d != name && !order.contains(&d) {
                order.push(d.clone());
                stack.push(d);
            }
        }
    }
    let mut s = top.trim_end().to_string();
    for d in &order {
        let text = msg_file(d).ok_or_else(|| missing(d))?;
        s.push_str("\n================================================================================\nMSG: ");
        s.push_str(d);
        s.push('\n');
        s.push_str(text.trim_end());
    }
    Ok(s)
}

/// The CDR encoding of `msg` with its 4-byte encapsulation header (little-endian CDR), as a
/// ROS 2 message on the wire and in a bag.
pub fn cdr<M: Serialize>(msg: &M) -> Result<Vec<u8>> {
    let body =
        cdr_encoding::to_vec::<_, byteorder::LittleEndian>(msg).map_err(|e| Ros2Error::Bag {
            path: String::new(),
            reason: format!("CDR encoding: {e}"),
        })?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    out.extend_from_slice(&body);
    Ok(out)
}

/// A bag being written.
pub struct BagWriter {
    writer: mcap::Writer<BufWriter<std::fs::File>>,
    channels: HashMap<String, (u16, u32)>,
    schemas: HashMap<&'static str, u16>,
    part: PathBuf,
    path: PathBuf,
}

impl std::fmt::Debug for BagWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BagWriter")
            .field("path", &self.path)
            .finish()
    }
}

impl BagWriter {
    /// Starts the bag `path` (written as `path.part` until [`BagWriter::finish`]).
    pub fn create(path: &Path) -> Result<Self> {
        let bag = |reason: String| Ros2Error::Bag {
            path: path.display().to_string(),
            reason,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| bag(e.to_string()))?;
        }
        let mut part = path.as_os_str().to_owned();
        part.push(".part");
        let part = PathBuf::from(part);
        let file = std::fs::File::create(&part).map_err(|e| bag(e.to_string()))?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("nav-ros2 ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| bag(e.to_string()))?;
        Ok(Self {
            writer,
            channels: HashMap::new(),
            schemas: HashMap::new(),
            part,
            path: path.to_path_buf(),
        })
    }

    fn err(&self, e: impl std::fmt::Display) -> Ros2Error {
        Ros2Error::Bag {
            path: self.path.display().to_string(),
            reason: e.to_string(),
        }
    }

    /// Writes `msg` on `topic` at `t_ns` nanoseconds (log and publish time).
    pub fn write<M: RosMessage + Serialize>(
        &mut self,
        topic: &str,
        t_ns: u64,
        msg: &M,
    ) -> Result<()> {
        let data = cdr(msg)?;
        let (channel, seq) = match self.channels.get(topic) {
            Some(&c) => c,
            None => {
                let key: &'static str = type_key::<M>();
                let schema_id = match self.schemas.get(key) {
                    Some(&s) => s,
                    None => {
                        let text = schema(&format!("{}/{}", M::PACKAGE, M::NAME))?;
                        let id = self
                            .writer
                            .add_schema(key, "ros2msg", text.as_bytes())
                            .map_err(|e| self.err(e))?;
                        self.schemas.insert(key, id);
                        id
                    }
                };
                let id = self
                    .writer
                    .add_channel(schema_id, topic, "cdr", &BTreeMap::new())
                    .map_err(|e| self.err(e))?;
                (id, 0)
            }
        };
        self.writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: seq,
                    log_time: t_ns,
                    publish_time: t_ns,
                },
                &data,
            )
            .map_err(|e| self.err(e))?;
        self.channels.insert(topic.to_string(), (channel, seq + 1));
        Ok(())
    }

    /// Ends the bag: writes its summary and gives it its final name.
    pub fn finish(mut self) -> Result<PathBuf> {
        self.writer.finish().map_err(|e| self.err(e))?;
        drop(self.writer);
        std::fs::rename(&self.part, &self.path).map_err(|e| Ros2Error::Bag {
            path: self.path.display().to_string(),
            reason: e.to_string(),
        })?;
        Ok(self.path)
    }
}

/// `package/msg/Type`, the schema name rosbag2 gives a type.
fn type_key<M: RosMessage>() -> &'static str {
    // One leak per message type and process: a handful of short strings.
    use std::sync::{Mutex, OnceLock};
    static NAMES: OnceLock<Mutex<HashMap<(&'static str, &'static str), &'static str>>> =
        OnceLock::new();
    let names = NAMES.get_or_init(Default::default);
    let mut g = names.lock().unwrap_or_else(|p| p.into_inner());
    g.entry((M::PACKAGE, M::NAME))
        .or_insert_with(|| Box::leak(format!("{}/msg/{}", M::PACKAGE, M::NAME).into_boxed_str()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_schema_lists_every_type_it_uses_once() {
        let s = schema("nav_msgs/Odometry").expect("schema");
        for d in [
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/PoseWithCovariance",
            "geometry_msgs/Pose",
            "geometry_msgs/Point",
            "geometry_msgs/Quaternion",
            "geometry_msgs/TwistWithCovariance",
            "geometry_msgs/Twist",
            "geometry_msgs/Vector3",
        ] {
            assert_eq!(s.matches(&format!("\nMSG: {d}\n")).count(), 1, "{d}");
        }
        let m = schema("visualization_msgs/MarkerArray").expect("schema");
        assert!(m.contains("\nMSG: visualization_msgs/UVCoordinate\n"));
        assert!(m.contains("\nMSG: sensor_msgs/CompressedImage\n"));
    }

    #[test]
    fn constants_and_comments_are_not_fields() {
        let f = msg_fields(
            msg_file("visualization_msgs/Marker").expect("msg"),
            "visualization_msgs",
        );
        assert_eq!(f[0], ("std_msgs/Header".into(), "header".into()));
        assert!(f.iter().all(|(_, n)| !n.contains('=')));
        assert!(f.contains(&(
            "visualization_msgs/UVCoordinate[]".into(),
            "uv_coordinates".into()
        )));
    }
}

/// The topics of an episode bag.
pub mod topics {
    /// `rosgraph_msgs/Clock`.
    pub const CLOCK: &str = "/clock";
    /// `sensor_msgs/LaserScan` in `base_link`.
    pub const SCAN: &str = "/scan";
    /// `nav_msgs/Odometry`.
    pub const ODOM: &str = "/odom";
    /// `tf2_msgs/TFMessage`: `odom` → `base_link` every step.
    pub const TF: &str = "/tf";
    /// `tf2_msgs/TFMessage`: `map` → `odom` (identity: the simulator localises perfectly).
    pub const TF_STATIC: &str = "/tf_static";
    /// `nav_msgs/OccupancyGrid`: the static layout at the planning resolution.
    pub const MAP: &str = "/map";
    /// `geometry_msgs/PoseStamped`: the goal.
    pub const GOAL: &str = "/goal_pose";
    /// `geometry_msgs/TwistStamped`: the command chosen at each step (stamped with the
    /// observation it answers).
    pub const CMD_VEL: &str = "/cmd_vel";
    /// `visualization_msgs/MarkerArray`: people (cylinders) and vehicles (cubes).
    pub const MOVERS: &str = "/movers";
    /// `sensor_msgs/Image` (`mono8`, 0..1 as 0..255): the local map the policy saw, its
    /// channels side by side, drawn as a map seen from above with the robot facing right
    /// (forward to the right, the robot's left up).
    pub const LOCAL_MAP: &str = "/local_map";
}

/// Records an episode of the simulator as a bag, one control step at a time.
#[derive(Debug)]
pub struct EpisodeBag {
    bag: BagWriter,
    channels: usize,
    size: usize,
}

fn ns(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

impl EpisodeBag {
    /// Starts the bag of the episode `env` was just reset to: writes the map, the goal and
    /// the static transform; `channels` x `size` x `size` is the local map's shape.
    pub fn start(path: &Path, env: &nav_sim::NavEnv, channels: usize, size: usize) -> Result<Self> {
        use crate::convert::{goal_msg, map_msg, transform};
        use crate::msgs::{TfMessage, Time};
        let mut bag = BagWriter::create(path)?;
        let sc = env.scenario().ok_or_else(|| Ros2Error::Bag {
            path: path.display().to_string(),
            reason: "the environment has no episode: reset it first".into(),
        })?;
        let t0 = Time::default();
        bag.write(
            topics::MAP,
            0,
            &map_msg(&sc.layout, nav_sim::scenario::PLAN_RES, t0),
        )?;
        bag.write(topics::GOAL, 0, &goal_msg(sc.goal, t0))?;
        bag.write(
            topics::TF_STATIC,
            0,
            &TfMessage {
                transforms: vec![transform("map", "odom", [0.0; 3], t0)],
            },
        )?;
        Ok(Self {
            bag,
            channels,
            size,
        })
    }

    /// Records the current state of `env`: clock, scan, odometry, transform, movers, local map.
    pub fn record_state(&mut self, env: &nav_sim::NavEnv) -> Result<()> {
        use nav_sim::Environment;

        use crate::convert::{odom_msg, pose, scan_msg, transform};
        use crate::msgs::{
            Clock, ColorRgba, Header, Image, Marker, MarkerArray, TfMessage, Time, Vector3,
        };
        let t = env.time();
        let (stamp, t_ns) = (Time::from_secs(t), ns(t));
        self.bag
            .write(topics::CLOCK, t_ns, &Clock { clock: stamp })?;
        let Some(robot) = Environment::robot(env) else {
            return Ok(());
        };
        self.bag
            .write(topics::ODOM, t_ns, &odom_msg(&robot, stamp))?;
        self.bag.write(
            topics::TF,
            t_ns,
            &TfMessage {
                transforms: vec![transform("odom", "base_link", robot.pose, stamp)],
            },
        )?;
        let dt = env.config().episode.dt as f32;
        self.bag.write(
            topics::SCAN,
            t_ns,
            &scan_msg(env.scan(), stamp, "base_link", dt),
        )?;
        if let Some(w) = env.world() {
            let header = Header {
                stamp,
                frame_id: "map".into(),
            };
            let mut markers = Vec::new();
            for (i, p) in w.pedestrians.iter().enumerate() {
                markers.push(Marker {
                    header: header.clone(),
                    ns: "people".into(),
                    id: i as i32,
                    kind: 3,
                    pose: pose([p.pos[0], p.pos[1], 0.0]),
                    scale: Vector3 {
                        x: 2.0 * p.radius,
                        y: 2.0 * p.radius,
                        z: 1.7,
                    },
                    color: ColorRgba {
                        r: 0.94,
                        g: 0.55,
                        b: 0.08,
                        a: 1.0,
                    },
                    ..Default::default()
                });
            }
            for (i, v) in w.vehicles.iter().enumerate() {
                let s = &v.shape;
                markers.push(Marker {
                    header: header.clone(),
                    ns: "vehicles".into(),
                    id: i as i32,
                    kind: 1,
                    pose: pose([s.c[0], s.c[1], s.theta]),
                    scale: Vector3 {
                        x: 2.0 * s.half[0],
                        y: 2.0 * s.half[1],
                        z: 1.0,
                    },
                    color: ColorRgba {
                        r: 0.2,
                        g: 0.4,
                        b: 0.9,
                        a: 1.0,
                    },
                    ..Default::default()
                });
            }
            self.bag
                .write(topics::MOVERS, t_ns, &MarkerArray { markers })?;
        }
        // The local map, channel by channel side by side; row 0 of an image is its top, so
        // the window's last row (the robot's left edge) comes first.
        let (c, s) = (self.channels, self.size);
        let map = env.obs_map();
        if map.len() == c * s * s {
            let mut data = vec![0u8; c * s * s];
            for ch in 0..c {
                for r in 0..s {
                    for col in 0..s {
                        let v = map[ch * s * s + r * s + col];
                        data[(s - 1 - r) * c * s + ch * s + col] =
                            (v.clamp(0.0, 1.0) * 255.0).round() as u8;
                    }
                }
            }
            self.bag.write(
                topics::LOCAL_MAP,
                t_ns,
                &Image {
                    header: Header {
                        stamp,
                        frame_id: "base_link".into(),
                    },
                    height: s as u32,
                    width: (c * s) as u32,
                    encoding: "mono8".into(),
                    is_bigendian: 0,
                    step: (c * s) as u32,
                    data,
                },
            )?;
        }
        Ok(())
    }

    /// Records the command (v, ω) executed from the state at time `t` (seconds), stamped with
    /// that state's time.
    pub fn record_command(&mut self, t: f64, command: (f64, f64)) -> Result<()> {
        use crate::msgs::{Header, Time, Twist, TwistStamped};
        self.bag.write(
            topics::CMD_VEL,
            ns(t),
            &TwistStamped {
                header: Header {
                    stamp: Time::from_secs(t),
                    frame_id: "base_link".into(),
                },
                twist: Twist::planar(command.0, command.1),
            },
        )
    }

    /// Ends the bag and gives it its final name.
    pub fn finish(self) -> Result<PathBuf> {
        self.bag.finish()
    }
}

/// Runs one episode of `policy` on layout `seed` (task variant `task`) exactly as
/// [`nav_sim::run_episode_task`] does, and records it as the bag `path`; `local_map` is the
/// environment's local-map configuration (the image's shape).
pub fn record_episode(
    env: &mut nav_sim::NavEnv,
    policy: &mut dyn nav_sim::Policy,
    (seed, task): (u64, Option<u64>),
    local_map: &nav_grid::LocalMapConfig,
    path: &Path,
) -> Result<nav_sim::EpisodeRecord> {
    use nav_sim::Environment;
    env.reset_task(seed, task)?;
    policy.reset(env)?;
    let mut bag = EpisodeBag::start(path, env, local_map.channels.len(), local_map.size)?;
    let mut rec = nav_sim::EpisodeRecord::begin(env, seed);
    loop {
        bag.record_state(env)?;
        let t = env.time();
        let step = match policy.command(env) {
            Some((v, w)) => env.step_command(v, w),
            None => {
                let a = policy.act(env);
                env.step(a)
            }
        };
        bag.record_command(t, step.info.command)?;
        if rec.push_step(&step, 0.0) {
            bag.record_state(env)?;
            bag.finish()?;
            return Ok(rec);
        }
    }
}
