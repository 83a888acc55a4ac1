//! Streaming a run to Rerun: signals, parameter trajectories, timing, and each transfer
//! function's frequency response and pole-zero map, to an .rrd file, a viewer it starts, or a
//! running viewer.
//!
//! The control path only copies the loop's variables into a preallocated [`sample::Sample`]
//! of a [`sample::Batch`] and hands the batch over when it is full ([`crate::handoff`]); a
//! recorder thread ([`worker`]) makes the Rerun calls. A batch holds as many ticks as the
//! fastest loop runs in [`BATCH_LATENCY`] (at most [`BATCH_TICKS`]), so what a live viewer shows
//! lags the run by no more than that, and a tick costs the control path its copy and a share of
//! one hand-off. (While every loop is paused, the ticks of a partly filled batch wait for the
//! next tick or the end of the run.) When the queue is full a real-time run drops the sample
//! and counts it (`/run/recorder/dropped`); a simulated run waits, so its recording has every
//! tick (see [`crate::settings::rerun::WhenFull`]).
//!
//! Entity paths: [`paths`]. Timelines: [`worker`]. Default layout: [`blueprint`]. The file,
//! in segments that each end in a footer, so memory stays bounded: [`segments`].

pub mod blueprint;
pub mod columns;
pub mod frequency;
pub mod metadata;
pub mod paths;
pub mod plot;
pub mod sample;
pub mod segments;
pub mod worker;

use crate::handoff;
use crate::observe::{Observer, RunInfo, TickEvent};
use crate::pool::Pool;
use crate::report::RunReport;
use crate::settings::rerun::RerunSettings;
use anyhow::Context;
use re_sdk::log::ChunkBatcherConfig;
use re_sdk::sink::{GrpcSink, LogSink};
use re_sdk::{RecordingStream, RecordingStreamBuilder};
use sample::{Batch, Copied};
use segments::{SegmentedFileSink, Segments};
use std::thread::JoinHandle;

pub use crate::handoff::WhenFull;

/// Bytes of logged data the Rerun SDK lets wait between the recorder thread and the sinks
/// before `send_columns` blocks (the SDK's default is 100 MiB). A recorder that gets ahead of
/// the file writer waits here instead of growing the heap: a few of its batches (a 1024-row
/// batch of a 1 kHz loop of 50 signals is about 2 MiB).
pub const MAX_BYTES_IN_FLIGHT: u64 = 16 * 1024 * 1024;

/// The nice value of the recorder's threads (ours, the Rerun SDK's, and a viewer it starts): they
/// are background work, which takes a CPU from the control thread only when nothing else wants
/// it ([`crate::ffi::realtime::make_background`]). Measured by `--bench rerun_logging` on two
/// CPUs, at the normal priority the SDK's threads and ours stalled the control thread for time
/// slices often enough to double what logging cost a tick.
pub const RECORDER_NICE: i32 = 10;

/// The Rerun recorder, an [`Observer`]: [`RerunRecorder::open`] it, add it to the engine.
pub struct RerunRecorder {
    settings: RerunSettings,
    /// Until the run starts; then the recorder thread owns it.
    stream: Option<RecordingStream>,
    /// The file's segments, when saving.
    segments: Option<Segments>,
    running: Option<Running>,
}

/// The most a live viewer lags a real-time run for batching (see the module's text).
pub const BATCH_LATENCY: std::time::Duration = std::time::Duration::from_millis(50);
/// The most ticks a batch holds.
pub const BATCH_TICKS: usize = 32;

struct Running {
    producer: handoff::Producer<Batch>,
    /// The batch being filled; `None` until a tick takes a free one.
    filling: Option<Batch>,
    /// Per loop, what a sample copies.
    copied: Vec<Copied>,
    thread: JoinHandle<()>,
}

impl Running {
    /// Hand over the batch being filled, if it holds anything.
    fn hand_over(&mut self) {
        if let Some(batch) = self.filling.take()
            && !batch.is_empty()
        {
            let ticks = batch.samples().len() as u64;
            if !self.producer.send(batch) {
                self.producer.count_dropped(ticks - 1);
            }
        }
    }
}

/// Ticks per batch: as many as the fastest loop runs in [`BATCH_LATENCY`], within
/// [`BATCH_TICKS`] and the queue's length; a simulated run, watched by no one in real time, fills
/// whole batches.
fn batch_ticks(info: &RunInfo, queue: usize) -> usize {
    let fastest = info.loops.iter().map(|l| l.period).min().unwrap_or(BATCH_LATENCY);
    let ticks = if info.simulated {
        BATCH_TICKS
    } else {
        (BATCH_LATENCY.as_nanos() / fastest.as_nanos().max(1)).clamp(1, BATCH_TICKS as u128) as usize
    };
    ticks.min(queue.max(1))
}

impl RerunRecorder {
    /// Open the sinks the settings name (writing the file, starting or reaching the viewer), so
    /// a bad path or a missing viewer is an error before anything runs.
    ///
    /// The SDK starts its threads here: on a thread of background priority, which they inherit.
    pub fn open(settings: &RerunSettings, system_name: &str) -> anyhow::Result<RerunRecorder> {
        std::thread::scope(|scope| {
            let opening = scope.spawn(|| {
                background("opening the recording");
                Self::open_here(settings, system_name)
            });
            opening.join().unwrap_or_else(|_| Err(anyhow::anyhow!("opening the Rerun recording panicked")))
        })
    }

