//! A world simulator in the host: stepping, refusals, and a hot swap in
//! the middle of a run that keeps the world's state and loses no step.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use dexter_host::simulator::{CommandKind, Pose, RobotCommand, SimulatorPlugin};
use dexter_host::{ErrorKind, Grant, Host, Limits, Plugin, Sandbox, Slot};
use dexter_plugins::testing::LINE_WORLD;

const SCENARIO: &str = r#"{"robots": [{"name": "uav1", "x": 0, "y": 0, "speed": 2.0},
                                      {"name": "ugv1", "x": 10, "y": 0, "speed": 0.5}],
                           "subtask_seconds": 1.0}"#;

fn simulator(host: &Host, version: &str) -> SimulatorPlugin {
    simulator_with(host, version, Limits::default())
}

fn simulator_with(host: &Host, version: &str, limits: Limits) -> SimulatorPlugin {
    let plugin =
        Plugin::with_manifest(host, LINE_WORLD.name, LINE_WORLD.wasm, Some(LINE_WORLD.manifest)).unwrap();
    let config = BTreeMap::from([("version".to_string(), version.to_string())]);
    let sandbox = Sandbox::new(host, &plugin, limits, Grant::config(config)).unwrap();
    SimulatorPlugin::new(&plugin, sandbox).unwrap()
}

fn move_to(robot: &str, x: f64, y: f64) -> RobotCommand {
    RobotCommand { robot: robot.into(), kind: CommandKind::MoveTo(Pose { x, y, heading: 0.0 }) }
}

#[test]
fn a_simulator_steps_and_refuses_bad_input_by_name() {
    let host = Host::new(None).unwrap();
    let mut sim = simulator(&host, "line-world/1");
    sim.load_scenario(SCENARIO).unwrap();
    sim.apply(&[
        move_to("uav1", 3.0, 4.0),
        RobotCommand { robot: "ugv1".into(), kind: CommandKind::StartSubtask("sample".into()) },
    ])
    .unwrap();
    let seen = sim.step(1.0).unwrap();
    assert_eq!(seen.time_s, 1.0);
    let uav = &seen.poses[0].pose;
    assert!((uav.x - 1.2).abs() < 1e-9 && (uav.y - 1.6).abs() < 1e-9, "{uav:?}");
    assert_eq!(seen.subtasks.len(), 1);
    let seen = sim.step(2.0).unwrap();
    assert_eq!((seen.poses[0].pose.x, seen.poses[0].pose.y), (3.0, 4.0), "arrived, not overshot");

    let error = sim.apply(&[move_to("ghost", 0.0, 0.0)]).unwrap_err();
    assert_eq!(error.kind, ErrorKind::Refused("the commands: no robot `ghost`".into()));
    let error =
        sim.load_scenario("{\"robots\": [{\"name\": \"r\", \"x\": 0, \"y\": 0, \"speed\": 0}]}").unwrap_err();
    assert!(
        error.to_string().starts_with("plugin `line-world` refused the scenario: robot `r` has speed 0"),
        "{error}"
    );
}

#[test]
fn a_swap_mid_run_keeps_the_state_and_loses_no_step_and_a_bad_restore_keeps_the_old_build() {
    let host = Host::new(None).unwrap();
    let mut first = simulator(&host, "line-world/1");
    first.load_scenario(SCENARIO).unwrap();
    first.apply(&[move_to("ugv1", 10.0, 1e9)]).unwrap();
    let slot = Arc::new(Slot::new(first));
    let (done, stop) = (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicBool::new(false)));
    let runner = {
        let (slot, done, stop) = (slot.clone(), done.clone(), stop.clone());
        std::thread::spawn(move || {
            let mut observed = Vec::new();
            while !stop.load(Ordering::SeqCst) {
                observed.push(slot.call(|sim| sim.step(0.25).expect("every step is answered")));
                done.fetch_add(1, Ordering::SeqCst);
            }
            observed
        })
    };
    // Swaps happen while steps run: wait for some steps before each.
    let wait_for = |n: usize| {
        while done.load(Ordering::SeqCst) < n {
            std::thread::yield_now();
        }
    };
    wait_for(100);
    // A new build of the same version takes the state.
    let generation =
        slot.swap_with_state(simulator(&host, "line-world/1"), |_| Ok(()), SimulatorPlugin::carry).unwrap();
    assert_eq!(generation, 1);
    let after_swap = done.load(Ordering::SeqCst);
    wait_for(after_swap + 100);
    // A build that reads another version refuses the snapshot: no swap.
    let error = slot
        .swap_with_state(simulator(&host, "line-world/2"), |_| Ok(()), SimulatorPlugin::carry)
        .unwrap_err();
    assert!(error.to_string().contains("refused the snapshot of version `line-world/1`"), "{error}");
    assert_eq!(slot.generation(), 1);
    wait_for(done.load(Ordering::SeqCst) + 100);
    stop.store(true, Ordering::SeqCst);

    let observed = runner.join().unwrap();
    // Time advanced by exactly one step per call, across the swap: no step
    // was lost, none was run on a retired build.
    for (i, seen) in observed.iter().enumerate() {
        assert_eq!(seen.time_s, 0.25 * (i + 1) as f64, "step {i}");
        let y = seen.poses[1].pose.y;
        assert!((y - 0.125 * (i + 1) as f64).abs() < 1e-9, "step {i}: y = {y}");
    }
    assert!(observed.len() >= after_swap + 200 && after_swap >= 100);
    let last = slot.call(|sim| sim.step(0.0)).unwrap();
    assert_eq!(last.time_s, 0.25 * observed.len() as f64);
}

#[test]
fn a_world_lost_in_a_crash_is_an_error_until_it_is_restored() {
    let host = Host::new(None).unwrap();
    let mut sim = simulator(&host, "line-world/1");
    sim.load_scenario(SCENARIO).unwrap();
    sim.apply(&[move_to("uav1", 100.0, 0.0)]).unwrap();
    sim.step(1.0).unwrap();
    let saved = sim.snapshot().unwrap();
    let crash = RobotCommand { robot: "uav1".into(), kind: CommandKind::StartSubtask("crash".into()) };
    assert!(matches!(sim.apply(&[crash]).unwrap_err().kind, ErrorKind::Trap(_)));
    // The fresh instance has an empty world: a step must not pretend.
    assert_eq!(sim.step(1.0).unwrap_err().kind, ErrorKind::StateLost);
    sim.restore(&saved).unwrap();
    let seen = sim.step(1.0).unwrap();
    assert_eq!((seen.time_s, seen.poses[0].pose.x), (2.0, 4.0));
}

#[test]
fn a_guest_sleeping_in_the_host_is_stopped_at_its_deadline() {
    let host = Host::new(None).unwrap();
    let limits = Limits { deadline: std::time::Duration::from_millis(300), ..Limits::default() };
    let mut sim = simulator_with(&host, "line-world/1", limits);
    sim.load_scenario(SCENARIO).unwrap();
    let sleep = RobotCommand { robot: "uav1".into(), kind: CommandKind::StartSubtask("sleep".into()) };
    let started = std::time::Instant::now();
    let error = sim.apply(&[sleep]).unwrap_err();
    assert_eq!(error.kind, ErrorKind::Deadline { milliseconds: 300 });
    assert!(started.elapsed() < std::time::Duration::from_secs(5), "took {:?}", started.elapsed());
}
