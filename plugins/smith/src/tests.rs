//! The Smith predictor against its equations recomputed here with time-indexed arrays, in open
//! and closed loop.

use super::*;
use multicon_control::DiscreteTf;
use multicon_sdk::harness::Harness;

/// Plant and model are the same difference equation evaluated by different code (here and in
/// `Filter`), so they agree to rounding: a few ulps of signals of order 1-10 over ~100 samples,
/// well below 1e-12. Any modelling error (a missing term, a shifted index) is of order 0.01 or more.
const TOL: f64 = 1e-12;

const B: [f64; 3] = [0.0, 0.2, 0.1];
const A: [f64; 3] = [1.0, -1.2, 0.35];
const D: usize = 3;
const PORT_MAX_DELAY: usize = port(PORTS, Role::Parameter, "max_delay");

/// y(t) of z^-d b/a driven by u[0..=t], given y[0..t]: the difference equation written out.
fn lti_at(b: &[f64], a: &[f64], d: usize, u: &[f64], y: &[f64], t: usize) -> f64 {
    let mut acc = 0.0;
    for (i, bi) in b.iter().enumerate() {
        if t >= d + i {
            acc += bi * u[t - d - i];
        }
    }
    for (j, aj) in a.iter().enumerate().skip(1) {
        if t >= j {
            acc -= aj * y[t - j];
        }
    }
    acc / a[0]
}

fn simulate(b: &[f64], a: &[f64], d: usize, u: &[f64]) -> Vec<f64> {
    let mut y = Vec::with_capacity(u.len());
    for t in 0..u.len() {
        let yt = lti_at(b, a, d, u, &y, t);
        y.push(yt);
    }
    y
}

fn smith(kf: f64) -> Harness<Smith> {
    let kf = [kf];
    let params = Params::defaults(&Smith::INFO)
        .with("num", Shape::vector(3), &B)
        .with("den", Shape::vector(3), &A)
        .with("delay", Shape::scalar(), &[D as f64])
        .with("kf", Shape::scalar(), &kf);
    Harness::new(&params, 2.0).unwrap()
}

/// Returns (y_pred, residual).
fn step(h: &mut Harness<Smith>, u: f64, y: f64) -> (f64, f64) {
    h.set_input(IN_U, &[u]);
    h.set_input(IN_Y, &[y]);
    h.step().unwrap();
    (h.output(OUT_Y_PRED)[0], h.output(OUT_RESIDUAL)[0])
}

/// A zero start, then an input that moves in steps and oscillates.
fn input(t: usize) -> f64 {
    if t < 3 { 0.0 } else { (t / 7 % 3) as f64 - 0.5 + 0.3 * (t as f64 * 0.9).cos() }
}

#[test]
fn with_a_perfect_model_the_feedback_is_the_delay_free_model_output() {
    let u: Vec<f64> = (0..100).map(input).collect();
    let y = simulate(&B, &A, D, &u);
    let y_free = simulate(&B, &A, 0, &u);
    let mut h = smith(0.6);
    for t in 0..u.len() {
        let (y_pred, residual) = step(&mut h, u[t], y[t]);
        assert!(residual.abs() < TOL, "t = {t}: residual {residual}");
        assert!((y_pred - y_free[t]).abs() < TOL, "t = {t}: {y_pred} vs {}", y_free[t]);
    }
    // The prediction leads the measurement by the model delay.
    assert!((0..u.len() - D).all(|t| (y_free[t] - y[t + D]).abs() < TOL));
    assert!(y_free.iter().any(|v| v.abs() > 0.5));
}

#[test]
fn closed_loop_with_a_perfect_model_is_the_delay_free_loop_delayed() {
    // Eq. 2.2.3: with G = G_m the delay leaves the characteristic equation, y(t) equals the
    // output of the same loop around the delay-free model, d samples later. The controller
    // (velocity PI, written here) reads y_pred; plant and predictor both receive v(t) = u(t-1).
    let (kc, ki) = (2.0, 0.4);
    let sp = |t: usize| if t >= 4 { 1.0 } else { 0.0 };
    let run = |delay: usize, mut feedback: Box<dyn FnMut(f64, f64) -> f64>| {
        let (mut v, mut y, mut ys) = (Vec::new(), Vec::new(), Vec::new());
        let (mut u, mut e_prev) = (0.0, 0.0);
        for t in 0..120 {
            v.push(u);
            let yt = lti_at(&B, &A, delay, &v, &y, t);
            y.push(yt);
            let e = sp(t) - feedback(u, yt);
            u += kc * (e - e_prev) + ki * e;
            e_prev = e;
            ys.push(yt);
        }
        ys
    };
    let y_free = run(0, Box::new(|_, y| y));
    let mut h = smith(0.0);
    let y_smith = run(D, Box::new(move |v, y| step(&mut h, v, y).0));
    assert!(y_free[D..].iter().any(|y| (y - 1.0).abs() > 0.1), "the loop moves");
    for t in D..y_smith.len() {
        assert!((y_smith[t] - y_free[t - D]).abs() < TOL, "t = {t}: {} vs {}", y_smith[t], y_free[t - D]);
    }
}

