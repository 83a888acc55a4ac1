//! Checks of the PID ACT against the thesis equations, recomputed here from the page (not by
//! calling the law), and of its limits, modes and on-line changes.

use super::*;
use multicon_control::{DiscreteTf, Filter, fopdt, stability_margins};
use multicon_sdk::harness::Harness;

/// Accumulating N increments whose terms are at most ~100 in size gives rounding differences of
/// N · 100 · 2^-52 ≈ 1e-12 between two orders of evaluation; 1e-10 leaves a margin while any
/// wrong coefficient (an error of order 0.1 or more) still fails.
const TOL: f64 = 1e-10;

fn pid(params: &[(&str, &[f64])], ts: f64) -> Harness<Pid> {
    let mut p = Params::defaults(&Pid::INFO);
    for &(name, value) in params {
        p = p.with(name, Shape::scalar(), value);
    }
    Harness::new(&p, ts).unwrap()
}

fn step(h: &mut Harness<Pid>, sp: f64, y: f64) -> f64 {
    h.set_input(IN_SP, &[sp]);
    h.set_input(IN_Y, &[y]);
    h.step().unwrap();
    h.output(OUT_U)[0]
}

fn set(h: &mut Harness<Pid>, port: usize, v: f64) -> Result<(), String> {
    h.act.set_param(port, ValueRef { shape: Shape::scalar(), data: &[v] })
}

/// Increments of the thesis's velocity forms, eqs. 2.4.2 (with the e(t-1) coefficient corrected
/// to K_c + 2K_d/T_s), 2.4.3 and 2.4.4; index 0 is time t, 1 is t-1, 2 is t-2.
fn thesis_increment(structure: u8, [kc, ki, kd]: [f64; 3], ts: f64, e: [f64; 3], y: [f64; 3]) -> f64 {
    match structure {
        0 => (kc + ki * ts + kd / ts) * e[0] - (kc + 2.0 * kd / ts) * e[1] + kd / ts * e[2],
        1 => kc * (e[0] - e[1]) + ki * ts * e[0] + kd / ts * (-y[0] + 2.0 * y[1] - y[2]),
        2 => kc * (-y[0] + y[1]) + ki * ts * e[0] + kd / ts * (-y[0] + 2.0 * y[1] - y[2]),
        _ => unreachable!(),
    }
}

/// Eq. 2.4.2 exactly as printed, e(t-1) coefficient -(1 + 2K_d/T_s).
fn printed_eq_2_4_2([kc, ki, kd]: [f64; 3], ts: f64, e: [f64; 3]) -> f64 {
    (kc + ki * ts + kd / ts) * e[0] - (1.0 + 2.0 * kd / ts) * e[1] + kd / ts * e[2]
}

/// A setpoint with two steps and a measurement that wanders, for open-loop checks.
fn signals(t: usize) -> (f64, f64) {
    let sp = if t < 10 {
        1.0
    } else if t < 30 {
        3.0
    } else {
        -1.0
    };
    let y = 0.8 * (t as f64 * 0.37).sin() + 0.05 * t as f64;
    (sp, y)
}

#[test]
fn each_structure_follows_its_corrected_thesis_difference_equation() {
    let gains = [2.5, 0.4, 1.5];
    let ts = 0.5;
    for structure in 0..3u8 {
        let s = [structure as f64];
        let mut h = pid(&[("kc", &[2.5]), ("ki", &[0.4]), ("kd", &[1.5]), ("structure", &s)], ts);
        h.set_output(OUT_U, &[10.0]);
        // The controller starts at rest: the samples before t = 0 equal the one at t = 0.
        let (sp0, y0) = signals(0);
        let (mut e, mut y) = ([sp0 - y0; 3], [y0; 3]);
        let (mut u_ref, mut u_printed, mut printed_differs) = (10.0, 10.0, false);
        for t in 0..60 {
            let (sp_t, y_t) = signals(t);
            e = [sp_t - y_t, e[0], e[1]];
            y = [y_t, y[0], y[1]];
            u_ref += thesis_increment(structure, gains, ts, e, y);
            let u = step(&mut h, sp_t, y_t);
            assert!((u - u_ref).abs() < TOL, "structure {structure}, t = {t}: {u} vs {u_ref}");
            if structure == 0 {
                u_printed += printed_eq_2_4_2(gains, ts, e);
                printed_differs |= (u_printed - u).abs() > 0.1;
            }
        }
        // With K_c != 1 the misprinted coefficient gives a different controller.
        assert!(structure != 0 || printed_differs);
    }
}

