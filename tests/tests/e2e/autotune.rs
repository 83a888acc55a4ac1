//! PID auto-tuning end to end: the `autotune` ACT through the ABI on the exact-ZOH `ctf` plant
//! and on the CSTH, against sdk/control/tests/reference/autotune_reference.py (the exact
//! crossover of the sampled loop, the describing-function prediction, the relay experiment
//! simulated in continuous time, and the tolerance derived in docs/autotune.md); the step test's
//! FOPDT fit; the tuned loops' margins from the `analysis` module `multicon analyze` calls; an
//! aborted experiment; and `multicon autotune` against a running host.

use multicon::autotune::{ConfirmEach, PROPOSED, Report};
use multicon::engine::{Driver, Engine, RunOptions};
use multicon::wiring::ClockKind;
use multicon_tests::hosts::{Host, endpoint, free_port, last_row, operator, text, wait_until};
use multicon_tests::{Csv, build, workspace_root};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

mod reference {
    include!("../../../sdk/control/tests/reference/autotune_reference.rs");
}
use reference::{RELAY_CASES, RelayCase};

fn case(name: &str) -> &'static RelayCase {
    RELAY_CASES.iter().find(|c| c.name == name).unwrap_or_else(|| panic!("no reference case {name}"))
}

fn options(until: f64) -> RunOptions {
    RunOptions {
        clock: ClockKind::Simulated,
        until: Some(Duration::from_secs_f64(until)),
        stop: Arc::new(AtomicBool::new(false)),
        progress: false,
    }
}

fn engine(config: &str, dir: &std::path::Path) -> Engine {
    let system = build(config, dir).unwrap_or_else(|e| panic!("config does not build:\n{e}"));
    Engine::new(system, None).expect("engine")
}

fn report(engine: &Engine, tune: &str) -> Report {
    Report::read(tune, |name| engine.pool.id(name).map(|id| engine.pool.data(id)[0])).unwrap()
}

fn value(engine: &Engine, name: &str) -> f64 {
    engine.pool.data(engine.pool.id(name).unwrap_or_else(|| panic!("no variable {name}")))[0]
}

/// A relay experiment on a `ctf` FOPDT (in deviation variables around 0), started at 20 s.
fn ctf_relay_config(c: &RelayCase, settle_tolerance: f64) -> String {
    format!(
        r#"
[[instance]]
name = "plant"
plugin = "ctf"
params = {{ num = [1.0], den = [{tau}, 1.0], gain = {k}, dead_time = {theta} }}
alias = {{ u = {{ var = "u", delay = 1 }}, y = "y" }}

[[instance]]
name = "tune"
plugin = "autotune"
params = {{ relay_amplitude = {d}, hysteresis = {eps}, tolerance = {settle_tolerance}, max_duration = 5000.0 }}
alias = {{ y = "y", u_in = "u_c", u = "u" }}

[[loop]]
name = "main"
period = "{ts}s"
tasks = ["plant", "tune"]

[variables]
u_c = 0.0

[[schedule]]
at = "20s"
set = {{ "tune.run" = 1 }}
"#,
        tau = c.tau,
        k = c.gain,
        theta = c.theta,
        d = c.d,
        eps = c.eps,
        ts = c.ts,
    )
}

/// Relative distance.
fn off(got: f64, want: f64) -> f64 {
    (got / want - 1.0).abs()
}

