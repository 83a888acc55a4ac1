//! The raw layer: `extern "C"` forwarders from the ABI's function table into an [`Act`].
//!
//! [`export_act!`](crate::export_act) instantiates these for one type. Every forwarder catches
//! panics (unwinding across `extern "C"` would abort the host) and turns them, like `Err`s, into
//! `MC_ERR` with the message in the host's error buffer. The function table is built from
//! `const`s of the ABI's function-pointer types, so the compiler checks every signature.

use crate::abi::{self, McErrorBuf, McHost, McPluginDescriptor, McPortDesc, McShape, McValue};
use crate::act::{Act, Log, Params, Role, StepContext, raw_slice};
use crate::value::{Mode, Shape, ValueRef};
use core::ffi::{c_char, c_void};
use std::cell::RefCell;
use std::ffi::CString;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Once;

/// The descriptor and everything its pointers point into, kept alive in a `static`.
pub struct DescriptorHolder {
    descriptor: McPluginDescriptor,
    _strings: Vec<CString>,
    _ports: Vec<McPortDesc>,
}

// SAFETY: the holder is immutable after construction; its raw pointers point into the holder's
// own heap allocations (strings, port table) and into `'static` defaults, all read-only.
unsafe impl Sync for DescriptorHolder {}
// SAFETY: as above; nothing in it is tied to a thread.
unsafe impl Send for DescriptorHolder {}

impl DescriptorHolder {
    /// The descriptor of `T`, with its strings and port table.
    pub fn new<T: Act>() -> DescriptorHolder {
        install_panic_hook();
        let info = &T::INFO;
        let mut strings = Vec::new();
        let mut c = |s: &str| {
            // Interior NULs cannot cross a C string; drop them rather than fail.
            let s = CString::new(s.replace('\0', "")).expect("NULs removed");
            let p = s.as_ptr();
            strings.push(s);
            p
        };
        let ports: Vec<McPortDesc> = info
            .ports
            .iter()
            .map(|p| McPortDesc {
                name: c(p.name),
                role: p.role.to_raw(),
                flags: if p.fixed { abi::MC_PORT_FIXED } else { 0 }
                    | if p.non_finite { abi::MC_PORT_NON_FINITE } else { 0 },
                shape: p.shape.to_raw(),
                reserved: 0,
                unit: c(p.unit),
                description: c(p.description),
                default_value: if p.default.is_empty() { core::ptr::null() } else { p.default.as_ptr() },
                default_len: p.default.len(),
            })
            .collect();
        let descriptor = McPluginDescriptor {
            abi_major: abi::MC_ABI_MAJOR,
            abi_minor: abi::MC_ABI_MINOR,
            size: core::mem::size_of::<McPluginDescriptor>() as u32,
            port_desc_size: core::mem::size_of::<McPortDesc>() as u32,
            name: c(info.name),
            version: c(info.version),
            description: c(info.description),
            ports: ports.as_ptr(),
            n_ports: ports.len(),
            create: (Forward::<T>::CREATE),
            port_shape: (Forward::<T>::PORT_SHAPE),
            step: (Forward::<T>::STEP),
            set_param: (Forward::<T>::SET_PARAM),
            set_mode: (Forward::<T>::SET_MODE),
            save_state: (Forward::<T>::SAVE_STATE),
            load_state: (Forward::<T>::LOAD_STATE),
            destroy: (Forward::<T>::DESTROY),
        };
        DescriptorHolder { descriptor, _strings: strings, _ports: ports }
    }

    /// The pointer `multicon_plugin_descriptor` returns.
    pub fn as_ptr(&self) -> *const McPluginDescriptor {
        &self.descriptor
    }
}

/// The function table for `T`, as typed constants: a signature that drifts from the ABI's
/// function-pointer types fails to compile here.
struct Forward<T>(core::marker::PhantomData<T>);

impl<T: Act> Forward<T> {
    const CREATE: abi::McCreateFn = Some(create::<T>);
    const PORT_SHAPE: abi::McPortShapeFn = Some(port_shape::<T>);
    const STEP: abi::McStepFn = Some(step::<T>);
    const SET_PARAM: abi::McSetParamFn = Some(set_param::<T>);
    const SET_MODE: abi::McSetModeFn = Some(set_mode::<T>);
    const SAVE_STATE: abi::McSaveStateFn = Some(save_state::<T>);
    const LOAD_STATE: abi::McLoadStateFn = Some(load_state::<T>);
    const DESTROY: abi::McDestroyFn = Some(destroy::<T>);
}

