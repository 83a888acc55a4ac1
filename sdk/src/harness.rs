//! Drive an [`Act`] directly, without a host: for plugin unit tests and benchmarks.
//!
//! The harness owns one buffer per port and builds the same [`StepContext`](crate::StepContext) the host builds, so
//! an ACT's code runs exactly as it would under the host. It makes the checks the SDK's C layer
//! makes before it calls the ACT (parameter ranges at create time; role, fixed and range for an
//! on-line change through [`Harness::set_param`]).
//!
//! ```
//! # use multicon_sdk::{Act, Log, Params, PluginInfo, PortSpec, Role, Shape, StepContext, ValueRef, port};
//! # const PORTS: &[PortSpec] = &[
//! #     PortSpec::input("u", Shape::scalar()),
//! #     PortSpec::output("y", Shape::scalar()),
//! #     PortSpec::parameter("k", Shape::scalar()).default(&[1.0]).range(0.0, 10.0),
//! # ];
//! # const IN_U: usize = port(PORTS, Role::Input, "u");
//! # const OUT_Y: usize = port(PORTS, Role::Output, "y");
//! # const PORT_K: usize = port(PORTS, Role::Parameter, "k");
//! # struct Gain { k: f64 }
//! # impl Act for Gain {
//! #     const INFO: PluginInfo = PluginInfo { name: "gain", version: "1", description: "y = k u", ports: PORTS };
//! #     fn create(params: &Params<'_>, _: &Log<'_>) -> Result<Self, String> { Ok(Gain { k: params.scalar("k")? }) }
//! #     fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String> {
//! #         ctx.set(OUT_Y, self.k * ctx.scalar(IN_U));
//! #         Ok(())
//! #     }
//! #     fn set_param(&mut self, _: usize, v: ValueRef<'_>) -> Result<(), String> { self.k = v.scalar(); Ok(()) }
//! # }
//! use multicon_sdk::harness::Harness;
//! let mut h: Harness<Gain> = Harness::with_defaults(1.0).unwrap();
//! h.set_input(IN_U, &[2.0]);
//! h.step().unwrap();
//! assert_eq!(h.output(OUT_Y), [2.0]);
//! h.set_param(PORT_K, &[3.0]).unwrap();
//! assert_eq!(h.set_param(PORT_K, &[11.0]).unwrap_err(), "parameter 'k' must be within [0, 10], got 11");
//! ```

use crate::abi::{self, McStepContext, McValue, McValueMut};
use crate::act::{Act, Params, Role, default_shape};
use crate::value::{Kind, Mode, Shape, ValueRef};

/// One instance of `T` with a buffer per input and output, stepped as the host steps it.
pub struct Harness<T: Act> {
    /// The instance, for calling it directly (`save_state`, or state a test inspects).
    pub act: T,
    /// The period of the next steps, in seconds (`StepContext::period`).
    pub period: f64,
    /// The tick of the next step; its time is `tick * period`.
    pub tick: u64,
    /// The mode of the next steps; change it with [`Harness::set_mode`] to call `set_mode`.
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
        params.check_ranges()?;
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

    /// Set input number `i` (counting inputs only) for the next steps; panics on a length other
    /// than the input's.
    pub fn set_input(&mut self, i: usize, value: &[f64]) {
        let slot = &mut self.inputs[i].1;
        assert_eq!(slot.len(), value.len(), "input {i} has length {}", slot.len());
        slot.copy_from_slice(value);
    }

    /// Output number `i` (counting outputs only): what the last step wrote, or held.
    pub fn output(&self, i: usize) -> &[f64] {
        &self.outputs[i].1
    }

    /// Overwrite an output's held value (as an operator does in manual).
    pub fn set_output(&mut self, i: usize, value: &[f64]) {
        self.outputs[i].1.copy_from_slice(value);
    }

    /// Change parameter `port` (index in the port table) on line as the host does: refused,
    /// without calling the ACT, unless it is a parameter that is not fixed and `value` is within
    /// its range; then [`Act::set_param`] with the value shaped as the parameter (a vector of
    /// dynamic length takes `value`'s length).
    pub fn set_param(&mut self, port: usize, value: &[f64]) -> Result<(), String> {
        let spec = T::INFO.ports.get(port).ok_or_else(|| format!("no port number {port}"))?;
        spec.check_change(value)?;
        let mut shape = spec.shape;
        if shape.kind == Kind::Vector && shape.dim0 == 0 {
            shape.dim0 = value.len() as u32;
        }
        if shape.len() != value.len() {
            return Err(format!("a {shape} needs {} numbers, got {}", shape.len(), value.len()));
        }
        self.act.set_param(port, ValueRef { shape, data: value })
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

    /// Whether `T`'s saved state is all it needs to continue exactly where it was, as a snapshot
    /// or a hot swap relies on: steps an instance made from `params` `before` times, loads its
    /// [`save_state`](Act::save_state) into a second instance made from the same parameters, then
    /// steps both `after` times and compares every output bit for bit. `drive(tick, harness)`
    /// sets each step's inputs (the same for both instances). The error names the first output
    /// that differs, and the step.
    pub fn check_resume(
        params: &Params<'_>,
        period: f64,
        before: u64,
        after: u64,
        mut drive: impl FnMut(u64, &mut Harness<T>),
    ) -> Result<(), String> {
        let mut first = Harness::<T>::new(params, period)?;
        for _ in 0..before {
            drive(first.tick, &mut first);
            first.step()?;
        }
        let mut second = Harness::<T>::new(params, period)?;
        second.tick = first.tick;
        second.mode = first.mode;
        second.outputs.clone_from(&first.outputs);
        second.act.load_state(&first.act.save_state()).map_err(|e| format!("load_state: {e}"))?;
        for _ in 0..after {
            let tick = first.tick;
            drive(tick, &mut first);
            drive(tick, &mut second);
            first.step()?;
            second.step().map_err(|e| format!("the resumed instance at tick {tick}: {e}"))?;
            for (i, ((_, a), (_, b))) in first.outputs.iter().zip(&second.outputs).enumerate() {
                let same = a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
                if !same {
                    let name = T::INFO.ports.iter().filter(|p| p.role == Role::Output).nth(i).map_or("?", |p| p.name);
                    return Err(format!("output '{name}' at tick {tick}: {a:?} continued, {b:?} resumed"));
                }
            }
        }
        Ok(())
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