    fn open_here(settings: &RerunSettings, system_name: &str) -> anyhow::Result<RerunRecorder> {
        let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();
        let mut segments = None;
        if let Some(path) = &settings.save {
            let (sink, handle) = SegmentedFileSink::create(path, settings.segment_chunks)
                .with_context(|| format!("cannot write the recording {}", path.display()))?;
            sinks.push(Box::new(sink));
            segments = Some(handle);
        }
        if settings.spawn {
            // A viewer of its own (on a free port if 9876 is taken), not whatever listens there.
            let spawned = re_sdk::spawn(&re_sdk::SpawnOptions { new: true, ..Default::default() })
                .context("cannot start the Rerun viewer (is `rerun` on PATH? pip install rerun-sdk==0.36.3)")?;
            sinks.push(grpc_sink(&format!("rerun+http://127.0.0.1:{}/proxy", spawned.port))?);
        }
        if let Some(url) = &settings.connect {
            sinks.push(grpc_sink(url)?);
        }
        anyhow::ensure!(
            !sinks.is_empty(),
            "no Rerun sink: give a file to save, spawn = true, or a viewer to connect to"
        );
        let batching = ChunkBatcherConfig { max_bytes_in_flight: MAX_BYTES_IN_FLIGHT, ..ChunkBatcherConfig::DEFAULT };
        let stream = RecordingStreamBuilder::new("multicon")
            .recording_name(system_name)
            .batcher_config(batching)
            .set_sinks(sinks)
            .context("cannot create the Rerun recording")?;
        Ok(RerunRecorder { settings: settings.clone(), stream: Some(stream), segments, running: None })
    }

    /// Samples dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.running.as_ref().map_or(0, |r| r.producer.dropped())
    }

    /// End the recorder thread after it has logged what is queued, and flush.
    fn stop(&mut self) {
        if let Some(running) = &mut self.running {
            running.hand_over();
        }
        if let Some(Running { producer, thread, .. }) = self.running.take() {
            drop(producer);
            if thread.join().is_err() {
                tracing::error!("rerun: the recorder thread panicked; the recording may be incomplete");
            }
        }
    }
}

/// Make the calling thread background work at [`RECORDER_NICE`]; if the OS refuses, say so and
/// go on.
fn background(what: &str) {
    if let Err(e) = crate::ffi::realtime::make_background(RECORDER_NICE) {
        tracing::warn!("rerun: {what} keeps its priority: {e}");
    }
}

fn grpc_sink(url: &str) -> anyhow::Result<Box<dyn LogSink>> {
    use re_sdk::external::re_uri::RedapUri;
    match url.parse::<RedapUri>() {
        Ok(RedapUri::Proxy(uri)) => Ok(Box::new(GrpcSink::new(uri))),
        Ok(_) => anyhow::bail!("{url} is not a viewer's proxy URL (rerun+http://HOST:PORT/proxy)"),
        Err(e) => anyhow::bail!("{url}: {e}"),
    }
}

impl Observer for RerunRecorder {
    fn on_start(&mut self, info: &RunInfo, pool: &Pool) {
        let Some(rec) = self.stream.take() else {
            return;
        };
        let layout = paths::Layout::new(info, pool);
        let values = layout.loops.iter().map(|l| l.value_len).max().unwrap_or(0);
        let tasks = layout.loops.iter().map(|l| l.tasks.len()).max().unwrap_or(0);
        let when_full = self.settings.when_full_for(info.simulated);
        let ticks = batch_ticks(info, self.settings.queue);
        let batches = (self.settings.queue.max(1) / ticks).max(1);
        let buffers = (0..batches).map(|_| Batch::with_capacity(ticks, values, tasks)).collect();
        let (producer, consumer) = handoff::channel(buffers, when_full);
        let copied = layout.loops.iter().map(|l| Copied::of(l, pool)).collect();
        // The run's description (config, entities, blueprint) is logged by the recorder thread
        // too: building it takes tens of ms in a debug build, which the first tick must not wait.
        let worker = worker::Worker::new(rec, layout, self.settings.clone(), info.clone(), self.segments.clone());
        let thread = std::thread::Builder::new()
            .name("rerun-recorder".into())
            .spawn(move || {
                // Started by the control thread, it would have its priority.
                background("the recorder thread");
                worker.run(consumer)
            })
            .expect("cannot start the recorder thread");
        self.running = Some(Running { producer, filling: None, copied, thread });
    }

    fn on_tick(&mut self, event: &TickEvent<'_>, pool: &Pool) {
        let Some(running) = &mut self.running else {
            return;
        };
        if running.filling.is_none() {
            // None free: this tick is dropped (and counted); the next tries again.
            running.filling = running.producer.take();
        }
        let Some(batch) = &mut running.filling else { return };
        if batch.fill_next(event, pool, &running.copied[event.loop_index]) {
            running.hand_over();
            // The next batch now, if one is free, so its first sample comes over from the
            // recorder thread's CPU before the next tick writes it (see `Batch::fill_next`).
            running.filling = running.producer.take_free();
            if let Some(next) = &running.filling {
                next.prefetch_first();
            }
        }
    }

    fn on_finish(&mut self, _report: &RunReport) {
        self.stop();
    }

    /// Each task's step time is logged (`/<loop>/timing/step/<instance>`), on ticks
    /// `task_timing` apart.
    fn task_timing(&self) -> Option<std::time::Duration> {
        Some(self.settings.task_timing)
    }
}

impl Drop for RerunRecorder {
    fn drop(&mut self) {
        self.stop();
    }
}
