//! The planner's side of the fleet link: a [`World`] whose robots are
//! agents on the network, reached through a [`Bus`] (dexter's own Zenoh
//! keys, or ROS 2 topics). Commands go out per robot, numbered, never
//! dropped under congestion; a step waits for the wall clock to reach the
//! step's simulated time (`pace` simulated seconds per second) and returns
//! what the agents reported meanwhile. A robot whose liveliness token goes,
//! or that reports itself failed, is a failure, once.
//!
//! The run is announced from a thread of its own every half second, so a
//! planner busy planning is not taken for gone; simulated time starts at
//! the first step (after the first plan), and a planner that fell behind
//! the wall clock jumps to it rather than replaying the steps it missed.
//! Dropping the link announces the end, so agents stop their robots.
//!
//! A real fleet cannot be restored: the link never reports a lost state,
//! and `restore` is refused.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use dexter_runtime::run::world::{Command, Observations, Saved, World, WorldError};

use crate::bus::{self, Announcer, Bus, Heard, Middleware};
use crate::protocol::{Commands, RunAnnouncement, SCHEMA, Status, WireCommand};

/// How often the run is announced.
pub const ANNOUNCE_EVERY: Duration = Duration::from_millis(500);
/// The same complaint about one key is logged at most this often.
const NOTE_EVERY: Duration = Duration::from_secs(10);

/// What the planner's link needs.
pub struct FleetOptions {
    /// The key segment of the mission (`dexter/MISSION/...`).
    pub mission: String,
    pub robots: Vec<String>,
    /// Simulated seconds per wall second (0.001 to 1e6).
    pub pace: f64,
    /// The scenario every agent's world copy starts from.
    pub scenario: serde_json::Value,
    /// How long to wait for every robot's agent before starting without
    /// the missing ones (they fail at time 0); at most a day.
    pub join_timeout: Duration,
    pub middleware: Middleware,
    pub listen: Vec<String>,
    pub connect: Vec<String>,
}

pub struct FleetLink {
    bus: Box<dyn Bus>,
    announce: Announcer,
    announcement: Arc<Mutex<RunAnnouncement>>,
    announcing: Arc<AtomicBool>,
    mission: String,
    run: String,
    pace: f64,
    robots: BTreeSet<String>,
    /// Wall time of simulated time 0, from the first step.
    began: Option<Instant>,
    time: f64,
    seq: BTreeMap<String, u64>,
    lost: BTreeSet<String>,
    /// Failures not yet reported in a step (the ones found while joining).
    failures: Vec<String>,
    detected: BTreeSet<String>,
    /// The agent speaking for each robot.
    agents: BTreeMap<String, String>,
    notes: Vec<String>,
    noted: BTreeMap<String, Instant>,
}

impl FleetLink {
    /// Opens the session, announces the run and waits (up to the join
    /// timeout) for an agent per robot; `progress` hears who joined.
    pub fn start(options: FleetOptions, progress: &mut dyn FnMut(&str)) -> Result<FleetLink, String> {
        if !(options.pace.is_finite() && (1e-3..=1e6).contains(&options.pace)) {
            return Err("a fleet runs in real time: --pace must be between 0.001 and 1000000".into());
        }
        if options.join_timeout > Duration::from_secs(86_400) {
            return Err("--join-timeout is at most a day (86400 s)".into());
        }
        let mut bus = bus::open(&options.middleware, &options.listen, &options.connect)?;
        bus.check_name("mission", &options.mission)?;
        for robot in &options.robots {
            bus.check_name("robot", robot)?;
        }
        bus.watch_robots(&options.mission, &options.robots)?;
        let announce = bus.announcer(&options.mission)?;
        let run = format!("{:x}-{:x}", now_ms(), std::process::id());
        let announcement = Arc::new(Mutex::new(RunAnnouncement {
            schema: SCHEMA.into(),
            run: run.clone(),
            mission: options.mission.clone(),
            robots: options.robots.clone(),
            pace: options.pace,
            started_ms: None,
            scenario: options.scenario,
            ended: false,
        }));
        let announcing = Arc::new(AtomicBool::new(true));
        spawn_announcer(announce.clone(), announcement.clone(), announcing.clone());
        let mut fleet = FleetLink {
            bus,
            announce,
            announcement,
            announcing,
            mission: options.mission.clone(),
            run,
            pace: options.pace,
            robots: options.robots.iter().cloned().collect(),
            began: None,
            time: 0.0,
            seq: BTreeMap::new(),
            lost: BTreeSet::new(),
            failures: Vec::new(),
            detected: BTreeSet::new(),
            agents: BTreeMap::new(),
            notes: Vec::new(),
            noted: BTreeMap::new(),
        };
        let joined = fleet.join(options.join_timeout, progress);
        for robot in &options.robots {
            if !joined.contains(robot) {
                fleet.notes.push(format!("{robot} has no agent on the fleet link: it counts as failed"));
                fleet.lose(robot);
            }
        }
        Ok(fleet)
    }

