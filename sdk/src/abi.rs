//! The stable C ABI between the Multicon host and an ACT plugin.
//!
//! Everything here is plain C data: `#[repr(C)]` structs, integer constants and `extern "C"`
//! function pointers. `include/multicon.h` is generated from this file by cbindgen, so a plugin
//! written in C sees exactly these definitions, with these doc comments as its comments
//! (regenerate it with `MULTICON_BLESS=1 cargo test -p multicon-sdk --test header`).
//!
//! What needs a minor and what a major version, and how a host treats an older or a newer
//! plugin: `docs/abi.md`. In short, the rules that keep it stable:
//! - A plugin exports one symbol, `multicon_plugin_descriptor`, returning a pointer to a
//!   [`McPluginDescriptor`] that lives as long as the library is loaded.
//! - The descriptor starts with the ABI major and minor version and its own size. The host reads
//!   those three fields first and refuses the plugin when the major differs, when the plugin needs
//!   a newer minor than the host has, or when the size is smaller than that minor requires.
//! - Fields are only ever appended (a minor bump); a field's meaning never changes without a
//!   major bump. Port descriptors carry their own stride (`port_desc_size`) for the same reason.
//! - Strings are NUL-terminated UTF-8. Arrays are a pointer plus a length. Errors come back as a
//!   status code plus a message written into a host-owned buffer ([`McErrorBuf`]).
//! - Values are arrays of `f64` with a shape ([`McShape`]): scalars, flags (0.0 / 1.0), vectors,
//!   row-major matrices and transfer functions.

use core::ffi::{c_char, c_void};

/// ABI major version. A host refuses plugins of any other major: a major bump changes or removes
/// something a plugin or a host already relies on.
pub const MC_ABI_MAJOR: u32 = 1;
/// ABI minor version. A host accepts plugins whose minor is at most its own; a minor only
/// appends (fields at the end of a struct, constants, flag bits), so what an older minor
/// defined keeps its place and meaning. Put the minor you compiled against in
/// `McPluginDescriptor.abi_minor`.
///
/// - 0: the first.
/// - 1: `McHost.period`, the sample period at create time.
/// - 2: the port flag `MC_PORT_NON_FINITE`.
pub const MC_ABI_MINOR: u32 = 2;

/// Status: success.
pub const MC_OK: i32 = 0;
/// Status: failure; a message has been written into the error buffer.
pub const MC_ERR: i32 = 1;
/// Status of `save_state`: the buffer is too small; `*out_len` holds the size needed, and the
/// host calls again with a buffer that large.
pub const MC_ERR_BUFFER_TOO_SMALL: i32 = 2;

/// Port role: read from the pool every step.
pub const MC_ROLE_INPUT: u32 = 0;
/// Port role: written to the pool every step.
pub const MC_ROLE_OUTPUT: u32 = 1;
/// Port role: given at create time, changeable on line through `set_param` where allowed.
pub const MC_ROLE_PARAMETER: u32 = 2;

/// Value kind: one `f64`.
pub const MC_KIND_SCALAR: u32 = 0;
/// Value kind: one `f64`, 0.0 for false and 1.0 for true (any non-zero reads as true).
pub const MC_KIND_FLAG: u32 = 1;
/// Value kind: `dim0` `f64`s.
pub const MC_KIND_VECTOR: u32 = 2;
/// Value kind: `dim0` rows by `dim1` columns, row-major.
pub const MC_KIND_MATRIX: u32 = 3;
/// Value kind: transfer function in powers of z^-1. `dim0` numerator coefficients, then `dim1`
/// denominator coefficients, then the sample time in seconds: `dim0 + dim1 + 1` values.
pub const MC_KIND_TRANSFER_FUNCTION: u32 = 4;

/// Loop mode: the operator (or a fault) holds the outputs; controllers track.
pub const MC_MODE_MANUAL: u32 = 0;
/// Loop mode: controllers compute their outputs.
pub const MC_MODE_AUTO: u32 = 1;

