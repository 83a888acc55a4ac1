//! Per-step cost of the adaptive loop `rls` → `kfp` → `mapc` of the default job
//! (configs/default.toml: model order 6, d̂ = 1, N2 = 10), and in the same run a NumPy
//! implementation of the same three updates (benches/adaptive_loop_numpy.py, run by this bench),
//! with the ratio.
//!
//! The data: the default job's closed loop, simulated here through the ACTs' Rust
//! implementations (the `csth` heater with its noise and seed, the setpoint schedule repeated
//! [`REPEATS`] times), recorded as (sp, the valve applied, y) per sample. Both sides then replay
//! the three steps on that record: with `track` on, `mapc` starts each move from the applied
//! valve, so the replay computes exactly what the loop computed (checked: the Rust replay's
//! outputs equal the simulation's bit for bit). The NumPy side's final θ, free response, step
//! response and Kalman gain, and its u at every sample, are checked against Rust's.
//!
//! Every ACT takes its parameters from configs/default.toml, and the script reads the same file.
//!
//! The steps are counted for heap allocations after a warm-up (a counting global allocator):
//! none, as host/tests/no_alloc.rs checks for the whole job through the host.
//!
//! `cargo bench -p multicon-act-mapc --bench adaptive_loop`. Criterion prints its estimate of the
//! three steps together; the table at the end times each part again (best of [`PASSES`] passes
//! over the record) next to NumPy's (best of its passes), with the ratios.

use criterion::{Criterion, criterion_group};
use multicon_act_csth::Csth;
use multicon_act_kfp::Kfp;
use multicon_act_mapc::Mapc;
use multicon_act_rls::Rls;
use multicon_multistep::params_with;
use multicon_sdk::harness::Harness;
use multicon_sdk::{Act, Role};
use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The default job's 2400 s schedule, run this many times over: 3000 samples of 8 s.
const REPEATS: usize = 10;
/// Timed passes over the record for the table (the best is kept).
const PASSES: usize = 10;

/// Counts the allocations of this program, to show that the steps make none.
struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator; the counter has no effect on the memory.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract is System's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn config_path() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/default.toml"))
}

/// The default job, parsed.
struct Job {
    config: toml::Table,
    period: f64,
    /// Samples in one run of the job.
    samples: usize,
}

fn seconds(v: &toml::Value) -> f64 {
    let s = v.as_str().expect("a duration such as \"8s\"");
    s.strip_suffix('s').and_then(|s| s.parse().ok()).unwrap_or_else(|| panic!("duration {s:?} not in seconds"))
}

impl Job {
    fn load() -> Job {
        let text = std::fs::read_to_string(config_path()).expect("configs/default.toml");
        let config: toml::Table = text.parse().expect("default.toml parses");
        let lp = &config["loop"].as_array().expect("[[loop]]")[0];
        let tasks: Vec<&str> = lp["tasks"].as_array().unwrap().iter().map(|t| t.as_str().unwrap()).collect();
        assert_eq!(tasks, ["setpoint", "plant", "rls", "kfp", "mapc"], "the default job's loop changed");
        let period = seconds(&lp["period"]);
        let duration = seconds(&config["run"]["duration"]);
        Job { samples: (duration / period).round() as usize, period, config }
    }

    fn instance(&self, name: &str) -> &toml::Table {
        let instances = self.config["instance"].as_array().expect("[[instance]]");
        let found = instances.iter().find(|i| i["name"].as_str() == Some(name));
        found.unwrap_or_else(|| panic!("no instance {name}"))["params"].as_table().expect("params")
    }

    /// The parameters of instance `name` as numbers (flags 0/1), by name.
    fn params(&self, name: &str) -> Vec<(String, Vec<f64>)> {
        let number = |v: &toml::Value| match v {
            toml::Value::Integer(i) => *i as f64,
            toml::Value::Float(f) => *f,
            toml::Value::Boolean(b) => f64::from(u8::from(*b)),
            other => panic!("parameter value {other}"),
        };
        self.instance(name)
            .iter()
            .map(|(k, v)| (k.clone(), v.as_array().map_or_else(|| vec![number(v)], |a| a.iter().map(number).collect())))
            .collect()
    }

