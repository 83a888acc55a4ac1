//! The publisher thread: puts each tick's values on their keys, off the control thread.
//!
//! A Zenoh `put` allocates (its payload, its message), about two allocations per value; the
//! control thread only encodes a tick's values back to back into a preallocated [`Batch`] and
//! hands it over ([`crate::handoff`]). When the thread falls behind, ticks are dropped and
//! counted, never waited for: the next tick brings fresher values, and a consumer that misses
//! too many sees its inputs go stale.

use crate::handoff::{self, Producer, WhenFull};
use std::thread::JoinHandle;
use zenoh::Wait;
use zenoh::pubsub::Publisher;

/// Batches in circulation: at a 1 ms period, 64 ms of network hiccup before a drop.
const BATCHES: usize = 64;

/// One tick of one loop: the encoded values of the loop's publishers, in their order.
pub struct Batch {
    pub loop_index: usize,
    pub bytes: Vec<u8>,
    /// Where each value ends in `bytes`.
    pub ends: Vec<usize>,
}

pub struct PublisherThread {
    producer: Producer<Batch>,
    thread: JoinHandle<()>,
}

impl PublisherThread {
    /// Start publishing with `publishers` (per loop, per published variable). `bytes` and
    /// `values` size the batches: the most any loop's tick encodes.
    pub fn start(publishers: Vec<Vec<Publisher<'static>>>, bytes: usize, values: usize) -> PublisherThread {
        let batches = (0..BATCHES)
            .map(|_| Batch { loop_index: 0, bytes: Vec::with_capacity(bytes), ends: Vec::with_capacity(values) })
            .collect();
        let (producer, consumer) = handoff::channel(batches, WhenFull::Drop);
        let thread = std::thread::Builder::new()
            .name("zenoh-publisher".into())
            .spawn(move || {
                while let Ok(batch) = consumer.filled.recv() {
                    let mut start = 0;
                    for (publisher, &end) in publishers[batch.loop_index].iter().zip(&batch.ends) {
                        if let Err(e) = publisher.put(&batch.bytes[start..end]).wait() {
                            tracing::warn!("{}: not published: {e}", publisher.key_expr());
                        }
                        start = end;
                    }
                    consumer.recycle(batch);
                }
            })
            .expect("cannot start the Zenoh publisher thread");
        PublisherThread { producer, thread }
    }

    /// Hand over one tick, filled by `fill`; false when it was dropped.
    pub fn push(&self, fill: impl FnOnce(&mut Batch)) -> bool {
        self.producer.push(fill)
    }

    /// Publish what is queued, end the thread, and say how many ticks were dropped.
    pub fn finish(self) -> u64 {
        let dropped = self.producer.dropped();
        drop(self.producer);
        if self.thread.join().is_err() {
            tracing::error!("zenoh: the publisher thread panicked");
        }
        dropped
    }
}
