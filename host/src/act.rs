//! What the engine steps: an ACT instance, wherever it runs. The engine holds every task's
//! instance behind [`Act`], so an instance in this process ([`Instance`], through the C ABI),
//! one in a child process (an isolated instance) and one swapped for a rebuilt plugin while the
//! loop runs look the same to it.

use crate::ffi::plugin::{Instance, PluginLibrary, Tick};
pub use crate::outputs::Outputs;
pub use crate::pool::Span;
use crate::pool::VarId;
use multicon_sdk::Shape;
use std::sync::Arc;

/// A step's inputs: input `i`'s current value ([`Inputs::get`]). A loop's tasks read them at
/// places in the pool the engine looked up once; tests and benchmarks give plain slices. One
/// concrete type, not a closure behind a pointer: an in-process step reads its inputs with no
/// call per input.
#[derive(Clone, Copy)]
pub enum Inputs<'a> {
    /// Each input at its place: in the pool's `values`, or in `delayed` (the loop's copies,
    /// taken at the start of the tick, of the variables its tasks read with `delay = 1`, one
    /// after the other).
    Placed { values: &'a [f64], delayed: &'a [f64], places: &'a [InputPlace] },
    /// Input `i` is `slices[i]`.
    Slices(&'a [&'a [f64]]),
}

impl<'a> Inputs<'a> {
    #[inline]
    pub fn get(&self, i: usize) -> &'a [f64] {
        match *self {
            Inputs::Placed { values, delayed, places } => match places[i] {
                InputPlace::Pool(_, at) => &values[at.start..at.end],
                InputPlace::Delayed(_, at) => &delayed[at.start..at.end],
            },
            Inputs::Slices(slices) => slices[i],
        }
    }
}

/// Where an input's value is in a tick.
#[derive(Debug, Clone, Copy)]
pub enum InputPlace {
    /// A variable, and where its value is in the pool's values.
    Pool(VarId, Span),
    /// A variable read with `delay = 1`, and where its copy is among the loop's start-of-tick
    /// copies.
    Delayed(VarId, Span),
}

impl InputPlace {
    /// The pool variable the input reads.
    pub fn var(self) -> VarId {
        match self {
            InputPlace::Pool(var, _) | InputPlace::Delayed(var, _) => var,
        }
    }
}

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
    fn step(&mut self, tick: &Tick, inputs: &Inputs<'_>, outputs: &mut Outputs) -> Result<(), String>;
    /// The loop's mode changed to `tick.mode`, with the current values (bumpless transfer).
    fn set_mode(&mut self, tick: &Tick, inputs: &Inputs<'_>, outputs: &mut Outputs) -> Result<(), String>;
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
    fn step(&mut self, tick: &Tick, inputs: &Inputs<'_>, outputs: &mut Outputs) -> Result<(), String> {
        Instance::step(self, *tick, |i| inputs.get(i), outputs)
    }
    fn set_mode(&mut self, tick: &Tick, inputs: &Inputs<'_>, outputs: &mut Outputs) -> Result<(), String> {
        Instance::set_mode(self, *tick, |i| inputs.get(i), outputs)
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
