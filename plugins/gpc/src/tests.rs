//! The `gpc` ACT against GPC worked out here by another route: the CARIMA model simulated
//! directly (its free response by running it on with the input held and no more noise, its step
//! response by simulating a unit step), and the cost minimised in closed form; then in closed
//! loop, modes, faults and bad inputs.

use super::*;
use multicon_multistep::{out, params_with};
use multicon_sdk::Mode;
use multicon_sdk::harness::Harness;

const A: [f64; 2] = [-1.5, 0.56];
const B: [f64; 2] = [0.3, 0.15];
const D: usize = 2;
/// (1 − 0.6 z^-1)²
const T: [f64; 3] = [1.0, -1.2, 0.36];

fn gpc(params: &[(&str, &[f64])]) -> Harness<Gpc> {
    let model: [(&str, &[f64]); 4] = [("na", &[2.0]), ("nb", &[2.0]), ("delay", &[D as f64]), ("t", &T)];
    let all: Vec<_> = model.iter().chain(params).copied().collect();
    let mut h = Harness::new(&params_with(&Gpc::INFO, &all), 1.0).unwrap();
    h.set_input(IN_A, &A);
    h.set_input(IN_B, &B);
    h
}

/// The CARIMA plant AΔ y(t) = z^-d B ΔU(t−1) + T ξ(t), stepped one sample at a time from rest at
/// (u0, y0), by its difference equation.
#[derive(Clone)]
struct Plant {
    a_delta: Vec<f64>,
    b_delayed: Vec<f64>,
    /// Newest first: y(t−1), y(t−2), ...; ΔU(t−2), ...; ξ(t−1), ...
    y: Vec<f64>,
    du: Vec<f64>,
    xi: Vec<f64>,
    last_u: f64,
}

impl Plant {
    fn new(y0: f64, u0: f64) -> Plant {
        let a_delta = vec![1.0, A[0] - 1.0, A[1] - A[0], -A[1]];
        let b_delayed = [vec![0.0; D], B.to_vec()].concat();
        Plant { y: vec![y0; 3], du: vec![0.0; b_delayed.len()], xi: vec![0.0; T.len()], a_delta, b_delayed, last_u: u0 }
    }

    /// y(t) after U(t−1) = `u` and noise ξ(t).
    fn tick(&mut self, u: f64, xi: f64) -> f64 {
        self.du.rotate_right(1);
        self.du[0] = u - self.last_u;
        self.last_u = u;
        self.xi.rotate_right(1);
        self.xi[0] = xi;
        let mut y = 0.0;
        for (c, past) in self.a_delta[1..].iter().zip(&self.y) {
            y -= c * past;
        }
        for (c, du) in self.b_delayed.iter().zip(&self.du) {
            y += c * du;
        }
        for (c, e) in T.iter().zip(&self.xi) {
            y += c * e;
        }
        self.y.rotate_right(1);
        self.y[0] = y;
        y
    }

    /// y(t+1..=t+n) with the input held at `u` (= U(t−1)) and no more noise.
    fn run_on(&self, u: f64, n: usize) -> Vec<f64> {
        let mut copy = self.clone();
        (0..n).map(|_| copy.tick(u, 0.0)).collect()
    }
}

/// Step response of z^-(d+1) B/A by simulating a unit step through the plant without noise.
fn simulated_step(n: usize) -> Vec<f64> {
    let mut p = Plant::new(0.0, 0.0);
    // U steps at t = 0: the plant sees it from tick 1 (u(1) = U(0) = 1); y(0) = 0.
    p.tick(0.0, 0.0);
    (0..n).map(|_| p.tick(1.0, 0.0)).collect()
}

fn noise(k: usize) -> f64 {
    if k == 0 { 0.0 } else { 0.03 * ((k as f64 * 2.3).sin() + 0.4 * (k as f64 * 0.77).cos()) }
}

