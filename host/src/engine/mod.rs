//! Running loops: each tick runs a loop's tasks in config order, synchronously, and moves their
//! outputs into the pool; a scheduler decides which loop ticks next.
//!
//! Determinism: with the simulated clock, ticks happen in order of their nominal times
//! (`tick × period`, exact integer nanoseconds), loops due at the same instant run in config
//! order, and nothing depends on wall time, so one config gives bit-identical output.
//!
//! Faults: when a task's step fails (an error, a panic caught in the plugin, or an output that
//! is NaN or infinite), its outputs keep their last good values, the task is not stepped again,
//! and its loop goes to manual. Other loops go on.

mod reload;
mod snapshot;

pub use snapshot::{Snapshot, SnapshotPolicy, Taken};

use crate::act::{Act, InputPlace, Inputs, Outputs, Span};
use crate::ffi::plugin::Tick;
use crate::ffi::{clock, realtime};
use crate::historian::Historian;
use crate::observe::{LoopInfo, Observer, RunInfo, TaskInfo, TickEvent};
use crate::plan::{LoopPlan, ParamChange, Scheduling, Task};
use crate::pool::{Pool, Quality, VarId, Writer};
use crate::report::{LoopReport, RunReport};
use crate::schedule::ScheduledChange;
pub use crate::stats::Stats;
use crate::wiring::{ClockKind, System};
use multicon_sdk::Mode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How to run.
#[derive(Clone)]
pub struct RunOptions {
    pub clock: ClockKind,
    /// Run ticks whose nominal time is before this; `None` runs until stopped.
    pub until: Option<Duration>,
    /// Set from outside (a signal handler) to end the run after the current tick.
    pub stop: Arc<AtomicBool>,
    /// Show a progress bar (the caller decides whether stderr is a terminal).
    pub progress: bool,
}

impl RunOptions {
    /// Simulated time up to `until`, no progress bar, no outside stop: a run inside a program.
    pub fn simulated(until: Duration) -> RunOptions {
        RunOptions {
            clock: ClockKind::Simulated,
            until: Some(until),
            stop: Arc::new(AtomicBool::new(false)),
            progress: false,
        }
    }
}

/// Acts on a run between ticks: brings in values from outside (the network, process I/O) and
/// applies operator commands. Drivers run on the control thread, at tick boundaries, so what
/// they change is seen whole by the next tick.
pub trait Driver {
    /// Before each tick of loop `loop_index` at nominal `time`.
    fn before_tick(&mut self, engine: &mut Engine, loop_index: usize, time: f64);
    /// After each tick of loop `loop_index`.
    fn after_tick(&mut self, _engine: &mut Engine, _loop_index: usize, _time: f64) {}
    /// Between ticks: while waiting for a real-time deadline or while paused (every ~20 ms).
    fn idle(&mut self, _engine: &mut Engine) {}
}

/// How long the control thread sleeps at a time while waiting, so drivers are served promptly.
const IDLE_SLICE_NS: u128 = 20_000_000;

/// Which tick runs: its number, nominal time and period (s), and whether its tasks are timed.
#[derive(Debug, Clone, Copy)]
struct TickAt {
    tick: u64,
    time: f64,
    period: f64,
    time_tasks: bool,
}

impl TickAt {
    /// What the tick's steps are told, in `mode`.
    fn in_mode(&self, mode: Mode) -> Tick {
        Tick { time: self.time, period: self.period, tick: self.tick, mode }
    }
}

/// A task's places, looked up once: where each input is read, the buffers its step writes its
/// outputs into, and where they go in the pool.
struct TaskIo {
    /// Per input.
    places: Vec<InputPlace>,
    /// The buffers of its outputs (one allocation, [`Outputs`]), which the plugin writes
    /// before they are committed to the pool.
    /// Between steps they hold the outputs' values in the pool (the plugin finds its outputs
    /// pre-filled, as the ABI promises, without a copy per step): a commit copies them there;
    /// whatever else changes the pool's outputs or the buffers (a failed step, `set_mode`, a
    /// restored snapshot) copies the pool's values back ([`LoopRuntime::sync_outputs`]).
    outs: Outputs,
    /// Where its outputs go in the pool's values.
    outputs_at: OutputsAt,
}

struct LoopRuntime {
    plan: LoopPlan,
    period_ns: u64,
    mode: Mode,
    next_tick: u64,
    /// Per task, in the plan's order.
    io: Vec<TaskIo>,
    /// Values of delayed inputs' variables at the start of the tick, one after the other.
    delayed: Vec<f64>,
    /// What `delayed` copies: each variable, its place in the pool, and its place in `delayed`.
    delayed_from: Vec<(VarId, Span, Span)>,
    faulted: Vec<Option<String>>,
    /// Execution time of each task in the last tick.
    task_exec_ns: Vec<u64>,
    /// Tasks not stepped because an input is stale or bad (outputs held).
    held: Vec<bool>,
    /// Per isolated task: its instance's restarts counted so far into `<instance>.restarts`,
    /// which holds the total (a reloaded or resumed instance counts from 0 again, the total
    /// goes on).
    restarts_seen: Vec<u64>,
    /// Lateness of the last tick's start (real time).
    lateness_ns: u64,
    /// Run time (ns) from which the next tick times its tasks, when observers want task times.
    next_task_timing_ns: u128,
    report: LoopReport,
}

pub struct Engine {
    pub pool: Pool,
    loops: Vec<LoopRuntime>,
    historians: Vec<Historian>,
    summaries: Vec<crate::summary::Summary>,
    observers: Vec<Box<dyn Observer>>,
    info: RunInfo,
    paused: bool,
    stop_requested: bool,
    /// `[[schedule]]` entries in time order, and how many have been applied.
    schedule: Vec<ScheduledChange>,
    scheduled: usize,
    schedule_refused: Vec<String>,
    scheduling: Scheduling,
    /// Whether and how often ticks time each task: the shortest interval observers asked for
    /// ([`Observer::task_timing`]), in ns of run time.
    task_timing_ns: Option<u128>,
    /// Where and how often to write snapshots; the next periodic one's run time (ns); the ones
    /// written.
    snapshots: Option<SnapshotPolicy>,
    next_snapshot_ns: u128,
    snapshots_taken: Vec<Taken>,
    /// Run time (ns) the run resumed at (0: from the start).
    resumed_at_ns: u128,
}

