//! The safe Rust API for writing an ACT: describe the ports, implement [`Act`], export it with
//! [`export_act!`](crate::export_act).

use crate::abi;
use crate::value::{Kind, Mode, Shape, TfRef, ValueRef};
use core::ffi::c_char;

/// Whether a port is read, written or configured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// Read from the pool before every step ([`StepContext::input`]).
    Input,
    /// Written to the pool after every step ([`StepContext::output`]).
    Output,
    /// Given at create time ([`Params`]) and, unless [fixed](PortSpec::fixed), changeable on
    /// line ([`Act::set_param`]).
    Parameter,
}

impl Role {
    /// The ABI's `MC_ROLE_*` constant.
    pub const fn to_raw(self) -> u32 {
        match self {
            Role::Input => abi::MC_ROLE_INPUT,
            Role::Output => abi::MC_ROLE_OUTPUT,
            Role::Parameter => abi::MC_ROLE_PARAMETER,
        }
    }
    /// The role of an `MC_ROLE_*` constant; `None` for an unknown one.
    pub const fn from_raw(raw: u32) -> Option<Role> {
        match raw {
            abi::MC_ROLE_INPUT => Some(Role::Input),
            abi::MC_ROLE_OUTPUT => Some(Role::Output),
            abi::MC_ROLE_PARAMETER => Some(Role::Parameter),
            _ => None,
        }
    }
    /// "input", "output" or "parameter", for messages.
    pub const fn name(self) -> &'static str {
        match self {
            Role::Input => "input",
            Role::Output => "output",
            Role::Parameter => "parameter",
        }
    }
}

/// One port of a plugin, declared in a `const` table that the plugin's [`PluginInfo`] points at:
///
/// ```
/// use multicon_sdk::{PortSpec, Shape};
/// const PORTS: &[PortSpec] = &[
///     PortSpec::input("u", Shape::scalar()).unit("%").describe("valve position"),
///     PortSpec::parameter("gain", Shape::scalar()).default(&[1.0]).range(0.0, 10.0).describe("static gain"),
/// ];
/// ```
///
/// A step finds a port by its index, which [`port`] computes from the name when the plugin
/// compiles.
#[derive(Debug, Clone, Copy)]
pub struct PortSpec {
    /// The name configs use (`alias = { NAME = ... }`, `params = { NAME = ... }`); unique in the
    /// table.
    pub name: &'static str,
    /// Read, written or configured.
    pub role: Role,
    /// Kind and dimensions; a zero dimension is set per instance by [`Act::port_shape`] (or, for
    /// a vector parameter, by the length of the value given).
    pub shape: Shape,
    /// Engineering unit, e.g. "degC", "%", "1/s"; empty when dimensionless.
    pub unit: &'static str,
    /// One line for `multicon plugins NAME` and the operator's `ls`.
    pub description: &'static str,
    /// The value of an input nothing writes, and of a parameter a config does not give; empty
    /// means zeros. For a vector of dynamic length it also gives the default length.
    pub default: &'static [f64],
    /// Parameters only: given at create time, never changed on line.
    pub fixed: bool,
    /// Parameters only: the closed interval `[min, max]` every number of the value must lie in.
    /// The SDK refuses a value outside it, with the reason, before [`Act::create`] or
    /// [`Act::set_param`] sees it. Not part of the ABI: a host does not see it.
    pub range: Option<(f64, f64)>,
    /// NaN and ±infinity are meaningful values (e.g. an infinite limit: none), which a config
    /// may give; without it the host gives the port finite values only.
    pub non_finite: bool,
}

