//! The recorder thread: turns samples into Rerun data, off the control path.
//!
//! Timelines: `time` (the tick's nominal time: simulated or process seconds), `tick` (the
//! loop's tick number) and, in real-time runs, `wall_time` (when the tick ended). Rerun's own
//! `log_time`/`log_tick` are off: they would say when this thread logged, not when it happened.
//!
//! Per-tick scalars (signals, step times) gather in [`ScalarColumn`]s, sent every
//! [`FLUSH_ROWS`] rows or [`FLUSH_AFTER`] of wall time, whichever comes first, so a viewer
//! watching a live run is at most that far behind. Transfer functions and the drop count are
//! rare and logged as they come.

use super::blueprint;
use super::columns::{RowTime, ScalarColumn};
use super::frequency::{TfAnalysis, analyse};
use super::metadata::{self, numbers};
use super::paths::{self, Layout, LoopLayout, TfSeries};
use super::plot::{self, Drawing};
use super::sample::{Batch, Sample};
use super::segments::Segments;
use crate::handoff::Consumer;
use crate::observe::RunInfo;
use crate::settings::rerun::RerunSettings;
use re_sdk::{RecordingStream, RecordingStreamResult};
use re_sdk_types::AnyValues;
use re_sdk_types::archetypes::{LineStrips2D, Points2D, Scalars};
use re_sdk_types::components::{Color, Radius};
use std::sync::mpsc::TryRecvError;
use std::time::{Duration, Instant};

/// Rows a column gathers before it is sent.
pub const FLUSH_ROWS: usize = 1024;
/// Longest a gathered row waits before it is sent.
pub const FLUSH_AFTER: Duration = Duration::from_millis(100);
/// How long the thread sleeps when the queue is empty. The queue must hold this long's ticks
/// of the fastest loop (4096 by default: 1 kHz for 4 s).
pub const POLL: Duration = Duration::from_millis(2);

/// A transfer function's last logged value and when it was logged.
#[derive(Default)]
struct TfState {
    logged: Option<Vec<f64>>,
    at: f64,
}

/// A loop's per-tick columns: one per series, then its timing.
struct LoopColumns {
    series: Vec<ScalarColumn>,
    exec: ScalarColumn,
    jitter: ScalarColumn,
    steps: Vec<ScalarColumn>,
}

impl LoopColumns {
    fn new(l: &LoopLayout) -> LoopColumns {
        LoopColumns {
            series: l.series.iter().map(|s| ScalarColumn::new(s.path.as_str().into(), s.range.len())).collect(),
            exec: ScalarColumn::new(l.timing("exec").into(), 1),
            jitter: ScalarColumn::new(l.timing("jitter").into(), 1),
            steps: l.tasks.iter().map(|t| ScalarColumn::new(l.step_time(t).into(), 1)).collect(),
        }
    }

    fn all(&mut self) -> impl Iterator<Item = &mut ScalarColumn> {
        self.series.iter_mut().chain([&mut self.exec, &mut self.jitter]).chain(self.steps.iter_mut())
    }
}

pub struct Worker {
    rec: RecordingStream,
    layout: Layout,
    columns: Vec<LoopColumns>,
    /// Rows gathered in the columns and not yet sent, and when they last were.
    unsent: usize,
    sent_at: Instant,
    settings: RerunSettings,
    /// The run, described in the recording before its first tick.
    info: RunInfo,
    tf_state: Vec<Vec<TfState>>,
    /// Per loop, per series logged on change: the value last logged.
    held: Vec<Vec<Option<Vec<f64>>>>,
    /// Per loop: its last sample's timelines and values, for what is logged at the end.
    last: Vec<Option<(RowTime, Vec<f64>)>>,
    dropped_logged: u64,
    errors: u64,
    /// The file's segments, finished when the run ends.
    segments: Option<Segments>,
}