/// Port flag (parameters): may only be given at create time; `set_param` is never called for it.
/// Other bits of `McPortDesc.flags` are reserved: set them to 0.
pub const MC_PORT_FIXED: u32 = 1;
/// Port flag (parameters): NaN and ±infinity are meaningful values of this port (e.g. an
/// infinite limit: no limit), which a config may give. Without it the host refuses a value that
/// is not finite where a config, a schedule or an operator gives one. Hosts that predate the
/// flag ignore it, and plugins that predate it get only finite values. Added in ABI 1.2.
pub const MC_PORT_NON_FINITE: u32 = 2;

/// The most numbers one value of a port may hold: 2^20 (8 MiB of `f64`). The host refuses a
/// plugin whose port table, or whose instance's `port_shape` answer, asks for more, and a
/// config value larger than that.
pub const MC_MAX_PORT_VALUES: u32 = 1 << 20;
/// The most memory an instance may size from its parameters and its loop period (delay lines,
/// histories, tables), in bytes: 64 MiB. A plugin refuses, in `create`, parameters that would
/// need more; the host refuses an instance whose ports together hold more.
pub const MC_MAX_INSTANCE_BYTES: u64 = 64 << 20;

/// Log level passed to `McHost.log`.
pub const MC_LOG_ERROR: u32 = 1;
/// Log level passed to `McHost.log`.
pub const MC_LOG_WARN: u32 = 2;
/// Log level passed to `McHost.log`.
pub const MC_LOG_INFO: u32 = 3;
/// Log level passed to `McHost.log`.
pub const MC_LOG_DEBUG: u32 = 4;
/// Log level passed to `McHost.log`.
pub const MC_LOG_TRACE: u32 = 5;

/// The kind and dimensions of a value.
///
/// Scalar and flag: `dim0 = dim1 = 1`. Vector: `dim0` = length, `dim1 = 1`. Matrix: rows and
/// columns. Transfer function: numerator and denominator lengths. In a port descriptor a zero
/// dimension means "set per instance": the host asks the instance through `port_shape`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct McShape {
    /// `MC_KIND_*`.
    pub kind: u32,
    /// Vector length, matrix rows, or numerator length; 1 for scalars and flags.
    pub dim0: u32,
    /// Matrix columns, or denominator length; 1 for scalars, flags and vectors.
    pub dim1: u32,
}

/// A read-only value: `len` `f64`s at `data`, laid out as `shape` says.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct McValue {
    /// Kind and dimensions of the value.
    pub shape: McShape,
    /// The numbers, owned by the host, valid for the call they are passed to. Null only when
    /// `len` is 0.
    pub data: *const f64,
    /// Number of `f64`s at `data`: as many as the shape needs (see `MC_KIND_*`).
    pub len: usize,
}

/// A value the plugin writes in place. The host allocates `len` `f64`s for the port's shape and
/// fills them with the variable's current value before each call, so an output a plugin leaves
/// alone keeps (holds) its value.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct McValueMut {
    /// Kind and dimensions of the output, as the port table (or `port_shape`) gave them.
    pub shape: McShape,
    /// The numbers to write, owned by the host, valid for the call they are passed to.
    pub data: *mut f64,
    /// Number of `f64`s at `data`.
    pub len: usize,
}

/// A host-owned buffer for an error message: the plugin writes at most `cap - 1` bytes of UTF-8
/// and a terminating NUL.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct McErrorBuf {
    /// Where the message goes; may be null (then write nothing).
    pub ptr: *mut c_char,
    /// Size of the buffer at `ptr` in bytes, the terminating NUL included.
    pub cap: usize,
}

/// Host log callback: `msg` is `len` bytes of UTF-8, not necessarily NUL-terminated.
pub type McLogFn = Option<unsafe extern "C" fn(user: *mut c_void, level: u32, msg: *const c_char, len: usize)>;

/// Services the host offers a plugin. Valid for the duration of the call it is passed to.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct McHost {
    /// Size of this struct as the host built it (fields are appended in later minors): read a
    /// field only when `size` covers it.
    pub size: u32,
    /// Zero; keeps `user` aligned.
    pub reserved: u32,
    /// Opaque host pointer to pass back to the callbacks.
    pub user: *mut c_void,
    /// Log through the host: plugins do not print.
    pub log: McLogFn,
    /// Since minor 1 (read it only when `size` covers it): the sample period in seconds at
    /// which the instance will be stepped, known at create time so that a plugin can size
    /// period-dependent outputs or discretize a model before its first step. 0 when the host
    /// does not step it at a fixed period (an instance in no loop, a device emulator that
    /// steps in real time).
    pub period: f64,
}