impl Engine {
    /// Prepare a system to run; opens the historians' files (`csv_override` replaces the first
    /// historian's file, or records every variable of the first loop if there is none).
    pub fn new(system: System, csv_override: Option<&std::path::Path>) -> anyhow::Result<Engine> {
        Engine::build(system, csv_override, None)
    }

    /// The engine of `system`; with a snapshot to resume, the historians continue its files.
    fn build(
        system: System,
        csv_override: Option<&std::path::Path>,
        resume: Option<&Snapshot>,
    ) -> anyhow::Result<Engine> {
        let System {
            pool,
            loops: plans,
            historians: mut historian_plans,
            summaries,
            name,
            source,
            schedule,
            scheduling,
            ..
        } = system;
        if let Some(path) = csv_override {
            match historian_plans.first_mut() {
                Some(h) => h.file = path.to_path_buf(),
                None if !plans.is_empty() => historian_plans.push(crate::wiring::HistorianPlan {
                    file: path.to_path_buf(),
                    loop_index: 0,
                    variables: (0..pool.len()).collect(),
                }),
                None => {}
            }
        }
        let mut historians = Vec::new();
        for (index, h) in historian_plans.into_iter().enumerate() {
            let historian = match resume {
                Some(snapshot) => Engine::resume_historian(snapshot, index, h, &pool)?,
                None => Historian::create(&h.file, h.loop_index, h.variables, &pool)
                    .map_err(|e| anyhow::anyhow!("historian {}: {e}", h.file.display()))?,
            };
            historians.push(historian);
        }
        let info = RunInfo {
            system: name,
            config_name: source.name.clone(),
            config_text: source.text.clone(),
            loops: plans.iter().map(loop_info).collect(),
            simulated: true,
        };
        let loops = plans.into_iter().map(|plan| LoopRuntime::new(plan, &pool)).collect();
        // The stopwatch measures its rate on first use (2 ms or more): here, not in the first tick.
        clock::Stamp::now();
        let summaries = summaries.into_iter().map(|plan| crate::summary::Summary::new(plan, &pool)).collect();
        Ok(Engine {
            pool,
            loops,
            historians,
            summaries,
            observers: Vec::new(),
            info,
            paused: false,
            stop_requested: false,
            schedule,
            scheduled: 0,
            schedule_refused: Vec::new(),
            scheduling,
            task_timing_ns: None,
            snapshots: None,
            next_snapshot_ns: 0,
            snapshots_taken: Vec::new(),
            resumed_at_ns: 0,
        })
    }

    /// Add an observer; it sees the run from its start.
    pub fn add_observer(&mut self, observer: Box<dyn Observer>) {
        if let Some(interval) = observer.task_timing() {
            let ns = interval.as_nanos();
            self.task_timing_ns = Some(self.task_timing_ns.map_or(ns, |t| t.min(ns)));
        }
        self.observers.push(observer);
    }

    /// The run's description, as observers get it.
    pub fn info(&self) -> &RunInfo {
        &self.info
    }

    /// Run until `until`, a stop request, or forever.
    pub fn run(&mut self, options: &RunOptions) -> RunReport {
        self.run_with(options, &mut [])
    }

    /// Run with drivers acting between ticks.
    pub fn run_with(&mut self, options: &RunOptions, drivers: &mut [&mut dyn Driver]) -> RunReport {
        let progress =
            crate::progress::Progress::new(options.progress && options.clock == ClockKind::Simulated, options.until);
        let until_ns = options.until.map(|d| d.as_nanos());
        // Run time 0 on the monotonic clock: a resumed run continues at the snapshot's time.
        let start_ns = clock::now_ns().saturating_sub(self.resumed_at_ns.min(u64::MAX as u128) as u64);
        if let Some(every) = self.snapshots.as_ref().and_then(|p| p.every) {
            let every = every.as_nanos().max(1);
            self.next_snapshot_ns = (self.resumed_at_ns / every + 1) * every;
        }
        let mut time = 0.0;
        let mut stopped = false;
        self.info.simulated = options.clock == ClockKind::Simulated;
        for o in &mut self.observers {
            o.on_start(&self.info, &self.pool);
        }
        // After the observers have started their threads, which must not inherit the priority.
        let Realtime { scheduled_before, latency_limit, affinity_before } =
            if options.clock == ClockKind::RealTime { self.enter_realtime() } else { Realtime::none() };
        while let Some((li, mut due_ns)) = self.next_due() {
            if until_ns.is_some_and(|u| due_ns >= u) {
                break;
            }
            if self.paused {
                if !self.wait_while_paused(options, start_ns, drivers) {
                    stopped = true;
                    break;
                }
                continue;
            }
            if options.stop.load(Ordering::Relaxed) || self.stop_requested {
                stopped = true;
                break;
            }
            if options.clock == ClockKind::RealTime {
                let tick = self.loops[li].next_tick;
                if !self.wait_for(li, (start_ns, due_ns, until_ns), &options.stop, drivers) {
                    stopped = true;
                    break;
                }
                if self.paused {
                    continue;
                }
                if self.loops[li].next_tick != tick {
                    // Missed ticks were skipped: the tick that runs is a later one, which may lie
                    // past the end of the run (then the loop is done; others may still tick).
                    due_ns = self.loops[li].next_tick as u128 * self.loops[li].period_ns as u128;
                    if until_ns.is_some_and(|u| due_ns >= u) {
                        continue;
                    }
                }
            }
            time = due_ns as f64 / 1e9;
            self.snapshot_if_due(due_ns);
            self.apply_schedule(due_ns);
            for d in drivers.iter_mut() {
                d.before_tick(self, li, time);
            }
            self.run_tick(li);
            for d in drivers.iter_mut() {
                d.after_tick(self, li, time);
            }
            progress.update(time);
        }
        progress.finish();
        self.snapshot_at_end();
        let fifo_priority = scheduled_before.and(self.scheduling.priority);
        if let Some(before) = scheduled_before {
            realtime::restore(before);
        }
        let pinned_cpu = affinity_before.as_ref().and(self.scheduling.cpu);
        if let Some(before) = &affinity_before {
            realtime::restore_affinity(before);
        }
        let report = RunReport {
            loops: self.loops.iter().map(|l| l.report.clone()).collect(),
            time,
            stopped,
            historians: self.historians.iter().map(|h| (h.path.clone(), h.rows)).collect(),
            summary: self.summaries.iter().map(|s| s.report()).collect(),
            schedule_refused: self.schedule_refused.clone(),
            fifo_priority,
            pinned_cpu,
            cpu_latency_us: latency_limit.as_ref().and(self.scheduling.cpu_dma_latency_us),
            snapshot: self.snapshots_taken.last().map(|t| (t.path.clone(), t.time)),
        };
        drop(latency_limit);
        for o in &mut self.observers {
            o.on_finish(&report);
        }
        report
    }

