//! The shipped scenario configs (configs/*.toml), run on simulated time, against what the thesis
//! concludes from the experiments they reproduce. Measured values are printed (`--nocapture`)
//! and quoted in the comments; each threshold says why it sits where it does. The thesis's
//! figures that `multicon reproduce` redraws are checked from their claims tables
//! (configs/claims/), the rows its report judges.

use multicon::engine::{Engine, RunOptions};
use multicon::wiring::ClockKind;
use multicon_control::performance;
use multicon_tests::{Csv, assert_figure_reproduces, build, workspace_root};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Run configs/`name`.toml, after `edit` on its text, for its own duration; its historian is
/// written to a temporary file and read back.
pub(crate) fn run_shipped(name: &str, edit: impl Fn(String) -> String) -> Csv {
    let path = workspace_root().join("configs").join(format!("{name}.toml"));
    let text = edit(std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())));
    run_config(&text, name)
}

/// Run config `text` (called `name` in messages) for its own duration, with no task faulting;
/// its historian is written to a temporary file and read back.
pub(crate) fn run_config(text: &str, name: &str) -> Csv {
    let dir = tempfile::tempdir().expect("temp dir");
    let system = build(text, dir.path()).unwrap_or_else(|e| panic!("{name}.toml does not build:\n{e}"));
    let until = system.duration.unwrap_or_else(|| panic!("{name}.toml sets no run.duration"));
    let csv = dir.path().join("run.csv");
    let mut engine = Engine::new(system, Some(&csv)).expect("engine");
    let options = RunOptions {
        clock: ClockKind::Simulated,
        until: Some(until),
        stop: Arc::new(AtomicBool::new(false)),
        progress: false,
    };
    let report = engine.run(&options);
    assert!(report.loops.iter().all(|l| l.faults.is_empty()), "{name}: a task faulted: {:?}", report.loops);
    Csv::read(&csv)
}

pub(crate) fn as_is(text: String) -> String {
    text
}

/// `measured - setpoint`, sample by sample.
pub(crate) fn error(csv: &Csv, measured: &str, setpoint: &str) -> Vec<f64> {
    csv.column(measured).iter().zip(csv.column(setpoint)).map(|(y, sp)| y - sp).collect()
}

pub(crate) fn rms(x: &[f64]) -> f64 {
    performance::rms(x).expect("finite samples")
}

pub(crate) fn iae(x: &[f64]) -> f64 {
    performance::iae(x).expect("finite samples")
}

// ---------------------------------------------------------------------------------------------
// Fig. 2.8: PI + Smith predictor, thermocouple 1 -> 2 -> 3, model fixed at #1; kf = 0 for the
// first 450 periods, 0.95 from then on (one run, as in the thesis). The claims, their windows and
// thresholds, each with why it sits where it does, are configs/claims/fig2_8.toml: the same rows
// `multicon reproduce` judges in its report.

#[test]
fn fig2_8_the_residual_filter_turns_a_marginally_stable_loop_into_a_settling_one() {
    assert_figure_reproduces("fig2_8");
}

// ---------------------------------------------------------------------------------------------
// Section 2.4: setpoint on PID, on PI, on I only.

