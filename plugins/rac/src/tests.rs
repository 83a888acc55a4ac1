//! The RAC against the mathematics it implements, recomputed here from the thesis's equations by
//! another route: the true F' and G of a known process from the Diophantine identity (eq. 3.5.5)
//! and the split F = F'Δ + T'(1) (eq. 3.5.15), a process simulated by its own difference
//! equation, and the augmented output Z = P Y + Q U(t−k) filtered independently.

use super::*;
use multicon_control::augmented::{augmented_polynomials, max_zero_modulus};
use multicon_control::{Filter, diophantine, poly};
use multicon_sdk::harness::Harness;

const IN: (usize, usize, usize) = (IN_SP, IN_Y, IN_U);

/// The test process: A y = B U(t−k), A = 1 − 1.2 z^-1 + 0.35 z^-2 (poles 0.5, 0.7),
/// B = 0.5 + 0.3 z^-1 (zero −0.6), k = 2 (delay 1 beyond the hold).
const A: [f64; 3] = [1.0, -1.2, 0.35];
const B: [f64; 2] = [0.5, 0.3];
const K: usize = 2;
/// Weightings with every part non-trivial: P = 2 − z^-1 (P(1) = 1), Q = 0.5Δ/(1 − 0.3 z^-1),
/// R = 0.4/(1 − 0.6 z^-1), T = 1 − 0.6 z^-1.
const PN: [f64; 2] = [2.0, -1.0];
const QN: [f64; 2] = [0.5, -0.5];
const QD: [f64; 2] = [1.0, -0.3];
const RN: [f64; 1] = [0.4];
const RD: [f64; 2] = [1.0, -0.6];
const TN: [f64; 2] = [1.0, -0.6];

/// y(t) = −Σ a_i y(t−i) + Σ b_j U(t−k−j), at rest at 0 before t = 0.
struct Process {
    y: Vec<f64>,
    u: Vec<f64>,
}

impl Process {
    fn new() -> Process {
        Process { y: Vec::new(), u: Vec::new() }
    }
    /// Y(t) from the inputs up to U(t−1).
    fn output(&mut self) -> f64 {
        let t = self.y.len();
        let past = |v: &[f64], lag: usize| if lag <= t && t - lag < v.len() { v[t - lag] } else { 0.0 };
        let mut y = 0.0;
        for (j, b) in B.iter().enumerate() {
            y += b * past(&self.u, K + j);
        }
        for (i, a) in A.iter().enumerate().skip(1) {
            y -= a * past(&self.y, i);
        }
        self.y.push(y);
        y
    }
    fn apply(&mut self, u: f64) {
        self.u.push(u);
    }
}

/// The weightings P = Pn, Q = Qn/Qd and T = Tn of a test.
struct Weights<'a> {
    pn: &'a [f64],
    qn: &'a [f64],
    qd: &'a [f64],
    tn: &'a [f64],
}

const TEST_WEIGHTS: Weights<'static> = Weights { pn: &PN, qn: &QN, qd: &QD, tn: &TN };

/// θ = [F', G] of the process under the weightings `w`, from the Diophantine identity.
fn theta_of(w: &Weights<'_>) -> (Vec<f64>, Vec<f64>) {
    let (a_aug, b_aug) = augmented_polynomials(&A, &B, 0, (w.pn, &[1.0]), (w.qn, w.qd));
    let t_prime = poly::mul(&poly::mul(w.tn, w.pn), w.qd);
    let d = diophantine(&t_prime, &poly::delta(&a_aug), K).unwrap();
    // F = F'Δ + T'(1): F'_0 = F_0 − T'(1), F'_j = F_j + F'_{j−1}; the last must close to zero.
    let t1 = poly::at_one(&t_prime);
    let mut f_prime = Vec::new();
    let mut acc = -t1;
    for fj in &d.f {
        acc += fj;
        f_prime.push(acc);
    }
    assert!(f_prime.pop().unwrap().abs() < 1e-12, "F(1) = T'(1)");
    (f_prime, poly::mul(&d.e, poly::trim(&b_aug)))
}

fn true_theta() -> (Vec<f64>, Vec<f64>) {
    theta_of(&TEST_WEIGHTS)
}

/// The ACT for the test process with θ(0) the true θ and estimation off, plus `extra` parameters.
fn at_the_truth(extra: &[(&str, &[f64])]) -> Harness<RacAct> {
    let (f, g) = true_theta();
    let theta: Vec<f64> = f.iter().chain(&g).copied().collect();
    let mut all: Vec<(&str, &[f64])> = vec![("theta0", &theta), ("estimate", &[0.0])];
    all.extend_from_slice(extra);
    Harness::<RacAct>::new(&params(&all), 1.0).unwrap()
}

