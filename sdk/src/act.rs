//! The safe Rust API for writing an ACT: describe the ports, implement [`Act`], export it with
//! [`export_act!`](crate::export_act).

use crate::abi;
use crate::value::{Kind, Mode, Shape, TfRef, ValueRef};
use core::ffi::c_char;

/// Whether a port is read, written or configured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    Input,
    Output,
    Parameter,
}

impl Role {
    pub const fn to_raw(self) -> u32 {
        match self {
            Role::Input => abi::MC_ROLE_INPUT,
            Role::Output => abi::MC_ROLE_OUTPUT,
            Role::Parameter => abi::MC_ROLE_PARAMETER,
        }
    }
    pub const fn from_raw(raw: u32) -> Option<Role> {
        match raw {
            abi::MC_ROLE_INPUT => Some(Role::Input),
            abi::MC_ROLE_OUTPUT => Some(Role::Output),
            abi::MC_ROLE_PARAMETER => Some(Role::Parameter),
            _ => None,
        }
    }
    pub const fn name(self) -> &'static str {
        match self {
            Role::Input => "input",
            Role::Output => "output",
            Role::Parameter => "parameter",
        }
    }
}

/// One port of a plugin, declared in a `const` table:
///
/// ```
/// use multicon_sdk::{PortSpec, Shape};
/// const PORTS: &[PortSpec] = &[
///     PortSpec::input("u", Shape::scalar()).unit("%").describe("valve position"),
///     PortSpec::parameter("gain", Shape::scalar()).default(&[1.0]).describe("static gain"),
/// ];
/// ```
#[derive(Debug, Clone, Copy)]
pub struct PortSpec {
    pub name: &'static str,
    pub role: Role,
    pub shape: Shape,
    pub unit: &'static str,
    pub description: &'static str,
    pub default: &'static [f64],
    /// Parameters only: given at create time, never changed on line.
    pub fixed: bool,
}

impl PortSpec {
    const fn new(name: &'static str, role: Role, shape: Shape) -> PortSpec {
        PortSpec { name, role, shape, unit: "", description: "", default: &[], fixed: false }
    }
    pub const fn input(name: &'static str, shape: Shape) -> PortSpec {
        PortSpec::new(name, Role::Input, shape)
    }
    pub const fn output(name: &'static str, shape: Shape) -> PortSpec {
        PortSpec::new(name, Role::Output, shape)
    }
    pub const fn parameter(name: &'static str, shape: Shape) -> PortSpec {
        PortSpec::new(name, Role::Parameter, shape)
    }
    /// The port's unit (`"degC"`, `"%"`), or, for a plugin that cannot know it, how it relates
    /// to another port of the instance: `"=y"`, the unit of whatever port `y` is wired to
    /// (a PID's setpoint is in the units of its measurement); `"Δ=y"`, a difference of such
    /// values (a residual). The host resolves these through the wiring; empty: none.
    pub const fn unit(mut self, unit: &'static str) -> PortSpec {
        self.unit = unit;
        self
    }
    pub const fn describe(mut self, description: &'static str) -> PortSpec {
        self.description = description;
        self
    }
    pub const fn default(mut self, value: &'static [f64]) -> PortSpec {
        self.default = value;
        self
    }
    /// Mark a parameter as structural (an order, a length): only settable at create time.
    pub const fn fixed(mut self) -> PortSpec {
        self.fixed = true;
        self
    }

    /// Parameter `num` of a rational filter z^-d N(z^-1)/D(z^-1), as the workspace's filters
    /// declare it (`.describe` again to name it for the plugin, e.g. a model's B).
    pub const fn z_numerator() -> PortSpec {
        PortSpec::parameter("num", Shape::vector(0))
            .default(&[1.0])
            .describe("numerator N(z^-1), ascending powers of z^-1 (order fixed once created)")
    }

    /// Parameter `den` of a rational filter z^-d N(z^-1)/D(z^-1).
    pub const fn z_denominator() -> PortSpec {
        PortSpec::parameter("den", Shape::vector(0))
            .default(&[1.0])
            .describe("denominator D(z^-1), ascending powers of z^-1; den[0] != 0 (order fixed once created)")
    }

    /// Parameter `delay` of a rational filter z^-d N(z^-1)/D(z^-1): whole samples, fixed.
    pub const fn delay_samples() -> PortSpec {
        PortSpec::parameter("delay", Shape::scalar())
            .unit("samples")
            .default(&[0.0])
            .fixed()
            .describe("pure delay d in samples")
    }
}

