//! ROS 2 over DDS, as `rmw_fastrtps` and `rmw_cyclonedds` speak it: RTPS
//! over UDP through `ros2-client`'s DDS participant (RustDDS). Peers find
//! each other by SPDP discovery in the ROS domain: by multicast where the
//! network has it, and on the same host also at the domain's well-known
//! ports on 127.0.0.1, so no endpoints are configured.
//!
//! A robot's status publisher leaves the graph when its agent drops it
//! (DDS announces that at once) or when the agent's participant is no
//! longer heard for its lease (RustDDS peers ask 50 s, Fast DDS 20 s,
//! Cyclone 10 s): a killed agent's robots are lost that much later than
//! over Zenoh.
//!
//! Subscriptions are read by one thread of the bus's, woken by RustDDS
//! when data comes, which moves each message into the bus's queue at
//! once, so the event loop never holds the network back.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::mio1::event::Source;
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Registry, Token, Waker};
use ros2_client::dds::{Context, ContextOptions, Node, Publisher, Subscription};
use ros2_client::{MessageTypeName, Name};
use serde::Serialize;
use serde::de::DeserializeOwned;

use super::{Publish, Read, Transport, msgs};
use crate::bus::Heard;

/// Fields drop in this order: the subscriptions with their thread, the
/// node, and last the participant every entity is made from.
pub struct Dds {
    reading: Reading,
    node: Node,
    heard: mpsc::Sender<Heard>,
    context: Context,
}

impl Dds {
    pub(super) fn open(domain: u16, heard: mpsc::Sender<Heard>) -> Result<Dds, String> {
        let context = Context::with_options(ContextOptions::new().domain_id(domain))
            .map_err(|e| format!("cannot join ROS domain {domain} over DDS: {e}"))?;
        let node = context
            .new_node(super::node_name()?, super::node_options())
            .map_err(|e| format!("cannot create the ROS node: {e}"))?;
        Ok(Dds { reading: Reading::start(heard.clone())?, node, heard, context })
    }

    fn topic(&self, topic: &str, kind: &str) -> Result<ros2_client::dds::rustdds::Topic, String> {
        let name = Name::parse(topic).map_err(|e| format!("`{topic}` cannot name a ROS topic: {e}"))?;
        self.node
            .create_topic(&name, MessageTypeName::new(msgs::PACKAGE, kind), &super::topic_qos())
            .map_err(|e| format!("cannot make the topic `{topic}`: {e}"))
    }
}

/// A DDS writer, locked for each write: the announcer's two threads share it.
struct DdsPublisher<M: Serialize>(Mutex<Publisher<M>>);

impl<M: Serialize + Send> Publish<M> for DdsPublisher<M> {
    fn publish(&self, message: M) -> Result<(), String> {
        let publisher = self.0.lock().unwrap_or_else(|p| p.into_inner());
        publisher.publish(message).map_err(|e| format!("ROS 2 over DDS: {e}"))
    }
}

impl Transport for Dds {
    fn publisher<M: Serialize + Send + 'static>(
        &mut self,
        topic: &str,
        kind: &str,
    ) -> Result<Box<dyn Publish<M>>, String> {
        let topic_of = self.topic(topic, kind)?;
        let publisher = self
            .node
            .create_publisher::<M>(&topic_of, None)
            .map_err(|e| format!("cannot publish on `{topic}`: {e}"))?;
        Ok(Box::new(DdsPublisher(Mutex::new(publisher))))
    }

    fn listen<M: DeserializeOwned + Send + 'static>(
        &mut self,
        topic: &str,
        kind: &str,
        mut read: Read<M>,
    ) -> Result<(), String> {
        let topic_of = self.topic(topic, kind)?;
        let cannot = |e: &dyn std::fmt::Display| format!("cannot subscribe to `{topic}`: {e}");
        let mut subscription: Subscription<M> =
            self.node.create_subscription(&topic_of, None).map_err(|e| cannot(&e))?;
        let token = self.reading.register(&mut subscription).map_err(|e| cannot(&e))?;
        let (heard, on) = (self.heard.clone(), topic.to_string());
        let drain = move || {
            use ros2_client::ReadError;
            loop {
                let heard_now = match subscription.take() {
                    Ok(None) => return,
                    Ok(Some((message, _))) => read(message),
                    // The reader has moved past it.
                    Err(ReadError::Deserialization { reason }) => {
                        Some(Heard::Dropped { on: on.clone(), why: deserialization(&reason) })
                    }
                    Err(other) => {
                        let _ = heard.send(Heard::Dropped { on: on.clone(), why: format!("DDS: {other}") });
                        return;
                    }
                };
                if let Some(h) = heard_now {
                    let _ = heard.send(h);
                }
            }
        };
        self.reading.add(token, Box::new(drain));
        Ok(())
    }

    fn published(&self, topics: &[&str]) -> Vec<bool> {
        // One copy of the discovered writers for every topic: it is taken
        // under the participant's locks, and a planner looks at each step.
        let writers: std::collections::BTreeSet<String> = self
            .context
            .domain_participant()
            .discovered_writers()
            .into_iter()
            .map(|w| w.publication_topic_data.topic_name)
            .collect();
        topics.iter().map(|topic| writers.contains(&dds_topic_name(topic))).collect()
    }
}

