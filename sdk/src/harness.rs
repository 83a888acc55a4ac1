//! Drive an [`Act`] directly, without a host: for plugin unit tests and benchmarks.
//!
//! The harness owns one buffer per port and builds the same [`StepContext`] the host builds, so
//! an ACT's code runs exactly as it would under the host.

use crate::abi::{self, McStepContext, McValue, McValueMut};
use crate::act::{Act, Params, Role, default_shape};
use crate::value::{Mode, Shape};

pub struct Harness<T: Act> {
    pub act: T,
    pub period: f64,
    pub tick: u64,
    pub mode: Mode,
    inputs: Vec<(Shape, Vec<f64>)>,
    outputs: Vec<(Shape, Vec<f64>)>,
    raw_inputs: Vec<McValue>,
    raw_outputs: Vec<McValueMut>,
}

impl<T: Act> Harness<T> {
    /// Create `T` from `params` and size every port as the host would, for a loop of `period`
    /// seconds (which `create` sees, as from the host).
    pub fn new(params: &Params<'_>, period: f64) -> Result<Harness<T>, String> {
        Harness::build(params, Some(period), period)
    }

    /// Create `T` as a host does that steps it at no fixed period (`Params::period` is `None`),
    /// then step it every `period` seconds; change `period` between steps to vary it.
    pub fn without_fixed_period(params: &Params<'_>, period: f64) -> Result<Harness<T>, String> {
        Harness::build(params, None, period)
    }

    fn build(params: &Params<'_>, created_for: Option<f64>, period: f64) -> Result<Harness<T>, String> {
        let act = T::create(&params.clone().with_period(created_for), &crate::act::Log::none())?;
        let mut inputs = Vec::new();
        let mut outputs = Vec::new();
        for (i, port) in T::INFO.ports.iter().enumerate() {
            let shape = act.port_shape(i).unwrap_or(port.shape);
            let shape = if shape.is_concrete() { shape } else { default_shape(port) };
            let mut data = vec![0.0; shape.len()];
            if port.default.len() == data.len() {
                data.copy_from_slice(port.default);
            }
            match port.role {
                Role::Input => inputs.push((shape, data)),
                Role::Output => outputs.push((shape, data)),
                Role::Parameter => {}
            }
        }
        Ok(Harness {
            act,
            period,
            tick: 0,
            mode: Mode::Auto,
            inputs,
            outputs,
            raw_inputs: Vec::new(),
            raw_outputs: Vec::new(),
        })
    }

    /// Create `T` with every parameter at its declared default.
    pub fn with_defaults(period: f64) -> Result<Harness<T>, String> {
        Harness::new(&Params::defaults(&T::INFO), period)
    }

    pub fn set_input(&mut self, i: usize, value: &[f64]) {
        let slot = &mut self.inputs[i].1;
        assert_eq!(slot.len(), value.len(), "input {i} has length {}", slot.len());
        slot.copy_from_slice(value);
    }

    pub fn output(&self, i: usize) -> &[f64] {
        &self.outputs[i].1
    }

    /// Overwrite an output's held value (as an operator does in manual).
    pub fn set_output(&mut self, i: usize, value: &[f64]) {
        self.outputs[i].1.copy_from_slice(value);
    }

    /// One step at time `tick * period`; advances the tick.
    pub fn step(&mut self) -> Result<(), String> {
        let ctx = self.context();
        // SAFETY: `ctx` points into buffers this harness owns, alive and not otherwise borrowed
        // until `context` is called again.
        let mut ctx = unsafe { crate::act::StepContext::from_raw(&ctx) };
        let result = self.act.step(&mut ctx);
        self.tick += 1;
        result
    }

    /// Switch mode, calling the ACT's `set_mode` with the current values (as the host does).
    pub fn set_mode(&mut self, mode: Mode) -> Result<(), String> {
        self.mode = mode;
        let ctx = self.context();
        // SAFETY: as in `step`.
        let mut ctx = unsafe { crate::act::StepContext::from_raw(&ctx) };
        self.act.set_mode(mode, &mut ctx)
    }

    /// The step's context, as the host builds it. The port arrays are refilled in place (their
    /// capacity stays): a step through the harness allocates nothing, so it costs what the
    /// ACT's step costs (`cargo bench -p multicon --bench step_overhead`).
    fn context(&mut self) -> McStepContext {
        self.raw_inputs.clear();
        self.raw_inputs.extend(self.inputs.iter().map(|(shape, data)| McValue {
            shape: shape.to_raw(),
            data: data.as_ptr(),
            len: data.len(),
        }));
        self.raw_outputs.clear();
        self.raw_outputs.extend(self.outputs.iter_mut().map(|(shape, data)| McValueMut {
            shape: shape.to_raw(),
            data: data.as_mut_ptr(),
            len: data.len(),
        }));
        McStepContext {
            size: core::mem::size_of::<McStepContext>() as u32,
            mode: self.mode.to_raw(),
            time: self.tick as f64 * self.period,
            period: self.period,
            tick: self.tick,
            inputs: self.raw_inputs.as_ptr(),
            n_inputs: self.raw_inputs.len(),
            outputs: self.raw_outputs.as_ptr(),
            n_outputs: self.raw_outputs.len(),
            host: core::ptr::null::<abi::McHost>(),
        }
    }
}
