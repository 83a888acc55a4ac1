//! What the control thread hands the recorder thread: a [`Batch`] of ticks' [`Sample`]s.

use crate::observe::TickEvent;
use crate::pool::Pool;
use std::ops::Range;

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
        if self.values.len() != copied.len {
            self.values.resize(copied.len, 0.0);
        }
        let (mut at, values) = (0, pool.values());
        for run in &copied.runs {
            let n = run.len();
            crate::pool::copy_values(&mut self.values[at..at + n], &values[run.clone()]);
            at += n;
        }
    }

    /// Ask the CPU for this sample's memory ahead of [`Sample::fill`] (see
    /// [`crate::ffi::cache`]): the recorder thread read it last, on the other CPU.
    fn prefetch(&self) {
        crate::ffi::cache::prefetch_for_write(std::slice::from_ref(self));
        crate::ffi::cache::prefetch_for_write(&self.values);
    }
}

/// What a sample of one loop copies: its variables' values in the order of its
/// [`super::paths::LoopLayout`], as runs of the pool's [`Pool::values`]. A layout lists its
/// variables in the order the pool holds them, so the variables next to each other there are
/// copied together: a loop of 50 instances is a handful of copies a tick, not one for each of
/// its ~150 variables.
#[derive(Debug, Clone)]
pub struct Copied {
    runs: Vec<Range<usize>>,
    len: usize,
}

impl Copied {
    pub fn of(layout: &super::paths::LoopLayout, pool: &Pool) -> Copied {
        let mut runs: Vec<Range<usize>> = Vec::new();
        for &var in &layout.copied {
            let range = pool.range(var);
            match runs.last_mut() {
                Some(last) if last.end == range.start => last.end = range.end,
                _ => runs.push(range),
            }
        }
        let len = runs.iter().map(Range::len).sum();
        debug_assert_eq!(len, layout.value_len, "the layout's values are its variables'");
        Copied { runs, len }
    }

    /// How many copies a tick makes.
    pub fn runs(&self) -> usize {
        self.runs.len()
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
        match self.samples.get(self.len) {
            // The next tick's sample comes over from the other CPU while this tick ends and the
            // next one steps its tasks.
            Some(next) => {
                next.prefetch();
                false
            }
            None => true,
        }
    }

    /// Ask the CPU for the first sample's memory (a batch back from the recorder thread).
    pub fn prefetch_first(&self) {
        if let Some(first) = self.samples.first() {
            first.prefetch();
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pool::{Variable, Writer};
    use crate::recorder::paths::LoopLayout;
    use multicon_sdk::Shape;

    fn var(name: &str, len: usize) -> Variable {
        let shape = if len == 1 { Shape::scalar() } else { Shape::vector(len as u32) };
        Variable { name: name.into(), shape, unit: String::new(), description: String::new(), writer: Writer::Host }
    }

    /// A pool of five variables, values numbered from 0 in the pool's order; the layout copies
    /// all but the third.
    fn pool_and_layout() -> (Pool, LoopLayout) {
        let mut pool = Pool::default();
        let mut next = 0.0;
        let mut ids = Vec::new();
        for (name, len) in [("a", 1), ("b", 3), ("c", 2), ("d", 1), ("e", 9)] {
            let data: Vec<f64> = (0..len).map(|i| next + i as f64).collect();
            next += len as f64;
            ids.push(pool.add(var(name, len), &data).unwrap());
        }
        let copied = vec![ids[0], ids[1], ids[3], ids[4]];
        let value_len = copied.iter().map(|&v| pool.data(v).len()).sum();
        let layout = LoopLayout {
            name: "l".into(),
            period_s: 1.0,
            copied,
            value_len,
            series: Vec::new(),
            transfer_functions: Vec::new(),
            tasks: Vec::new(),
        };
        (pool, layout)
    }

    #[test]
    fn a_sample_holds_the_layouts_values_in_order_copied_in_runs() {
        let (pool, layout) = pool_and_layout();
        let copied = Copied::of(&layout, &pool);
        // a and b are next to each other, c is not copied, d and e are next to each other.
        assert_eq!(copied.runs(), 2);
        let mut sample = Sample::with_capacity(layout.value_len, 0);
        let event = TickEvent {
            loop_index: 0,
            time: 0.0,
            tick: 0,
            mode: multicon_sdk::Mode::Auto,
            wall_ns: 0,
            exec_ns: 0,
            task_exec_ns: &[],
            lateness_ns: 0,
            overruns: 0,
        };
        sample.fill(&event, &pool, &copied);
        let expected: Vec<f64> = layout.copied.iter().flat_map(|&v| pool.data(v).to_vec()).collect();
        assert_eq!(sample.values, expected);
        assert_eq!(sample.values, [0.0, 1.0, 2.0, 3.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 13.0, 14.0, 15.0]);
    }
}
