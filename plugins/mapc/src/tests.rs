//! The `mapc` ACT driven by hand-made free and step responses: the move it applies against the
//! cost's minimum worked out here, a closed loop on a model-based predictor of the simplest kind
//! (the model run on from its state, plus the current model error), limits, external reset,
//! modes, faults and bad inputs.

use super::*;
use multicon_control::{Filter, step_response};
use multicon_multistep::{out, params_with};
use multicon_sdk::Mode;
use multicon_sdk::harness::Harness;

/// Sums of ~10 products of order 1: rounding well below 1e-12; a wrong index or weight moves the
/// result by 1e-3 or more.
const TOL: f64 = 1e-12;

/// The plant/model of most tests: thermocouple 1 of the CSTH at 8 s plus a second pole and a
/// zero, delay 1 beyond the hold.
const A: [f64; 2] = [-1.2, 0.35];
const B: [f64; 2] = [0.05, 0.03];
const D: usize = 1;

fn mapc(params: &[(&str, &[f64])]) -> Harness<Mapc> {
    Harness::new(&params_with(&Mapc::INFO, params), 8.0).unwrap()
}

fn model_step(n2: usize) -> Vec<f64> {
    let mut s = vec![0.0; n2];
    step_response(&A, &B, D, &mut s);
    s
}

/// One sample with the given data; returns u.
fn sample(h: &mut Harness<Mapc>, sp: f64, y_free: &[f64], step: &[f64]) -> Result<f64, String> {
    h.set_input(IN_SP, &[sp]);
    h.set_input(IN_Y_FREE, y_free);
    h.set_input(IN_STEP, step);
    h.step()?;
    Ok(h.output(out::U)[0])
}

#[test]
fn ports_take_their_lengths_from_the_horizons() {
    let h = mapc(&[("n1", &[3.0]), ("n2", &[12.0]), ("nu", &[2.0])]);
    assert_eq!(h.output(out::W).len(), 10);
    assert_eq!(h.output(out::GAIN).len(), 10);
    assert_eq!(h.output(out::Y_PLAN).len(), 10);
    assert_eq!(h.output(out::MOVES).len(), 2);
    let shape = |name| h.act.port_shape(Mapc::INFO.port_index(name).unwrap());
    assert_eq!(shape("y_free"), Some(Shape::vector(10)));
    assert_eq!(shape("step"), Some(Shape::vector(12)));
}

#[test]
fn with_the_thesis_defaults_the_move_is_the_mean_level_least_squares_move() {
    // N1 = 1, N2 = 10, Nu = 1, Γ_y = 1, Γ_u = 0: min Σ_j (e_j − s_j ΔU)² gives
    // ΔU = Σ s_j e_j / Σ s_j², e = w − y°.
    let mut h = mapc(&[]);
    let s = model_step(10);
    let y_free: Vec<f64> = (0..10).map(|j| 35.0 + 0.1 * (j as f64 * 0.8).sin()).collect();
    h.set_output(out::U, &[50.0]);
    let u = sample(&mut h, 37.0, &y_free, &s).unwrap();
    let num: f64 = s.iter().zip(&y_free).map(|(s, y)| s * (37.0 - y)).sum();
    let den: f64 = s.iter().map(|s| s * s).sum();
    assert!((u - (50.0 + num / den)).abs() < TOL, "u = {u}, expected {}", 50.0 + num / den);
    assert!((h.output(out::DU)[0] - num / den).abs() < TOL);
    for (k, s) in h.output(out::GAIN).iter().zip(&s) {
        assert!((k - s / den).abs() < TOL);
    }
    assert_eq!(h.output(out::W), &[37.0; 10], "no setpoint filter: w = sp");
    // The plan's prediction: y° + s_j ΔU.
    for ((p, y), s) in h.output(out::Y_PLAN).iter().zip(&y_free).zip(&s) {
        assert!((p - (y + s * num / den)).abs() < TOL);
    }
}

