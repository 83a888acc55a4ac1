//! The host's FFI layer: load ACT plugin libraries, check their ABI, and call them.
//!
//! All of the host's `unsafe` code is in this module. Libraries are never unloaded: a plugin's
//! code and statics (its descriptor, its instances' vtables) must outlive every instance, and
//! unloading runs foreign destructors at a point nobody controls. They stay mapped for the life
//! of the process.

use crate::outputs::OutputBuffers;
use multicon_sdk::abi::{
    self, McAbiHeader, McDescriptorFn, McErrorBuf, McHost, McPluginDescriptor, McPortDesc, McShape, McStepContext,
    McValue, McValueMut,
};
use multicon_sdk::limits::{MAX_INSTANCE_VALUES, MAX_PORT_VALUES};
use multicon_sdk::{Kind, Mode, Role, Shape};
use std::collections::HashMap;
use std::ffi::{CStr, c_char, c_void};
use std::mem::ManuallyDrop;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Why a library could not be used as a plugin.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("{path}: not a loadable shared library: {reason}")]
    NotALibrary { path: PathBuf, reason: String },
    #[error("{path}: not a Multicon plugin: it does not export `{}`", abi::MC_DESCRIPTOR_SYMBOL)]
    MissingSymbol { path: PathBuf },
    #[error("{path}: incompatible plugin ABI: {detail}")]
    AbiMismatch { path: PathBuf, detail: String },
    #[error("{path}: malformed plugin descriptor: {detail}")]
    BadDescriptor { path: PathBuf, detail: String },
}

/// A port as the host sees it, copied out of the plugin's descriptor.
#[derive(Debug, Clone)]
pub struct PortMeta {
    pub name: String,
    pub role: Role,
    /// As declared; a zero dimension is decided per instance.
    pub shape: Shape,
    pub unit: String,
    pub description: String,
    pub default: Vec<f64>,
    pub fixed: bool,
    /// NaN and ±infinity are meaningful values of this port (`MC_PORT_NON_FINITE`): a config may
    /// give them. Without the flag the host gives it finite values only.
    pub non_finite: bool,
}

/// A loaded, checked plugin library.
pub struct PluginLibrary {
    pub path: PathBuf,
    pub name: String,
    pub version: String,
    pub description: String,
    pub abi_minor: u32,
    pub ports: Vec<PortMeta>,
    descriptor: McPluginDescriptor,
    _library: ManuallyDrop<libloading::Library>,
}

// SAFETY: the descriptor's function pointers and strings are immutable code and data of a
// library that is never unloaded; the ABI requires plugin functions to be callable from any
// thread (one call per instance at a time, which `Instance`'s `&mut self` enforces).
unsafe impl Send for PluginLibrary {}
// SAFETY: as above; nothing in `PluginLibrary` is mutated after loading.
unsafe impl Sync for PluginLibrary {}

impl std::fmt::Debug for PluginLibrary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PluginLibrary").field("path", &self.path).field("name", &self.name).finish()
    }
}

