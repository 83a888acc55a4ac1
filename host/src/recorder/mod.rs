//! Streaming a run to Rerun: signals, parameter trajectories, timing, and each transfer
//! function's frequency response and pole-zero map, to an .rrd file, a viewer it starts, or a
//! running viewer.
//!
//! The control path only copies the loop's variables into a preallocated [`sample::Sample`]
//! and hands it over ([`crate::handoff`]); a recorder thread ([`worker`]) makes the Rerun calls. When
//! the queue is full a real-time run drops the sample and counts it (`/run/recorder/dropped`);
//! a simulated run waits, so its recording has every tick (see [`settings::WhenFull`]).
//!
//! Entity paths: [`paths`]. Timelines: [`worker`]. Default layout: [`blueprint`].

pub mod blueprint;
pub mod columns;
pub mod frequency;
pub mod metadata;
pub mod paths;
pub mod plot;
pub mod sample;
pub mod settings;
pub mod worker;

use crate::engine::RunReport;
use crate::handoff;
use crate::observe::{Observer, RunInfo, TickEvent};
use crate::pool::{Pool, VarId};
use anyhow::Context;
use rerun::sink::{FileSink, GrpcSink, LogSink};
use rerun::{RecordingStream, RecordingStreamBuilder};
use sample::Sample;
use settings::RerunSettings;
use std::thread::JoinHandle;

pub use settings::WhenFull;

/// The Rerun recorder, an [`Observer`]: [`RerunRecorder::open`] it, add it to the engine.
pub struct RerunRecorder {
    settings: RerunSettings,
    /// Until the run starts; then the recorder thread owns it.
    stream: Option<RecordingStream>,
    running: Option<Running>,
}

struct Running {
    producer: handoff::Producer<Sample>,
    /// Per loop, the variables a sample copies.
    copied: Vec<Vec<VarId>>,
    thread: JoinHandle<()>,
}

impl RerunRecorder {
    /// Open the sinks the settings name (writing the file, starting or reaching the viewer), so
    /// a bad path or a missing viewer is an error before anything runs.
    pub fn open(settings: &RerunSettings, system_name: &str) -> anyhow::Result<RerunRecorder> {
        let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();
        if let Some(path) = &settings.save {
            let sink = FileSink::new(path).with_context(|| format!("cannot write the recording {}", path.display()))?;
            sinks.push(Box::new(sink));
        }
        if settings.spawn {
            // A viewer of its own (on a free port if 9876 is taken), not whatever listens there.
            let spawned = rerun::spawn(&rerun::SpawnOptions { new: true, ..Default::default() })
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
        let stream = RecordingStreamBuilder::new("multicon")
            .recording_name(system_name)
            .set_sinks(sinks)
            .context("cannot create the Rerun recording")?;
        Ok(RerunRecorder { settings: settings.clone(), stream: Some(stream), running: None })
    }

    /// Samples dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.running.as_ref().map_or(0, |r| r.producer.dropped())
    }

    /// End the recorder thread after it has logged what is queued, and flush.
    fn stop(&mut self) {
        if let Some(Running { producer, thread, .. }) = self.running.take() {
            drop(producer);
            if thread.join().is_err() {
                tracing::error!("rerun: the recorder thread panicked; the recording may be incomplete");
            }
        }
    }
}

fn grpc_sink(url: &str) -> anyhow::Result<Box<dyn LogSink>> {
    use rerun::external::re_uri::RedapUri;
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
        let result = metadata::log_run(&rec, info)
            .and_then(|()| metadata::log_entities(&rec, &layout))
            .and_then(|()| blueprint::send(&rec, &layout.loops));
        if let Err(e) = result {
            tracing::error!("rerun: cannot log the run's description: {e}");
        }
        let values = layout.loops.iter().map(|l| l.value_len).max().unwrap_or(0);
        let tasks = layout.loops.iter().map(|l| l.tasks.len()).max().unwrap_or(0);
        let when_full = self.settings.when_full_for(info.simulated);
        let buffers = (0..self.settings.queue.max(1)).map(|_| Sample::with_capacity(values, tasks)).collect();
        let (producer, consumer) = handoff::channel(buffers, when_full);
        let copied = layout.loops.iter().map(|l| l.copied.clone()).collect();
        let worker = worker::Worker::new(rec, layout, self.settings.clone(), info.simulated);
        let thread = std::thread::Builder::new()
            .name("rerun-recorder".into())
            .spawn(move || worker.run(consumer))
            .expect("cannot start the recorder thread");
        self.running = Some(Running { producer, copied, thread });
    }

    fn on_tick(&mut self, event: &TickEvent<'_>, pool: &Pool) {
        let Some(running) = &self.running else {
            return;
        };
        let copied = &running.copied[event.loop_index];
        running.producer.push(|s| {
            s.loop_index = event.loop_index;
            s.time = event.time;
            s.tick = event.tick;
            s.wall_ns = event.wall_ns;
            s.exec_ns = event.exec_ns;
            s.lateness_ns = event.lateness_ns;
            s.task_exec_ns.clear();
            s.task_exec_ns.extend_from_slice(event.task_exec_ns);
            s.values.clear();
            for &var in copied {
                s.values.extend_from_slice(pool.data(var));
            }
        });
    }

    fn on_finish(&mut self, _report: &RunReport) {
        self.stop();
    }
}

impl Drop for RerunRecorder {
    fn drop(&mut self) {
        self.stop();
    }
}