    /// The scheduling `[run]` asks a real-time run for: what to restore afterwards when the
    /// thread's policy or CPUs changed, and the latency limit to hold for the run. Refusals are
    /// warnings: the run goes on without.
    fn enter_realtime(&self) -> Realtime {
        if self.scheduling.lock_memory {
            match realtime::lock_memory() {
                Ok(()) => tracing::info!("memory locked into RAM (run.lock_memory)"),
                Err(e) => tracing::warn!("cannot lock memory (run.lock_memory): {e}; ticks may wait for page faults"),
            }
        }
        let limit = self.scheduling.cpu_dma_latency_us.and_then(|us| match realtime::limit_cpu_latency(us) {
            Ok(limit) => {
                tracing::info!("CPU wake-up latency held at {us} µs (run.cpu_dma_latency_us)");
                Some(limit)
            }
            Err(e) => {
                tracing::warn!(
                    "cannot limit the CPU wake-up latency (run.cpu_dma_latency_us) through /dev/cpu_dma_latency: {e}"
                );
                None
            }
        });
        // The observers' threads started before: they keep every CPU.
        let affinity_before = self.scheduling.cpu.and_then(|cpu| match realtime::pin_to_cpu(cpu) {
            Ok(before) => {
                tracing::info!("control thread pinned to CPU {cpu} (run.cpu)");
                Some(before)
            }
            Err(e) => {
                tracing::warn!("cannot pin the control thread to CPU {cpu} (run.cpu): {e}; it runs on any CPU");
                None
            }
        });
        Realtime { scheduled_before: self.enter_fifo(), latency_limit: limit, affinity_before }
    }

    fn enter_fifo(&self) -> Option<realtime::SchedulingBefore> {
        let priority = self.scheduling.priority?;
        match realtime::set_fifo_priority(priority) {
            Ok(before) => {
                tracing::info!("control thread at SCHED_FIFO priority {priority} (run.priority)");
                Some(before)
            }
            Err(e) => {
                tracing::warn!(
                    "cannot run the control thread at SCHED_FIFO priority {priority} (run.priority): {e}; \
                     running at normal priority (it needs root, CAP_SYS_NICE or an rtprio limit)"
                );
                None
            }
        }
    }

    /// Serve drivers while paused; false when a stop is requested. In real time the loops then
    /// rejoin their grid: ticks that fell in the pause are skipped, not counted as overruns.
    fn wait_while_paused(&mut self, options: &RunOptions, start_ns: u64, drivers: &mut [&mut dyn Driver]) -> bool {
        tracing::info!("paused");
        while self.paused {
            if options.stop.load(Ordering::Relaxed) || self.stop_requested {
                return false;
            }
            for d in drivers.iter_mut() {
                d.idle(self);
            }
            std::thread::sleep(Duration::from_nanos(IDLE_SLICE_NS as u64));
        }
        if options.clock == ClockKind::RealTime {
            let elapsed = clock::now_ns().saturating_sub(start_ns) as u128;
            for l in &mut self.loops {
                l.next_tick = l.next_tick.max(elapsed.div_ceil(l.period_ns as u128) as u64);
            }
        }
        tracing::info!("resumed");
        true
    }

    /// Hold every loop between ticks (operator `pause`); drivers keep being served.
    pub fn pause(&mut self) {
        self.paused = true;
    }

    pub fn resume(&mut self) {
        self.paused = false;
    }

    pub fn is_paused(&self) -> bool {
        self.paused
    }

    /// End the run after the current tick (operator `quit`); the historians are complete.
    pub fn request_stop(&mut self) {
        self.stop_requested = true;
    }

    /// What loop `li` has done so far: ticks, overruns, execution time and lateness.
    pub fn loop_report(&self, li: usize) -> &LoopReport {
        &self.loops[li].report
    }

    /// The mode of loop `li`.
    pub fn loop_mode(&self, li: usize) -> Mode {
        self.loops[li].mode
    }

    /// Write a variable that no instance or the host writes (declared in `[variables]`, an
    /// input's default, or a `[[serial]]` input): what network links and process I/O bring in.
    pub fn write_variable(&mut self, id: VarId, data: &[f64], quality: Quality) -> Result<(), String> {
        let var = self.pool.get(id);
        match var.writer {
            Writer::Declared | Writer::Default { .. } | Writer::Driver { .. } => {}
            ref w => {
                return Err(format!("'{}' is written by {}; it cannot be set from outside", var.name, w.describe()));
            }
        }
        let len = self.pool.data(id).len();
        if data.len() != len {
            return Err(format!("'{}' is a {} ({len} numbers), got {} numbers", var.name, var.shape, data.len()));
        }
        if let Some(bad) = data.iter().find(|v| !v.is_finite()) {
            return Err(format!("'{}': {bad} is not a finite number", var.name));
        }
        self.pool.set(id, data);
        self.pool.set_quality(id, quality);
        Ok(())
    }

    /// Change several parameters at once, at this tick boundary: either every change is
    /// accepted, or none is (changes already applied are undone) and the reason comes back.
    /// Thesis Appendix 2B 3.4 warns of a half-entered set of weightings used part new, part old.
    ///
    /// A plugin checks each change against its current parameters, so a set whose end state is
    /// valid may pass through an invalid one in the order given (raising both limits, the lower
    /// one first). The result must not depend on that order: a refused change is deferred and
    /// retried after the others, pass after pass while a pass applies something. If some are
    /// still refused, everything is undone and the first of them is reported.
    pub fn set_params(&mut self, changes: &[ParamChange]) -> Result<(), String> {
        let mut pending = Vec::new();
        for c in changes {
            pending.push((c, self.locate_param(c)?));
        }
        let mut applied: Vec<(ParamTarget, Vec<f64>)> = Vec::new();
        loop {
            let before = pending.len();
            let mut refused = Vec::new();
            for (c, target) in pending {
                let old = self.pool.data(target.3).to_vec();
                match self.apply_param(target, &c.data) {
                    Ok(()) => applied.push((target, old)),
                    Err(reason) => refused.push((c, target, reason)),
                }
            }
            let Some((first, _, reason)) = refused.first() else { return Ok(()) };
            if refused.len() == before {
                let message = format!("{}.{}: {reason}", first.instance, first.param);
                self.undo_params(applied);
                return Err(message);
            }
            pending = refused.into_iter().map(|(c, target, _)| (c, target)).collect();
        }
    }