impl Worker {
    pub fn new(
        rec: RecordingStream,
        layout: Layout,
        settings: RerunSettings,
        info: RunInfo,
        segments: Option<Segments>,
    ) -> Worker {
        rec.set_log_time_enabled(false);
        rec.set_log_tick_enabled(false);
        let tf_state =
            layout.loops.iter().map(|l| l.transfer_functions.iter().map(|_| TfState::default()).collect()).collect();
        let held = layout.loops.iter().map(|l| vec![None; l.series.len()]).collect();
        let last = layout.loops.iter().map(|_| None).collect();
        let columns = layout.loops.iter().map(LoopColumns::new).collect();
        Worker {
            rec,
            layout,
            columns,
            unsent: 0,
            sent_at: Instant::now(),
            settings,
            info,
            tf_state,
            held,
            last,
            dropped_logged: 0,
            errors: 0,
            segments,
        }
    }

    /// Log samples until the control path hangs up, then the final transfer functions and the
    /// drop count, and flush.
    ///
    /// The queue is polled, not waited on: a thread blocked in `recv` must be woken by every
    /// send, a system call on the control thread for each tick (1-2 µs, most of what recording
    /// used to cost a tick). Polled, a send is a few atomic operations; the samples that came
    /// during a [`POLL`] are logged together.
    pub fn run(mut self, consumer: Consumer<Batch>) {
        // The run's description is the preamble every segment of the file begins with: it
        // reaches the file before anything else is logged.
        let described = metadata::log_run(&self.rec, &self.info)
            .and_then(|()| metadata::log_entities(&self.rec, &self.layout))
            .and_then(|()| blueprint::send(&self.rec, &self.layout.loops));
        if let Err(e) = described {
            tracing::error!("rerun: cannot log the run's description: {e}");
        }
        if let Err(e) = self.rec.flush_blocking() {
            tracing::error!("rerun: cannot write the run's description: {e}");
        }
        if let Some(segments) = &self.segments {
            segments.end_preamble();
        }
        self.set_time(0.0, 0, None);
        self.note(self.rec.log(paths::DROPPED, &Scalars::single(0.0)));
        loop {
            match consumer.filled.try_recv() {
                Ok(mut batch) => {
                    for sample in batch.samples() {
                        self.log_sample(sample, consumer.dropped());
                    }
                    batch.clear();
                    consumer.recycle(batch);
                    if self.unsent >= FLUSH_ROWS || self.sent_at.elapsed() >= FLUSH_AFTER {
                        self.send_columns();
                    }
                }
                Err(TryRecvError::Empty) => {
                    if self.unsent > 0 && self.sent_at.elapsed() >= FLUSH_AFTER {
                        self.send_columns();
                    }
                    std::thread::sleep(POLL);
                }
                Err(TryRecvError::Disconnected) => break,
            }
        }
        self.finish(consumer.dropped());
    }

    fn set_time(&self, time: f64, tick: u64, wall_ns: Option<u128>) {
        self.rec.set_duration_secs("time", time);
        self.rec.set_time_sequence("tick", tick as i64);
        if let Some(ns) = wall_ns {
            self.rec.set_timestamp_nanos_since_epoch("wall_time", ns as i64);
        }
    }

    fn note(&mut self, result: RecordingStreamResult<()>) {
        count_error(&mut self.errors, result);
    }

    /// Send every column's gathered rows.
    fn send_columns(&mut self) {
        for column in self.columns.iter_mut().flat_map(LoopColumns::all) {
            count_error(&mut self.errors, column.send(&self.rec));
        }
        self.unsent = 0;
        self.sent_at = Instant::now();
    }

