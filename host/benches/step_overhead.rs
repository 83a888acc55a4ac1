//! The host's overhead per instance step: the same `tf` code (a second-order filter) stepped
//! (1) directly through its Rust trait (the SDK's harness, which builds the step's context in
//! place and calls `Act::step`), (2) through the C ABI from the loaded shared library, and (3)
//! as one of ten instances of a loop run by the engine (pool reads, output copies, NaN checks,
//! the tick's two stamps), (4) the same with each task timed, as when an observer asks
//! for step times (a stamp per task). Compare them side by side: the ratios are what
//! matters on a shared machine; (3)/10 - (2) is what the engine adds to a step.
//!
//! `cargo bench -p multicon --bench step_overhead`; its last line is the figure that matters,
//! measured in rounds, each engine arm bracketed by the ABI arm it is compared with: what the
//! engine adds to a step, as a multiple of the ABI call, over one instance stepped ten times and
//! over ten instances stepped in turn (what the engine itself adds: see [`engine_over_abi`]).

use criterion::{Criterion, criterion_group};
use multicon::diag::Source;
use multicon::engine::Engine;
use multicon::ffi::plugin::{Instance, PluginRegistry, Tick, default_search_path};
use multicon::observe::{Observer, TickEvent};
use multicon::pool::Pool;
use multicon::wiring::{BuildOptions, build};
use multicon_act_tf::Tf;
use multicon_sdk::harness::Harness;
use multicon_sdk::{Mode, Params, Shape};
use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

const NUM: [f64; 3] = [0.0, 0.2, 0.1];
const DEN: [f64; 3] = [1.0, -1.2, 0.35];
const CHAIN: usize = 10;

fn direct(c: &mut Criterion) {
    let params = Params::defaults(&<Tf as multicon_sdk::Act>::INFO).with("num", Shape::vector(3), &NUM).with(
        "den",
        Shape::vector(3),
        &DEN,
    );
    let mut h: Harness<Tf> = Harness::new(&params, 1.0).unwrap();
    h.set_input(0, &[1.0]);
    c.bench_function("tf step, direct Rust call (harness)", |b| {
        b.iter(|| {
            h.step().unwrap();
            black_box(h.output(0)[0])
        })
    });
}

/// A `tf` instance through the C ABI, with its output buffers.
fn abi_instance() -> (Instance, Vec<Vec<f64>>) {
    let mut registry = PluginRegistry::new(default_search_path());
    let lib = registry.get("tf", Path::new(".")).expect("libmulticon_act_tf.so next to the bench");
    let params = vec![
        (Shape::vector(3), NUM.to_vec()),
        (Shape::vector(3), DEN.to_vec()),
        (Shape::scalar(), vec![0.0]),
        (Shape::scalar(), vec![0.0]),
        (Shape::scalar(), vec![0.0]),
    ];
    let instance = Instance::create(Arc::clone(&lib), "bench", &params, 1.0).unwrap();
    (instance, vec![vec![0.0], vec![0.0; 7]])
}

fn through_abi(c: &mut Criterion) {
    let (mut instance, mut outputs) = abi_instance();
    let input = [1.0];
    let mut tick = Tick { time: 0.0, period: 1.0, tick: 0, mode: Mode::Auto };
    c.bench_function("tf step, through the C ABI", |b| {
        b.iter(|| {
            instance.step(tick, |_| &input[..], &mut outputs).unwrap();
            tick.tick += 1;
            black_box(outputs[0][0])
        })
    });
}

/// An observer that wants every task timed on every tick, and does nothing else.
struct TimesTasks;

impl Observer for TimesTasks {
    fn on_tick(&mut self, event: &TickEvent<'_>, _pool: &Pool) {
        black_box(event.task_exec_ns);
    }
    fn task_timing(&self) -> Option<Duration> {
        Some(Duration::ZERO)
    }
}

fn chain() -> Engine {
    let mut config = String::from("[variables]\nu0 = 1.0\n");
    for i in 0..CHAIN {
        let input = if i == 0 { "u0".to_string() } else { format!("y{}", i - 1) };
        config += &format!(
            "[[instance]]\nname = \"f{i}\"\nplugin = \"tf\"\nparams = {{ num = {NUM:?}, den = {DEN:?} }}\n\
             alias = {{ u = \"{input}\", y = \"y{i}\" }}\n"
        );
    }
    let tasks: Vec<String> = (0..CHAIN).map(|i| format!("\"f{i}\"")).collect();
    config += &format!("[[loop]]\nname = \"l\"\nperiod = \"1ms\"\ntasks = [{}]\n", tasks.join(", "));
    let system = build(Source::new("bench.toml", config), Path::new("."), &BuildOptions::default()).unwrap();
    Engine::new(system, None).unwrap()
}