    fn harness<T: Act>(&self, name: &str) -> Harness<T> {
        let stored = self.params(name);
        let pairs: Vec<(&str, &[f64])> = stored.iter().map(|(k, v)| (k.as_str(), v.as_slice())).collect();
        Harness::new(&params_with(&T::INFO, &pairs), self.period).unwrap_or_else(|e| panic!("{name}: {e}"))
    }

    /// The setpoint at sample `k`: the `signal` instance's steps, the schedule starting over
    /// every run of the job.
    fn setpoint(&self, k: usize) -> f64 {
        let p = self.params("setpoint");
        let get = |name: &str| &p.iter().find(|(n, _)| n == name).unwrap().1;
        let t = (k % self.samples) as f64 * self.period;
        let mut sp = get("initial")[0];
        for (&time, &value) in get("step_times").iter().zip(get("step_values")) {
            if t >= time {
                sp = value;
            }
        }
        sp
    }
}

/// Index of `name` among `T`'s ports of `role` (the harness counts inputs and outputs apart).
fn io<T: Act>(role: Role, name: &str) -> usize {
    let mut ports = T::INFO.ports.iter().filter(|p| p.role == role);
    ports.position(|p| p.name == name).unwrap_or_else(|| panic!("{} has no {role:?} '{name}'", T::INFO.name))
}

/// One sample's record: setpoint, the valve applied over the last period, the temperature.
#[derive(Debug, Clone, Copy)]
struct Sample {
    sp: f64,
    u: f64,
    y: f64,
}

/// What flows between the steps at one sample, recorded to time each ACT alone.
#[derive(Debug, Clone)]
struct Flow {
    a: Vec<f64>,
    b: Vec<f64>,
    rls_fault: f64,
    y_free: Vec<f64>,
    step: Vec<f64>,
    kfp_fault: f64,
    u: f64,
}

/// Port indices, resolved by name once.
struct Ports {
    rls_u: usize,
    rls_y: usize,
    rls_a: usize,
    rls_b: usize,
    rls_theta: usize,
    rls_fault: usize,
    kfp_u: usize,
    kfp_y: usize,
    kfp_a: usize,
    kfp_b: usize,
    kfp_estimator_fault: usize,
    kfp_gain: usize,
    kfp_y_free: usize,
    kfp_step: usize,
    kfp_fault: usize,
    mapc_sp: usize,
    mapc_y_free: usize,
    mapc_step: usize,
    mapc_fault: usize,
    mapc_u_track: usize,
    mapc_y: usize,
    mapc_u: usize,
}

impl Ports {
    fn new() -> Ports {
        let (i, o) = (Role::Input, Role::Output);
        Ports {
            rls_u: io::<Rls>(i, "u"),
            rls_y: io::<Rls>(i, "y"),
            rls_a: io::<Rls>(o, "a"),
            rls_b: io::<Rls>(o, "b"),
            rls_theta: io::<Rls>(o, "theta"),
            rls_fault: io::<Rls>(o, "fault"),
            kfp_u: io::<Kfp>(i, "u"),
            kfp_y: io::<Kfp>(i, "y"),
            kfp_a: io::<Kfp>(i, "a"),
            kfp_b: io::<Kfp>(i, "b"),
            kfp_estimator_fault: io::<Kfp>(i, "estimator_fault"),
            kfp_gain: io::<Kfp>(o, "gain"),
            kfp_y_free: io::<Kfp>(o, "y_free"),
            kfp_step: io::<Kfp>(o, "step"),
            kfp_fault: io::<Kfp>(o, "fault"),
            mapc_sp: io::<Mapc>(i, "sp"),
            mapc_y_free: io::<Mapc>(i, "y_free"),
            mapc_step: io::<Mapc>(i, "step"),
            mapc_fault: io::<Mapc>(i, "fault"),
            mapc_u_track: io::<Mapc>(i, "u_track"),
            mapc_y: io::<Mapc>(i, "y"),
            mapc_u: io::<Mapc>(o, "u"),
        }
    }
}

