//! What the control thread hands the recorder thread: a [`Batch`] of ticks' [`Sample`]s.

use crate::observe::TickEvent;
use crate::pool::{Pool, VarId};

/// One tick of one loop, as the recorder logs it.
#[derive(Debug, Clone)]
pub struct Sample {
    pub loop_index: usize,
    pub time: f64,
    pub tick: u64,
    pub wall_ns: u128,
    pub exec_ns: u64,
    pub lateness_ns: u64,
    pub task_exec_ns: Vec<u64>,
    /// The loop's copied variables, laid out as its [`super::paths::LoopLayout`] says.
    pub values: Vec<f64>,
}

impl Sample {
    /// A buffer with room for `values` values and `tasks` step times, so filling it does not
    /// allocate.
    pub fn with_capacity(values: usize, tasks: usize) -> Sample {
        Sample {
            loop_index: 0,
            time: 0.0,
            tick: 0,
            wall_ns: 0,
            exec_ns: 0,
            lateness_ns: 0,
            task_exec_ns: Vec::with_capacity(tasks),
            values: Vec::with_capacity(values),
        }
    }

    /// Copy one tick: its times, its tasks' step times, and its loop's values as `copied` says.
    /// This is all a recorder costs the control thread, besides handing the buffer over; it
    /// does not allocate (the buffer has the capacity).
    pub fn fill(&mut self, event: &TickEvent<'_>, pool: &Pool, copied: &Copied) {
        self.loop_index = event.loop_index;
        self.time = event.time;
        self.tick = event.tick;
        self.wall_ns = event.wall_ns;
        self.exec_ns = event.exec_ns;
        self.lateness_ns = event.lateness_ns;
        self.task_exec_ns.clear();
        self.task_exec_ns.extend_from_slice(event.task_exec_ns);
        // Written in place, each value by `copy_values`; the buffer has room for every loop's.
        if self.values.len() != copied.len {
            self.values.resize(copied.len, 0.0);
        }
        let mut at = 0;
        for &var in &copied.vars {
            let data = pool.data(var);
            crate::pool::copy_values(&mut self.values[at..at + data.len()], data);
            at += data.len();
        }
    }
}

/// What a sample of one loop copies: its variables in the order of its
/// [`super::paths::LoopLayout`], and how many numbers they hold.
#[derive(Debug, Clone)]
pub struct Copied {
    vars: Vec<VarId>,
    len: usize,
}

impl Copied {
    pub fn of(layout: &super::paths::LoopLayout) -> Copied {
        Copied { vars: layout.copied.clone(), len: layout.value_len }
    }
}

/// Ticks handed over together: one hand-off (and the cache traffic of the queue's indices
/// between the two CPUs) for several ticks instead of one each.
#[derive(Debug, Clone)]
pub struct Batch {
    samples: Vec<Sample>,
    len: usize,
}

impl Batch {
    /// Room for `ticks` samples of `values` values and `tasks` step times: filling it does not
    /// allocate.
    pub fn with_capacity(ticks: usize, values: usize, tasks: usize) -> Batch {
        Batch { samples: (0..ticks.max(1)).map(|_| Sample::with_capacity(values, tasks)).collect(), len: 0 }
    }

    /// Add one tick (see [`Sample::fill`]); true when the batch is then full.
    pub fn fill_next(&mut self, event: &TickEvent<'_>, pool: &Pool, copied: &Copied) -> bool {
        self.samples[self.len].fill(event, pool, copied);
        self.len += 1;
        self.len == self.samples.len()
    }

    /// The ticks filled, oldest first.
    pub fn samples(&self) -> &[Sample] {
        &self.samples[..self.len]
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Empty again, keeping every sample's room (the recorder thread, before recycling it).
    pub fn clear(&mut self) {
        self.len = 0;
    }
}