    /// The robots that joined before the timeout: a token, and a report
    /// on this run (so the agent will take this run's commands).
    fn join(&mut self, timeout: Duration, progress: &mut dyn FnMut(&str)) -> BTreeSet<String> {
        let deadline = Instant::now() + timeout;
        let (mut tokens, mut on_run, mut joined) = (BTreeSet::new(), BTreeSet::new(), BTreeSet::new());
        while joined.len() < self.robots.len() {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            std::thread::sleep(left.min(Duration::from_millis(10)));
            for heard in self.bus.take() {
                match heard {
                    Heard::Alive { robot, .. } if !self.robots.contains(&robot) => {
                        let message =
                            format!("an agent offers `{robot}`, which is not in this fleet: ignored");
                        self.note(&robot, message);
                    }
                    Heard::Alive { robot, alive: true } => {
                        tokens.insert(robot);
                    }
                    Heard::Alive { robot, alive: false } => {
                        tokens.remove(&robot);
                    }
                    Heard::Status { robot, status, .. }
                        if status.run == self.run && status.robot == robot =>
                    {
                        self.agents.entry(robot.clone()).or_insert(status.agent);
                        on_run.insert(robot);
                    }
                    Heard::Dropped { on, why } => self.note(&on, bus::dropped(&on, why)),
                    _ => {}
                }
            }
            for robot in tokens.intersection(&on_run) {
                if joined.insert(robot.clone()) {
                    progress(&format!("{robot} joined ({}/{})", joined.len(), self.robots.len()));
                }
            }
            joined.retain(|r| tokens.contains(r));
        }
        joined
    }

    fn lose(&mut self, robot: &str) {
        if self.lost.insert(robot.to_string()) {
            self.failures.push(robot.to_string());
        }
    }

    /// A note for the log, at most once per `NOTE_EVERY` for one subject.
    fn note(&mut self, subject: &str, message: String) {
        let now = Instant::now();
        if self.noted.get(subject).is_some_and(|at| now.duration_since(*at) < NOTE_EVERY) {
            return;
        }
        self.noted.insert(subject.to_string(), now);
        self.notes.push(message);
    }

    /// The run id of this planner start.
    pub fn run_id(&self) -> &str {
        &self.run
    }

    /// What came since the last step: reports in order, then liveliness (a
    /// robot that says it failed then withdraws, which is no news).
    fn drain(&mut self, into: &mut Observations, poses: &mut BTreeMap<String, [f64; 2]>) {
        // Reports before liveliness: a token's withdrawal travels ahead of
        // data, so a robot's last report may come after it in the queue.
        let mut liveliness = Vec::new();
        for heard in self.bus.take() {
            match heard {
                Heard::Status { robot, on, status } => self.absorb(&robot, &on, status, into, poses),
                Heard::Alive { robot, alive } => liveliness.push((robot, alive)),
                Heard::Dropped { on, why } => self.note(&on, bus::dropped(&on, why)),
                Heard::Run(_) | Heard::Commands { .. } => {}
            }
        }
        for (robot, alive) in liveliness {
            self.alive(robot, alive);
        }
    }

