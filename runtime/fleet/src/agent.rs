//! A robot agent: the robot's side of the fleet link, for tests and as the
//! template of a real robot's integration. It joins the run that lists its
//! robots (a liveliness token per robot), plays the scenario in a world of
//! its own, carries out the commands addressed to its robots there, and
//! reports their poses, subtasks, detections, refusals and failures.
//!
//! Every agent's world starts from the same scenario, so features are
//! where the planner's other agents see them. An agent reports what its own
//! robots do, and every feature its world shows (the planner takes each
//! once), so a find is not lost when the robot the world credits is not
//! this agent's. Reports go out when something changed, and at least every
//! half second per robot.
//!
//! Runs: a new run id replaces the current run only once the current one
//! has been silent for a while (its planner is gone), so two planners
//! cannot make an agent flip between them; a run that ends, or falls
//! silent, stops the agent's robots. An announcement the agent cannot
//! follow (a bad scenario, a pace out of range) is logged and ignored.

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use dexter_runtime::run::world::{Command, CommandKind, Observations, World, WorldError};

use crate::bus::{self, Bus, Heard, Middleware};
use crate::protocol::{
    self, Commands, RunAnnouncement, SCHEMA, Status, WireDetection, WireRefusal, WireState, WireSubtask,
};

/// How long a run may be silent before its planner counts as gone.
const SILENT: Duration = Duration::from_millis(2000);
/// The longest a robot goes without a report.
const HEARTBEAT: Duration = Duration::from_millis(500);

/// What an agent serves, and where it connects.
pub struct AgentOptions {
    pub robots: Vec<String>,
    /// Join only this mission's runs; `None`: the first run that lists one
    /// of the robots.
    pub mission: Option<String>,
    pub middleware: Middleware,
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    /// Wall time between reports.
    pub tick: Duration,
}

/// A world for a scenario (the agent's copy).
pub type OpenWorld<'a> = dyn FnMut(&serde_json::Value) -> Result<Box<dyn World>, String> + 'a;

/// A robot this agent serves in the current run.
struct Served {
    last_seq: u64,
    /// Failed and withdrawn from the bus (no longer shown alive).
    failed: bool,
    pose: Option<[f64; 2]>,
    last_report: Option<(Instant, Option<[f64; 2]>)>,
    /// Subtasks running, with the delay last reported.
    running: BTreeMap<String, f64>,
}

/// The run the agent is part of.
struct Joined {
    mission: String,
    run: String,
    heard: Instant,
    ended: bool,
    robots: BTreeMap<String, Served>,
    /// The world, opened on joining so the start finds it ready.
    ready: Option<Box<dyn World>>,
    playing: Option<Playing>,
}

struct Playing {
    world: Box<dyn World>,
    /// Wall time of simulated time 0.
    began: Instant,
    pace: f64,
    time: f64,
    /// The world failed: nothing more to play.
    broken: bool,
}

struct Agent<'a> {
    bus: Box<dyn Bus>,
    options: &'a AgentOptions,
    id: String,
    /// Commands heard, for the next tick of the run.
    commands: Vec<(String, Commands)>,
    joined: Option<Joined>,
    /// Runs refused, so each is logged once.
    refused_runs: BTreeSet<String>,
}