/// The three ACTs of the default job, wired as its aliases wire them.
struct Loop {
    rls: Harness<Rls>,
    kfp: Harness<Kfp>,
    mapc: Harness<Mapc>,
}

impl Loop {
    fn new(job: &Job) -> Loop {
        Loop { rls: job.harness("rls"), kfp: job.harness("kfp"), mapc: job.harness("mapc") }
    }

    /// The three steps of one sample; returns the controller's u.
    fn step(&mut self, p: &Ports, s: Sample) -> f64 {
        step_rls(&mut self.rls, p, s);
        let rls = &self.rls;
        let (a, b, fault) = (rls.output(p.rls_a), rls.output(p.rls_b), rls.output(p.rls_fault)[0]);
        step_kfp(&mut self.kfp, p, s, a, b, fault);
        let kfp = &self.kfp;
        let (y_free, step, fault) = (kfp.output(p.kfp_y_free), kfp.output(p.kfp_step), kfp.output(p.kfp_fault)[0]);
        step_mapc(&mut self.mapc, p, s, y_free, step, fault)
    }

    fn flow(&self, p: &Ports) -> Flow {
        Flow {
            a: self.rls.output(p.rls_a).to_vec(),
            b: self.rls.output(p.rls_b).to_vec(),
            rls_fault: self.rls.output(p.rls_fault)[0],
            y_free: self.kfp.output(p.kfp_y_free).to_vec(),
            step: self.kfp.output(p.kfp_step).to_vec(),
            kfp_fault: self.kfp.output(p.kfp_fault)[0],
            u: self.mapc.output(p.mapc_u)[0],
        }
    }
}

fn step_rls(h: &mut Harness<Rls>, p: &Ports, s: Sample) {
    h.set_input(p.rls_u, &[s.u]);
    h.set_input(p.rls_y, &[s.y]);
    h.step().expect("rls");
}

fn step_kfp(h: &mut Harness<Kfp>, p: &Ports, s: Sample, a: &[f64], b: &[f64], estimator_fault: f64) {
    h.set_input(p.kfp_u, &[s.u]);
    h.set_input(p.kfp_y, &[s.y]);
    h.set_input(p.kfp_a, a);
    h.set_input(p.kfp_b, b);
    h.set_input(p.kfp_estimator_fault, &[estimator_fault]);
    h.step().expect("kfp");
}

fn step_mapc(h: &mut Harness<Mapc>, p: &Ports, s: Sample, y_free: &[f64], step: &[f64], fault: f64) -> f64 {
    h.set_input(p.mapc_sp, &[s.sp]);
    h.set_input(p.mapc_y_free, y_free);
    h.set_input(p.mapc_step, step);
    h.set_input(p.mapc_fault, &[fault]);
    h.set_input(p.mapc_u_track, &[s.u]);
    h.set_input(p.mapc_y, &[s.y]);
    h.step().expect("mapc");
    h.output(p.mapc_u)[0]
}

