//! Simulated samples per second of the thesis's PI + Smith predictor + CSTH loop
//! (configs/fig2_8.toml), and of the same loop with the PI fed the measurement directly and the
//! Smith predictor out of the loop, so that their ratio is the predictor's cost. One sample is
//! one tick of the engine: setpoint and thermocouple schedules, plant, (predictor,) PI, valve bias.
//! The historian is left out: it measures the disk, not the loop.
//!
//! `cargo bench -p multicon-tests --bench loops`; criterion reports ticks/s as elements/s.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use multicon::engine::Engine;
use multicon_tests::{build, workspace_root};
use std::hint::black_box;

fn fig2_8_config() -> String {
    let text = std::fs::read_to_string(workspace_root().join("configs/fig2_8.toml")).expect("configs/fig2_8.toml");
    let historian = text.find("[[historian]]").expect("fig2_8.toml records a historian");
    text[..historian].to_string()
}

/// The same loop without the predictor: the PI reads y, and the smith task leaves the loop
/// (its instance is still created, idle).
fn without_smith(config: &str) -> String {
    let edited = config
        .replace(r#"alias = { sp = "sp", y = "y_pred", u = "u_pi" }"#, r#"alias = { sp = "sp", y = "y", u = "u_pi" }"#)
        .replace(r#""plant", "smith", "pi""#, r#""plant", "pi""#);
    assert!(!edited.contains(r#""smith", "pi""#) && edited.contains(r#"y = "y", u = "u_pi""#), "fig2_8.toml changed");
    edited
}

fn engine(config: &str, dir: &std::path::Path) -> Engine {
    let system = build(config, dir).unwrap_or_else(|e| panic!("{e}"));
    Engine::new(system, None).expect("engine")
}

fn loops(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let config = fig2_8_config();
    let mut group = c.benchmark_group("CSTH loop, simulated time: one sample");
    group.throughput(Throughput::Elements(1));
    let mut with_smith = engine(&config, dir.path());
    group.bench_function("PI + Smith + CSTH", |b| b.iter(|| black_box(with_smith.step_next())));
    let mut plain = engine(&without_smith(&config), dir.path());
    group.bench_function("PI + CSTH", |b| b.iter(|| black_box(plain.step_next())));
    group.finish();
}

criterion_group!(benches, loops);
criterion_main!(benches);
