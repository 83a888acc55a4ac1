//! `{{name}}` stepped by `multicon_sdk::harness::Harness` exactly as the host steps it, against
//! its law written out again here.

use super::*;
use multicon_sdk::harness::Harness;

const PERIOD: f64 = 1.0;

/// A controller with `kc` and `bias`, every other parameter at its default.
fn controller(kc: &'static [f64], bias: &'static [f64]) -> Harness<{{Type}}> {
    let params = Params::defaults(&{{Type}}::INFO).with("kc", Shape::scalar(), kc).with("bias", Shape::scalar(), bias);
    Harness::new(&params, PERIOD).unwrap()
}

/// One step with setpoint `sp` and measurement `y`; the output u.
fn step(h: &mut Harness<{{Type}}>, sp: f64, y: f64) -> f64 {
    h.set_input(IN_SP, &[sp]);
    h.set_input(IN_Y, &[y]);
    h.step().unwrap();
    h.output(OUT_U)[0]
}

#[test]
fn the_output_is_the_bias_plus_kc_times_the_error_within_the_limits() {
    let mut h = controller(&[2.0], &[50.0]);
    assert_eq!(step(&mut h, 10.0, 7.0), 50.0 + 2.0 * 3.0);
    assert_eq!(h.output(OUT_TERMS), [6.0, 50.0]);
    assert_eq!(h.output(OUT_MODEL), [2.0, 1.0, PERIOD], "C(z^-1) = kc, sampled at the period");
    assert_eq!(step(&mut h, 10.0, -100.0), 100.0, "held at u_max");
    assert_eq!(step(&mut h, 0.0, 100.0), 0.0, "held at u_min");
}

#[test]
fn values_out_of_range_are_refused_with_the_reason() {
    let params = Params::defaults(&{{Type}}::INFO).with("kc", Shape::scalar(), &[250.0]);
    let refused = Harness::<{{Type}}>::new(&params, PERIOD).err().unwrap();
    assert_eq!(refused, "parameter 'kc' must be within [0, 100], got 250");
    let mut h = controller(&[1.0], &[0.0]);
    assert!(h.set_param(PORT_KC, &[-1.0]).unwrap_err().contains("within [0, 100]"));
    assert!(h.set_param(PORT_U_MAX, &[-5.0]).unwrap_err().contains("u_min < u_max"));
    assert_eq!(step(&mut h, 1.0, 0.0), 1.0, "a refused change leaves the controller as it was");
}

#[test]
fn manual_to_auto_starts_from_the_operators_output() {
    let mut h = controller(&[2.0], &[50.0]);
    step(&mut h, 10.0, 8.0);
    h.set_mode(Mode::Manual).unwrap();
    step(&mut h, 10.0, 8.0);
    h.set_output(OUT_U, &[30.0]); // the operator moves the valve
    h.set_mode(Mode::Auto).unwrap();
    assert_eq!(step(&mut h, 10.0, 8.0), 30.0, "no bump");
    assert_eq!(step(&mut h, 10.0, 9.0), 30.0 - 2.0, "then the law, from there");
}

#[test]
fn a_new_gain_does_not_move_the_output() {
    let mut h = controller(&[2.0], &[50.0]);
    assert_eq!(step(&mut h, 10.0, 6.0), 58.0);
    h.set_param(PORT_KC, &[5.0]).unwrap();
    assert_eq!(step(&mut h, 10.0, 6.0), 58.0, "same error, same output");
    assert_eq!(step(&mut h, 10.0, 7.0), 58.0 - 5.0, "the new gain acts on changes of the error");
}

#[test]
fn a_saved_state_continues_exactly_in_a_new_instance() {
    let mut a = controller(&[2.0], &[50.0]);
    a.set_mode(Mode::Manual).unwrap();
    step(&mut a, 10.0, 8.0);
    a.set_output(OUT_U, &[42.0]);
    step(&mut a, 10.0, 8.0);
    a.set_mode(Mode::Auto).unwrap();
    let mut b = controller(&[2.0], &[50.0]);
    b.act.load_state(&a.act.save_state()).unwrap();
    for y in [8.0, 8.5, 9.0] {
        assert_eq!(step(&mut a, 10.0, y).to_bits(), step(&mut b, 10.0, y).to_bits());
    }
    assert!(b.act.load_state(&[0; 8]).is_err(), "a state of another size is refused");
}

#[test]
fn the_harness_finds_the_saved_state_complete() {
    // The SDK's check: one instance continued, one restored from its saved state, every output
    // compared bit for bit. Keep it passing as the state grows: snapshots and hot swap rely on it.
    let params = Params::defaults(&{{Type}}::INFO).with("kc", Shape::scalar(), &[2.0]);
    Harness::<{{Type}}>::check_resume(&params, PERIOD, 5, 10, |t, h| {
        h.set_input(IN_SP, &[10.0]);
        h.set_input(IN_Y, &[0.5 * t as f64]);
    })
    .unwrap();
}