#[test]
fn pid_forms_rank_from_most_to_least_aggressive_on_a_setpoint_step() {
    let csv = run_shipped("pid_forms", as_is);
    let sp = csv.column("sp");
    let step = sp.iter().position(|&s| s > sp[0]).expect("a setpoint step");
    let rise = sp[step] - sp[0];
    let (kc, ki, kd, ts) = (2.08, 0.0219, 38.4, 8.0);
    // The valve's move at the step, from the differenced eqs. 2.4.2-2.4.4: all three plants are at
    // rest at 35 degC until then, so the move is the setpoint's term alone, exactly.
    let expected_kick = [(kc + ki * ts + kd / ts), (kc + ki * ts), (ki * ts)].map(|g| g * rise);
    let mut overshoot = Vec::new();
    let mut rise_time = Vec::new();
    for (form, kick) in ["pid", "pi", "i"].into_iter().zip(expected_kick) {
        let valve = csv.column(&format!("valve_{form}"));
        let y = csv.column(&format!("y_{form}"));
        let moved = valve[step] - valve[step - 1];
        assert!((moved - kick).abs() < 1e-9, "{form}: valve moved {moved} %, expected {kick} %");
        overshoot.push((y.iter().cloned().fold(f64::MIN, f64::max) - sp[step]) / rise);
        rise_time.push(y[step..].iter().position(|&v| v >= sp[0] + 0.9 * rise).expect("reaches 90 %"));
        let end = y[y.len() - 10..].iter().map(|v| (v - sp[step]).abs()).fold(0.0, f64::max);
        assert!(end < 0.01, "{form} settles at the setpoint: {end}");
    }
    eprintln!("pid_forms: kicks {expected_kick:?} %, overshoot {overshoot:?}, rise time {rise_time:?} samples");
    // "Setpoint on PID is the most aggressive and setpoint on I only the least": measured overshoot
    // 27 %, 23 %, 0 %; 90 % rise 10, 11, 33 samples. I only never overshoots (its setpoint path is a
    // pure integrator, filtered by the loop): below 1 %.
    assert!(overshoot[0] > overshoot[1] && overshoot[1] > overshoot[2] && overshoot[2] < 0.01, "{overshoot:?}");
    assert!(rise_time[0] <= rise_time[1] && rise_time[1] < rise_time[2], "{rise_time:?}");
}

// ---------------------------------------------------------------------------------------------
// Appendix 2A: feedforward on the inlet flow.

#[test]
fn feedforward_on_the_inlet_flow_cuts_the_deviation_to_one_samples_worth() {
    let csv = run_shipped("feedforward", as_is);
    let (e_ff, e_fb) = (error(&csv, "y_ff", "sp"), error(&csv, "y_fb", "sp"));
    // The flow steps 50 -> 40 cm3/s at sample 50 (400 s) and back at 200 (1600 s).
    let (before, during) = (10..50, 50..200);
    let peak = |e: &[f64]| e.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let (peak_ff, peak_fb) = (peak(&e_ff[during.clone()]), peak(&e_fb[during.clone()]));
    let (iae_ff, iae_fb) = (iae(&e_ff[during.clone()]), iae(&e_fb[during.clone()]));
    eprintln!("feedforward: peak {peak_ff:.3} vs {peak_fb:.3} degC, IAE {iae_ff:.1} vs {iae_fb:.1} degC·samples");
    assert!(rms(&e_ff[before.clone()]) < 0.05 && rms(&e_fb[before]) < 0.05, "both start at the setpoint");
    // The flow is measured over the period it acts in, so the valve answers one period late. In
    // that period the tank heads for 5 + 1500/40 = 42.5 degC with time constant 3500/40 = 87.5 s:
    // 7.5 (1 - e^{-8/87.5}) = 0.655 degC, which the static gain (exact for this energy balance)
    // then holds. Bound: that plus four noise standard deviations (0.08). Measured 0.654 degC.
    let one_sample = 7.5 * (1.0 - (-8.0f64 / 87.5).exp());
    assert!(peak_ff < one_sample + 0.08, "{peak_ff}");
    // Feedback alone must first see the deviation through the 8 s dead time and then integrate it
    // away: measured 1.83 degC peak, IAE 52 against 5.7 (the feedforward is off from sample 125).
    // At least twice the peak, five times the IAE.
    assert!(peak_fb > 2.0 * peak_ff && iae_fb > 5.0 * iae_ff, "peak {peak_fb}, IAE {iae_fb}");
    // Both recover the setpoint before the flow comes back (integral action): RMS below 0.05 degC
    // over the 20 samples before it (the noise alone is 0.02).
    assert!(rms(&e_ff[180..200]) < 0.05 && rms(&e_fb[180..200]) < 0.05, "both settle");
    feedforward_switches_are_bumpless(&csv);
    // Off from sample 125 to 250: the flow's return at sample 200 is the feedback's alone, as
    // large as without feedforward (measured: the same peak within the noise).
    let (back_ff, back_fb) = (peak(&e_ff[200..250]), peak(&e_fb[200..250]));
    eprintln!("feedforward off, flow back: peak {back_ff:.3} vs {back_fb:.3} degC");
    assert!(back_ff > 0.8 * back_fb && back_ff > 2.0 * one_sample, "{back_ff} {back_fb}");
    second_feedforward_takes_the_inlet_temperature_step(&csv);
}