impl PluginLibrary {
    /// Load `path`, check its ABI version and descriptor, and keep it loaded for good.
    pub fn load(path: &Path) -> Result<PluginLibrary, LoadError> {
        let path = path.to_path_buf();
        // dlopen would map a library cut short and die of SIGBUS reading past its end.
        super::elf::check_complete(&path).map_err(|reason| LoadError::NotALibrary { path: path.clone(), reason })?;
        // SAFETY: loading a library runs its initialisers. That is the point of a plugin; the
        // user chose this file by naming it in a config or plugin path.
        let library = unsafe { libloading::Library::new(&path) }
            .map_err(|e| LoadError::NotALibrary { path: path.clone(), reason: dlopen_reason(&e, &path) })?;
        // SAFETY: the symbol, if present, has the ABI's signature: that is what exporting
        // `multicon_plugin_descriptor` promises (and the SDK's macro checks at compile time).
        let entry: McDescriptorFn = unsafe { library.get::<McDescriptorFn>(abi::MC_DESCRIPTOR_SYMBOL.as_bytes()) }
            .map(|symbol| *symbol)
            .map_err(|_| LoadError::MissingSymbol { path: path.clone() })?;
        // SAFETY: a plugin's entry point takes no arguments and returns a pointer to a
        // descriptor that lives as long as the library.
        let raw = unsafe { entry() };
        if raw.is_null() {
            return Err(LoadError::BadDescriptor { path, detail: "the entry point returned null".into() });
        }
        // SAFETY: every ABI version starts with the header's four u32s; reading them is valid
        // for any descriptor, whatever its version.
        let header = unsafe { std::ptr::read(raw as *const McAbiHeader) };
        check_abi(&header).map_err(|detail| LoadError::AbiMismatch { path: path.clone(), detail })?;
        // SAFETY: `check_abi` confirmed the plugin's descriptor is at least as large as this
        // host's `McPluginDescriptor`, so reading that prefix stays inside the plugin's struct.
        let descriptor = unsafe { std::ptr::read(raw) };
        let bad = |detail: String| LoadError::BadDescriptor { path: path.clone(), detail };
        if descriptor.create.is_none() || descriptor.step.is_none() || descriptor.destroy.is_none() {
            return Err(bad("create, step and destroy must not be null".into()));
        }
        // SAFETY: the descriptor's strings are NUL-terminated and live with the library.
        let text = |p: *const c_char, what: &str| unsafe { c_text(p) }.map_err(|e| bad(format!("{what}: {e}")));
        let name = text(descriptor.name, "name")?;
        let version = text(descriptor.version, "version")?;
        let description = text(descriptor.description, "description")?;
        if descriptor.n_ports > 10_000 || (descriptor.n_ports > 0 && descriptor.ports.is_null()) {
            return Err(bad(format!("port table of {} entries at {:?}", descriptor.n_ports, descriptor.ports)));
        }
        let mut ports = Vec::with_capacity(descriptor.n_ports);
        for i in 0..descriptor.n_ports {
            // SAFETY: `ports` holds `n_ports` entries of `port_desc_size` bytes each, and
            // `check_abi` confirmed that stride is at least this host's `McPortDesc`.
            let port = unsafe {
                std::ptr::read(
                    (descriptor.ports as *const u8).add(i * header.port_desc_size as usize) as *const McPortDesc
                )
            };
            // SAFETY: as for the descriptor's own strings and arrays.
            ports.push(unsafe { port_meta(&port) }.map_err(|e| bad(format!("port {i}: {e}")))?);
        }
        check_ports(&ports).map_err(bad)?;
        Ok(PluginLibrary {
            path,
            name,
            version,
            description,
            abi_minor: header.abi_minor,
            ports,
            descriptor,
            _library: ManuallyDrop::new(library),
        })
    }

    pub fn port_index(&self, name: &str) -> Option<usize> {
        self.ports.iter().position(|p| p.name == name)
    }
}

/// Compare a plugin's ABI header with this host's; the message names both sides.
fn check_abi(header: &McAbiHeader) -> Result<(), String> {
    let (plugin, host) =
        (format!("{}.{}", header.abi_major, header.abi_minor), format!("{}.{}", abi::MC_ABI_MAJOR, abi::MC_ABI_MINOR));
    if header.abi_major != abi::MC_ABI_MAJOR {
        return Err(format!(
            "plugin was built for ABI {plugin}, this host speaks ABI {host}: major versions differ \
             (rebuild the plugin against this host's SDK)"
        ));
    }
    if header.abi_minor > abi::MC_ABI_MINOR {
        return Err(format!(
            "plugin needs ABI {plugin}, this host speaks ABI {host}: the plugin is newer (update the host)"
        ));
    }
    let (descriptor_size, port_size) =
        abi::min_sizes_for_minor(abi::MC_ABI_MINOR).expect("the host knows its own minor");
    if (header.size as usize) < descriptor_size {
        return Err(format!(
            "descriptor is {} bytes but ABI {host} needs at least {descriptor_size} (plugin says ABI {plugin})",
            header.size
        ));
    }
    if (header.port_desc_size as usize) < port_size {
        return Err(format!(
            "port descriptors are {} bytes but ABI {host} needs at least {port_size} (plugin says ABI {plugin})",
            header.port_desc_size
        ));
    }
    Ok(())
}

/// A C string as UTF-8.
///
/// # Safety
/// `p` must be null or point to a NUL-terminated string that outlives the call.
unsafe fn c_text(p: *const c_char) -> Result<String, String> {
    if p.is_null() {
        return Err("null string".into());
    }
    // SAFETY: guaranteed by the caller.
    let s = unsafe { CStr::from_ptr(p) };
    s.to_str().map(str::to_owned).map_err(|_| "not UTF-8".into())
}

