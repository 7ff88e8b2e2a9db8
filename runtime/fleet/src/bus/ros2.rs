//! The fleet on ROS 2, without a ROS install: `ros2-client`'s Zenoh
//! backend, which speaks `rmw_zenoh`'s key expressions, CDR payloads and
//! liveliness tokens. Topics, for a mission `M` and a robot `R`, each of a
//! `dexter_msgs` type (`runtime/fleet/dexter_msgs`, a ROS package a robot's
//! workspace can build):
//! - `/dexter/run` (`Run`): every planner's announcements; an agent filters
//!   by mission;
//! - `/dexter/M/R/plan` (`Plan`): commands to `R`;
//! - `/dexter/M/R/status` (`Status`): `R`'s reports.
//!
//! A robot is alive while its status topic has a publisher in the ROS
//! graph: the agent creates it once it hears the robot's plans, and drops
//! it when the robot fails; a process that dies takes it along, as
//! `rmw_zenoh` drops a dead session's tokens.
//!
//! A C++ or Python node hears a topic on the key with its type's REP-2016
//! hash. `ros2-client` 0.12 knows that hash for a few built-in types only
//! and puts a placeholder in the keys of the others, so our messages go out
//! through a [`Sender`] of our own, on the key with the hash computed from
//! our `.msg` files ([`type_hash`]), with `rmw_zenoh`'s attachment and a
//! graph entry under that hash. `ros2-client`'s subscriptions take any
//! hash (their graph entries keep the placeholder).

pub mod msgs;
pub mod type_hash;

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use byteorder::LittleEndian;
use ros2_client::qos::{History, WhenFull};
use ros2_client::zenoh::{Context, ContextOptions, Node, Publisher, Subscription};
use ros2_client::{MessageTypeName, Name, NodeName, NodeOptions, QosProfile, ReadError};
use serde::Serialize;
use serde::de::DeserializeOwned;
use zenoh::Wait;
use zenoh::qos::CongestionControl;

use super::{Announcer, Bus, Heard};
use crate::protocol::{Commands, RunAnnouncement, Status};

/// The topic of every run announcement.
const RUN_TOPIC: &str = "/dexter/run";

pub struct RosBus {
    /// Kept for the graph: the publishers it has discovered.
    context: Context,
    node: Node,
    /// The subscriptions, read by a thread of their own.
    readers: Arc<Mutex<Vec<Reader>>>,
    heard: Receiver<Heard>,
    reading: Arc<AtomicBool>,
    /// The planner's commands out, per robot.
    plans: BTreeMap<String, Sender<msgs::Plan>>,
    /// The planner's view of each robot's liveliness: its status topic, and
    /// whether a publisher was there at the last look.
    robots: Vec<Watched>,
    /// An agent's robots: whether each is heard, and its status publisher
    /// while it is alive.
    served: BTreeMap<(String, String), Option<Sender<msgs::Status>>>,
}

/// A topic's publisher as `rmw_zenoh` peers hear it: each message in CDR on
/// the key `DOMAIN/TOPIC/TYPE/HASH`, with the attachment they read
/// (sequence number, source time, publisher id), and the publisher in the
/// ROS graph under the same hash. Messages wait rather than drop when the
/// network is slow: commands are numbered, and a gap is a lost plan.
pub struct Sender<M> {
    /// Kept for as long as the publisher lives.
    _graph: GraphEntry<M>,
    gid: [u8; 16],
    /// The data publisher, and how many messages it sent: locked for a
    /// whole send, so the announcer's two threads number in sending order.
    data: Mutex<(zenoh::pubsub::Publisher<'static>, i64)>,
    key: String,
}

/// A publisher's entry in the ROS graph, which robot liveliness is read from.
enum GraphEntry<M> {
    /// `ros2-client`'s entry with the real hash.
    Corrected { _token: zenoh::liveliness::LivelinessToken },
    /// `ros2-client`'s own, with its placeholder hash: what is left when its
    /// entry is not found to correct. Peers still hear the messages.
    Placeholder { _publisher: Publisher<M> },
}

impl<M: Serialize> Sender<M> {
    /// The key its messages go out on.
    pub fn key(&self) -> &str {
        &self.key
    }