#[test]
fn each_move_is_the_least_squares_move_on_the_simulated_model() {
    // Defaults N1 = 1, N2 = 10, Nu = 1, Γ_u = 0: ΔU = Σ s_j (w − y°_j) / Σ s_j².
    let mut h = gpc(&[("u_min", &[0.0]), ("u_max", &[100.0])]);
    let (y0, u0) = (35.0, 50.0);
    let mut plant = Plant::new(y0, u0);
    let s = simulated_step(10);
    let s2: f64 = s.iter().map(|s| s * s).sum();
    let mut u = u0;
    h.set_output(out::U, &[u0]);
    for t in 0..80 {
        let sp = if t < 10 { y0 } else { y0 + 2.0 };
        let y = plant.tick(u, noise(t));
        // The prediction by running the model on: what y° must be.
        let free = plant.run_on(u, 10);
        h.set_input(IN_U, &[u]);
        h.set_input(IN_Y, &[y]);
        h.set_input(IN_SP, &[sp]);
        h.step().unwrap();
        for (j, (p, f)) in h.output(OUT_Y_FREE).iter().zip(&free).enumerate() {
            // Signals of order 50 through fourth-order recursions: rounding ~1e-12.
            assert!((p - f).abs() < 1e-9, "t = {t}, j = {}: y° {p} vs simulated {f}", j + 1);
        }
        let du: f64 = s.iter().zip(&free).map(|(s, f)| s * (sp - f)).sum::<f64>() / s2;
        let expected = (u + du).clamp(0.0, 100.0);
        let got = h.output(out::U)[0];
        assert!((got - expected).abs() < 1e-9, "t = {t}: u = {got}, expected {expected}");
        u = got;
    }
}

#[test]
fn in_closed_loop_the_setpoint_is_reached_and_a_load_rejected_without_offset() {
    let mut h = gpc(&[("nu", &[2.0]), ("gamma_u", &[0.1])]);
    let mut plant = Plant::new(0.0, 0.0);
    let mut u = 0.0;
    let mut y = 0.0;
    for t in 0..300 {
        let sp = if t < 10 { 0.0 } else { 1.0 };
        // A step load on the output from t = 150: ΔA y gets T ξ with one ξ step.
        let xi = if t == 150 { -0.4 } else { 0.0 };
        y = plant.tick(u, xi);
        h.set_input(IN_U, &[u]);
        h.set_input(IN_Y, &[y]);
        h.set_input(IN_SP, &[sp]);
        h.step().unwrap();
        u = h.output(out::U)[0];
        if t == 149 {
            assert!((y - 1.0).abs() < 1e-9, "settled before the load: {y}");
        }
    }
    assert!((y - 1.0).abs() < 1e-9, "no offset after the load: {y}");
}

#[test]
fn in_manual_the_predictor_follows_the_operator_and_auto_goes_on_from_the_applied_input() {
    let mut h = gpc(&[]);
    let mut plant = Plant::new(0.0, 10.0);
    h.set_mode(Mode::Manual).unwrap();
    h.set_output(out::U, &[10.0]);
    let mut u = 10.0;
    for t in 0..200 {
        if t == 5 {
            u = 14.0; // the operator moves the output
            h.set_output(out::U, &[u]);
        }
        let y = plant.tick(u, 0.0);
        h.set_input(IN_U, &[u]);
        h.set_input(IN_Y, &[y]);
        h.set_input(IN_SP, &[y]);
        h.step().unwrap();
        assert_eq!(h.output(out::U)[0], u, "not written in manual");
        assert_eq!(h.output(out::DU)[0], 0.0);
    }
    // Settled at the operator's input (steady-state gain 0.45/0.06 = 7.5, from rest at 0 with
    // the input 4 up: y = 30): with sp there and the input held, no move.
    h.set_mode(Mode::Auto).unwrap();
    let y = plant.tick(u, 0.0);
    assert!((y - 30.0).abs() < 1e-9);
    h.set_input(IN_U, &[u]);
    h.set_input(IN_Y, &[y]);
    h.set_input(IN_SP, &[30.0]);
    h.step().unwrap();
    assert!((h.output(out::U)[0] - 14.0).abs() < 1e-9, "bumpless: {}", h.output(out::U)[0]);
}

