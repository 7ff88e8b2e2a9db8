//! The fleet on ROS 2 topics, with no ROS install, over either of ROS 2's
//! transports: as `rmw_zenoh` carries them ([`rmw_zenoh`]), or over DDS
//! ([`dds`]), as `rmw_fastrtps` and `rmw_cyclonedds` do. Topics, for a
//! mission `M` and a robot `R`, each of a `dexter_msgs` type
//! (`runtime/fleet/dexter_msgs`, a ROS package a robot's workspace can
//! build):
//! - `/dexter/run` (`Run`): every planner's announcements; an agent filters
//!   by mission;
//! - `/dexter/M/R/plan` (`Plan`): commands to `R`;
//! - `/dexter/M/R/status` (`Status`): `R`'s reports.
//!
//! A robot is alive while its status topic has a publisher in the ROS
//! graph: the agent creates it when it serves the robot (after it
//! subscribes to the robot's plans), and drops it when the robot fails; a
//! process that dies takes it along, as soon as its transport notices
//! (at once over Zenoh, whose session closes with the process; at the end
//! of its participant's lease over DDS).
//!
//! [`RosBus`] is the fleet's side of it and is the same over both: a
//! [`Transport`] only publishes, subscribes and tells which topics have
//! publishers.

pub mod dds;
pub mod msgs;
pub mod rmw_zenoh;
pub mod type_hash;

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver};
use std::time::Duration;

use ros2_client::QosProfile;
use ros2_client::qos::{History, WhenFull};
use serde::Serialize;
use serde::de::DeserializeOwned;

use super::{Announcer, Bus, Heard};
use crate::protocol::{Commands, RunAnnouncement, Status};

/// The topic of every run announcement.
const RUN_TOPIC: &str = "/dexter/run";

/// How a message heard on a topic becomes what the bus heard, if anything.
pub type Read<M> = Box<dyn FnMut(M) -> Option<Heard> + Send>;

/// One topic's publisher.
pub trait Publish<M>: Send + Sync {
    fn publish(&self, message: M) -> Result<(), String>;
}

/// What [`RosBus`] needs of a ROS 2 transport. Every topic is absolute
/// and of a `dexter_msgs` type, `kind` its short name (`Plan`).
pub trait Transport: Send + 'static {
    fn publisher<M: Serialize + Send + 'static>(
        &mut self,
        topic: &str,
        kind: &str,
    ) -> Result<Box<dyn Publish<M>>, String>;
    /// Hears `topic` from now on, each message through `read`, the result
    /// into the bus's queue as it comes; a message that cannot be read is
    /// queued as [`Heard::Dropped`] with the reason.
    fn listen<M: DeserializeOwned + Send + 'static>(
        &mut self,
        topic: &str,
        kind: &str,
        read: Read<M>,
    ) -> Result<(), String>;
    /// Which of `topics` have a publisher of another process in the graph,
    /// in their order: one look at the graph for all of them.
    fn published(&self, topics: &[&str]) -> Vec<bool>;
}

/// The fleet's messages as ROS 2 topics, over the transport `T`.
///
/// The transport is the last field, so its entities (publishers among
/// them) go before it does, while it can still tell the graph they went.
pub struct RosBus<T: Transport> {
    /// What the subscriptions heard, in arrival order: the transport puts it
    /// in from its own threads as it comes, so the queue is never full and
    /// never stalls the network, whatever the event loop is busy with.
    heard: Receiver<Heard>,
    /// The planner's commands out, per robot.
    plans: BTreeMap<String, Box<dyn Publish<msgs::Plan>>>,
    /// The planner's view of each robot's liveliness: its status topic, and
    /// whether a publisher was there at the last look.
    robots: Vec<Watched>,
    /// An agent's robots: whether each is heard, and its status publisher
    /// while it is alive.
    served: BTreeMap<(String, String), Option<StatusOut>>,
    transport: T,
}

/// One robot's status publisher.
type StatusOut = Box<dyn Publish<msgs::Status>>;

/// ROS 2 as `rmw_zenoh` carries it.
pub type ZenohRosBus = RosBus<rmw_zenoh::RmwZenoh>;
/// ROS 2 over DDS.
pub type DdsRosBus = RosBus<dds::Dds>;

struct Watched {
    robot: String,
    topic: String,
    alive: bool,
}

impl ZenohRosBus {
    /// A bus in ROS domain `domain` on a Zenoh session of these endpoints.
    pub fn open(domain: u16, listen: &[String], connect: &[String]) -> Result<ZenohRosBus, String> {
        RosBus::over(|heard| rmw_zenoh::RmwZenoh::open(domain, listen, connect, heard))
    }
}

impl DdsRosBus {
    /// A bus in ROS domain `domain`, its peers found by DDS discovery.
    pub fn open(domain: u16) -> Result<DdsRosBus, String> {
        RosBus::over(|heard| dds::Dds::open(domain, heard))
    }
}