/// The index a step uses for the port called `name`: among the inputs for [`Role::Input`], among
/// the outputs for [`Role::Output`] (what [`StepContext::input`] and [`StepContext::output`]
/// take), and in the whole port table for [`Role::Parameter`] (what [`Act::set_param`] receives).
///
/// Meant for `const` items, where a misspelt name or a port of another role stops the build:
///
/// ```
/// use multicon_sdk::{PortSpec, Role, Shape, port};
/// const PORTS: &[PortSpec] = &[
///     PortSpec::input("u", Shape::scalar()),
///     PortSpec::output("y", Shape::scalar()),
///     PortSpec::parameter("gain", Shape::scalar()).default(&[1.0]),
/// ];
/// const U: usize = port(PORTS, Role::Input, "u");
/// const Y: usize = port(PORTS, Role::Output, "y");
/// const GAIN: usize = port(PORTS, Role::Parameter, "gain");
/// assert_eq!((U, Y, GAIN), (0, 0, 2));
/// ```
///
/// ```compile_fail
/// use multicon_sdk::{PortSpec, Role, Shape, port};
/// const PORTS: &[PortSpec] = &[PortSpec::input("u", Shape::scalar())];
/// const Y: usize = port(PORTS, Role::Output, "u"); // "u" is an input: the build fails
/// ```
pub const fn port(ports: &[PortSpec], role: Role, name: &str) -> usize {
    let mut i = 0;
    let mut of_role = 0;
    while i < ports.len() {
        let p = &ports[i];
        let same_role = p.role as u32 == role as u32;
        if same_role && str_eq(p.name, name) {
            return if matches!(role, Role::Parameter) { i } else { of_role };
        }
        if same_role {
            of_role += 1;
        }
        i += 1;
    }
    panic!("no port of this name and role in the port table")
}

/// `a == b` in a `const` context.
const fn str_eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// What a plugin says about itself.
#[derive(Debug, Clone, Copy)]
pub struct PluginInfo {
    /// The name configs use (`plugin = "NAME"`); the library file is `libmulticon_act_NAME.so`.
    pub name: &'static str,
    pub version: &'static str,
    pub description: &'static str,
    pub ports: &'static [PortSpec],
}

impl PluginInfo {
    /// Index in the port table of the port called `name`.
    pub fn port_index(&self, name: &str) -> Option<usize> {
        self.ports.iter().position(|p| p.name == name)
    }
}

/// An Advanced Control Task. The host creates one value per configured instance.
pub trait Act: Sized + Send + 'static {
    const INFO: PluginInfo;

    /// Build an instance from its parameters; an `Err` is shown to the user with the instance's
    /// place in the config.
    fn create(params: &Params<'_>, log: &Log<'_>) -> Result<Self, String>;

    /// The shape of port `port` (index in the port table) for this instance. Only called for
    /// ports whose declared shape has a zero dimension; `None` keeps the declared shape.
    fn port_shape(&self, _port: usize) -> Option<Shape> {
        None
    }

    /// One sample.
    fn step(&mut self, ctx: &mut StepContext<'_>) -> Result<(), String>;

    /// Change parameter `port` (index in the port table) on line.
    fn set_param(&mut self, port: usize, _value: ValueRef<'_>) -> Result<(), String> {
        Err(format!("parameter '{}' cannot be changed on line", Self::INFO.ports[port].name))
    }

    /// The loop changes mode; `ctx` holds the current inputs and the outputs' current values.
    fn set_mode(&mut self, _mode: Mode, _ctx: &mut StepContext<'_>) -> Result<(), String> {
        Ok(())
    }

    /// The instance's state as bytes, for replay and hot swap.
    fn save_state(&self) -> Vec<u8> {
        Vec::new()
    }

    /// Restore what `save_state` wrote.
    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        if bytes.is_empty() { Ok(()) } else { Err("this plugin keeps no state".into()) }
    }
}

/// The host's log, as a plugin sees it.
pub struct Log<'a> {
    host: Option<&'a abi::McHost>,
}