impl PortSpec {
    const fn new(name: &'static str, role: Role, shape: Shape) -> PortSpec {
        PortSpec {
            name,
            role,
            shape,
            unit: "",
            description: "",
            default: &[],
            fixed: false,
            range: None,
            non_finite: false,
        }
    }
    /// An input port: read from its pool variable before every step.
    pub const fn input(name: &'static str, shape: Shape) -> PortSpec {
        PortSpec::new(name, Role::Input, shape)
    }
    /// An output port: written to its pool variable after every step.
    pub const fn output(name: &'static str, shape: Shape) -> PortSpec {
        PortSpec::new(name, Role::Output, shape)
    }
    /// A parameter: given at create time, changeable on line unless [fixed](Self::fixed).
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
    /// The one-line description users see.
    pub const fn describe(mut self, description: &'static str) -> PortSpec {
        self.description = description;
        self
    }
    /// The default value (see [`PortSpec::default`](PortSpec#structfield.default)).
    pub const fn default(mut self, value: &'static [f64]) -> PortSpec {
        self.default = value;
        self
    }
    /// Mark a parameter as structural (an order, a length): only settable at create time.
    pub const fn fixed(mut self) -> PortSpec {
        self.fixed = true;
        self
    }
    /// Refuse values of this parameter outside `[min, max]` (every element, for a vector), with
    /// a message naming the parameter and the range. Say the range in the description too:
    /// hosts do not see it.
    pub const fn range(mut self, min: f64, max: f64) -> PortSpec {
        self.range = Some((min, max));
        self
    }

    /// `Ok` when `value` may be given to this port as a parameter: it is a parameter and every
    /// number lies in its declared [range](Self::range).
    pub fn check_parameter(&self, value: &[f64]) -> Result<(), String> {
        if self.role != Role::Parameter {
            return Err(format!("'{}' is an {}, not a parameter", self.name, self.role.name()));
        }
        let Some((min, max)) = self.range else { return Ok(()) };
        match value.iter().find(|v| !(**v >= min && **v <= max)) {
            None => Ok(()),
            Some(v) if value.len() == 1 => {
                Err(format!("parameter '{}' must be within [{min}, {max}], got {v}", self.name))
            }
            Some(v) => {
                Err(format!("every element of parameter '{}' must be within [{min}, {max}], got {v}", self.name))
            }
        }
    }

