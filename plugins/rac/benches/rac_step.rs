//! The RAC's per-step cost at the thesis's orders, and in the same run the same step in NumPy
//! (benches/rac_numpy.py, run through python3): the ratio is the figure of merit (goal >= 50).
//!
//! Cases: Table 3.1 run 4 (Rohrs model I, orders 3/3, Q = 5Δ: θ of 8) and Table 3.2 run 7 (the
//! heater, na = 1, nb = 2, d̂ = 5, P = 3(1 − 0.66 z^-1), Q = 3Δ/(1 − 0.7 z^-1): θ of 10). One step
//! is the closed loop's sample: a difference-equation plant, then `Rac::step`, with the dead-zone
//! at 0 so that the estimator updates every sample (the most work a step does). Both
//! implementations end at the same θ (checked below), so they did the same arithmetic.
//!
//! `cargo bench -p multicon-act-rac --bench rac_step`

use criterion::Criterion;
use multicon_act_rac::core::{Rac, Structure, Tuning};
use multicon_act_rac::weights::Weightings;
use multicon_control::{Coefficients, DeadZone};
use std::hint::black_box;
use std::process::Command;
use std::time::Instant;

struct Case {
    name: &'static str,
    k: usize,
    nf: usize,
    ng: usize,
    p: (&'static [f64], &'static [f64]),
    q: (&'static [f64], &'static [f64]),
    plant_a: &'static [f64],
    plant_b: &'static [f64],
    plant_delay: usize,
}

const CASES: [Case; 2] = [
    Case {
        name: "rohrs_run4",
        k: 1,
        nf: 3,
        ng: 5,
        p: (&[1.0], &[1.0]),
        q: (&[5.0, -5.0], &[1.0]),
        plant_a: &[1.0, -0.75916, 0.013708, -0.0000914],
        plant_b: &[0.31265, 0.19336, 0.0029163],
        plant_delay: 3,
    },
    Case {
        name: "csth_run7",
        k: 5,
        nf: 2,
        ng: 8,
        p: (&[3.0, -1.98], &[1.0]),
        q: (&[3.0, -3.0], &[1.0, -0.7]),
        plant_a: &[1.0, -0.8668779],
        plant_b: &[0.02112534, 0.07871623],
        plant_delay: 7,
    },
];

/// The RAC and its plant, closed.
struct Loop {
    rac: Rac,
    a: &'static [f64],
    b: &'static [f64],
    delay: usize,
    y: Vec<f64>,
    u: Vec<f64>,
    u_prev: f64,
    t: u64,
}

impl Loop {
    fn new(c: &Case) -> Loop {
        let structure = Structure { k: c.k, nf: c.nf, ng: c.ng, integrator: true, norm_window: 0, ident_samples: 0 };
        let tuning = Tuning {
            dead_zone: DeadZone { delta_b: 0.0, zeta_lower: 0.0, zeta_upper: 10.0 },
            norm_floor: 1.0,
            g0_min: 1e-4,
            estimate: true,
            ident_hold: 5,
            ident_amplitude: 1.0,
            u_min: -10.0,
            u_max: 110.0,
        };
        let one = Coefficients::new(&[1.0], &[1.0]);
        let weightings = Weightings {
            p: Coefficients::new(c.p.0, c.p.1),
            q: Coefficients::new(c.q.0, c.q.1),
            r: one.clone(),
            t: one,
        };
        let rac = Rac::new(structure, tuning, weightings, &vec![1.0; c.nf + c.ng]).expect("the case builds");
        Loop {
            rac,
            a: c.plant_a,
            b: c.plant_b,
            delay: c.plant_delay,
            y: vec![0.0; c.plant_a.len() - 1],
            u: vec![0.0; c.plant_delay + 1 + c.plant_b.len()],
            u_prev: 0.0,
            t: 0,
        }
    }

    fn step(&mut self) -> f64 {
        self.u.rotate_right(1);
        self.u[0] = self.u_prev;
        let mut y: f64 = self.b.iter().zip(&self.u[self.delay..]).map(|(b, u)| b * u).sum();
        y -= self.a[1..].iter().zip(&self.y).map(|(a, y)| a * y).sum::<f64>();
        if !self.y.is_empty() {
            self.y.rotate_right(1);
            self.y[0] = y;
        }
        let sp = if (self.t / 100).is_multiple_of(2) { 1.0 } else { -1.0 };
        let sample = self.rac.step(y, self.u_prev, sp, true, self.t).expect("the loop runs");
        self.u_prev = sample.u.expect("auto");
        self.t += 1;
        self.u_prev
    }
}

/// ns per step of the Rust loop: the best of five runs of `steps` (the least disturbed by the
/// machine's other work), and θ at the end of one run.
fn rust_ns_per_step(c: &Case, steps: usize) -> (f64, Vec<f64>) {
    let mut best = f64::INFINITY;
    let mut theta = Vec::new();
    for _ in 0..5 {
        let mut l = Loop::new(c);
        let start = Instant::now();
        for _ in 0..steps {
            black_box(l.step());
        }
        best = best.min(start.elapsed().as_nanos() as f64 / steps as f64);
        theta = l.rac.theta().to_vec();
    }
    (best, theta)
}

/// ns per step of the NumPy loop (the best of three) and its θ.
fn numpy_ns_per_step(c: &Case, steps: usize) -> (f64, Vec<f64>) {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/rac_numpy.py");
    let mut best = f64::INFINITY;
    let mut theta = Vec::new();
    for _ in 0..3 {
        let out = Command::new("python3")
            .args([script, c.name, &steps.to_string()])
            .output()
            .unwrap_or_else(|e| panic!("python3 {script}: {e} (the comparison needs python3 and numpy)"));
        assert!(out.status.success(), "{script}: {}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8(out.stdout).expect("utf-8");
        for line in text.lines() {
            let mut words = line.split_whitespace();
            match words.next() {
                Some("ns_per_step") => best = best.min(words.next().and_then(|w| w.parse().ok()).expect("a number")),
                Some("theta") => theta = words.map(|w| w.parse().expect("a number")).collect(),
                _ => {}
            }
        }
    }
    (best, theta)
}

fn main() {
    let mut criterion = Criterion::default().configure_from_args();
    for c in &CASES {
        let mut l = Loop::new(c);
        criterion.bench_function(&format!("rac step (with its plant), {}", c.name), |b| b.iter(|| black_box(l.step())));
    }
    criterion.final_summary();

    let steps = 20_000;
    for c in &CASES {
        let (rust, rust_theta) = rust_ns_per_step(c, steps);
        let (numpy, numpy_theta) = numpy_ns_per_step(c, steps);
        // The same arithmetic in another order: θ after 20000 samples agrees to 1e-8 relative
        // (one implementation's bug moves it by far more).
        for (i, (r, n)) in rust_theta.iter().zip(&numpy_theta).enumerate() {
            assert!((r - n).abs() <= 1e-8 * n.abs().max(1.0), "{}: θ[{i}] = {r} (Rust) vs {n} (NumPy)", c.name);
        }
        println!(
            "{}: Rust {rust:.0} ns/step, NumPy {numpy:.0} ns/step, ratio {:.0} (goal >= 50)",
            c.name,
            numpy / rust
        );
    }
}
