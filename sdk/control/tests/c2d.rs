//! Exact ZOH discretization (`ContinuousTf::discretize_zoh`, `fopdt`,
//! `sopdt`): (a) against python-control `c2d(sys, T, 'zoh')` for delay-free
//! plants, (b) step responses with fractional dead time against analytic
//! continuous step responses at the sampling instants, (c) the CSTH models
//! of thesis Table 5.1.

use multicon_control::{ContinuousTf, DiscreteTf, fopdt, sopdt, split_dead_time};

#[allow(dead_code, clippy::approx_constant, clippy::excessive_precision)]
mod reference {
    include!("reference/reference_data.rs");
}

/// `|got - want| <= rel·|want| + 1e-14·max|want|`, element-wise. The small
/// absolute floor only matters for coefficients that are exactly 0 on one
/// side and rounding noise on the other (scipy's ss2tf).
fn assert_coeffs(name: &str, got: &[f64], want: &[f64], rel: f64) {
    assert_eq!(got.len(), want.len(), "{name}: {got:?} vs {want:?}");
    let scale = want.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= rel * w.abs() + 1e-14 * scale, "{name}[{i}]: {g:e} vs {w:e} (diff {:e})", g - w);
    }
}

#[test]
fn delay_free_matches_python_control_c2d() {
    assert!(reference::C2D.len() >= 9);
    for case in reference::C2D {
        let g = ContinuousTf::new(case.num_s, case.den_s).unwrap().discretize_zoh(0.0, case.ts).unwrap();
        assert_eq!(g.delay(), 0, "{}", case.name);
        assert_eq!(g.ts(), case.ts);
        assert_coeffs(case.name, g.num(), case.num_z, 1e-9);
        assert_coeffs(case.name, g.den(), case.den_z, 1e-9);
    }
}

/// Step response of the discrete model from rest, `u(k) = 1` for `k >= 0`.
fn discrete_step(g: &DiscreteTf, n: usize) -> Vec<f64> {
    let mut f = g.to_filter();
    (0..n).map(|_| f.step(1.0)).collect()
}

/// Compare `y(k)` with the continuous step response `y_c(kT - θ)`
/// (`y_c(t) = 0` for `t <= 0`), to `tol·max(1, |y|)`.
fn assert_step_matches(name: &str, g: &DiscreteTf, theta: f64, n: usize, tol: f64, yc: impl Fn(f64) -> f64) {
    let y = discrete_step(g, n);
    let mut nonzero = 0;
    for (k, yk) in y.iter().enumerate() {
        let t = k as f64 * g.ts() - theta;
        let want = if t > 0.0 { yc(t) } else { 0.0 };
        if want.abs() > 1e-3 {
            nonzero += 1;
        }
        assert!((yk - want).abs() <= tol * want.abs().max(1.0), "{name}: k={k}: {yk} vs {want} (diff {:e})", yk - want);
    }
    assert!(nonzero > n / 2, "{name}: the test must see the response");
}

#[test]
fn fopdt_step_is_exact_at_samples() {
    for &(k, tau, theta, ts) in &[
        (0.76, 70.0, 46.0, 8.0),
        (0.75, 68.0, 78.0, 10.0),
        (-1.3, 5.0, 2.35, 1.0),
        (2.0, 3.0, 0.0, 0.7),
        (1.0, 2.0, 0.999, 1.0),
    ] {
        let g = fopdt(k, tau, theta, ts).unwrap();
        assert_step_matches("fopdt", &g, theta, 120, 1e-10, |t| k * (1.0 - (-t / tau).exp()));
    }
}

#[test]
fn sopdt_overdamped_step_is_exact_at_samples() {
    let (k, t1, t2, theta, ts) = (1.5, 20.0, 5.0, 13.3, 4.0);
    let g = sopdt(k, t1, t2, theta, ts).unwrap();
    assert_eq!(g.delay(), 3);
    assert_step_matches("sopdt", &g, theta, 100, 1e-10, |t| {
        k * (1.0 - (t1 * (-t / t1).exp() - t2 * (-t / t2).exp()) / (t1 - t2))
    });
}

#[test]
fn underdamped_second_order_step_is_exact_at_samples() {
    let (k, wn, zeta, theta, ts) = (2.0f64, 0.5f64, 0.3f64, 2.7, 1.0);
    let g =
        ContinuousTf::new(&[k * wn * wn], &[1.0, 2.0 * zeta * wn, wn * wn]).unwrap().discretize_zoh(theta, ts).unwrap();
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    assert_step_matches("underdamped", &g, theta, 80, 1e-10, |t| {
        k * (1.0 - (-zeta * wn * t).exp() * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin()))
    });
}

#[test]
fn second_order_with_zero_step_is_exact_at_samples() {
    // (3s+1)/((10s+1)(2s+1)): y(t) = 1 - 0.875 e^{-t/10} - 0.125 e^{-t/2}.
    let theta = 3.7;
    let g = ContinuousTf::new(&[3.0, 1.0], &[20.0, 12.0, 1.0]).unwrap().discretize_zoh(theta, 0.5).unwrap();
    assert_step_matches("lead-lag", &g, theta, 150, 1e-10, |t| {
        1.0 - 0.875 * (-t / 10.0).exp() - 0.125 * (-t / 2.0).exp()
    });
}

