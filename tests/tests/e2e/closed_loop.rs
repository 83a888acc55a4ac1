//! A simulated closed loop through real plugin libraries (two `tf` instances under different
//! aliases, a `sum`, a `signal`, and the C `gain` as actuator limits), checked number by number
//! against the same difference equations computed here, independently of the host.

use multicon::act::{Inputs, Outputs};
use multicon::engine::Engine;
use multicon_tests::{Csv, build, build_gain_plugin, run_sim};
use std::time::Duration;

const PERIOD: f64 = 0.5;
const TICKS: usize = 240;

fn config(csv: &str, slow_csv: &str) -> String {
    format!(
        r#"
[[instance]]
name = "sp"
plugin = "signal"
params = {{ step_times = [5.0, 30.0], step_values = [1.0, -0.5] }}
alias = {{ y = "sp" }}

[[instance]]
name = "plant"
plugin = "tf"
params = {{ num = [0.0, 0.2, 0.1], den = [1.0, -1.2, 0.35], delay = 2 }}
alias = {{ u = {{ var = "u_lim", delay = 1 }}, y = "y", model = "plant_model" }}

[[instance]]
name = "err"
plugin = "sum"
alias = {{ a = "sp", b = "y", y = "e" }}

[[instance]]
name = "pi"
plugin = "tf"
params = {{ num = [0.3, -0.25], den = [1.0, -1.0] }}
alias = {{ u = "e", y = "u", model = "pi_model" }}

[[instance]]
name = "limits"
plugin = "gain"
params = {{ lo = -0.4, hi = 0.45 }}
alias = {{ u = "u", y = "u_lim", saturated = "sat" }}

[[instance]]
name = "sampler"
plugin = "tf"
alias = {{ u = "y", y = "y_slow" }}

[[loop]]
name = "fast"
period = "{PERIOD}s"
tasks = ["sp", "plant", "err", "pi", "limits"]

[[loop]]
name = "slow"
period = "2.5s"
tasks = ["sampler"]

[[historian]]
file = "{csv}"
loop = "fast"
variables = ["sp", "y", "e", "u", "u_lim", "sat", "plant_model"]

[[historian]]
file = "{slow_csv}"
loop = "slow"
variables = ["y_slow"]
"#
    )
}

/// The loop's equations, written out from the config above.
fn expected() -> Vec<[f64; 6]> {
    let (b, a) = ([0.0, 0.2, 0.1], [1.0, -1.2, 0.35]);
    let delay = 2;
    let mut rows = Vec::new();
    let (mut uin, mut y, mut e, mut u, mut ulim) = (vec![], vec![], vec![], vec![], vec![]);
    for k in 0..TICKS {
        let t = k as f64 * PERIOD;
        let sp = if t >= 30.0 {
            -0.5
        } else if t >= 5.0 {
            1.0
        } else {
            0.0
        };
        // The plant reads u_lim with a one-tick delay: its input at tick k is u_lim(k-1).
        uin.push(if k == 0 { 0.0 } else { ulim[k - 1] });
        let at = |v: &Vec<f64>, j: isize| if j >= 0 { v[j as usize] } else { 0.0 };
        let k_ = k as isize;
        let mut yk = 0.0;
        for (i, bi) in b.iter().enumerate() {
            yk += bi * at(&uin, k_ - delay - i as isize);
        }
        for (j, aj) in a.iter().enumerate().skip(1) {
            yk -= aj * at(&y, k_ - j as isize);
        }
        y.push(yk);
        e.push(sp - yk);
        // Velocity PI: u(k) = u(k-1) + 0.3 e(k) - 0.25 e(k-1).
        u.push(at(&u, k_ - 1) + 0.3 * e[k] - 0.25 * at(&e, k_ - 1));
        ulim.push(u[k].clamp(-0.4, 0.45));
        let sat = if ulim[k] != u[k] { 1.0 } else { 0.0 };
        rows.push([t, sp, yk, u[k], ulim[k], sat]);
    }
    rows
}