    /// Whether its graph entry carries the real hash.
    pub fn in_graph_with_its_hash(&self) -> bool {
        matches!(self._graph, GraphEntry::Corrected { .. })
    }

    pub fn publish(&self, message: &M) -> Result<(), String> {
        let mut payload = vec![0, 1, 0, 0]; // the CDR header: plain, little-endian
        payload.extend(
            cdr_encoding::to_vec::<M, LittleEndian>(message).map_err(|e| format!("ROS 2 encoding: {e}"))?,
        );
        let source_time = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as i64);
        let mut data = self.data.lock().unwrap_or_else(|p| p.into_inner());
        let (publisher, sent) = &mut *data;
        *sent += 1;
        let mut attachment = zenoh_ext::ZSerializer::new();
        attachment.serialize(*sent);
        attachment.serialize(source_time);
        attachment.serialize(self.gid);
        publisher.put(payload).attachment(attachment.finish()).wait().map_err(|e| format!("ROS 2: {e}"))
    }
}

/// Reads what waits on one subscription into the queue. A subscription's
/// own buffer is bounded, and a full one stalls the whole Zenoh session
/// (keep-alives too): so a thread empties them all the time, whatever
/// the event loop is busy with, into an unbounded queue.
type Reader = Box<dyn FnMut(&mut Vec<Heard>) + Send>;

/// How often the reading thread looks.
const READ_EVERY: Duration = Duration::from_millis(2);

struct Watched {
    robot: String,
    topic: String,
    alive: bool,
}

impl RosBus {
    pub fn open(domain: u16, listen: &[String], connect: &[String]) -> Result<RosBus, String> {
        let config = super::zenoh_config(listen, connect)?;
        let context = Context::with_options(ContextOptions::new().domain_id(domain).zenoh_config(config))
            .map_err(|e| format!("cannot open the ROS 2 context: {e}"))?;
        let name = format!("dexter_{}", std::process::id());
        let node_name = NodeName::new("/", &name).map_err(|e| format!("ROS node name `{name}`: {e}"))?;
        // No rosout, no parameter services: the fleet's messages only.
        let options = NodeOptions::new().enable_rosout(false).start_parameter_services(false);
        let node =
            context.new_node(node_name, options).map_err(|e| format!("cannot create the ROS node: {e}"))?;
        let readers: Arc<Mutex<Vec<Reader>>> = Arc::new(Mutex::new(Vec::new()));
        let reading = Arc::new(AtomicBool::new(true));
        let (heard_in, heard) = mpsc::channel();
        {
            let (readers, reading) = (readers.clone(), reading.clone());
            std::thread::spawn(move || {
                while reading.load(Ordering::SeqCst) {
                    let mut batch = Vec::new();
                    for read in readers.lock().unwrap_or_else(|p| p.into_inner()).iter_mut() {
                        read(&mut batch);
                    }
                    for heard in batch {
                        let _ = heard_in.send(heard);
                    }
                    std::thread::sleep(READ_EVERY);
                }
            });
        }
        Ok(RosBus {
            context,
            node,
            readers,
            heard,
            reading,
            plans: BTreeMap::new(),
            robots: Vec::new(),
            served: BTreeMap::new(),
        })
    }

