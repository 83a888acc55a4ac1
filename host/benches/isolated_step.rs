//! What isolation costs per step: the same `tf` instance (second order, two samples of delay,
//! seeded output noise) stepped (1) in process through the C ABI, (2) in a worker process with
//! no checkpoint in the step (the round trip over the pipes: the request, the plugin's step, the
//! answer), (3) the same with a checkpoint every step (the state saved in the worker and carried
//! back on the step's answer). Side by side in one run: (2) - (1) is the round trip, (3) - (2)
//! what checkpointing every step adds.
//!
//! `cargo bench -p multicon --bench isolated_step`; prefixed with `taskset -c 0`, the bench and
//! its workers share one CPU (the cheaper wake-ups `crate::isolate`'s doc reports).

use criterion::{Criterion, criterion_group, criterion_main};
use multicon::act::{Act, Inputs, Outputs};
use multicon::ffi::plugin::{Instance, PluginLibrary, PluginRegistry, Tick, default_search_path};
use multicon::isolate::{IsolatedInstance, Isolation};
use multicon_sdk::{Mode, Shape};
use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

fn params() -> Vec<(Shape, Vec<f64>)> {
    vec![
        (Shape::vector(3), vec![0.0, 0.2, 0.1]),
        (Shape::vector(3), vec![1.0, -1.2, 0.35]),
        (Shape::scalar(), vec![2.0]),
        (Shape::scalar(), vec![0.1]),
        (Shape::scalar(), vec![42.0]),
    ]
}

fn isolated(lib: &Arc<PluginLibrary>, checkpoint: u64) -> IsolatedInstance {
    let mut isolation = Isolation::new(Duration::from_secs(1), checkpoint);
    isolation.worker_exe = Some(env!("CARGO_BIN_EXE_multicon").into());
    IsolatedInstance::create(lib.clone(), "bench", &params(), 1.0, &isolation).unwrap()
}

/// Step `act` once per iteration, the tick and the input moving on.
fn bench_steps(c: &mut Criterion, name: &str, act: &mut dyn Act) {
    let mut outputs = Outputs::for_shapes(act.output_shapes());
    let mut tick = Tick { time: 0.0, period: 1.0, tick: 0, mode: Mode::Auto };
    c.bench_function(name, |b| {
        b.iter(|| {
            let u = [(tick.tick % 100) as f64];
            act.step(&tick, &Inputs::Slices(&[&u[..]]), &mut outputs).unwrap();
            tick.tick += 1;
            black_box(outputs.get(0)[0])
        })
    });
}

fn steps(c: &mut Criterion) {
    let lib = PluginRegistry::new(default_search_path())
        .get("tf", Path::new("."))
        .expect("libmulticon_act_tf.so next to the bench");
    let mut local = Instance::create(lib.clone(), "bench", &params(), 1.0).unwrap();
    bench_steps(c, "tf step, in process (C ABI)", &mut local);
    bench_steps(c, "tf step, isolated, no checkpoint", &mut isolated(&lib, 0));
    bench_steps(c, "tf step, isolated, checkpoint every step", &mut isolated(&lib, 1));
}

criterion_group!(benches, steps);
criterion_main!(benches);
