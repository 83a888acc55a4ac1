//! The elementwise filter against its difference equation written out here, and its modes.

use super::*;
use multicon_sdk::harness::Harness;

/// The test's difference equation and `Filter` sum the same terms (den[0] = 1, so no
/// normalisation), possibly in another order: a few ulps on signals of order 1. 1e-12 is far
/// below any coefficient or index error.
const TOL: f64 = 1e-12;

const NUM: [f64; 2] = [0.1, 0.2];
const DEN: [f64; 3] = [1.0, -0.9, 0.2];
const DELAY: usize = 2;

fn filter(n: usize, manual_hold: bool) -> Harness<FilterAct> {
    let (n, hold) = ([n as f64], [if manual_hold { 1.0 } else { 0.0 }]);
    let params = Params::defaults(&FilterAct::INFO)
        .with("num", Shape::vector(2), &NUM)
        .with("den", Shape::vector(3), &DEN)
        .with("delay", Shape::scalar(), &[DELAY as f64])
        .with("n", Shape::scalar(), &n)
        .with("manual_hold", Shape::flag(), &hold);
    Harness::new(&params, 0.5).unwrap()
}

fn step(h: &mut Harness<FilterAct>, u: &[f64]) -> Vec<f64> {
    h.set_input(IN_U, u);
    h.step().unwrap();
    h.output(OUT_Y).to_vec()
}

/// D(z^-1) y(t) = N(z^-1) u(t - d), zero initial conditions, for a whole sequence.
fn difference_equation(num: &[f64], den: &[f64], d: usize, u: &[f64]) -> Vec<f64> {
    let mut y: Vec<f64> = Vec::new();
    for t in 0..u.len() {
        let mut acc = 0.0;
        for (i, b) in num.iter().enumerate() {
            if t >= d + i {
                acc += b * u[t - d - i];
            }
        }
        for (j, a) in den.iter().enumerate().skip(1) {
            if t >= j {
                acc -= a * y[t - j];
            }
        }
        y.push(acc / den[0]);
    }
    y
}

/// Three signals, all zero at t = 0 (so the start at rest is the zero state).
fn signals(t: usize) -> [f64; 3] {
    let t = t as f64;
    [(0.4 * t).sin(), if t >= 5.0 { 2.0 } else { 0.0 }, 0.1 * t * (0.3 * t).cos()]
}

#[test]
fn a_vector_is_filtered_element_by_element_as_scalars_are() {
    let mut vector = filter(3, false);
    let mut scalars: Vec<Harness<FilterAct>> = (0..3).map(|_| filter(1, false)).collect();
    let inputs: Vec<[f64; 3]> = (0..60).map(signals).collect();
    let expected: Vec<Vec<f64>> = (0..3)
        .map(|i| difference_equation(&NUM, &DEN, DELAY, &inputs.iter().map(|u| u[i]).collect::<Vec<_>>()))
        .collect();
    for (t, u) in inputs.iter().enumerate() {
        let y = step(&mut vector, u);
        for i in 0..3 {
            let yi = step(&mut scalars[i], &[u[i]])[0];
            assert_eq!(y[i].to_bits(), yi.to_bits(), "t = {t}, element {i}");
            assert!((y[i] - expected[i][t]).abs() < TOL, "t = {t}, element {i}: {} vs {}", y[i], expected[i][t]);
        }
    }
    assert!(expected.iter().all(|e| e.iter().any(|v| v.abs() > 0.1)), "every element moves");
}

#[test]
fn model_output_folds_the_delay_into_the_numerator() {
    let mut h = filter(2, false);
    assert_eq!(h.act.port_shape(PORT_MODEL), Some(Shape::transfer_function(4, 3)));
    assert_eq!(h.act.port_shape(PORT_U), Some(Shape::vector(2)));
    step(&mut h, &[0.0, 0.0]);
    assert_eq!(h.output(OUT_MODEL), &[0.0, 0.0, 0.1, 0.2, 1.0, -0.9, 0.2, 0.5]);
}

#[test]
fn each_element_starts_at_rest_at_its_first_input() {
    // K = N(1)/D(1) = 0.3/0.3 = 1: constant inputs pass unchanged from the first sample.
    let mut h = filter(2, false);
    for _ in 0..10 {
        let y = step(&mut h, &[5.0, -2.0]);
        assert!((y[0] - 5.0).abs() < TOL && (y[1] + 2.0).abs() < TOL, "{y:?}");
    }
}