/// The relay's result against the model: the simulated experiment of the same sampled loop
/// (the implementation), and the exact crossover within the derived tolerance (the method).
fn check_relay(c: &RelayCase, r: &Report, implementation_tolerance: f64) {
    println!(
        "{}: relay Ku {:.5} Pu {:.3} a {:.5} eps {:.4} | simulated Ku {:.5} Pu {:.3} a {:.5} | DF Ku {:.5} Pu {:.3} | \
         exact Ku {:.5} Pu {:.3} | off exact: Ku {:.2} %, Pu {:.2} % (tolerance {:.1} %, {:.1} %)",
        c.name,
        r.ku,
        r.pu,
        r.amplitude,
        r.hysteresis,
        c.ku_sim,
        c.pu_sim,
        c.a_sim,
        c.ku_df,
        c.pu_df,
        c.ku_exact,
        c.pu_exact,
        100.0 * off(r.ku, c.ku_exact),
        100.0 * off(r.pu, c.pu_exact),
        100.0 * c.tol_ku,
        100.0 * c.tol_pu
    );
    assert!(off(r.ku, c.ku_sim) <= implementation_tolerance, "{}: Ku {} vs simulated {}", c.name, r.ku, c.ku_sim);
    assert!(off(r.pu, c.pu_sim) <= implementation_tolerance, "{}: Pu {} vs simulated {}", c.name, r.pu, c.pu_sim);
    assert!(off(r.ku, c.ku_exact) <= c.tol_ku, "{}: Ku {} vs exact {}", c.name, r.ku, c.ku_exact);
    assert!(off(r.pu, c.pu_exact) <= c.tol_pu, "{}: Pu {} vs exact {}", c.name, r.pu, c.pu_exact);
    // The describing function predicts the same point within the same budget, and the
    // simulated limit cycle's fundamental is the one it predicts within the harmonics' share.
    assert!(off(c.ku_df, c.ku_exact) <= c.tol_ku && off(c.pu_df, c.pu_exact) <= c.tol_pu);
    assert!(off(c.a_sim, c.a_df) <= c.tol_ku, "{}: a {} vs predicted {}", c.name, c.a_sim, c.a_df);
}

#[test]
fn relay_on_an_exact_zoh_fopdt_finds_the_limit_cycle_the_model_predicts() {
    for name in ["ctf_fopdt", "ctf_fopdt_hysteresis"] {
        let c = case(name);
        let dir = tempfile::tempdir().unwrap();
        // Settled to 0.2 %: the cycles must agree that closely before it reports.
        let mut e = engine(&ctf_relay_config(c, 0.002), dir.path());
        e.run(&options(3000.0));
        let r = report(&e, "tune");
        assert_eq!(r.state, PROPOSED, "{name}: {}", r.describe("tune"));
        assert_eq!(r.hysteresis, c.eps);
        // Noise-free, the same sampled loop as the simulation: the limit cycle's period is the
        // same whole number of samples, and a agrees to the settling tolerance.
        check_relay(c, &r, 0.002);
        assert_eq!(r.pu, c.pu_sim, "{name}: the period in whole samples");
        assert!(off(r.amplitude, c.a_sim) <= 0.002, "{name}: a {} vs {}", r.amplitude, c.a_sim);
        assert_eq!(value(&e, "u"), 0.0, "back on u0 = 0");
    }
}

fn shipped(edit: impl Fn(String) -> String) -> String {
    let text = std::fs::read_to_string(workspace_root().join("configs/autotune_csth.toml")).unwrap();
    edit(text)
}

/// The tuned loop's open loop, plant_model · pid_model, as `multicon analyze` computes it.
fn margins(e: &Engine) -> multicon::analysis::LoopAnalysis {
    multicon::analysis::analyze(&e.pool, &["plant_model".to_string(), "pid_model".to_string()]).unwrap()
}