    /// One robot's report, heard on `channel`'s robot, on the key or topic `on`.
    fn absorb(
        &mut self,
        channel: &str,
        on: &str,
        status: Status,
        into: &mut Observations,
        poses: &mut BTreeMap<String, [f64; 2]>,
    ) {
        if status.run != self.run {
            return; // an agent still on an earlier run
        }
        if channel != status.robot {
            self.note(on, bus::dropped(on, format_args!("it is about `{}`", status.robot)));
            return;
        }
        if !self.robots.contains(&status.robot) {
            self.note(on, bus::dropped(on, format_args!("`{}` is not in this fleet", status.robot)));
            return;
        }
        if self.lost.contains(&status.robot) {
            return;
        }
        match self.agents.get(&status.robot) {
            None => {
                self.agents.insert(status.robot.clone(), status.agent.clone());
            }
            Some(first) if *first != status.agent => {
                let message = format!(
                    "two agents speak for {} ({first} and {}): only the first is heard",
                    status.robot, status.agent
                );
                self.note(&format!("agents of {}", status.robot), message);
                return;
            }
            Some(_) => {}
        }
        if let Some(pose) = status.pose {
            poses.insert(status.robot.clone(), pose);
        }
        into.subtasks.extend(status.subtasks.iter().map(|s| s.to_status(&status.robot)));
        for d in &status.detections {
            // Every agent's copy of the world may see a feature; the
            // fleet reports it once.
            if self.detected.insert(d.id.clone()) {
                into.detections.push(d.to_detection());
            }
        }
        for refusal in &status.refused {
            into.refused.push((refusal.command.to_command(&status.robot), refusal.why.clone()));
        }
        if status.failed {
            self.lose(&status.robot);
        }
    }

    /// A robot's agent appeared or went.
    fn alive(&mut self, robot: String, alive: bool) {
        if !self.robots.contains(&robot) {
            return;
        }
        if !alive {
            if !self.lost.contains(&robot) {
                self.notes.push(format!("{robot}'s agent is gone (its liveliness was withdrawn)"));
            }
            self.lose(&robot);
        } else if self.lost.contains(&robot) {
            self.note(&robot, format!("{robot}'s agent is back, but a robot lost stays out of this run"));
        }
    }
}

/// Announces the run every `ANNOUNCE_EVERY` until `announcing` goes false.
fn spawn_announcer(
    announce: Announcer,
    announcement: Arc<Mutex<RunAnnouncement>>,
    announcing: Arc<AtomicBool>,
) {
    std::thread::spawn(move || {
        while announcing.load(Ordering::SeqCst) {
            let current = announcement.lock().unwrap_or_else(|p| p.into_inner()).clone();
            let _ = announce(&current);
            std::thread::sleep(ANNOUNCE_EVERY);
        }
    });
}

impl World for FleetLink {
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
                run: self.run.clone(),
                seq: *seq,
                time: self.time,
                commands,
            };
            self.bus.send_commands(&self.mission, robot, &message).map_err(WorldError::Lost)?;
        }
        Ok(())
    }

    fn step(&mut self, dt: f64) -> Result<Observations, WorldError> {
        let began = match self.began {
            Some(began) => began,
            None => {
                // Simulated time starts now, after the first plan.
                let began = Instant::now();
                self.began = Some(began);
                let started = {
                    let mut a = self.announcement.lock().unwrap_or_else(|p| p.into_inner());
                    a.started_ms = Some(now_ms());
                    a.clone()
                };
                (self.announce)(&started).map_err(WorldError::Lost)?;
                began
            }
        };
        let mut target = self.time + dt;
        let wall = began.elapsed().as_secs_f64() * self.pace;
        if wall > target + dt {
            target = wall; // fell behind the fleet: catch up at once
        }
        let due = began + Duration::from_secs_f64(target / self.pace);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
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

impl Drop for FleetLink {
    /// The end of the run, announced: agents stop their robots.
    fn drop(&mut self) {
        self.announcing.store(false, Ordering::SeqCst);
        let ended = {
            let mut a = self.announcement.lock().unwrap_or_else(|p| p.into_inner());
            a.ended = true;
            a.clone()
        };
        let _ = (self.announce)(&ended);
    }
}

pub(crate) fn now_ms() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
}
