//! The fleet on ROS 2, without a ROS install, as `rmw_zenoh` carries it:
//! its key expressions, CDR payloads, attachments and graph tokens, over
//! `ros2-client`'s Zenoh session. Topics, for a mission `M` and a robot
//! `R`, each of a `dexter_msgs` type (`runtime/fleet/dexter_msgs`, a ROS
//! package a robot's workspace can build):
//! - `/dexter/run` (`Run`): every planner's announcements; an agent filters
//!   by mission;
//! - `/dexter/M/R/plan` (`Plan`): commands to `R`;
//! - `/dexter/M/R/status` (`Status`): `R`'s reports.
//!
//! A robot is alive while its status topic has a publisher in the ROS
//! graph: the agent creates it when it serves the robot (after it
//! subscribes to the robot's plans), and drops it when the robot fails; a
//! process that dies takes it along, as
//! `rmw_zenoh` drops a dead session's tokens.
//!
//! A C++ or Python node hears a topic on the key with its type's REP-2016
//! hash. `ros2-client` 0.12 knows that hash for a few built-in types only
//! and puts a placeholder in the keys and graph entries of the others, so
//! the data goes through publishers ([`Sender`]) and subscribers of our own,
//! on the key with the hash computed from our `.msg` files ([`type_hash`])
//! (subscribers take any hash), and `ros2-client` makes only the graph
//! entries, which are declared again under the real hash.

pub mod msgs;
pub mod type_hash;

use std::collections::BTreeMap;
use std::marker::PhantomData;
use std::sync::mpsc::{self, Receiver};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use byteorder::LittleEndian;
use ros2_client::qos::{History, WhenFull};
use ros2_client::zenoh::{Context, ContextOptions, Node};
use ros2_client::{MessageTypeName, Name, NodeName, NodeOptions, QosProfile};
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
    /// What the subscriptions heard, in arrival order: they put it in
    /// from Zenoh's threads as it comes, so the queue is never full and
    /// never stalls the session (keep-alives too), whatever the event
    /// loop is busy with.
    heard_in: mpsc::Sender<Heard>,
    heard: Receiver<Heard>,
    subscriptions: Vec<Listener>,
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
    _graph: GraphEntry,
    gid: [u8; 16],
    /// The data publisher, and how many messages it sent: locked for a
    /// whole send, so the announcer's two threads number in sending order.
    data: Mutex<(zenoh::pubsub::Publisher<'static>, i64)>,
    message: PhantomData<fn(&M)>,
}

/// A publisher's or a subscription's entry in the ROS graph (robot
/// liveliness is read from it), kept for as long as it lives.
type GraphEntry = zenoh::liveliness::LivelinessToken;

/// The hash `ros2-client` peers put in their keys: heard like ours.
const PLACEHOLDER_HASH: &str = "RIHS01_0000000000000000000000000000000000000000000000000000000000000000";

/// A subscription as `rmw_zenoh` peers reach it: on the topic's key with
/// any hash, and in the graph under ours.
struct Listener {
    _subscriber: zenoh::pubsub::Subscriber<()>,
    _graph: GraphEntry,
}

impl<M: Serialize> Sender<M> {
    /// The key its messages go out on.
    pub fn key(&self) -> String {
        self.data.lock().unwrap_or_else(|p| p.into_inner()).0.key_expr().to_string()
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
        let (heard_in, heard) = mpsc::channel();
        Ok(RosBus {
            context,
            node,
            heard_in,
            heard,
            subscriptions: Vec::new(),
            plans: BTreeMap::new(),
            robots: Vec::new(),
            served: BTreeMap::new(),
        })
    }

    /// Waits up to `limit` for the next message heard (liveliness is
    /// [`Bus::take`]'s): for a caller that answers each as it comes, as
    /// the fleet benchmark's agents do.
    pub fn next_heard(&mut self, limit: Duration) -> Option<Heard> {
        self.heard.recv_timeout(limit).ok()
    }

