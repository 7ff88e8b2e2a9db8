//! The planner's side of the fleet link: a [`World`] whose robots are
//! agents on the network. Commands go out per robot; a step waits for the
//! wall clock to reach the step's simulated time (`pace` simulated seconds
//! per second) and returns what the agents reported meanwhile. A robot
//! whose liveliness token goes, or that reports itself failed, is a
//! failure, once.
//!
//! A real fleet cannot be restored: the link never reports a lost state,
//! and `restore` is refused.

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use dexter_runtime::run::world::{Command, Observations, Saved, World, WorldError};
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::{Sample, SampleKind};

use crate::protocol::{self, Commands, RunAnnouncement, SCHEMA, Status, WireCommand};

/// How often the run is announced, so agents that start late (or a new
/// run after a planner restart) are found.
const ANNOUNCE_EVERY: Duration = Duration::from_millis(500);

/// What the planner's link needs.
pub struct FleetOptions {
    /// The key segment of the mission (`dexter/MISSION/...`).
    pub mission: String,
    pub robots: Vec<String>,
    /// Simulated seconds per wall second (> 0).
    pub pace: f64,
    /// The scenario every agent's world copy starts from.
    pub scenario: serde_json::Value,
    /// How long to wait for every robot's agent before starting without
    /// the missing ones (they fail at time 0).
    pub join_timeout: Duration,
    pub listen: Vec<String>,
    pub connect: Vec<String>,
}

pub struct ZenohFleet {
    session: zenoh::Session,
    announcement: RunAnnouncement,
    last_announced: Instant,
    status: Subscriber<FifoChannelHandler<Sample>>,
    alive: Subscriber<FifoChannelHandler<Sample>>,
    robots: BTreeSet<String>,
    /// Wall time of simulated time 0.
    began: Instant,
    time: f64,
    seq: BTreeMap<String, u64>,
    lost: BTreeSet<String>,
    /// Failures not yet reported in a step (the ones found while joining).
    failures: Vec<String>,
    detected: BTreeSet<String>,
    notes: Vec<String>,
}

impl ZenohFleet {
    /// Opens the session, announces the run and waits (up to the join
    /// timeout) for an agent per robot; `progress` hears who joined.
    pub fn start(options: FleetOptions, progress: &mut dyn FnMut(&str)) -> Result<ZenohFleet, String> {
        if !protocol::valid_mission_name(&options.mission) {
            return Err(format!(
                "`{}` cannot name a mission on the fleet link: letters, digits, `_`, `-` and `.` only",
                options.mission
            ));
        }
        if !(options.pace.is_finite() && options.pace > 0.0) {
            return Err("a fleet runs in real time: --pace must be a positive number".into());
        }
        let session = crate::open_session(&options.listen, &options.connect)?;
        let zerr = |e: zenoh::Error| format!("zenoh: {e}");
        let alive = session
            .liveliness()
            .declare_subscriber(protocol::all_alive_key(&options.mission))
            .history(true)
            .wait()
            .map_err(zerr)?;
        let status =
            session.declare_subscriber(protocol::all_status_key(&options.mission)).wait().map_err(zerr)?;
        let run = format!("{:x}-{:x}", now_ms(), std::process::id());
        let announcement = RunAnnouncement {
            schema: SCHEMA.into(),
            run,
            mission: options.mission.clone(),
            robots: options.robots.clone(),
            pace: options.pace,
            started_ms: None,
            scenario: options.scenario,
        };
        let mut fleet = ZenohFleet {
            session,
            announcement,
            last_announced: Instant::now() - ANNOUNCE_EVERY,
            status,
            alive,
            robots: options.robots.iter().cloned().collect(),
            began: Instant::now(),
            time: 0.0,
            seq: BTreeMap::new(),
            lost: BTreeSet::new(),
            failures: Vec::new(),
            detected: BTreeSet::new(),
            notes: Vec::new(),
        };
        let joined = fleet.join(options.join_timeout, progress)?;
        for robot in &options.robots {
            if !joined.contains(robot) {
                fleet.notes.push(format!("{robot} has no agent on the fleet link: it counts as failed"));
                fleet.lose(robot);
            }
        }
        fleet.began = Instant::now();
        fleet.announcement.started_ms = Some(now_ms());
        fleet.announce(true)?;
        Ok(fleet)
    }

    /// The robots whose tokens appeared before the timeout (or all of them).
    fn join(
        &mut self,
        timeout: Duration,
        progress: &mut dyn FnMut(&str),
    ) -> Result<BTreeSet<String>, String> {
        let deadline = Instant::now() + timeout;
        let mut joined = BTreeSet::new();
        while joined.len() < self.robots.len() {
            self.announce(false)?;
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            let wait = left.min(Duration::from_millis(100));
            let Ok(Some(sample)) = self.alive.recv_timeout(wait) else { continue };
            let Some(robot) = protocol::robot_of(sample.key_expr().as_str()).map(str::to_string) else {
                continue;
            };
            if !self.robots.contains(&robot) {
                self.notes.push(format!("an agent offers `{robot}`, which is not in this fleet: ignored"));
                continue;
            }
            match sample.kind() {
                SampleKind::Put => {
                    if joined.insert(robot.clone()) {
                        progress(&format!("{robot} joined ({}/{})", joined.len(), self.robots.len()));
                    }
                }
                SampleKind::Delete => {
                    joined.remove(&robot);
                }
            }
        }
        Ok(joined)
    }

