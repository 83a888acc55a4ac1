//! Simulated samples per second of the thesis's PI + Smith predictor + CSTH loop
//! (configs/fig2_8.toml), and of the same loop with the PI fed the measurement directly and the
//! Smith predictor out of the loop, so that their ratio is the predictor's cost. One sample is
//! one tick of the engine: setpoint and thermocouple schedules, plant, (predictor,) PI, valve bias.
//! The historian is left out: it measures the disk, not the loop.
//!
//! And the default job (configs/default.toml): the adaptive loop of thesis chapter 4 on the same
//! heater, one sample being setpoint, plant, `rls`, `kfp` (n = 6, d̂ = 1, N2 = 10) and `mapc`,
//! with its `[[summary]]` statistics (its historian left out too).
//!
//! `cargo bench -p multicon-tests --bench loops`; criterion reports ticks/s as elements/s.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use multicon::engine::Engine;
use multicon_sdk::Mode;
use multicon_tests::{build, workspace_root};
use std::hint::black_box;
use std::time::{Duration, Instant};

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

/// Samples in one run of the default job: 2400 s at 8 s.
const DEFAULT_JOB_SAMPLES: u64 = 300;

/// configs/default.toml without its `[[historian]]` table.
fn default_job_config() -> String {
    let text = std::fs::read_to_string(workspace_root().join("configs/default.toml")).expect("configs/default.toml");
    assert!(text.contains(r#"duration = "2400s""#) && text.contains(r#"period = "8s""#), "default.toml changed");
    let start = text.find("[[historian]]").expect("default.toml records a historian");
    let end = start + text[start..].find("[[summary]]").expect("a [[summary]] after the historian");
    format!("{}{}", &text[..start], &text[end..])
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
    // Each measured sample is one of the job's own: a fresh engine (not timed) for every run
    // of its 2400 s, so the setpoint steps as in the job and the estimator learns as in a run.
    let job = default_job_config();
    group.bench_function("default job: rls + kfp + mapc + CSTH", |b| {
        b.iter_custom(|iters| {
            let (mut total, mut done) = (Duration::ZERO, 0);
            while done < iters {
                let mut adaptive = engine(&job, dir.path());
                let n = (iters - done).min(DEFAULT_JOB_SAMPLES);
                let start = Instant::now();
                for _ in 0..n {
                    black_box(adaptive.step_next());
                }
                total += start.elapsed();
                done += n;
                // The figure is a working loop's: no task faulted (which would cut ticks short).
                let report = adaptive.loop_report(0);
                assert!(report.faults.is_empty(), "the default job faulted: {:?}", report.faults);
                assert_eq!(adaptive.loop_mode(0), Mode::Auto, "the default job left auto");
            }
            total
        })
    });
    group.finish();
}

criterion_group!(benches, loops);
criterion_main!(benches);
