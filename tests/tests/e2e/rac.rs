//! The RAC scenarios of thesis Tables 3.1 and 3.2 (configs/rac_*.toml), run on simulated time
//! through the real plugins, against what the thesis concludes from them. Measured values are
//! printed (`--nocapture`) and quoted in the comments; each threshold says why it sits where it
//! does. Where a printed setting does not do what the thesis says, the test asserts what it does
//! and docs/thesis-notes.md says why.

use crate::scenarios::{as_is, error, iae, rms, run_shipped};
use multicon_tests::Csv;

/// The samples of each setpoint half of `len` samples, from sample `from`.
fn halves(n: usize, len: usize, from: usize) -> impl Iterator<Item = std::ops::Range<usize>> {
    (from / len..n / len).map(move |h| h * len..(h + 1) * len)
}

/// The largest |e| over the last `tail` samples of each half: what is left when the setpoint
/// next moves.
fn settled_error(e: &[f64], len: usize, from: usize, tail: usize) -> f64 {
    halves(e.len(), len, from)
        .map(|r| e[r.end - tail..r.end].iter().map(|v| v.abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max)
}

fn fraction(x: &[f64], pred: impl Fn(f64) -> bool) -> f64 {
    x.iter().filter(|&&v| pred(v)).count() as f64 / x.len() as f64
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// Overshoot past the setpoint after each setpoint step, over the step's size, worst half.
fn overshoot(csv: &Csv, y: &str, len: usize, from: usize) -> f64 {
    let (y, sp) = (csv.column(y), csv.column("sp"));
    halves(y.len(), len, from)
        .filter(|r| r.start > 0)
        .map(|r| {
            let step = sp[r.start] - sp[r.start - 1];
            r.clone().map(|k| (y[k] - sp[k]) * step.signum() / step.abs()).fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

/// Sum of |ΔU|: how hard the actuator works.
fn travel(u: &[f64]) -> f64 {
    u.windows(2).map(|w| (w[1] - w[0]).abs()).sum()
}

// ---------------------------------------------------------------------------------------------
// Figs. 3.4, 3.5, 3.7: the integrator in the predictor.

#[test]
fn rac_the_predictor_s_integrator_tracks_without_offset_while_the_dead_zone_freezes_the_estimate() {
    let csv = run_shipped("rac_deadzone", as_is);
    // 100-sample halves; from the second on the estimate has had one setpoint change to learn.
    let (len, from) = (100, 100);
    let settled = |tag: &str| settled_error(&error(&csv, &format!("y_{tag}"), "sp"), len, from, 10);
    let frozen = |tag: &str| mean(&csv.column(&format!("rac_{tag}.in_dead_zone"))[500..]);
    let (i, o, n) = (settled("i"), settled("o"), settled("n"));
    eprintln!(
        "rac_deadzone: settled error {i:.3e} (modified RAC), {o:.3e} (no integrator), {n:.3e} (no integrator, no dead-zone); \
         frozen {:.2}, {:.2}, {:.2}",
        frozen("i"),
        frozen("o"),
        frozen("n")
    );
    // Fig. 3.7: "the control variable tracks the setpoint exactly even when a dead-zone is used".
    // Noise-free, so "exactly" is rounding: measured 3.8e-13. And the estimate is frozen: no
    // update in the last 500 samples (measured 1.00).
    assert!(i < 1e-9, "{i}");
    assert!(frozen("i") > 0.99);
    // Fig. 3.4: without the integrator the frozen estimate's prediction bias is an offset: measured
    // 0.0142 on a setpoint of 1, the same at every setpoint change (the estimate does not move:
    // frozen 1.00). Bound: ten times below what is measured, far above rounding.
    assert!(o > 1.4e-3 && frozen("o") > 0.99, "{o}");
    // Fig. 3.5: without the dead-zone the estimator goes on and removes the bias: measured 8e-16,
    // updating in most samples (frozen 0.05).
    assert!(n < 1e-9 && frozen("n") < 0.2, "{n}");
}

// ---------------------------------------------------------------------------------------------
// Table 3.1 runs 3-5, 7, 8: delay underestimated by 3 samples.

#[test]
fn rac_under_delay_mismatch_q_0_collapses_g0_and_q_5_delta_tracks() {
    let csv = run_shipped("rac_delay", as_is);
    let (len, from) = (200, 200);
    let e = |tag: &str| error(&csv, &format!("y_{tag}"), "sp");
    let g0 = |tag: &str| csv.column(&format!("rac_{tag}.g0"));
    let u = |tag: &str| csv.column(&format!("u_{tag}"));
    let late = 1000..2000;

    // Fig. 3.9, Q = 0: "g0 monotonically converges to a very small value" and the loop "blows up".
    // Here g0 reaches the estimator's guard (g0_min = 1e-4), which keeps the law computable; the
    // output limits (+-10) keep the blow-up finite: the actuator sits on them (99 % of the second
    // half, measured) and the error RMS is 7.0 on a +-1 setpoint, against 0.75 with Q = 5 Delta.
    let g0_min = g0("q0")[20..].iter().cloned().fold(f64::INFINITY, f64::min);
    let at_limits = fraction(&u("q0")[late.clone()], |v| v.abs() == 10.0);
    let (rms_q0, rms_q5) = (rms(&e("q0")[late.clone()]), rms(&e("q5")[late.clone()]));
    eprintln!(
        "rac_delay, Q = 0: smallest g0 {g0_min:.2e}, at the limits {at_limits:.2}, error RMS {rms_q0:.2} (Q = 5Δ: {rms_q5:.2})"
    );
    assert!(g0_min <= 1.0001e-4, "g0 falls to the guard: {g0_min}");
    assert!(at_limits > 0.2 && rms_q0 > 5.0 * rms_q5, "{at_limits} {rms_q0}");

    // Fig. 3.11, Q = 5 Delta (the locus threshold is 4.38): "stable if not slightly oscillatory",
    // g0 "fairly large compared with Fig. 3.9" (measured 4.9 at the end). Integral-only control
    // is slow: the error left when the setpoint next moves is at most 0.065 (measured) of the
    // step of 2; bound 0.15.
    let settled_q5 = settled_error(&e("q5"), len, from, 1);
    eprintln!("rac_delay, Q = 5Δ: settled error {settled_q5:.3}, final g0 {:.2}", g0("q5")[1999]);
    assert!(settled_q5 < 0.15 && g0("q5")[1999] > 3.0);
    assert!(u("q5")[20..].iter().all(|v| v.abs() < 2.5), "never near the limits");

    // Fig. 3.12, the inverse-PI Q = 5 Delta/(1 - 0.7 z^-1): "the performance is very much
    // improved". It settles exactly (measured 6e-13, noise-free); its IAE is 97 against 555.
    let settled_pi5 = settled_error(&e("pi5"), len, from, 1);
    let (iae_q5, iae_pi5) = (iae(&e("q5")[late.clone()]), iae(&e("pi5")[late.clone()]));
    eprintln!("rac_delay, inverse PI: settled error {settled_pi5:.2e}, IAE {iae_pi5:.1} (Q = 5Δ: {iae_q5:.1})");
    assert!(settled_pi5 < 1e-6 && iae_pi5 < 0.75 * iae_q5);

    // Fig. 3.14, lambda = 3: "the g0 parameter converges to a smaller number": measured 2.99 against
    // 5.04 at lambda = 5.
    let (g0_pi3, g0_pi5) = (mean(&g0("pi3")[late.clone()]), mean(&g0("pi5")[late.clone()]));
    assert!(g0_pi3 < 0.7 * g0_pi5, "{g0_pi3} {g0_pi5}");

    // Fig. 3.15, P = 5(1 - 0.8 z^-1) with the same Q: "the control is tighter, overshoot is less"
    // (1/P places the closed-loop pole at 0.8): measured overshoot 0.2 % against 15 %, for twice
    // the actuator travel (14.4 against 7.4): tighter control costs activity.
    let (over_pi3, over_lead) = (overshoot(&csv, "y_pi3", len, from), overshoot(&csv, "y_lead", len, from));
    let (travel_pi3, travel_lead) = (travel(&u("pi3")[late.clone()]), travel(&u("lead")[late.clone()]));
    eprintln!(
        "rac_delay, lead P: overshoot {over_lead:.3} (P = 1: {over_pi3:.3}), actuator travel {travel_lead:.1} (P = 1: {travel_pi3:.1}), g0 {:.1}",
        mean(&g0("lead")[late.clone()])
    );
    assert!(over_lead < over_pi3, "{over_lead} {over_pi3}");
}

// ---------------------------------------------------------------------------------------------
// Table 3.1 run 6: model II, non-minimum phase.

#[test]
fn rac_on_the_non_minimum_phase_model_needs_lambda_above_the_locus_threshold() {
    let csv = run_shipped("rac_model2", as_is);
    let (len, from) = (300, 300);
    let e = |tag: &str| error(&csv, &format!("y_{tag}"), "sp");
    let late = 1500..3000;
    // Q = 5 Delta as printed: lambda = 5 is below the threshold 6.209, one augmented zero sits at
    // |z| = 1.009, and the loop goes unstable into the output limits (error RMS 7 on a +-1
    // setpoint, measured).
    let u_q5 = csv.column("u_q5");
    let at_limits = fraction(&u_q5[late.clone()], |v| v.abs() == 10.0);
    let rms_q5 = rms(&e("q5")[late.clone()]);
    // Q = 7 Delta: "the output responses are sluggish but stable": bounded by 2.7 (measured 2.6,
    // a setpoint step of 2 and some overshoot), never near the limits (measured |U| <= 2.8).
    let worst_q7 = e("q7")[from..].iter().map(|v| v.abs()).fold(0.0, f64::max);
    let u_q7 = csv.column("u_q7")[20..].iter().map(|v| v.abs()).fold(0.0, f64::max);
    // "The responses can again be improved by using an inverse PI equivalent Q": settles within
    // each half to 1e-4 (measured 1.8e-5: the estimate still moves a little).
    let settled_pi5 = settled_error(&e("pi5"), len, from, 1);
    eprintln!(
        "rac_model2: Q = 5Δ at the limits {at_limits:.2}, error RMS {rms_q5:.2}; Q = 7Δ worst error {worst_q7:.2}, |U| <= {u_q7:.2}; \
         inverse PI settled {settled_pi5:.1e}"
    );
    assert!(at_limits > 0.2 && rms_q5 > 3.0, "{at_limits} {rms_q5}");
    assert!(worst_q7 < 3.0 && u_q7 < 5.0, "{worst_q7} {u_q7}");
    assert!(settled_pi5 < 1e-4, "{settled_pi5}");
}

// ---------------------------------------------------------------------------------------------
// Table 3.2: the stirred tank heater, thermocouple 3, d^ = 5.

#[test]
fn rac_on_the_heater_q_weightings_whose_augmented_zeros_are_stable_track_and_the_others_do_not() {
    let csv = run_shipped("rac_csth", as_is);
    let (len, from) = (60, 120);
    let e = |tag: &str| error(&csv, &format!("y_{tag}"), "sp");
    let valve = |tag: &str| csv.column(&format!("valve_{tag}"));
    let late = 300..600;
    let rms_late = |tag: &str| rms(&e(tag)[late.clone()]);
    let saturated = |tag: &str| fraction(&valve(tag)[late.clone()], |v| v == 0.0 || v == 100.0);
    for tag in ["r1", "r2", "r3", "r4", "r5"] {
        eprintln!(
            "rac_csth {tag}: error RMS {:.2} degC, settled {:.2} degC, valve at a limit {:.2}, final g0 {:.2}",
            rms_late(tag),
            settled_error(&e(tag), len, from, 5),
            saturated(tag),
            csv.column(&format!("rac_{tag}.g0"))[599]
        );
    }
    // Run 1, thermocouple 2 (no mismatch), Q = 0: controls, but "the control action is too
    // vigorous": the valve swings over most of its range (measured up to 100 %, from 50 %).
    let swing = valve("r1")[from..].iter().cloned().fold(0.0, f64::max);
    assert!(rms_late("r1") < 2.0 && swing > 75.0, "{} {swing}", rms_late("r1"));
    // Runs 3 and 5: the augmented zeros are stable (locus thresholds 0.33 for Qd = 1 - 0.7 z^-1),
    // and the loop tracks the 3 degC steps: settled within 0.5 degC (measured 0.17 and 0.30; the
    // noise is 0.02) without touching the valve limits.
    for tag in ["r3", "r5"] {
        assert!(settled_error(&e(tag), len, from, 5) < 0.5, "{tag}");
        assert_eq!(saturated(tag), 0.0, "{tag}");
    }
    // Runs 2 and 4 as printed: lambda = 0.5 and 0.95/1.5 are below their thresholds (1.97 and
    // 2.20 on this plant): the loop oscillates between the valve limits (measured error RMS 10
    // and 12 degC against 1.5 for run 3).
    for tag in ["r2", "r4"] {
        assert!(rms_late(tag) > 3.0 * rms_late("r3") && saturated(tag) > 0.1, "{tag}");
    }
}

#[test]
fn rac_on_the_heater_tuned_on_line_rejects_the_inlet_flow_steps() {
    let csv = run_shipped("rac_csth_regulatory", as_is);
    let (y, sp, p0) = (csv.column("y"), csv.column("sp"), csv.column("rac.p_num[0]"));
    // The schedule's atomic set took: P's numerator is 3(1 - 0.66 z^-1) from period 200.
    assert!(p0[..200].iter().all(|&v| v == 1.0) && p0[200..].iter().all(|&v| v == 3.0));
    // P(1) = 1.02: the law holds Z = P(1) y on the setpoint, so y settles at sp/1.02 (0.75 degC
    // below 38): measured mean 37.26 over periods 280-300 against 38/1.02 = 37.25; the 0.1 degC
    // bound is five noise standard deviations.
    let p1 = 3.0 * (1.0 - 0.66);
    let settled = mean(&y[280..300]);
    eprintln!("rac_csth_regulatory: settled at {settled:.3} degC for a setpoint of {}", sp[290]);
    assert!((settled - sp[290] / p1).abs() < 0.1, "{settled}");
    // Inlet flow up 29 % at period 300: the tank cools by 6.4 degC at worst (measured, period 320);
    // by period 350 the controller has taken back more than half of it (measured 71 %).
    let worst = y[300..350].iter().cloned().fold(f64::INFINITY, f64::min);
    let recovered = (y[349] - worst) / (settled - worst);
    eprintln!(
        "rac_csth_regulatory: flow step: down to {worst:.2} degC, {:.0} % recovered by period 350",
        100.0 * recovered
    );
    assert!(settled - worst > 3.0 && recovered > 0.5, "{worst} {recovered}");
    // Flow back at 350: back within 0.5 degC of where it settled by period 440 (measured 0.10).
    assert!(y[430..450].iter().all(|v| (v - settled).abs() < 0.5), "{:?}", &y[430..450]);
}

// ---------------------------------------------------------------------------------------------
// `multicon locus`: section 3.4's examples and Fig. 3.10 from the command line.

#[allow(dead_code, clippy::approx_constant, clippy::excessive_precision)]
mod locus_reference {
    include!("../../../sdk/control/tests/reference/locus_reference.rs");
}

#[test]
fn rac_locus_command_prints_the_threshold_and_draws_the_locus() {
    let dir = tempfile::tempdir().expect("temp dir");
    let png = dir.path().join("fig3_10.png");
    let output = std::process::Command::new(multicon_tests::multicon_bin())
        .args(["locus", "--num", "0.31265,0.19336,0.0029163", "--den", "1,-0.75916,0.013708,-0.0000914"])
        .args(["--delay", "3", "--model-delay", "0", "--lambda", "1:6:0.01", "--png"])
        .arg(&png)
        .output()
        .expect("run multicon");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}{}", String::from_utf8_lossy(&output.stderr));
    // The threshold line against numpy/brentq (make_locus_reference.py), to the 12 digits printed.
    let line = stdout.lines().find(|l| l.starts_with("threshold:")).expect("a threshold line");
    let printed: f64 = line.split("λ > ").nth(1).and_then(|r| r.split(' ').next()).unwrap().parse().unwrap();
    let case = locus_reference::LOCUS.iter().find(|c| c.name == "fig_3_10_rohrs_model_i_3_samples").unwrap();
    assert!((printed - case.threshold).abs() < 1e-9, "{printed} vs {}", case.threshold);
    // A PNG of 1200 x 600 pixels (its IHDR chunk), not empty.
    let bytes = std::fs::read(&png).expect("the PNG");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let dim = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    assert_eq!((dim(16), dim(20)), (1200, 600));
    assert!(bytes.len() > 10_000, "{} bytes", bytes.len());
    // Bad input is refused with the reason and exit code 2, nothing drawn.
    let bad = std::process::Command::new(multicon_tests::multicon_bin())
        .args(["locus", "--num", "1", "--den", "1,-0.5", "--delay", "0", "--model-delay", "2"])
        .output()
        .expect("run multicon");
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("model delay"), "{}", String::from_utf8_lossy(&bad.stderr));
}
