//! The `rls` ACT in the real host, loaded through the ABI: the shipped identification of the
//! stirred-tank heater (configs/identify_csth.toml) against the plant's exact ZOH model
//! (`csth.model`), with and without measurement noise, and the fault protocol in a run.

use crate::scenarios::{run_config, run_shipped};
use multicon_tests::Csv;

/// Run configs/identify_csth.toml after `edit`; its historian read back.
fn identify(edit: impl Fn(String) -> String) -> Csv {
    run_shipped("identify_csth", edit)
}

fn last(csv: &Csv, column: &str) -> f64 {
    *csv.column(column).last().expect("rows")
}

/// The thermocouple-1 model the plant publishes: y = z^-2 b/(1 + a z^-1) U.
fn plant_model(csv: &Csv) -> (f64, f64) {
    assert_eq!((last(csv, "plant.model.num[0]"), last(csv, "plant.model.num[1]")), (0.0, 0.0));
    (last(csv, "plant.model.den[1]"), last(csv, "plant.model.num[2]"))
}

/// The bound on the prior's pull in a noise-free run: θ̂ − θ = P(t) Π λ P0^-1 (θ0 − θ), so
/// |θ̂ − θ| ≤ ‖P(t)‖ |θ0 − θ|/p0 ≤ trace P(t) |θ0 − θ|/p0 (Π λ ≤ 1, P0 = p0 I = 10 I).
fn prior_bound(trace: f64, theta0: &[f64], theta: &[f64]) -> f64 {
    let distance = theta0.iter().zip(theta).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    trace * distance / 10.0
}

#[test]
fn rls_identifies_the_noise_free_csth_to_its_exact_zoh_model() {
    let csv = identify(|t| {
        t.replace("noise_std = 0.02", "noise_std = 0.0").replace("flow_noise_std = 0.05", "flow_noise_std = 0.0")
    });
    let (a, b) = plant_model(&csv);
    assert!((a + (-8.0f64 / 70.0).exp()).abs() < 1e-12 && (b - 0.76 * (1.0 + a)).abs() < 1e-12, "csth.model {a} {b}");
    let (a_hat, b_hat) = (last(&csv, "rls.a[0]"), last(&csv, "rls.b[0]"));
    let bound = prior_bound(last(&csv, "rls.trace"), &[-0.5, 0.2], &[a, b]);
    eprintln!("rls: a {a_hat} b {b_hat} against {a} {b}; prior bound {bound:e}");
    assert!((a_hat - a).abs() <= bound && (b_hat - b).abs() <= bound, "a {a_hat} b {b_hat}, bound {bound:e}");
    // The model output is z^-(d+1) B/A at the loop's period: the plant's model, estimated.
    assert_eq!(
        ["num[0]", "num[1]", "num[2]", "den[0]", "den[1]", "ts"].map(|c| last(&csv, &format!("rls.model.{c}"))),
        [0.0, 0.0, b_hat, 1.0, a_hat, 8.0]
    );
    // The inlet flow as the measured disturbance: the energy balance gives dT/dF = -(T0 -
    // Tin)/F0 = -0.6 °C per cm3/s at the nominal flow with the tank's time constant and dead
    // time, c1 = -0.6 (1 + a). The balance is bilinear (F multiplies T), so a flow ±2 cm3/s off
    // the nominal 50 changes the gain and time constant by up to 4 %: the linear model's c is
    // good to |c| × 0.04 beyond the prior's pull.
    let c = -0.6 * (1.0 + a);
    let (a_ff, b_ff, c_ff) = (last(&csv, "rls_ff.a[0]"), last(&csv, "rls_ff.b[0]"), last(&csv, "rls_ff.c[0]"));
    let bound_ff = prior_bound(last(&csv, "rls_ff.trace"), &[-0.5, 0.2, 0.0], &[a, b, c]) + c.abs() * 0.04;
    eprintln!("rls_ff: a {a_ff} b {b_ff} c {c_ff} against {a} {b} {c}; bound {bound_ff:e}");
    for (est, truth) in [(a_ff, a), (b_ff, b), (c_ff, c)] {
        assert!((est - truth).abs() <= bound_ff, "{est} vs {truth}, bound {bound_ff:e}");
    }
}

