//! The kfp step, and the Kalman update inside it on the covariance's UD factors against the
//! plain update with dense products, at the CSTH's size (n = 6, d^ = 1, N = 8) and section
//! 4.2.4's (n = 1, d^ = 6, N = 8), and the same computations in NumPy
//! (benches/kfp_step_numpy.py, run by this bench), with the ratios.
//!
//! - "kfp step": the ACT's whole step through the harness, adaptive (model read every sample,
//!   time-varying filter, free response over N2 = 10, step response, C' and G_f for
//!   j = d^ + 1, the model output).
//! - "Kalman update": `Mkfp::step` (UD factors: Φ U from the structure, O(N^2), Thornton's
//!   Gram–Schmidt, O(N^3), the one-line measurement update, P formed from the factors) and
//!   `DenseMkfp::step` (Φ and Λ rebuilt, dense products, P = M − L H M, then an O(N^3/6)
//!   Cholesky test): the same mathematics, equal to rounding (tested).
//!
//! `cargo bench -p multicon-act-kfp --bench kfp_step`. Criterion prints its estimates; the table
//! at the end times each Rust part again (best of 40 batches) next to NumPy's best of 15.

use criterion::{Criterion, criterion_group};
use multicon_act_kfp::Kfp;
use multicon_control::mkfp::{DenseMkfp, Mkfp, MkfpModel};
use multicon_sdk::harness::Harness;
use multicon_sdk::{Act, Params, Shape};
use std::hint::black_box;
use std::process::Command;
use std::time::Instant;

struct Case {
    name: &'static str,
    a: Vec<f64>,
    b: Vec<f64>,
    delay: usize,
}

fn cases() -> Vec<Case> {
    // A sixth-order A with real poles 0.9, 0.5, 0.3, -0.2, 0.1, -0.05, a six-term B.
    let mut a = vec![1.0];
    for p in [0.9, 0.5, 0.3, -0.2, 0.1, -0.05] {
        a = multicon_control::poly::mul(&a, &[1.0, -p]);
    }
    let t = (-5.0f64 / 48.0).exp();
    vec![
        Case { name: "n=6 d=1 (CSTH)", a: a[1..].to_vec(), b: vec![0.05, 0.03, 0.01, 0.005, 0.002, 0.001], delay: 1 },
        Case { name: "n=1 d=6 (sec 4.2.4)", a: vec![-t], b: vec![2.16 * (1.0 - t)], delay: 6 },
    ]
}

const R1: f64 = 0.0025;
const R2: f64 = 0.3;
const N2: usize = 10;

/// Inputs that keep moving: u a ±1 sequence, y a deterministic noise.
fn inputs(k: usize) -> (f64, f64) {
    let u = if (k * 2_654_435_761) % 7 < 3 { 1.0 } else { -1.0 };
    (u, ((k as f64) * 0.7).sin() + 0.3 * ((k as f64) * 2.3).cos())
}

fn harness(case: &Case) -> Harness<Kfp> {
    let counts = [case.a.len() as f64, case.b.len() as f64, case.delay as f64, N2 as f64, R1, R2];
    let params = Params::defaults(&Kfp::INFO)
        .with("na", Shape::scalar(), &counts[0..1])
        .with("nb", Shape::scalar(), &counts[1..2])
        .with("delay", Shape::scalar(), &counts[2..3])
        .with("n2", Shape::scalar(), &counts[3..4])
        .with("r1", Shape::scalar(), &counts[4..5])
        .with("r2", Shape::scalar(), &counts[5..6]);
    let mut h = Harness::new(&params, 5.0).unwrap();
    // Input order of the port table: u, y, a, b.
    h.set_input(2, &case.a);
    h.set_input(3, &case.b);
    h
}

fn act_step(h: &mut Harness<Kfp>, k: usize) {
    let (u, y) = inputs(k);
    h.set_input(0, &[u]);
    h.set_input(1, &[y]);
    h.step().unwrap();
}

fn model(case: &Case) -> MkfpModel {
    let mut m = MkfpModel::new(case.a.len().max(case.b.len()), case.delay);
    m.set_a(&case.a);
    m.set_b(&case.b);
    m
}

fn factored_step(f: &mut Mkfp, k: usize) {
    let (u, y) = inputs(k);
    f.step(u, 0.0, y, R1, R2).unwrap();
}