    /// Hears `topic`, of `dexter_msgs/msg/{kind}`, from now on, each message
    /// through `read`; what cannot be read is dropped with the reason.
    fn listen<M: DeserializeOwned + 'static>(
        &mut self,
        topic: &str,
        kind: &str,
        read: impl FnMut(M) -> Option<Heard> + Send + 'static,
    ) -> Result<(), String> {
        let cannot = |e: &dyn std::fmt::Display| format!("cannot subscribe to `{topic}`: {e}");
        let dds_type = MessageTypeName::new(msgs::PACKAGE, kind).dds_msg_type();
        let hash = type_hash::dexter_msgs(kind)?;
        let key = format!("{}/{}/{dds_type}/*", self.context.domain_id(), topic.trim_matches('/'));
        let (heard, on, read, ours) =
            (self.heard_in.clone(), topic.to_string(), Mutex::new(read), hash.clone());
        let subscriber = self
            .context
            .session()
            .declare_subscriber(key)
            .callback(move |sample| {
                // Another hash is another version of the type: its bytes could
                // read as ours and mean something else.
                let theirs = sample.key_expr().as_str().rsplit('/').next().unwrap_or_default();
                let heard_now = if theirs != ours && theirs != PLACEHOLDER_HASH {
                    Some(Heard::Dropped {
                        on: on.clone(),
                        why: format!(
                            "type hash {theirs}, ours is {ours}: the sender's dexter_msgs is another version"
                        ),
                    })
                } else {
                    match from_cdr::<M>(&sample.payload().to_bytes()) {
                        Ok(message) => (read.lock().unwrap_or_else(|p| p.into_inner()))(message),
                        Err(why) => Some(Heard::Dropped { on: on.clone(), why }),
                    }
                };
                if let Some(h) = heard_now {
                    let _ = heard.send(h);
                }
            })
            .wait()
            .map_err(|e| cannot(&e))?;
        let placeholder =
            self.node.create_subscription::<M>(&self.topic(topic, kind)?, None).map_err(|e| cannot(&e))?;
        let (graph, _) = self.graph_entry("MS", topic, &dds_type, &hash, placeholder)?;
        self.subscriptions.push(Listener { _subscriber: subscriber, _graph: graph });
        Ok(())
    }

    fn publisher<M: Serialize + 'static>(&self, topic: &str, kind: &str) -> Result<Sender<M>, String> {
        let cannot = |e: &dyn std::fmt::Display| format!("cannot publish on `{topic}`: {e}");
        let hash = type_hash::dexter_msgs(kind)?;
        let dds_type = MessageTypeName::new(msgs::PACKAGE, kind).dds_msg_type();
        let session = self.context.session();
        // Every topic here is absolute, so its name is its resolved name.
        let key = format!("{}/{}/{dds_type}/{hash}", self.context.domain_id(), topic.trim_matches('/'));
        let data = session
            .declare_publisher(key)
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(|e| cannot(&e))?;
        let placeholder =
            self.node.create_publisher::<M>(&self.topic(topic, kind)?, None).map_err(|e| cannot(&e))?;
        let (graph, gid) = self.graph_entry("MP", topic, &dds_type, &hash, placeholder)?;
        Ok(Sender { _graph: graph, gid, data: Mutex::new((data, 0)), message: PhantomData })
    }

    /// The graph entry of `entity`, a `ros2-client` publisher (`MP`) or
    /// subscription (`MS`) on `topic` of type `dds_type`, under `hash`, and
    /// its gid. ros2-client writes the
    /// entry `rmw_zenoh` peers read (ids, names, QoS) but with its
    /// placeholder hash: the entry is found among the session's own and
    /// declared again with the real hash, and `entity` dropped once the
    /// copy is up, so the topic is never seen without it.
    fn graph_entry(
        &self,
        code: &str,
        topic: &str,
        dds_type: &str,
        hash: &str,
        entity: impl Send,
    ) -> Result<(GraphEntry, [u8; 16]), String> {
        let session = self.context.session();
        let lost = |why: String| format!("cannot put `{topic}` in the ROS graph under its type hash: {why}");
        // This session's entries of this kind on this topic only: a few, each
        // answered at once (a wide query's answers fill the reply channel
        // before it is read, and the session waits on it for good).
        let query = format!(
            "@ros2_lv/{}/{}/*/*/{code}/*/*/*/{}/{dds_type}/*/*",
            self.context.domain_id(),
            session.zid(),
            topic.replace('/', "%")
        );
        let replies = session
            .liveliness()
            .get(query)
            .timeout(Duration::from_secs(1))
            .wait()
            .map_err(|e| lost(e.to_string()))?;
        // ros2-client's newest entity there, the one just made: entity ids
        // only grow within a node.
        let newest = replies
            .iter()
            .filter_map(|reply| reply.result().ok().map(|s| s.key_expr().to_string()))
            .filter(|key| key.split('/').nth(11).is_some_and(|h| h != hash))
            .max_by_key(|key| key.split('/').nth(4).and_then(|id| id.parse::<u64>().ok()))
            .ok_or_else(|| lost("ros2-client's entry was not found".into()))?;
        let mut chunks: Vec<&str> = newest.split('/').collect();
        chunks[11] = hash;
        let key = chunks.join("/");
        let token =
            session.liveliness().declare_token(key.clone()).wait().map_err(|e| lost(e.to_string()))?;
        drop(entity);
        // rmw_zenoh names an entity by the XXH3 hash of its entry.
        Ok((token, xxhash_rust::xxh3::xxh3_128(key.as_bytes()).to_le_bytes()))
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

/// A CDR payload read as `M`: the header says the byte order.
fn from_cdr<M: DeserializeOwned>(bytes: &[u8]) -> Result<M, String> {
    let (Some(header), Some(body)) = (bytes.get(..2), bytes.get(4..)) else {
        return Err("CDR deserialization: no CDR header".into());
    };
    let read = match header {
        [0, 1] => cdr_encoding::from_bytes::<M, LittleEndian>(body),
        [0, 0] => cdr_encoding::from_bytes::<M, byteorder::BigEndian>(body),
        other => return Err(format!("CDR deserialization: encapsulation {other:02x?} is not plain CDR")),
    };
    read.map(|(message, _)| message).map_err(|e| format!("CDR deserialization: {e}"))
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
            let (name, on) = (robot.clone(), topic.clone());
            self.listen(&topic, "Status", move |status: msgs::Status| match status.to_status() {
                Ok(status) => Some(Heard::Status { robot: name.clone(), on: on.clone(), status }),
                Err(why) => Some(Heard::Dropped { on: on.clone(), why: why.0 }),
            })?;
            self.robots.push(Watched { robot: robot.clone(), topic, alive: false });
            let plan = self.publisher::<msgs::Plan>(&robot_topic(mission, robot, "plan"), "Plan")?;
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
        let mission = mission.map(str::to_string);
        self.listen(RUN_TOPIC, "Run", move |run: msgs::Run| match run.to_announcement() {
            Ok(a) if mission.as_ref().is_none_or(|m| *m == a.mission) => Some(Heard::Run(a)),
            Ok(_) => None,
            Err(why) => Some(Heard::Dropped { on: RUN_TOPIC.into(), why: why.0 }),
        })
    }

    fn serve(&mut self, mission: &str, robot: &str) -> Result<(), String> {
        let id = (mission.to_string(), robot.to_string());
        if !self.served.contains_key(&id) {
            let topic = robot_topic(mission, robot, "plan");
            let (name, on) = (robot.to_string(), topic.clone());
            self.listen(&topic, "Plan", move |plan: msgs::Plan| match plan.to_commands() {
                Ok(commands) => Some(Heard::Commands { robot: name.clone(), commands }),
                Err(why) => Some(Heard::Dropped { on: on.clone(), why: why.0 }),
            })?;
            self.served.insert(id.clone(), None);
        }
        if self.served[&id].is_none() {
            let status = self.publisher::<msgs::Status>(&robot_topic(mission, robot, "status"), "Status")?;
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
        // Liveliness is looked at first and what arrived taken after it, so
        // every report a robot sent before its publisher went is in this
        // batch, ahead of its going (`FleetLink::drain` orders reports before
        // liveliness for every bus).
        let mut changes = Vec::new();
        for watched in &mut self.robots {
            let alive = self.context.publisher_count(&watched.topic) > 0;
            if alive != watched.alive {
                watched.alive = alive;
                changes.push(Heard::Alive { robot: watched.robot.clone(), alive });
            }
        }
        let mut heard: Vec<Heard> = self.heard.try_iter().collect();
        heard.extend(changes);
        heard
    }
}

#[cfg(test)]
mod tests;