/// Serves until `stop()`; `log` hears a line per thing worth knowing.
pub fn serve(
    options: &AgentOptions,
    open_world: &mut OpenWorld,
    log: &mut dyn FnMut(&str),
    stop: &dyn Fn() -> bool,
) -> Result<(), String> {
    if options.robots.is_empty() {
        return Err("an agent needs at least one robot (--id)".into());
    }
    let mut bus = bus::open(&options.middleware, &options.listen, &options.connect)?;
    for robot in &options.robots {
        bus.check_name("robot", robot)?;
    }
    if let Some(mission) = &options.mission {
        bus.check_name("mission", mission)?;
    }
    bus.watch_runs(options.mission.as_deref())?;
    let mut agent = Agent {
        bus,
        options,
        id: format!("{:x}-{:x}", crate::link::now_ms(), std::process::id()),
        commands: Vec::new(),
        joined: None,
        refused_runs: BTreeSet::new(),
    };
    log(&format!("serving {}; waiting for a run", options.robots.join(", ")));
    while !stop() {
        let tick = Instant::now();
        for heard in agent.bus.take() {
            match heard {
                Heard::Run(announcement) => agent.consider(announcement, open_world, log),
                Heard::Commands { robot, commands } => agent.commands.push((robot, commands)),
                Heard::Dropped { on, why } => log(&bus::dropped(&on, why)),
                Heard::Status { .. } | Heard::Alive { .. } => {}
            }
        }
        agent.check_silence(log);
        agent.play(log);
        std::thread::sleep(options.tick.saturating_sub(tick.elapsed()));
    }
    Ok(())
}

