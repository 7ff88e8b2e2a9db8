//! dexter's own bus: JSON messages on the key expressions of
//! [`protocol`], a Zenoh liveliness token per served robot. Zenoh's
//! callbacks decode into one unbounded channel, so the network never
//! waits for the event loop and arrival order is kept.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, Sender};

use zenoh::Wait;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::qos::CongestionControl;
use zenoh::sample::{Sample, SampleKind};

use super::{Announcer, Bus, Heard};
use crate::protocol::{self, Commands, RunAnnouncement, Status};

pub struct NativeBus {
    session: zenoh::Session,
    heard_in: Sender<Heard>,
    heard: Receiver<Heard>,
    subscribers: Vec<Subscriber<()>>,
    /// Per served robot: its commands' subscriber, and its token while it
    /// is alive.
    served: BTreeMap<(String, String), (Subscriber<()>, Option<LivelinessToken>)>,
}

impl NativeBus {
    pub fn open(listen: &[String], connect: &[String]) -> Result<NativeBus, String> {
        let session = open_session(listen, connect)?;
        let (heard_in, heard) = mpsc::channel();
        Ok(NativeBus { session, heard_in, heard, subscribers: Vec::new(), served: BTreeMap::new() })
    }

    /// Subscribes `key`, each sample turned into what was heard.
    fn subscribe(
        &self,
        key: String,
        read: impl Fn(&Sample) -> Heard + Send + Sync + 'static,
    ) -> Result<Subscriber<()>, String> {
        let sender = self.heard_in.clone();
        self.session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let _ = sender.send(read(&sample));
            })
            .wait()
            .map_err(|e| format!("zenoh: cannot subscribe to `{key}`: {e}"))
    }

    fn put(&self, key: String, bytes: Vec<u8>) -> Result<(), String> {
        self.session
            .put(key, bytes)
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(|e| format!("zenoh: {e}"))
    }
}

/// A Zenoh session in the fleet's configuration (see [`super::open`]).
pub fn open_session(listen: &[String], connect: &[String]) -> Result<zenoh::Session, String> {
    zenoh::open(super::zenoh_config(listen, connect)?)
        .wait()
        .map_err(|e| format!("cannot open the zenoh session: {e}"))
}

/// A sample's message, or why it was dropped.
fn read<T: serde::de::DeserializeOwned>(sample: &Sample, heard: impl FnOnce(T) -> Heard) -> Heard {
    match protocol::decode(&sample.payload().to_bytes()) {
        Ok(message) => heard(message),
        Err(why) => Heard::Dropped { on: sample.key_expr().as_str().to_string(), why: why.0 },
    }
}

impl Bus for NativeBus {
    fn check_name(&self, what: &str, name: &str) -> Result<(), String> {
        if protocol::valid_key_segment(name) {
            Ok(())
        } else {
            Err(format!("{what} `{name}` cannot be named on the fleet link: letters, digits, `_`, `-`, `.`"))
        }
    }

    fn watch_robots(&mut self, mission: &str, _robots: &[String]) -> Result<(), String> {
        let sender = self.heard_in.clone();
        let alive = self
            .session
            .liveliness()
            .declare_subscriber(protocol::all_alive_key(mission))
            .history(true)
            .callback(move |sample| {
                if let Some(robot) = protocol::robot_of(sample.key_expr().as_str()) {
                    let alive = sample.kind() == SampleKind::Put;
                    let _ = sender.send(Heard::Alive { robot: robot.to_string(), alive });
                }
            })
            .wait()
            .map_err(|e| format!("zenoh: cannot watch the robots' liveliness: {e}"))?;
        let status = self.subscribe(protocol::all_status_key(mission), |sample| {
            let on = sample.key_expr().as_str().to_string();
            let robot = protocol::robot_of(&on).unwrap_or_default().to_string();
            read(sample, |status: Status| Heard::Status { robot, on, status })
        })?;
        self.subscribers.extend([alive, status]);
        Ok(())
    }

    fn announcer(&mut self, mission: &str) -> Result<Announcer, String> {
        let (session, key) = (self.session.clone(), protocol::run_key(mission));
        Ok(Arc::new(move |announcement: &RunAnnouncement| {
            session.put(key.clone(), protocol::encode(announcement)).wait().map_err(|e| format!("zenoh: {e}"))
        }))
    }

    fn send_commands(&mut self, mission: &str, robot: &str, commands: &Commands) -> Result<(), String> {
        self.put(protocol::commands_key(mission, robot), protocol::encode(commands))
    }

    fn watch_runs(&mut self, mission: Option<&str>) -> Result<(), String> {
        let key = mission.map_or(protocol::ANY_RUN_KEY.to_string(), protocol::run_key);
        let runs = self.subscribe(key, |sample| read(sample, Heard::Run))?;
        self.subscribers.push(runs);
        Ok(())
    }

    fn serve(&mut self, mission: &str, robot: &str) -> Result<(), String> {
        let id = (mission.to_string(), robot.to_string());
        if !self.served.contains_key(&id) {
            let name = robot.to_string();
            let commands = self.subscribe(protocol::commands_key(mission, robot), move |sample| {
                let robot = name.clone();
                read(sample, |commands: Commands| Heard::Commands { robot, commands })
            })?;
            self.served.insert(id.clone(), (commands, None));
        }
        let session = self.session.clone();
        let (_, token) = self.served.get_mut(&id).expect("inserted above");
        if token.is_none() {
            *token = Some(
                session
                    .liveliness()
                    .declare_token(protocol::alive_key(mission, robot))
                    .wait()
                    .map_err(|e| format!("zenoh: cannot declare {robot}'s token: {e}"))?,
            );
        }
        Ok(())
    }

    fn withdraw(&mut self, mission: &str, robot: &str) {
        let id = (mission.to_string(), robot.to_string());
        if let Some(token) = self.served.get_mut(&id).and_then(|(_, token)| token.take()) {
            let _ = token.undeclare().wait();
        }
    }

    fn send_status(&mut self, mission: &str, status: &Status) -> Result<(), String> {
        self.put(protocol::status_key(mission, &status.robot), protocol::encode(status))
    }

    fn take(&mut self) -> Vec<Heard> {
        self.heard.try_iter().collect()
    }
}