/// # Safety
/// The port's strings and default array must be valid as the ABI describes.
unsafe fn port_meta(port: &McPortDesc) -> Result<PortMeta, String> {
    // SAFETY: guaranteed by the caller.
    let name = unsafe { c_text(port.name) }.map_err(|e| format!("name: {e}"))?;
    let role = Role::from_raw(port.role).ok_or_else(|| format!("'{name}': unknown role {}", port.role))?;
    let shape = Shape::from_raw(port.shape).ok_or_else(|| format!("'{name}': unknown kind {}", port.shape.kind))?;
    // SAFETY: guaranteed by the caller; a null unit or description reads as empty.
    let unit = unsafe { c_text(port.unit) }.unwrap_or_default();
    // SAFETY: as above.
    let description = unsafe { c_text(port.description) }.unwrap_or_default();
    if port.default_len > MAX_PORT_VALUES {
        return Err(format!(
            "'{name}': a default of {} values (a port holds at most {MAX_PORT_VALUES})",
            port.default_len
        ));
    }
    check_port_size(&name, shape)?;
    // SAFETY: `default_value` holds `default_len` f64s (or is null).
    let default = unsafe { multicon_sdk::raw_slice(port.default_value, port.default_len) }.to_vec();
    let (fixed, non_finite) = (port.flags & abi::MC_PORT_FIXED != 0, port.flags & abi::MC_PORT_NON_FINITE != 0);
    Ok(PortMeta { name, role, shape, unit, description, default, fixed, non_finite })
}

/// How many numbers a value of `shape` holds, without overflow whatever its dimensions.
fn values_in(shape: Shape) -> u64 {
    let (a, b) = (u64::from(shape.dim0), u64::from(shape.dim1));
    match shape.kind {
        Kind::Scalar | Kind::Flag => 1,
        Kind::Vector => a,
        Kind::Matrix => a * b,
        Kind::TransferFunction => a + b + 1,
    }
}

/// A port's shape must fit [`MAX_PORT_VALUES`]: the host allocates its buffers.
fn check_port_size(port: &str, shape: Shape) -> Result<(), String> {
    let values = values_in(shape);
    if values > MAX_PORT_VALUES as u64 {
        return Err(format!(
            "port '{port}' is a {shape} of {values} numbers; a port holds at most {MAX_PORT_VALUES} (MC_MAX_PORT_VALUES)"
        ));
    }
    Ok(())
}

/// The system's reason a library would not load (`dlerror`: "file too short", "invalid ELF
/// header"), without the path it repeats.
fn dlopen_reason(error: &libloading::Error, path: &Path) -> String {
    let mut reason = error.to_string();
    let mut source = std::error::Error::source(error);
    while let Some(inner) = source {
        reason = inner.to_string();
        source = inner.source();
    }
    let shown = path.display().to_string();
    reason.strip_prefix(&shown).and_then(|r| r.strip_prefix(": ")).map(str::to_owned).unwrap_or(reason)
}

fn check_ports(ports: &[PortMeta]) -> Result<(), String> {
    for (i, p) in ports.iter().enumerate() {
        let valid = p.name.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && p.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !valid {
            return Err(format!("port name '{}' is not an identifier", p.name));
        }
        if ports[..i].iter().any(|q| q.name == p.name) {
            return Err(format!("two ports are called '{}'", p.name));
        }
        if p.shape.is_concrete() && !p.default.is_empty() && p.default.len() != p.shape.len() {
            return Err(format!("'{}' is a {} but its default has {} values", p.name, p.shape, p.default.len()));
        }
    }
    Ok(())
}

/// Finds plugin libraries by name on a search path and loads each file once.
#[derive(Default)]
pub struct PluginRegistry {
    pub search_path: Vec<PathBuf>,
    loaded: HashMap<PathBuf, Arc<PluginLibrary>>,
}

/// The file a plugin called `name` lives in: `libmulticon_act_NAME.so` on Linux.
pub fn library_file_name(name: &str) -> String {
    format!("{}multicon_act_{name}{}", std::env::consts::DLL_PREFIX, std::env::consts::DLL_SUFFIX)
}

