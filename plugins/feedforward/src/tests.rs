//! The feedforward formula, chaining, and bumpless switching, against values computed here.

use super::*;
use multicon_sdk::harness::Harness;

/// Sums of a few terms of order 1-10: rounding differences are ~1e-15; 1e-12 is far below any
/// visible bump (the switched terms here are >= 0.5).
const TOL: f64 = 1e-12;

fn ff(params: &[(&str, &[f64])]) -> Harness<FeedforwardAct> {
    let mut p = Params::defaults(&FeedforwardAct::INFO);
    for &(name, value) in params {
        let shape = if name == "enabled" { Shape::flag() } else { Shape::scalar() };
        p = p.with(name, shape, value);
    }
    Harness::new(&p, 2.0).unwrap()
}

fn step(h: &mut Harness<FeedforwardAct>, u_fb: f64, v: f64) -> f64 {
    h.set_input(IN_U_FB, &[u_fb]);
    h.set_input(IN_V, &[v]);
    h.step().unwrap();
    h.output(OUT_U)[0]
}

fn set(h: &mut Harness<FeedforwardAct>, port: usize, v: f64) {
    let shape = if port == PORT_ENABLED { Shape::flag() } else { Shape::scalar() };
    h.act.set_param(port, ValueRef { shape, data: &[v] }).unwrap();
}

fn u_fb(t: usize) -> f64 {
    50.0 + (t as f64 * 0.3).sin()
}

fn v(t: usize) -> f64 {
    10.0 + 0.5 * t as f64
}

#[test]
fn output_is_feedback_plus_gain_times_deviation() {
    let mut h = ff(&[("kff", &[-0.8]), ("v_nominal", &[12.0])]);
    for t in 0..20 {
        let expected = u_fb(t) + -0.8 * (v(t) - 12.0);
        assert!((step(&mut h, u_fb(t), v(t)) - expected).abs() < TOL, "t = {t}");
    }
}

#[test]
fn two_chained_instances_compensate_two_disturbances() {
    let mut first = ff(&[("kff", &[-0.8]), ("v_nominal", &[12.0])]);
    let mut second = ff(&[("kff", &[0.3]), ("v_nominal", &[-1.0]), ("fade_time", &[0.0])]);
    let w = |t: usize| (t as f64 * 0.7).cos();
    for t in 0..30 {
        // Switching the first one off and on must not touch the second one's output.
        if t == 10 {
            set(&mut first, PORT_ENABLED, 0.0);
        }
        let u1 = step(&mut first, u_fb(t), v(t));
        let u = step(&mut second, u1, w(t));
        assert!((u - (u1 + 0.3 * (w(t) + 1.0))).abs() < TOL, "t = {t}");
        if t < 10 {
            let expected = u_fb(t) - 0.8 * (v(t) - 12.0) + 0.3 * (w(t) + 1.0);
            assert!((u - expected).abs() < TOL, "t = {t}");
        }
    }
}

#[test]
fn switching_off_and_on_is_bumpless_with_the_bias_kept() {
    let (kff, v_nom) = (-0.8, 12.0);
    let mut h = ff(&[("kff", &[kff]), ("v_nominal", &[v_nom])]);
    for t in 0..10 {
        step(&mut h, u_fb(t), v(t));
    }
    // Off at t = 10: the output is what the formula gives at t = 10, then the contribution is
    // frozen at its value: u - u_fb stays kff (v(10) - V̄) while v keeps moving.
    set(&mut h, PORT_ENABLED, 0.0);
    let frozen = kff * (v(10) - v_nom);
    for t in 10..20 {
        let u = step(&mut h, u_fb(t), v(t));
        assert!((u - (u_fb(t) + frozen)).abs() < TOL, "t = {t}");
    }
    // On at t = 20: continuous again, then changes of v from v(20) on are fed forward.
    set(&mut h, PORT_ENABLED, 1.0);
    for t in 20..30 {
        let u = step(&mut h, u_fb(t), v(t));
        let expected = u_fb(t) + frozen + kff * (v(t) - v(20));
        assert!((u - expected).abs() < TOL, "t = {t}");
    }
    // The contribution at t = 20 is not the formula's: no step of kff (v(20) - v(10)) = -4.
    assert!((kff * (v(20) - v(10))).abs() > 1.0);
}