    /// One parameter to the plugin and, if it accepts, into the pool.
    fn apply_param(&mut self, (li, k, port, var): ParamTarget, data: &[f64]) -> Result<(), String> {
        let shape = shape_of(&self.pool, var);
        self.loops[li].plan.tasks[k].instance.set_param(port, shape, data)?;
        self.pool.set(var, data);
        Ok(())
    }

    /// Undo applied changes newest first: each step goes back to a state the plugin already held.
    fn undo_params(&mut self, applied: Vec<(ParamTarget, Vec<f64>)>) {
        for (target, old) in applied.into_iter().rev() {
            if let Err(e) = self.apply_param(target, &old) {
                tracing::error!("undoing a refused parameter set: the plugin refused its old value: {e}");
            }
        }
    }

    /// Apply the `[[schedule]]` entries due at or before the tick boundary `due_ns` (ns of run
    /// time), in order: each entry's parameters as one atomic set, then its modes. A set the
    /// plugin refuses is logged with the entry's place; the run goes on.
    fn apply_schedule(&mut self, due_ns: u128) {
        while let Some(entry) = self.schedule.get(self.scheduled)
            && entry.at.as_nanos() <= due_ns
        {
            let entry = entry.clone();
            self.scheduled += 1;
            let at = entry.at.as_secs_f64();
            if !entry.set.is_empty() {
                let what: Vec<String> = entry
                    .set
                    .iter()
                    .map(|c| match c.data.as_slice() {
                        [v] => format!("{}.{} = {v}", c.instance, c.param),
                        data => format!("{}.{} = {data:?}", c.instance, c.param),
                    })
                    .collect();
                match self.set_params(&entry.set) {
                    Ok(()) => tracing::info!("schedule ({}) at {at} s: {}", entry.origin, what.join(", ")),
                    Err(e) => {
                        let refused = format!("{} at t = {at} s: {e}", entry.origin);
                        tracing::error!("schedule: refused, nothing changed: {refused}");
                        self.schedule_refused.push(refused);
                    }
                }
            }
            for &(li, mode) in &entry.modes {
                let name = &self.loops[li].plan.name;
                tracing::info!("schedule ({}) at {at} s: loop '{name}' to {}", entry.origin, mode.name());
                if let Err(e) = self.set_loop_mode(li, mode) {
                    let refused = format!("{} at t = {at} s: {e}", entry.origin);
                    tracing::error!("schedule: refused: {refused}");
                    self.schedule_refused.push(refused);
                }
            }
        }
    }

    /// Loop and task index of the instance `name`.
    fn locate_task(&self, name: &str) -> Option<(usize, usize)> {
        self.loops
            .iter()
            .enumerate()
            .find_map(|(li, l)| l.plan.tasks.iter().position(|t| t.instance.name() == name).map(|k| (li, k)))
    }

    /// Loop, task and port of an instance's parameter, with its pool variable; checks the size.
    fn locate_param(&self, c: &ParamChange) -> Result<ParamTarget, String> {
        let (li, k) = self.locate_task(&c.instance).ok_or_else(|| format!("no running instance '{}'", c.instance))?;
        let task = &self.loops[li].plan.tasks[k];
        let lib = task.instance.library();
        let port = lib
            .port_index(&c.param)
            .filter(|&p| lib.ports[p].role == multicon_sdk::Role::Parameter)
            .ok_or_else(|| format!("instance '{}' has no parameter '{}'", c.instance, c.param))?;
        if lib.ports[port].fixed {
            return Err(format!("{}.{} is fixed once the instance is created", c.instance, c.param));
        }
        let &(_, var) = task.params.iter().find(|(p, _)| *p == port).expect("every parameter has a variable");
        if !lib.ports[port].non_finite
            && let Some(bad) = c.data.iter().find(|v| !v.is_finite())
        {
            return Err(format!("{}.{}: {bad} is not a finite number", c.instance, c.param));
        }
        let len = self.pool.data(var).len();
        if c.data.len() != len {
            return Err(format!(
                "{}.{} is a {} ({len} numbers), got {} numbers",
                c.instance,
                c.param,
                self.pool.get(var).shape,
                c.data.len()
            ));
        }
        Ok((li, k, port, var))
    }

    /// Run the next due tick at once, whatever the clock (for tests and benchmarks): returns
    /// the loop index and the tick's nominal time.
    pub fn step_next(&mut self) -> Option<(usize, f64)> {
        let (li, due_ns) = self.next_due()?;
        self.apply_schedule(due_ns);
        let time = self.run_tick(li);
        Some((li, time))
    }

    /// The loop due next and its nominal time: the earliest; ties go to the first in the config.
    fn next_due(&self) -> Option<(usize, u128)> {
        self.loops
            .iter()
            .enumerate()
            .map(|(i, l)| (i, l.next_tick as u128 * l.period_ns as u128))
            .min_by_key(|&(i, due)| (due, i))
    }

    /// Real time: sleep to the tick's absolute deadline; count it late if it starts a period or
    /// more after it, and skip (counted as overruns) the ticks that were missed. Returns false
    /// when a stop was requested while waiting.
    fn wait_for(
        &mut self,
        li: usize,
        (start_ns, due_ns, until_ns): (u64, u128, Option<u128>),
        stop: &AtomicBool,
        drivers: &mut [&mut dyn Driver],
    ) -> bool {
        let deadline = start_ns as u128 + due_ns;
        // Sleep in slices so stop requests and drivers (operator commands) are served promptly
        // even with long periods.
        loop {
            if stop.load(Ordering::Relaxed) || self.stop_requested {
                return false;
            }
            let now = clock::now_ns() as u128;
            if now >= deadline {
                break;
            }
            clock::sleep_until_ns(deadline.min(now + IDLE_SLICE_NS) as u64);
            for d in drivers.iter_mut() {
                d.idle(self);
            }
            if self.paused {
                // The tick is not run now; the caller's pause handling takes over.
                return true;
            }
        }
        if self.paused {
            return true;
        }
        let lateness = (clock::now_ns() as u128).saturating_sub(deadline) as u64;
        let l = &mut self.loops[li];
        l.report.lateness.add(lateness);
        l.lateness_ns = lateness;
        if lateness >= l.period_ns {
            // Deadlines at or after the end of the run are not the run's to miss.
            let left = until_ns.map_or(u64::MAX, |u| (u.div_ceil(u128::from(l.period_ns)) as u64) - l.next_tick);
            let missed = (lateness / l.period_ns).min(left);
            tracing::warn!(
                "loop '{}' started tick {} {:.3} ms late: skipping {missed} missed tick(s)",
                l.plan.name,
                l.next_tick,
                lateness as f64 / 1e6
            );
            l.next_tick += missed;
            l.report.overruns += missed;
            self.pool.set_scalar(l.plan.overruns_var, l.report.overruns as f64);
        }
        true
    }