#[test]
fn after_a_gap_in_the_samples_the_predictor_starts_again_at_rest() {
    let mut h = gpc(&[]);
    let mut plant = Plant::new(0.0, 0.0);
    for t in 0..30 {
        let y = plant.tick(if t < 5 { 0.0 } else { 1.0 }, 0.0);
        h.set_input(IN_U, &[if t < 5 { 0.0 } else { 1.0 }]);
        h.set_input(IN_Y, &[y]);
        h.step().unwrap();
    }
    // Ticks lost (the task was held); the next sample is treated as a steady state there: the
    // free response is the measurement.
    h.tick += 7;
    h.set_input(IN_Y, &[3.0]);
    h.step().unwrap();
    assert!(h.output(OUT_Y_FREE).iter().all(|y| (y - 3.0).abs() < 1e-12), "{:?}", h.output(OUT_Y_FREE));
}

#[test]
fn faults_bad_models_and_bad_settings_are_refused_with_their_reason() {
    let mut h = gpc(&[]);
    h.set_input(IN_FAULT, &[1.0]);
    let err = h.step().unwrap_err();
    assert!(err.contains("'fault' is set") && err.contains("rls"), "{err}");
    h.set_input(IN_FAULT, &[0.0]);
    h.set_input(IN_A, &[f64::NAN, 0.0]);
    assert!(h.step().unwrap_err().contains("model a, b"));
    h.set_input(IN_A, &A);
    h.set_input(IN_B, &[0.0, 0.0]);
    assert!(h.step().unwrap_err().contains("N2 must exceed"), "a zero B (an unwired input) says so");
    h.set_input(IN_B, &B);
    h.set_input(IN_Y, &[f64::NAN]);
    assert!(h.step().is_err());
    // An unstable T-filter.
    let p = Params::defaults(&Gpc::INFO).with("t", Shape::vector(2), &[1.0, -1.1]);
    let err = Harness::<Gpc>::new(&p, 1.0).err().unwrap();
    assert!(err.contains("T-filter") && err.contains("stable"), "{err}");
    // A horizon the delay outlasts: N2 = 2 with d = 2 (U(t) reaches y(t+3)).
    let mut h = gpc(&[("n2", &[2.0])]);
    h.set_input(IN_Y, &[0.0]);
    assert!(h.step().unwrap_err().contains("N2 must exceed"));
    let port = Gpc::INFO.port_index("t").unwrap();
    assert!(h.act.set_param(port, ValueRef { shape: Shape::vector(3), data: &T }).is_err(), "T is fixed");
}

#[test]
fn a_saved_state_resumes_bit_for_bit() {
    // The CARIMA predictor's data filters and histories, the setpoint trajectory and the last tick.
    let p = params_with(
        &Gpc::INFO,
        &[
            ("na", &[1.0]),
            ("nb", &[2.0]),
            ("delay", &[1.0]),
            ("t", &[1.0, -0.8]),
            ("sp_filter", &[1.0]),
            ("r_num", &[0.3]),
            ("r_den", &[1.0, -0.7]),
        ],
    );
    Harness::<Gpc>::check_resume(&p, 8.0, 30, 40, |t, h| {
        let t = t as f64;
        h.set_input(IN_U, &[50.0 + (0.37 * t).sin()]);
        h.set_input(IN_Y, &[35.0 + (0.21 * t).cos()]);
        h.set_input(IN_SP, &[if (5.0..45.0).contains(&t) { 37.0 } else { 35.0 }]);
        h.set_input(IN_A, &[-0.89]);
        h.set_input(IN_B, &[0.05, 0.03]);
    })
    .unwrap();
}