/// The feedforward's contribution u - u_fb to the valve at the scheduled switches (samples 125
/// and 250): switched off, it changes by this sample's K_ff Δv only (the velocity form's last
/// increment), switched on, not at all; a plain switch would step it by K_ff (v - V̄).
fn feedforward_switches_are_bumpless(csv: &Csv) {
    const KFF: f64 = 0.789;
    let (enabled, flow) = (csv.column("ff.enabled"), csv.column("flow_ff"));
    let contribution: Vec<f64> = csv.column("u_ff").iter().zip(csv.column("u_fb_ff")).map(|(u, fb)| u - fb).collect();
    let switches: Vec<usize> = (1..enabled.len()).filter(|&k| enabled[k] != enabled[k - 1]).collect();
    assert_eq!(switches, [125, 250], "the schedule switches at 1000 s and 2000 s");
    let (off, on) = (switches[0], switches[1]);
    assert_eq!((enabled[off], enabled[on]), (0.0, 1.0));
    let step_at = |k: usize| contribution[k] - contribution[k - 1];
    assert!((step_at(off) - KFF * (flow[off] - flow[off - 1])).abs() < 1e-9, "off: {}", step_at(off));
    assert!(step_at(on).abs() < 1e-9, "on: {}", step_at(on));
    // What a plain switch would have done at each: 7.9 % off (flow 40), and on, the frozen
    // contribution of about -7.9 % taken back.
    let plain_off = KFF * (flow[off] - 50.0);
    assert!(plain_off.abs() > 5.0 && contribution[on - 1].abs() > 5.0, "{plain_off} {}", contribution[on - 1]);
    // Between the switches the contribution is frozen.
    assert!(contribution[off..on].iter().all(|&c| (c - contribution[off]).abs() < 1e-12));
}

/// The inlet water 5 -> 10 degC at sample 300: the second instance cuts the deviation to one
/// sample's worth, as the first does for the flow.
fn second_feedforward_takes_the_inlet_temperature_step(csv: &Csv) {
    let tin = csv.column("plant_ff.inlet_temperature");
    assert_eq!((tin[299], tin[300]), (5.0, 10.0), "the step is at sample 300");
    let contribution: Vec<f64> = csv.column("u_ff_tin").iter().zip(csv.column("u_ff")).map(|(u, fb)| u - fb).collect();
    // K_ff (10 - 5) with K_ff = -1/0.76, from the step on.
    assert!(contribution[..300].iter().all(|&c| c == 0.0));
    assert!((contribution[300] - -1.3157895 * 5.0).abs() < 1e-9, "{}", contribution[300]);
    let (e_ff, e_fb) = (error(csv, "y_ff", "sp"), error(csv, "y_fb", "sp"));
    let peak = |e: &[f64]| e.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let (peak_ff, peak_fb) = (peak(&e_ff[300..450]), peak(&e_fb[300..450]));
    eprintln!("feedforward on the inlet temperature: peak {peak_ff:.3} vs {peak_fb:.3} degC");
    // One period of the step before the valve answers: 5 (1 - e^{-8/70}) = 0.54 degC, plus four
    // noise standard deviations.
    let one_sample = 5.0 * (1.0 - (-8.0f64 / 70.0).exp());
    assert!(peak_ff < one_sample + 0.08 && peak_fb > 2.0 * peak_ff, "{peak_ff} {peak_fb}");
}