#[test]
fn the_csv_matches_an_independent_computation_of_the_loop() {
    let dir = tempfile::tempdir().unwrap();
    build_gain_plugin(dir.path());
    let (csv, slow) = (dir.path().join("fast.csv"), dir.path().join("slow.csv"));
    let report = run_sim(
        &config(&csv.display().to_string(), &slow.display().to_string()),
        dir.path(),
        Duration::from_secs_f64(TICKS as f64 * PERIOD),
    );
    assert_eq!(report.loops[0].ticks, TICKS as u64);
    assert!(report.loops.iter().all(|l| l.faults.is_empty()), "{:?}", report.loops);

    let got = Csv::read(&csv);
    assert_eq!(
        got.header,
        [
            "t",
            "sp",
            "y",
            "e",
            "u",
            "u_lim",
            "sat",
            "plant_model.num[0]",
            "plant_model.num[1]",
            "plant_model.num[2]",
            "plant_model.num[3]",
            "plant_model.num[4]",
            "plant_model.den[0]",
            "plant_model.den[1]",
            "plant_model.den[2]",
            "plant_model.ts"
        ]
    );
    assert_eq!(got.rows.len(), TICKS);
    let want = expected();
    // Same equations, operations in a different order: rounding differs by a few ulps per
    // step, and a stable loop does not amplify it beyond ~1e-13 over 240 ticks.
    let tol = 1e-10;
    let (t, sp, y, u, ulim, sat) =
        (got.column("t"), got.column("sp"), got.column("y"), got.column("u"), got.column("u_lim"), got.column("sat"));
    for (k, w) in want.iter().enumerate() {
        assert_eq!(t[k], w[0], "t at tick {k}");
        assert_eq!(sp[k], w[1], "sp at tick {k}");
        assert!((y[k] - w[2]).abs() < tol, "y at tick {k}: {} vs {}", y[k], w[2]);
        assert!((u[k] - w[3]).abs() < tol, "u at tick {k}: {} vs {}", u[k], w[3]);
        assert!((ulim[k] - w[4]).abs() < tol, "u_lim at tick {k}: {} vs {}", ulim[k], w[4]);
        assert_eq!(sat[k], w[5], "sat at tick {k}");
    }
    // The run must exercise what it claims: the limiter saturates, the loop tracks.
    assert!(sat.contains(&1.0), "the limiter never saturated");
    assert!((y[TICKS - 1] - -0.5).abs() < 1e-3, "the loop does not settle at the setpoint: {}", y[TICKS - 1]);
    // The transfer-function output carries the model with its delay folded in, and the period.
    assert_eq!(got.rows[0][7..].to_vec(), vec![0.0, 0.0, 0.0, 0.2, 0.1, 1.0, -1.2, 0.35, PERIOD]);

    // The slow loop (2.5 s) reads the fast loop's y; at common instants the fast loop runs
    // first (config order), so the sampler sees the same tick's value.
    let slow = Csv::read(&slow);
    assert_eq!(slow.rows.len(), TICKS / 5);
    for row in &slow.rows {
        let k = (row[0] / PERIOD).round() as usize;
        assert_eq!(row[1], y[k], "y_slow at t = {}", row[0]);
    }
}

#[test]
fn the_same_config_gives_bit_identical_output() {
    let dir = tempfile::tempdir().unwrap();
    build_gain_plugin(dir.path());
    let mut outputs = Vec::new();
    for run in 0..2 {
        let (csv, slow) = (dir.path().join(format!("a{run}.csv")), dir.path().join(format!("b{run}.csv")));
        let text = config(&csv.display().to_string(), &slow.display().to_string());
        // Noise on the plant: the seeded generator must reproduce too.
        let text = text.replace("delay = 2 }", "delay = 2, noise_std = 0.05, seed = 11 }");
        run_sim(&text, dir.path(), Duration::from_secs(60));
        outputs.push((std::fs::read(&csv).unwrap(), std::fs::read(&slow).unwrap()));
    }
    assert!(outputs[0].0.len() > 1000);
    assert_eq!(outputs[0], outputs[1], "two runs of one config differ");
    // And the noise is really there: y differs from the noise-free run.
    let noisy = Csv::parse(std::str::from_utf8(&outputs[0].0).unwrap()).column("y");
    let want = expected();
    assert!(noisy.iter().zip(&want).any(|(y, w)| (y - w[2]).abs() > 1e-3));
}

#[test]
fn instances_keep_their_state_across_save_and_load() {
    // Through the ABI: save a tf instance's state mid-run and load it into a fresh instance.
    let dir = tempfile::tempdir().unwrap();
    build_gain_plugin(dir.path());
    let system = build(&config("x.csv", "y.csv").replace("[[historian]]", "[[h]]"), dir.path());
    assert!(system.is_err(), "unknown table must be refused");
    let cfg = "[[instance]]\nname = \"f\"\nplugin = \"tf\"\nparams = { num = [0.5], den = [1.0, -0.5], noise_std = 0.1, seed = 3 }\n\
               [[loop]]\nname = \"l\"\nperiod = 1\ntasks = [\"f\"]\n";
    let mut a = build(cfg, dir.path()).unwrap();
    let mut b = build(cfg, dir.path()).unwrap();
    let tick = |n| multicon::ffi::plugin::Tick { time: n as f64, period: 1.0, tick: n, mode: multicon_sdk::Mode::Auto };
    let mut out_a = Outputs::zeros([1, 4]);
    let mut out_b = out_a.clone();
    let ia = &mut a.loops[0].tasks[0].instance;
    for n in 0..5 {
        ia.step(&tick(n), &Inputs::Slices(&[&[1.0][..]]), &mut out_a).unwrap();
    }
    let state = ia.save_state().unwrap();
    let ib = &mut b.loops[0].tasks[0].instance;
    ib.load_state(&state).unwrap();
    for n in 5..10 {
        a.loops[0].tasks[0].instance.step(&tick(n), &Inputs::Slices(&[&[1.0][..]]), &mut out_a).unwrap();
        b.loops[0].tasks[0].instance.step(&tick(n), &Inputs::Slices(&[&[1.0][..]]), &mut out_b).unwrap();
        assert_eq!(out_a.get(0)[0].to_bits(), out_b.get(0)[0].to_bits(), "tick {n}");
    }
    let err = b.loops[0].tasks[0].instance.load_state(&state[..3]).unwrap_err();
    assert!(err.contains("bytes"), "{err}");
    drop(Engine::new(a, None));
}
