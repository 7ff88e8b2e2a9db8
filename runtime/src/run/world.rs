//! The world a run plays against, as the event loop sees it: commands out,
//! observations back, and a saved state to restart from. The simulator
//! plugin is one implementation (in `dexterc`, over the plugin host); tests
//! use others. The types are the runtime's own, so the runtime does not
//! depend on the plugin host.

use std::collections::BTreeMap;

/// A command to one robot.
#[derive(Clone, Debug, PartialEq)]
pub struct Command {
    pub robot: String,
    pub kind: CommandKind,
}

#[derive(Clone, Debug, PartialEq)]
pub enum CommandKind {
    MoveTo([f64; 2]),
    /// Start a subtask where the robot is: `skill:subtask-id`, so a
    /// simulator finds the skill before the `:`.
    Start(String),
    Stop,
}

/// A feature a robot (or the operator) reports.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    pub kind: String,
    pub id: String,
    pub position: [f64; 2],
    pub attributes: BTreeMap<String, serde_json::Value>,
    pub by: String,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SubtaskState {
    Running,
    Done,
    Failed,
}

#[derive(Clone, Debug, PartialEq)]
pub struct SubtaskStatus {
    pub robot: String,
    /// The name the subtask was started with.
    pub name: String,
    pub state: SubtaskState,
    /// Seconds behind the nominal duration.
    pub delay: f64,
}

/// What one step of the world reports.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Observations {
    /// Seconds since the scenario was loaded.
    pub time: f64,
    pub poses: Vec<(String, [f64; 2])>,
    pub detections: Vec<Detection>,
    pub subtasks: Vec<SubtaskStatus>,
    /// Robots that failed during the step.
    pub failures: Vec<String>,
    /// Commands the robots would not carry out, and why (a world that
    /// answers later than `apply`, like a fleet on the network).
    pub refused: Vec<(Command, String)>,
}

/// How a world call failed.
#[derive(Clone, Debug, PartialEq)]
pub enum WorldError {
    /// The world refused the call (a command it cannot carry out); the
    /// world is as it was.
    Refused(String),
    /// The world crashed or stalled and lost its state: restore a saved one.
    Lost(String),
}

impl std::fmt::Display for WorldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WorldError::Refused(m) => write!(f, "refused: {m}"),
            WorldError::Lost(m) => write!(f, "lost its state: {m}"),
        }
    }
}

/// A world's whole state, opaque to the run.
#[derive(Clone, Debug, PartialEq)]
pub struct Saved {
    pub version: String,
    pub data: Vec<u8>,
}

/// The world the run plays against.
pub trait World {
    fn apply(&mut self, commands: &[Command]) -> Result<(), WorldError>;
    fn step(&mut self, dt: f64) -> Result<Observations, WorldError>;
    fn save(&mut self) -> Result<Saved, WorldError>;
    fn restore(&mut self, saved: &Saved) -> Result<(), WorldError>;
    /// Called between steps: where a world may be swapped for a new build
    /// (the plugin host's hot swap), or tell what happened on its side (a
    /// fleet link's dropped messages). Returns lines for the log.
    fn maintain(&mut self) -> Vec<String> {
        Vec::new()
    }

    /// A step taken again to catch up after a restore: what it observes was
    /// seen before, so a world that records its steps leaves it out.
    fn replay(&mut self, dt: f64) -> Result<(), WorldError> {
        self.step(dt).map(|_| ())
    }
}

/// A world with a way back: its last save, and the commands and steps since,
/// so that a world that lost its state is restored and brought forward to
/// where it was. Saving seldom is what that buys: a simulator's snapshot
/// holds its whole scenario, and saving one every step took 43-77% of a long
/// trial's wall time. The world must be deterministic (the same save,
/// commands and steps give the same state), as the shipped simulator is.
pub struct Checkpointed<'w> {
    world: &'w mut dyn World,
    saved: Option<Saved>,
    since: Vec<Replay>,
}

enum Replay {
    Apply(Vec<Command>),
    Step(f64),
}

impl<'w> Checkpointed<'w> {
    pub fn new(world: &'w mut dyn World) -> Checkpointed<'w> {
        Checkpointed { world, saved: None, since: Vec::new() }
    }

    /// Saves the world as it is now; when it cannot, the last save and what
    /// came after it still bring it back.
    pub fn checkpoint(&mut self) {
        if let Ok(saved) = self.world.save() {
            self.saved = Some(saved);
            self.since.clear();
        }
    }

    /// Restores the last save and replays what came after it.
    pub fn restore_last(&mut self) -> Result<(), Recovery> {
        let Some(saved) = &self.saved else { return Err(Recovery::NothingSaved) };
        self.world.restore(saved).map_err(Recovery::Restore)?;
        for replay in &self.since {
            match replay {
                Replay::Apply(commands) => self.world.apply(commands).map_err(Recovery::Replay)?,
                Replay::Step(dt) => self.world.replay(*dt).map_err(Recovery::Replay)?,
            }
        }
        Ok(())
    }
}

/// Why a lost world could not be brought back.
#[derive(Debug)]
pub enum Recovery {
    NothingSaved,
    Restore(WorldError),
    Replay(WorldError),
}

impl World for Checkpointed<'_> {
    fn apply(&mut self, commands: &[Command]) -> Result<(), WorldError> {
        // Kept only once carried out: a refused batch left the world as it was.
        self.world.apply(commands)?;
        if self.saved.is_some() {
            self.since.push(Replay::Apply(commands.to_vec()));
        }
        Ok(())
    }

    fn step(&mut self, dt: f64) -> Result<Observations, WorldError> {
        let observations = self.world.step(dt)?;
        if self.saved.is_some() {
            self.since.push(Replay::Step(dt));
        }
        Ok(observations)
    }

    fn save(&mut self) -> Result<Saved, WorldError> {
        self.world.save()
    }

    fn restore(&mut self, saved: &Saved) -> Result<(), WorldError> {
        self.world.restore(saved)
    }

    fn maintain(&mut self) -> Vec<String> {
        self.world.maintain()
    }

    fn replay(&mut self, dt: f64) -> Result<(), WorldError> {
        self.world.replay(dt)
    }
}