    fn announce(&mut self, now: bool) -> Result<(), String> {
        if !now && self.last_announced.elapsed() < ANNOUNCE_EVERY {
            return Ok(());
        }
        self.last_announced = Instant::now();
        self.session
            .put(protocol::run_key(&self.announcement.mission), protocol::encode(&self.announcement))
            .wait()
            .map_err(|e| format!("zenoh: cannot announce the run: {e}"))
    }

    fn lose(&mut self, robot: &str) {
        if self.lost.insert(robot.to_string()) {
            self.failures.push(robot.to_string());
        }
    }

    /// The run id of this planner start.
    pub fn run_id(&self) -> &str {
        &self.announcement.run
    }

    /// What came since the last step. Reports first: a robot that says it
    /// failed then drops its token, which is no news.
    fn drain(&mut self, into: &mut Observations, poses: &mut BTreeMap<String, [f64; 2]>) {
        while let Ok(Some(sample)) = self.status.try_recv() {
            let key = sample.key_expr().as_str().to_string();
            let status: Status = match protocol::decode(&sample.payload().to_bytes()) {
                Ok(status) => status,
                Err(why) => {
                    self.notes.push(format!("dropped a message on `{key}`: {why}"));
                    continue;
                }
            };
            if status.run != self.announcement.run {
                continue; // an agent still on an earlier run
            }
            if protocol::robot_of(&key) != Some(status.robot.as_str()) || !self.robots.contains(&status.robot)
            {
                self.notes.push(format!("dropped a message on `{key}`: it is about `{}`", status.robot));
                continue;
            }
            if self.lost.contains(&status.robot) {
                continue;
            }
            poses.insert(status.robot.clone(), status.pose);
            into.subtasks.extend(status.subtasks.iter().map(|s| s.to_status(&status.robot)));
            for d in &status.detections {
                // Every agent's copy of the world sees what the operator
                // reports; the fleet reports a feature once.
                if self.detected.insert(d.id.clone()) {
                    into.detections.push(d.to_detection());
                }
            }
            if let Some(why) = &status.refused {
                self.notes.push(format!("{} refused a command: {why}", status.robot));
            }
            if status.failed {
                self.lose(&status.robot);
            }
        }
        while let Ok(Some(sample)) = self.alive.try_recv() {
            let Some(robot) = protocol::robot_of(sample.key_expr().as_str()).map(str::to_string) else {
                continue;
            };
            if !self.robots.contains(&robot) {
                continue;
            }
            match sample.kind() {
                SampleKind::Delete => {
                    if !self.lost.contains(&robot) {
                        self.notes
                            .push(format!("{robot}'s agent is gone (its liveliness token was dropped)"));
                    }
                    self.lose(&robot);
                }
                SampleKind::Put if self.lost.contains(&robot) => self
                    .notes
                    .push(format!("{robot}'s agent is back, but a robot lost stays out of this run")),
                SampleKind::Put => {}
            }
        }
    }
}

impl World for ZenohFleet {
    fn apply(&mut self, commands: &[Command]) -> Result<(), WorldError> {
        let mut by_robot: BTreeMap<&str, Vec<WireCommand>> = BTreeMap::new();
        for command in commands {
            if !self.robots.contains(&command.robot) {
                return Err(WorldError::Refused(format!("no robot `{}` in the fleet", command.robot)));
            }
            if self.lost.contains(&command.robot) {
                continue;
            }
            by_robot.entry(&command.robot).or_default().push(WireCommand::from_command(command));
        }
        for (robot, commands) in by_robot {
            let seq = self.seq.entry(robot.to_string()).or_default();
            *seq += 1;
            let message = Commands {
                schema: SCHEMA.into(),
                run: self.announcement.run.clone(),
                seq: *seq,
                time: self.time,
                commands,
            };
            self.session
                .put(protocol::commands_key(&self.announcement.mission, robot), protocol::encode(&message))
                .wait()
                .map_err(|e| WorldError::Lost(format!("zenoh: {e}")))?;
        }
        Ok(())
    }

    fn step(&mut self, dt: f64) -> Result<Observations, WorldError> {
        let target = self.time + dt;
        let due = self.began + Duration::from_secs_f64(target / self.announcement.pace);
        // Announce while waiting, so agents joining late catch up.
        loop {
            let now = Instant::now();
            if now >= due {
                break;
            }
            std::thread::sleep((due - now).min(ANNOUNCE_EVERY));
            let _ = self.announce(false);
        }
        self.time = target;
        let mut observations = Observations { time: target, ..Observations::default() };
        let mut poses = BTreeMap::new();
        self.drain(&mut observations, &mut poses);
        observations.poses = poses.into_iter().collect();
        observations.failures = std::mem::take(&mut self.failures);
        Ok(observations)
    }

    fn save(&mut self) -> Result<Saved, WorldError> {
        Ok(Saved { version: SCHEMA.into(), data: Vec::new() })
    }

    fn restore(&mut self, _saved: &Saved) -> Result<(), WorldError> {
        Err(WorldError::Refused("a fleet on the network cannot be restored".into()))
    }

    fn maintain(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notes)
    }
}

pub(crate) fn now_ms() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
}