/// The default job's closed loop through the Rust ACTs, [`REPEATS`] runs of its schedule: the
/// record (sp, valve applied, y) and what flowed between the steps at each sample.
fn simulate(job: &Job, p: &Ports) -> (Vec<Sample>, Vec<Flow>) {
    let mut plant: Harness<Csth> = job.harness("plant");
    let (valve, temperature, applied) = (
        io::<Csth>(Role::Input, "valve"),
        io::<Csth>(Role::Output, "temperature"),
        io::<Csth>(Role::Output, "valve_applied"),
    );
    let mut lp = Loop::new(job);
    let mut u = lp.mapc.output(p.mapc_u)[0];
    let (mut record, mut flows) = (Vec::new(), Vec::new());
    for k in 0..REPEATS * job.samples {
        // The plant runs first and reads the valve with delay = 1: last sample's u.
        plant.set_input(valve, &[u]);
        plant.step().expect("csth");
        let s = Sample { sp: job.setpoint(k), u: plant.output(applied)[0], y: plant.output(temperature)[0] };
        u = lp.step(p, s);
        record.push(s);
        flows.push(lp.flow(p));
    }
    assert!(flows.iter().all(|f| f.rls_fault == 0.0 && f.kfp_fault == 0.0), "a fault in the simulated loop");
    (record, flows)
}

/// Seconds per sample of `run` over the whole record, the best of [`PASSES`] passes, each on
/// fresh ACTs made by `make` (not timed).
fn best_pass<S>(len: usize, mut make: impl FnMut() -> S, mut run: impl FnMut(&mut S)) -> f64 {
    (0..PASSES)
        .map(|_| {
            let mut state = make();
            let start = Instant::now();
            run(&mut state);
            start.elapsed().as_secs_f64() / len as f64
        })
        .fold(f64::INFINITY, f64::min)
}

fn bench(c: &mut Criterion) {
    let job = Job::load();
    let p = Ports::new();
    let (record, _) = simulate(&job, &p);
    let mut group = c.benchmark_group("adaptive loop (default job: n = 6, d = 1, N2 = 10)");
    group.bench_function("rls + kfp + mapc, one sample", |bench| {
        bench.iter_custom(|iters| {
            // Through the record from its start, fresh ACTs (not timed) each time it runs out.
            let mut total = Duration::ZERO;
            let mut done = 0;
            while done < iters {
                let mut lp = Loop::new(&job);
                let n = (iters - done).min(record.len() as u64) as usize;
                let start = Instant::now();
                for &s in &record[..n] {
                    black_box(lp.step(&p, black_box(s)));
                }
                total += start.elapsed();
                done += n as u64;
            }
            total
        })
    });
    group.finish();
}

/// The NumPy side's figures: seconds per sample by part, and its results.
struct Numpy {
    seconds: Vec<(String, f64)>,
    vectors: Vec<(String, Vec<f64>)>,
}

impl Numpy {
    fn seconds(&self, part: &str) -> f64 {
        self.seconds.iter().find(|(p, _)| p == part).unwrap_or_else(|| panic!("NumPy timed no {part}")).1
    }

    fn vector(&self, name: &str) -> &[f64] {
        &self.vectors.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("NumPy gave no {name}")).1
    }
}

fn numpy(record: &[Sample]) -> Numpy {
    let file = std::env::temp_dir().join(format!("adaptive_loop_{}.bin", std::process::id()));
    let bytes: Vec<u8> = record.iter().flat_map(|s| [s.sp, s.u, s.y]).flat_map(f64::to_le_bytes).collect();
    std::fs::write(&file, bytes).expect("data file");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/adaptive_loop_numpy.py");
    let out = Command::new("python3").arg(script).arg(config_path()).arg(&file).output();
    let _ = std::fs::remove_file(&file);
    let out = out.unwrap_or_else(|e| panic!("cannot run python3: {e}"));
    assert!(out.status.success(), "{script} failed (needs numpy and scipy):\n{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).expect("utf-8");
    let mut numpy = Numpy { seconds: Vec::new(), vectors: Vec::new() };
    for line in text.lines() {
        let mut f = line.split_whitespace();
        match f.next() {
            Some("seconds") => {
                let part = f.next().expect("part").to_string();
                numpy.seconds.push((part, f.next().and_then(|s| s.parse().ok()).expect("seconds")));
            }
            Some("vector") => {
                let name = f.next().expect("name").to_string();
                numpy.vectors.push((name, f.map(|v| v.parse().expect("number")).collect()));
            }
            _ => panic!("unreadable line from {script}: {line:?}"),
        }
    }
    numpy
}

/// Largest |a − b| over two equally long vectors.
fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "lengths");
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