/// The DDS name of the ROS topic `topic`, as ROS 2 mangles it.
fn dds_topic_name(topic: &str) -> String {
    format!("rt/{}", topic.trim_start_matches('/'))
}

/// RustDDS's reason a sample could not be read, without the topic and type
/// it appends (the log line names the topic).
fn deserialization(reason: &str) -> String {
    let cause = reason.split(", , Topic = ").next().unwrap_or(reason);
    format!("CDR deserialization: {}", cause.trim_start_matches("Failed to deserialize sample bytes: "))
}

/// What the reading thread keeps of a subscription: a way to take all it
/// has, which owns it.
type Drain = Box<dyn FnMut() + Send>;

/// The thread that reads every subscription of a bus, and how to reach it.
struct Reading {
    registry: Registry,
    waker: Arc<Waker>,
    next: usize,
    new: mpsc::Sender<(Token, Drain)>,
    stopping: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

const WAKE: Token = Token(0);

/// Every subscription is swept this often as well, whatever wakes the
/// thread, so a wake-up RustDDS did not give delays data no longer.
const SWEEP: Duration = Duration::from_millis(500);

impl Reading {
    /// Starts the thread; it says on `heard` if it has to stop.
    fn start(heard: mpsc::Sender<Heard>) -> Result<Reading, String> {
        let cannot = |e: std::io::Error| format!("cannot start reading DDS: {e}");
        let mut poll = Poll::new().map_err(cannot)?;
        let registry = poll.registry().try_clone().map_err(cannot)?;
        let waker = Arc::new(Waker::new(poll.registry(), WAKE).map_err(cannot)?);
        let (new, added) = mpsc::channel::<(Token, Drain)>();
        let stopping = Arc::new(AtomicBool::new(false));
        let stopped = stopping.clone();
        let thread = std::thread::Builder::new()
            .name("dds-reading".into())
            .spawn(move || {
                let mut drains: BTreeMap<Token, Drain> = BTreeMap::new();
                let mut events = Events::with_capacity(256);
                let mut swept = Instant::now();
                while !stopped.load(Ordering::SeqCst) {
                    if let Err(e) = poll.poll(&mut events, Some(SWEEP))
                        && e.kind() != std::io::ErrorKind::Interrupted
                    {
                        let why = format!("DDS subscriptions are no longer read: {e}");
                        let _ = heard.send(Heard::Dropped { on: "ROS 2 over DDS".into(), why });
                        return;
                    }
                    // Data that came before it was registered, too.
                    for (token, mut drain) in added.try_iter() {
                        drain();
                        drains.insert(token, drain);
                    }
                    if swept.elapsed() >= SWEEP {
                        drains.values_mut().for_each(|drain| drain());
                        swept = Instant::now();
                    }
                    for event in &events {
                        if let Some(drain) = drains.get_mut(&event.token()) {
                            drain();
                        }
                    }
                }
            })
            .map_err(cannot)?;
        Ok(Reading { registry, waker, next: 1, new, stopping, thread: Some(thread) })
    }

    /// A token for `subscription`, which wakes the thread when data comes.
    fn register(&mut self, subscription: &mut impl Source) -> std::io::Result<Token> {
        let token = Token(self.next);
        self.registry.register(subscription, token, Interest::READABLE)?;
        self.next += 1;
        Ok(token)
    }

    /// Reads the subscription behind `token` from now on, through `drain`.
    fn add(&self, token: Token, drain: Drain) {
        // Only a thread gone (it ends with the bus) refuses it.
        if self.new.send((token, drain)).is_ok() {
            let _ = self.waker.wake();
        }
    }
}

impl Drop for Reading {
    fn drop(&mut self) {
        self.stopping.store(true, Ordering::SeqCst);
        let _ = self.waker.wake();
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}
