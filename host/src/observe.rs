//! Watching a run: the engine calls every [`Observer`] once at the start, after every tick of
//! every loop, and at the end. Everything that watches a run is one: the historians and the
//! `[[summary]]` entries (below), the Rerun recorder, the Zenoh link's publisher. An observer
//! must return quickly and never block, since it runs between ticks.

use crate::historian::Historian;
use crate::pool::{Pool, VarId};
use crate::report::RunReport;
use crate::summary::Summary;
use multicon_sdk::{Mode, Role};
use std::time::Duration;

/// A task's ports as wired: port name, role, and the variable it is aliased to.
#[derive(Debug, Clone)]
pub struct TaskInfo {
    pub instance: String,
    pub plugin: String,
    pub plugin_version: String,
    pub ports: Vec<(String, Role, VarId)>,
}

#[derive(Debug, Clone)]
pub struct LoopInfo {
    pub name: String,
    pub period: Duration,
    pub tasks: Vec<TaskInfo>,
    pub mode_var: VarId,
    pub overruns_var: VarId,
}

/// What a run is: given to observers once, before the first tick.
#[derive(Debug, Clone)]
pub struct RunInfo {
    pub system: String,
    /// The config file's name and its full text, as resolved for this run.
    pub config_name: String,
    pub config_text: String,
    pub loops: Vec<LoopInfo>,
    /// True on the simulated clock.
    pub simulated: bool,
}

/// A historian writes its row after each tick of its loop.
impl Observer for Historian {
    fn on_tick(&mut self, event: &TickEvent<'_>, pool: &Pool) {
        if event.loop_index == self.loop_index {
            self.record(event.time, pool);
        }
    }
}

/// A summary entry adds each tick of its loop to its statistics.
impl Observer for Summary {
    fn on_tick(&mut self, event: &TickEvent<'_>, pool: &Pool) {
        if event.loop_index == self.plan.loop_index {
            self.record(event.time, pool);
        }
    }
}

/// One finished tick of one loop.
#[derive(Debug, Clone, Copy)]
pub struct TickEvent<'a> {
    pub loop_index: usize,
    pub time: f64,
    pub tick: u64,
    pub mode: Mode,
    /// Wall-clock time at the end of the tick, nanoseconds since the Unix epoch (real time
    /// only; 0 on the simulated clock).
    pub wall_ns: u128,
    /// Execution time of the whole tick.
    pub exec_ns: u64,
    /// Each task's time, in task order, on the ticks that time their tasks, and empty on the
    /// others: from the previous task's end to its own (its step and the host's copies around
    /// it), 0 for a task not stepped (faulted, held). Only observers that ask for them get them,
    /// as often as they ask ([`Observer::task_timing`]): timing each task costs a clock read per
    /// task.
    pub task_exec_ns: &'a [u64],
    /// How late the tick started after its deadline (real time; 0 on the simulated clock).
    pub lateness_ns: u64,
    /// Overruns of this loop so far.
    pub overruns: u64,
}

pub trait Observer {
    fn on_start(&mut self, _info: &RunInfo, _pool: &Pool) {}
    fn on_tick(&mut self, event: &TickEvent<'_>, pool: &Pool);
    fn on_finish(&mut self, _report: &RunReport) {}
    /// `Some(interval)` when the observer uses [`TickEvent::task_exec_ns`]: the engine then
    /// times each task on a loop's ticks at least `interval` of run time apart (every tick when
    /// its period is that long or longer).
    fn task_timing(&self) -> Option<Duration> {
        None
    }
}
