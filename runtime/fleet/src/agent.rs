//! A robot agent: the robot's side of the fleet link, for tests and as the
//! template of a real robot's integration. It joins the run that lists its
//! robots (a liveliness token per robot), plays the scenario in a world of
//! its own, carries out the commands addressed to its robots there, and
//! reports their poses, subtasks, detections and failures.
//!
//! Every agent's world starts from the same scenario, so features are
//! where the planner's other agents see them; an agent reports only what
//! its own robots do and see, and what nobody in the fleet saw (the
//! operator's reports), which the planner takes once. A new run id (the
//! planner restarted) starts the world afresh.

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use dexter_runtime::run::world::{CommandKind, Observations, SubtaskState, SubtaskStatus, World, WorldError};
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

use crate::protocol::{self, Commands, RunAnnouncement, SCHEMA, Status, WireDetection, WireSubtask};

/// What an agent serves, and where it connects.
pub struct AgentOptions {
    pub robots: Vec<String>,
    /// Join only this mission's runs; `None`: the first run that lists one
    /// of the robots.
    pub mission: Option<String>,
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    /// Wall time between reports.
    pub tick: Duration,
}

/// A world for a scenario (the agent's copy).
pub type OpenWorld<'a> = dyn FnMut(&serde_json::Value) -> Result<Box<dyn World>, String> + 'a;

/// The run the agent is part of.
struct Joined {
    mission: String,
    run: String,
    /// The robots of ours that run lists.
    robots: Vec<String>,
    tokens: BTreeMap<String, LivelinessToken>,
    commands: Vec<Subscriber<FifoChannelHandler<Sample>>>,
    /// The world, opened on joining so the start finds it ready.
    ready: Option<Box<dyn World>>,
    /// Present once the run started.
    playing: Option<Playing>,
}

struct Playing {
    world: Box<dyn World>,
    /// Wall time of simulated time 0.
    began: Instant,
    pace: f64,
    time: f64,
    fleet: BTreeSet<String>,
    failed: BTreeSet<String>,
    last_seq: BTreeMap<String, u64>,
    poses: BTreeMap<String, [f64; 2]>,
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
    if let Some(mission) = &options.mission
        && !protocol::valid_mission_name(mission)
    {
        return Err(format!("`{mission}` cannot name a mission on the fleet link"));
    }
    let session = crate::open_session(&options.listen, &options.connect)?;
    let key = options.mission.as_deref().map_or(protocol::ANY_RUN_KEY.to_string(), protocol::run_key);
    let announcements =
        session.declare_subscriber(key).wait().map_err(|e| format!("zenoh: cannot subscribe: {e}"))?;
    log(&format!("serving {}; waiting for a run", options.robots.join(", ")));
    let mut joined: Option<Joined> = None;
    while !stop() {
        let tick = Instant::now();
        while let Ok(Some(sample)) = announcements.try_recv() {
            let announcement: RunAnnouncement = match protocol::decode(&sample.payload().to_bytes()) {
                Ok(a) => a,
                Err(why) => {
                    log(&format!("dropped a message on `{}`: {why}", sample.key_expr().as_str()));
                    continue;
                }
            };
            consider(&session, options, &mut joined, announcement, open_world, log)?;
        }
        if let Some(run) = joined.as_mut()
            && run.playing.is_some()
        {
            play(&session, run, log);
        }
        let spent = tick.elapsed();
        std::thread::sleep(options.tick.saturating_sub(spent));
    }
    Ok(())
}

/// Joins, restarts or ignores on an announcement.
fn consider(
    session: &zenoh::Session,
    options: &AgentOptions,
    joined: &mut Option<Joined>,
    announcement: RunAnnouncement,
    open_world: &mut OpenWorld,
    log: &mut dyn FnMut(&str),
) -> Result<(), String> {
    let ours: Vec<String> =
        options.robots.iter().filter(|r| announcement.robots.contains(r)).cloned().collect();
    if ours.is_empty() {
        return Ok(());
    }
    if joined.as_ref().is_some_and(|j| j.mission != announcement.mission) {
        return Ok(()); // serving another mission already
    }
    let fresh = joined.as_ref().is_none_or(|j| j.run != announcement.run);
    if fresh {
        let mut run = match joined.take() {
            // A new planner start of the same mission: keep the tokens.
            Some(mut previous) => {
                previous.run = announcement.run.clone();
                previous.playing = None;
                previous
            }
            None => Joined {
                mission: announcement.mission.clone(),
                run: announcement.run.clone(),
                robots: Vec::new(),
                tokens: BTreeMap::new(),
                commands: Vec::new(),
                ready: None,
                playing: None,
            },
        };
        run.ready = Some(open_world(&announcement.scenario)?);
        for robot in &ours {
            // A robot that failed in the last run is fresh in this one.
            if !run.tokens.contains_key(robot) {
                let token = session
                    .liveliness()
                    .declare_token(protocol::alive_key(&announcement.mission, robot))
                    .wait()
                    .map_err(|e| format!("zenoh: cannot declare {robot}'s token: {e}"))?;
                run.tokens.insert(robot.clone(), token);
            }
            if !run.robots.contains(robot) {
                let commands = session
                    .declare_subscriber(protocol::commands_key(&announcement.mission, robot))
                    .wait()
                    .map_err(|e| format!("zenoh: cannot subscribe to {robot}'s commands: {e}"))?;
                run.commands.push(commands);
                run.robots.push(robot.clone());
            }
        }
        log(&format!("joined run {} of `{}` as {}", announcement.run, announcement.mission, ours.join(", ")));
        *joined = Some(run);
    }
    let Some(run) = joined.as_mut() else { return Ok(()) };
    if let (Some(started_ms), None) = (announcement.started_ms, &run.playing) {
        let world = match run.ready.take() {
            Some(world) => world,
            None => open_world(&announcement.scenario)?,
        };
        // Simulated time 0 was `started_ms`: the agent's clock follows the planner's.
        let late = Duration::from_millis(crate::link::now_ms().saturating_sub(started_ms));
        let began = Instant::now().checked_sub(late).unwrap_or_else(Instant::now);
        run.playing = Some(Playing {
            world,
            began,
            pace: announcement.pace,
            time: 0.0,
            fleet: announcement.robots.iter().cloned().collect(),
            failed: BTreeSet::new(),
            last_seq: BTreeMap::new(),
            poses: BTreeMap::new(),
        });
        log(&format!("run {} started, {:.1} s late", announcement.run, late.as_secs_f64()));
    }
    Ok(())
}