/// configs/autotune_csth.toml with its confirmations: each phase's relay result, the gains
/// applied, and the tuned loop's margins and setpoint step.
#[test]
fn autotune_csth_tunes_thermocouples_1_to_3_and_the_tuned_loops_are_stable() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    let system = build(&shipped(|t| t), dir.path()).unwrap_or_else(|e| panic!("{e}"));
    let mut e = Engine::new(system, Some(&csv)).unwrap();
    let mut confirm = ConfirmEach::new(&["tune=pid".to_string()], &e).unwrap();
    // (relay case, the time its tuned loop's setpoint steps, the end of that phase)
    let phases = [("csth_tc1", 1200.0, 2000.0), ("csth_tc2", 4000.0, 5000.0), ("csth_tc3", 8200.0, 10000.0)];
    for (name, step_at, end) in phases {
        let c = case(name);
        e.run_with(&options(step_at), &mut [&mut confirm as &mut dyn Driver]);
        let r = report(&e, "tune");
        assert_eq!(r.state, PROPOSED, "{name}: {}", r.describe("tune"));
        // The hysteresis came from the noise: 3 σ̂, σ̂ from 9 differences (a relative standard
        // error of 1/√18 = 24 %; 2.5 of them).
        assert!(off(r.noise, c.sigma) < 0.6, "{name}: noise {} vs {}", r.noise, c.sigma);
        assert_eq!(r.hysteresis, 3.0 * r.noise);
        // With the noise, the simulated (noise-free) experiment is a reference to 5 % (the
        // settling tolerance); the exact crossover within the derived bound.
        check_relay(c, &r, 0.05);
        // Confirmed: the pid runs the proposal (Ziegler-Nichols PI, parallel form).
        assert_eq!((value(&e, "pid.kc"), value(&e, "pid.ki"), value(&e, "pid.kd")), (r.kc, r.ki, 0.0));
        assert_eq!(r.kc, 0.45 * r.ku);
        assert!((r.ki - 0.45 * r.ku * 1.2 / r.pu).abs() < 1e-12);
        let m = margins(&e);
        let (gm, pm) = (m.margins.gain.unwrap(), m.margins.phase.unwrap());
        println!(
            "{name}: tuned PI kc {:.4} ki {:.5}: gain margin {:.3} at {:.4} rad/s, phase margin {:.2} deg, delay margin {:.1} s",
            r.kc, r.ki, gm.gain_margin, gm.omega, pm.phase_margin_deg, pm.delay_margin_s
        );
        // Stable, with room: Ziegler-Nichols' PI gain 0.45 K_u alone would leave a gain margin
        // of 1/0.45 = 2.2 at the ultimate frequency, less for the PI's phase lag and for a K_u
        // found up to the tolerance high (measured 1.92-1.96); below 1 the loop is unstable.
        assert!(gm.gain_margin > 1.2 && pm.phase_margin_deg > 10.0, "{name}: {}", m.report());
        assert!(m.margins.min_delay_margin_s().is_some_and(|d| d > 0.0));
        e.run_with(&options(end), &mut [&mut confirm as &mut dyn Driver]);
    }
    let run = Csv::read(&csv);
    // Each tuned loop's setpoint step settles: the error over the last 400 s of its phase is
    // within the noise (0.02 °C) and a small residual.
    let (t, y, sp) = (run.column("t"), run.column("y"), run.column("sp"));
    for (_, step_at, end) in phases {
        let tail: Vec<f64> = (0..t.len()).filter(|&i| t[i] > end - 400.0 && t[i] < end).map(|i| y[i] - sp[i]).collect();
        let rms = (tail.iter().map(|e| e * e).sum::<f64>() / tail.len() as f64).sqrt();
        println!("after the step at {step_at} s: error RMS {rms:.4} degC in the last 400 s");
        assert!(rms < 0.06, "the tuned loop after the step at {step_at} s has not settled: RMS {rms}");
    }
}

/// The same config without noise and with the reference's hysteresis: the relay must find the
/// simulated experiment's limit cycle exactly (its period in whole samples, a to the settling
/// tolerance).
#[test]
fn autotune_csth_without_noise_finds_the_simulated_limit_cycles() {
    let config = shipped(|t| {
        t.replace("noise_std = 0.02", "noise_std = 0.0")
            .replace("relay_amplitude = 5.0,", "relay_amplitude = 5.0, hysteresis = 0.06, tolerance = 0.002,")
    });
    let dir = tempfile::tempdir().unwrap();
    let mut e = engine(&config, dir.path());
    let mut confirm = ConfirmEach::new(&["tune=pid".to_string()], &e).unwrap();
    for (name, at) in [("csth_tc1", 1200.0), ("csth_tc2", 3800.0), ("csth_tc3", 8000.0)] {
        e.run_with(&options(at), &mut [&mut confirm as &mut dyn Driver]);
        let c = case(name);
        let r = report(&e, "tune");
        assert_eq!(r.state, PROPOSED, "{name}: {}", r.describe("tune"));
        check_relay(c, &r, 0.002);
        assert_eq!(r.pu, c.pu_sim, "{name}");
    }
}