#[test]
fn filtered_derivative_matches_the_differenced_positional_form() {
    // Positional form with D(t) = β D(t-1) + K_d/(T_f + T_s) (x(t) - x(t-1)): the velocity
    // output must be u(-1) plus the change of this positional output since the start at rest.
    let (kc, ki, kd, tau, ts) = (1.2, 0.3, 2.0, 1.5, 0.5);
    let beta = tau / (tau + ts);
    for structure in 0..3u8 {
        let s = [structure as f64];
        let mut h = pid(&[("kc", &[kc]), ("ki", &[ki]), ("kd", &[kd]), ("deriv_tau", &[tau]), ("structure", &s)], ts);
        let (sp0, y0) = signals(0);
        let p_of = |sp: f64, y: f64| if structure == 2 { -y } else { sp - y };
        let x_of = |sp: f64, y: f64| if structure == 0 { sp - y } else { -y };
        let (p0, mut x_prev) = (p_of(sp0, y0), x_of(sp0, y0));
        let (mut integral, mut d) = (0.0, 0.0);
        for t in 0..60 {
            let (sp, y) = signals(t);
            integral += ki * ts * (sp - y);
            d = beta * d + kd / (tau + ts) * (x_of(sp, y) - x_prev);
            x_prev = x_of(sp, y);
            let u_ref = kc * (p_of(sp, y) - p0) + integral + d;
            let u = step(&mut h, sp, y);
            assert!((u - u_ref).abs() < TOL, "structure {structure}, t = {t}: {u} vs {u_ref}");
        }
    }
}

#[test]
fn model_output_is_the_controller_transfer_function() {
    let (kc, ki, kd, ts) = (2.5, 0.4, 1.5, 0.5);
    let mut h = pid(&[("kc", &[kc]), ("ki", &[ki]), ("kd", &[kd])], ts);
    step(&mut h, 0.0, 0.0);
    let expected = [kc + ki * ts + kd / ts, -(kc + 2.0 * kd / ts), kd / ts, 1.0, -1.0, 0.0, ts];
    for (got, want) in h.output(OUT_MODEL).iter().zip(expected) {
        assert!((got - want).abs() <= 1e-15 * want.abs(), "{:?} vs {expected:?}", h.output(OUT_MODEL));
    }

    // With a derivative filter: running the model as a filter on e reproduces u (e is zero at
    // the start, so the controller's start at rest is the filter's zero state).
    let mut h = pid(&[("kc", &[kc]), ("ki", &[ki]), ("kd", &[kd]), ("deriv_tau", &[0.8])], ts);
    step(&mut h, 0.0, 0.0);
    let model = h.output(OUT_MODEL).to_vec();
    assert_eq!(model[6], ts);
    let mut c = Filter::new(&model[..3], &model[3..6], 0).unwrap();
    c.step(0.0);
    for t in 1..50 {
        let (sp, y) = signals(t);
        let u = step(&mut h, sp, y);
        let u_model = c.step(sp - y);
        assert!((u - u_model).abs() < TOL, "t = {t}: {u} vs {u_model}");
    }
}

#[test]
fn manual_to_auto_starts_from_the_operator_value_without_a_kick() {
    let gains = [2.0, 0.5, 1.0];
    let ts = 1.0;
    let mut h = pid(&[("kc", &[2.0]), ("ki", &[0.5]), ("kd", &[1.0])], ts);
    for t in 0..5 {
        step(&mut h, 1.0, 0.1 * t as f64);
    }
    h.set_mode(Mode::Manual).unwrap();
    h.set_output(OUT_U, &[42.0]);
    // In manual the setpoint jumps from 1 to 5 and y moves: the memories follow, u is untouched.
    let manual = [(5.0, 0.6), (5.0, 0.8), (5.0, 1.1)];
    for (sp, y) in manual {
        assert_eq!(step(&mut h, sp, y), 42.0);
    }
    h.set_mode(Mode::Auto).unwrap();
    let (sp, y) = (5.0, 1.3);
    let u = step(&mut h, sp, y);
    // Held value plus this sample's increment, its past being the last two manual samples.
    let e = [sp - y, manual[2].0 - manual[2].1, manual[1].0 - manual[1].1];
    let expected = 42.0 + thesis_increment(0, gains, ts, e, [y, manual[2].1, manual[1].1]);
    assert!((u - expected).abs() < 1e-12, "{u} vs {expected}");
    // Had the memories stayed at the last auto sample, the setpoint change 1 -> 5 would add a
    // kick of (K_c + K_d/T_s) · 4 = 12.
    assert!((u - 42.0).abs() < 3.0);
}