impl Agent<'_> {
    /// Joins, restarts or ignores on an announcement.
    fn consider(
        &mut self,
        announcement: RunAnnouncement,
        open_world: &mut OpenWorld,
        log: &mut dyn FnMut(&str),
    ) {
        let ours: Vec<String> =
            self.options.robots.iter().filter(|r| announcement.robots.contains(r)).cloned().collect();
        if ours.is_empty() || self.refused_runs.contains(&announcement.run) {
            return;
        }
        if let Some(joined) = self.joined.as_mut() {
            if joined.mission != announcement.mission {
                return; // serving another mission
            }
            if joined.run == announcement.run {
                joined.heard = Instant::now();
                if announcement.ended && !joined.ended {
                    joined.ended = true;
                    log(&format!("run {} ended; the robots stop", joined.run));
                    stop_robots(joined);
                } else if let (Some(started_ms), None, false) =
                    (announcement.started_ms, &joined.playing, joined.ended)
                {
                    start(joined, &announcement, started_ms, log);
                }
                return;
            }
            // Another run of the mission: only once this one is over.
            if !joined.ended && joined.heard.elapsed() < SILENT {
                return;
            }
        }
        if announcement.ended {
            return;
        }
        if let Some(problem) = announcement.problem() {
            log(&format!("run {} of `{}` ignored: {problem}", announcement.run, announcement.mission));
            self.refused_runs.insert(announcement.run);
            return;
        }
        let world = match open_world(&announcement.scenario) {
            Ok(world) => world,
            Err(why) => {
                log(&format!("run {} of `{}` ignored: {why}", announcement.run, announcement.mission));
                self.refused_runs.insert(announcement.run);
                return;
            }
        };
        if let Some(previous) = self.joined.take() {
            // Robots the new run does not list are withdrawn.
            for robot in previous.robots.keys().filter(|r| !ours.contains(r)) {
                self.bus.withdraw(&previous.mission, robot);
            }
        }
        let mut robots = BTreeMap::new();
        for robot in &ours {
            if let Err(e) = self.serve_robot(&mut robots, &announcement.mission, robot) {
                log(&e);
            }
        }
        log(&format!("joined run {} of `{}` as {}", announcement.run, announcement.mission, ours.join(", ")));
        let mut joined = Joined {
            mission: announcement.mission.clone(),
            run: announcement.run.clone(),
            heard: Instant::now(),
            ended: false,
            robots,
            ready: Some(world),
            playing: None,
        };
        if let Some(started_ms) = announcement.started_ms {
            start(&mut joined, &announcement, started_ms, log);
        }
        self.joined = Some(joined);
    }

    /// Hears a robot's commands and shows it alive; a robot that failed
    /// last run is fresh in this one.
    fn serve_robot(
        &mut self,
        robots: &mut BTreeMap<String, Served>,
        mission: &str,
        robot: &str,
    ) -> Result<(), String> {
        self.bus.serve(mission, robot)?;
        robots.insert(
            robot.to_string(),
            Served { last_seq: 0, failed: false, pose: None, last_report: None, running: BTreeMap::new() },
        );
        Ok(())
    }

    /// A run whose planner went quiet: the robots stop where they are.
    fn check_silence(&mut self, log: &mut dyn FnMut(&str)) {
        let Some(joined) = self.joined.as_mut() else { return };
        if !joined.ended && joined.playing.is_some() && joined.heard.elapsed() >= SILENT {
            joined.ended = true;
            log(&format!("run {} is silent (its planner is gone); the robots stop", joined.run));
            stop_robots(joined);
        }
    }

    /// One tick of a started run: commands in, the world up to the clock,
    /// reports out.
    fn play(&mut self, log: &mut dyn FnMut(&str)) {
        let Some(joined) = self.joined.as_mut() else { return };
        if joined.playing.is_none() {
            // Joined, not started: say so, so the planner counts the robots
            // in; commands wait in their queue for the start.
            if !joined.ended {
                report(self.bus.as_mut(), &self.id, joined, 0.0, BTreeMap::new(), log);
            }
            return;
        }
        let mut reports: BTreeMap<String, Report> = BTreeMap::new();
        for (robot, message) in std::mem::take(&mut self.commands) {
            let Some(served) = joined.robots.get_mut(&robot) else { continue };
            if message.run != joined.run || served.failed || joined.ended {
                continue;
            }
            if message.seq <= served.last_seq {
                log(&format!("{robot}: commands {} came again or out of order; dropped", message.seq));
                continue;
            }
            if message.seq > served.last_seq + 1 {
                log(&format!(
                    "{robot}: commands {} to {} were not received",
                    served.last_seq + 1,
                    message.seq - 1
                ));
            }
            served.last_seq = message.seq;
            let Some(playing) = joined.playing.as_mut().filter(|p| !p.broken) else { continue };
            let commands: Vec<Command> = message.commands.iter().map(|c| c.to_command(&robot)).collect();
            if playing.world.apply(&commands).is_err() {
                // One at a time, to say which the world refuses.
                for command in &commands {
                    match playing.world.apply(std::slice::from_ref(command)) {
                        Ok(()) => {}
                        Err(WorldError::Refused(why)) => reports
                            .entry(robot.clone())
                            .or_default()
                            .refused
                            .push(WireRefusal { command: protocol::WireCommand::from_command(command), why }),
                        Err(WorldError::Lost(why)) => {
                            log(&format!("the world lost its state ({why}); the robots stop reporting"));
                            playing.broken = true;
                            break;
                        }
                    }
                }
            }
        }
        let Some(playing) = joined.playing.as_mut() else { return };
        if !playing.broken && !joined.ended {
            let target = playing.began.elapsed().as_secs_f64() * playing.pace;
            while playing.time + 1e-9 < target {
                let dt = (target - playing.time).min(1.0);
                match playing.world.step(dt) {
                    Ok(observations) => {
                        playing.time = observations.time.max(playing.time + dt * 0.5);
                        sort(&observations, &mut joined.robots, &mut reports);
                    }
                    Err(error) => {
                        log(&format!("the world failed: {error}; the robots stop reporting"));
                        playing.broken = true;
                        break;
                    }
                }
            }
        }
        if playing.broken {
            // Each robot says so once; its token then goes.
            for robot in joined.robots.keys() {
                reports.entry(robot.clone()).or_default().failed = true;
            }
        }
        let time = playing.time;
        report(self.bus.as_mut(), &self.id, joined, time, reports, log);
    }
}