#[test]
fn rls_identifies_the_noisy_csth_within_the_estimators_own_uncertainty() {
    // Thermocouple noise 0.02 °C. The regression noise w (the Δ-filtered noise through A) is
    // what `error` shows once the model fits; in normalised coordinates it is w/n with n ≥ 1,
    // so cov(θ̂) ≤ σ_w² P and P_ii ≤ trace P: 4 σ_w √trace bounds each parameter's spread,
    // plus the prior's pull. Least squares is also biased by the noise in the regressor (errors
    // in variables): R^-1 E[φ w] = R^-1 [σ² (1 − 2a), 0], about 0.008 on a for this run, a
    // third of the bound.
    let csv = identify(|t| t);
    let (a, b) = plant_model(&csv);
    let errors = csv.column("rls.error");
    let half = &errors[errors.len() / 2..];
    let sigma_w = (half.iter().map(|e| e * e).sum::<f64>() / half.len() as f64).sqrt();
    // (1 − z^-1)(1 + a z^-1) of white noise 0.02: 0.02 √(1 + (1 − a)² + a²) = 0.046.
    let expected_w = 0.02 * (1.0 + (1.0 - a).powi(2) + a * a).sqrt();
    assert!((sigma_w / expected_w - 1.0).abs() < 0.1, "the error is the noise: {sigma_w} vs {expected_w}");
    let trace = last(&csv, "rls.trace");
    let bound = 4.0 * sigma_w * trace.sqrt() + prior_bound(trace, &[-0.5, 0.2], &[a, b]);
    let (a_hat, b_hat) = (last(&csv, "rls.a[0]"), last(&csv, "rls.b[0]"));
    eprintln!("noisy rls: a {a_hat} b {b_hat} against {a} {b}; bound {bound:e}");
    assert!((a_hat - a).abs() <= bound && (b_hat - b).abs() <= bound);
    assert!(csv.column("rls.fault").iter().all(|f| *f == 0.0));
    assert!(
        csv.column("rls.lambda").iter().all(|l| *l > 0.99 && *l <= 1.0),
        "Ydstie: errors of noise size forget little"
    );
}

#[test]
fn a_covariance_fault_in_a_run_freezes_the_estimate_and_the_operators_auto_restarts_from_p0() {
    // Constant λ = 0.9 with every protection off and no excitation: trace 20/0.9^k passes
    // trace_fault = 1e6 at the 103rd update: tick 104, the updates starting after a warm-up of 2
    // ticks (d + nb = 2 for d = 1, nb = 1, docs/estimation.md). The scheduled
    // `mode main = auto` at 1200 s (tick 150) is the operator's: it clears the fault, P = P0.
    let config = r#"
[system]
name = "rls_fault"
[run]
duration = "1600s"
[[instance]]
name = "plant"
plugin = "csth"
alias = { valve = { var = "valve", delay = 1 }, temperature = "y" }
[[instance]]
name = "rls"
plugin = "rls"
params = { delay = 1, forgetting = 0, lambda_constant = 0.9, trace_max = 0, trace_fault = 1e6, dead_zone_on = false, normalize = false }
alias = { u = "plant.valve_applied", y = "y" }
[variables]
valve = 50.0
[[loop]]
name = "main"
period = "8s"
tasks = ["plant", "rls"]
[[schedule]]
at = "1200s"
mode = { main = "auto" }
[[historian]]
file = "run.csv"
loop = "main"
variables = ["rls.fault", "rls.trace", "rls.theta", "rls.estimating"]
"#;
    // No task faults (run_config checks): the estimator's fault is its output.
    let csv = run_config(config, "rls_fault");
    let fault = csv.column("rls.fault");
    let first = fault.iter().position(|f| *f == 1.0).expect("the trace passed trace_fault");
    assert_eq!(first, 2 + 103 - 1);
    assert!(fault[first..150].iter().all(|f| *f == 1.0), "latched");
    assert!(csv.column("rls.estimating")[first..150].iter().all(|f| *f == 0.0));
    let theta0 = csv.column("rls.theta[0]");
    assert!(theta0[first..150].iter().all(|t| *t == theta0[first]), "frozen");
    assert_eq!(fault[150], 0.0, "auto cleared it");
    // P0 = 10 I (trace 20), then one update with λ = 0.9 by the end of tick 150.
    let trace = csv.column("rls.trace");
    assert!((trace[150] - 20.0 / 0.9).abs() < 1e-9, "restarted from P0: {}", trace[150]);
}
