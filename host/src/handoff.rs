//! A bounded hand-off from the control thread to a worker thread (the Rerun recorder, the Zenoh
//! publisher), without allocating on the control thread.
//!
//! A fixed set of buffers circulates: the control thread takes a free one, fills it and sends
//! it; the worker uses it and sends it back. Both channels are preallocated (`sync_channel`) and
//! a buffer's vectors keep their capacity, so a hand-off never allocates. With no free buffer the
//! control thread drops what it would have sent and counts it, or, with [`WhenFull::Wait`],
//! waits for one.
//!
//! A worker that waits in `filled.recv()` is woken by every send: a system call on the control
//! thread (1-2 µs). One that needs no prompt wake-up (the Rerun recorder) polls `try_recv`
//! and sleeps when the queue is empty, so a send costs a few atomic operations.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};

/// What the control thread does when no buffer is free.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WhenFull {
    /// Drop and count: the control thread never waits.
    Drop,
    /// Wait for the worker to free a buffer: nothing is lost.
    Wait,
}

/// The control thread's end.
pub struct Producer<T> {
    filled: SyncSender<T>,
    free: Receiver<T>,
    dropped: Arc<AtomicU64>,
    when_full: WhenFull,
}

/// The worker's end.
pub struct Consumer<T> {
    pub filled: Receiver<T>,
    free: SyncSender<T>,
    dropped: Arc<AtomicU64>,
}

/// A hand-off circulating `buffers` (at least one).
pub fn channel<T>(buffers: Vec<T>, when_full: WhenFull) -> (Producer<T>, Consumer<T>) {
    assert!(!buffers.is_empty(), "a hand-off needs a buffer");
    let (filled_tx, filled_rx) = sync_channel(buffers.len());
    let (free_tx, free_rx) = sync_channel(buffers.len());
    for b in buffers {
        free_tx.send(b).expect("room for every buffer");
    }
    let dropped = Arc::new(AtomicU64::new(0));
    (
        Producer { filled: filled_tx, free: free_rx, dropped: dropped.clone(), when_full },
        Consumer { filled: filled_rx, free: free_tx, dropped },
    )
}

impl<T> Producer<T> {
    /// Fill a free buffer with `fill` and send it; false when it was dropped.
    pub fn push(&self, fill: impl FnOnce(&mut T)) -> bool {
        let Some(mut b) = self.take() else { return false };
        fill(&mut b);
        self.send(b)
    }

    /// A free buffer to fill over a while, then [`Producer::send`]; `None` (counted as a drop)
    /// when there is none, as the policy says.
    pub fn take(&self) -> Option<T> {
        let buffer = match self.when_full {
            // Empty: no free buffer; disconnected: the worker is gone. Either way, dropped.
            WhenFull::Drop => self.free.try_recv().ok(),
            WhenFull::Wait => self.free.recv().ok(),
        };
        if buffer.is_none() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        buffer
    }

    /// A free buffer if one is free now, without waiting and without counting a drop when
    /// there is none: for taking the next buffer early, while the one just sent is logged.
    pub fn take_free(&self) -> Option<T> {
        self.free.try_recv().ok()
    }

    /// Send a buffer [`Producer::take`] gave; false (counted) when the worker is gone.
    pub fn send(&self, buffer: T) -> bool {
        // Never blocks: at most as many buffers exist as the channel holds.
        if self.filled.send(buffer).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        true
    }

    /// Count `n` hand-offs dropped by the caller.
    pub fn count_dropped(&self, n: u64) {
        self.dropped.fetch_add(n, Ordering::Relaxed);
    }

    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

impl<T> Consumer<T> {
    /// Give a used buffer back to the control thread.
    pub fn recycle(&self, buffer: T) {
        let _ = self.free.try_send(buffer);
    }

    /// Hand-offs dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A test buffer: a tick number and its values.
    #[derive(Default)]
    struct Sample {
        tick: u64,
        values: Vec<f64>,
    }

    fn buffers(n: usize) -> Vec<Sample> {
        (0..n).map(|_| Sample { tick: 0, values: Vec::with_capacity(3) }).collect()
    }

    fn fill(tick: u64) -> impl FnOnce(&mut Sample) {
        move |s| {
            s.tick = tick;
            s.values.clear();
            s.values.extend_from_slice(&[tick as f64; 3]);
        }
    }

    #[test]
    fn a_full_queue_drops_and_counts_without_waiting() {
        let (p, c) = channel(buffers(2), WhenFull::Drop);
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
    fn taking_a_free_buffer_early_counts_no_drop() {
        let (p, c) = channel(buffers(1), WhenFull::Drop);
        let b = p.take_free().expect("one buffer free");
        assert!(p.take_free().is_none(), "none left");
        assert_eq!(p.dropped(), 0, "an early take that finds none is no drop");
        assert!(p.send(b));
        c.recycle(c.filled.recv().unwrap());
        assert!(p.take_free().is_some(), "the recycled buffer");
    }

    #[test]
    fn buffers_keep_their_capacity() {
        let (p, c) = channel(buffers(1), WhenFull::Drop);
        p.push(fill(0));
        let s = c.filled.recv().unwrap();
        let ptr = s.values.as_ptr();
        c.recycle(s);
        p.push(fill(1));
        assert_eq!(c.filled.recv().unwrap().values.as_ptr(), ptr, "same allocation, no new one");
    }

    #[test]
    fn waiting_producer_records_every_sample() {
        let (p, c) = channel(buffers(1), WhenFull::Wait);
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