    /// Let a config give this parameter NaN or ±infinity (`inf` in TOML), which the plugin gives a
    /// meaning (e.g. no limit) and checks itself; other ports get finite values only.
    pub const fn non_finite(mut self) -> PortSpec {
        self.non_finite = true;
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

impl PortSpec {
    /// `Ok` when `value` may replace this parameter on line: a parameter, not fixed, in range.
    pub(crate) fn check_change(&self, value: &[f64]) -> Result<(), String> {
        if self.role == Role::Parameter && self.fixed {
            return Err(format!("parameter '{}' is fixed at create time", self.name));
        }
        self.check_parameter(value)
    }
}

/// The index a step uses for the port called `name`: among the inputs for [`Role::Input`], among
/// the outputs for [`Role::Output`] (what [`StepContext::input`] and [`StepContext::output`]
/// take), and in the whole port table for [`Role::Parameter`] (what [`Act::set_param`] receives).
///
/// Meant for `const` items, where a misspelt name, a port of another role or a name that two
/// ports share stops the build:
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
/// `const` indices are patterns, so `set_param` can `match port { GAIN => ..., _ => ... }`.
///
/// ```compile_fail,E0080
/// use multicon_sdk::{PortSpec, Role, Shape, port};
/// const PORTS: &[PortSpec] = &[PortSpec::input("u", Shape::scalar())];
/// const Y: usize = port(PORTS, Role::Output, "u"); // "u" is an input: the build fails
/// ```
///
/// ```compile_fail,E0080
/// use multicon_sdk::{PortSpec, Role, Shape, port};
/// const PORTS: &[PortSpec] = &[PortSpec::input("u", Shape::scalar())];
/// const U: usize = port(PORTS, Role::Input, "v"); // no port "v": the build fails
/// ```
///
/// ```compile_fail,E0080
/// use multicon_sdk::{PortSpec, Role, Shape, port};
/// const PORTS: &[PortSpec] = &[PortSpec::input("u", Shape::scalar()), PortSpec::output("u", Shape::scalar())];
/// const U: usize = port(PORTS, Role::Input, "u"); // two ports called "u": the build fails
/// ```
pub const fn port(ports: &[PortSpec], role: Role, name: &str) -> usize {
    let at = table_index(ports, role, name);
    if matches!(role, Role::Parameter) {
        return at;
    }
    let mut i = 0;
    let mut of_role = 0;
    while i < at {
        if ports[i].role as u32 == role as u32 {
            of_role += 1;
        }
        i += 1;
    }
    of_role
}

/// The index in the whole port table of the port called `name`, which must have role `role`:
/// what [`Act::port_shape`] receives (for an input or output of dynamic size), and, for a
/// parameter, the same as [`port`]. Checked like [`port`] when used in a `const` item:
///
/// ```
/// use multicon_sdk::{PortSpec, Role, Shape, table_index};
/// const PORTS: &[PortSpec] = &[
///     PortSpec::input("u", Shape::scalar()),
///     PortSpec::output("y", Shape::scalar()),
///     PortSpec::output("model", Shape::transfer_function(0, 0)),
/// ];
/// const PORT_MODEL: usize = table_index(PORTS, Role::Output, "model");
/// assert_eq!(PORT_MODEL, 2);
/// ```
pub const fn table_index(ports: &[PortSpec], role: Role, name: &str) -> usize {
    let mut found = None;
    let mut i = 0;
    while i < ports.len() {
        if str_eq(ports[i].name, name) {
            if found.is_some() {
                panic!("two ports of the table have this name (the host refuses such a plugin)");
            }
            found = Some(i);
        }
        i += 1;
    }
    match found {
        None => panic!("no port of this name in the port table"),
        Some(i) if ports[i].role as u32 != role as u32 => panic!("the port of this name has another role"),
        Some(i) => i,
    }
}

/// Panics when two ports of `ports` share a name: the host refuses such a plugin, since configs
/// alias ports by name. Called in a `const` (as `port` and `table_index` are), it refuses the
/// table when the plugin compiles; for tables assembled from parts, e.g. a shared shell's.
pub const fn assert_unique_names(ports: &[PortSpec]) {
    let mut i = 0;
    while i < ports.len() {
        let mut j = 0;
        while j < i {
            if str_eq(ports[i].name, ports[j].name) {
                panic!("two ports of the table have one name (the host refuses such a plugin)");
            }
            j += 1;
        }
        i += 1;
    }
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

/// What a plugin says about itself: [`Act::INFO`].
#[derive(Debug, Clone, Copy)]
pub struct PluginInfo {
    /// The name configs use (`plugin = "NAME"`); the library file is `libmulticon_act_NAME.so`.
    pub name: &'static str,
    /// The plugin's own version (usually `env!("CARGO_PKG_VERSION")`), shown by
    /// `multicon plugins` and recorded with a run.
    pub version: &'static str,
    /// One line for `multicon plugins`.
    pub description: &'static str,
    /// The port table: a `const PORTS: &[PortSpec]` whose indices [`port`] computes.
    pub ports: &'static [PortSpec],
}

impl PluginInfo {
    /// Index in the port table of the port called `name`.
    pub fn port_index(&self, name: &str) -> Option<usize> {
        self.ports.iter().position(|p| p.name == name)
    }

    /// The refusal of an on-line change of parameter `port` (index in the port table) that the
    /// plugin does not change on line: what [`Act::set_param`] returns for the ports it leaves
    /// out, `_ => Err(Self::INFO.not_changeable(port))`.
    pub fn not_changeable(&self, port: usize) -> String {
        let name = self.ports.get(port).map_or("?", |p| p.name);
        format!("parameter '{name}' cannot be changed on line")
    }
}

/// An Advanced Control Task. The host creates one value per configured instance.
pub trait Act: Sized + Send + 'static {
    /// The plugin's name, version, description and port table.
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

    /// Change parameter `port` (index in the port table, as [`port`] gives it) on line; an `Err`
    /// refuses the change with its reason and must leave the instance as it was. Never called for
    /// a [fixed](PortSpec::fixed) parameter or a value outside the declared
    /// [range](PortSpec::range). The default refuses every change.
    fn set_param(&mut self, port: usize, _value: ValueRef<'_>) -> Result<(), String> {
        Err(Self::INFO.not_changeable(port))
    }

    /// The loop changes mode; `ctx` holds the current inputs and the outputs' current values
    /// (in manual, the operator's). A controller readies its memories here so that the first
    /// step in the new mode does not bump the output. The default does nothing.
    fn set_mode(&mut self, _mode: Mode, _ctx: &mut StepContext<'_>) -> Result<(), String> {
        Ok(())
    }

    /// The instance's state as bytes, for snapshots and hot swap: everything a new instance
    /// created with the same parameters needs to continue exactly where this one is. The default
    /// is no state.
    fn save_state(&self) -> Vec<u8> {
        Vec::new()
    }

    /// Restore what `save_state` wrote (of the same plugin version); refuse bytes of another
    /// size or meaning with a reason. The default accepts only no state.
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

    /// Log `msg` at `level` (one of `abi::MC_LOG_*`).
    pub fn log(&self, level: u32, msg: &str) {
        if let Some(host) = self.host
            && let Some(log) = host.log
        {
            // SAFETY: the host gave us this callback and its user pointer for this call;
            // `msg` is valid UTF-8 of `msg.len()` bytes.
            unsafe { log(host.user, level, msg.as_ptr() as *const c_char, msg.len()) }
        }
    }
    /// Log at error level.
    pub fn error(&self, msg: &str) {
        self.log(abi::MC_LOG_ERROR, msg)
    }
    /// Log at warning level.
    pub fn warn(&self, msg: &str) {
        self.log(abi::MC_LOG_WARN, msg)
    }
    /// Log at information level.
    pub fn info(&self, msg: &str) {
        self.log(abi::MC_LOG_INFO, msg)
    }
    /// Log at debug level.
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

    /// `Ok` when every parameter lies in its declared [range](PortSpec::range): what the SDK
    /// checks before [`Act::create`] sees the parameters.
    pub(crate) fn check_ranges(&self) -> Result<(), String> {
        let specs = self.info.ports.iter().filter(|p| p.role == Role::Parameter);
        specs.zip(&self.values).try_for_each(|(spec, value)| spec.check_parameter(value.data))
    }

    fn slot(&self, name: &str) -> Result<usize, String> {
        self.info
            .ports
            .iter()
            .filter(|p| p.role == Role::Parameter)
            .position(|p| p.name == name)
            .ok_or_else(|| format!("plugin '{}' has no parameter '{name}'", self.info.name))
    }

    /// The value of parameter `name`, as given (or its default).
    pub fn get(&self, name: &str) -> Result<ValueRef<'a>, String> {
        Ok(self.values[self.slot(name)?])
    }

    /// A scalar parameter's value; an error unless it is finite.
    pub fn scalar(&self, name: &str) -> Result<f64, String> {
        let v = self.get(name)?.scalar();
        if v.is_finite() { Ok(v) } else { Err(format!("parameter '{name}' must be finite")) }
    }

    /// A flag parameter's value (any non-zero number is true).
    pub fn flag(&self, name: &str) -> Result<bool, String> {
        Ok(self.get(name)?.flag())
    }

    /// A non-negative whole number below 10^15 that sizes nothing (a seed, an identifier).
    pub fn whole(&self, name: &str) -> Result<u64, String> {
        let v = self.get(name)?.scalar();
        if v >= 0.0 && v.fract() == 0.0 && v < 1e15 {
            Ok(v as u64)
        } else {
            Err(format!("parameter '{name}' must be a whole number >= 0, got {v}"))
        }
    }

    /// A non-negative whole number that sizes what the instance allocates (an order, a delay in
    /// samples, a horizon), at most [`MAX_PORT_VALUES`](crate::limits::MAX_PORT_VALUES).
    pub fn count(&self, name: &str) -> Result<usize, String> {
        let v = self.get(name)?.scalar();
        if !(v >= 0.0 && v.fract() == 0.0 && v < 1e15) {
            return Err(format!("parameter '{name}' must be a whole number >= 0, got {v}"));
        }
        // Counts size what an instance allocates (orders, delays, horizons, samples): a count
        // beyond what one port may hold is refused here, before any plugin allocates from it.
        let max = crate::limits::MAX_PORT_VALUES;
        if v as usize > max {
            return Err(format!(
                "parameter '{name}' = {v} is more than a count may be ({max}, the most numbers a port holds)"
            ));
        }
        Ok(v as usize)
    }

    /// A vector parameter's numbers; an error unless all are finite.
    pub fn vector(&self, name: &str) -> Result<&'a [f64], String> {
        let v = self.get(name)?;
        if v.data.iter().all(|x| x.is_finite()) {
            Ok(v.data)
        } else {
            Err(format!("parameter '{name}' must hold finite numbers"))
        }
    }

