//! The messages between the planner and the robot agents, and the key
//! expressions they travel on. Every message is a JSON object whose
//! `schema` is [`SCHEMA`]; [`decode`] rejects anything else with a reason.
//!
//! Keys, for a mission `M` and a robot `R`:
//! - `dexter/M/run`: the planner's run announcement, repeated (a new run id
//!   after a planner restart; agents join the run that lists their robots);
//! - `dexter/M/robot/R/commands`: commands to `R`, in order;
//! - `dexter/M/robot/R/status`: what `R`'s agent reports;
//! - `dexter/M/alive/R`: `R`'s liveliness token.

use std::collections::BTreeMap;

use dexter_runtime::run::world::{Command, CommandKind, Detection, SubtaskState, SubtaskStatus};
use serde::{Deserialize, Serialize};

/// The schema version every message carries.
pub const SCHEMA: &str = "dexter-fleet/1";

pub fn run_key(mission: &str) -> String {
    format!("dexter/{mission}/run")
}

/// Every mission's announcements: what an agent not told its mission hears.
pub const ANY_RUN_KEY: &str = "dexter/*/run";

pub fn commands_key(mission: &str, robot: &str) -> String {
    format!("dexter/{mission}/robot/{robot}/commands")
}

pub fn status_key(mission: &str, robot: &str) -> String {
    format!("dexter/{mission}/robot/{robot}/status")
}

/// Every robot's status in a mission.
pub fn all_status_key(mission: &str) -> String {
    format!("dexter/{mission}/robot/*/status")
}

pub fn alive_key(mission: &str, robot: &str) -> String {
    format!("dexter/{mission}/alive/{robot}")
}

pub fn all_alive_key(mission: &str) -> String {
    format!("dexter/{mission}/alive/*")
}

/// The robot a per-robot key is about: the segment after `robot/` or
/// `alive/`.
pub fn robot_of(key: &str) -> Option<&str> {
    let parts: Vec<&str> = key.split('/').collect();
    match parts.as_slice() {
        ["dexter", _, "robot", robot, _] | ["dexter", _, "alive", robot] => Some(robot),
        _ => None,
    }
}

/// A name usable as one key segment (a mission, a robot): no `/`, no
/// wildcards.
pub fn valid_key_segment(name: &str) -> bool {
    !name.is_empty()
        && name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
        && name != "*"
}

/// The planner's announcement of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunAnnouncement {
    pub schema: String,
    /// Unique per planner start.
    pub run: String,
    pub mission: String,
    pub robots: Vec<String>,
    /// Simulated seconds per wall second.
    pub pace: f64,
    /// Milliseconds since the Unix epoch when simulated time 0 was; `None`
    /// while the planner waits for robots to join.
    pub started_ms: Option<u64>,
    /// The world each agent plays its robots in (a `dexter-scenario/1`
    /// document), so every copy starts alike.
    pub scenario: serde_json::Value,
    /// The run is over: robots stop and wait for the next one.
    #[serde(default)]
    pub ended: bool,
}

impl RunAnnouncement {
    /// What an agent must refuse: a pace it cannot follow, no robots.
    pub fn problem(&self) -> Option<String> {
        if !(self.pace.is_finite() && (1e-3..=1e6).contains(&self.pace)) {
            return Some(format!("pace {} is not between 0.001 and 1e6", self.pace));
        }
        if self.robots.is_empty() {
            return Some("the run lists no robots".into());
        }
        if !valid_key_segment(&self.mission) {
            return Some(format!("`{}` cannot name a mission", self.mission));
        }
        None
    }
}

/// Commands to one robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Commands {
    pub schema: String,
    pub run: String,
    /// Counts up per robot, so a gap shows.
    pub seq: u64,
    /// Simulated time when they were sent.
    pub time: f64,
    pub commands: Vec<WireCommand>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum WireCommand {
    MoveTo { x: f64, y: f64 },
    Start { subtask: String },
    Stop,
}