    /// One tick of loop `li`: copy delayed inputs, step every task in order, commit outputs,
    /// then tell the historians and observers. Returns the tick's nominal time (s).
    ///
    /// The tick is timed by a stamp at its start and one at its end ([`clock::Stamp`]: the CPU's
    /// counter where it is steady). Only when an observer wants each task's time, and at most
    /// once per interval it asks for, a tick also takes one after each task: a task's time is
    /// then the tick's time from the previous task's end to its own (its step and the host's
    /// copies around it). A stamp is not free (10-25 ns here, a clock read 40-60 ns, on a
    /// virtual machine that traps the counter 100-350 ns): a tick of fast, simple steps would
    /// otherwise spend more time timing itself than stepping.
    fn run_tick(&mut self, li: usize) -> f64 {
        let started = clock::Stamp::now();
        let l = &mut self.loops[li];
        let pool = &mut self.pool;
        let at = l.begin_tick(pool, self.task_timing_ns);
        l.step_tasks(pool, &at, started);
        let elapsed = l.end_tick(pool, started);
        if !(self.historians.is_empty() && self.summaries.is_empty() && self.observers.is_empty()) {
            self.notify_observers(li, at, elapsed);
        }
        at.time
    }

    /// Tell everything that watches the run about the tick of loop `li` just run, which took
    /// `elapsed_ns`, the one way they are all told ([`Observer::on_tick`]): the run's own
    /// historians and summaries first (the engine keeps them by type: the report and snapshots
    /// read them), then the observers added (the Rerun recorder, the Zenoh link's publisher).
    fn notify_observers(&mut self, li: usize, at: TickAt, elapsed_ns: u64) {
        // Another clock read: only real time has a wall-clock timeline.
        let wall_ns = if self.info.simulated {
            0
        } else {
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0)
        };
        let l = &self.loops[li];
        let event = TickEvent {
            loop_index: li,
            time: at.time,
            tick: at.tick,
            mode: l.mode,
            wall_ns,
            exec_ns: elapsed_ns,
            task_exec_ns: if at.time_tasks { &l.task_exec_ns } else { &[] },
            lateness_ns: l.lateness_ns,
            overruns: l.report.overruns,
        };
        for h in &mut self.historians {
            h.on_tick(&event, &self.pool);
        }
        for s in &mut self.summaries {
            s.on_tick(&event, &self.pool);
        }
        for o in &mut self.observers {
            o.on_tick(&event, &self.pool);
        }
    }

    /// Switch a loop between auto and manual (operator command). Going to auto clears faults:
    /// every task, the faulted ones included, is told and may initialise bumplessly. Auto is
    /// refused while an input of the loop is stale or bad: its task would be held, so the
    /// loop would show auto without controlling; the reason names the input and its source.
    pub fn set_loop_mode(&mut self, li: usize, mode: Mode) -> Result<(), String> {
        if mode == Mode::Auto
            && let Some((instance, var)) = self.untrusted_input(li)
        {
            let v = self.pool.get(var);
            let quality = self.pool.quality(var);
            let source = match quality {
                Quality::Stale => "its remote value is not fresh".to_string(),
                _ => format!("written by {}", v.writer.describe()),
            };
            return Err(format!(
                "loop '{}' stays in manual: input '{}' of instance '{instance}' is {} ({source})",
                self.loops[li].plan.name,
                v.name,
                quality.name()
            ));
        }
        let l = &mut self.loops[li];
        if mode == Mode::Auto {
            l.faulted.iter_mut().for_each(|f| *f = None);
        }
        l.mode = mode;
        l.report.mode = mode;
        self.pool.set_scalar(l.plan.mode_var, if mode == Mode::Auto { 1.0 } else { 0.0 });
        let tick = l.next_tick_at(mode);
        let LoopRuntime { plan, io, delayed, faulted, .. } = l;
        tell_mode(plan, io, delayed, faulted, &mut self.pool, &tick);
        for k in 0..l.plan.tasks.len() {
            l.count_restarts(k, &mut self.pool);
        }
        Ok(())
    }

    /// The first input of loop `li`'s tasks that is not good: the reading instance and the
    /// variable.
    pub fn untrusted_input(&self, li: usize) -> Option<(&str, VarId)> {
        let l = &self.loops[li];
        l.plan.tasks.iter().zip(&l.io).find_map(|(task, io)| {
            let var = io.places.iter().map(|place| place.var()).find(|&v| self.pool.holds_readers(v))?;
            Some((task.instance.name(), var))
        })
    }

    pub fn loop_index(&self, name: &str) -> Option<usize> {
        self.loops.iter().position(|l| l.plan.name == name)
    }
}