impl<T: Transport> RosBus<T> {
    fn over(open: impl FnOnce(mpsc::Sender<Heard>) -> Result<T, String>) -> Result<RosBus<T>, String> {
        let (heard_in, heard) = mpsc::channel();
        let transport = open(heard_in)?;
        Ok(RosBus { heard, plans: BTreeMap::new(), robots: Vec::new(), served: BTreeMap::new(), transport })
    }

    /// Waits up to `limit` for the next message heard (liveliness is
    /// [`Bus::take`]'s): for a caller that answers each as it comes, as
    /// the fleet benchmark's agents do.
    pub fn next_heard(&mut self, limit: Duration) -> Option<Heard> {
        self.heard.recv_timeout(limit).ok()
    }
}

/// Every topic's QoS: reliable and nothing dropped, as the link needs
/// (commands are numbered, and a gap is a lost plan); peers read it from
/// the graph.
fn topic_qos() -> QosProfile {
    QosProfile::default().reliability_reliable(WhenFull::Block).history(History::KeepAll)
}

/// This process's ROS node: one per bus.
fn node_name() -> Result<ros2_client::NodeName, String> {
    let name = format!("dexter_{}", std::process::id());
    ros2_client::NodeName::new("/", &name).map_err(|e| format!("ROS node name `{name}`: {e}"))
}

/// No rosout, no parameter services: the fleet's messages only.
fn node_options() -> ros2_client::NodeOptions {
    ros2_client::NodeOptions::new().enable_rosout(false).start_parameter_services(false)
}

fn robot_topic(mission: &str, robot: &str, leaf: &str) -> String {
    format!("/dexter/{mission}/{robot}/{leaf}")
}

impl<T: Transport> Bus for RosBus<T> {
    fn check_name(&self, what: &str, name: &str) -> Result<(), String> {
        // ros2-client's own rules for one token of a name.
        ros2_client::Name::new("/", name).map(|_| ()).map_err(|_| {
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
            let read = move |status: msgs::Status| match status.to_status() {
                Ok(status) => Some(Heard::Status { robot: name.clone(), on: on.clone(), status }),
                Err(why) => Some(Heard::Dropped { on: on.clone(), why: why.0 }),
            };
            self.transport.listen(&topic, "Status", Box::new(read))?;
            self.robots.push(Watched { robot: robot.clone(), topic, alive: false });
            let plan = self.transport.publisher(&robot_topic(mission, robot, "plan"), "Plan")?;
            self.plans.insert(robot.clone(), plan);
        }
        Ok(())
    }

    fn announcer(&mut self, _mission: &str) -> Result<Announcer, String> {
        let runs: Arc<dyn Publish<msgs::Run>> = self.transport.publisher(RUN_TOPIC, "Run")?.into();
        Ok(Arc::new(move |announcement: &RunAnnouncement| {
            runs.publish(msgs::Run::from_announcement(announcement))
        }))
    }

    fn send_commands(&mut self, _mission: &str, robot: &str, commands: &Commands) -> Result<(), String> {
        let plan = self.plans.get(robot).ok_or_else(|| format!("no plan topic for {robot}"))?;
        plan.publish(msgs::Plan::from_commands(commands))
    }

    fn watch_runs(&mut self, mission: Option<&str>) -> Result<(), String> {
        let mission = mission.map(str::to_string);
        let read = move |run: msgs::Run| match run.to_announcement() {
            Ok(a) if mission.as_ref().is_none_or(|m| *m == a.mission) => Some(Heard::Run(a)),
            Ok(_) => None,
            Err(why) => Some(Heard::Dropped { on: RUN_TOPIC.into(), why: why.0 }),
        };
        self.transport.listen(RUN_TOPIC, "Run", Box::new(read))
    }

    fn serve(&mut self, mission: &str, robot: &str) -> Result<(), String> {
        let id = (mission.to_string(), robot.to_string());
        if !self.served.contains_key(&id) {
            let topic = robot_topic(mission, robot, "plan");
            let (name, on) = (robot.to_string(), topic.clone());
            let read = move |plan: msgs::Plan| match plan.to_commands() {
                Ok(commands) => Some(Heard::Commands { robot: name.clone(), commands }),
                Err(why) => Some(Heard::Dropped { on: on.clone(), why: why.0 }),
            };
            self.transport.listen(&topic, "Plan", Box::new(read))?;
            self.served.insert(id.clone(), None);
        }
        if self.served[&id].is_none() {
            let status = self.transport.publisher(&robot_topic(mission, robot, "status"), "Status")?;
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
        publisher.publish(msgs::Status::from_status(status))
    }

    fn take(&mut self) -> Vec<Heard> {
        // Liveliness is looked at first and what arrived taken after it, so
        // every report a robot sent before its publisher went is in this
        // batch, ahead of its going (`FleetLink::drain` orders reports before
        // liveliness for every bus). Over DDS the two come by different
        // paths, so a report can still trail its robot's going by a wake-up
        // of the reading thread.
        let topics: Vec<&str> = self.robots.iter().map(|w| w.topic.as_str()).collect();
        let published = self.transport.published(&topics);
        let mut changes = Vec::new();
        for (watched, alive) in self.robots.iter_mut().zip(published) {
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
