//! The errors of the ROS 2 node.

/// What can go wrong between the node's inputs and a command.
#[derive(Debug, thiserror::Error)]
pub enum Ros2Error {
    /// A message that cannot be used, with the field at fault (`LaserScan.angle_increment`).
    #[error("{message}.{field}: {reason}")]
    BadMessage {
        /// The message type (`LaserScan`).
        message: &'static str,
        /// The field.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The simulator's pipeline or the policy failed.
    #[error(transparent)]
    Sim(#[from] nav_sim::SimError),
    /// The DDS layer failed (participant, topic, reader or writer).
    #[error("DDS: {0}")]
    Dds(String),
    /// Writing a bag failed.
    #[error("MCAP {path}: {reason}")]
    Bag {
        /// The file.
        path: String,
        /// What failed.
        reason: String,
    },
}

impl Ros2Error {
    /// A [`Ros2Error::BadMessage`].
    pub fn bad(message: &'static str, field: &'static str, reason: impl Into<String>) -> Self {
        Self::BadMessage {
            message,
            field,
            reason: reason.into(),
        }
    }
}

/// The result type of this crate.
pub type Result<T> = std::result::Result<T, Ros2Error>;
