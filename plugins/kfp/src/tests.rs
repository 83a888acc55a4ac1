//! The kfp ACT through the harness, against computations written out here: the difference
//! equation of the model, the Riccati solution of a hand-built state space, the step response
//! by simulation.

use super::*;
use multicon_control::solve_dare;
use multicon_sdk::harness::Harness;
use nalgebra::DMatrix;

/// Eq. 4.2.34 at 5 s, exactly.
fn thesis() -> (f64, f64) {
    let a = (-5.0f64 / 48.0).exp();
    (-a, 2.16 * (1.0 - a))
}

fn kfp(params: &[(&str, &[f64])]) -> Result<Harness<Kfp>, String> {
    let mut p = Params::defaults(&Kfp::INFO);
    for (name, value) in params {
        let shape = if value.len() == 1 && *name != "xi" { Shape::scalar() } else { Shape::vector(value.len() as u32) };
        p = p.with(name, shape, value);
    }
    Harness::new(&p, 5.0)
}

struct Io<'a> {
    u: f64,
    y: f64,
    a: &'a [f64],
    b: &'a [f64],
}

fn step(h: &mut Harness<Kfp>, io: &Io<'_>) {
    h.set_input(IN_U, &[io.u]);
    h.set_input(IN_Y, &[io.y]);
    h.set_input(IN_A, io.a);
    h.set_input(IN_B, io.b);
    h.step().unwrap();
}

/// y(t) of A y = z^-d B u from rest at (u_rest, y_rest), written out.
fn simulate(a: &[f64], b: &[f64], d: usize, u: &[f64], u_rest: f64, y_rest: f64) -> Vec<f64> {
    let mut y: Vec<f64> = Vec::new();
    for t in 0..u.len() {
        let mut acc = y_rest;
        for (i, bi) in b.iter().enumerate() {
            let k = t as isize - d as isize - i as isize;
            acc += bi * (if k >= 0 { u[k as usize] } else { u_rest } - u_rest);
        }
        for (i, ai) in a.iter().enumerate() {
            let k = t as isize - 1 - i as isize;
            acc -= ai * (if k >= 0 { y[k as usize] } else { y_rest } - y_rest);
        }
        y.push(acc);
    }
    y
}

fn input(t: usize) -> f64 {
    1.0 + (t / 11 % 3) as f64 + if (t * 7919) % 13 < 6 { 0.5 } else { -0.5 }
}

#[test]
fn the_outputs_are_sized_by_the_orders() {
    let h = kfp(&[("na", &[2.0]), ("nb", &[6.0]), ("delay", &[1.0]), ("n1", &[2.0]), ("n2", &[12.0])]).unwrap();
    assert_eq!(h.output(OUT_X).len(), 8, "N = max(2, 6) + 1 + 1");
    assert_eq!(h.output(OUT_GAIN).len(), 8);
    assert_eq!(h.output(OUT_Y_FREE).len(), 11, "j = 2..12");
    assert_eq!(h.output(OUT_STEP).len(), 12);
    // G_f: F_j has N − 1 coefficients and C' N (d̂ ≥ 1); one sample time.
    assert_eq!(h.output(OUT_GF).len(), 7 + 8 + 1);
    // z^-(d+1) B/A: 2 + 6 numerator, 3 denominator, one sample time.
    assert_eq!(h.output(OUT_MODEL).len(), 8 + 3 + 1);
}

#[test]
fn noise_free_the_predictions_equal_the_simulated_model() {
    // A lower-order A than B (section 4.5.2), delay 2, the time-varying filter.
    let (a, b, d) = ([-1.2, 0.35], [0.4, 0.25, -0.1], 2usize);
    let mut h = kfp(&[("na", &[2.0]), ("nb", &[3.0]), ("delay", &[d as f64]), ("n2", &[10.0])]).unwrap();
    let u: Vec<f64> = (0..300).map(input).collect();
    let y = simulate(&a, &b, d, &u, u[0], 4.0);
    for t in 0..u.len() - 12 {
        step(&mut h, &Io { u: u[t], y: y[t], a: &a, b: &b });
        assert_eq!(h.output(OUT_FAULT), [0.0]);
        // The free response: U(t + i) = U(t − 1) = u(t), i.e. u(t + j) = u(t) for j ≥ 1.
        let mut held = u[..=t].to_vec();
        held.resize(t + 12, u[t]);
        let y_held = simulate(&a, &b, d, &held, u[0], 4.0);
        for j in 1..=10 {
            let got = h.output(OUT_Y_FREE)[j - 1];
            assert!((got - y_held[t + j]).abs() < 1e-9, "t {t} j {j}: {got} vs {}", y_held[t + j]);
        }
        assert!((h.output(OUT_Y_PRED)[0] - y_held[t + d + 1]).abs() < 1e-9, "y_pred at t {t}");
        assert!(h.output(OUT_INNOVATION)[0].abs() < 1e-9);
    }
}

