//! The `dexter_msgs` types (`runtime/fleet/dexter_msgs/msg/*.msg`) as Rust
//! structs, field for field in the files' order (CDR has no field names:
//! the order is the layout), and their translation to and from
//! [`protocol`](crate::protocol)'s messages. A test reads the `.msg` files
//! and decodes these structs' bytes by them, so the two cannot drift.

use serde::{Deserialize, Serialize};

use crate::protocol::{
    self, Commands, Rejected, RunAnnouncement, WireCommand, WireDetection, WireRefusal, WireState,
    WireSubtask,
};

pub const PACKAGE: &str = "dexter_msgs";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Command {
    pub kind: u8,
    pub x: f64,
    pub y: f64,
    pub subtask: String,
}

pub const MOVE_TO: u8 = 0;
pub const START: u8 = 1;
pub const STOP: u8 = 2;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub schema: String,
    pub run: String,
    pub seq: u64,
    pub time: f64,
    pub commands: Vec<Command>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SubtaskState {
    pub name: String,
    pub state: u8,
    pub delay: f64,
}

pub const RUNNING: u8 = 0;
pub const DONE: u8 = 1;
pub const FAILED: u8 = 2;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    pub kind: String,
    pub id: String,
    pub x: f64,
    pub y: f64,
    pub attributes_json: String,
    pub by: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Refusal {
    pub command: Command,
    pub why: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Status {
    pub schema: String,
    pub run: String,
    pub robot: String,
    pub agent: String,
    pub time: f64,
    pub has_pose: bool,
    pub x: f64,
    pub y: f64,
    pub subtasks: Vec<SubtaskState>,
    pub detections: Vec<Detection>,
    pub failed: bool,
    pub refused: Vec<Refusal>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Run {
    pub schema: String,
    pub run: String,
    pub mission: String,
    pub robots: Vec<String>,
    pub pace: f64,
    pub started_ms: u64,
    pub scenario_json: String,
    pub ended: bool,
}

fn command_msg(command: &WireCommand) -> Command {
    let (kind, x, y, subtask) = match command {
        WireCommand::MoveTo { x, y } => (MOVE_TO, *x, *y, String::new()),
        WireCommand::Start { subtask } => (START, 0.0, 0.0, subtask.clone()),
        WireCommand::Stop => (STOP, 0.0, 0.0, String::new()),
    };
    Command { kind, x, y, subtask }
}

fn wire_command(command: &Command) -> Result<WireCommand, Rejected> {
    match command.kind {
        MOVE_TO => Ok(WireCommand::MoveTo { x: command.x, y: command.y }),
        START => Ok(WireCommand::Start { subtask: command.subtask.clone() }),
        STOP => Ok(WireCommand::Stop),
        other => Err(Rejected(format!("command kind {other} is none of MOVE_TO, START, STOP"))),
    }
}

impl Plan {
    pub fn from_commands(commands: &Commands) -> Plan {
        Plan {
            schema: commands.schema.clone(),
            run: commands.run.clone(),
            seq: commands.seq,
            time: commands.time,
            commands: commands.commands.iter().map(command_msg).collect(),
        }
    }

    pub fn to_commands(&self) -> Result<Commands, Rejected> {
        protocol::check_schema(&self.schema)?;
        Ok(Commands {
            schema: self.schema.clone(),
            run: self.run.clone(),
            seq: self.seq,
            time: self.time,
            commands: self.commands.iter().map(wire_command).collect::<Result<_, _>>()?,
        })
    }
}

impl Status {
    pub fn from_status(status: &protocol::Status) -> Status {
        let [x, y] = status.pose.unwrap_or_default();
        Status {
            schema: status.schema.clone(),
            run: status.run.clone(),
            robot: status.robot.clone(),
            agent: status.agent.clone(),
            time: status.time,
            has_pose: status.pose.is_some(),
            x,
            y,
            subtasks: status
                .subtasks
                .iter()
                .map(|s| SubtaskState {
                    name: s.name.clone(),
                    state: match s.state {
                        WireState::Running => RUNNING,
                        WireState::Done => DONE,
                        WireState::Failed => FAILED,
                    },
                    delay: s.delay,
                })
                .collect(),
            detections: status
                .detections
                .iter()
                .map(|d| Detection {
                    kind: d.kind.clone(),
                    id: d.id.clone(),
                    x: d.position[0],
                    y: d.position[1],
                    attributes_json: serde_json::to_string(&d.attributes).unwrap_or_else(|_| "{}".into()),
                    by: d.by.clone(),
                })
                .collect(),
            failed: status.failed,
            refused: status
                .refused
                .iter()
                .map(|r| Refusal { command: command_msg(&r.command), why: r.why.clone() })
                .collect(),
        }
    }

    pub fn to_status(&self) -> Result<protocol::Status, Rejected> {
        protocol::check_schema(&self.schema)?;
        let subtasks = self
            .subtasks
            .iter()
            .map(|s| {
                let state = match s.state {
                    RUNNING => WireState::Running,
                    DONE => WireState::Done,
                    FAILED => WireState::Failed,
                    other => {
                        return Err(Rejected(format!(
                            "subtask state {other} is none of RUNNING, DONE, FAILED"
                        )));
                    }
                };
                Ok(WireSubtask { name: s.name.clone(), state, delay: s.delay })
            })
            .collect::<Result<_, _>>()?;
        let detections = self
            .detections
            .iter()
            .map(|d| {
                let attributes = serde_json::from_str(&d.attributes_json).map_err(|e| {
                    Rejected(format!("detection `{}`: attributes_json is not a JSON object: {e}", d.id))
                })?;
                Ok(WireDetection {
                    kind: d.kind.clone(),
                    id: d.id.clone(),
                    position: [d.x, d.y],
                    attributes,
                    by: d.by.clone(),
                })
            })
            .collect::<Result<_, _>>()?;
        let refused = self
            .refused
            .iter()
            .map(|r| Ok(WireRefusal { command: wire_command(&r.command)?, why: r.why.clone() }))
            .collect::<Result<_, _>>()?;
        Ok(protocol::Status {
            schema: self.schema.clone(),
            run: self.run.clone(),
            robot: self.robot.clone(),
            agent: self.agent.clone(),
            time: self.time,
            pose: self.has_pose.then_some([self.x, self.y]),
            subtasks,
            detections,
            failed: self.failed,
            refused,
        })
    }
}

impl Run {
    pub fn from_announcement(a: &RunAnnouncement) -> Run {
        Run {
            schema: a.schema.clone(),
            run: a.run.clone(),
            mission: a.mission.clone(),
            robots: a.robots.clone(),
            pace: a.pace,
            started_ms: a.started_ms.unwrap_or(0),
            scenario_json: a.scenario.to_string(),
            ended: a.ended,
        }
    }

    pub fn to_announcement(&self) -> Result<RunAnnouncement, Rejected> {
        protocol::check_schema(&self.schema)?;
        let scenario = serde_json::from_str(&self.scenario_json)
            .map_err(|e| Rejected(format!("scenario_json is not JSON: {e}")))?;
        Ok(RunAnnouncement {
            schema: self.schema.clone(),
            run: self.run.clone(),
            mission: self.mission.clone(),
            robots: self.robots.clone(),
            pace: self.pace,
            started_ms: (self.started_ms > 0).then_some(self.started_ms),
            scenario,
            ended: self.ended,
        })
    }
}