#[test]
fn fade_time_zero_switches_the_plain_formula_and_a_finite_one_fades_the_bias() {
    let (kff, v_nom) = (-0.8, 12.0);
    let mut h = ff(&[("kff", &[kff]), ("v_nominal", &[v_nom]), ("fade_time", &[0.0])]);
    step(&mut h, u_fb(0), v(0));
    set(&mut h, PORT_ENABLED, 0.0);
    assert_eq!(step(&mut h, u_fb(1), v(1)), u_fb(1));

    // fade_time = 10 s with T_s = 2 s: the bias decays by exp(-0.2) per sample.
    let mut h = ff(&[("kff", &[kff]), ("v_nominal", &[v_nom]), ("fade_time", &[10.0])]);
    step(&mut h, u_fb(0), v(0));
    set(&mut h, PORT_KFF, 0.0);
    let mut bias = kff * (v(1) - v_nom);
    for t in 1..15 {
        let u = step(&mut h, u_fb(t), v(t));
        assert!((u - (u_fb(t) + bias)).abs() < TOL, "t = {t}");
        bias *= (-0.2f64).exp();
    }
}

#[test]
fn retuning_on_line_is_bumpless() {
    let mut h = ff(&[("kff", &[-0.8]), ("v_nominal", &[12.0])]);
    for t in 0..5 {
        step(&mut h, u_fb(t), v(t));
    }
    set(&mut h, PORT_KFF, -1.5);
    set(&mut h, PORT_V_NOMINAL, 11.0);
    let at_change = -0.8 * (v(5) - 12.0);
    for t in 5..12 {
        let u = step(&mut h, u_fb(t), v(t));
        // Continuous at t = 5, then the new gain acts on the changes of v.
        let expected = u_fb(t) + at_change + -1.5 * (v(t) - v(5));
        assert!((u - expected).abs() < TOL, "t = {t}");
    }
}

#[test]
fn manual_holds_and_auto_continues_from_the_operator_value() {
    let kff = -0.8;
    let mut h = ff(&[("kff", &[kff]), ("v_nominal", &[12.0])]);
    let mut last = 0.0;
    for t in 0..5 {
        last = step(&mut h, u_fb(t), v(t));
    }
    h.set_mode(Mode::Manual).unwrap();
    for t in 5..8 {
        assert_eq!(step(&mut h, u_fb(t), v(t)).to_bits(), last.to_bits(), "t = {t}");
    }
    h.set_output(OUT_U, &[30.0]);
    // The host calls set_mode with the current inputs: those of the last sample, t = 7.
    h.set_mode(Mode::Auto).unwrap();
    let u = step(&mut h, u_fb(8), v(8));
    let expected = 30.0 + (u_fb(8) - u_fb(7)) + kff * (v(8) - v(7));
    assert!((u - expected).abs() < TOL, "{u} vs {expected}");
}

#[test]
fn bad_parameters_and_state_are_refused() {
    let mut h = ff(&[]);
    for (port, v) in [(PORT_KFF, f64::NAN), (PORT_V_NOMINAL, f64::INFINITY), (PORT_FADE_TIME, -1.0)] {
        assert!(h.act.set_param(port, ValueRef { shape: Shape::scalar(), data: &[v] }).is_err());
    }
    assert!(h.act.load_state(&[0; 7]).is_err());
    let mut a = ff(&[("kff", &[2.0])]);
    step(&mut a, 1.0, 1.0);
    set(&mut a, PORT_ENABLED, 0.0);
    step(&mut a, 1.0, 3.0);
    let mut b = ff(&[("kff", &[2.0]), ("enabled", &[0.0])]);
    b.act.load_state(&a.act.save_state()).unwrap();
    assert_eq!(step(&mut a, 0.5, 4.0), step(&mut b, 0.5, 4.0));
}

#[test]
fn a_saved_state_resumes_bit_for_bit() {
    let p = Params::defaults(&FeedforwardAct::INFO).with("kff", Shape::scalar(), &[0.5]).with(
        "fade_time",
        Shape::scalar(),
        &[10.0],
    );
    Harness::<FeedforwardAct>::check_resume(&p, 2.0, 30, 40, |t, h| {
        h.set_input(IN_U_FB, &[(0.37 * t as f64).sin()]);
        h.set_input(IN_V, &[if t >= 20 { 2.0 } else { 1.0 }]);
    })
    .unwrap();
}