// ---------------------------------------------------------------------------------------------
// Fig. 2.1: tightly tuned PID, delay 4 -> 7 samples. Claims: configs/claims/fig2_1.toml.

#[test]
fn fig2_1_tight_pid_is_fine_until_the_delay_grows_then_the_oscillation_grows() {
    assert_figure_reproduces("fig2_1");
}

// ---------------------------------------------------------------------------------------------
// Eq. 3.6.1: the Rohrs process.

/// Least squares for `rows · θ = rhs` by the normal equations (small, well conditioned here).
fn least_squares(rows: &[Vec<f64>], rhs: &[f64]) -> Vec<f64> {
    let n = rows[0].len();
    let mut a = vec![vec![0.0; n + 1]; n];
    for (row, &b) in rows.iter().zip(rhs) {
        for i in 0..n {
            for j in 0..n {
                a[i][j] += row[i] * row[j];
            }
            a[i][n] += row[i] * b;
        }
    }
    for col in 0..n {
        let pivot = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs())).expect("rows");
        a.swap(col, pivot);
        let pivot_row = a[col].clone();
        for (r, row) in a.iter_mut().enumerate() {
            if r != col {
                let f = row[col] / pivot_row[col];
                for (x, p) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                    *x -= f * p;
                }
            }
        }
    }
    (0..n).map(|i| a[i][n] / a[i][i]).collect()
}

#[test]
fn rohrs_process_seen_from_its_input_is_the_exact_zoh_model() {
    // Noise off, the PRBS run identifies y(k) = b1 u(k-2) + b2 u(k-3) + b3 u(k-4)
    // - a1 y(k-1) - a2 y(k-2) - a3 y(k-3) exactly: one sample for the hold, one for the 0.3 s dead
    // time. Reference: python-control's c2d(tf([458], [1, 31, 259, 229]), 0.3, 'zoh'), the case
    // rohrs_eq_3_6_1 of sdk/control/tests/reference/make_reference.py.
    let csv = run_shipped("rohrs", |t| t.replace("noise_std = 0.01", "noise_std = 0.0"));
    let (u, y) = (csv.column("u"), csv.column("y"));
    let rows: Vec<Vec<f64>> =
        (4..y.len()).map(|k| vec![u[k - 2], u[k - 3], u[k - 4], -y[k - 1], -y[k - 2], -y[k - 3]]).collect();
    let theta = least_squares(&rows, &y[4..]);
    let case = crate::reference::C2D.iter().find(|c| c.name == "rohrs_eq_3_6_1").expect("the Rohrs case");
    // Delay-free model b0 + b1 z^-1 + ... (b0 = 0) over 1 + a1 z^-1 + ...: the regressor's
    // coefficients are b1..b3 and a1..a3.
    assert_eq!((case.num_z.len(), case.den_z.len(), case.num_z[0]), (4, 4, 0.0));
    let want: Vec<f64> = case.num_z[1..].iter().chain(&case.den_z[1..]).copied().collect();
    // 1e-6: the normal equations square the condition number (measured error 1.6e-8); a wrong
    // delay or a misplaced fractional delay moves the coefficients by 1e-1.
    for (i, (got, want)) in theta.iter().zip(want).enumerate() {
        assert!((got - want).abs() < 1e-6, "coefficient {i}: {got} vs {want}");
    }
    // Thesis eq. 3.6.2 prints the same polynomials to three significant digits, but with U(t-1):
    // without the dead time's sample (docs/thesis-notes.md).
    let printed = [0.313, 0.193, 0.00292, -0.759, 0.0137, -0.0000914];
    for (got, want) in theta.iter().zip(printed) {
        assert!((got - want).abs() <= 0.0005 * want.abs().max(1.0), "{got} vs printed {want}");
    }
}