/// Everything a plugin sees in one call of `step` or `set_mode`, valid for that call only.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct McStepContext {
    /// Size of this struct as the host built it (fields are appended in later minors).
    pub size: u32,
    /// `MC_MODE_AUTO` or `MC_MODE_MANUAL`; read any other value as manual.
    pub mode: u32,
    /// Time of this tick in seconds since the start of the run (simulated or process time).
    pub time: f64,
    /// The loop's sample period in seconds.
    pub period: f64,
    /// Number of this tick of the loop, from 0.
    pub tick: u64,
    /// One value per input port, in port-table order (counting inputs only).
    pub inputs: *const McValue,
    /// Number of values at `inputs`: the plugin's number of input ports.
    pub n_inputs: usize,
    /// One value per output port, in port-table order (counting outputs only), each pre-filled
    /// with its variable's current value: an output left alone holds.
    pub outputs: *const McValueMut,
    /// Number of values at `outputs`: the plugin's number of output ports.
    pub n_outputs: usize,
    /// The host's services (the log) for this call.
    pub host: *const McHost,
}

/// One entry of a plugin's port table.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct McPortDesc {
    /// The port's name: an identifier (letters, digits, `_`), unique in the table.
    pub name: *const c_char,
    /// `MC_ROLE_*`.
    pub role: u32,
    /// `MC_PORT_*` bits.
    pub flags: u32,
    /// Kind and dimensions; a zero dimension is set per instance (see `port_shape`).
    pub shape: McShape,
    /// Zero; keeps the pointers that follow aligned.
    pub reserved: u32,
    /// Engineering unit, e.g. "degC", "%", "1/s"; empty when dimensionless.
    pub unit: *const c_char,
    /// One line for `multicon plugins NAME` and the operator's `ls`.
    pub description: *const c_char,
    /// Default value of inputs and parameters (`default_len` values, laid out as the shape says;
    /// for a dynamic dimension it gives the default length). Null means zeros.
    pub default_value: *const f64,
    /// Number of `f64`s at `default_value`.
    pub default_len: usize,
}

/// Create an instance from its parameters: one value per parameter port, in port-table order
/// (counting parameters only). On success store the instance in `*out_instance` and return
/// `MC_OK`; refuse parameters with `MC_ERR` and the reason in `err`. `host` is valid for this
/// call only (copy what you need, e.g. `period`).
pub type McCreateFn = Option<
    unsafe extern "C" fn(
        params: *const McValue,
        n_params: usize,
        host: *const McHost,
        out_instance: *mut *mut c_void,
        err: McErrorBuf,
    ) -> i32,
>;
/// The shape of port `port` (index in the whole port table) for this instance: asked once after
/// `create` for every input and output whose declared shape has a zero dimension.
pub type McPortShapeFn = Option<unsafe extern "C" fn(instance: *mut c_void, port: u32, out_shape: *mut McShape) -> i32>;
/// One sample: read `ctx.inputs`, write `ctx.outputs`. An `MC_ERR` holds the instance's outputs,
/// stops stepping it and puts its loop in manual, so fail only when the outputs cannot be trusted.
/// Must not block, and should not allocate.
pub type McStepFn =
    Option<unsafe extern "C" fn(instance: *mut c_void, ctx: *const McStepContext, err: McErrorBuf) -> i32>;
/// Change parameter `port` (index in the whole port table) on line; reject with `MC_ERR` and a
/// reason, leaving the instance unchanged. Called at a tick boundary, never for a fixed port.
pub type McSetParamFn =
    Option<unsafe extern "C" fn(instance: *mut c_void, port: u32, value: *const McValue, err: McErrorBuf) -> i32>;
/// The loop changes mode. `ctx` carries the current inputs and outputs (for bumpless transfer).
pub type McSetModeFn =
    Option<unsafe extern "C" fn(instance: *mut c_void, mode: u32, ctx: *const McStepContext, err: McErrorBuf) -> i32>;