/// A FOPDT response y0 + K·step·(1 − e^{−(t−θ)/τ}) sampled at the loop's instants: its
/// sensitivities to (y0, K, τ, θ), for the standard errors of a least-squares fit.
fn standard_errors(k: f64, tau: f64, theta: f64, step: f64, ts: f64, samples: usize, sigma: f64) -> [f64; 4] {
    let rows: Vec<[f64; 4]> = (0..samples)
        .map(|i| {
            let t = i as f64 * ts;
            if t <= theta {
                return [1.0, 0.0, 0.0, 0.0];
            }
            let x = (-(t - theta) / tau).exp();
            [1.0, step * (1.0 - x), -k * step * x * (t - theta) / (tau * tau), -k * step * x / tau]
        })
        .collect();
    // (JᵀJ)⁻¹ by Gauss-Jordan on [JᵀJ | I].
    let mut a = [[0.0; 8]; 4];
    for r in &rows {
        for i in 0..4 {
            for j in 0..4 {
                a[i][j] += r[i] * r[j];
            }
        }
    }
    for (i, row) in a.iter_mut().enumerate() {
        row[4 + i] = 1.0;
    }
    for col in 0..4 {
        let pivot = (col..4).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs())).unwrap();
        a.swap(col, pivot);
        let p = a[col][col];
        a[col].iter_mut().for_each(|v| *v /= p);
        for r in 0..4 {
            if r != col {
                let f = a[r][col];
                let pivot_row = a[col];
                a[r].iter_mut().zip(pivot_row).for_each(|(v, pv)| *v -= f * pv);
            }
        }
    }
    [0, 1, 2, 3].map(|i| sigma * a[i][4 + i].sqrt())
}

