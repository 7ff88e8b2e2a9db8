//! `line-world`: the smallest honest world simulator, for the host's tests
//! of stepping and hot swap. Robots move in straight lines towards their
//! goal at their speed; a `start-subtask` runs for a fixed time. The whole
//! state is JSON in a snapshot tagged with the config value `version`
//! (default `line-world/1`), and a build refuses a snapshot of another
//! version, so a test can build two "versions" from one component. A
//! subtask named `crash` makes it trap, one named `sleep` sleeps an hour.

use std::cell::RefCell;

use serde::{Deserialize, Serialize};

wit_bindgen::generate!({
    world: "world-simulator",
    path: "../wit/simulator/0.1.0",
    generate_all,
});

use dexter::host::config;
use dexter::simulator::types::{
    CommandKind, Observations, Pose, RobotCommand, RobotPose, SavedState, SubtaskState, SubtaskStatus,
};
use exports::dexter::simulator::simulator::Guest;

#[derive(Clone, Default, Serialize, Deserialize)]
struct Robot {
    name: String,
    x: f64,
    y: f64,
    speed: f64,
    goal: Option<(f64, f64)>,
    /// The running subtask and the seconds it has left.
    subtask: Option<(String, f64)>,
}

#[derive(Clone, Default, Serialize, Deserialize)]
struct World {
    time_s: f64,
    robots: Vec<Robot>,
    subtask_seconds: f64,
}

#[derive(Deserialize)]
struct Scenario {
    robots: Vec<ScenarioRobot>,
    #[serde(default = "default_subtask_seconds")]
    subtask_seconds: f64,
}

fn default_subtask_seconds() -> f64 {
    5.0
}

#[derive(Deserialize)]
struct ScenarioRobot {
    name: String,
    x: f64,
    y: f64,
    speed: f64,
}

thread_local! {
    static WORLD: RefCell<World> = RefCell::new(World::default());
}

fn version() -> String {
    config::get("version").unwrap_or_else(|| "line-world/1".to_string())
}

struct LineWorld;

impl Guest for LineWorld {
    fn load_scenario(scenario: String) -> Result<(), String> {
        let scenario: Scenario =
            serde_json::from_str(&scenario).map_err(|e| format!("not a scenario: {e}"))?;
        if let Some(r) = scenario.robots.iter().find(|r| r.speed.is_nan() || r.speed <= 0.0) {
            return Err(format!("robot `{}` has speed {}; it must be positive", r.name, r.speed));
        }
        let robots = scenario
            .robots
            .into_iter()
            .map(|r| Robot { name: r.name, x: r.x, y: r.y, speed: r.speed, ..Robot::default() })
            .collect();
        WORLD.with(|w| {
            *w.borrow_mut() = World { time_s: 0.0, robots, subtask_seconds: scenario.subtask_seconds }
        });
        Ok(())
    }

    fn apply(commands: Vec<RobotCommand>) -> Result<(), String> {
        WORLD.with(|w| {
            let mut world = w.borrow_mut();
            let seconds = world.subtask_seconds;
            for command in commands {
                let robot = world
                    .robots
                    .iter_mut()
                    .find(|r| r.name == command.robot)
                    .ok_or_else(|| format!("no robot `{}`", command.robot))?;
                match command.kind {
                    CommandKind::MoveTo(pose) => robot.goal = Some((pose.x, pose.y)),
                    // A way for tests to make the guest trap.
                    CommandKind::StartSubtask(name) if name == "crash" => panic!("asked to crash"),
                    // And wait in the host, where no epoch reaches.
                    CommandKind::StartSubtask(name) if name == "sleep" => {
                        std::thread::sleep(std::time::Duration::from_secs(3600))
                    }
                    CommandKind::StartSubtask(name) => robot.subtask = Some((name, seconds)),
                    CommandKind::Stop => {
                        robot.goal = None;
                        robot.subtask = None;
                    }
                }
            }
            Ok(())
        })
    }

    fn step(dt_s: f64) -> Observations {
        WORLD.with(|w| {
            let mut world = w.borrow_mut();
            let dt = dt_s.max(0.0);
            world.time_s += dt;
            let mut subtasks = Vec::new();
            for robot in &mut world.robots {
                if let Some((gx, gy)) = robot.goal {
                    let (dx, dy) = (gx - robot.x, gy - robot.y);
                    let distance = (dx * dx + dy * dy).sqrt();
                    let reach = robot.speed * dt;
                    if distance <= reach {
                        (robot.x, robot.y, robot.goal) = (gx, gy, None);
                    } else {
                        robot.x += dx / distance * reach;
                        robot.y += dy / distance * reach;
                    }
                }
                if let Some((name, left)) = robot.subtask.take() {
                    let left = left - dt;
                    let state = if left <= 0.0 { SubtaskState::Done } else { SubtaskState::Running };
                    subtasks.push(SubtaskStatus {
                        robot: robot.name.clone(),
                        subtask: name.clone(),
                        state,
                        delay_s: 0.0,
                    });
                    if left > 0.0 {
                        robot.subtask = Some((name, left));
                    }
                }
            }
            Observations {
                time_s: world.time_s,
                poses: world
                    .robots
                    .iter()
                    .map(|r| RobotPose { robot: r.name.clone(), pose: Pose { x: r.x, y: r.y, heading: 0.0 } })
                    .collect(),
                detections: Vec::new(),
                subtasks,
                failures: Vec::new(),
            }
        })
    }

    fn snapshot() -> SavedState {
        WORLD.with(|w| SavedState {
            version: version(),
            data: serde_json::to_vec(&*w.borrow()).unwrap_or_default(),
        })
    }

    fn restore(state: SavedState) -> Result<(), String> {
        if state.version != version() {
            return Err(format!("this build reads snapshots of `{}`, not `{}`", version(), state.version));
        }
        let world: World =
            serde_json::from_slice(&state.data).map_err(|e| format!("a corrupt snapshot: {e}"))?;
        WORLD.with(|w| *w.borrow_mut() = world);
        Ok(())
    }
}

export!(LineWorld);