#[test]
fn biproper_step_with_fractional_delay_is_exact() {
    // (2s+1)/(s+1) = 2 - 1/(s+1): y(t) = 1 + e^{-t} for t > 0. The direct
    // feedthrough must come out one sample later when the delay has a
    // fractional part (the held input switches between samples).
    let theta = 1.3;
    let g = ContinuousTf::new(&[2.0, 1.0], &[1.0, 1.0]).unwrap().discretize_zoh(theta, 0.5).unwrap();
    assert_eq!(g.delay(), 2);
    assert_eq!(g.num()[0], 0.0);
    assert_step_matches("biproper", &g, theta, 30, 1e-10, |t| 1.0 + (-t).exp());
    // Integer delay: the feedthrough appears at k = d exactly.
    let g = ContinuousTf::new(&[2.0, 1.0], &[1.0, 1.0]).unwrap().discretize_zoh(1.0, 0.5).unwrap();
    let y = discrete_step(&g, 4);
    assert_eq!(y[1], 0.0);
    assert!((y[2] - 2.0).abs() < 1e-15);
}

#[test]
fn integrating_plant_step_is_exact_at_samples() {
    // 1/(s(s+1)): y(t) = t - 1 + e^{-t}.
    let theta = 0.7;
    let g = ContinuousTf::new(&[1.0], &[1.0, 1.0, 0.0]).unwrap().discretize_zoh(theta, 0.5).unwrap();
    assert_eq!(g.dc_gain(), None);
    assert_step_matches("integrator", &g, theta, 60, 1e-10, |t| t - 1.0 + (-t).exp());
}

/// Thesis Table 5.1 (section 5.5.1): CSTH thermocouple models, sampled at
/// the recommended 8 s and 10 s. The modified z-transform of
/// `K e^{-θs}/(τs+1)` with `θ = dT + τ'` is
/// `z^-d (b1 z^-1 + b2 z^-2)/(1 - a z^-1)`, `a = e^{-T/τ}`,
/// `b1 = K(1 - e^{-(T-τ')/τ})`, `b2 = K(e^{-(T-τ')/τ} - a)` (b2 = 0 when
/// τ' = 0).
#[test]
fn thesis_table_5_1_csth_models() {
    // (gain, tau, theta, T, expected d, expected tau')
    let cases = [
        (0.76, 70.0, 8.0, 8.0, 1, 0.0),
        (0.76, 70.0, 46.0, 8.0, 5, 6.0),
        (0.75, 68.0, 78.0, 8.0, 9, 6.0),
        (0.76, 70.0, 8.0, 10.0, 0, 8.0),
        (0.76, 70.0, 46.0, 10.0, 4, 6.0),
        (0.75, 68.0, 78.0, 10.0, 7, 8.0),
    ];
    for (k, tau, theta, ts, d, frac) in cases {
        let (gd, gf) = split_dead_time(theta, ts).unwrap();
        assert_eq!(gd, d, "θ={theta} T={ts}");
        assert!((gf - frac).abs() < 1e-12, "θ={theta} T={ts}: τ'={gf}");
        let g = fopdt(k, tau, theta, ts).unwrap();
        assert_eq!(g.delay(), d);
        let a = (-ts / tau).exp();
        let e = (-(ts - frac) / tau).exp();
        let want_num: Vec<f64> =
            if frac == 0.0 { vec![0.0, k * (1.0 - a)] } else { vec![0.0, k * (1.0 - e), k * (e - a)] };
        assert_coeffs("table 5.1 num", g.num(), &want_num, 1e-12);
        assert_coeffs("table 5.1 den", g.den(), &[1.0, -a], 1e-14);
        assert!((g.dc_gain().unwrap() - k).abs() < 1e-12);
    }
}

/// Thesis section 2.7 uses, for thermocouple #1 at T = 8 s,
/// B = 0.082 z^-1, A = 1 - 0.892 z^-1, d = 1: the rounded exact ZOH model.
#[test]
fn thesis_section_2_7_model_is_zoh_of_tc1() {
    let g = fopdt(0.76, 70.0, 8.0, 8.0).unwrap();
    assert_eq!(g.delay(), 1);
    assert_eq!(g.num().len(), 2);
    assert_eq!(g.num()[0], 0.0);
    assert!((g.num()[1] - 0.082).abs() < 5e-4);
    assert!((g.den()[1] + 0.892).abs() < 5e-4);
}

/// Trailing zeros trimmed, as the reference data is written.
fn trimmed(x: &[f64]) -> &[f64] {
    let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let end = x.iter().rposition(|v| v.abs() > 1e-13 * scale).map_or(1, |i| i + 1);
    &x[..end]
}

#[test]
fn fractional_delay_matches_an_augmented_state_space_discretization() {
    assert!(reference::FRAC_C2D.len() >= 8);
    for case in reference::FRAC_C2D {
        let g = ContinuousTf::new(case.num_s, case.den_s).unwrap().discretize_zoh(case.dead_time, case.ts).unwrap();
        assert_eq!(g.ts(), case.ts);
        let expected_delay = (case.dead_time / case.ts).floor() as usize;
        assert!(g.delay() >= expected_delay, "{}: delay {}", case.name, g.delay());
        // 1e-9 relative: both are exact; the reference goes through expm and ss2tf.
        assert_coeffs(case.name, trimmed(&g.folded_num()), case.folded_num_z, 1e-9);
        assert_coeffs(case.name, trimmed(g.den()), case.den_z, 1e-9);
    }
}