fn side_by_side() {
    let job = Job::load();
    let p = Ports::new();
    let (record, flows) = simulate(&job, &p);
    let n = record.len();

    // The replay computes what the loop did, bit for bit; and its steps do not allocate.
    let mut lp = Loop::new(&job);
    let warm_up = 50;
    let mut before = 0;
    for (k, &s) in record.iter().enumerate() {
        if k == warm_up {
            before = ALLOCATIONS.load(Ordering::Relaxed);
        }
        let u = lp.step(&p, s);
        assert_eq!(u.to_bits(), flows[k].u.to_bits(), "sample {k}: the replay's u differs from the loop's");
    }
    let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert_eq!(allocations, 0, "{} steps of rls, kfp and mapc allocated {allocations} times", n - warm_up);

    // The NumPy implementation, on the same record: the same results to rounding.
    let np = numpy(&record);
    let theta = lp.rls.output(p.rls_theta);
    let (kfp_gain, y_free, step) = (lp.kfp.output(p.kfp_gain), lp.kfp.output(p.kfp_y_free), lp.kfp.output(p.kfp_step));
    let rust_u: Vec<f64> = flows.iter().map(|f| f.u).collect();
    // Tolerances: the same algorithms in other summation orders differ by rounding, which the
    // recursions keep near 1e-16 here (u, in %, near 1e-14): the bounds leave a factor of 1000 and more.
    let checks: [(&str, &[f64], f64); 5] = [
        ("theta", theta, 1e-12),
        ("kfp_gain", kfp_gain, 1e-12),
        ("y_free", y_free, 1e-11),
        ("step", step, 1e-12),
        ("u", &rust_u, 1e-10),
    ];
    println!("\nNumPy against Rust on the same {n} samples (largest difference, tolerance):");
    for (name, rust, tolerance) in checks {
        let d = max_diff(rust, np.vector(name));
        println!("  {name:<9} {d:9.2e}  < {tolerance:.0e}");
        assert!(d < tolerance, "{name}: NumPy differs from Rust by {d:e}");
    }

    // Each ACT alone on the recorded flow, then the three chained.
    let rls = best_pass(
        n,
        || Loop::new(&job),
        |lp| {
            for &s in &record {
                step_rls(&mut lp.rls, &p, black_box(s));
            }
        },
    );
    let kfp = best_pass(
        n,
        || Loop::new(&job),
        |lp| {
            for (&s, f) in record.iter().zip(&flows) {
                step_kfp(&mut lp.kfp, &p, black_box(s), &f.a, &f.b, f.rls_fault);
            }
        },
    );
    let mapc = best_pass(
        n,
        || Loop::new(&job),
        |lp| {
            for (&s, f) in record.iter().zip(&flows) {
                black_box(step_mapc(&mut lp.mapc, &p, black_box(s), &f.y_free, &f.step, f.kfp_fault));
            }
        },
    );
    let chained = best_pass(
        n,
        || Loop::new(&job),
        |lp| {
            for &s in &record {
                black_box(lp.step(&p, black_box(s)));
            }
        },
    );
    println!(
        "\nThe default job's adaptive loop, per sample ({n} samples, best of {PASSES} passes; NumPy's best of its):"
    );
    println!("{:<20} {:>12} {:>12} {:>11}", "step", "Rust", "NumPy", "NumPy/Rust");
    for (part, rust) in [("rls", rls), ("kfp", kfp), ("mapc", mapc), ("rls + kfp + mapc", chained)] {
        let key = if part.contains('+') { "loop" } else { part };
        let numpy = np.seconds(key);
        println!("{part:<20} {:>9.3} µs {:>9.1} µs {:>11.0}", rust * 1e6, numpy * 1e6, numpy / rust);
    }
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    side_by_side();
}