fn in_engine(c: &mut Criterion) {
    let mut engine = chain();
    c.bench_function("loop tick of 10 tf instances, engine (divide by 10)", |b| {
        b.iter(|| black_box(engine.step_next()))
    });
    let mut timed = chain();
    timed.add_observer(Box::new(TimesTasks));
    c.bench_function("loop tick of 10 tf instances, engine, each task timed (divide by 10)", |b| {
        b.iter(|| black_box(timed.step_next()))
    });
}

/// The figures the bench is for, measured side by side: rounds of 20 000 ticks of the chain
/// (10 steps in the engine), each bracketed by as many steps through the ABI, before and after
/// it: of one instance stepped ten times, and of ten instances stepped one after the other.
/// Per round, what the engine adds to a step over the ABI steps around it, as a multiple of
/// their time; the median and quartiles over the rounds. Ten instances have ten states, ten
/// sets of buffers and ten plugin handles: stepped in turn they cost more than one stepped ten
/// times (its state stays in the nearest cache), and that is not the engine's cost; the second
/// figure is what the engine itself adds. Bracketing each arm by the one it is compared with
/// cancels most of what a shared machine's load does to them: rounds that only took turns left
/// three runs of one build at medians 0.47, 0.54 and 0.51.
fn engine_over_abi() {
    const ROUNDS: usize = 30;
    const N: u32 = 20_000;
    let mut engine = chain();
    let (mut instance, mut outputs) = abi_instance();
    let mut ten: Vec<(Instance, Vec<Vec<f64>>)> = (0..CHAIN).map(|_| abi_instance()).collect();
    let input = [1.0];
    let mut tick = Tick { time: 0.0, period: 1.0, tick: 0, mode: Mode::Auto };
    let mut arm = |which: usize| -> f64 {
        let start = std::time::Instant::now();
        match which {
            0 => {
                for _ in 0..N {
                    black_box(engine.step_next());
                }
            }
            1 => {
                for _ in 0..N * CHAIN as u32 {
                    instance.step(tick, |_| &input[..], &mut outputs).unwrap();
                    tick.tick += 1;
                    black_box(outputs[0][0]);
                }
            }
            _ => {
                for _ in 0..N {
                    for (instance, outputs) in ten.iter_mut() {
                        instance.step(tick, |_| &input[..], outputs).unwrap();
                        black_box(outputs[0][0]);
                    }
                    tick.tick += 1;
                }
            }
        }
        start.elapsed().as_secs_f64() / f64::from(N) / CHAIN as f64
    };
    let (mut added, mut ratios, mut added_ten, mut ratios_ten) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..ROUNDS {
        let [one_before, engine, one_after, ten_before, engine_ten, ten_after] = [1, 0, 1, 2, 0, 2].map(&mut arm);
        let (one, ten) = ((one_before + one_after) / 2.0, (ten_before + ten_after) / 2.0);
        added.push((engine - one) * 1e9);
        ratios.push((engine - one) / one);
        added_ten.push((engine_ten - ten) * 1e9);
        ratios_ten.push((engine_ten - ten) / ten);
    }
    let quartiles = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        [v[v.len() / 4], v[v.len() / 2], v[3 * v.len() / 4]]
    };
    let ([_, added, _], [r1, ratio, r3]) = (quartiles(&mut added), quartiles(&mut ratios));
    let ([_, added_ten, _], [t1, ratio_ten, t3]) = (quartiles(&mut added_ten), quartiles(&mut ratios_ten));
    println!(
        "engine over the ABI, {ROUNDS} rounds (median, quartiles): over one instance stepped ten times, the engine \
         adds {added:.1} ns to a step, {ratio:.2} times the ABI call ({r1:.2}-{r3:.2}); over ten instances stepped \
         in turn, {added_ten:.1} ns, {ratio_ten:.2} times the ABI call ({t1:.2}-{t3:.2})"
    );
}

criterion_group!(benches, direct, through_abi, in_engine);

fn main() {
    benches();
    engine_over_abi();
    Criterion::default().configure_from_args().final_summary();
}
