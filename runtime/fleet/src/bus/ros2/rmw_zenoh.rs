//! ROS 2 as `rmw_zenoh` carries it: its key expressions, CDR payloads,
//! attachments and graph tokens, over `ros2-client`'s Zenoh session.
//!
//! A C++ or Python node hears a topic on the key with its type's REP-2016
//! hash. `ros2-client` 0.12 knows that hash for a few built-in types only
//! and puts a placeholder in the keys and graph entries of the others, so
//! the data goes through publishers ([`Sender`]) and subscribers of our own,
//! on the key with the hash computed from our `.msg` files ([`type_hash`])
//! (subscribers take any hash), and `ros2-client` makes only the graph
//! entries, which are declared again under the real hash.

use std::marker::PhantomData;
use std::sync::Mutex;
use std::sync::mpsc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use byteorder::LittleEndian;
use ros2_client::zenoh::{Context, ContextOptions, Node};
use ros2_client::{MessageTypeName, Name};
use serde::Serialize;
use serde::de::DeserializeOwned;
use zenoh::Wait;
use zenoh::qos::CongestionControl;

use super::{Publish, Read, Transport, msgs, type_hash};
use crate::bus::Heard;

pub struct RmwZenoh {
    /// Kept for the graph: the publishers it has discovered.
    context: Context,
    node: Node,
    /// Where the subscriptions put what they hear, from Zenoh's threads.
    heard: mpsc::Sender<Heard>,
    subscriptions: Vec<Listener>,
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

impl<M: Serialize + Send> Publish<M> for Sender<M> {
    fn publish(&self, message: M) -> Result<(), String> {
        let mut payload = vec![0, 1, 0, 0]; // the CDR header: plain, little-endian
        payload.extend(
            cdr_encoding::to_vec::<M, LittleEndian>(&message).map_err(|e| format!("ROS 2 encoding: {e}"))?,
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

impl RmwZenoh {
    pub(super) fn open(
        domain: u16,
        listen: &[String],
        connect: &[String],
        heard: mpsc::Sender<Heard>,
    ) -> Result<RmwZenoh, String> {
        let config = crate::bus::zenoh_config(listen, connect)?;
        let context = Context::with_options(ContextOptions::new().domain_id(domain).zenoh_config(config))
            .map_err(|e| format!("cannot open the ROS 2 context: {e}"))?;
        let node = context
            .new_node(super::node_name()?, super::node_options())
            .map_err(|e| format!("cannot create the ROS node: {e}"))?;
        Ok(RmwZenoh { context, node, heard, subscriptions: Vec::new() })
    }
}

impl Transport for RmwZenoh {
    fn listen<M: DeserializeOwned + Send + 'static>(
        &mut self,
        topic: &str,
        kind: &str,
        read: Read<M>,
    ) -> Result<(), String> {
        let cannot = |e: &dyn std::fmt::Display| format!("cannot subscribe to `{topic}`: {e}");
        let dds_type = MessageTypeName::new(msgs::PACKAGE, kind).dds_msg_type();
        let hash = type_hash::dexter_msgs(kind)?;
        let key = format!("{}/{}/{dds_type}/*", self.context.domain_id(), topic.trim_matches('/'));
        let (heard, on, read, ours) = (self.heard.clone(), topic.to_string(), Mutex::new(read), hash.clone());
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

    fn publisher<M: Serialize + Send + 'static>(
        &mut self,
        topic: &str,
        kind: &str,
    ) -> Result<Box<dyn Publish<M>>, String> {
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
        Ok(Box::new(Sender { _graph: graph, gid, data: Mutex::new((data, 0)), message: PhantomData }))
    }

    fn published(&self, topics: &[&str]) -> Vec<bool> {
        topics.iter().map(|topic| self.context.publisher_count(topic) > 0).collect()
    }
}

impl RmwZenoh {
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
        Ok(self.node.create_topic(&name, MessageTypeName::new(msgs::PACKAGE, kind), &super::topic_qos()))
    }
}

/// A CDR payload read as `M`: the header says the byte order.
pub(super) fn from_cdr<M: DeserializeOwned>(bytes: &[u8]) -> Result<M, String> {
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