#[test]
fn auto_to_manual_holds_the_output_exactly() {
    let mut h = pid(&[("kc", &[2.0]), ("ki", &[0.5]), ("kd", &[1.0])], 1.0);
    let mut last = 0.0;
    for t in 0..6 {
        last = step(&mut h, 2.0, 0.2 * t as f64);
    }
    h.set_mode(Mode::Manual).unwrap();
    for t in 0..10 {
        let u = step(&mut h, 3.0 + t as f64, -1.0);
        assert_eq!(u.to_bits(), last.to_bits(), "t = {t}");
    }
    // The model is still published in manual.
    assert_eq!(h.output(OUT_MODEL)[3..6], [1.0, -1.0, 0.0]);
}

/// One closed loop on the integrator y(t+1) = y(t) + g u(t) with a setpoint step to `sp`;
/// returns (e(t), u(t)) for each tick. `controller` maps (t, e) to u.
fn integrator_loop(sp: f64, g: f64, ticks: usize, mut controller: impl FnMut(usize, f64) -> f64) -> Vec<(f64, f64)> {
    let mut y = 0.0;
    (0..ticks)
        .map(|t| {
            let e = sp - y;
            let u = controller(t, e);
            y += g * u;
            (e, u)
        })
        .collect()
}

#[test]
fn velocity_form_leaves_the_limit_when_the_error_turns_unlike_a_positional_pi() {
    let (kc, ki, ts, lim) = (1.0, 0.2, 1.0, 2.0);
    let mut h = pid(&[("kc", &[kc]), ("ki", &[ki]), ("u_min", &[-lim]), ("u_max", &[lim])], ts);
    let velocity = integrator_loop(10.0, 0.1, 150, |_, e| step(&mut h, e, 0.0));
    // Windup-prone positional PI, clamped at the output only: the sum keeps growing while
    // the output is saturated.
    let mut sum = 0.0;
    let positional = integrator_loop(10.0, 0.1, 150, |_, e| {
        sum += e;
        (kc * e + ki * ts * sum).clamp(-lim, lim)
    });
    assert!(velocity.iter().all(|&(_, u)| (-lim..=lim).contains(&u)));
    assert_eq!(velocity[0].1, lim, "the step saturates the output");
    let turn = |run: &[(f64, f64)]| run.iter().position(|&(e, _)| e < 0.0).unwrap();
    let t_v = turn(&velocity);
    assert!(velocity[t_v].1 < lim, "velocity form still at the limit after the error turned");
    let t_p = turn(&positional);
    assert!(positional[t_p..t_p + 10].iter().all(|&(_, u)| u == lim), "positional PI winds up");
    let overshoot = |run: &[(f64, f64)]| -run.iter().map(|&(e, _)| e).fold(f64::INFINITY, f64::min);
    assert!(overshoot(&velocity) < 0.5 * overshoot(&positional));
}

/// Closed loop with y(t) = 0.9 y(t-1) + 0.1 u(t-2) + load(t); returns the controller outputs.
fn first_order_loop(structure: f64, sp: impl Fn(usize) -> f64, load: impl Fn(usize) -> f64) -> Vec<f64> {
    let s = [structure];
    let mut h = pid(&[("kc", &[1.5]), ("ki", &[0.3]), ("kd", &[2.0]), ("structure", &s)], 1.0);
    let (mut x, mut u) = (0.0, vec![0.0; 2]);
    for t in 0..80 {
        x = 0.9 * x + 0.1 * u[u.len() - 2];
        let out = step(&mut h, sp(t), x + load(t));
        u.push(out);
    }
    u
}