/// The plugin name in a library file name, if it follows the naming convention.
pub fn plugin_name_of_file(file: &str) -> Option<&str> {
    file.strip_prefix(std::env::consts::DLL_PREFIX)?
        .strip_prefix("multicon_act_")?
        .strip_suffix(std::env::consts::DLL_SUFFIX)
}

/// Where plugins are looked for when nothing else is said: the directory of the running
/// program and its `deps/`, which is where cargo puts the workspace's plugin libraries
/// (`target/<profile>/deps/` when built as the host's dependencies, `target/<profile>/` when
/// built on their own); for test and bench programs, which live in `deps/`, its parent too.
pub fn default_search_path() -> Vec<PathBuf> {
    let Some(dir) = std::env::current_exe().ok().and_then(|exe| exe.parent().map(Path::to_path_buf)) else {
        return Vec::new();
    };
    if dir.file_name().is_some_and(|n| n == "deps") {
        let parent = dir.parent().map(Path::to_path_buf);
        std::iter::once(dir).chain(parent).collect()
    } else {
        vec![dir.join("deps"), dir]
    }
}

/// Directories from `MULTICON_PLUGIN_PATH` (separated like `PATH`).
pub fn env_search_path() -> Vec<PathBuf> {
    std::env::var_os("MULTICON_PLUGIN_PATH").map(|v| std::env::split_paths(&v).collect()).unwrap_or_default()
}

impl PluginRegistry {
    pub fn new(search_path: Vec<PathBuf>) -> PluginRegistry {
        PluginRegistry { search_path, loaded: HashMap::new() }
    }

    /// Find and load the plugin `name`, or the library at a path (when `name` names a file).
    pub fn get(&mut self, name: &str, relative_to: &Path) -> Result<Arc<PluginLibrary>, String> {
        let is_path = name.contains('/') || name.ends_with(std::env::consts::DLL_SUFFIX);
        let file = if is_path {
            let p = relative_to.join(name);
            if !p.is_file() {
                return Err(format!("no plugin library at {}", p.display()));
            }
            p
        } else {
            let file = library_file_name(name);
            self.search_path.iter().map(|d| d.join(&file)).find(|p| p.is_file()).ok_or_else(|| {
                let dirs: Vec<_> = self.search_path.iter().map(|d| d.display().to_string()).collect();
                let known = self.available().into_iter().map(|(n, _)| n).collect::<Vec<_>>();
                format!(
                    "unknown plugin '{name}': no {file} in the plugin path [{}]{}",
                    dirs.join(", "),
                    if known.is_empty() { String::new() } else { format!("; plugins found: {}", known.join(", ")) }
                )
            })?
        };
        let key = file.canonicalize().unwrap_or(file.clone());
        if let Some(lib) = self.loaded.get(&key) {
            return Ok(lib.clone());
        }
        let lib = Arc::new(PluginLibrary::load(&file).map_err(|e| e.to_string())?);
        if !is_path && lib.name != name {
            return Err(format!("{} calls itself '{}', not '{name}'", file.display(), lib.name));
        }
        self.loaded.insert(key, lib.clone());
        Ok(lib)
    }

    /// Every plugin file on the search path, by name (first one found wins, as in lookups).
    pub fn available(&self) -> Vec<(String, PathBuf)> {
        let mut found: Vec<(String, PathBuf)> = Vec::new();
        for dir in &self.search_path {
            let Ok(entries) = std::fs::read_dir(dir) else {
                continue;
            };
            let mut here: Vec<(String, PathBuf)> = entries
                .flatten()
                .filter_map(|e| {
                    let file = e.file_name().into_string().ok()?;
                    Some((plugin_name_of_file(&file)?.to_string(), e.path()))
                })
                .collect();
            here.sort();
            for (name, path) in here {
                if !found.iter().any(|(n, _)| *n == name) {
                    found.push((name, path));
                }
            }
        }
        found
    }
}

/// Time and mode of one call into an instance.
#[derive(Debug, Clone, Copy)]
pub struct Tick {
    pub time: f64,
    pub period: f64,
    pub tick: u64,
    pub mode: Mode,
}

/// Routes a plugin's log lines to the host's log with the instance's name.
struct LogContext {
    instance: String,
}