#[test]
fn the_step_output_is_the_simulated_response_to_a_step_of_u_from_t() {
    let (a, b, d) = ([-1.2, 0.35], [0.4, 0.25, -0.1], 2usize);
    let mut h = kfp(&[("na", &[2.0]), ("nb", &[3.0]), ("delay", &[d as f64]), ("n2", &[15.0])]).unwrap();
    step(&mut h, &Io { u: 0.0, y: 0.0, a: &a, b: &b });
    // U steps from 0 to 1 at t: u(t + j) = U(t + j − 1) = 1 for j ≥ 1.
    let u: Vec<f64> = (0..17).map(|k| if k >= 1 { 1.0 } else { 0.0 }).collect();
    let y = simulate(&a, &b, d, &u, 0.0, 0.0);
    for (j, (s, y)) in h.output(OUT_STEP).iter().zip(&y[1..=15]).enumerate() {
        assert!((s - y).abs() < 1e-12, "s_{}", j + 1);
    }
    assert_eq!(h.output(OUT_STEP)[..d], [0.0, 0.0], "nothing before the hold and the delay");
    // The model output: z^-(d+1) B/A.
    assert_eq!(h.output(OUT_MODEL), [0.0, 0.0, 0.0, 0.4, 0.25, -0.1, 1.0, -1.2, 0.35, 5.0]);
}

/// The thesis's n = 1 model: Φ, H, Ξ written out for d̂ = `d`, and the Riccati gain through
/// nalgebra.
fn hand_built_gain(a1: f64, d: usize, r1: f64, r2: f64) -> Vec<f64> {
    let n = d + 2;
    let mut phi = DMatrix::zeros(n, n);
    phi[(0, 0)] = 1.0;
    phi[(1, 0)] = 1.0; // ξ1
    phi[(1, 1)] = -a1;
    for s in 2..n {
        phi[(s, s - 1)] = 1.0;
    }
    let mut h = DMatrix::zeros(n, 1);
    h[(n - 1, 0)] = 1.0;
    let mut q = DMatrix::zeros(n, n);
    q[(0, 0)] = r1;
    let m = solve_dare(&phi.transpose(), &h, &q, &DMatrix::from_element(1, 1, r2)).unwrap();
    let s = m[(n - 1, n - 1)] + r2;
    (0..n).map(|i| m[(i, n - 1)] / s).collect()
}

#[test]
fn the_steady_gain_is_the_riccati_gain_and_the_time_varying_gain_converges_to_it() {
    let (a1, b1) = thesis();
    let (a, b) = ([a1], [b1]);
    let want = hand_built_gain(a1, 6, 0.0025, 0.3);
    let base = [("delay", &[6.0][..]), ("r1", &[0.0025]), ("r2", &[0.3])];
    let mut steady = kfp(&[base[0], base[1], base[2], ("adaptive", &[0.0])]).unwrap();
    let mut varying = kfp(&base).unwrap();
    for t in 0..3000 {
        let io = Io { u: input(t), y: (t as f64 * 0.01).sin(), a: &a, b: &b };
        step(&mut steady, &io);
        step(&mut varying, &io);
    }
    assert_eq!(want.len(), 8);
    for (i, &w) in want.iter().enumerate() {
        let (s, v) = (steady.output(OUT_GAIN)[i], varying.output(OUT_GAIN)[i]);
        assert!((s - w).abs() < 1e-10, "steady l{i}: {s} vs {w}");
        assert!((v - w).abs() < 1e-10, "time-varying l{i}: {v} vs {w}");
    }
}