#[test]
fn with_two_moves_and_move_weights_it_solves_the_two_by_two_normal_equations() {
    // N1 = 2, N2 = 8, Nu = 2, Γ_y per point, Γ_u = (0.2, 0.5). G columns: s_j and s_{j−1}.
    let gy = [1.0, 2.0, 0.5, 1.0, 1.0, 3.0, 1.0];
    let mut h = mapc(&[("n1", &[2.0]), ("n2", &[8.0]), ("nu", &[2.0]), ("gamma_y", &gy), ("gamma_u", &[0.2, 0.5])]);
    let s = model_step(8);
    let e: Vec<f64> = (0..7).map(|r| 1.0 - 0.1 * r as f64).collect();
    let y_free: Vec<f64> = e.iter().map(|e| 2.0 - e).collect();
    h.set_output(out::U, &[10.0]);
    let u = sample(&mut h, 2.0, &y_free, &s).unwrap();
    // [Σγ g0² + 0.2, Σγ g0 g1; Σγ g0 g1, Σγ g1² + 0.5] x = [Σγ g0 e; Σγ g1 e], j = 2..8.
    let (mut h00, mut h01, mut h11, mut r0, mut r1) = (0.2, 0.0, 0.5, 0.0, 0.0);
    for r in 0..7 {
        let j = 2 + r;
        let (g0, g1) = (s[j - 1], s[j - 2]);
        h00 += gy[r] * g0 * g0;
        h01 += gy[r] * g0 * g1;
        h11 += gy[r] * g1 * g1;
        r0 += gy[r] * g0 * e[r];
        r1 += gy[r] * g1 * e[r];
    }
    let det = h00 * h11 - h01 * h01;
    let (x0, x1) = ((h11 * r0 - h01 * r1) / det, (h00 * r1 - h01 * r0) / det);
    assert!((u - (10.0 + x0)).abs() < TOL, "u = {u}, expected {}", 10.0 + x0);
    let moves = h.output(out::MOVES);
    assert!((moves[0] - x0).abs() < TOL && (moves[1] - x1).abs() < TOL, "{moves:?} vs [{x0}, {x1}]");
}

/// The plant y = z^-(d+1) B/A U + load, and a predictor of the simplest kind (DMC's): the model
/// run in parallel, its free response from its own state, plus the current model error held
/// over the horizon.
struct Loop {
    plant: Filter,
    model: Filter,
    ahead: Filter,
    n1: usize,
    n2: usize,
}

impl Loop {
    fn new(n1: usize, n2: usize) -> Loop {
        let num = [vec![0.0; D], B.to_vec()].concat();
        let den = [vec![1.0], A.to_vec()].concat();
        let plant = Filter::new(&num, &den, 0).unwrap();
        Loop { model: plant.clone(), ahead: plant.clone(), plant, n1, n2 }
    }

    /// Tick t: the plant and model take U(t−1); returns y(t) and the free response.
    fn tick(&mut self, u_prev: f64, load: f64) -> (f64, Vec<f64>) {
        let y = self.plant.step(u_prev) + load;
        let error = y - self.model.step(u_prev);
        self.ahead.copy_histories_from(&self.model).unwrap();
        let free: Vec<f64> = (1..=self.n2).map(|_| self.ahead.step(u_prev) + error).skip(self.n1 - 1).collect();
        (y, free)
    }
}