/// One instance of a plugin.
pub struct Instance {
    pub name: String,
    pub library: Arc<PluginLibrary>,
    handle: *mut c_void,
    /// Boxed so the pointers handed to the plugin stay put.
    host: Box<McHost>,
    _log_context: Box<LogContext>,
    input_shapes: Vec<Shape>,
    output_shapes: Vec<Shape>,
    raw_inputs: Vec<McValue>,
    raw_outputs: Vec<McValueMut>,
    error: Vec<u8>,
}

// SAFETY: an instance is used by one thread at a time (`&mut self` on every call); the plugin
// ABI requires instances to be movable between threads.
unsafe impl Send for Instance {}

/// Size of the buffer plugins write error messages into.
const ERROR_CAPACITY: usize = 1024;

/// Why an instance was not created.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CreateError {
    /// The plugin refused (its `create` failed, or it answered no valid shape): its message.
    Refused(String),
    /// The host refused what the instance asks for (ports larger than the ABI's bounds).
    TooLarge(String),
}

impl std::fmt::Display for CreateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CreateError::Refused(m) | CreateError::TooLarge(m) => f.write_str(m),
        }
    }
}

impl From<CreateError> for String {
    fn from(e: CreateError) -> String {
        e.to_string()
    }
}

impl Instance {
    /// Create an instance: `params` holds one value per parameter port, in port-table order;
    /// `period` is the sample period it will be stepped at (0: not at a fixed period).
    pub fn create(
        library: Arc<PluginLibrary>,
        name: &str,
        params: &[(Shape, Vec<f64>)],
        period: f64,
    ) -> Result<Instance, CreateError> {
        let log_context = Box::new(LogContext { instance: name.to_string() });
        let host = Box::new(McHost {
            size: std::mem::size_of::<McHost>() as u32,
            reserved: 0,
            user: &*log_context as *const LogContext as *mut c_void,
            log: Some(host_log),
            period,
        });
        let raw: Vec<McValue> =
            params.iter().map(|(s, d)| McValue { shape: s.to_raw(), data: d.as_ptr(), len: d.len() }).collect();
        let mut error = vec![0u8; ERROR_CAPACITY];
        let mut handle: *mut c_void = std::ptr::null_mut();
        let create = library.descriptor.create.expect("checked at load");
        // SAFETY: `raw` points into `params`, alive for the call; `host` and its log context
        // outlive the instance; `handle` and `error` are writable.
        let status = unsafe { create(raw.as_ptr(), raw.len(), &*host, &mut handle, error_buf(&mut error)) };
        if status != abi::MC_OK {
            return Err(CreateError::Refused(error_text(&error, status)));
        }
        if handle.is_null() {
            return Err(CreateError::Refused("create reported success but returned no instance".into()));
        }
        let mut instance = Instance {
            name: name.to_string(),
            library,
            handle,
            host,
            _log_context: log_context,
            input_shapes: Vec::new(),
            output_shapes: Vec::new(),
            raw_inputs: Vec::new(),
            raw_outputs: Vec::new(),
            error,
        };
        let mut inputs = Vec::new();
        let mut outputs = Vec::new();
        for i in 0..instance.library.ports.len() {
            match instance.library.ports[i].role {
                Role::Input => inputs.push(instance.port_shape(i)?),
                Role::Output => outputs.push(instance.port_shape(i)?),
                // A parameter's shape is the shape of the value it was given.
                Role::Parameter => {}
            }
        }
        // Every port is a pool variable, outputs a step buffer too: bounded like the plugin's own.
        let values: u64 = inputs.iter().chain(&outputs).map(|&s| values_in(s)).sum::<u64>()
            + outputs.iter().map(|&s| values_in(s)).sum::<u64>()
            + params.iter().map(|(_, d)| d.len() as u64).sum::<u64>();
        if values > MAX_INSTANCE_VALUES as u64 {
            return Err(CreateError::TooLarge(format!(
                "its ports need {values} numbers in all, more than an instance may hold ({MAX_INSTANCE_VALUES}: \
                 MC_MAX_INSTANCE_BYTES)"
            )));
        }
        let empty = std::ptr::null();
        instance.raw_inputs = inputs.iter().map(|s| McValue { shape: s.to_raw(), data: empty, len: 0 }).collect();
        instance.raw_outputs =
            outputs.iter().map(|s| McValueMut { shape: s.to_raw(), data: std::ptr::null_mut(), len: 0 }).collect();
        instance.input_shapes = inputs;
        instance.output_shapes = outputs;
        Ok(instance)
    }