impl LoopRuntime {
    fn new(plan: LoopPlan, pool: &Pool) -> LoopRuntime {
        let (mut delayed, mut delayed_from) = (Vec::new(), Vec::<(VarId, Span, Span)>::new());
        let mut place_of = |var: VarId, is_delayed: bool| {
            let in_pool = pool.span(var);
            if !is_delayed {
                return InputPlace::Pool(var, in_pool);
            }
            // One copy of a variable however many tasks read it delayed.
            let copy = match delayed_from.iter().find(|(v, ..)| *v == var) {
                Some(&(.., copy)) => copy,
                None => {
                    let copy = Span { start: delayed.len(), end: delayed.len() + pool.data(var).len() };
                    delayed.extend_from_slice(pool.data(var));
                    delayed_from.push((var, in_pool, copy));
                    copy
                }
            };
            InputPlace::Delayed(var, copy)
        };
        let io = plan
            .tasks
            .iter()
            .map(|t| TaskIo {
                places: t.inputs.iter().map(|b| place_of(b.var, b.delayed)).collect(),
                outs: Outputs::from_values(t.outputs.iter().map(|&v| pool.data(v))),
                outputs_at: OutputsAt::of(pool, &t.outputs),
            })
            .collect();
        let period_ns = plan.period.as_nanos().max(1) as u64;
        let report = LoopReport {
            name: plan.name.clone(),
            period: plan.period,
            ticks: 0,
            overruns: 0,
            mode: Mode::Auto,
            exec: Stats::default(),
            lateness: Stats::default(),
            faults: Vec::new(),
            restarts: Vec::new(),
        };
        LoopRuntime {
            faulted: vec![None; plan.tasks.len()],
            task_exec_ns: vec![0; plan.tasks.len()],
            held: vec![false; plan.tasks.len()],
            restarts_seen: vec![0; plan.tasks.len()],
            lateness_ns: 0,
            next_task_timing_ns: 0,
            plan,
            period_ns,
            mode: Mode::Auto,
            next_tick: 0,
            io,
            delayed,
            delayed_from,
            report,
        }
    }

    /// Start a tick: copy the delayed inputs' values, and say when it is and whether its tasks
    /// are timed (observers asked for task times, at most once per `task_timing_ns`).
    fn begin_tick(&mut self, pool: &Pool, task_timing_ns: Option<u128>) -> TickAt {
        let values = pool.values();
        for &(_, from, to) in &self.delayed_from {
            crate::pool::copy_values(&mut self.delayed[to.start..to.end], &values[from.start..from.end]);
        }
        let tick = self.next_tick;
        let due_ns = tick as u128 * self.period_ns as u128;
        let next_task_timing_ns = &mut self.next_task_timing_ns;
        let time_tasks = task_timing_ns.is_some_and(|interval| {
            let due = due_ns >= *next_task_timing_ns;
            if due {
                *next_task_timing_ns = due_ns + interval;
            }
            due
        });
        TickAt { tick, time: seconds_at(tick, self.period_ns), period: self.plan.period.as_secs_f64(), time_tasks }
    }

    /// Step every task in order and commit its outputs; a held or faulted task is skipped.
    fn step_tasks(&mut self, pool: &mut Pool, at: &TickAt, started: clock::Stamp) {
        // Qualities change only between ticks: when every input is good, no task needs looking at.
        let any_untrusted = pool.any_holds_readers();
        let mut first = 0;
        if at.time_tasks {
            self.task_exec_ns.iter_mut().for_each(|t| *t = 0);
        } else if !any_untrusted && self.faulted.iter().all(Option::is_none) && !self.held.contains(&true) {
            // The usual tick: every task runs and none is timed.
            match self.step_in_turn(pool, at) {
                Ok(()) => return,
                Err((k, message)) => {
                    self.fault(k, message, pool, at);
                    first = k + 1;
                }
            }
        }
        let mut task_end = started;
        for k in first..self.plan.tasks.len() {
            if self.faulted[k].is_some() {
                if self.plan.tasks[k].restarts.is_some() {
                    self.plan.tasks[k].instance.revive();
                    self.count_restarts(k, pool);
                }
                continue;
            }
            // A stale or bad input (not declared `hold_readers = false`) holds the task (its
            // outputs keep their values) and puts the loop in manual; what brought the input in
            // decides when to return to auto.
            // Readers on other hosts are told the held outputs are no better than that input
            // (`Pool::reported_quality`); tasks here still read them as before.
            let untrusted = any_untrusted.then(|| self.untrusted_source(k, pool)).flatten();
            if let Some(var) = untrusted {
                self.hold(k, var, pool, at);
                continue;
            }
            if self.held[k] {
                self.release(k, pool);
            }
            self.step_task(k, pool, at, &mut task_end);
        }
    }

    /// The worst input of task `k` that holds its readers (stale or bad), if any.
    fn untrusted_source(&self, k: usize, pool: &Pool) -> Option<VarId> {
        let vars = self.io[k].places.iter().map(|place| place.var());
        vars.filter(|&v| pool.holds_readers(v)).max_by_key(|&v| pool.quality(v))
    }

    /// Hold task `k` on its untrusted input `var`: its outputs are no better than that input;
    /// the first tick it is held, the loop goes to manual.
    fn hold(&mut self, k: usize, var: VarId, pool: &mut Pool, at: &TickAt) {
        let quality = pool.quality(var);
        for &out in &self.plan.tasks[k].outputs {
            pool.set_held_by(out, quality);
        }
        if !self.held[k] {
            self.held[k] = true;
            tracing::warn!(
                "instance '{}' (loop '{}') holds its outputs: input '{}' is {}",
                self.plan.tasks[k].instance.name(),
                self.plan.name,
                pool.get(var).name,
                pool.quality(var).name()
            );
            self.go_to_manual(pool, at);
        }
    }

    /// Task `k`'s inputs are good again: its outputs are no longer held.
    fn release(&mut self, k: usize, pool: &mut Pool) {
        self.held[k] = false;
        for &out in &self.plan.tasks[k].outputs {
            pool.set_held_by(out, Quality::Good);
        }
        tracing::info!(
            "instance '{}' (loop '{}'): inputs good again",
            self.plan.tasks[k].instance.name(),
            self.plan.name
        );
    }

    /// Step every task in order and commit its outputs, when none is held, faulted or timed:
    /// the loop without the per-task checks. Stops at the first task that fails, with its index
    /// and reason (the caller faults it and goes on with the rest).
    fn step_in_turn(&mut self, pool: &mut Pool, at: &TickAt) -> Result<(), (usize, String)> {
        let tick = at.in_mode(self.mode);
        for (k, (task, io)) in self.plan.tasks.iter_mut().zip(&mut self.io).enumerate() {
            step_and_commit(task, &tick, io, &self.delayed, pool).map_err(|message| (k, message))?;
        }
        Ok(())
    }

    /// Step task `k` and commit its outputs; a failed step faults the task and puts the loop in
    /// manual. When the tick's tasks are timed, the task's time runs from `task_end` (the
    /// previous task's end), which moves to its own.
    fn step_task(&mut self, k: usize, pool: &mut Pool, at: &TickAt, task_end: &mut clock::Stamp) {
        let tick = at.in_mode(self.mode);
        let result = step_and_commit(&mut self.plan.tasks[k], &tick, &mut self.io[k], &self.delayed, pool);
        if at.time_tasks {
            let now = clock::Stamp::now();
            self.task_exec_ns[k] = now.ns_since(*task_end);
            *task_end = now;
        }
        if let Err(message) = result {
            self.fault(k, message, pool, at);
        }
    }