/// Parameters for the test process, with `extra` overrides.
fn params<'a>(extra: &[(&str, &'a [f64])]) -> Params<'a> {
    let base: [(&str, &'a [f64]); 10] = [
        ("delay", &[1.0]),
        ("na", &[2.0]),
        ("nb", &[2.0]),
        ("p_num", &PN),
        ("q_num", &QN),
        ("q_den", &QD),
        ("r_num", &RN),
        ("r_den", &RD),
        ("t_num", &TN),
        ("ident_samples", &[0.0]),
    ];
    let mut p = Params::defaults(&RacAct::INFO);
    for (name, data) in base.into_iter().chain(extra.iter().copied()) {
        let declared = PORTS.iter().find(|p| p.name == name).expect("a parameter").shape;
        let shape =
            if declared.kind == multicon_sdk::Kind::Vector { Shape::vector(data.len() as u32) } else { declared };
        p = p.with(name, shape, data);
    }
    p
}

/// A pseudo-random ±1 sequence (7-bit LFSR).
fn prbs(n: usize) -> Vec<f64> {
    let mut reg: u32 = 0x41;
    (0..n)
        .map(|_| {
            let bit = ((reg >> 6) ^ (reg >> 5)) & 1;
            reg = ((reg << 1) | bit) & 0x7f;
            if reg & 1 == 1 { 1.0 } else { -1.0 }
        })
        .collect()
}

fn set(h: &mut Harness<RacAct>, sp: f64, y: f64, u: f64) {
    h.set_input(IN.0, &[sp]);
    h.set_input(IN.1, &[y]);
    h.set_input(IN.2, &[u]);
}

fn out(h: &Harness<RacAct>, port: usize) -> f64 {
    h.output(port)[0]
}

#[test]
fn the_orders_are_those_of_the_diophantine_identity() {
    let h = Harness::<RacAct>::new(&params(&[]), 1.0).unwrap();
    let (f, g) = true_theta();
    assert_eq!((h.act.rac.structure.nf, h.act.rac.structure.ng), (f.len(), g.len()));
    assert_eq!((f.len(), g.len()), (3, 5), "deg F = max(3, 3 − 2); deg G = k − 1 + deg B' = 1 + 3");
}

#[test]
fn with_the_true_parameters_the_prediction_is_exact() {
    // Open loop (manual: the test drives U), estimation off, θ = the Diophantine's: the a-priori
    // error of eq. 3.5.19 must vanish at every sample (a deterministic process fits exactly).
    let mut h = at_the_truth(&[]);
    h.mode = Mode::Manual;
    let mut plant = Process::new();
    let (mut u_prev, mut worst) = (0.0, 0.0f64);
    for u in prbs(300) {
        let y = plant.output();
        set(&mut h, 0.0, y, u_prev);
        h.step().unwrap();
        worst = worst.max(out(&h, OUT_ERROR).abs());
        plant.apply(u);
        u_prev = u;
    }
    // Rounding only: the signals are of order 1-10 over 300 samples.
    assert!(worst < 1e-12, "largest normalised prediction error {worst}");
}

#[test]
fn the_estimator_converges_to_the_true_parameters_under_excitation() {
    // P = 1, Q = 0, T = 1: the regressor is ΔY and ΔU, well conditioned under a PRBS. (With the
    // test weightings Z carries U through Q and the regressor's columns are strongly correlated:
    // the projection converges too, but over some 10^5 samples.)
    let plain = Weights { pn: &[1.0], qn: &[0.0], qd: &[1.0], tn: &[1.0] };
    let (f, g) = theta_of(&plain);
    let p =
        params(&[("dead_zone", &[0.0]), ("p_num", &[1.0]), ("q_num", &[0.0]), ("q_den", &[1.0]), ("t_num", &[1.0])]);
    let mut h = Harness::<RacAct>::new(&p, 1.0).unwrap();
    assert_eq!((h.act.rac.structure.nf, h.act.rac.structure.ng), (f.len(), g.len()));
    h.mode = Mode::Manual;
    let mut plant = Process::new();
    let mut u_prev = 0.0;
    for u in prbs(20_000) {
        let y = plant.output();
        set(&mut h, 0.0, y, u_prev);
        h.step().unwrap();
        plant.apply(u);
        u_prev = u;
    }
    let theta = h.act.rac.theta();
    for (i, (got, want)) in theta.iter().zip(f.iter().chain(&g)).enumerate() {
        // Noise-free and persistently excited: the projection converges geometrically (4 digits
        // after 5000 samples); 1e-8 after 20000 leaves a margin.
        assert!((got - want).abs() < 1e-8, "θ[{i}] = {got}, true {want}");
    }
}