#[test]
fn structures_differ_on_a_setpoint_step_but_not_on_a_load_disturbance() {
    let sp_step = |t: usize| if t >= 5 { 1.0 } else { 0.0 };
    let runs: Vec<Vec<f64>> = (0..3).map(|s| first_order_loop(s as f64, sp_step, |_| 0.0)).collect();
    for (a, b) in [(0, 1), (0, 2), (1, 2)] {
        let diff = runs[a].iter().zip(&runs[b]).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(diff > 0.1, "structures {a} and {b} respond alike to a setpoint step");
    }
    // Setpoint on PID is the most aggressive, on I only the least (the first move, t = 5).
    let first_move: Vec<f64> = runs.iter().map(|u| u[2 + 5] - u[2 + 4]).collect();
    assert!(first_move[0] > first_move[1] && first_move[1] > first_move[2], "{first_move:?}");

    let load_step = |t: usize| if t >= 5 { 0.5 } else { 0.0 };
    let runs: Vec<Vec<f64>> = (0..3).map(|s| first_order_loop(s as f64, |_| 0.0, load_step)).collect();
    assert!(runs[0].iter().any(|u| u.abs() > 0.1), "the load moves the controller");
    for (a, b) in [(0, 1), (0, 2)] {
        for (x, y) in runs[a].iter().zip(&runs[b]) {
            assert!((x - y).abs() < TOL, "structures {a} and {b} differ on a load: {x} vs {y}");
        }
    }
}

#[test]
fn on_line_gain_and_structure_changes_are_bumpless() {
    let ts = 1.0;
    let mut h = pid(&[("kc", &[1.0]), ("ki", &[0.1]), ("kd", &[0.5]), ("structure", &[2.0])], ts);
    let samples = [(4.0, 0.0), (4.0, 0.5), (4.0, 1.0)];
    let mut u = 0.0;
    for (sp, y) in samples {
        u = step(&mut h, sp, y);
    }
    set(&mut h, PORT_KC, 3.0).unwrap();
    set(&mut h, PORT_KI, 0.2).unwrap();
    set(&mut h, PORT_KD, 1.0).unwrap();
    set(&mut h, PORT_STRUCTURE, 0.0).unwrap();
    let (sp, y) = (4.0, 1.4);
    let u_new = step(&mut h, sp, y);
    // New gains and structure act on this increment only. A positional controller would jump by
    // ΔK_c e ≈ 5; a velocity form that stored its old structure's proportional signal (-y)
    // would add K_c · sp = 12.
    let e = [sp - y, 4.0 - 1.0, 4.0 - 0.5];
    let expected = u + thesis_increment(0, [3.0, 0.2, 1.0], ts, e, [y, 1.0, 0.5]);
    assert!((u_new - expected).abs() < 1e-12, "{u_new} vs {expected}");
    // The model follows the new gains.
    assert_eq!(h.output(OUT_MODEL)[0], 3.0 + 0.2 + 1.0);
}

#[test]
fn limits_change_on_line_and_bad_values_are_refused() {
    let mut h = pid(&[("kc", &[1.0]), ("ki", &[1.0])], 1.0);
    for _ in 0..5 {
        step(&mut h, 1.0, 0.0);
    }
    assert_eq!(h.output(OUT_U)[0], 5.0);
    set(&mut h, PORT_U_MAX, 3.0).unwrap();
    assert_eq!(step(&mut h, 1.0, 0.0), 3.0);
    set(&mut h, PORT_U_MIN, -1.0).unwrap();
    assert_eq!(step(&mut h, -1.0, 0.0), 0.0, "leaves the limit at once: 3 + K_c·(-2) + K_i·(-1)");
    assert!(set(&mut h, PORT_U_MIN, 4.0).is_err());
    assert!(set(&mut h, PORT_U_MAX, f64::NAN).is_err());
    assert!(set(&mut h, PORT_STRUCTURE, 3.0).is_err());
    assert!(set(&mut h, PORT_STRUCTURE, 0.5).is_err());
    assert!(set(&mut h, PORT_DERIV_TAU, -1.0).is_err());
    assert!(set(&mut h, PORT_KC, f64::INFINITY).is_err());
    // Refused values leave the controller as it was.
    assert_eq!((h.act.u_min, h.act.u_max), (-1.0, 3.0));
    assert_eq!(h.act.law.gains.kc, 1.0);
    let bad =
        Params::defaults(&Pid::INFO).with("u_min", Shape::scalar(), &[2.0]).with("u_max", Shape::scalar(), &[1.0]);
    assert!(Harness::<Pid>::new(&bad, 1.0).is_err());
    let mut h = pid(&[], 1.0);
    h.set_input(IN_Y, &[f64::NAN]);
    assert!(h.step().is_err());
}