    /// Task `k` failed its step: it is faulted (stepped no more until the loop returns to
    /// auto), and the loop goes to manual.
    fn fault(&mut self, k: usize, message: String, pool: &mut Pool, at: &TickAt) {
        let name = self.plan.tasks[k].instance.name();
        tracing::error!(
            "instance '{name}' (loop '{}') failed at t = {time} s, tick {tick_no}: {message}; \
             loop '{}' goes to manual with outputs held",
            self.plan.name,
            self.plan.name,
            time = at.time,
            tick_no = at.tick,
        );
        self.report.faults.push(format!("{name}: {message}"));
        self.faulted[k] = Some(message);
        self.go_to_manual(pool, at);
    }

    /// An isolated task's new restarts, added to its `<instance>.restarts` and the loop's report.
    fn count_restarts(&mut self, k: usize, pool: &mut Pool) {
        let task = &self.plan.tasks[k];
        let (Some(var), n) = (task.restarts, task.instance.restarts()) else { return };
        let new = n.saturating_sub(self.restarts_seen[k]);
        if new == 0 {
            return;
        }
        self.restarts_seen[k] = n;
        let total = pool.data(var)[0] as u64 + new;
        pool.set_scalar(var, total as f64);
        let name = task.instance.name();
        match self.report.restarts.iter_mut().find(|(i, _)| i == name) {
            Some((_, count)) => *count = total,
            None => self.report.restarts.push((name.to_string(), total)),
        }
    }

    /// Make every task's output buffers the pool's values again (see [`TaskIo::outs`]).
    fn sync_outputs(&mut self, pool: &Pool) {
        for (io, task) in self.io.iter_mut().zip(&self.plan.tasks) {
            fill_from_pool(&mut io.outs, &task.outputs, pool);
        }
    }

    /// The tick the loop is due to run next, in `mode`: what a change between ticks (a mode
    /// switch, a reload) tells its instances.
    fn next_tick_at(&self, mode: Mode) -> Tick {
        let time = seconds_at(self.next_tick, self.period_ns);
        Tick { time, period: self.plan.period.as_secs_f64(), tick: self.next_tick, mode }
    }

    /// Put the loop in manual if it is in auto (a task is held or faulted): its mode variable
    /// says so, and every task not faulted is told, at this tick.
    fn go_to_manual(&mut self, pool: &mut Pool, at: &TickAt) {
        if self.mode != Mode::Auto {
            return;
        }
        self.mode = Mode::Manual;
        pool.set_scalar(self.plan.mode_var, 0.0);
        let tick = at.in_mode(Mode::Manual);
        tell_mode(&mut self.plan, &mut self.io, &self.delayed, &mut self.faulted, pool, &tick);
    }

    /// End a tick: count it, and an overrun when it took a period or longer; returns its time
    /// in ns.
    fn end_tick(&mut self, pool: &mut Pool, started: clock::Stamp) -> u64 {
        self.next_tick += 1;
        self.report.ticks += 1;
        self.report.mode = self.mode;
        let elapsed = clock::Stamp::now().ns_since(started);
        self.report.exec.add(elapsed);
        if elapsed >= self.period_ns {
            self.report.overruns += 1;
            pool.set_scalar(self.plan.overruns_var, self.report.overruns as f64);
        }
        elapsed
    }
}

/// What a real-time run changed about the control thread, to undo when it ends.
struct Realtime {
    scheduled_before: Option<realtime::SchedulingBefore>,
    latency_limit: Option<realtime::CpuLatencyLimit>,
    affinity_before: Option<realtime::AffinityBefore>,
}

impl Realtime {
    fn none() -> Realtime {
        Realtime { scheduled_before: None, latency_limit: None, affinity_before: None }
    }
}

/// Where a parameter lives: loop, task, port, and its pool variable.
type ParamTarget = (usize, usize, usize, VarId);

fn shape_of(pool: &Pool, var: VarId) -> multicon_sdk::Shape {
    pool.get(var).shape
}

fn loop_info(plan: &LoopPlan) -> LoopInfo {
    let tasks = plan
        .tasks
        .iter()
        .map(|t| {
            let lib = t.instance.library();
            let (mut inputs, mut outputs) = (t.inputs.iter(), t.outputs.iter());
            let mut params = t.params.iter();
            let ports = lib
                .ports
                .iter()
                .filter_map(|p| {
                    let var = match p.role {
                        multicon_sdk::Role::Input => inputs.next().map(|b| b.var),
                        multicon_sdk::Role::Output => outputs.next().copied(),
                        multicon_sdk::Role::Parameter => params.next().map(|(_, v)| *v),
                    }?;
                    Some((p.name.clone(), p.role, var))
                })
                .collect();
            TaskInfo {
                instance: t.instance.name().to_string(),
                plugin: lib.name.clone(),
                plugin_version: lib.version.clone(),
                ports,
            }
        })
        .collect();
    LoopInfo {
        name: plan.name.clone(),
        period: plan.period,
        tasks,
        mode_var: plan.mode_var,
        overruns_var: plan.overruns_var,
    }
}

/// The run time of `tick` at a period of `period_ns`, in seconds.
fn seconds_at(tick: u64, period_ns: u64) -> f64 {
    // In u64 (one conversion instruction) for the first 584 years of a run, not u128 (a call).
    match tick.checked_mul(period_ns) {
        Some(ns) => ns as f64 / 1e9,
        None => (tick as u128 * period_ns as u128) as f64 / 1e9,
    }
}

/// One step of `task` at its places `io` (delayed inputs in `delayed`), its outputs committed
/// to the pool ([`commit`]). Inlined into the loops that step tasks: as a call of its own it
/// made each step about 4 ns dearer here (step_overhead: 55 ns a step against 51).
#[inline(always)]
fn step_and_commit(
    task: &mut Task,
    tick: &Tick,
    io: &mut TaskIo,
    delayed: &[f64],
    pool: &mut Pool,
) -> Result<(), String> {
    let inputs = Inputs::Placed { values: pool.values(), delayed, places: &io.places };
    task.instance.step(tick, &inputs, &mut io.outs)?;
    commit(task, &io.outs, &io.outputs_at, pool)
}