    fn log_sample(&mut self, s: &Sample, dropped: u64) {
        let wall_ns = (!self.info.simulated).then_some(s.wall_ns);
        let at = RowTime { time: s.time, tick: s.tick, wall_ns };
        let l = &self.layout.loops[s.loop_index];
        let columns = &mut self.columns[s.loop_index];
        for ((series, column), held) in l.series.iter().zip(&mut columns.series).zip(&mut self.held[s.loop_index]) {
            let values = &s.values[series.range.clone()];
            if series.on_change {
                if held.as_deref() == Some(values) {
                    continue;
                }
                *held = Some(values.to_vec());
            }
            column.push(at, values);
        }
        columns.exec.push(at, &[s.exec_ns as f64 / 1e3]);
        columns.jitter.push(at, &[s.lateness_ns as f64 / 1e3]);
        // Empty on the ticks that did not time their tasks (RerunSettings::task_timing).
        for (column, ns) in columns.steps.iter_mut().zip(&s.task_exec_ns) {
            column.push(at, &[*ns as f64 / 1e3]);
        }
        self.unsent += 1;
        // What follows is logged with the time context, as it comes.
        self.set_time(s.time, s.tick, wall_ns);
        if dropped != self.dropped_logged {
            let result = self.rec.log(paths::DROPPED, &Scalars::single(dropped as f64));
            self.note(result);
            self.dropped_logged = dropped;
        }
        self.log_changed_transfer_functions(s.loop_index, s.time, &s.values, false);
        match &mut self.last[s.loop_index] {
            Some((last_at, values)) => {
                *last_at = at;
                values.clear();
                values.extend_from_slice(&s.values);
            }
            slot => *slot = Some((at, s.values.clone())),
        }
    }

    /// Log each transfer function whose value differs from the one last logged, at most
    /// `tf_rate` times per second of run time; `force` ignores the rate (the run's last value).
    fn log_changed_transfer_functions(&mut self, li: usize, time: f64, values: &[f64], force: bool) {
        let Worker { rec, layout, settings, tf_state, errors, .. } = self;
        let l = &layout.loops[li];
        let min_interval = 1.0 / settings.tf_rate;
        for (tf, state) in l.transfer_functions.iter().zip(&mut tf_state[li]) {
            let value = &values[tf.range.clone()];
            if state.logged.as_deref() == Some(value) {
                continue;
            }
            if state.logged.is_some() && !force && time - state.at < min_interval {
                continue;
            }
            match analyse(value, tf.num_len, tf.den_len, l.period_s, settings.bode_points, settings.bode_decades) {
                Ok(a) => count_error(errors, log_transfer_function(rec, tf, &a)),
                Err(e) => tracing::warn!("rerun: {} at t = {time} s: not a usable transfer function: {e}", tf.path),
            }
            state.logged = Some(value.to_vec());
            state.at = time;
        }
    }

    fn finish(&mut self, dropped: u64) {
        for li in 0..self.layout.loops.len() {
            if let Some((at, values)) = self.last[li].take() {
                self.set_time(at.time, at.tick, at.wall_ns);
                self.log_changed_transfer_functions(li, at.time, &values, true);
                // Values logged on change once more, so their steps reach the end of the run.
                for (column, held) in self.columns[li].series.iter_mut().zip(&self.held[li]) {
                    if let Some(v) = held {
                        column.push(at, v);
                    }
                }
            }
        }
        self.send_columns();
        let result = self.rec.log(paths::DROPPED, &Scalars::single(dropped as f64));
        self.note(result);
        if dropped > 0 {
            tracing::warn!(
                "rerun: {dropped} tick sample(s) dropped: the recorder could not keep up (see {})",
                paths::DROPPED
            );
        }
        if let Err(e) = self.rec.flush_blocking() {
            tracing::error!("rerun: flushing the recording failed: {e}");
        }
        match self.segments.as_ref().map(Segments::finish) {
            Some(Ok(files)) if files.len() > 1 => tracing::info!(
                "rerun: the recording is {} segments, {} to {}: open them together (rerun {} {})",
                files.len(),
                files[0].display(),
                files[files.len() - 1].display(),
                files[0].display(),
                super::segments::later_segments(&files[0]).display()
            ),
            Some(Err(e)) => tracing::error!("rerun: finishing the recording failed: {e}"),
            _ => {}
        }
        if self.errors > 0 {
            tracing::error!("rerun: {} log call(s) failed", self.errors);
        }
    }
}

/// Count a failed log call; the first failure is reported, the total at the end.
fn count_error(errors: &mut u64, result: RecordingStreamResult<()>) {
    if let Err(e) = result {
        if *errors == 0 {
            tracing::error!("rerun: logging failed: {e}");
        }
        *errors += 1;
    }
}

const CURVE: [u8; 3] = [80, 160, 255];
const GRID: [u8; 3] = [110, 110, 110];
const POLE: [u8; 3] = [255, 90, 80];
const ZERO: [u8; 3] = [90, 220, 120];
const LABEL: [u8; 3] = [70, 70, 70];