    /// A transfer-function parameter's numerator, denominator and sample time.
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
    /// Time of this tick in seconds since the start of the run.
    pub time: f64,
    /// The loop's sample period in seconds.
    pub period: f64,
    /// Number of this tick of the loop, from 0; a gap means the task was not stepped (a fault).
    pub tick: u64,
    /// The loop's mode: in manual the operator owns the outputs a controller would write.
    pub mode: Mode,
    inputs: &'a [abi::McValue],
    outputs: &'a [abi::McValueMut],
    /// The host's log.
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

    /// Number of input values (one per input port).
    pub fn n_inputs(&self) -> usize {
        self.inputs.len()
    }

    /// Number of output values (one per output port).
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

#[cfg(test)]
mod tests {
    use super::*;

    const PORTS: &[PortSpec] = &[
        PortSpec::input("sp", Shape::scalar()),
        PortSpec::output("u", Shape::scalar()),
        PortSpec::input("y", Shape::scalar()),
        PortSpec::parameter("kc", Shape::scalar()).default(&[1.0]).range(0.0, 100.0),
        PortSpec::output("model", Shape::transfer_function(0, 0)),
        PortSpec::parameter("taps", Shape::vector(0)).default(&[0.5, 0.5]).range(-1.0, 1.0),
        PortSpec::parameter("order", Shape::scalar()).default(&[1.0]).fixed(),
    ];