#[test]
fn start_and_restart_after_a_gap_are_at_rest() {
    let (kc, ki, kd) = (2.0, 0.5, 1.0);
    let mut h = pid(&[("kc", &[kc]), ("ki", &[ki]), ("kd", &[kd])], 1.0);
    h.set_output(OUT_U, &[7.0]);
    // First sample: integral action only, no K_c e(0) or K_d e(0)/T_s kick.
    assert_eq!(step(&mut h, 3.0, 1.0), 7.0 + ki * 2.0);
    let u = step(&mut h, 3.0, 0.0);
    // A gap (the task was not stepped for three ticks): again at rest.
    h.tick += 3;
    assert_eq!(step(&mut h, 5.0, 0.0), u + ki * 5.0);
}

#[test]
fn state_round_trip_continues_identically() {
    let params: [(&str, &[f64]); 4] = [("kc", &[2.0]), ("ki", &[0.3]), ("kd", &[1.0]), ("deriv_tau", &[0.7])];
    let mut a = pid(&params, 0.5);
    for t in 0..7 {
        let (sp, y) = signals(t);
        step(&mut a, sp, y);
    }
    let saved = a.act.save_state();
    let mut b = pid(&params, 0.5);
    b.act.load_state(&saved).unwrap();
    b.tick = a.tick;
    b.set_output(OUT_U, a.output(OUT_U));
    for t in 7..20 {
        let (sp, y) = signals(t);
        assert_eq!(step(&mut a, sp, y).to_bits(), step(&mut b, sp, y).to_bits(), "t = {t}");
    }
    assert!(b.act.load_state(&saved[1..]).is_err());
    // A fresh instance with a fresh state restarts at rest instead (a different output).
    let mut c = pid(&params, 0.5);
    c.act.load_state(&pid(&params, 0.5).act.save_state()).unwrap();
    c.tick = 20;
    c.set_output(OUT_U, a.output(OUT_U));
    let (sp, y) = signals(20);
    assert_ne!(step(&mut a, sp, y), step(&mut c, sp, y));
}

#[allow(dead_code, clippy::approx_constant, clippy::excessive_precision)]
mod reference {
    include!("../../../sdk/control/tests/reference/reference_data.rs");
}

/// Thesis section 2.6: Cohen-Coon PID (K_c = 1.103, K_i = 0.019 1/s, K_d = 10.810 s) on
/// 2.16 e^{-30s}/(48s + 1). The thesis reads PM ≈ 35° and a tolerable extra delay of ≈ 13.5 s.
/// The continuous loop has PM = 40.6° at ω_c = 0.0452 rad/s (delay margin 15.7 s); the sampled
/// loop approaches it as T_s → 0 and has 35° only near T_s = 2 s (docs/thesis-notes.md). The
/// reference values are LOOP_MARGINS of sdk/control/tests/reference/make_reference.py, a direct
/// numpy evaluation of L refined by Brent's method.
#[test]
fn section_2_6_margins_of_the_cohen_coon_loop() {
    let cases: Vec<_> = reference::LOOP_MARGINS.iter().filter(|c| c.name.starts_with("section_2_6")).collect();
    assert_eq!(cases.len(), 2);
    for case in cases {
        let ts = case.ts;
        let mut h = pid(&[("kc", &[case.kc]), ("ki", &[case.ki]), ("kd", &[case.kd])], ts);
        step(&mut h, 0.0, 0.0);
        let m = h.output(OUT_MODEL);
        let controller = DiscreteTf::new(&m[..3], &m[3..6], 0, m[6]).unwrap();
        let plant = fopdt(case.gain, case.tau, case.theta, ts).unwrap();
        let margins = stability_margins(&controller.series(&plant).unwrap()).unwrap();
        let pm = margins.phase.unwrap();
        // Both refine the crossing to double precision; 1e-6 leaves room for the reference's
        // different evaluation order over hundreds of delay samples.
        assert_eq!(case.wgc.len(), 1, "{}", case.name);
        assert!((pm.omega - case.wgc[0]).abs() < 1e-9, "{}: wgc {} vs {}", case.name, pm.omega, case.wgc[0]);
        assert!((pm.phase_margin_deg - case.pm[0]).abs() < 1e-6, "{}: PM {}", case.name, pm.phase_margin_deg);
        assert!((pm.delay_margin_s - case.dm[0]).abs() < 1e-6, "{}: DM {}", case.name, pm.delay_margin_s);
    }
}

