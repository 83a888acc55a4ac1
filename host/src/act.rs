//! What the engine steps: an ACT instance, wherever it runs. The engine holds every task's
//! instance behind [`Act`], so an instance in this process ([`Instance`], through the C ABI),
//! one in a child process (an isolated instance) and one swapped for a rebuilt plugin while the
//! loop runs look the same to it.

use crate::ffi::plugin::{Instance, PluginLibrary, Tick};
use multicon_sdk::Shape;
use std::sync::Arc;

/// Input `i`'s current data, for one call.
pub type InputFn<'a, 'b> = &'b dyn Fn(usize) -> &'a [f64];

/// One instance of a plugin, as the engine drives it. Every call is on the control thread, at
/// a tick or between ticks; an error is the instance's reason, which the engine reports with
/// its name.
pub trait Act: Send {
    /// The instance's name in the config.
    fn name(&self) -> &str;
    /// The plugin it is an instance of: name, version, port table.
    fn library(&self) -> &Arc<PluginLibrary>;
    /// The instance's input shapes, in port-table order of the inputs.
    fn input_shapes(&self) -> &[Shape];
    /// The instance's output shapes, in port-table order of the outputs.
    fn output_shapes(&self) -> &[Shape];
    /// One step: `outputs` hold the outputs' current values and the instance overwrites them.
    fn step<'a>(&mut self, tick: Tick, input: InputFn<'a, '_>, outputs: &mut [Vec<f64>]) -> Result<(), String>;
    /// The loop's mode changed to `tick.mode`, with the current values (bumpless transfer).
    fn set_mode<'a>(&mut self, tick: Tick, input: InputFn<'a, '_>, outputs: &mut [Vec<f64>]) -> Result<(), String>;
    /// Change parameter `port` on line; the instance may refuse with a reason.
    fn set_param(&mut self, port: usize, shape: Shape, data: &[f64]) -> Result<(), String>;
    /// The instance's state as opaque bytes ([`Act::load_state`] continues from them).
    fn save_state(&mut self) -> Result<Vec<u8>, String>;
    /// Continue from bytes [`Act::save_state`] gave (of this plugin, at this config).
    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String>;
    /// Restarts of the instance's process so far (an isolated instance; 0 for one in process).
    fn restarts(&self) -> u64 {
        0
    }
    /// Between ticks, a faulted instance's chance to come back: an isolated one starts its
    /// process again once its back-off has passed, without waiting for it. True when it can be
    /// called again (a switch of its loop to auto then resumes it).
    fn revive(&mut self) -> bool {
        true
    }
}

impl Act for Instance {
    fn name(&self) -> &str {
        &self.name
    }
    fn library(&self) -> &Arc<PluginLibrary> {
        &self.library
    }
    fn input_shapes(&self) -> &[Shape] {
        Instance::input_shapes(self)
    }
    fn output_shapes(&self) -> &[Shape] {
        Instance::output_shapes(self)
    }
    fn step<'a>(&mut self, tick: Tick, input: InputFn<'a, '_>, outputs: &mut [Vec<f64>]) -> Result<(), String> {
        Instance::step(self, tick, input, outputs)
    }
    fn set_mode<'a>(&mut self, tick: Tick, input: InputFn<'a, '_>, outputs: &mut [Vec<f64>]) -> Result<(), String> {
        Instance::set_mode(self, tick, input, outputs)
    }
    fn set_param(&mut self, port: usize, shape: Shape, data: &[f64]) -> Result<(), String> {
        Instance::set_param(self, port, shape, data)
    }
    fn save_state(&mut self) -> Result<Vec<u8>, String> {
        Instance::save_state(self)
    }
    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        Instance::load_state(self, bytes)
    }
}