    /// The instance's shape of port `port`: the declared one, or the instance's answer where
    /// the declaration leaves a dimension open (refused above [`MAX_PORT_VALUES`]).
    pub fn port_shape(&self, port: usize) -> Result<Shape, CreateError> {
        let meta = &self.library.ports[port];
        if meta.shape.is_concrete() {
            return Ok(meta.shape);
        }
        let Some(query) = self.library.descriptor.port_shape else {
            return Err(CreateError::Refused(format!(
                "port '{}' has an open shape but the plugin has no port_shape function",
                meta.name
            )));
        };
        let mut raw = McShape { kind: 0, dim0: 0, dim1: 0 };
        // SAFETY: `handle` is a live instance of this library; `raw` is writable.
        let status = unsafe { query(self.handle, port as u32, &mut raw) };
        let shape = Shape::from_raw(raw).filter(|_| status == abi::MC_OK);
        match shape {
            Some(s) if s.kind == meta.shape.kind && s.is_concrete() => {
                check_port_size(&meta.name, s).map(|()| s).map_err(CreateError::TooLarge)
            }
            _ => Err(CreateError::Refused(format!(
                "the plugin gave no valid shape for port '{}' ({raw:?}, status {status})",
                meta.name
            ))),
        }
    }

    pub fn input_shapes(&self) -> &[Shape] {
        &self.input_shapes
    }

    pub fn output_shapes(&self) -> &[Shape] {
        &self.output_shapes
    }