/// Create an instance.
///
/// # Safety
/// `params` must hold `n_params` valid values (one per parameter port, in port-table order),
/// `host` must be null or valid for the call, `out` must be writable, `err` a valid buffer.
pub unsafe extern "C" fn create<T: Act>(
    params: *const McValue,
    n_params: usize,
    host: *const McHost,
    out: *mut *mut c_void,
    err: McErrorBuf,
) -> i32 {
    guard(err, || {
        // SAFETY: the host passes `n_params` values valid for this call.
        let raw = unsafe { raw_slice(params, n_params) };
        let expected = T::INFO.ports.iter().filter(|p| p.role == Role::Parameter).count();
        if raw.len() != expected {
            return Err(format!("expected {expected} parameter values, got {}", raw.len()));
        }
        // SAFETY: each value's data is valid for this call, as above.
        let values = raw.iter().map(|v| unsafe { value_ref(v) }).collect::<Result<_, _>>()?;
        // SAFETY: `host` is null or valid for this call.
        let period = unsafe { host_period(host) };
        let params = Params::new(&T::INFO, values).with_period(period);
        params.check_ranges()?;
        // SAFETY: `host` is null or valid for this call.
        let log = unsafe { Log::from_raw(host) };
        let instance = T::create(&params, &log)?;
        // SAFETY: the host passes a writable out pointer.
        unsafe { *out = Box::into_raw(Box::new(instance)) as *mut c_void };
        Ok(())
    })
}

/// The period a host of minor 1 or later passes in `McHost`; `None` from an older host.
///
/// # Safety
/// `host` must be null or point to a valid `McHost` of at least the `size` it states.
unsafe fn host_period(host: *const McHost) -> Option<f64> {
    if host.is_null() {
        return None;
    }
    // Field reads through the pointer, no reference: an older host's struct is shorter.
    // SAFETY: every host's McHost starts with `size`.
    let size = unsafe { (*host).size } as usize;
    let needed = core::mem::offset_of!(McHost, period) + core::mem::size_of::<f64>();
    // SAFETY: `size` says the host's struct covers `period`.
    (size >= needed).then(|| unsafe { (*host).period })
}

/// The shape of port `port` of an instance.
///
/// # Safety
/// `instance` must come from `create::<T>`; `out` must be writable.
pub unsafe extern "C" fn port_shape<T: Act>(instance: *mut c_void, port: u32, out: *mut McShape) -> i32 {
    let result = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: the instance was made by `create::<T>` and is not used concurrently.
        let act = unsafe { &*(instance as *const T) };
        let declared = T::INFO.ports.get(port as usize)?.shape;
        Some(act.port_shape(port as usize).unwrap_or(declared))
    }));
    match result {
        Ok(Some(shape)) => {
            // SAFETY: the host passes a writable out pointer.
            unsafe { *out = shape.to_raw() };
            abi::MC_OK
        }
        _ => abi::MC_ERR,
    }
}

/// One step of an instance.
///
/// # Safety
/// `instance` must come from `create::<T>`; `ctx` must be valid for the call.
pub unsafe extern "C" fn step<T: Act>(instance: *mut c_void, ctx: *const abi::McStepContext, err: McErrorBuf) -> i32 {
    guard(err, || {
        // SAFETY: the instance was made by `create::<T>`; the host never steps it concurrently.
        let act = unsafe { &mut *(instance as *mut T) };
        // SAFETY: the host passes a context valid for this call.
        let mut ctx = unsafe { StepContext::from_raw(ctx) };
        act.step(&mut ctx)
    })
}

/// Change a parameter on line, after the checks a parameter's declaration implies (not fixed,
/// in range).
///
/// # Safety
/// `instance` must come from `create::<T>`; `value` must be valid for the call.
pub unsafe extern "C" fn set_param<T: Act>(
    instance: *mut c_void,
    port: u32,
    value: *const McValue,
    err: McErrorBuf,
) -> i32 {
    guard(err, || {
        let spec = T::INFO.ports.get(port as usize).ok_or_else(|| format!("no port number {port}"))?;
        // SAFETY: the host passes a value valid for this call.
        let value = unsafe { value_ref(&*value) }?;
        spec.check_change(value.data)?;
        // SAFETY: the instance was made by `create::<T>`; the host never calls it concurrently.
        let act = unsafe { &mut *(instance as *mut T) };
        act.set_param(port as usize, value)
    })
}

/// A mode change of an instance's loop.
///
/// # Safety
/// `instance` must come from `create::<T>`; `ctx` must be valid for the call.
pub unsafe extern "C" fn set_mode<T: Act>(
    instance: *mut c_void,
    mode: u32,
    ctx: *const abi::McStepContext,
    err: McErrorBuf,
) -> i32 {
    guard(err, || {
        // SAFETY: as in `step`.
        let act = unsafe { &mut *(instance as *mut T) };
        // SAFETY: as in `step`.
        let mut ctx = unsafe { StepContext::from_raw(ctx) };
        act.set_mode(Mode::from_raw(mode), &mut ctx)
    })
}