fn dense_step(f: &mut DenseMkfp, m: &MkfpModel, k: usize) {
    let (u, y) = inputs(k);
    f.step(m, u, 0.0, y, R1, R2).unwrap();
}

fn bench(c: &mut Criterion) {
    for case in cases() {
        let mut group = c.benchmark_group(format!("kfp {}", case.name));
        let mut h = harness(&case);
        let mut k = 0;
        group.bench_function("kfp step (ACT)", |bench| {
            bench.iter(|| {
                k += 1;
                act_step(&mut h, k)
            })
        });
        let m = model(&case);
        let mut factored = Mkfp::new(m.clone(), 3.0);
        group.bench_function("Kalman update, factored (UD)", |bench| {
            bench.iter(|| {
                k += 1;
                factored_step(black_box(&mut factored), k)
            })
        });
        let mut dense = DenseMkfp::new(m.states(), 3.0);
        group.bench_function("Kalman update, plain, dense", |bench| {
            bench.iter(|| {
                k += 1;
                dense_step(black_box(&mut dense), &m, k)
            })
        });
        group.finish();
    }
}

/// Seconds per call of `f`: the best of 40 batches of 5 000, as NumPy's side takes the best of
/// its repeats (on a shared machine the best batch is the one least disturbed).
fn per_step(mut f: impl FnMut(usize)) -> f64 {
    let mut k = 0;
    (0..40)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..5_000 {
                k += 1;
                f(k);
            }
            start.elapsed().as_secs_f64() / 5_000.0
        })
        .fold(f64::INFINITY, f64::min)
}

/// NumPy's seconds per step for each case and part, from the script.
fn numpy(cases: &[Case]) -> Result<Vec<(String, String, f64)>, String> {
    let json: Vec<String> = cases
        .iter()
        .map(|c| {
            format!(
                r#"{{"name": "{}", "a": {:?}, "b": {:?}, "delay": {}, "n2": {N2}, "r1": {R1}, "r2": {R2}}}"#,
                c.name, c.a, c.b, c.delay
            )
        })
        .collect();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/kfp_step_numpy.py");
    let out = Command::new("python3")
        .arg(script)
        .arg(format!("[{}]", json.join(", ")))
        .output()
        .map_err(|e| format!("cannot run python3: {e}"))?;
    if !out.status.success() {
        return Err(format!("{script} failed (needs numpy and scipy):\n{}", String::from_utf8_lossy(&out.stderr)));
    }
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            let secs = f.get(2).and_then(|s| s.parse().ok()).ok_or_else(|| format!("unreadable line {l:?}"))?;
            Ok((f[0].to_string(), f[1].to_string(), secs))
        })
        .collect()
}

fn ratios() {
    let cases = cases();
    let numpy = numpy(&cases).unwrap_or_else(|e| panic!("{e}"));
    let numpy_of = |name: &str, part: &str| {
        numpy.iter().find(|(n, p, _)| n == name && p == part).map(|r| r.2).expect("NumPy timed every case")
    };
    println!("\n{:<22} {:<28} {:>12} {:>12} {:>10}", "case", "part", "Rust", "NumPy", "NumPy/Rust");
    for case in &cases {
        let mut h = harness(case);
        let act = per_step(|k| act_step(&mut h, k));
        let m = model(case);
        let mut s = Mkfp::new(m.clone(), 3.0);
        let factored = per_step(|k| factored_step(black_box(&mut s), k));
        let mut d = DenseMkfp::new(m.states(), 3.0);
        let dense = per_step(|k| dense_step(black_box(&mut d), &m, k));
        let (np_step, np_update) = (numpy_of(case.name, "step"), numpy_of(case.name, "update"));
        let line = |part: &str, rust: f64, np: Option<f64>| {
            let (np_text, ratio) = match np {
                Some(np) => (format!("{:.2} µs", np * 1e6), format!("{:.0}", np / rust)),
                None => ("-".into(), "-".into()),
            };
            println!("{:<22} {:<28} {:>9.1} ns {:>12} {:>10}", case.name, part, rust * 1e9, np_text, ratio);
        };
        line("kfp step (ACT)", act, Some(np_step));
        line("Kalman update, factored (UD)", factored, Some(np_update));
        line("Kalman update, plain, dense", dense, Some(np_update));
        println!("{:<22} plain dense/factored: Kalman update {:.2}", case.name, dense / factored);
    }
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    ratios();
}