#[test]
fn manual_hold_holds_the_output_and_auto_resumes_from_it() {
    // First-order y(t) = 0.6 y(t-1) + 0.4 u(t): unit gain, direct feed-through.
    let params = Params::defaults(&FilterAct::INFO)
        .with("num", Shape::vector(1), &[0.4])
        .with("den", Shape::vector(2), &[1.0, -0.6])
        .with("n", Shape::scalar(), &[2.0])
        .with("manual_hold", Shape::flag(), &[1.0]);
    let mut h: Harness<FilterAct> = Harness::new(&params, 1.0).unwrap();
    let mut last = vec![];
    for _ in 0..5 {
        last = step(&mut h, &[1.0, 2.0]);
    }
    h.set_mode(Mode::Manual).unwrap();
    for _ in 0..3 {
        assert_eq!(step(&mut h, &[7.0, 8.0]), last, "held in manual");
    }
    h.set_output(OUT_Y, &[3.0, -1.0]);
    step(&mut h, &[7.0, 8.0]);
    h.set_mode(Mode::Auto).unwrap();
    // From rest at the held output: y = 0.6 y_held + 0.4 u, then on towards u.
    let y = step(&mut h, &[7.0, 8.0]);
    let expected = [0.6 * 3.0 + 0.4 * 7.0, -0.6 + 0.4 * 8.0];
    assert!((y[0] - expected[0]).abs() < TOL && (y[1] - expected[1]).abs() < TOL, "{y:?} vs {expected:?}");

    // Without manual_hold the filter goes on filtering in manual (a regressor filter).
    let mut h = filter(1, false);
    h.set_mode(Mode::Manual).unwrap();
    let u: Vec<f64> = (0..20).map(|t| signals(t)[0]).collect();
    let expected = difference_equation(&NUM, &DEN, DELAY, &u);
    for t in 0..u.len() {
        assert!((step(&mut h, &[u[t]])[0] - expected[t]).abs() < TOL, "t = {t}");
    }
}

#[test]
fn coefficients_change_on_line_keeping_the_histories() {
    let mut h = filter(1, false);
    let u: Vec<f64> = (0..40).map(|t| signals(t)[2]).collect();
    let new_num = [0.3, -0.1];
    // Reference: the difference equation with the numerator switched at t = 20.
    let mut y: Vec<f64> = Vec::new();
    for t in 0..u.len() {
        if t == 20 {
            h.act.set_param(PORT_NUM, ValueRef { shape: Shape::vector(2), data: &new_num }).unwrap();
        }
        let num = if t < 20 { NUM } else { new_num };
        let mut acc = 0.0;
        for (i, b) in num.iter().enumerate() {
            if t >= DELAY + i {
                acc += b * u[t - DELAY - i];
            }
        }
        for (j, a) in DEN.iter().enumerate().skip(1) {
            if t >= j {
                acc -= a * y[t - j];
            }
        }
        y.push(acc);
        assert!((step(&mut h, &[u[t]])[0] - acc).abs() < TOL, "t = {t}");
    }
    assert_eq!(h.output(OUT_MODEL)[2..4], new_num);
    let longer = ValueRef { shape: Shape::vector(3), data: &[1.0, 0.0, 0.0] };
    assert!(h.act.set_param(PORT_NUM, longer).unwrap_err().contains("order"));
    assert!(h.act.set_param(5, ValueRef { shape: Shape::scalar(), data: &[1.0] }).is_err(), "delay is fixed");
}

#[test]
fn bad_parameters_are_refused_and_state_round_trips() {
    let zero_n = Params::defaults(&FilterAct::INFO).with("n", Shape::scalar(), &[0.0]);
    assert!(Harness::<FilterAct>::new(&zero_n, 1.0).is_err());
    let bad_den = Params::defaults(&FilterAct::INFO).with("den", Shape::vector(2), &[0.0, 1.0]);
    assert!(Harness::<FilterAct>::new(&bad_den, 1.0).is_err());

    let mut a = filter(3, false);
    for t in 0..15 {
        step(&mut a, &signals(t));
    }
    let mut b = filter(3, false);
    b.act.load_state(&a.act.save_state()).unwrap();
    for t in 15..30 {
        assert_eq!(step(&mut a, &signals(t)), step(&mut b, &signals(t)), "t = {t}");
    }
    assert!(b.act.load_state(&a.act.save_state()[8..]).is_err());
    let mut c = filter(2, false);
    assert!(c.act.load_state(&a.act.save_state()).is_err(), "state of another n");
}

#[test]
fn more_filters_than_an_instance_may_allocate_are_refused() {
    let many = Params::defaults(&FilterAct::INFO).with("n", Shape::scalar(), &[1e9]);
    let e = Harness::<FilterAct>::new(&many, 1.0).err().unwrap();
    // Refused as a count, before the bank is sized from it.
    assert_eq!(e, "parameter 'n' = 1000000000 is more than a count may be (1048576, the most numbers a port holds)");
}

#[test]
fn a_saved_state_resumes_bit_for_bit() {
    let params = Params::defaults(&FilterAct::INFO)
        .with("num", Shape::vector(2), &NUM)
        .with("den", Shape::vector(3), &DEN)
        .with("delay", Shape::scalar(), &[DELAY as f64])
        .with("n", Shape::scalar(), &[2.0]);
    Harness::<FilterAct>::check_resume(&params, 0.5, 30, 40, |t, h| {
        h.set_input(IN_U, &[(0.37 * t as f64).sin(), (0.11 * t as f64).cos()])
    })
    .unwrap();
}