fn flag_on(h: &mut Harness<Pid>, port: usize) {
    h.act.set_param(port, ValueRef { shape: Shape::flag(), data: &[1.0] }).unwrap();
}

/// The integrator y(t+1) = y(t) + 0.1 a(t) behind a clamp to [0, 3] that the PID (limits ±100)
/// does not know of; `u_track` is the clamped value applied over the last period. Returns
/// (e(t), u(t), applied(t)).
fn downstream_clamp_loop(track: bool) -> Vec<(f64, f64, f64)> {
    let mut h = pid(&[("kc", &[1.0]), ("ki", &[0.2]), ("u_min", &[-100.0]), ("u_max", &[100.0])], 1.0);
    if track {
        flag_on(&mut h, PORT_TRACK);
    }
    let (mut y, mut applied) = (0.0, 0.0);
    (0..150)
        .map(|_| {
            let e = 10.0 - y;
            h.set_input(IN_U_TRACK, &[applied]);
            let u = step(&mut h, 10.0, y);
            applied = u.clamp(0.0, 3.0);
            y += 0.1 * applied;
            (e, u, applied)
        })
        .collect()
}

#[test]
fn external_reset_starts_each_increment_from_the_applied_value() {
    let (kc, ki, ts) = (1.0, 0.2, 1.0);
    let mut h = pid(&[("kc", &[kc]), ("ki", &[ki])], ts);
    flag_on(&mut h, PORT_TRACK);
    h.set_output(OUT_U, &[50.0]);
    step(&mut h, 1.0, 0.0);
    h.set_input(IN_U_TRACK, &[7.0]);
    // Held output 50 + ki·1 ignored: the base is u_track; e goes 1 -> 2.
    let u = step(&mut h, 2.0, 0.0);
    assert_eq!(u, 7.0 + kc * (2.0 - 1.0) + ki * ts * 2.0);
    h.set_input(IN_U_TRACK, &[f64::NAN]);
    assert!(h.step().unwrap_err().contains("u_track"));

    let (tracked, untracked) = (downstream_clamp_loop(true), downstream_clamp_loop(false));
    // At rest at the first sample (integral action only), at the clamp from the second.
    assert_eq!(tracked[1].2, 3.0, "the step saturates the downstream clamp");
    let turn = |run: &[(f64, f64, f64)]| run.iter().position(|&(e, _, _)| e < 0.0).unwrap();
    let t = turn(&tracked);
    assert!(tracked[t].2 < 3.0, "with external reset the applied value leaves the clamp at once");
    // Never more than one increment beyond the clamp: kc·|Δe| + ki·|e| with |e| <= 10.
    assert!(tracked.iter().all(|&(_, u, _)| u <= 3.0 + kc * 1.0 + ki * 10.0));
    // Without it the output winds up far beyond what is applied and stays there after the turn.
    let t_u = turn(&untracked);
    assert!(untracked[t_u].1 > 20.0 && untracked[t_u..t_u + 10].iter().all(|&(_, _, a)| a == 3.0));
    let overshoot = |run: &[(f64, f64, f64)]| -run.iter().map(|&(e, _, _)| e).fold(f64::INFINITY, f64::min);
    assert!(overshoot(&tracked) < 0.5 * overshoot(&untracked), "{} vs {}", overshoot(&tracked), overshoot(&untracked));
}