impl<'a> Log<'a> {
    /// # Safety
    /// `host` must be null or point to a valid `McHost` for `'a`.
    pub unsafe fn from_raw(host: *const abi::McHost) -> Log<'a> {
        // SAFETY: the caller guarantees `host` is null or valid for 'a.
        Log { host: unsafe { host.as_ref() } }
    }

    /// A log that discards everything (for calling an ACT directly, outside a host).
    pub fn none() -> Log<'static> {
        Log { host: None }
    }

    pub fn log(&self, level: u32, msg: &str) {
        if let Some(host) = self.host
            && let Some(log) = host.log
        {
            // SAFETY: the host gave us this callback and its user pointer for this call;
            // `msg` is valid UTF-8 of `msg.len()` bytes.
            unsafe { log(host.user, level, msg.as_ptr() as *const c_char, msg.len()) }
        }
    }
    pub fn error(&self, msg: &str) {
        self.log(abi::MC_LOG_ERROR, msg)
    }
    pub fn warn(&self, msg: &str) {
        self.log(abi::MC_LOG_WARN, msg)
    }
    pub fn info(&self, msg: &str) {
        self.log(abi::MC_LOG_INFO, msg)
    }
    pub fn debug(&self, msg: &str) {
        self.log(abi::MC_LOG_DEBUG, msg)
    }
}

/// The parameters an instance is created with, looked up by name, and the sample period it
/// will run at.
#[derive(Clone)]
pub struct Params<'a> {
    info: &'static PluginInfo,
    /// One value per parameter port, in port-table order.
    values: Vec<ValueRef<'a>>,
    period: Option<f64>,
}

impl<'a> Params<'a> {
    /// Parameters from values already checked against the port table (one per parameter port).
    pub fn new(info: &'static PluginInfo, values: Vec<ValueRef<'a>>) -> Params<'a> {
        Params { info, values, period: None }
    }

    /// The same parameters for an instance stepped every `period` seconds (`None`: not at a
    /// fixed period). Ignores a period that is not positive and finite.
    pub fn with_period(mut self, period: Option<f64>) -> Params<'a> {
        self.period = period.filter(|p| p.is_finite() && *p > 0.0);
        self
    }

    /// The sample period in seconds the instance will be stepped at, when the host steps it at
    /// a fixed one: a plugin can size period-dependent outputs or discretize a model here rather
    /// than at its first step. `None` for an instance in no loop, one a device emulator steps
    /// in real time, or a host older than ABI 1.1. Each step's context still gives the period.
    pub fn period(&self) -> Option<f64> {
        self.period
    }

    /// Parameters holding every port's declared default (for calling an ACT directly).
    pub fn defaults(info: &'static PluginInfo) -> Params<'static> {
        let values = info
            .ports
            .iter()
            .filter(|p| p.role == Role::Parameter)
            .map(|p| ValueRef { shape: default_shape(p), data: p.default })
            .collect();
        Params { info, values, period: None }
    }

    /// Replace one parameter (for calling an ACT directly, e.g. in unit tests and benchmarks).
    pub fn with(mut self, name: &str, shape: Shape, data: &'a [f64]) -> Params<'a> {
        let slot = self.slot(name).unwrap_or_else(|e| panic!("{e}"));
        self.values[slot] = ValueRef { shape, data };
        self
    }

    fn slot(&self, name: &str) -> Result<usize, String> {
        self.info
            .ports
            .iter()
            .filter(|p| p.role == Role::Parameter)
            .position(|p| p.name == name)
            .ok_or_else(|| format!("plugin '{}' has no parameter '{name}'", self.info.name))
    }

    pub fn get(&self, name: &str) -> Result<ValueRef<'a>, String> {
        Ok(self.values[self.slot(name)?])
    }

    pub fn scalar(&self, name: &str) -> Result<f64, String> {
        let v = self.get(name)?.scalar();
        if v.is_finite() { Ok(v) } else { Err(format!("parameter '{name}' must be finite")) }
    }

    pub fn flag(&self, name: &str) -> Result<bool, String> {
        Ok(self.get(name)?.flag())
    }

    /// A non-negative whole number (an order, a delay in samples, a seed).
    pub fn count(&self, name: &str) -> Result<usize, String> {
        let v = self.get(name)?.scalar();
        if v >= 0.0 && v.fract() == 0.0 && v < 1e15 {
            Ok(v as usize)
        } else {
            Err(format!("parameter '{name}' must be a whole number >= 0, got {v}"))
        }
    }

    pub fn vector(&self, name: &str) -> Result<&'a [f64], String> {
        let v = self.get(name)?;
        if v.data.iter().all(|x| x.is_finite()) {
            Ok(v.data)
        } else {
            Err(format!("parameter '{name}' must hold finite numbers"))
        }
    }

    pub fn transfer_function(&self, name: &str) -> Result<TfRef<'a>, String> {
        self.get(name)?.transfer_function().ok_or_else(|| format!("parameter '{name}' is not a transfer function"))
    }
}

