//! The plan of a run: what the wiring checked and the engine runs. Loops of tasks, each task an
//! instance with its ports resolved to pool variables; the scheduling a real-time run asks for;
//! parameter changes as the schedule, operators and the autotuner hand them to the engine.

use crate::act::Act;
use crate::isolate::Isolation;
use crate::pool::VarId;
use std::time::Duration;

/// Where an input reads from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Binding {
    pub var: VarId,
    /// Read the value the variable had at the start of the loop's tick (`delay = 1`).
    pub delayed: bool,
}

/// An instance placed in a loop, with its ports resolved to pool variables.
pub struct Task {
    pub instance: Box<dyn Act>,
    /// One per input port, in port-table order.
    pub inputs: Vec<Binding>,
    /// One per output port, in port-table order.
    pub outputs: Vec<VarId>,
    /// Parameter port index → its variable.
    pub params: Vec<(usize, VarId)>,
    /// An isolated instance's `<instance>.restarts`: how many times its process was started
    /// again (`None` in process).
    pub restarts: Option<VarId>,
    /// How the instance is isolated (`isolate = true`); `None`: in process.
    pub isolation: Option<Isolation>,
}

/// A loop: its tasks in config order, stepped every `period`.
pub struct LoopPlan {
    pub name: String,
    pub period: Duration,
    pub tasks: Vec<Task>,
    /// `<loop>.mode`: 1 in auto, 0 in manual.
    pub mode_var: VarId,
    /// `<loop>.overruns`: ticks that started a period or more late, or ran longer than one.
    pub overruns_var: VarId,
}

/// How a real-time run asks the OS to schedule its control thread.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Scheduling {
    /// SCHED_FIFO at this priority (1-99); `None`: the normal policy.
    pub priority: Option<u8>,
    /// The one CPU the control thread runs on; `None`: any the process may use.
    pub cpu: Option<usize>,
    /// Lock the process's memory into RAM.
    pub lock_memory: bool,
    /// Hold the CPUs' wake-up latency at most this many µs.
    pub cpu_dma_latency_us: Option<u32>,
}

/// One parameter change of an atomic set: instance, parameter, new value.
#[derive(Debug, Clone)]
pub struct ParamChange {
    pub instance: String,
    pub param: String,
    pub data: Vec<f64>,
}