/// G_f(1) from the gf output.
fn gf_dc(h: &Harness<Kfp>, num_len: usize) -> f64 {
    let gf = h.output(OUT_GF);
    let (num, den) = (&gf[..num_len], &gf[num_len..gf.len() - 1]);
    num.iter().sum::<f64>() / den.iter().sum::<f64>()
}

#[test]
fn g_f_keeps_unit_gain_as_r2_r1_and_its_horizon_change_on_line() {
    let (a1, b1) = thesis();
    let (a, b) = ([a1], [b1]);
    for adaptive in [0.0, 1.0] {
        let mut h = kfp(&[("delay", &[6.0]), ("adaptive", &[adaptive])]).unwrap();
        let num_len = 7;
        let mut seen = Vec::new();
        for (t, (ratio, horizon)) in
            [(2.4, 0.0), (120.0, 0.0), (6000.0, 0.0), (120.0, 3.0), (120.0, 10.0)].into_iter().enumerate()
        {
            h.act.set_param(PARAM_R1, ValueRef { shape: Shape::scalar(), data: &[1.0 / ratio] }).unwrap();
            h.act.set_param(PARAM_GF_HORIZON, ValueRef { shape: Shape::scalar(), data: &[horizon] }).unwrap();
            h.act.set_param(PARAM_R2, ValueRef { shape: Shape::scalar(), data: &[1.0] }).unwrap();
            for k in 0..2000 {
                step(&mut h, &Io { u: input(t * 2000 + k), y: 0.0, a: &a, b: &b });
            }
            let g1 = gf_dc(&h, num_len);
            assert!((g1 - 1.0).abs() < 1e-9, "adaptive {adaptive}, R2/R1 {ratio}, j {horizon}: G_f(1) = {g1}");
            assert_eq!(h.output(OUT_GF).last(), Some(&5.0), "the sample time");
            seen.push(h.output(OUT_GF).to_vec());
        }
        for w in seen.windows(2) {
            assert_ne!(w[0], w[1], "each change gives another filter");
        }
    }
}

#[test]
fn the_estimator_fault_keeps_the_last_good_model_and_is_passed_on() {
    let mut h = kfp(&[("delay", &[1.0]), ("n2", &[5.0])]).unwrap();
    step(&mut h, &Io { u: 1.0, y: 2.0, a: &[-0.8], b: &[0.4] });
    let model = h.output(OUT_MODEL).to_vec();
    h.set_input(IN_ESTIMATOR_FAULT, &[1.0]);
    step(&mut h, &Io { u: 1.0, y: 2.0, a: &[-0.5], b: &[9.0] });
    assert_eq!(h.output(OUT_MODEL), &model[..], "the estimate under its fault is not taken");
    assert_eq!(h.output(OUT_FAULT), [1.0]);
    h.set_input(IN_ESTIMATOR_FAULT, &[0.0]);
    step(&mut h, &Io { u: 1.0, y: 2.0, a: &[-0.5], b: &[0.3] });
    assert_eq!(h.output(OUT_FAULT), [0.0], "not latched here: the estimator latches its own");
    assert_eq!(h.output(OUT_MODEL)[2..4], [0.3, 1.0]);
}

#[test]
fn bad_inputs_latch_the_fault_and_never_reach_the_state() {
    let mut h = kfp(&[("delay", &[1.0]), ("n2", &[5.0])]).unwrap();
    let good = Io { u: 1.0, y: 2.0, a: &[-0.8], b: &[0.4] };
    for _ in 0..5 {
        step(&mut h, &good);
    }
    let (x, free) = (h.output(OUT_X).to_vec(), h.output(OUT_Y_FREE).to_vec());
    let saved = h.act.save_state();
    step(&mut h, &Io { y: f64::NAN, ..good });
    assert_eq!(h.output(OUT_FAULT), [1.0]);
    assert_eq!((h.output(OUT_X), h.output(OUT_Y_FREE)), (&x[..], &free[..]), "outputs held");
    // The saved state: started, the fault code, then the model, X̂, P, L.
    assert_eq!(h.act.save_state()[8..16], 1.0f64.to_le_bytes(), "the input fault's code");
    assert_eq!(h.act.save_state()[16..], saved[16..], "model, state, covariance and gain untouched");
    // A non-finite model: the last good one is kept, the filter goes on with it.
    step(&mut h, &Io { a: &[f64::INFINITY], ..good });
    assert_eq!(h.output(OUT_FAULT), [1.0], "still latched");
    assert_eq!(h.output(OUT_MODEL)[2..5], [0.4, 1.0, -0.8]);
    // Good inputs do not clear it; the operator's auto does.
    step(&mut h, &good);
    assert_eq!(h.output(OUT_FAULT), [1.0]);
    h.set_mode(Mode::Auto).unwrap();
    step(&mut h, &good);
    assert_eq!(h.output(OUT_FAULT), [0.0]);
}

