//! Per-step cost of the `rls` ACT at the thesis's orders, UDU and plain, and in the same run a
//! NumPy implementation of the same update (benches/rls_numpy.py, run through `python3`) on the
//! same data, with the ratio. The NumPy run's final θ is checked against the ACT's, so the two
//! time the same computation.
//!
//! Orders: MAPC's parest (section 4.5.1: na = nb = 6, d = 1) and RAC-sized (na = 1, nb = 2).
//! Settings: the thesis's parest (Ydstie Σ = 100, normalisation c = 1, trace bound, UDU or
//! plain) with the dead-zone off, so every sample updates (the costliest path).
//!
//! `cargo bench -p multicon-act-rls`

use criterion::{Criterion, criterion_group};
use multicon_act_rls::Rls;
use multicon_control::estimation::{ArxEstimator, ArxStructure, DataFilter, Factorization, RlsSettings};
use multicon_sdk::harness::Harness;
use multicon_sdk::{Act, Params, Shape};
use std::hint::black_box;
use std::process::Command;
use std::time::Instant;

const SAMPLES: usize = 20_000;

struct Case {
    name: &'static str,
    na: usize,
    nb: usize,
    delay: usize,
    udu: bool,
}

const CASES: [Case; 4] = [
    Case { name: "mapc_6_6_d1_udu", na: 6, nb: 6, delay: 1, udu: true },
    Case { name: "mapc_6_6_d1_plain", na: 6, nb: 6, delay: 1, udu: false },
    Case { name: "rac_1_2_udu", na: 1, nb: 2, delay: 0, udu: true },
    Case { name: "rac_1_2_plain", na: 1, nb: 2, delay: 0, udu: false },
];

/// (u, y): a PRBS on the input of a second-order process with a little noise (an LCG: the same
/// numbers on every machine).
fn data() -> Vec<(f64, f64)> {
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    let mut next = || {
        state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut y1, mut y2, mut u1) = (0.0, 0.0, 0.0);
    let mut u = 1.0;
    (0..SAMPLES)
        .map(|_| {
            if next() < 0.3 {
                u = -u;
            }
            let y = 1.5 * y1 - 0.7 * y2 + 0.5 * u1 + 0.02 * (next() - 0.5);
            (y2, y1, u1) = (y1, y, u);
            (u, y)
        })
        .collect()
}

fn harness(case: &Case) -> Harness<Rls> {
    let (na, nb, d, udu) = ([case.na as f64], [case.nb as f64], [case.delay as f64], [f64::from(u8::from(case.udu))]);
    let params = Params::defaults(&Rls::INFO)
        .with("na", Shape::scalar(), &na)
        .with("nb", Shape::scalar(), &nb)
        .with("delay", Shape::scalar(), &d)
        .with("udu", Shape::flag(), &udu)
        .with("dead_zone_on", Shape::flag(), &[0.0]);
    Harness::new(&params, 8.0).expect("rls")
}

fn feed(h: &mut Harness<Rls>, (u, y): (f64, f64)) {
    h.set_input(0, &[u]);
    h.set_input(1, &[y]);
    h.step().expect("step");
}

fn steps(c: &mut Criterion) {
    let data = data();
    let mut group = c.benchmark_group("rls_step");
    for case in &CASES {
        let mut h = harness(case);
        let mut k = 0;
        group.bench_function(case.name, |b| {
            b.iter(|| {
                feed(&mut h, black_box(data[k % SAMPLES]));
                k += 1;
            })
        });
    }
    group.finish();
    // The estimator alone (multicon_control::estimation::ArxEstimator), without the harness's
    // per-step context building, which allocates (the host's does not).
    let mut group = c.benchmark_group("estimator_core");
    for case in &CASES {
        let structure = ArxStructure { na: case.na, nb: case.nb, delay: case.delay, nc: 0, delay_v: 0 };
        let factorization = if case.udu { Factorization::Udu } else { Factorization::Plain };
        let settings = RlsSettings { factorization, dead_zone: None, ..RlsSettings::THESIS };
        let theta0 = vec![0.0; structure.len()];
        let mut est =
            ArxEstimator::new(structure, DataFilter::BandPass(vec![1.0]), &theta0, settings, 3).expect("estimator");
        let mut k = 0;
        group.bench_function(case.name, |b| {
            b.iter(|| {
                let (u, y) = black_box(data[k % SAMPLES]);
                black_box(est.step(y, u, 0.0, true));
                k += 1;
            })
        });
    }
    group.finish();
}

/// The ACT over all the data: best of five runs, ns per step; and its final θ.
fn rust_ns_per_step(case: &Case, data: &[(f64, f64)]) -> (f64, Vec<f64>) {
    let mut best = f64::INFINITY;
    let mut theta = Vec::new();
    for _ in 0..5 {
        let mut h = harness(case);
        let start = Instant::now();
        for &sample in data {
            feed(&mut h, black_box(sample));
        }
        best = best.min(start.elapsed().as_nanos() as f64 / data.len() as f64);
        theta = h.output(3).to_vec();
    }
    (best, theta)
}

fn numpy_side_by_side() {
    let data = data();
    let file = std::env::temp_dir().join(format!("rls_bench_{}.bin", std::process::id()));
    let bytes: Vec<u8> = data.iter().flat_map(|(u, y)| [u.to_le_bytes(), y.to_le_bytes()]).flatten().collect();
    std::fs::write(&file, bytes).expect("data file");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/rls_numpy.py");
    println!("\nrls step, Rust (the ACT through the harness) vs NumPy, {SAMPLES} samples each:");
    println!("{:<20} {:>12} {:>12} {:>8}", "case", "Rust ns", "NumPy ns", "ratio");
    for case in &CASES {
        let (rust_ns, theta) = rust_ns_per_step(case, &data);
        let kind = if case.udu { "udu" } else { "plain" };
        let args = [case.na.to_string(), case.nb.to_string(), case.delay.to_string(), kind.to_string()];
        let out = Command::new("python3").arg(script).arg(&file).args(&args).output().expect("python3 with numpy");
        assert!(out.status.success(), "{script}: {}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8(out.stdout).expect("utf-8");
        let field =
            |key: &str| text.lines().find_map(|l| l.strip_prefix(key)).unwrap_or_else(|| panic!("no {key} in {text}"));
        let numpy_ns: f64 = field("ns_per_step ").trim().parse().expect("ns");
        let numpy_theta: Vec<f64> = field("theta ").split_whitespace().map(|v| v.parse().expect("theta")).collect();
        // Same algorithm, other summation orders: a few ulps a step, contracted by the recursion.
        let diff = theta.iter().zip(&numpy_theta).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(diff < 1e-8, "{}: NumPy's theta differs from the ACT's by {diff:e}", case.name);
        println!("{:<20} {:>12.1} {:>12.1} {:>8.0}", case.name, rust_ns, numpy_ns, numpy_ns / rust_ns);
    }
    let _ = std::fs::remove_file(&file);
}

criterion_group!(benches, steps);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    numpy_side_by_side();
}