fn color([r, g, b]: [u8; 3]) -> Color {
    Color::from_rgb(r, g, b)
}

/// One transfer function's coefficients, frequency response and pole-zero map: exact values
/// (f64, for tools) and drawings (for the viewer).
fn log_transfer_function(rec: &RecordingStream, tf: &TfSeries, a: &TfAnalysis) -> RecordingStreamResult<()> {
    let path = tf.path.as_str();
    rec.log(
        path,
        &AnyValues::default()
            .with_component_from_data("num", numbers(a.num.iter().copied()))
            .with_component_from_data("den", numbers(a.den.iter().copied()))
            .with_component_from_data("sample_time", numbers([a.ts])),
    )?;
    rec.log(
        format!("{path}/bode"),
        &AnyValues::default()
            .with_component_from_data("frequency_rad_s", numbers(a.response.iter().map(|p| p.omega)))
            .with_component_from_data("magnitude_db", numbers(a.response.iter().map(|p| p.mag_db)))
            .with_component_from_data("phase_deg", numbers(a.response.iter().map(|p| p.phase_deg))),
    )?;
    log_drawing(rec, &format!("{path}/bode/magnitude"), &plot::magnitude(&a.response))?;
    log_drawing(rec, &format!("{path}/bode/phase"), &plot::phase(&a.response))?;

    rec.log(
        format!("{path}/pole_zero"),
        &AnyValues::default()
            .with_component_from_data("poles_re", numbers(a.poles.iter().map(|z| z.re)))
            .with_component_from_data("poles_im", numbers(a.poles.iter().map(|z| z.im)))
            .with_component_from_data("zeros_re", numbers(a.zeros.iter().map(|z| z.re)))
            .with_component_from_data("zeros_im", numbers(a.zeros.iter().map(|z| z.im))),
    )?;
    let pz = plot::pole_zero(&a.poles, &a.zeros);
    log_drawing(rec, &format!("{path}/pole_zero/frame"), &pz.frame)?;
    // Poles as crosses and zeros as rings, the usual marks, sized to the plot's reach.
    let size = pz.frame.grid[1][1][0] * 0.035;
    let crosses: Vec<Vec<[f32; 2]>> = pz
        .poles
        .iter()
        .flat_map(|&[x, y]| {
            [vec![[x - size, y - size], [x + size, y + size]], vec![[x - size, y + size], [x + size, y - size]]]
        })
        .collect();
    let rings: Vec<Vec<[f32; 2]>> = pz
        .zeros
        .iter()
        .map(|&[x, y]| {
            (0..=24)
                .map(|i| {
                    let t = i as f32 / 24.0 * std::f32::consts::TAU;
                    [x + size * t.cos(), y + size * t.sin()]
                })
                .collect()
        })
        .collect();
    rec.log(
        format!("{path}/pole_zero/poles"),
        &LineStrips2D::new(crosses).with_colors([color(POLE)]).with_radii([Radius::new_ui_points(1.5)]),
    )?;
    rec.log(
        format!("{path}/pole_zero/zeros"),
        &LineStrips2D::new(rings).with_colors([color(ZERO)]).with_radii([Radius::new_ui_points(1.5)]),
    )?;
    Ok(())
}

fn log_drawing(rec: &RecordingStream, path: &str, d: &Drawing) -> RecordingStreamResult<()> {
    rec.log(
        path,
        &LineStrips2D::new(d.curves.clone()).with_colors([color(CURVE)]).with_radii([Radius::new_ui_points(1.5)]),
    )?;
    rec.log(
        format!("{path}/grid"),
        &LineStrips2D::new(d.grid.clone()).with_colors([color(GRID)]).with_radii([Radius::new_ui_points(0.5)]),
    )?;
    rec.log(
        format!("{path}/labels"),
        &Points2D::new(d.labels.iter().map(|(at, _)| *at))
            .with_labels(d.labels.iter().map(|(_, l)| l.as_str()))
            .with_radii([Radius::new_ui_points(0.0)])
            .with_colors([color(LABEL)])
            .with_show_labels(true),
    )?;
    Ok(())
}
