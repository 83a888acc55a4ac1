//! Out-of-process isolation of an instance: [`IsolatedInstance`] runs a plugin in a child
//! process (`multicon worker`, the host's own executable in a hidden mode) and steps it over
//! pipes, so that a segfault, an abort or a hang in plugin code costs that instance a restart,
//! not the host its life. A panic is caught at the ABI boundary anyway; this is for what cannot
//! be caught in process (a C plugin's null pointer, `abort()`, an endless loop).
//!
//! - [`protocol`]: the frames, `f64`s bit for bit.
//! - [`channel`]: frames over a pipe with a deadline, into reused buffers.
//! - [`child`]: the worker process: started, killed, reaped, its end named ("died of SIGSEGV").
//! - [`backoff`]: when to restart after a death.
//! - [`instance`]: [`IsolatedInstance`], the [`crate::act::Act`] the engine steps.
//! - [`worker`]: the child's side, what `multicon worker` runs.
//!
//! # Transport: two pipes, one request and one answer per call
//!
//! A step is one small frame each way (the tick, the inputs and the outputs' current values;
//! then the outputs). Its cost is the two wake-ups of a round trip, so what matters is the
//! cheapest wake-up, not bandwidth. Measured on the 2-core VM this was written on, with other
//! builds keeping its cores busy, a 128-byte round trip between two processes took 4.3 to 12.3
//! µs on average over a pipe pair (with the load), 7.7 to 14.7 µs over a Unix socketpair, the
//! pipes always the faster. Shared
//! memory would still need a futex to wake the child between periods (the same wake-up),
//! unless the child spins, which on two loaded cores starves the very process it waits for
//! (measured: a parent spinning 20 µs before it slept made round trips hundreds of µs long).
//! Pipes also give the failure signals for free: end of file when the child dies, `EPIPE` on
//! writing to it, and `poll` with a time-out for the deadline.
//!
//! What a step costs is mostly where the two processes run. `benches/isolated_step.rs`
//! measured an isolated `tf` step at 8.3 µs in one run and 14 µs in another (8.7 and 12.7 µs
//! with a checkpoint every step) against 62-70 ns in process, when the bare pipe round trip
//! took 8.0 and 12.3 µs under the same loads: the protocol adds about a microsecond to the
//! wake-ups, and a wake-up on the other CPU of this VM is the expensive part. With both
//! processes on one CPU (`taskset -c 0`, which the worker inherits from the thread that starts
//! it) the isolated step took 5.4 µs (6.4 µs with a checkpoint every step), the bare round
//! trip 4.0 µs. A host that pins its control thread gets that by starting its workers from it.
//!
//! # Checkpoints
//!
//! A restarted process must go on from where the old one was, so the parent keeps the last
//! state the child saved ([`Isolation::checkpoint`] steps apart, and after every successful
//! `set_param` and `load_state`), with the parameters it was saved under and the changes made
//! since (replayed after loading it). The state rides on the step's answer, not a round trip
//! of its own. The trade-off: checkpointing every step makes a restart lose nothing but adds
//! `save_state` and the state's bytes to every step (a few hundred bytes for most plugins, more
//! for long delay lines or large models); every N steps costs 1/N of that and a restart goes
//! on from up to N - 1 steps back. After `load_state` the checkpoint is the bytes loaded (what
//! the child would save), without asking it.
//!
//! # No process left behind
//!
//! Every process that died or was killed is reaped by the call that saw it go, and the
//! instance's Drop ends its process. A worker whose parent died ends too: its main loop reads
//! end of file, and a watchdog thread that waits for the requests pipe to hang up ends it even
//! while its plugin spins. (`PR_SET_PDEATHSIG` would not do: it fires when the *thread* that
//! started the child ends, and an instance may outlive the thread that created it.)

pub mod backoff;
pub mod channel;
pub mod child;
pub mod instance;
pub mod protocol;
pub mod worker;

pub use backoff::Backoff;
pub use child::WORKER_EXE_VAR;
pub use instance::{IsolatedInstance, Isolation};

use crate::act::Act;
use crate::ffi::plugin::{CreateError, Instance, PluginLibrary};
use multicon_sdk::Shape;
use std::sync::Arc;

/// An instance of `library`, in this process or, with `isolation`, in a worker process of its
/// own: what the wiring creates and what a reload creates again.
pub fn create_act(
    library: Arc<PluginLibrary>,
    name: &str,
    params: &[(Shape, Vec<f64>)],
    period: f64,
    isolation: Option<&Isolation>,
) -> Result<Box<dyn Act>, CreateError> {
    Ok(match isolation {
        None => Box::new(Instance::create(library, name, params, period)?),
        Some(isolation) => Box::new(IsolatedInstance::create(library, name, params, period, isolation)?),
    })
}
