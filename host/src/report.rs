//! What a run came to, loop by loop: the engine keeps it up to date, the CLI prints it, the
//! operator commands report from it, and observers get it when the run ends.

use crate::stats::Stats;
use multicon_sdk::Mode;
use std::time::Duration;

/// What happened to one loop.
#[derive(Debug, Clone)]
pub struct LoopReport {
    pub name: String,
    pub period: Duration,
    pub ticks: u64,
    pub overruns: u64,
    pub mode: Mode,
    /// Execution time of whole ticks.
    pub exec: Stats,
    /// How late ticks started after their deadlines (real time only).
    pub lateness: Stats,
    /// `instance: message` of every task that faulted.
    pub faults: Vec<String>,
    /// Isolated instances whose process was started again, and how many times.
    pub restarts: Vec<(String, u64)>,
}

/// What a run came to: each loop's report, the time reached, the historians' rows.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub loops: Vec<LoopReport>,
    /// Nominal time reached, in seconds.
    pub time: f64,
    pub stopped: bool,
    pub historians: Vec<(std::path::PathBuf, u64)>,
    /// `[[summary]]` entries' statistics, in config order.
    pub summary: Vec<crate::summary::SummaryReport>,
    /// `[[schedule]]` entries whose parameter set a plugin refused: where, when and why.
    pub schedule_refused: Vec<String>,
    /// The SCHED_FIFO priority the control thread ran at (real time, when `[run] priority`
    /// asked and the OS allowed it).
    pub fifo_priority: Option<u8>,
    /// The CPU the control thread ran on alone (real time, `[run] cpu`, when the OS allowed it).
    pub pinned_cpu: Option<usize>,
    /// The CPU wake-up latency limit held during the run (real time, `[run] cpu_dma_latency_us`).
    pub cpu_latency_us: Option<u32>,
    /// The last snapshot written (`--snapshot-every`): its file and the run time it resumes at.
    pub snapshot: Option<(std::path::PathBuf, f64)>,
}