#[test]
fn in_closed_loop_setpoints_are_tracked_and_a_load_rejected_without_offset() {
    let mut h = mapc(&[("u_min", &[-20.0]), ("u_max", &[20.0])]);
    let mut plant = Loop::new(1, 10);
    let s = model_step(10);
    let gain = (B[0] + B[1]) / (1.0 + A[0] + A[1]);
    let mut u = 0.0;
    let mut y_log = Vec::new();
    for t in 0..200 {
        let sp = if t < 20 { 0.0 } else { 1.0 };
        let load = if t < 100 { 0.0 } else { -0.5 };
        let (y, free) = plant.tick(u, load);
        u = sample(&mut h, sp, &free, &s).unwrap();
        y_log.push(y);
    }
    // Settled before the load, and again after it: no offset (to rounding: the model is exact).
    assert!((y_log[99] - 1.0).abs() < 1e-9, "y(99) = {}", y_log[99]);
    assert!((y_log[199] - 1.0).abs() < 1e-9, "y(199) = {}", y_log[199]);
    assert!((u - (1.0 + 0.5) / gain).abs() < 1e-6, "u = {u}: the load is compensated");
    assert!(y_log[100] < 0.6, "the load showed: {}", y_log[100]);
    assert!(y_log[..20].iter().all(|y| y.abs() < 1e-12), "nothing moves before the setpoint step");
}

#[test]
fn at_a_limit_the_next_move_starts_from_the_limit_so_nothing_winds_up() {
    let mut h = mapc(&[("u_min", &[0.0]), ("u_max", &[1.0])]);
    let s = model_step(10);
    h.set_output(out::U, &[0.5]);
    // A large error: the unconstrained move would go far above 1.
    let u = sample(&mut h, 10.0, &[0.0; 10], &s).unwrap();
    assert_eq!(u, 1.0);
    assert!((h.output(out::DU)[0] - 0.5).abs() < TOL, "du is what was applied");
    assert!(h.output(out::MOVES)[0] > 10.0, "the plan itself is not limited");
    // The error reverses: the output leaves the limit at once, by this sample's move.
    let y_free = [10.5; 10];
    let u = sample(&mut h, 10.0, &y_free, &s).unwrap();
    let den: f64 = s.iter().map(|s| s * s).sum();
    let move_now: f64 = s.iter().map(|s| s * -0.5).sum::<f64>() / den;
    assert!(move_now < 0.0);
    assert!((u - (1.0 + move_now).max(0.0)).abs() < TOL, "u = {u}");
    assert!(u < 1.0);
}

#[test]
fn the_rate_limit_bounds_each_move() {
    let mut h = mapc(&[("du_max", &[0.25])]);
    let s = model_step(10);
    h.set_output(out::U, &[3.0]);
    assert_eq!(sample(&mut h, 5.0, &[0.0; 10], &s).unwrap(), 3.25);
    assert_eq!(sample(&mut h, -5.0, &[0.0; 10], &s).unwrap(), 3.0);
    assert!(
        h.act
            .set_param(Mapc::INFO.port_index("du_max").unwrap(), ValueRef { shape: Shape::scalar(), data: &[-1.0] })
            .is_err()
    );
}

#[test]
fn with_track_the_move_starts_from_the_applied_value() {
    let mut h = mapc(&[("track", &[1.0])]);
    let s = model_step(10);
    h.set_output(out::U, &[80.0]);
    h.set_input(IN_U_TRACK, &[50.0]);
    let u = sample(&mut h, 1.0, &[1.0; 10], &s).unwrap();
    assert_eq!(u, 50.0, "zero error: U(t) = U(t-1) = u_track, not the held 80");
    // Switched off on line: the held output again.
    h.act.set_param(PORT_TRACK, ValueRef { shape: Shape::flag(), data: &[0.0] }).unwrap();
    h.set_output(out::U, &[80.0]);
    assert_eq!(sample(&mut h, 1.0, &[1.0; 10], &s).unwrap(), 80.0);
}

#[test]
fn in_manual_the_operator_owns_the_output_and_auto_goes_on_from_it() {
    let mut h = mapc(&[]);
    let s = model_step(10);
    h.set_output(out::U, &[10.0]);
    h.set_mode(Mode::Manual).unwrap();
    h.set_output(out::U, &[42.0]);
    assert_eq!(sample(&mut h, 5.0, &[0.0; 10], &s).unwrap(), 42.0, "not written in manual");
    assert_eq!(h.output(out::DU)[0], 0.0);
    assert!(h.output(out::GAIN)[9] > 0.0, "the law still runs: its outputs are there to study");
    h.set_mode(Mode::Auto).unwrap();
    // Zero error: no bump.
    assert_eq!(sample(&mut h, 1.0, &[1.0; 10], &s).unwrap(), 42.0);
    let u = sample(&mut h, 2.0, &[1.0; 10], &s).unwrap();
    let den: f64 = s.iter().map(|s| s * s).sum();
    assert!((u - (42.0 + s.iter().sum::<f64>() / den)).abs() < TOL);
}