    /// Reads `subscription` from now on, each message through `read`.
    fn read<M: DeserializeOwned + 'static>(
        &self,
        subscription: Subscription<M>,
        topic: String,
        mut read: impl FnMut(M) -> Option<Heard> + Send + 'static,
    ) {
        let reader: Reader = Box::new(move |into| drain(&subscription, &topic, into, &mut read));
        self.readers.lock().unwrap_or_else(|p| p.into_inner()).push(reader);
    }

    fn publisher<M: Serialize>(&self, topic: &str, kind: &str) -> Result<Sender<M>, String> {
        let cannot = |e: &dyn std::fmt::Display| format!("cannot publish on `{topic}`: {e}");
        let hash = type_hash::dexter_msgs(kind)?;
        let dds_type = MessageTypeName::new(msgs::PACKAGE, kind).dds_msg_type();
        let session = self.context.session();
        // Every topic here is absolute, so its name is its resolved name.
        let key = format!("{}/{}/{dds_type}/{hash}", self.context.domain_id(), topic.trim_matches('/'));
        let data = session
            .declare_publisher(key.clone())
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(|e| cannot(&e))?;
        // ros2-client's publisher writes the graph entry rmw_zenoh peers read
        // (ids, names, QoS) but with its placeholder hash: the entry is
        // copied with the real hash, and ros2-client's dropped once the
        // copy is up, so the topic is never seen without a publisher.
        let placeholder =
            self.node.create_publisher::<M>(&self.topic(topic, kind)?, None).map_err(|e| cannot(&e))?;
        let gid = placeholder.gid().to_bytes16();
        let mangled = topic.replace('/', "%");
        let own = format!("@ros2_lv/{}/{}/**", self.context.domain_id(), session.zid());
        // The session's own entries answer at once; the limit bounds the
        // wait for remote peers', which are not wanted.
        let entry =
            session.liveliness().get(own).timeout(Duration::from_secs(1)).wait().ok().and_then(|replies| {
                replies.iter().filter_map(|reply| reply.result().ok().map(|s| s.key_expr().to_string())).find(
                    |key| {
                        let chunks: Vec<&str> = key.split('/').collect();
                        chunks.get(5) == Some(&"MP")
                            && chunks.get(9) == Some(&mangled.as_str())
                            && chunks.get(10) == Some(&dds_type.as_str())
                            && chunks.get(11).is_some_and(|h| *h != hash)
                    },
                )
            });
        let corrected = entry.and_then(|entry| {
            let mut chunks: Vec<&str> = entry.split('/').collect();
            chunks[11] = &hash;
            session.liveliness().declare_token(chunks.join("/")).wait().ok()
        });
        let graph = match corrected {
            Some(token) => GraphEntry::Corrected { _token: token },
            None => GraphEntry::Placeholder { _publisher: placeholder },
        };
        Ok(Sender { _graph: graph, gid, data: Mutex::new((data, 0)), key })
    }

    fn subscription<M: DeserializeOwned>(&self, topic: &str, kind: &str) -> Result<Subscription<M>, String> {
        self.node
            .create_subscription(&self.topic(topic, kind)?, None)
            .map_err(|e| format!("cannot subscribe to `{topic}`: {e}"))
    }

    fn topic(&self, topic: &str, kind: &str) -> Result<ros2_client::zenoh::Topic, String> {
        let name = Name::parse(topic).map_err(|e| format!("`{topic}` cannot name a ROS topic: {e}"))?;
        // Reliable and nothing dropped, as the messages are sent: `rmw_zenoh`
        // peers read the QoS from the graph (ros2-client's default is best
        // effort, depth 1).
        let qos = QosProfile::default().reliability_reliable(WhenFull::Block).history(History::KeepAll);
        Ok(self.node.create_topic(&name, MessageTypeName::new(msgs::PACKAGE, kind), &qos))
    }
}

fn robot_topic(mission: &str, robot: &str, leaf: &str) -> String {
    format!("/dexter/{mission}/{robot}/{leaf}")
}

/// Every message waiting on `subscription`, read with `read`; what cannot be
/// read is dropped with the reason.
fn drain<M: DeserializeOwned>(
    subscription: &Subscription<M>,
    topic: &str,
    into: &mut Vec<Heard>,
    read: &mut impl FnMut(M) -> Option<Heard>,
) {
    loop {
        match subscription.try_take() {
            Ok(Some((message, _))) => into.extend(read(message)),
            Ok(None) | Err(ReadError::Closed) => return,
            Err(e) => into.push(Heard::Dropped { on: topic.to_string(), why: e.to_string() }),
        }
    }
}

impl Bus for RosBus {
    fn check_name(&self, what: &str, name: &str) -> Result<(), String> {
        // ros2-client's own rules for one token of a name.
        Name::new("/", name).map(|_| ()).map_err(|_| {
            format!(
                "{what} `{name}` cannot be part of a ROS topic name: letters, digits and single `_`s, not \
                 starting with a digit"
            )
        })
    }