// ---------------------------------------------------------------------------------------------
// Section 6.2, recommendation 3: one filter plugin as controller-output and regressor filter.

/// D(z^-1) y = N(z^-1) u with den[0] = 1, written out here from the difference equation: the
/// past before the first sample is at rest at the first input (inputs u(0), outputs `rest`).
fn difference_equation(num: &[f64], den: &[f64], u: &[f64], rest: f64) -> Vec<f64> {
    let mut y: Vec<f64> = Vec::with_capacity(u.len());
    for t in 0..u.len() {
        let input = |k: usize| if k <= t { u[t - k] } else { u[0] };
        let output = |k: usize, y: &[f64]| if k <= t { y[t - k] } else { rest };
        let forward: f64 = num.iter().enumerate().map(|(k, b)| b * input(k)).sum();
        let feedback: f64 = den.iter().enumerate().skip(1).map(|(k, a)| a * output(k, &y)).sum();
        y.push(forward - feedback);
    }
    y
}

fn assert_same_signal(name: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len());
    // 1e-9 covers the rounding of a different order of summation over 300 samples of values
    // up to 100; a wrong coefficient or start moves the output by 1e-2 or more.
    for (t, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() < 1e-9, "{name} at sample {t}: {g} vs {w}");
    }
}

#[test]
fn filters_one_plugin_filters_the_controller_output_and_the_regressors() {
    let csv = run_shipped("filters", as_is);
    let (band_num, band_den) = ([1.0, -1.0], [1.0, -1.6, 0.64]);
    // Regressor filters: band pass, DC gain 0, so at rest at output 0.
    let (valve_applied, y) = (csv.column("valve_applied"), csv.column("y"));
    assert_same_signal("u_f", &csv.column("u_f[0]"), &difference_equation(&band_num, &band_den, &valve_applied, 0.0));
    assert_same_signal("y_f", &csv.column("y_f[0]"), &difference_equation(&band_num, &band_den, &y, 0.0));
    // Controller-output filter: unit DC gain, at rest at its first input.
    let u_pi = csv.column("u_pi");
    let u_pi_f = csv.column("u_pi_f[0]");
    assert_same_signal("u_pi_f", &u_pi_f, &difference_equation(&[0.4], &[1.0, -0.6], &u_pi, u_pi[0]));
    // The valve is the filtered output plus the operating point.
    let valve = csv.column("valve");
    assert!(valve.iter().zip(&u_pi_f).all(|(v, u)| (v - (u + 50.0).clamp(0.0, 100.0)).abs() < 1e-12));
    // The filter smooths the PI's proportional kick at the step (K_c · 2 degC = 6 %): the
    // valve's first move is 0.4 (u - u_f(t-1)), less than half the PI's.
    let step = 10;
    let (kick, kick_f) = (u_pi[step] - u_pi[step - 1], u_pi_f[step] - u_pi_f[step - 1]);
    eprintln!("filters: PI kick {kick:.3} %, filtered {kick_f:.3} %");
    assert!(kick > 5.0 && kick_f < 0.45 * kick, "{kick} {kick_f}");

    // The loop still tracks: RMS error under 0.1 degC (the noise is 0.02) over the last 40
    // samples before each setpoint change (steps at samples 10 and 150).
    let e = error(&csv, "y", "sp");
    let (settled_up, settled_down) = (rms(&e[110..150]), rms(&e[260..300]));
    eprintln!("filters: RMS error settled {settled_up:.3} and {settled_down:.3} degC");
    assert!(settled_up < 0.1 && settled_down < 0.1, "{settled_up} {settled_down}");
    // The band pass takes out the operating point: the filtered valve averages near zero where
    // the valve itself sits near 52.6 % (37 degC).
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    let u_f = csv.column("u_f[0]");
    assert!(mean(&valve_applied[110..150]) > 50.0 && mean(&u_f[110..150]).abs() < 0.5);
}