/// Save an instance's state into the host's buffer, or say how large a buffer it needs.
///
/// # Safety
/// `instance` must come from `create::<T>`; `buf` must hold `cap` writable bytes (or be null
/// with `cap == 0`); `out_len` must be writable.
pub unsafe extern "C" fn save_state<T: Act>(
    instance: *mut c_void,
    buf: *mut u8,
    cap: usize,
    out_len: *mut usize,
    err: McErrorBuf,
) -> i32 {
    let mut too_small = false;
    let status = guard(err, || {
        // SAFETY: as in `step`, read-only.
        let act = unsafe { &*(instance as *const T) };
        let bytes = act.save_state();
        // SAFETY: the host passes a writable `out_len`.
        unsafe { *out_len = bytes.len() };
        if bytes.len() > cap {
            too_small = true;
            return Ok(());
        }
        if !bytes.is_empty() {
            // SAFETY: `buf` holds at least `cap >= bytes.len()` writable bytes.
            unsafe { core::ptr::copy_nonoverlapping(bytes.as_ptr(), buf, bytes.len()) };
        }
        Ok(())
    });
    if too_small { abi::MC_ERR_BUFFER_TOO_SMALL } else { status }
}

/// Restore an instance's saved state.
///
/// # Safety
/// `instance` must come from `create::<T>`; `buf` must hold `len` readable bytes.
pub unsafe extern "C" fn load_state<T: Act>(instance: *mut c_void, buf: *const u8, len: usize, err: McErrorBuf) -> i32 {
    guard(err, || {
        // SAFETY: as in `step`.
        let act = unsafe { &mut *(instance as *mut T) };
        // SAFETY: the host passes `len` readable bytes.
        let bytes = unsafe { raw_slice(buf, len) };
        act.load_state(bytes)
    })
}

/// Free an instance.
///
/// # Safety
/// `instance` must come from `create::<T>` and not be used afterwards.
pub unsafe extern "C" fn destroy<T: Act>(instance: *mut c_void) {
    if instance.is_null() {
        return;
    }
    // A panicking Drop must not unwind into the host; the instance is gone either way.
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: the pointer came from `Box::into_raw` in `create::<T>` and is dropped once.
        drop(unsafe { Box::from_raw(instance as *mut T) })
    }));
}

/// A safe view of a raw value, after checking that its length matches its shape.
///
/// # Safety
/// `v.data` must point to `v.len` readable `f64`s valid for `'a`.
unsafe fn value_ref<'a>(v: &McValue) -> Result<ValueRef<'a>, String> {
    let shape = Shape::from_raw(v.shape).ok_or_else(|| format!("unknown value kind {}", v.shape.kind))?;
    if shape.len() != v.len {
        return Err(format!("a {shape} needs {} numbers, got {}", shape.len(), v.len));
    }
    // SAFETY: guaranteed by the caller.
    Ok(ValueRef { shape, data: unsafe { raw_slice(v.data, v.len) } })
}

thread_local! {
    /// Where the panic hook leaves the location and message of a panic inside a forwarder.
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
    static IN_FORWARDER: RefCell<bool> = const { RefCell::new(false) };
}

/// Run `f` at the ABI boundary: an `Err` or a panic becomes `MC_ERR` with its message in `err`.
fn guard(err: McErrorBuf, f: impl FnOnce() -> Result<(), String>) -> i32 {
    IN_FORWARDER.with(|flag| *flag.borrow_mut() = true);
    let result = catch_unwind(AssertUnwindSafe(f));
    IN_FORWARDER.with(|flag| *flag.borrow_mut() = false);
    match result {
        Ok(Ok(())) => abi::MC_OK,
        Ok(Err(message)) => {
            write_error(err, &message);
            abi::MC_ERR
        }
        Err(payload) => {
            let message = LAST_PANIC.with(|p| p.borrow_mut().take()).unwrap_or_else(|| panic_message(payload.as_ref()));
            write_error(err, &format!("panicked: {message}"));
            abi::MC_ERR
        }
    }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Copy `message` into the host's buffer, truncated at a character boundary, NUL-terminated.
pub fn write_error(err: McErrorBuf, message: &str) {
    if err.ptr.is_null() || err.cap == 0 {
        return;
    }
    let mut n = message.len().min(err.cap - 1);
    while !message.is_char_boundary(n) {
        n -= 1;
    }
    // SAFETY: the host's buffer holds `cap` writable bytes and we write `n + 1 <= cap`.
    unsafe {
        core::ptr::copy_nonoverlapping(message.as_ptr(), err.ptr as *mut u8, n);
        *err.ptr.add(n) = 0 as c_char;
    }
}

/// Keep panics inside forwarders off stderr (plugins do not print) and capture their location
/// for the error message; panics elsewhere go to the previous hook. A plugin library has its own
/// copy of std and so its own hook; linked into a Rust program as an rlib, this chains.
fn install_panic_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if IN_FORWARDER.with(|f| *f.borrow()) {
                let payload = panic_message(info.payload());
                let location = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
                LAST_PANIC.with(|p| *p.borrow_mut() = Some(format!("{payload}{location}")));
            } else {
                previous(info);
            }
        }));
    });
}
