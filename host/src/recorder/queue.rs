//! The bounded hand-off from the control path to the recorder thread.
//!
//! A fixed set of sample buffers circulates: the control path takes a free one, fills it and
//! sends it; the recorder thread logs it and sends it back. Both channels are preallocated
//! (`sync_channel`) and a buffer's vectors keep their capacity, so a tick never allocates. With
//! no free buffer the tick's sample is dropped and counted (or, with [`WhenFull::Wait`], the
//! control path waits for one).

use super::settings::WhenFull;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};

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
    fn with_capacity(values: usize, tasks: usize) -> Sample {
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
}

/// The control path's end.
pub struct Producer {
    filled: SyncSender<Sample>,
    free: Receiver<Sample>,
    dropped: Arc<AtomicU64>,
    when_full: WhenFull,
}

/// The recorder thread's end.
pub struct Consumer {
    pub filled: Receiver<Sample>,
    free: SyncSender<Sample>,
    dropped: Arc<AtomicU64>,
}

/// `buffers` samples, each with room for `values` values and `tasks` step times.
pub fn queue(buffers: usize, values: usize, tasks: usize, when_full: WhenFull) -> (Producer, Consumer) {
    let buffers = buffers.max(1);
    let (filled_tx, filled_rx) = sync_channel(buffers);
    let (free_tx, free_rx) = sync_channel(buffers);
    for _ in 0..buffers {
        free_tx.send(Sample::with_capacity(values, tasks)).expect("room for every buffer");
    }
    let dropped = Arc::new(AtomicU64::new(0));
    (
        Producer { filled: filled_tx, free: free_rx, dropped: dropped.clone(), when_full },
        Consumer { filled: filled_rx, free: free_tx, dropped },
    )
}

impl Producer {
    /// Fill a free buffer with `fill` and send it; false when the sample was dropped.
    pub fn push(&self, fill: impl FnOnce(&mut Sample)) -> bool {
        let buffer = match self.when_full {
            // Empty: no free buffer; disconnected: the recorder is gone. Either way, dropped.
            WhenFull::Drop => self.free.try_recv().ok(),
            WhenFull::Wait => self.free.recv().ok(),
        };
        let Some(mut sample) = buffer else {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        };
        fill(&mut sample);
        // Never blocks: at most `buffers` samples exist. Fails only when the recorder is gone.
        if self.filled.send(sample).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        true
    }

    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

impl Consumer {
    /// Give a logged sample's buffer back to the control path.
    pub fn recycle(&self, sample: Sample) {
        let _ = self.free.try_send(sample);
    }

    /// Samples dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fill(tick: u64) -> impl FnOnce(&mut Sample) {
        move |s| {
            s.tick = tick;
            s.values.clear();
            s.values.extend_from_slice(&[tick as f64; 3]);
        }
    }

    #[test]
    fn a_full_queue_drops_and_counts_without_waiting() {
        let (p, c) = queue(2, 3, 0, WhenFull::Drop);
        assert!(p.push(fill(0)) && p.push(fill(1)));
        assert!(!p.push(fill(2)), "no free buffer: dropped");
        assert_eq!((p.dropped(), c.dropped()), (1, 1));
        let first = c.filled.recv().unwrap();
        assert_eq!((first.tick, first.values.as_slice()), (0, &[0.0; 3][..]));
        c.recycle(first);
        assert!(p.push(fill(3)), "a recycled buffer is used again");
        let ticks: Vec<u64> = c.filled.try_iter().map(|s| s.tick).collect();
        assert_eq!(ticks, [1, 3]);
        assert_eq!(p.dropped(), 1);
    }

    #[test]
    fn buffers_keep_their_capacity() {
        let (p, c) = queue(1, 3, 0, WhenFull::Drop);
        p.push(fill(0));
        let s = c.filled.recv().unwrap();
        let ptr = s.values.as_ptr();
        c.recycle(s);
        p.push(fill(1));
        assert_eq!(c.filled.recv().unwrap().values.as_ptr(), ptr, "same allocation, no new one");
    }

    #[test]
    fn waiting_producer_records_every_sample() {
        let (p, c) = queue(1, 3, 0, WhenFull::Wait);
        let consumer = std::thread::spawn(move || {
            let mut ticks = Vec::new();
            while let Ok(s) = c.filled.recv() {
                ticks.push(s.tick);
                c.recycle(s);
            }
            ticks
        });
        for t in 0..100 {
            assert!(p.push(fill(t)));
        }
        assert_eq!(p.dropped(), 0);
        drop(p);
        assert_eq!(consumer.join().unwrap(), (0..100).collect::<Vec<_>>());
    }
}