/// Each robot's report, when it has news or is due one.
fn report(
    bus: &mut dyn Bus,
    agent: &str,
    joined: &mut Joined,
    time: f64,
    mut reports: BTreeMap<String, Report>,
    log: &mut dyn FnMut(&str),
) {
    for (robot, served) in joined.robots.iter_mut() {
        let report = reports.remove(robot).unwrap_or_default();
        let moved = |last: Option<[f64; 2]>| match (last, served.pose) {
            (Some(a), Some(b)) => (a[0] - b[0]).hypot(a[1] - b[1]) > 0.01,
            (a, b) => a.is_some() != b.is_some(),
        };
        let due = served.last_report.is_none_or(|(at, last)| at.elapsed() >= HEARTBEAT || moved(last));
        if served.failed || (report.is_empty() && !due) {
            continue;
        }
        let status = Status {
            schema: SCHEMA.into(),
            run: joined.run.clone(),
            robot: robot.clone(),
            agent: agent.to_string(),
            time,
            pose: served.pose,
            subtasks: report.subtasks,
            detections: report.detections,
            failed: report.failed,
            refused: report.refused,
        };
        if let Err(e) = bus.send_status(&joined.mission, &status) {
            log(&format!("{robot}: a report was not sent: {e}"));
        }
        served.last_report = Some((Instant::now(), served.pose));
        if status.failed {
            served.failed = true;
            bus.withdraw(&joined.mission, robot);
            log(&format!("{robot} failed; it is withdrawn from the link"));
        }
    }
}

/// The run's start: the world's clock set to the planner's.
fn start(joined: &mut Joined, announcement: &RunAnnouncement, started_ms: u64, log: &mut dyn FnMut(&str)) {
    let Some(world) = joined.ready.take() else { return };
    let late = Duration::from_millis(crate::link::now_ms().saturating_sub(started_ms))
        .min(Duration::from_secs(3600));
    let began = Instant::now().checked_sub(late).unwrap_or_else(Instant::now);
    joined.playing = Some(Playing { world, began, pace: announcement.pace, time: 0.0, broken: false });
    log(&format!("run {} started, {:.1} s late", announcement.run, late.as_secs_f64()));
}

/// Every robot of the run told to stop, in the agent's world.
fn stop_robots(joined: &mut Joined) {
    let Some(playing) = joined.playing.as_mut() else { return };
    let stops: Vec<Command> =
        joined.robots.keys().map(|robot| Command { robot: robot.clone(), kind: CommandKind::Stop }).collect();
    let _ = playing.world.apply(&stops);
}

/// What one robot reports this tick.
#[derive(Default)]
struct Report {
    subtasks: Vec<WireSubtask>,
    detections: Vec<WireDetection>,
    failed: bool,
    refused: Vec<WireRefusal>,
}

impl Report {
    fn is_empty(&self) -> bool {
        self.subtasks.is_empty() && self.detections.is_empty() && !self.failed && self.refused.is_empty()
    }
}

/// A step's observations, split into the reports of the agent's robots.
/// A detection goes with the robot it names when that is ours, else with
/// our first robot still working.
fn sort(
    observations: &Observations,
    robots: &mut BTreeMap<String, Served>,
    reports: &mut BTreeMap<String, Report>,
) {
    for (robot, pose) in &observations.poses {
        if let Some(served) = robots.get_mut(robot) {
            served.pose = Some(*pose);
        }
    }
    for status in &observations.subtasks {
        let Some(served) = robots.get_mut(&status.robot) else { continue };
        let wire = WireSubtask::from_status(status);
        // A subtask still running is news when it starts and when its delay
        // moved by a second; an end always is.
        if wire.state == WireState::Running {
            let last = served.running.get(&wire.name);
            if last.is_some_and(|d| (d - wire.delay).abs() < 1.0) {
                continue;
            }
            served.running.insert(wire.name.clone(), wire.delay);
        } else {
            served.running.remove(&wire.name);
        }
        reports.entry(status.robot.clone()).or_default().subtasks.push(wire);
    }
    let carrier = robots.iter().find(|(_, s)| !s.failed).map(|(r, _)| r.clone());
    for detection in &observations.detections {
        let by = if robots.get(&detection.by).is_some_and(|s| !s.failed) {
            Some(detection.by.clone())
        } else {
            carrier.clone()
        };
        if let Some(by) = by {
            reports.entry(by).or_default().detections.push(WireDetection::from_detection(detection));
        }
    }
    for robot in &observations.failures {
        if robots.contains_key(robot) {
            reports.entry(robot.clone()).or_default().failed = true;
        }
    }
}