#[test]
fn a_new_model_at_the_operating_point_leaves_the_prediction_there() {
    // At rest at 50 % and 35 degC, an estimator changes the model's gain from 0.76 to 0.5. The
    // filter runs on deviations from where it started, so the free response stays at 35; on the
    // absolute values it would jump by the gain's change times 50 %, 13 degC, and a filter with
    // a small gain (a large R2/R1) would take hundreds of samples to come back.
    let a1 = (-8.0f64 / 70.0).exp();
    let (model, changed) = ([0.76 * (1.0 - a1)], [0.5 * (1.0 - a1)]);
    let mut h = kfp(&[("delay", &[1.0]), ("r1", &[0.01]), ("r2", &[300.0])]).unwrap();
    for _ in 0..20 {
        step(&mut h, &Io { u: 50.0, y: 35.0, a: &[-a1], b: &model });
    }
    step(&mut h, &Io { u: 50.0, y: 35.0, a: &[-a1], b: &changed });
    for y in h.output(OUT_Y_FREE) {
        assert!((y - 35.0).abs() < 1e-9, "{:?}", h.output(OUT_Y_FREE));
    }
    // A move of the input from there is predicted by the new model alone: 35 + 2 s_j.
    step(&mut h, &Io { u: 52.0, y: 35.0, a: &[-a1], b: &changed });
    let mut s = [0.0; 11];
    multicon_control::step_response(&[-a1], &changed, 1, &mut s);
    for (j, y) in h.output(OUT_Y_FREE).iter().enumerate() {
        // The held input 52 was applied over the last period: y(t+j) is 2 s_{j+1} above 35.
        assert!((y - (35.0 + 2.0 * s[j + 1])).abs() < 1e-9, "j = {}: {y} vs {}", j + 1, 35.0 + 2.0 * s[j + 1]);
    }
}

#[test]
fn a_saved_state_resumes_the_same_run() {
    let (a, b) = ([-0.8, 0.1], [0.4, 0.2]);
    let params = [("na", &[2.0][..]), ("nb", &[2.0]), ("delay", &[2.0])];
    let mut one = kfp(&params).unwrap();
    for t in 0..40 {
        step(&mut one, &Io { u: input(t), y: (t as f64 * 0.3).cos(), a: &a, b: &b });
    }
    let mut two = kfp(&params).unwrap();
    two.act.load_state(&one.act.save_state()).unwrap();
    for t in 40..80 {
        let io = Io { u: input(t), y: (t as f64 * 0.3).cos(), a: &a, b: &b };
        step(&mut one, &io);
        step(&mut two, &io);
        assert_eq!(one.output(OUT_X), two.output(OUT_X), "t {t}");
        assert_eq!(one.output(OUT_GF), two.output(OUT_GF));
    }
    assert!(two.act.load_state(&[0u8; 16]).is_err());
    // The covariance is saved as its factors, D on the diagonal of N² numbers after a, b, c, ξ
    // (2 each) and X̂ (N = 5): a negative variance is refused, and changes nothing.
    let saved = one.act.save_state();
    let mut numbers = multicon_sdk::state_from_bytes(&saved, "kfp").unwrap();
    let factors = 2 + 4 * 2 + 5;
    assert!(numbers[factors] > 0.0, "D's first entry: {}", numbers[factors]);
    numbers[factors] = -1.0;
    let err = two.act.load_state(&multicon_sdk::state_to_bytes(&numbers)).unwrap_err();
    assert!(err.contains("not a covariance's"), "{err}");
    assert_eq!(two.act.save_state(), saved, "the refused state changed the instance");
}