/// Run the closed loop for `n` samples with setpoint `sp(t)`; per sample (y, mv, z, sp_filtered).
fn closed_loop(h: &mut Harness<RacAct>, n: usize, sp: impl Fn(usize) -> f64) -> Vec<[f64; 4]> {
    let mut plant = Process::new();
    let mut u_prev = 0.0;
    (0..n)
        .map(|t| {
            let y = plant.output();
            set(h, sp(t), y, u_prev);
            h.step().unwrap();
            let mv = out(h, OUT_MV);
            plant.apply(mv);
            u_prev = mv;
            [y, mv, out(h, OUT_Z), out(h, OUT_SP_FILTERED)]
        })
        .collect()
}

#[test]
fn the_law_puts_the_augmented_output_on_the_filtered_setpoint_k_samples_later() {
    // Eq. 3.5.18 with exact parameters is minimum-variance (dead-beat) control of Z: Z(t+k) = R Ysp(t).
    let (_, b_aug) = augmented_polynomials(&A, &B, 0, (&PN, &[1.0]), (&QN, &QD));
    assert!(max_zero_modulus(&b_aug).unwrap() < 1.0, "B' is stable, so the law is");
    let mut h = at_the_truth(&[]);
    let run = closed_loop(&mut h, 200, |t| if (t / 50) % 2 == 0 { 1.0 } else { -0.5 });
    for t in 0..run.len() - K {
        let (z_later, r_now) = (run[t + K][2], run[t][3]);
        assert!((z_later - r_now).abs() < 1e-9, "t = {t}: Z(t+k) = {z_later}, R Ysp(t) = {r_now}");
    }
    // Z as the ACT reports it is P Y + Q U(t−k), recomputed here with the plain filter.
    let (ys, us): (Vec<f64>, Vec<f64>) = run.iter().map(|r| (r[0], r[1])).unzip();
    let mut p = Filter::new(&PN, &[1.0], 0).unwrap();
    let mut q = Filter::new(&QN, &QD, K).unwrap();
    for t in 0..run.len() {
        let z = p.step(ys[t]) + q.step(us[t]);
        assert!((z - run[t][2]).abs() < 1e-12, "t = {t}");
    }
    // R = 0.4/(1 − 0.6 z^-1) has unit gain: y settles on the setpoint (P(1) = 1, Q(1) = 0).
    assert!((ys[49] - 1.0).abs() < 1e-6 && (ys[99] + 0.5).abs() < 1e-6, "{} {}", ys[49], ys[99]);
}

/// θ of the process with every G coefficient and F' scaled by `factor`: a wrong, frozen estimate.
fn wrong_theta(factor: f64, integrator: bool) -> Vec<f64> {
    let (f, g) = true_theta();
    let mut f: Vec<f64> = f.iter().map(|v| v * factor).collect();
    if !integrator {
        // F whole: F = F'Δ + T'(1), the integrator's constant folded back in (F(1) = T'(1)).
        let t1 = poly::at_one(&poly::mul(&poly::mul(&TN, &PN), &QD));
        let mut whole = poly::delta(&f);
        whole[0] += t1;
        f = whole.iter().map(|v| v * factor).collect();
    }
    f.iter().chain(g.iter().map(|v| v * factor).collect::<Vec<_>>().iter()).copied().collect()
}

#[test]
fn the_predictor_s_integrator_removes_the_offset_of_a_frozen_wrong_estimate() {
    // Estimation off (as the dead-zone freezes it), θ 20 % off. With the integrator the prediction
    // at rest is Z whatever θ: no offset. Without it (eq. 3.5.12, F estimated whole) the
    // prediction at rest is F(1)/T'(1) Z = 1.2 Z, so the law holds Z = R(1) Ysp / 1.2.
    let run_with = |integrator: bool| {
        let theta = wrong_theta(1.2, integrator);
        let flag = [f64::from(u8::from(integrator))];
        let p = params(&[("theta0", &theta), ("estimate", &[0.0]), ("integrator", &flag)]);
        let mut h = Harness::<RacAct>::new(&p, 1.0).unwrap();
        let run = closed_loop(&mut h, 400, |_| 1.0);
        run[399][0]
    };
    let (with, without) = (run_with(true), run_with(false));
    assert!((with - 1.0).abs() < 1e-9, "with the integrator y settles at {with}");
    assert!((without - 1.0 / 1.2).abs() < 1e-9, "without it at {without}, expected 1/1.2");
}