/// One report of a robot's agent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Status {
    pub schema: String,
    pub run: String,
    pub robot: String,
    /// Which agent speaks for the robot (unique per agent process), so two
    /// agents claiming one robot show.
    pub agent: String,
    /// The agent's simulated time.
    pub time: f64,
    /// Where the robot is; `None` before the run starts (a report then
    /// says the agent is on this run, and the planner counts it joined).
    #[serde(default)]
    pub pose: Option<[f64; 2]>,
    #[serde(default)]
    pub subtasks: Vec<WireSubtask>,
    #[serde(default)]
    pub detections: Vec<WireDetection>,
    /// The robot failed (it reports so once, then its token goes).
    #[serde(default)]
    pub failed: bool,
    /// Commands the robot could not carry out, and why.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub refused: Vec<WireRefusal>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WireRefusal {
    pub command: WireCommand,
    pub why: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WireSubtask {
    pub name: String,
    pub state: WireState,
    #[serde(default)]
    pub delay: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WireState {
    Running,
    Done,
    Failed,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WireDetection {
    pub kind: String,
    pub id: String,
    pub position: [f64; 2],
    #[serde(default)]
    pub attributes: BTreeMap<String, serde_json::Value>,
    pub by: String,
}

/// Why a message was dropped.
#[derive(Clone, Debug, PartialEq)]
pub struct Rejected(pub String);

impl std::fmt::Display for Rejected {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// A message from its bytes: JSON, this schema version, the right shape.
pub fn decode<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, Rejected> {
    let value: serde_json::Value =
        serde_json::from_slice(bytes).map_err(|e| Rejected(format!("not JSON: {e}")))?;
    match value.get("schema").and_then(|s| s.as_str()) {
        Some(schema) => check_schema(schema)?,
        None => return Err(Rejected(format!("no `schema` field (expected `{SCHEMA}`)"))),
    }
    serde_json::from_value(value).map_err(|e| Rejected(format!("not a valid message: {e}")))
}

/// A message's schema version checked against this build's.
pub fn check_schema(schema: &str) -> Result<(), Rejected> {
    if schema == SCHEMA {
        Ok(())
    } else {
        Err(Rejected(format!("schema `{schema}`, this build speaks `{SCHEMA}`")))
    }
}

pub fn encode<T: Serialize>(message: &T) -> Vec<u8> {
    // The message types hold no map with non-string keys: encoding cannot fail.
    serde_json::to_vec(message).unwrap_or_default()
}

impl WireCommand {
    pub fn from_command(command: &Command) -> WireCommand {
        match &command.kind {
            CommandKind::MoveTo([x, y]) => WireCommand::MoveTo { x: *x, y: *y },
            CommandKind::Start(name) => WireCommand::Start { subtask: name.clone() },
            CommandKind::Stop => WireCommand::Stop,
        }
    }

    pub fn to_command(&self, robot: &str) -> Command {
        let kind = match self {
            WireCommand::MoveTo { x, y } => CommandKind::MoveTo([*x, *y]),
            WireCommand::Start { subtask } => CommandKind::Start(subtask.clone()),
            WireCommand::Stop => CommandKind::Stop,
        };
        Command { robot: robot.to_string(), kind }
    }
}

impl WireSubtask {
    pub fn from_status(status: &SubtaskStatus) -> WireSubtask {
        let state = match status.state {
            SubtaskState::Running => WireState::Running,
            SubtaskState::Done => WireState::Done,
            SubtaskState::Failed => WireState::Failed,
        };
        WireSubtask { name: status.name.clone(), state, delay: status.delay }
    }

    pub fn to_status(&self, robot: &str) -> SubtaskStatus {
        let state = match self.state {
            WireState::Running => SubtaskState::Running,
            WireState::Done => SubtaskState::Done,
            WireState::Failed => SubtaskState::Failed,
        };
        SubtaskStatus { robot: robot.to_string(), name: self.name.clone(), state, delay: self.delay }
    }
}

impl WireDetection {
    pub fn from_detection(d: &Detection) -> WireDetection {
        WireDetection {
            kind: d.kind.clone(),
            id: d.id.clone(),
            position: d.position,
            attributes: d.attributes.clone(),
            by: d.by.clone(),
        }
    }

    pub fn to_detection(&self) -> Detection {
        Detection {
            kind: self.kind.clone(),
            id: self.id.clone(),
            position: self.position,
            attributes: self.attributes.clone(),
            by: self.by.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_name_their_robot() {
        assert_eq!(robot_of(&status_key("m", "uav_1")), Some("uav_1"));
        assert_eq!(robot_of(&alive_key("m", "ugv_2")), Some("ugv_2"));
        assert_eq!(robot_of(&run_key("m")), None);
        assert!(valid_key_segment("industrial_emergency"));
        assert!(!valid_key_segment("a/b"));
        assert!(!valid_key_segment("*"));
    }

    #[test]
    fn messages_round_trip_and_wrong_ones_are_rejected_with_a_reason() {
        let status = Status {
            schema: SCHEMA.into(),
            run: "r1".into(),
            robot: "uav_1".into(),
            agent: "a1".into(),
            time: 12.5,
            pose: Some([1.0, 2.0]),
            subtasks: vec![WireSubtask { name: "fly:s1".into(), state: WireState::Done, delay: 0.5 }],
            detections: vec![],
            failed: false,
            refused: vec![WireRefusal { command: WireCommand::Stop, why: "stuck".into() }],
        };
        let bytes = encode(&status);
        assert_eq!(decode::<Status>(&bytes), Ok(status));
        let old = br#"{"schema":"dexter-fleet/0","run":"r1"}"#;
        assert!(decode::<Status>(old).unwrap_err().0.contains("dexter-fleet/0"));
        assert!(decode::<Status>(b"{not json").unwrap_err().0.starts_with("not JSON"));
        assert!(decode::<Status>(br#"{"run":"r1"}"#).unwrap_err().0.contains("no `schema`"));
        let wrong = br#"{"schema":"dexter-fleet/1","run":"r1","robot":"x","time":"soon","pose":[0,0]}"#;
        assert!(decode::<Status>(wrong).unwrap_err().0.starts_with("not a valid message"));
    }

    #[test]
    fn commands_keep_their_meaning_on_the_wire() {
        for kind in [CommandKind::MoveTo([3.0, -4.5]), CommandKind::Start("fly:s2".into()), CommandKind::Stop]
        {
            let command = Command { robot: "r".into(), kind };
            let wire = WireCommand::from_command(&command);
            let back: WireCommand = serde_json::from_slice(&serde_json::to_vec(&wire).unwrap()).unwrap();
            assert_eq!(back.to_command("r"), command);
        }
    }
}