/// Write the instance's state into `buf`. With too small a `cap`, return
/// `MC_ERR_BUFFER_TOO_SMALL` and set `*out_len` to the size needed.
pub type McSaveStateFn = Option<
    unsafe extern "C" fn(instance: *mut c_void, buf: *mut u8, cap: usize, out_len: *mut usize, err: McErrorBuf) -> i32,
>;
/// Restore state written by `save_state` of the same plugin version into an instance created
/// with the same parameters; refuse bytes of another size or meaning with `MC_ERR` and a reason.
pub type McLoadStateFn =
    Option<unsafe extern "C" fn(instance: *mut c_void, buf: *const u8, len: usize, err: McErrorBuf) -> i32>;
/// Free the instance; the host calls nothing on it afterwards.
pub type McDestroyFn = Option<unsafe extern "C" fn(instance: *mut c_void)>;

/// What a plugin exports: its versions, its port table and its functions. It and everything it
/// points to must live as long as the library is loaded. Function pointers may only be null
/// where noted. Version 1.0 of the ABI has exactly these fields; later minors append.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct McPluginDescriptor {
    /// `MC_ABI_MAJOR` as the plugin was compiled.
    pub abi_major: u32,
    /// The ABI minor the plugin was written for (`MC_ABI_MINOR`, or lower for a plugin that uses
    /// nothing a later minor added): a host of an older minor refuses it.
    pub abi_minor: u32,
    /// `sizeof(McPluginDescriptor)` as the plugin was compiled.
    pub size: u32,
    /// `sizeof(McPortDesc)` as the plugin was compiled: the stride of `ports`.
    pub port_desc_size: u32,
    /// The name configs use (`plugin = "NAME"`); the library file is `libmulticon_act_NAME.so`.
    pub name: *const c_char,
    /// The plugin's own version, e.g. "1.2.0", shown by `multicon plugins` and kept with runs.
    pub version: *const c_char,
    /// One line for `multicon plugins`.
    pub description: *const c_char,
    /// The port table: `n_ports` entries, `port_desc_size` bytes apart.
    pub ports: *const McPortDesc,
    /// Number of entries in `ports`.
    pub n_ports: usize,
    /// Must not be null.
    pub create: McCreateFn,
    /// May be null when no port has a dynamic dimension.
    pub port_shape: McPortShapeFn,
    /// Must not be null.
    pub step: McStepFn,
    /// May be null when no parameter can change on line.
    pub set_param: McSetParamFn,
    /// May be null when the plugin ignores mode changes.
    pub set_mode: McSetModeFn,
    /// May be null for a stateless plugin.
    pub save_state: McSaveStateFn,
    /// May be null for a stateless plugin.
    pub load_state: McLoadStateFn,
    /// Must not be null.
    pub destroy: McDestroyFn,
}

/// The leading fields every descriptor of every ABI version starts with: the host reads only
/// these before it has checked the versions.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct McAbiHeader {
    /// As `McPluginDescriptor.abi_major`.
    pub abi_major: u32,
    /// As `McPluginDescriptor.abi_minor`.
    pub abi_minor: u32,
    /// As `McPluginDescriptor.size`.
    pub size: u32,
    /// As `McPluginDescriptor.port_desc_size`.
    pub port_desc_size: u32,
}

/// Type of the one symbol a plugin exports.
pub type McDescriptorFn = unsafe extern "C" fn() -> *const McPluginDescriptor;

/// Name of the one symbol a plugin exports.
pub const MC_DESCRIPTOR_SYMBOL: &str = "multicon_plugin_descriptor";

/// The smallest descriptor and port-descriptor sizes a plugin of ABI minor `minor` may present.
pub const fn min_sizes_for_minor(minor: u32) -> Option<(usize, usize)> {
    match minor {
        // Minor 1 added a field to McHost, which the host sizes, not the plugin; minor 2 a flag bit.
        0..=2 => Some((core::mem::size_of::<McPluginDescriptor>(), core::mem::size_of::<McPortDesc>())),
        _ => None,
    }
}
