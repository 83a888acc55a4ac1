//! What streaming to Rerun costs a control step: a 1 kHz simulated loop whose 50 scalar
//! signals (a `signal` source and 49 chained first-order `tf` filters) are logged, timed per
//! tick (1) without a recorder, (2) with an observer that only copies the tick's values into a
//! preallocated sample, as the recorder does, and hands nothing over (the baseline: the cost of
//! copying the values), (3) with a recorder that drops samples when its queue is full (the
//! real-time policy: the control path copies into the queue and hands the buffer over), and
//! (4) with one that waits for room (the simulated-time policy: a tick then costs what the
//! recorder thread needs). Besides the 50 signals, each tick logs the loop's timing (tick,
//! lateness, and on a tick every 100 ms the 50 step times), mode and overruns; the 49 constant
//! transfer-function models and the parameters once.
//!
//! (1) to (3) step a thousand ticks at a time, then pause so the recorder thread keeps up, as
//! it does at 1 kHz: every tick of (3) is copied and handed over, none dropped (a dropped one
//! would cost less; a drop count is printed after (3) if there was any).
//!
//! `cargo bench -p multicon --bench rerun_logging`; ((3) - (1)) / 50 is what logging costs the
//! control path per value, ((2) - (1)) / 50 what copying it costs; (4) says how many ticks per
//! second the recorder thread can log. The last line gives the first two measured side by side,
//! in alternating rounds (the figures to compare on a shared machine).

use criterion::{Criterion, criterion_group};
use multicon::diag::Source;
use multicon::engine::Engine;
use multicon::observe::{Observer, RunInfo, TickEvent};
use multicon::pool::Pool;
use multicon::recorder::RerunRecorder;
use multicon::recorder::paths::Layout;
use multicon::recorder::sample::{Copied, Sample};
use multicon::settings::rerun::{RerunSettings, WhenFull};
use multicon::wiring::{BuildOptions, build};
use std::cell::Cell;
use std::hint::black_box;
use std::path::Path;
use std::rc::Rc;
use std::time::{Duration, Instant};

const SIGNALS: usize = 50;

fn config() -> String {
    let mut config = String::from(
        "[[instance]]\nname = \"s0\"\nplugin = \"signal\"\nparams = { prbs_amplitude = 1.0 }\nalias = { y = \"y0\" }\n",
    );
    for i in 1..SIGNALS {
        config += &format!(
            "[[instance]]\nname = \"s{i}\"\nplugin = \"tf\"\nparams = {{ num = [0.0, 0.1], den = [1.0, -0.9] }}\n\
             alias = {{ u = \"y{}\", y = \"y{i}\" }}\n",
            i - 1
        );
    }
    let tasks: Vec<String> = (0..SIGNALS).map(|i| format!("\"s{i}\"")).collect();
    config + &format!("[[loop]]\nname = \"fast\"\nperiod = \"1ms\"\ntasks = [{}]\n", tasks.join(", "))
}

fn engine() -> Engine {
    let system = build(Source::new("bench.toml", config()), Path::new("."), &BuildOptions::default()).unwrap();
    Engine::new(system, None).unwrap()
}

/// The recorder's part of a tick on the control thread without the rest: the same copy of the
/// tick's values into a preallocated sample, the same task timing, nothing handed over.
struct CopyOnly {
    copied: Vec<Copied>,
    sample: Sample,
    timing: Duration,
}

impl Observer for CopyOnly {
    fn on_start(&mut self, info: &RunInfo, pool: &Pool) {
        let layout = Layout::new(info, pool);
        let values = layout.loops.iter().map(|l| l.value_len).max().unwrap_or(0);
        let tasks = layout.loops.iter().map(|l| l.tasks.len()).max().unwrap_or(0);
        self.sample = Sample::with_capacity(values, tasks);
        self.copied = layout.loops.iter().map(|l| Copied::of(l, pool)).collect();
    }
    fn on_tick(&mut self, event: &TickEvent<'_>, pool: &Pool) {
        self.sample.fill(event, pool, &self.copied[event.loop_index]);
        black_box(&self.sample);
    }
    fn task_timing(&self) -> Option<Duration> {
        Some(self.timing)
    }
}

/// An engine with a [`CopyOnly`] observer.
fn copying() -> Engine {
    let mut engine = engine();
    let mut copy = CopyOnly {
        copied: Vec::new(),
        sample: Sample::with_capacity(0, 0),
        timing: RerunSettings::default().task_timing,
    };
    copy.on_start(engine.info(), &engine.pool);
    engine.add_observer(Box::new(copy));
    engine
}

/// An engine with a started recorder writing to `dir`.
fn recorded(dir: &Path, when_full: WhenFull) -> Engine {
    let mut engine = engine();
    let settings =
        RerunSettings { save: Some(dir.join("bench.rrd")), when_full: Some(when_full), ..RerunSettings::default() };
    let mut recorder = RerunRecorder::open(&settings, "bench").unwrap();
    // Engine::run would call this; step_next runs single ticks.
    recorder.on_start(engine.info(), &engine.pool);
    engine.add_observer(Box::new(recorder));
    engine
}

/// Ticks stepped at a time before a pause.
const CHUNK: u64 = 1000;
/// Long enough for the recorder thread to log a chunk's samples (it logs tens of thousands a
/// second), so the queue never overflows and every tick measured is copied and handed over.
const PAUSE: Duration = Duration::from_millis(60);

/// Time `iters` ticks of `engine` in chunks of [`CHUNK`], pausing between chunks (not timed),
/// as a 1 kHz loop leaves the recorder thread time between its ticks.
fn paced(engine: &mut Engine, iters: u64) -> Duration {
    let mut timed = Duration::ZERO;
    let mut left = iters;
    while left > 0 {
        let n = left.min(CHUNK);
        let started = Instant::now();
        for _ in 0..n {
            black_box(engine.step_next());
        }
        timed += started.elapsed();
        left -= n;
        std::thread::sleep(PAUSE);
    }
    timed
}