#[test]
fn with_mismatch_the_residual_is_filtered_by_gf() {
    // Plant: 30 % more gain and one more sample of delay than the model.
    let plant_b: Vec<f64> = B.iter().map(|b| 1.3 * b).collect();
    let u: Vec<f64> = (0..120).map(input).collect();
    let y = simulate(&plant_b, &A, D + 1, &u);
    let y_free = simulate(&B, &A, 0, &u);
    let y_model = simulate(&B, &A, D, &u);
    let mut h = smith(0.7);
    // G_f recursion of eq. 2.3.1, kf changed on line from 0.7 to 0.9 at t = 60.
    let mut filtered = 0.0;
    let mut kf = 0.7;
    let mut biggest = 0.0_f64;
    for t in 0..u.len() {
        if t == 60 {
            h.act.set_param(PORT_KF, ValueRef { shape: Shape::scalar(), data: &[0.9] }).unwrap();
            kf = 0.9;
        }
        let (y_pred, residual) = step(&mut h, u[t], y[t]);
        let r = y[t] - y_model[t];
        assert!((residual - r).abs() < TOL, "t = {t}: residual {residual} vs {r}");
        filtered = kf * filtered + (1.0 - kf) * r;
        assert!((y_pred - y_free[t] - filtered).abs() < TOL, "t = {t}");
        biggest = biggest.max(r.abs());
    }
    assert!(biggest > 0.1, "the mismatch shows in the residual");
    assert_eq!(h.output(OUT_GF), &[1.0 - 0.9, 1.0, -0.9, 2.0]);
}

#[test]
fn kf_zero_is_the_plain_smith_predictor_of_eq_2_2_1() {
    let u: Vec<f64> = (0..60).map(input).collect();
    let y: Vec<f64> = simulate(&B, &A, D, &u).iter().enumerate().map(|(t, y)| y + 0.01 * t as f64).collect();
    let y_free = simulate(&B, &A, 0, &u);
    let y_model = simulate(&B, &A, D, &u);
    let mut h = smith(0.0);
    for t in 0..u.len() {
        let (y_pred, _) = step(&mut h, u[t], y[t]);
        let expected = y_free[t] + (y[t] - y_model[t]);
        assert!((y_pred - expected).abs() < TOL, "t = {t}");
    }
}

#[test]
fn gf_output_is_a_unit_gain_low_pass() {
    let mut h = smith(0.75);
    step(&mut h, 0.0, 0.0);
    let gf = h.output(OUT_GF).to_vec();
    assert_eq!(gf, [0.25, 1.0, -0.75, 2.0]);
    let tf = DiscreteTf::new(&gf[..1], &gf[1..3], 0, gf[3]).unwrap();
    assert!((tf.dc_gain().unwrap() - 1.0).abs() < 1e-15);
    // At Nyquist z^-1 = -1: (1 - kf)/(1 + kf) = 1/7.
    let nyquist = tf.response_at(std::f64::consts::PI / 2.0);
    assert!((nyquist.norm() - 1.0 / 7.0).abs() < 1e-12);
}

#[test]
fn disabled_feeds_back_the_measurement_and_bad_parameters_are_refused() {
    let mut h = smith(0.5);
    h.act.set_param(PORT_ENABLED, ValueRef { shape: Shape::flag(), data: &[0.0] }).unwrap();
    let (y_pred, residual) = step(&mut h, 1.0, 0.3);
    assert_eq!(y_pred, 0.3);
    // The model still runs: started at rest at u = 1, its output is the steady-state gain 2.
    assert!((residual - (0.3 - 2.0)).abs() < TOL, "{residual}");
    for kf in [1.0, -0.1, f64::NAN] {
        assert!(h.act.set_param(PORT_KF, ValueRef { shape: Shape::scalar(), data: &[kf] }).is_err(), "{kf}");
    }
    assert_eq!(h.act.predictor.kf(), 0.5);
    let longer = ValueRef { shape: Shape::vector(4), data: &[0.0, 0.2, 0.1, 0.0] };
    assert!(h.act.set_param(PORT_NUM, longer).unwrap_err().contains("order"));
    assert!(h.act.set_param(PORT_MAX_DELAY, ValueRef { shape: Shape::scalar(), data: &[200.0] }).is_err());
    let bad = Params::defaults(&Smith::INFO).with("kf", Shape::scalar(), &[1.0]);
    assert!(Harness::<Smith>::new(&bad, 1.0).is_err());
}