#[test]
fn identification_steps_the_input_then_control_takes_over() {
    let p = params(&[("ident_samples", &[6.0]), ("ident_hold", &[2.0]), ("ident_amplitude", &[0.5])]);
    let mut h = Harness::<RacAct>::new(&p, 1.0).unwrap();
    let mut mvs = Vec::new();
    for t in 0..8 {
        set(&mut h, 1.0, 0.0, 2.0);
        h.step().unwrap();
        mvs.push(out(&h, OUT_MV));
        assert_eq!(out(&h, OUT_IDENTIFYING) == 1.0, t < 6, "t = {t}");
        if t < 6 {
            assert_eq!(out(&h, OUT_SP_FILTERED), 0.0, "the setpoint tracks y while identifying");
        }
    }
    assert_eq!(&mvs[..6], &[2.5, 2.5, 1.5, 1.5, 2.5, 2.5], "about the input read at the start, 2.0");
}

#[test]
fn output_limits_hold_and_the_law_leaves_them_at_once() {
    // A setpoint the limit cannot reach, then one it can: the first sample after the second
    // setpoint is the law's own value, not a wound-up one (U^f is rebuilt from the clamped U).
    let mut h = at_the_truth(&[("u_max", &[1.0])]);
    let run = closed_loop(&mut h, 300, |t| if t < 150 { 10.0 } else { 0.5 });
    assert!(run[100..150].iter().all(|r| r[1] == 1.0), "held at u_max while 10 is out of reach");
    // The process gain is B(1)/A(1) = 0.8/0.15: y = 5.33 at U = 1; for 0.5 the input must fall.
    assert!(run[151][1] < 1.0, "leaves the limit on the next sample: {}", run[151][1]);
    assert!((run[299][0] - 0.5).abs() < 1e-6, "and settles on the new setpoint: {}", run[299][0]);
}

#[test]
fn manual_and_back_is_bumpless() {
    let mut h = at_the_truth(&[]);
    let mut plant = Process::new();
    let mut u_prev = 0.0;
    let gain = poly::at_one(&B) / poly::at_one(&A);
    for t in 0..300 {
        if t == 100 {
            h.set_mode(Mode::Manual).unwrap();
        }
        if t == 200 {
            h.set_mode(Mode::Auto).unwrap();
        }
        let y = plant.output();
        // In manual the operator holds 0.9; the setpoint follows y's final value before auto.
        let sp = if t < 100 { 1.0 } else { 0.9 * gain };
        set(&mut h, sp, y, u_prev);
        h.step().unwrap();
        let mv = if (100..200).contains(&t) { 0.9 } else { out(&h, OUT_MV) };
        if t == 200 {
            // At rest at the operator's value with the setpoint at y: the law keeps it.
            assert!((mv - 0.9).abs() < 1e-9, "first auto sample moves U to {mv}");
        }
        plant.apply(mv);
        u_prev = mv;
    }
}

#[test]
fn a_weighting_change_at_rest_does_not_move_the_output() {
    // At rest on the setpoint, Q changes from 0.5Δ/(1 − 0.3 z^-1) to 1.5Δ/(1 − 0.5 z^-1) and T
    // with it, as one atomic set: the filtered histories are replayed through the new filters,
    // so the law starts from the state the new weighting would have, and U does not move.
    let mut h = at_the_truth(&[]);
    let mut plant = Process::new();
    let mut u_prev = 0.0;
    let q_num = multicon_sdk::port(PORTS, Role::Parameter, "q_num");
    let q_den = multicon_sdk::port(PORTS, Role::Parameter, "q_den");
    let t_num = multicon_sdk::port(PORTS, Role::Parameter, "t_num");
    let vector = |d: &'static [f64]| ValueRef { shape: Shape::vector(d.len() as u32), data: d };
    for t in 0..200 {
        if t == 150 {
            h.act.set_param(q_num, vector(&[1.5, -1.5])).unwrap();
            h.act.set_param(q_den, vector(&[1.0, -0.5])).unwrap();
            h.act.set_param(t_num, vector(&[1.0, -0.8])).unwrap();
        }
        let y = plant.output();
        set(&mut h, 1.0, y, u_prev);
        h.step().unwrap();
        let mv = out(&h, OUT_MV);
        if t == 150 {
            assert!((mv - u_prev).abs() < 1e-9, "U moved from {u_prev} to {mv} at the change");
        }
        plant.apply(mv);
        u_prev = mv;
    }
    // Refused: a P numerator with a zero outside the unit circle (1/T' would be unstable);
    // nothing changes.
    let p_num = multicon_sdk::port(PORTS, Role::Parameter, "p_num");
    let before = h.act.rac.weightings().clone();
    let e = h.act.set_param(p_num, vector(&[1.0, -2.0])).unwrap_err();
    assert!(e.contains("minimum phase"), "{e}");
    assert_eq!(h.act.rac.weightings(), &before);
}