/// One tick of a started run: commands in, the world up to the clock,
/// reports out.
fn play(session: &zenoh::Session, run: &mut Joined, log: &mut dyn FnMut(&str)) {
    let Some(playing) = run.playing.as_mut() else { return };
    let mut reports: BTreeMap<String, Report> = BTreeMap::new();
    for subscriber in &run.commands {
        while let Ok(Some(sample)) = subscriber.try_recv() {
            let key = sample.key_expr().as_str().to_string();
            let Some(robot) = protocol::robot_of(&key).map(str::to_string) else { continue };
            let message: Commands = match protocol::decode(&sample.payload().to_bytes()) {
                Ok(m) => m,
                Err(why) => {
                    log(&format!("dropped a message on `{key}`: {why}"));
                    continue;
                }
            };
            if message.run != run.run || playing.failed.contains(&robot) {
                continue;
            }
            let last = playing.last_seq.insert(robot.clone(), message.seq).unwrap_or(0);
            if message.seq != last + 1 {
                log(&format!("{robot}: commands {} to {} were not received", last + 1, message.seq - 1));
            }
            let commands: Vec<_> = message.commands.iter().map(|c| c.to_command(&robot)).collect();
            if let Err(error) = playing.world.apply(&commands) {
                let report = reports.entry(robot.clone()).or_default();
                report.refused = Some(error.to_string());
                // A subtask the world will not start counts as failed, so
                // the planner does it another way.
                for command in &commands {
                    if let CommandKind::Start(name) = &command.kind {
                        report.subtasks.push(WireSubtask::from_status(&SubtaskStatus {
                            robot: robot.clone(),
                            name: name.clone(),
                            state: SubtaskState::Failed,
                            delay: 0.0,
                        }));
                    }
                }
                if let WorldError::Lost(why) = error {
                    log(&format!("the world lost its state ({why})"));
                }
            }
        }
    }
    let target = playing.began.elapsed().as_secs_f64() * playing.pace;
    while playing.time + 1e-9 < target {
        let dt = (target - playing.time).min(1.0);
        match playing.world.step(dt) {
            Ok(observations) => {
                playing.time = observations.time.max(playing.time + dt * 0.5);
                sort(&observations, &run.robots, playing, &mut reports);
            }
            Err(error) => {
                log(&format!("the world failed: {error}; the robots stop reporting"));
                for robot in &run.robots {
                    reports.entry(robot.clone()).or_default().failed = true;
                }
                playing.time = f64::INFINITY;
                break;
            }
        }
    }
    for robot in run.robots.clone() {
        if playing.failed.contains(&robot) {
            continue;
        }
        let report = reports.remove(&robot).unwrap_or_default();
        let status = Status {
            schema: SCHEMA.into(),
            run: run.run.clone(),
            robot: robot.clone(),
            time: playing.time,
            pose: playing.poses.get(&robot).copied().unwrap_or([0.0, 0.0]),
            subtasks: report.subtasks,
            detections: report.detections,
            failed: report.failed,
            refused: report.refused,
        };
        let key = protocol::status_key(&run.mission, &robot);
        if let Err(e) = session.put(key, protocol::encode(&status)).wait() {
            log(&format!("{robot}: a report was not sent: {e}"));
        }
        if status.failed {
            playing.failed.insert(robot.clone());
            if let Some(token) = run.tokens.remove(&robot) {
                let _ = token.undeclare().wait();
            }
            log(&format!("{robot} failed; its token is withdrawn"));
        }
    }
}

/// What one robot reports this tick.
#[derive(Default)]
struct Report {
    subtasks: Vec<WireSubtask>,
    detections: Vec<WireDetection>,
    failed: bool,
    refused: Option<String>,
}

/// A step's observations, split into the reports of the agent's robots.
/// Detections by nobody in the fleet (the operator) go with the first
/// robot still working.
fn sort(
    observations: &Observations,
    ours: &[String],
    playing: &mut Playing,
    reports: &mut BTreeMap<String, Report>,
) {
    for (robot, pose) in &observations.poses {
        if ours.contains(robot) {
            playing.poses.insert(robot.clone(), *pose);
        }
    }
    for status in &observations.subtasks {
        if ours.contains(&status.robot) {
            reports.entry(status.robot.clone()).or_default().subtasks.push(WireSubtask::from_status(status));
        }
    }
    let carrier = ours.iter().find(|r| !playing.failed.contains(*r)).cloned();
    for detection in &observations.detections {
        let by = if ours.contains(&detection.by) {
            Some(detection.by.clone())
        } else if !playing.fleet.contains(&detection.by) {
            carrier.clone()
        } else {
            None
        };
        if let Some(by) = by {
            reports.entry(by).or_default().detections.push(WireDetection::from_detection(detection));
        }
    }
    for robot in &observations.failures {
        if ours.contains(robot) {
            reports.entry(robot.clone()).or_default().failed = true;
        }
    }
}