#[test]
fn step_test_fits_the_fopdt_of_the_ctf_plant_exactly_and_of_the_noisy_csth_within_its_standard_errors() {
    // ctf: exact samples of the continuous response, so the fit returns the model.
    let c = case("ctf_fopdt");
    let config = ctf_relay_config(c, 0.05)
        .replace(r#"set = { "tune.run" = 1 }"#, r#"set = { "tune.run" = 2 }"#)
        .replace("relay_amplitude = 1", "step_size = 1.0, rule = 2, relay_amplitude = 1");
    let dir = tempfile::tempdir().unwrap();
    let mut e = engine(&config, dir.path());
    e.run(&options(3000.0));
    let r = report(&e, "tune");
    assert_eq!(r.state, PROPOSED, "{}", r.describe("tune"));
    println!("ctf step: K {} tau {} theta {}", r.gain, r.time_constant, r.dead_time);
    assert!(off(r.gain, c.gain) < 1e-6 && off(r.time_constant, c.tau) < 1e-6 && off(r.dead_time, c.theta) < 1e-6);

    // The CSTH, thermocouple 2 (K 0.76, τ 70 s, θ 46 s), noise 0.02 °C, a 5 % step from manual.
    let config = shipped(|t| {
        let start = t.find("[[schedule]]").unwrap();
        format!(
            "{}{}",
            &t[..start].replace(
                "initial = 1.0, step_times = [2000.0, 5000.0]",
                "initial = 2.0, step_times = [9000.0, 9500.0]"
            ),
            "[[schedule]]\nat = \"400s\"\nset = { \"tune.run\" = 2, \"tune.step_size\" = 5.0, \"tune.rule\" = 2 }\n"
        )
    });
    let csv = dir.path().join("step.csv");
    let system = build(&config, dir.path()).unwrap_or_else(|e| panic!("{e}"));
    let mut e = Engine::new(system, Some(&csv)).unwrap();
    e.run(&options(3000.0));
    let r = report(&e, "tune");
    assert_eq!(r.state, PROPOSED, "{}", r.describe("tune"));
    // How long the step lasted: the samples in the step state, from the historian.
    let state = Csv::read(&csv).column("tune.state");
    let samples = state.iter().filter(|&&s| s == 3.0).count() + 1;
    let se = standard_errors(0.76, 70.0, 46.0, 5.0, 8.0, samples, 0.02);
    println!(
        "csth step ({samples} samples): K {:.5} tau {:.3} theta {:.3}; standard errors K {:.5} tau {:.3} theta {:.3}",
        r.gain, r.time_constant, r.dead_time, se[1], se[2], se[3]
    );
    // Within 4 standard errors (a 6e-5 chance each, were the estimator unbiased and Gaussian).
    assert!((r.gain - 0.76).abs() < 4.0 * se[1], "K {}", r.gain);
    assert!((r.time_constant - 70.0).abs() < 4.0 * se[2], "tau {}", r.time_constant);
    assert!((r.dead_time - 46.0).abs() < 4.0 * se[3], "theta {}", r.dead_time);
}

#[test]
fn an_aborted_experiment_leaves_the_loop_where_it_was() {
    // The shipped loop, a band of 0.3 degC: the relay's 0.55 degC swing on thermocouple 1 trips it.
    let config = shipped(|t| t.replace("band = 5.0", "band = 0.3"));
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("abort.csv");
    let system = build(&config, dir.path()).unwrap_or_else(|e| panic!("{e}"));
    let mut e = Engine::new(system, Some(&csv)).unwrap();
    let before = (value(&e, "pid.kc"), value(&e, "pid.ki"));
    e.run(&options(1000.0));
    let r = report(&e, "tune");
    assert_eq!(r.state, 5.0, "aborted: {}", r.describe("tune"));
    let run = Csv::read(&csv);
    let (t, valve, mode, state) =
        (run.column("t"), run.column("valve"), run.column("main.mode"), run.column("tune.state"));
    let start = (0..t.len()).find(|&i| state[i] == 1.0).unwrap();
    let aborted = (0..t.len()).find(|&i| state[i] == 5.0).unwrap();
    // u0 is the valve the loop had when the experiment started; it is written back at the abort.
    assert_eq!(valve[aborted], valve[start - 1], "the valve goes back to where it was");
    assert!(mode.iter().all(|&m| m == 1.0), "the loop stayed in auto");
    assert_eq!((value(&e, "pid.kc"), value(&e, "pid.ki")), before, "no gains changed");
    // After it, the pid carries on from there: one increment at a time, no bump.
    let steps: Vec<f64> = (aborted..aborted + 10).map(|i| (valve[i + 1] - valve[i]).abs()).collect();
    assert!(steps.iter().all(|&s| s < 0.5), "valve steps after the abort: {steps:?}");
    assert!(r.kc == 0.0 && r.ki == 0.0, "nothing proposed");
}

fn host_config(port: u16) -> String {
    format!(
        r#"
[system]
name = "tuning"

[run]
clock = "realtime"

[zenoh]
host = "bench"
listen = ["{}"]

[[instance]]
name = "plant"
plugin = "ctf"
params = {{ num = [1.0], den = [2.0, 1.0], gain = 1.5, dead_time = 0.4 }}
alias = {{ u = {{ var = "u", delay = 1 }}, y = "y" }}

[[instance]]
name = "pid"
plugin = "pid"
params = {{ kc = 0.3, ki = 0.2, track = true }}
alias = {{ sp = "sp", y = "y", u = "u_pid", u_track = {{ var = "tune.u_track", delay = 1 }} }}

[[instance]]
name = "tune"
plugin = "autotune"
params = {{ relay_amplitude = 0.5, max_duration = 60.0 }}
alias = {{ y = "y", u_in = "u_pid", u = "u" }}

[[loop]]
name = "main"
period = "50ms"
tasks = ["plant", "pid", "tune"]

[variables]
sp = 0.0

[[historian]]
file = "tuning.csv"
loop = "main"
variables = ["pid.kc", "pid.ki", "tune.state", "u"]
"#,
        endpoint(port)
    )
}

#[test]
fn autotune_command_starts_watches_confirms_and_aborts_on_a_running_host() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let at = endpoint(port);
    let host = Host::start(dir.path(), "bench", &host_config(port));
    host.wait_for_log("zenoh: peer", Duration::from_secs(20));
    let run = |args: &[&str]| {
        let mut all = vec!["autotune"];
        all.extend(args);
        all.extend(["--connect", &at]);
        operator(&all)
    };
    let out = run(&["confirm", "tune", "--pid", "pid"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("tune proposes nothing (it is idle)"), "{}", text(&out.stderr));

    let out = run(&["start", "tune", "band", "3", "--wait", "60s"]);
    assert!(out.status.success(), "{}\n{}", text(&out.stderr), text(&out.stdout));
    let printed = text(&out.stdout);
    assert!(printed.contains("set tune.band = 3, tune.run = 1"), "{printed}");
    assert!(printed.contains("tune: proposed; relay: Ku = "), "{printed}");
    let out = run(&["confirm", "tune", "--pid", "pid"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let printed = text(&out.stdout);
    let kc: f64 = printed.split("proposed kc = ").nth(1).unwrap().split(',').next().unwrap().parse().unwrap();
    assert!(printed.contains("set pid.kc = "), "{printed}");
    wait_until(Duration::from_secs(10), "the confirmed kc in the historian", || {
        last_row(&dir.path().join("tuning.csv")).is_some_and(|row| (row[1] - kc).abs() < 1e-5 * kc)
    });
    assert!(host.stderr().contains("autotune: relay d = 0.5"), "the result is logged:\n{}", host.stderr());

    // A second experiment, aborted: back to idle output, state aborted.
    let out = run(&["start", "tune", "--experiment", "step", "step_size", "0.5"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    std::thread::sleep(Duration::from_millis(800));
    let out = run(&["abort", "tune"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    wait_until(Duration::from_secs(10), "state aborted", || {
        last_row(&dir.path().join("tuning.csv")).is_some_and(|row| row[3] == 5.0)
    });
    let status = run(&["status", "tune"]);
    assert!(text(&status.stdout).contains("tune: aborted"), "{}", text(&status.stdout));
    assert!(host.stderr().contains("stopped by the operator (run = 0)"), "{}", host.stderr());
}

#[test]
fn multicon_run_confirm_tuning_applies_each_proposal_and_refuses_a_bad_pair() {
    let dir = tempfile::tempdir().unwrap();
    let config = workspace_root().join("configs/autotune_csth.toml");
    let run = |extra: &[&str]| {
        std::process::Command::new(multicon_tests::multicon_bin())
            .arg("run")
            .arg(&config)
            .args(["--csv", "run.csv"])
            .args(extra)
            .current_dir(dir.path())
            .env_remove("RUST_LOG")
            .output()
            .unwrap()
    };
    let out = run(&["--confirm-tuning", "tune"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("--confirm-tuning takes TUNE=PID"), "{}", text(&out.stderr));
    let out = run(&["--confirm-tuning", "nosuch=pid"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("no value for nosuch.state"), "{}", text(&out.stderr));

    // Without the flag: proposed and logged, never applied.
    let out = run(&[]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(text(&out.stderr).matches("proposed Ziegler-Nichols PI").count(), 3, "{}", text(&out.stderr));
    let kc = Csv::read(&dir.path().join("run.csv")).column("pid.kc");
    assert!(kc.iter().all(|&k| k == 1.0), "the gains stay as configured without confirmation");
    // With it: each of the three proposals is applied when it is made.
    let out = run(&["--confirm-tuning", "tune=pid"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let log = text(&out.stderr);
    assert_eq!(log.matches("confirmed (--confirm-tuning): set pid.kc = ").count(), 3, "{log}");
    let csv = Csv::read(&dir.path().join("run.csv"));
    let (kc, proposed) = (csv.column("pid.kc"), csv.column("tune.kc"));
    let mut distinct: Vec<f64> = kc.clone();
    distinct.dedup();
    assert_eq!(distinct.len(), 4, "the configured kc and three tuned ones: {distinct:?}");
    assert_eq!(kc.last(), proposed.last(), "the last proposal runs at the end");
}