#[test]
fn the_setpoint_filter_shapes_w_and_tracks_y_in_manual() {
    let r_num = [0.4];
    let r_den = [1.0, -0.6];
    let mut h = mapc(&[("sp_filter", &[1.0]), ("r_num", &r_num), ("r_den", &r_den), ("sp_track", &[1.0])]);
    let s = model_step(10);
    sample(&mut h, 1.0, &[1.0; 10], &s).unwrap();
    assert!(h.output(out::W).iter().all(|&w| (w - 1.0).abs() < TOL), "at rest at the first setpoint");
    sample(&mut h, 2.0, &[1.0; 10], &s).unwrap();
    // w(t) = 0.6 + 0.8 = 1.4; w(t+j) = 2 − 0.6^(j+1).
    for (i, w) in h.output(out::W).iter().enumerate() {
        let j = i as i32 + 1;
        assert!((w - (2.0 - 0.6f64.powi(j + 1))).abs() < TOL, "w(t+{j}) = {w}");
    }
    // In manual with sp_track the filter restarts at y each sample.
    h.set_mode(Mode::Manual).unwrap();
    h.set_input(IN_Y, &[5.0]);
    sample(&mut h, 2.0, &[1.0; 10], &s).unwrap();
    // From rest at 5: w(t) = 0.4·2 + 0.6·5 = 3.8, w(t+1) = 0.4·2 + 0.6·3.8.
    assert!((h.output(out::W)[0] - (0.8 + 0.6 * 3.8)).abs() < TOL, "{:?}", h.output(out::W));
    // A filter with a steady-state offset is refused on line, and at creation.
    let port = Mapc::INFO.port_index("r_num").unwrap();
    let err = h.act.set_param(port, ValueRef { shape: Shape::vector(1), data: &[0.5] }).unwrap_err();
    assert!(err.contains("must be 1"), "{err}");
    let mut p = Params::defaults(&Mapc::INFO);
    p = p.with("r_num", Shape::vector(1), &[0.5]).with("r_den", Shape::vector(2), &r_den);
    assert!(Harness::<Mapc>::new(&p, 8.0).is_err());
}

#[test]
fn a_set_fault_flag_fails_the_step_with_the_reason() {
    let mut h = mapc(&[]);
    let s = model_step(10);
    h.set_input(IN_FAULT, &[1.0]);
    let err = sample(&mut h, 1.0, &[0.0; 10], &s).unwrap_err();
    assert!(err.contains("'fault' is set") && err.contains("kfp"), "{err}");
    h.set_input(IN_FAULT, &[0.0]);
    sample(&mut h, 1.0, &[0.0; 10], &s).unwrap();
}