/// Where a task's outputs go in the pool's values.
enum OutputsAt {
    /// One after the other in the pool as in the task's buffer: one copy.
    Run(Span),
    /// Each output at its own place.
    Each(Vec<Span>),
}

impl OutputsAt {
    fn of(pool: &Pool, outputs: &[VarId]) -> OutputsAt {
        let spans: Vec<Span> = outputs.iter().map(|&v| pool.span(v)).collect();
        let adjacent = spans.windows(2).all(|pair| pair[0].end == pair[1].start);
        match (spans.first(), spans.last()) {
            (Some(first), Some(last)) if adjacent => OutputsAt::Run(Span { start: first.start, end: last.end }),
            _ => OutputsAt::Each(spans),
        }
    }
}

/// Move a step's outputs into the pool (at `at`), unless one of them is NaN or infinite:
/// that is a fault of the task, and its outputs keep their last good values. The check is one
/// pass over the values, without looking at the ports; only a fault looks up the output's name.
fn commit(task: &Task, outs: &Outputs, at: &OutputsAt, pool: &mut Pool) -> Result<(), String> {
    if all_finite(outs.values()) {
        let values = pool.values_mut();
        match at {
            OutputsAt::Run(run) => crate::pool::copy_values(&mut values[run.start..run.end], outs.values()),
            OutputsAt::Each(spans) => {
                for (i, at) in spans.iter().enumerate() {
                    crate::pool::copy_values(&mut values[at.start..at.end], outs.get(i));
                }
            }
        }
        return Ok(());
    }
    let output_names = task.instance.library().ports.iter().filter(|p| p.role == multicon_sdk::Role::Output);
    let (port, bad) = outs
        .iter()
        .zip(output_names)
        .find_map(|(buf, port)| buf.iter().find(|v| !v.is_finite()).map(|bad| (port, bad)))
        .expect("a value that is not finite");
    Err(format!("output '{}' is {bad}", port.name))
}

/// Whether every value is finite: its exponent bits are not all ones, as they are in NaN and
/// ±∞. One 8-byte read per value, on purpose: a step's outputs were written a moment ago by
/// the plugin, value by value or a few at a time, and a wider read across two such writes
/// waits until they reach the cache, where a read of what one write wrote is served at once
/// (store-to-load forwarding). Checked with two values at once (x·0 summed), this check cost
/// the engine about a sixth of the ABI call's time more (step_overhead's side-by-side line:
/// 0.48 of the call against 0.33).
fn all_finite(values: &[f64]) -> bool {
    const EXPONENT: u64 = 0x7ff0_0000_0000_0000;
    !values.iter().any(|v| v.to_bits() & EXPONENT == EXPONENT)
}

/// Tell `instance` (a task's, or the one replacing it) the mode of `tick` with the current
/// values: its outputs' buffers `outs` hold the pool's values of `outputs` before the call and
/// again after it (what `set_mode` writes there is no output).
fn tell_task_mode(
    instance: &mut dyn Act,
    outputs: &[VarId],
    outs: &mut Outputs,
    inputs: &Inputs<'_>,
    pool: &Pool,
    tick: &Tick,
) -> Result<(), String> {
    fill_from_pool(outs, outputs, pool);
    let result = instance.set_mode(tick, inputs, outs);
    fill_from_pool(outs, outputs, pool);
    result
}

/// Output buffers made the pool's values of their variables.
fn fill_from_pool(outs: &mut Outputs, outputs: &[VarId], pool: &Pool) {
    for (i, &var) in outputs.iter().enumerate() {
        crate::pool::copy_values(outs.get_mut(i), pool.data(var));
    }
}

/// Call `set_mode` on every task of a loop that is not faulted, with its current values; a task
/// that fails it is faulted too.
fn tell_mode(
    plan: &mut LoopPlan,
    io: &mut [TaskIo],
    delayed: &[f64],
    faulted: &mut [Option<String>],
    pool: &mut Pool,
    tick: &Tick,
) {
    for (k, (task, io)) in plan.tasks.iter_mut().zip(io).enumerate() {
        if faulted[k].is_some() {
            continue;
        }
        let inputs = Inputs::Placed { values: pool.values(), delayed, places: &io.places };
        let result = tell_task_mode(&mut *task.instance, &task.outputs, &mut io.outs, &inputs, pool, tick);
        if let Err(message) = result {
            tracing::error!(
                "instance '{}' refused mode {}: {message}; it is stopped",
                task.instance.name(),
                tick.mode.name()
            );
            faulted[k] = Some(message);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_finite_finds_a_nan_or_an_infinity_anywhere() {
        let finite = [0.0, -0.0, 1.5, -2.0, f64::MAX, f64::MIN, f64::MIN_POSITIVE, 5e-324, -5e-324];
        for len in 0..13 {
            let values: Vec<f64> = (0..len).map(|i| finite[i % finite.len()]).collect();
            assert!(all_finite(&values), "{values:?}");
            for at in 0..len {
                for bad in [f64::NAN, -f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let mut values = values.clone();
                    values[at] = bad;
                    assert!(!all_finite(&values), "{values:?}");
                }
            }
        }
        assert!(!all_finite(&[f64::INFINITY, f64::NEG_INFINITY]));
    }

    #[test]
    fn outputs_next_to_each_other_in_the_pool_are_one_copy() {
        let mut pool = Pool::default();
        let mut add = |name: &str, data: &[f64]| {
            let shape = if data.len() == 1 {
                multicon_sdk::Shape::scalar()
            } else {
                multicon_sdk::Shape::vector(data.len() as u32)
            };
            let var = crate::pool::Variable {
                name: name.into(),
                shape,
                unit: String::new(),
                description: String::new(),
                writer: Writer::Declared,
            };
            pool.add(var, data).unwrap()
        };
        let (a, b, c) = (add("a", &[1.0]), add("b", &[2.0, 3.0]), add("c", &[4.0]));
        assert!(matches!(OutputsAt::of(&pool, &[a, b, c]), OutputsAt::Run(Span { start: 0, end: 4 })));
        let OutputsAt::Each(spans) = OutputsAt::of(&pool, &[a, c]) else { panic!("a and c are not adjacent") };
        assert_eq!(spans.iter().map(|s| (s.start, s.end)).collect::<Vec<_>>(), [(0, 1), (3, 4)]);
        // In another order than the pool's they are not one run either.
        assert!(matches!(OutputsAt::of(&pool, &[b, a]), OutputsAt::Each(_)));
    }
}