/// The shape a port's default value has: the declared shape, with a dynamic vector length taken
/// from the default's length.
pub fn default_shape(port: &PortSpec) -> Shape {
    let mut shape = port.shape;
    if shape.kind == Kind::Vector && shape.dim0 == 0 {
        shape.dim0 = port.default.len() as u32;
    }
    shape
}

/// One step's view of time, mode, inputs and outputs.
pub struct StepContext<'a> {
    pub time: f64,
    pub period: f64,
    pub tick: u64,
    pub mode: Mode,
    inputs: &'a [abi::McValue],
    outputs: &'a [abi::McValueMut],
    pub log: Log<'a>,
}

impl<'a> StepContext<'a> {
    /// # Safety
    /// `ctx` must point to a valid context whose arrays and value buffers are valid for `'a`,
    /// with no other reference to the output buffers during `'a`.
    pub unsafe fn from_raw(ctx: *const abi::McStepContext) -> StepContext<'a> {
        // SAFETY: guaranteed by the caller.
        let ctx = unsafe { &*ctx };
        // SAFETY: the host passes `n_inputs` values at `inputs` (or a null pointer with zero).
        let inputs = unsafe { raw_slice(ctx.inputs, ctx.n_inputs) };
        // SAFETY: as for inputs.
        let outputs = unsafe { raw_slice(ctx.outputs, ctx.n_outputs) };
        StepContext {
            time: ctx.time,
            period: ctx.period,
            tick: ctx.tick,
            mode: Mode::from_raw(ctx.mode),
            inputs,
            outputs,
            // SAFETY: the host pointer is valid for the call, i.e. for 'a.
            log: unsafe { Log::from_raw(ctx.host) },
        }
    }

    /// Input number `i` (counting inputs only, in port-table order).
    pub fn input(&self, i: usize) -> ValueRef<'a> {
        let v = &self.inputs[i];
        ValueRef {
            shape: Shape::from_raw(v.shape).unwrap_or(Shape::scalar()),
            // SAFETY: the host guarantees `len` readable f64s at `data` for 'a.
            data: unsafe { raw_slice(v.data, v.len) },
        }
    }

    /// Shorthand for a scalar input's value.
    pub fn scalar(&self, i: usize) -> f64 {
        self.input(i).scalar()
    }

    /// Output number `i` (counting outputs only), pre-filled with the variable's current value.
    pub fn output(&mut self, i: usize) -> &mut [f64] {
        let v = &self.outputs[i];
        if v.data.is_null() || v.len == 0 {
            return &mut [];
        }
        // SAFETY: the host guarantees `len` writable f64s at `data`, not aliased by anything
        // else for 'a; `&mut self` stops two live borrows of the same output.
        unsafe { core::slice::from_raw_parts_mut(v.data, v.len) }
    }

    /// The current (held) value of scalar output `i`.
    pub fn held(&self, i: usize) -> f64 {
        let v = &self.outputs[i];
        // SAFETY: as in `output`, read-only.
        unsafe { raw_slice(v.data as *const f64, v.len) }.first().copied().unwrap_or(0.0)
    }

    /// Write scalar output `i`.
    pub fn set(&mut self, i: usize, value: f64) {
        if let Some(slot) = self.output(i).first_mut() {
            *slot = value;
        }
    }

    pub fn n_inputs(&self) -> usize {
        self.inputs.len()
    }

    pub fn n_outputs(&self) -> usize {
        self.outputs.len()
    }
}

/// A slice from a pointer and length, treating null or zero as empty.
///
/// # Safety
/// When `ptr` is not null, it must point to `len` initialised `T`s valid for `'a`.
pub unsafe fn raw_slice<'a, T>(ptr: *const T, len: usize) -> &'a [T] {
    if ptr.is_null() || len == 0 {
        &[]
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { core::slice::from_raw_parts(ptr, len) }
    }
}