    /// One step. `input(i)` gives input `i`'s current data; `outputs` are pre-filled buffers
    /// the plugin overwrites.
    pub fn step<'a>(
        &mut self,
        tick: Tick,
        input: impl Fn(usize) -> &'a [f64],
        outputs: &mut (impl OutputBuffers + ?Sized),
    ) -> Result<(), String> {
        let step = self.library.descriptor.step.expect("checked at load");
        let ctx = self.context(tick, input, outputs);
        // SAFETY: `ctx` points at buffers borrowed for this call (inputs from the pool, outputs
        // owned by the caller, sized for their shapes); `handle` is live and used by one thread.
        let status = unsafe { step(self.handle, &ctx, error_buf(&mut self.error)) };
        self.status(status)
    }

    /// Tell the instance its loop's mode changed, with the current values (bumpless transfer).
    pub fn set_mode<'a>(
        &mut self,
        tick: Tick,
        input: impl Fn(usize) -> &'a [f64],
        outputs: &mut (impl OutputBuffers + ?Sized),
    ) -> Result<(), String> {
        let Some(set_mode) = self.library.descriptor.set_mode else {
            return Ok(());
        };
        let ctx = self.context(tick, input, outputs);
        // SAFETY: as in `step`.
        let status = unsafe { set_mode(self.handle, tick.mode.to_raw(), &ctx, error_buf(&mut self.error)) };
        self.status(status)
    }

    /// Change parameter `port` on line; the plugin may refuse with a reason.
    pub fn set_param(&mut self, port: usize, shape: Shape, data: &[f64]) -> Result<(), String> {
        let meta = &self.library.ports[port];
        if meta.role != Role::Parameter {
            return Err(format!("'{}' is an {}, not a parameter", meta.name, meta.role.name()));
        }
        if meta.fixed {
            return Err(format!("parameter '{}' is fixed once the instance is created", meta.name));
        }
        let Some(set_param) = self.library.descriptor.set_param else {
            return Err(format!("plugin '{}' changes no parameter on line", self.library.name));
        };
        let value = McValue { shape: shape.to_raw(), data: data.as_ptr(), len: data.len() };
        // SAFETY: `value` points into `data`, alive for the call; `handle` is live.
        let status = unsafe { set_param(self.handle, port as u32, &value, error_buf(&mut self.error)) };
        self.status(status)
    }

    /// The instance's state as opaque bytes.
    pub fn save_state(&mut self) -> Result<Vec<u8>, String> {
        let Some(save) = self.library.descriptor.save_state else {
            return Ok(Vec::new());
        };
        let mut buf = vec![0u8; 256];
        loop {
            let mut needed = 0usize;
            // SAFETY: `buf` has `buf.len()` writable bytes; `needed` is writable.
            let status =
                unsafe { save(self.handle, buf.as_mut_ptr(), buf.len(), &mut needed, error_buf(&mut self.error)) };
            match status {
                abi::MC_OK if needed <= buf.len() => {
                    buf.truncate(needed);
                    return Ok(buf);
                }
                abi::MC_ERR_BUFFER_TOO_SMALL if needed > buf.len() && needed < 1 << 30 => buf.resize(needed, 0),
                _ => {
                    return Err(self.status(status).err().unwrap_or_else(|| "save_state failed".into()));
                }
            }
        }
    }

    pub fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let Some(load) = self.library.descriptor.load_state else {
            return if bytes.is_empty() { Ok(()) } else { Err("the plugin cannot load state".into()) };
        };
        // SAFETY: `bytes` is readable for the call; `handle` is live.
        let status = unsafe { load(self.handle, bytes.as_ptr(), bytes.len(), error_buf(&mut self.error)) };
        self.status(status)
    }

    fn context<'a>(
        &mut self,
        tick: Tick,
        input: impl Fn(usize) -> &'a [f64],
        outputs: &mut (impl OutputBuffers + ?Sized),
    ) -> McStepContext {
        // The shapes were set at creation; only where the data is changes from call to call.
        for (i, raw) in self.raw_inputs.iter_mut().enumerate() {
            let data = input(i);
            (raw.data, raw.len) = (data.as_ptr(), data.len());
        }
        let n_outputs = self.raw_outputs.len().min(outputs.count());
        for (i, raw) in self.raw_outputs[..n_outputs].iter_mut().enumerate() {
            (raw.data, raw.len) = outputs.place(i);
        }
        McStepContext {
            size: std::mem::size_of::<McStepContext>() as u32,
            mode: tick.mode.to_raw(),
            time: tick.time,
            period: tick.period,
            tick: tick.tick,
            inputs: self.raw_inputs.as_ptr(),
            n_inputs: self.raw_inputs.len(),
            outputs: self.raw_outputs.as_ptr(),
            n_outputs,
            host: &*self.host,
        }
    }

    fn status(&self, status: i32) -> Result<(), String> {
        if status == abi::MC_OK { Ok(()) } else { Err(error_text(&self.error, status)) }
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        let destroy = self.library.descriptor.destroy.expect("checked at load");
        // SAFETY: `handle` came from this library's create and is destroyed exactly once.
        unsafe { destroy(self.handle) };
    }
}

fn error_buf(buf: &mut [u8]) -> McErrorBuf {
    buf[0] = 0;
    McErrorBuf { ptr: buf.as_mut_ptr() as *mut c_char, cap: buf.len() }
}

/// The message a plugin left in the error buffer (lossy UTF-8, up to the first NUL).
fn error_text(buf: &[u8], status: i32) -> String {
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    let text = String::from_utf8_lossy(&buf[..end]).trim().to_string();
    if text.is_empty() { format!("failed with status {status} and no message") } else { text }
}

/// The log callback every instance gets.
unsafe extern "C" fn host_log(user: *mut c_void, level: u32, msg: *const c_char, len: usize) {
    if user.is_null() || msg.is_null() {
        return;
    }
    // SAFETY: `user` is the `LogContext` this host boxed for the instance; it outlives it.
    let context = unsafe { &*(user as *const LogContext) };
    // SAFETY: the ABI promises `len` readable bytes at `msg`.
    let bytes = unsafe { std::slice::from_raw_parts(msg as *const u8, len.min(64 * 1024)) };
    let text = String::from_utf8_lossy(bytes);
    let instance = context.instance.as_str();
    match level {
        abi::MC_LOG_ERROR => tracing::error!(target: "plugin", instance, "{text}"),
        abi::MC_LOG_WARN => tracing::warn!(target: "plugin", instance, "{text}"),
        abi::MC_LOG_INFO => tracing::info!(target: "plugin", instance, "{text}"),
        abi::MC_LOG_DEBUG => tracing::debug!(target: "plugin", instance, "{text}"),
        _ => tracing::trace!(target: "plugin", instance, "{text}"),
    }
}