fn ticks(c: &mut Criterion) {
    // The recorder reports its drop count as a warning when it ends.
    tracing_subscriber::fmt().with_writer(std::io::stderr).without_time().init();
    let dir = tempfile::tempdir().unwrap();
    let mut group = c.benchmark_group("1 kHz loop, 50 logged signals: one tick");
    group.sample_size(20).measurement_time(Duration::from_secs(3));

    let mut plain = engine();
    group.bench_function("no recorder", |b| b.iter_custom(|iters| paced(&mut plain, iters)));

    let mut copying = copying();
    group.bench_function("copy only (the baseline)", |b| b.iter_custom(|iters| paced(&mut copying, iters)));

    let mut dropping = recorded(dir.path(), WhenFull::Drop);
    group.bench_function("Rerun, drop when full", |b| b.iter_custom(|iters| paced(&mut dropping, iters)));
    drop(group);
    drop(dropping); // joins the recorder thread; it warns with the drop count, if any
    eprintln!("(drop when full: a drop count above, if any; none means every tick timed was handed over)");

    let mut group = c.benchmark_group("1 kHz loop, 50 logged signals: one tick");
    group.sample_size(10);
    let mut waiting = recorded(dir.path(), WhenFull::Wait);
    group.bench_function("Rerun, wait for the recorder", |b| b.iter(|| black_box(waiting.step_next())));
    group.finish();
}

/// Which of its arms a [`Switched`] engine runs on its next ticks.
#[derive(Clone, Copy, PartialEq)]
enum Arm {
    Plain,
    Copy,
    Log,
}

/// One engine's observer that is, by turns, nothing, [`CopyOnly`] or the recorder: the three
/// arms of [`side_by_side`] then step the same instances over the same pool. Three engines
/// built one after the other do not run alike: two identical ones without an observer, timed
/// in alternating rounds, differed by 7-9 ns per value (the first one built slower), which was
/// as much as copying is measured to cost.
struct Switched {
    arm: Rc<Cell<Arm>>,
    copy: CopyOnly,
    recorder: RerunRecorder,
}

impl Observer for Switched {
    fn on_start(&mut self, info: &RunInfo, pool: &Pool) {
        self.copy.on_start(info, pool);
        self.recorder.on_start(info, pool);
    }
    fn on_tick(&mut self, event: &TickEvent<'_>, pool: &Pool) {
        match self.arm.get() {
            Arm::Plain => {}
            Arm::Copy => self.copy.on_tick(event, pool),
            Arm::Log => self.recorder.on_tick(event, pool),
        }
    }
    fn task_timing(&self) -> Option<Duration> {
        self.recorder.task_timing()
    }
}

/// The figures the bench is for, measured side by side: rounds that each time [`CHUNK`] ticks
/// without a recorder, copying only, and with the recorder (dropping when full), then pause so
/// the recorder thread keeps up; the medians over the rounds of what copying and logging add
/// per value. All three arms are one engine ([`Switched`]), and alternating within one run
/// cancels most of what a shared machine's load does to them.
fn side_by_side() {
    const ROUNDS: usize = 41;
    let dir = tempfile::tempdir().unwrap();
    let mut engine = engine();
    let settings = RerunSettings {
        save: Some(dir.path().join("bench.rrd")),
        when_full: Some(WhenFull::Drop),
        ..RerunSettings::default()
    };
    let arm = Rc::new(Cell::new(Arm::Plain));
    let mut switched = Switched {
        arm: Rc::clone(&arm),
        copy: CopyOnly { copied: Vec::new(), sample: Sample::with_capacity(0, 0), timing: settings.task_timing },
        recorder: RerunRecorder::open(&settings, "bench").unwrap(),
    };
    switched.on_start(engine.info(), &engine.pool);
    let runs: usize = switched.copy.copied.iter().map(Copied::runs).sum();
    engine.add_observer(Box::new(switched));
    let mut per_tick = |which: Arm| {
        arm.set(which);
        let started = Instant::now();
        for _ in 0..CHUNK {
            black_box(engine.step_next());
        }
        started.elapsed().as_secs_f64() * 1e9 / CHUNK as f64
    };
    let (mut copy, mut log, mut base) = (Vec::new(), Vec::new(), Vec::new());
    for round in 0..ROUNDS {
        // After the pause the caches hold the recorder thread's work and the CPU may have
        // slowed down: whichever arm came first was measured slower (a tick without a recorder,
        // always first, was 340 ns a tick slower than one copying the values). A chunk not
        // timed warms up, and the arms take turns at going first.
        per_tick(Arm::Plain);
        let mut times = [0.0; 3];
        for i in 0..3 {
            let which = (round + i) % 3;
            times[which] = per_tick([Arm::Plain, Arm::Copy, Arm::Log][which]);
        }
        let [p, c, l] = times;
        std::thread::sleep(PAUSE);
        base.push(p);
        copy.push((c - p) / SIGNALS as f64);
        log.push((l - p) / SIGNALS as f64);
    }
    drop(engine);
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!(
        "side by side, {ROUNDS} alternating rounds of {CHUNK} ticks of one engine (median): a tick without a \
         recorder {:.0} ns; per value, copying adds {:.1} ns and logging to Rerun {:.1} ns (a tick's copies \
         of runs of the pool: {runs})",
        median(&mut base),
        median(&mut copy),
        median(&mut log)
    );
}

criterion_group!(benches, ticks);

fn main() {
    benches();
    side_by_side();
    Criterion::default().configure_from_args().final_summary();
}
