//! The simulator side: typed bindings of the `world-simulator` world and
//! [`SimulatorPlugin`], a simulator in its sandbox. Its state moves from
//! one build to the next through `snapshot`/`restore`
//! ([`SimulatorPlugin::carry`], used with [`crate::Slot::swap_with_state`]).

use crate::error::{ErrorKind, PluginError};
use crate::sandbox::{Sandbox, StoreData};
use crate::version::World;

/// Generated from `plugins/wit/simulator/0.1.0`; the host interfaces are
/// the LLM bindings' own, so one linker serves both worlds.
pub mod bindings {
    wasmtime::component::bindgen!({
        world: "world-simulator",
        path: "../../plugins/wit/simulator/0.1.0",
        with: {
            "dexter:host/log@0.1.0": crate::llm::bindings::dexter::host::log,
            "dexter:host/clock@0.1.0": crate::llm::bindings::dexter::host::clock,
            "dexter:host/config@0.1.0": crate::llm::bindings::dexter::host::config,
        },
    });
}

pub use bindings::dexter::simulator::types::{
    CommandKind, Detection, Observations, Pose, RobotCommand, RobotPose, SavedState, SubtaskState,
    SubtaskStatus,
};

/// A `world-simulator` plugin in its sandbox. A trap drops the instance
/// and with it the world; the next call would answer from a fresh, empty
/// one, so once a world is loaded that call fails with
/// [`ErrorKind::StateLost`] instead, until a scenario is loaded or a
/// snapshot restored.
pub struct SimulatorPlugin {
    sandbox: Sandbox,
    /// The instantiation holding the world, once one is loaded.
    world_in: Option<usize>,
}

type Store = wasmtime::Store<StoreData>;

impl SimulatorPlugin {
    /// Checks that the sandbox's plugin implements `world-simulator`.
    pub fn new(plugin: &crate::Plugin, sandbox: Sandbox) -> Result<SimulatorPlugin, PluginError> {
        plugin.expect(World::WorldSimulator)?;
        Ok(SimulatorPlugin { sandbox, world_in: None })
    }

    pub fn name(&self) -> &str {
        self.sandbox.name()
    }

    /// The plugin's log (see [`Sandbox::log`]).
    pub fn log(&self) -> Vec<(String, String)> {
        self.sandbox.log()
    }

    fn with<R>(
        &mut self,
        call: impl FnOnce(
            &bindings::exports::dexter::simulator::simulator::Guest,
            &mut Store,
        ) -> wasmtime::Result<R>,
    ) -> Result<R, PluginError> {
        self.sandbox.ensure()?;
        if self.world_in.is_some_and(|n| n != self.sandbox.instantiations) {
            return Err(PluginError::new(self.name(), ErrorKind::StateLost));
        }
        self.sandbox.with_instance(|store, instance| {
            let bindings = bindings::WorldSimulator::new(&mut *store, instance)?;
            call(bindings.dexter_simulator_simulator(), store)
        })
    }

    fn refused(&self, what: &str, reason: String) -> PluginError {
        PluginError::new(self.name(), ErrorKind::Refused(format!("{what}: {reason}")))
    }

    /// Loads a scenario into a fresh world (after a lost one, too).
    pub fn load_scenario(&mut self, scenario: &str) -> Result<(), PluginError> {
        self.world_in = None;
        self.with(|sim, store| sim.call_load_scenario(store, scenario))?
            .map_err(|e| self.refused("the scenario", e))?;
        self.world_in = Some(self.sandbox.instantiations);
        Ok(())
    }

    pub fn apply(&mut self, commands: &[RobotCommand]) -> Result<(), PluginError> {
        self.with(|sim, store| sim.call_apply(store, commands))?.map_err(|e| self.refused("the commands", e))
    }

    pub fn step(&mut self, dt_s: f64) -> Result<Observations, PluginError> {
        self.with(|sim, store| sim.call_step(store, dt_s))
    }

    pub fn snapshot(&mut self) -> Result<SavedState, PluginError> {
        self.with(|sim, store| sim.call_snapshot(store))
    }

    /// Replaces the world with a snapshot's (after a lost one, too).
    pub fn restore(&mut self, state: &SavedState) -> Result<(), PluginError> {
        let kept = self.world_in.take();
        let restored = self
            .with(|sim, store| sim.call_restore(store, state))?
            .map_err(|e| self.refused(&format!("the snapshot of version `{}`", state.version), e));
        // A refused snapshot leaves the world as it was.
        self.world_in = if restored.is_ok() { Some(self.sandbox.instantiations) } else { kept };
        restored
    }

    /// Moves `old`'s state into `new`: the carry step of a hot swap.
    pub fn carry(old: &mut SimulatorPlugin, new: &mut SimulatorPlugin) -> Result<(), PluginError> {
        let state = old.snapshot()?;
        new.restore(&state)
    }
}
