//! What the fleet link needs of a middleware, and the middlewares it has:
//! dexter's own keys on Zenoh ([`native`]) and ROS 2 topics ([`ros2`],
//! cargo feature `ros2`). The planner's link and the robot agents speak
//! [`protocol`](crate::protocol)'s messages through a [`Bus`] and never
//! see which one carries them.
//!
//! A bus is pulled, not pushed: what arrived waits in order until
//! [`Bus::take`], so the event loop, not the network, decides when to
//! look. A message that cannot be read comes out as [`Heard::Dropped`]
//! with the reason, for the log.

use std::sync::Arc;

use crate::protocol::{Commands, RunAnnouncement, Status};

pub mod native;
#[cfg(feature = "ros2")]
pub mod ros2;

/// Which middleware carries the fleet's messages.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Middleware {
    /// dexter's own key expressions, JSON payloads.
    Zenoh,
    /// ROS 2 topics of `dexter_msgs` types, CDR payloads, in the ROS
    /// domain `domain`, carried as `rmw` says.
    Ros2 { domain: u16, rmw: Rmw },
}

/// How ROS 2 messages travel: ROS's names for its middlewares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rmw {
    /// As `rmw_zenoh` carries them, on the Zenoh endpoints given.
    Zenoh,
    /// Over DDS (RTPS over UDP), as `rmw_fastrtps` and `rmw_cyclonedds` do:
    /// peers are discovered, no endpoints given.
    Dds,
}

/// The log line for a message dropped on key or topic `on`.
pub fn dropped(on: &str, why: impl std::fmt::Display) -> String {
    format!("dropped a message on `{on}`: {why}")
}

/// One thing a bus heard, in the order it arrived.
#[derive(Clone, Debug, PartialEq)]
pub enum Heard {
    /// A planner's announcement (an agent hears these).
    Run(RunAnnouncement),
    /// Commands to `robot`, one of the robots this agent serves.
    Commands { robot: String, commands: Commands },
    /// A report that came on `robot`'s channel, the key or topic `on` (a
    /// planner hears these); whether the report is about that robot is the
    /// link's to check.
    Status { robot: String, on: String, status: Status },
    /// `robot`'s agent appeared or went (its liveliness).
    Alive { robot: String, alive: bool },
    /// A message that could not be read, with where it came and why.
    Dropped { on: String, why: String },
}

/// Publishes a run's announcement; shared with the thread that repeats it.
pub type Announcer = Arc<dyn Fn(&RunAnnouncement) -> Result<(), String> + Send + Sync>;

/// A middleware as the link and the agents use it.
pub trait Bus: Send {
    /// Why `name` (a mission or a robot, as `what` says) cannot be used on
    /// this bus, if it cannot.
    fn check_name(&self, what: &str, name: &str) -> Result<(), String>;
    /// The planner: hear these robots' reports and liveliness.
    fn watch_robots(&mut self, mission: &str, robots: &[String]) -> Result<(), String>;
    /// The planner: announce runs of `mission`.
    fn announcer(&mut self, mission: &str) -> Result<Announcer, String>;
    /// The planner: commands to one robot, never dropped under congestion.
    fn send_commands(&mut self, mission: &str, robot: &str, commands: &Commands) -> Result<(), String>;
    /// An agent: hear the runs of `mission`, or of every mission.
    fn watch_runs(&mut self, mission: Option<&str>) -> Result<(), String>;
    /// An agent: hear `robot`'s commands, then show it alive (in that
    /// order, so no command sent once the planner sees it is missed).
    /// Serving a robot served already only restores its liveliness.
    fn serve(&mut self, mission: &str, robot: &str) -> Result<(), String>;
    /// An agent: `robot` is no longer alive (its report channel stays
    /// quiet from now on).
    fn withdraw(&mut self, mission: &str, robot: &str);
    /// An agent: one robot's report.
    fn send_status(&mut self, mission: &str, status: &Status) -> Result<(), String>;
    /// Everything heard since the last call, in order. Over ROS 2,
    /// liveliness is a look at the graph during the call: a robot that
    /// went and came back between two calls is not seen to go.
    fn take(&mut self) -> Vec<Heard>;
}

/// Opens the middleware's session. Over Zenoh it listens on and connects
/// to the given endpoints (peer mode, no multicast scouting: a fleet is
/// configured, not discovered, and tests must not find each other); DDS
/// discovers its peers in the ROS domain and takes no endpoints.
pub fn open(middleware: &Middleware, listen: &[String], connect: &[String]) -> Result<Box<dyn Bus>, String> {
    match middleware {
        Middleware::Zenoh => Ok(Box::new(native::NativeBus::open(listen, connect)?)),
        #[cfg(feature = "ros2")]
        Middleware::Ros2 { domain, rmw: Rmw::Zenoh } => {
            Ok(Box::new(ros2::ZenohRosBus::open(*domain, listen, connect)?))
        }
        #[cfg(feature = "ros2")]
        Middleware::Ros2 { domain, rmw: Rmw::Dds } => {
            if !(listen.is_empty() && connect.is_empty()) {
                return Err("ROS 2 over DDS finds its peers by discovery in the ROS domain: --listen and \
                            --connect are Zenoh's"
                    .into());
            }
            Ok(Box::new(ros2::DdsRosBus::open(*domain)?))
        }
        #[cfg(not(feature = "ros2"))]
        Middleware::Ros2 { .. } => {
            Err("this build has no ROS 2 bridge (it was built without the `ros2` feature)".into())
        }
    }
}

/// The Zenoh configuration every bus starts from.
pub fn zenoh_config(listen: &[String], connect: &[String]) -> Result<zenoh::Config, String> {
    let mut config = zenoh::Config::default();
    let set = |config: &mut zenoh::Config, key: &str, value: String| {
        config.insert_json5(key, &value).map_err(|e| format!("zenoh configuration `{key}`: {e}"))
    };
    set(&mut config, "mode", "\"peer\"".into())?;
    set(&mut config, "scouting/multicast/enabled", "false".into())?;
    let list = |endpoints: &[String]| serde_json::to_string(endpoints).unwrap_or_else(|_| "[]".into());
    set(&mut config, "listen/endpoints", list(listen))?;
    set(&mut config, "connect/endpoints", list(connect))?;
    Ok(config)
}