#[test]
fn the_measured_disturbance_is_fed_forward_with_its_own_delay() {
    // y = z^-1 0.4/(1 − 0.8 z^-1) u + z^-3 0.3/(1 − 0.8 z^-1) v; noise-free, the one-step and
    // held-input predictions are exact only when v's column is in the model.
    let (a, b, c) = ([-0.8], [0.4], [0.3]);
    let params = [("delay", &[1.0][..]), ("nc", &[1.0]), ("delay_v", &[3.0]), ("feedforward", &[1.0])];
    let mut h = kfp(&params).unwrap();
    let u: Vec<f64> = (0..200).map(input).collect();
    let v: Vec<f64> = (0..200).map(|t| ((t * 31) % 7) as f64 - 3.0).collect();
    let yu = simulate(&a, &b, 1, &u, u[0], 0.0);
    let yv = simulate(&a, &c, 3, &v, v[0], 0.0);
    for t in 0..u.len() {
        h.set_input(IN_V, &[v[t]]);
        h.set_input(IN_C, &c);
        step(&mut h, &Io { u: u[t], y: yu[t] + yv[t] + 2.0, a: &a, b: &b });
        assert!(h.output(OUT_INNOVATION)[0].abs() < 1e-9, "t {t}: {}", h.output(OUT_INNOVATION)[0]);
    }
    assert_eq!(h.output(OUT_X).len(), 1 + 2 + 1 + 1, "n = nc + delay_v − delay = 3");
}

#[test]
fn configuration_errors_name_the_parameter() {
    let err = |p: &[(&str, &[f64])]| kfp(p).err().unwrap_or_else(|| panic!("{p:?} accepted"));
    assert!(err(&[("nb", &[0.0])]).contains("nb"));
    assert!(err(&[("nc", &[1.0]), ("delay", &[2.0]), ("delay_v", &[1.0])]).contains("delay_v"));
    assert!(err(&[("n1", &[3.0]), ("n2", &[2.0])]).contains("n1"));
    assert!(err(&[("na", &[2.0]), ("xi", &[1.0, -1.0])]).contains("xi sums to zero"));
    assert!(err(&[("na", &[2.0]), ("xi", &[1.0])]).contains("xi must hold n = 2"));
    assert!(err(&[("r1", &[0.0])]).contains("r1"));
    assert!(err(&[("r2", &[f64::NAN])]).contains("r2"));
    assert!(err(&[("gf_horizon", &[11.0])]).contains("gf_horizon"));
    let mut h = kfp(&[]).unwrap();
    let xi = ValueRef { shape: Shape::vector(1), data: &[2.0] };
    assert!(h.act.set_param(PARAM_XI, xi).unwrap_err().contains("not given at create"));
    assert!(h.act.set_param(PARAM_R2, ValueRef { shape: Shape::scalar(), data: &[-1.0] }).is_err());
    let mut g = kfp(&[("xi", &[2.0])]).unwrap();
    g.act.set_param(PARAM_XI, xi).unwrap();
    assert!(g.act.set_param(PARAM_XI, ValueRef { shape: Shape::vector(1), data: &[0.0] }).is_err());
}

#[test]
fn a_saved_state_resumes_bit_for_bit() {
    // The time-varying filter: state, covariance, gain, and the operating point it started at.
    let mut p = Params::defaults(&Kfp::INFO);
    for (name, value) in [("na", &[2.0]), ("nb", &[2.0]), ("delay", &[1.0]), ("n2", &[6.0])] {
        p = p.with(name, Shape::scalar(), value);
    }
    Harness::<Kfp>::check_resume(&p, 5.0, 30, 40, |t, h| {
        let t = t as f64;
        h.set_input(IN_U, &[50.0 + (0.37 * t).sin()]);
        h.set_input(IN_Y, &[35.0 + (0.21 * t).cos()]);
        // An estimate that moves, as rls's does.
        h.set_input(IN_A, &[-1.2 + 0.01 * (0.1 * t).sin(), 0.35]);
        h.set_input(IN_B, &[0.2, 0.1]);
    })
    .unwrap();
}
