//! The fleet link: how a run reaches robots that are programs of their own,
//! on other machines, over Zenoh. The planner side ([`link::ZenohFleet`]) is
//! a [`World`](dexter_runtime::run::world::World) like the simulator, so the
//! event loop does not know which one it drives; the robot side
//! ([`agent`]) executes its robots' commands against a world of its own
//! and reports back.
//!
//! Messages ([`protocol`]) are JSON with a schema version; a malformed or
//! old message is dropped with a log line, never a crash. Every robot an
//! agent serves holds a liveliness token: when it goes (the agent died, or
//! its link), the planner sees a robot failure.

pub mod agent;
pub mod link;
pub mod protocol;

/// The Zenoh this link is built on, for tools that speak to it directly.
pub use zenoh;

/// A Zenoh session for the fleet: peer mode, no multicast scouting (a
/// fleet is configured, not discovered, and tests must not find each
/// other), listening on and connecting to the given endpoints.
pub fn open_session(listen: &[String], connect: &[String]) -> Result<zenoh::Session, String> {
    use zenoh::Wait;
    let mut config = zenoh::Config::default();
    let set = |config: &mut zenoh::Config, key: &str, value: String| {
        config.insert_json5(key, &value).map_err(|e| format!("zenoh configuration `{key}`: {e}"))
    };
    set(&mut config, "mode", "\"peer\"".into())?;
    set(&mut config, "scouting/multicast/enabled", "false".into())?;
    let list = |endpoints: &[String]| serde_json::to_string(endpoints).unwrap_or_else(|_| "[]".into());
    set(&mut config, "listen/endpoints", list(listen))?;
    set(&mut config, "connect/endpoints", list(connect))?;
    zenoh::open(config).wait().map_err(|e| format!("cannot open the zenoh session: {e}"))
}