#[test]
fn setpoint_tracking_in_manual_makes_the_return_to_auto_start_at_zero_error() {
    let (kc, ki, ts) = (2.0, 0.5, 1.0);
    let run = |tracking: bool| {
        let mut h = pid(&[("kc", &[kc]), ("ki", &[ki])], ts);
        if tracking {
            flag_on(&mut h, PORT_SP_TRACK);
        }
        for _ in 0..3 {
            step(&mut h, 5.0, 5.0);
        }
        h.set_mode(Mode::Manual).unwrap();
        h.set_output(OUT_U, &[20.0]);
        // The operator drives y away from the setpoint.
        let mut sp_work = vec![];
        for y in [5.5, 6.5, 7.0] {
            step(&mut h, 5.0, y);
            sp_work.push(h.output(OUT_SP_WORK)[0]);
        }
        h.set_mode(Mode::Auto).unwrap();
        let mut auto = vec![];
        for (sp, y) in [(5.0, 7.1), (5.0, 7.2), (4.0, 7.2), (4.0, 7.1)] {
            let u = step(&mut h, sp, y);
            auto.push((u, h.output(OUT_SP_WORK)[0]));
        }
        (sp_work, auto)
    };
    let (sp_work, auto) = run(true);
    assert_eq!(sp_work, [5.5, 6.5, 7.0], "in manual the working setpoint is y");
    // Back in auto the working setpoint stays at 7.0 while sp stays at 5: the first increment
    // from the operator's 20 is kc·Δe + ki·ts·e with e = 7.0 - 7.1 and e(t-1) = 0.
    let first = 20.0 + kc * (-0.1 - 0.0) + ki * ts * (-0.1);
    assert!((auto[0].0 - first).abs() < 1e-12, "{} vs {first}", auto[0].0);
    assert_eq!((auto[0].1, auto[1].1), (7.0, 7.0));
    // sp changes to 4: from then on the working setpoint is sp.
    assert_eq!((auto[2].1, auto[3].1), (4.0, 4.0));
    let third = auto[1].0 + kc * ((4.0 - 7.2) - (7.0 - 7.2)) + ki * ts * (4.0 - 7.2);
    assert!((auto[2].0 - third).abs() < 1e-12);

    // Without tracking the working setpoint is sp throughout, and the first auto sample already
    // integrates the old error 5 - 7.1.
    let (sp_work, auto) = run(false);
    assert_eq!(sp_work, [5.0; 3]);
    assert!((auto[0].0 - (20.0 + kc * (-2.1 - -2.0) + ki * ts * -2.1)).abs() < 1e-12);
    assert_eq!(auto[0].1, 5.0);
}

#[test]
fn tracked_setpoint_survives_a_state_round_trip() {
    let mut a = pid(&[("kc", &[1.0]), ("ki", &[0.1]), ("sp_track", &[1.0])], 1.0);
    step(&mut a, 3.0, 1.0);
    a.set_mode(Mode::Manual).unwrap();
    step(&mut a, 3.0, 2.0);
    let mut b = pid(&[("kc", &[1.0]), ("ki", &[0.1]), ("sp_track", &[1.0])], 1.0);
    b.act.load_state(&a.act.save_state()).unwrap();
    b.tick = a.tick;
    b.set_output(OUT_U, a.output(OUT_U));
    a.set_mode(Mode::Auto).unwrap();
    step(&mut a, 3.0, 2.1);
    step(&mut b, 3.0, 2.1);
    assert_eq!(a.output(OUT_SP_WORK), [2.0]);
    assert_eq!(b.output(OUT_SP_WORK), a.output(OUT_SP_WORK));
    assert_eq!(b.output(OUT_U), a.output(OUT_U));
}

#[test]
fn a_saved_state_resumes_bit_for_bit() {
    // The velocity form's memory, the derivative filter and a limit that binds.
    let mut p = Params::defaults(&Pid::INFO);
    for (name, value) in [("kc", &[2.0]), ("ki", &[0.1]), ("kd", &[3.0]), ("deriv_tau", &[2.0]), ("u_max", &[5.0])] {
        p = p.with(name, Shape::scalar(), value);
    }
    Harness::<Pid>::check_resume(&p, 1.0, 30, 40, |t, h| {
        h.set_input(IN_SP, &[if t >= 5 { 1.0 } else { 0.0 }]);
        h.set_input(IN_Y, &[(0.37 * t as f64).sin()]);
    })
    .unwrap();
}
