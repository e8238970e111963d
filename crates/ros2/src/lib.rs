//! `nav-ros2`: the planners of this toolkit on a robot. A ROS 2 node (`nav ros2`) subscribes
//! the scan, odometry, map and goal a Nav2 user has, runs the simulator's own observation
//! pipeline, guidance and shield on them ([`controller`]) and publishes `/cmd_vel`; and
//! episodes are written as ROS 2 bags (MCAP, [`bag`]).
//!
//! The DDS is `ros2-client` on RustDDS (pure Rust, crates.io), so no ROS installation is
//! needed and this crate is the only one that links a DDS. Messages are serde structs of the
//! ROS 2 Jazzy definitions, encoded as CDR by `cdr-encoding` (the encoder RustDDS uses) for
//! both the wire and the bags, which the `mcap` crate writes. The transport-free
//! [`controller::Controller`] is what the tests drive command for command against `nav eval`.

pub mod bag;
pub mod controller;
pub mod convert;
pub mod error;
pub mod msgs;
pub mod node;
pub mod scan;

pub use controller::{Controller, ControllerConfig, Decision, StopReason};
pub use error::{Result, Ros2Error};
pub use node::{NodeConfig, Topics, run};