#[test]
fn faults_name_their_reason_and_the_return_to_auto_restarts_the_estimator() {
    let mut h = Harness::<RacAct>::new(&params(&[]), 1.0).unwrap();
    set(&mut h, 0.0, f64::NAN, 0.0);
    assert!(h.step().unwrap_err().contains("not finite"));
    // g0 = 0 in θ(0): the law cannot divide by it.
    let mut theta = vec![1.0; 8];
    theta[3] = 0.0;
    let mut h = Harness::<RacAct>::new(&params(&[("theta0", &theta)]), 1.0).unwrap();
    set(&mut h, 1.0, 0.0, 0.0);
    let e = h.step().unwrap_err();
    assert!(e.contains("g0 = 0") && e.contains("g0_min"), "{e}");
    // Non-finite parameters and bad limits are refused at create.
    assert!(Harness::<RacAct>::new(&params(&[("theta0", &[1.0; 3])]), 1.0).is_err());
    assert!(Harness::<RacAct>::new(&params(&[("u_min", &[2.0]), ("u_max", &[1.0])]), 1.0).is_err());
    assert!(Harness::<RacAct>::new(&params(&[("q_den", &[1.0, -1.0])]), 1.0).is_err());
}

#[test]
fn the_augmented_output_is_b_prime_over_a_prime_of_the_nominal_model() {
    // Nominal model = the test process but 2 samples longer delay: the output's numerator is
    // z^-k B' with the mismatch in B' (eq. 3.5.4), its denominator A' = Pd Qd A.
    let p = params(&[("a", &A[1..]), ("b", &B), ("nominal_delay", &[3.0])]);
    let mut h = Harness::<RacAct>::new(&p, 0.5).unwrap();
    set(&mut h, 0.0, 0.0, 0.0);
    h.step().unwrap();
    let (a_aug, b_aug) = augmented_polynomials(&A, &B, 2, (&PN, &[1.0]), (&QN, &QD));
    let value = h.output(OUT_AUGMENTED);
    let n = value.len() - a_aug.len() - 1;
    let (num, den) = (&value[..n], &value[n..n + a_aug.len()]);
    assert_eq!(&num[..K], &[0.0, 0.0]);
    assert!(num[K..].iter().zip(&b_aug).all(|(x, w)| (x - w).abs() < 1e-15), "{num:?} vs {b_aug:?}");
    assert!(den.iter().zip(&a_aug).all(|(x, w)| (x - w).abs() < 1e-15));
    assert_eq!(value[value.len() - 1], 0.5, "the sample time");
}

#[test]
fn a_saved_state_resumes_bit_for_bit() {
    // θ as it adapts, the raw and filtered histories, the weighting filters and the last tick.
    let p = params(&[]);
    let u = prbs(100);
    Harness::<RacAct>::check_resume(&p, 1.0, 40, 50, |t, h| {
        let k = t as usize;
        let y = (1..=k.min(30)).map(|j| 0.3 * 0.7f64.powi(j as i32 - 1) * u[k - j]).sum::<f64>();
        set(h, if k >= 10 { 1.0 } else { 0.0 }, y, u[k]);
    })
    .unwrap();
}

#[test]
fn a_rac_state_of_other_parameters_is_refused() {
    let mut h = Harness::<RacAct>::new(&params(&[]), 1.0).unwrap();
    let before = h.act.save_state();
    let err = h.act.load_state(&multicon_sdk::state_to_bytes(&[0.0; 3])).unwrap_err();
    assert!(err.starts_with("a rac state of these parameters has"), "{err}");
    assert_eq!(h.act.save_state(), before);
}
