//! The fleet link: how a run reaches robots that are programs of their own,
//! on other machines, through a middleware ([`bus`]): dexter's own keys on
//! Zenoh, or ROS 2 topics. The planner side ([`link::FleetLink`]) is a
//! [`World`](dexter_runtime::run::world::World) like the simulator, so the
//! event loop does not know which one it drives; the robot side
//! ([`agent`]) executes its robots' commands against a world of its own
//! and reports back.
//!
//! Messages ([`protocol`]) carry a schema version; a malformed or old
//! message is dropped with a log line, never a crash. Every robot an
//! agent serves is alive on the bus (a liveliness token, or a ROS
//! publisher): when that goes (the agent died, or its link), the planner
//! sees a robot failure.

pub mod agent;
pub mod bus;
pub mod link;
pub mod protocol;

/// The Zenoh this link is built on, for tools that speak to it directly.
pub use zenoh;

pub use bus::native::open_session;

/// The ROS 2 client the ROS bus is built on.
#[cfg(feature = "ros2")]
pub use ros2_client;