#[test]
fn bad_inputs_and_horizons_are_refused_with_their_reason() {
    let mut h = mapc(&[]);
    // A model whose delay reaches beyond N2 = 10.
    let mut late = vec![0.0; 10];
    step_response(&A, &B, 10, &mut late);
    let err = sample(&mut h, 1.0, &[0.0; 10], &late).unwrap_err();
    assert!(err.contains("N2 must exceed the model's delay"), "{err}");
    let s = model_step(10);
    let mut y_free = [0.0; 10];
    y_free[3] = f64::NAN;
    assert!(sample(&mut h, 1.0, &y_free, &s).unwrap_err().contains("y_free"));
    assert!(sample(&mut h, f64::INFINITY, &[0.0; 10], &s).unwrap_err().contains("setpoint"));
    let mut bad_step = s.clone();
    bad_step[0] = f64::NAN;
    assert!(sample(&mut h, 1.0, &[0.0; 10], &bad_step).is_err());
    // Configs that cannot work.
    for (name, value) in [("n1", 0.0), ("nu", 11.0), ("n1", 11.0)] {
        let v = [value];
        let p = Params::defaults(&Mapc::INFO).with(name, Shape::scalar(), &v);
        assert!(Harness::<Mapc>::new(&p, 8.0).is_err(), "{name} = {value}");
    }
    let p = Params::defaults(&Mapc::INFO).with("gamma_y", Shape::vector(3), &[1.0, 1.0, 1.0]);
    let err = Harness::<Mapc>::new(&p, 8.0).err().unwrap();
    assert!(err.contains("gamma_y"), "{err}");
    let p = Params::defaults(&Mapc::INFO).with("u_min", Shape::scalar(), &[5.0]).with("u_max", Shape::scalar(), &[1.0]);
    assert!(Harness::<Mapc>::new(&p, 8.0).is_err());
}

#[test]
fn weights_change_on_line_and_a_bad_weight_is_refused() {
    let mut h = mapc(&[("nu", &[2.0]), ("gamma_u", &[0.0, 0.0])]);
    let port = Mapc::INFO.port_index("gamma_u").unwrap();
    assert!(h.act.set_param(port, ValueRef { shape: Shape::vector(2), data: &[1.0, -1.0] }).is_err());
    h.act.set_param(port, ValueRef { shape: Shape::vector(2), data: &[1.0, 1.0] }).unwrap();
    let s = model_step(10);
    h.set_output(out::U, &[0.0]);
    let heavy = sample(&mut h, 1.0, &[0.0; 10], &s).unwrap();
    h.act.set_param(port, ValueRef { shape: Shape::vector(2), data: &[0.0, 0.0] }).unwrap();
    h.set_output(out::U, &[0.0]);
    let light = sample(&mut h, 1.0, &[0.0; 10], &s).unwrap();
    assert!(0.0 < heavy && heavy < light, "a move weight makes the move smaller: {heavy} vs {light}");
    let fixed = Mapc::INFO.port_index("n2").unwrap();
    assert!(h.act.set_param(fixed, ValueRef { shape: Shape::scalar(), data: &[5.0] }).is_err());
}

#[test]
fn a_saved_state_resumes_bit_for_bit() {
    // The setpoint trajectory's filters are state; the rest is recomputed every sample.
    let p = params_with(&Mapc::INFO, &[("sp_filter", &[1.0]), ("r_num", &[0.3]), ("r_den", &[1.0, -0.7])]);
    Harness::<Mapc>::check_resume(&p, 8.0, 30, 40, |t, h| {
        let n2 = 10;
        let step: Vec<f64> = (1..=n2).map(|j| 1.0 - 0.8f64.powi(j)).collect::<Vec<f64>>();
        h.set_input(IN_SP, &[if (5..45).contains(&t) { 37.0 } else { 35.0 }]);
        h.set_input(IN_Y_FREE, &vec![35.0 + 0.1 * (0.37 * t as f64).sin(); n2 as usize]);
        h.set_input(IN_STEP, &step);
        h.set_input(IN_U_TRACK, &[50.0]);
    })
    .unwrap();
}

#[test]
fn a_state_of_another_shape_is_refused_and_changes_nothing() {
    let p = params_with(&Mapc::INFO, &[("sp_filter", &[1.0]), ("r_num", &[0.3]), ("r_den", &[1.0, -0.7])]);
    let mut h = Harness::<Mapc>::new(&p, 8.0).unwrap();
    let before = h.act.save_state();
    let err = h.act.load_state(&multicon_sdk::state_to_bytes(&[1.0, 2.0])).unwrap_err();
    assert!(err.contains("setpoint trajectory"), "{err}");
    assert_eq!(h.act.load_state(&[0u8; 5]).unwrap_err(), "mapc state is a whole number of f64s, got 5 bytes");
    assert_eq!(h.act.save_state(), before);
}