    #[test]
    fn indices_count_within_the_role_for_steps_and_in_the_table_for_shapes_and_parameters() {
        // Inputs and outputs interleaved in the table: each counts only its own role.
        assert_eq!(port(PORTS, Role::Input, "sp"), 0);
        assert_eq!(port(PORTS, Role::Input, "y"), 1);
        assert_eq!(port(PORTS, Role::Output, "u"), 0);
        assert_eq!(port(PORTS, Role::Output, "model"), 1);
        assert_eq!(port(PORTS, Role::Parameter, "kc"), 3);
        assert_eq!(port(PORTS, Role::Parameter, "order"), 6);
        assert_eq!(table_index(PORTS, Role::Output, "model"), 4);
        assert_eq!(table_index(PORTS, Role::Input, "y"), 2);
        for (i, p) in PORTS.iter().enumerate() {
            assert_eq!(table_index(PORTS, p.role, p.name), i);
        }
    }

    #[test]
    fn a_value_outside_the_declared_range_is_refused_with_the_parameter_and_the_range() {
        let kc = &PORTS[3];
        assert!(kc.check_parameter(&[0.0]).is_ok() && kc.check_parameter(&[100.0]).is_ok(), "closed interval");
        assert_eq!(kc.check_parameter(&[100.5]).unwrap_err(), "parameter 'kc' must be within [0, 100], got 100.5");
        assert!(kc.check_parameter(&[f64::NAN]).is_err(), "NaN is in no range");
        let taps = &PORTS[5];
        assert_eq!(
            taps.check_parameter(&[0.5, -2.0]).unwrap_err(),
            "every element of parameter 'taps' must be within [-1, 1], got -2"
        );
        assert!(PORTS[6].check_parameter(&[f64::INFINITY]).is_ok(), "no range declared: not checked here");
        assert!(PORTS[0].check_parameter(&[1.0]).unwrap_err().contains("is an input, not a parameter"));
        assert!(PORTS[6].check_change(&[2.0]).unwrap_err().contains("fixed at create time"));
    }

    static INFO: PluginInfo = PluginInfo { name: "t", version: "0", description: "", ports: PORTS };

    #[test]
    fn parameters_are_checked_against_their_ranges_at_create_time() {
        assert!(Params::defaults(&INFO).check_ranges().is_ok());
        let params = Params::defaults(&INFO).with("kc", Shape::scalar(), &[-1.0]);
        assert_eq!(params.check_ranges().unwrap_err(), "parameter 'kc' must be within [0, 100], got -1");
    }
}