    fn watch_robots(&mut self, mission: &str, robots: &[String]) -> Result<(), String> {
        for robot in robots {
            let topic = robot_topic(mission, robot, "status");
            let status = self.subscription::<msgs::Status>(&topic, "Status")?;
            let (name, on) = (robot.clone(), topic.clone());
            self.read(status, topic.clone(), move |status| match status.to_status() {
                Ok(status) => Some(Heard::Status { robot: name.clone(), on: on.clone(), status }),
                Err(why) => Some(Heard::Dropped { on: on.clone(), why: why.0 }),
            });
            self.robots.push(Watched { robot: robot.clone(), topic, alive: false });
            let plan = self.publisher(&robot_topic(mission, robot, "plan"), "Plan")?;
            self.plans.insert(robot.clone(), plan);
        }
        Ok(())
    }

    fn announcer(&mut self, _mission: &str) -> Result<Announcer, String> {
        let runs = Arc::new(self.publisher::<msgs::Run>(RUN_TOPIC, "Run")?);
        Ok(Arc::new(move |announcement: &RunAnnouncement| {
            runs.publish(&msgs::Run::from_announcement(announcement))
        }))
    }

    fn send_commands(&mut self, _mission: &str, robot: &str, commands: &Commands) -> Result<(), String> {
        let plan = self.plans.get(robot).ok_or_else(|| format!("no plan topic for {robot}"))?;
        plan.publish(&msgs::Plan::from_commands(commands))
    }

    fn watch_runs(&mut self, mission: Option<&str>) -> Result<(), String> {
        let runs = self.subscription::<msgs::Run>(RUN_TOPIC, "Run")?;
        let mission = mission.map(str::to_string);
        self.read(runs, RUN_TOPIC.into(), move |run| match run.to_announcement() {
            Ok(a) if mission.as_ref().is_none_or(|m| *m == a.mission) => Some(Heard::Run(a)),
            Ok(_) => None,
            Err(why) => Some(Heard::Dropped { on: RUN_TOPIC.into(), why: why.0 }),
        });
        Ok(())
    }

    fn serve(&mut self, mission: &str, robot: &str) -> Result<(), String> {
        let id = (mission.to_string(), robot.to_string());
        if !self.served.contains_key(&id) {
            let topic = robot_topic(mission, robot, "plan");
            let plans = self.subscription::<msgs::Plan>(&topic, "Plan")?;
            let (name, on) = (robot.to_string(), topic.clone());
            self.read(plans, topic, move |plan| match plan.to_commands() {
                Ok(commands) => Some(Heard::Commands { robot: name.clone(), commands }),
                Err(why) => Some(Heard::Dropped { on: on.clone(), why: why.0 }),
            });
            self.served.insert(id.clone(), None);
        }
        if self.served[&id].is_none() {
            let status = self.publisher(&robot_topic(mission, robot, "status"), "Status")?;
            self.served.insert(id, Some(status));
        }
        Ok(())
    }

    fn withdraw(&mut self, mission: &str, robot: &str) {
        if let Some(status) = self.served.get_mut(&(mission.to_string(), robot.to_string())) {
            *status = None;
        }
    }

    fn send_status(&mut self, mission: &str, status: &Status) -> Result<(), String> {
        let id = (mission.to_string(), status.robot.clone());
        let Some(Some(publisher)) = self.served.get(&id) else {
            return Err(format!("{} is not served here", status.robot));
        };
        publisher.publish(&msgs::Status::from_status(status))
    }

    fn take(&mut self) -> Vec<Heard> {
        // What arrived, then liveliness changes looked up now (`FleetLink::drain`
        // orders reports before liveliness for every bus).
        let mut heard: Vec<Heard> = self.heard.try_iter().collect();
        for watched in &mut self.robots {
            let alive = self.context.publisher_count(&watched.topic) > 0;
            if alive != watched.alive {
                watched.alive = alive;
                heard.push(Heard::Alive { robot: watched.robot.clone(), alive });
            }
        }
        heard
    }
}

impl Drop for RosBus {
    fn drop(&mut self) {
        self.reading.store(false, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests;