#[test]
fn starts_at_rest_at_the_first_sample() {
    // A plant at steady state u = 2, y = K 2 + 0.4 (an offset the model does not know).
    let gain: f64 = B.iter().sum::<f64>() / A.iter().sum::<f64>();
    let mut h = smith(0.8);
    for _ in 0..10 {
        let (y_pred, residual) = step(&mut h, 2.0, 2.0 * gain + 0.4);
        assert!((y_pred - (2.0 * gain + 0.4)).abs() < TOL);
        assert!((residual - 0.4).abs() < TOL);
    }
}

#[test]
fn state_round_trip_continues_identically() {
    let u: Vec<f64> = (0..40).map(input).collect();
    let y = simulate(&B, &A, D + 1, &u);
    let mut a = smith(0.5);
    for t in 0..20 {
        step(&mut a, u[t], y[t]);
    }
    let mut b = smith(0.5);
    b.act.load_state(&a.act.save_state()).unwrap();
    for t in 20..40 {
        assert_eq!(step(&mut a, u[t], y[t]), step(&mut b, u[t], y[t]), "t = {t}");
    }
    assert!(b.act.load_state(&a.act.save_state()[8..]).is_err());
}

#[test]
fn model_delay_changes_on_line_and_reads_the_true_past_at_once() {
    // Plant B/A z^-5; the model starts with d = 3 and is corrected to 5 at sample 40.
    let (kf, switch, n) = (0.5, 40, 90);
    let mut h = smith(kf);
    let u: Vec<f64> = (0..n).map(input).collect();
    let y = simulate(&B, &A, 5, &u);
    let y_free = simulate(&B, &A, 0, &u);
    let set_delay =
        |h: &mut Harness<Smith>, d: f64| h.act.set_param(PORT_DELAY, ValueRef { shape: Shape::scalar(), data: &[d] });
    let (mut filtered, mut mismatch) = (0.0, 0.0f64);
    for t in 0..n {
        if t == switch {
            set_delay(&mut h, 5.0).unwrap();
        }
        let d = if t < switch { D } else { 5 };
        // The model with delay d, written out: y_free(t - d), at rest (0) before the start.
        let residual = y[t] - if t >= d { y_free[t - d] } else { 0.0 };
        filtered = kf * filtered + (1.0 - kf) * residual;
        let (y_pred, r) = step(&mut h, u[t], y[t]);
        assert!((r - residual).abs() < TOL, "t = {t}: residual {r} vs {residual}");
        assert!((y_pred - (y_free[t] + filtered)).abs() < TOL, "t = {t}: {y_pred}");
        // With the right delay the residual vanishes from the first sample after the change.
        if t >= switch {
            assert!(r.abs() < TOL, "t = {t}: {r}");
        } else {
            mismatch = mismatch.max(r.abs());
        }
    }
    assert!(mismatch > 0.05, "the wrong delay shows in the residual before the change: {mismatch}");
    assert!(set_delay(&mut h, 129.0).unwrap_err().contains("max_delay 128"));
    assert!(set_delay(&mut h, 2.5).is_err());
    assert!(set_delay(&mut h, -1.0).is_err());
    let too_long = Params::defaults(&Smith::INFO)
        .with("num", Shape::vector(3), &B)
        .with("den", Shape::vector(3), &A)
        .with("delay", Shape::scalar(), &[9.0])
        .with("max_delay", Shape::scalar(), &[8.0]);
    assert!(Harness::<Smith>::new(&too_long, 2.0).is_err());
}

#[test]
fn a_delay_line_longer_than_an_instance_may_allocate_is_refused() {
    // 10^12 samples of max_delay would be an 8 TB delay line: refused before it is attempted.
    let huge = Params::defaults(&Smith::INFO).with("max_delay", Shape::scalar(), &[1e12]);
    let e = Harness::<Smith>::new(&huge, 2.0).err().unwrap();
    assert!(e.contains("parameter 'max_delay' = 1000000000000 is more than a count may be (1048576"), "{e}");
    // Within the counts, the delay line's own bound: 2^20 samples fit, and 2^20 + 1 is refused as a count.
    let big = Params::defaults(&Smith::INFO).with("max_delay", Shape::scalar(), &[1048576.0]);
    assert!(Harness::<Smith>::new(&big, 2.0).is_ok());
}

#[test]
fn a_saved_state_resumes_bit_for_bit() {
    let params = Params::defaults(&Smith::INFO)
        .with("num", Shape::vector(3), &B)
        .with("den", Shape::vector(3), &A)
        .with("delay", Shape::scalar(), &[D as f64])
        .with("kf", Shape::scalar(), &[0.9]);
    Harness::<Smith>::check_resume(&params, 2.0, 30, 40, |t, h| {
        h.set_input(IN_U, &[(0.37 * t as f64).sin()]);
        h.set_input(IN_Y, &[(0.21 * t as f64).cos()]);
    })
    .unwrap();
}
