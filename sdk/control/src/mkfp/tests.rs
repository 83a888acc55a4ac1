//! The MKFP against independent computations: the structured step against dense products, the
//! time-varying gain against the Riccati solution, C' against the characteristic polynomial of
//! Φ(I − LH), the predictions against direct simulation and against the G_f form (eq. 4.2.25)
//! run through `Filter`, and the innovations of the optimal filter against whiteness.

use super::*;
use crate::poly;
use crate::{Filter, MeasurementNoise, riccati::Dare};
use nalgebra::{DMatrix, Schur};

/// The thesis's eq. 4.2.34 at 5 s, exactly: a1 = −e^{−5/48}, b1 = 2.16 (1 − e^{−5/48}).
fn thesis_process() -> (f64, f64) {
    let a = (-5.0f64 / 48.0).exp();
    (-a, 2.16 * (1.0 - a))
}

/// Models of several shapes: first order with the delays of section 4.2.4, the CSTH's sixth
/// order with a lower-order A (section 4.5.2), an oscillatory one with ξ spread out, and d̂ = 0.
fn models() -> Vec<MkfpModel> {
    let (a1, b1) = thesis_process();
    let mut out = Vec::new();
    for d in [1, 6, 12] {
        let mut m = MkfpModel::new(1, d);
        m.set_a(&[a1]);
        m.set_b(&[b1]);
        out.push(m);
    }
    let mut csth = MkfpModel::new(6, 1);
    csth.set_a(&[-1.1, 0.25]);
    csth.set_b(&[0.05, 0.03, 0.01, 0.005, 0.0, 0.0]);
    out.push(csth);
    let mut osc = MkfpModel::new(3, 2);
    osc.set_a(&[-1.5, 0.9, -0.2]);
    osc.set_b(&[0.3, -0.1, 0.05]);
    osc.set_xi(&[0.2, 0.5, 1.0]);
    out.push(osc);
    let mut no_delay = MkfpModel::new(2, 0);
    no_delay.set_a(&[-0.7, 0.1]);
    no_delay.set_b(&[1.0, 0.5]);
    out.push(no_delay);
    out
}

fn steady(model: &MkfpModel, r1: f64, r2: f64) -> Mkfp {
    let mut f = Mkfp::new(model.clone(), 3.0);
    let mut dare = Dare::new(model.states());
    f.use_steady_state(&mut dare, r1, r2).unwrap_or_else(|e| panic!("{model:?}: {e}"));
    f
}

/// Φ(I − L H) as a nalgebra matrix.
fn closed_loop(model: &MkfpModel, l: &[f64]) -> DMatrix<f64> {
    let n = model.states();
    let mut phi = vec![0.0; n * n];
    model.dense_phi(&mut phi);
    let phi = DMatrix::from_row_slice(n, n, &phi);
    let mut i_lh = DMatrix::identity(n, n);
    for i in 0..n {
        i_lh[(i, n - 1)] -= l[i];
    }
    phi * i_lh
}

#[test]
fn the_time_varying_gain_converges_to_the_riccati_gain() {
    for model in models() {
        for (r1, r2) in [(0.125, 0.3), (0.0025, 0.3), (0.0025, 15.0)] {
            let target = steady(&model, r1, r2);
            let mut f = Mkfp::new(model.clone(), 3.0);
            // The gain does not depend on the data; 4000 steps take even R2/R1 = 6000 (filter
            // pole ≈ 0.91) to its limit.
            for _ in 0..4000 {
                f.step(0.0, 0.0, 0.0, r1, r2).unwrap();
            }
            for (i, (g, s)) in f.gain().iter().zip(target.gain()).enumerate() {
                assert!((g - s).abs() < 1e-10 * s.abs().max(1e-3), "{model:?} R2/R1 {}: l{i} {g} vs {s}", r2 / r1);
            }
            for (k, (p, s)) in f.covariance().iter().zip(target.covariance()).enumerate() {
                assert!((p - s).abs() < 1e-9 * s.abs().max(1e-3), "P[{k}] {p} vs {s}");
            }
        }
    }
}

#[test]
fn the_structured_step_equals_the_dense_step_while_the_model_changes() {
    for model in models() {
        let n = model.states();
        let mut structured = Mkfp::new(model.clone(), 3.0);
        let mut dense = DenseMkfp::new(n, 3.0);
        let mut noise = MeasurementNoise::new(1.0, 11, 0).unwrap();
        for t in 0..300 {
            // The adaptive case: A and B move a little every sample.
            let wobble = 1.0 + 0.05 * (t as f64 * 0.1).sin();
            let m = structured.model_mut();
            let a: Vec<f64> = model.a().iter().map(|a| a * wobble).collect();
            m.set_a(&a);
            let b: Vec<f64> = model.b().iter().map(|b| b / wobble).collect();
            m.set_b(&b);
            let (u, y) = ((t / 20 % 2) as f64, noise.sample());
            structured.step(u, 0.0, y, 0.01, 0.3).unwrap();
            dense.step(structured.model(), u, 0.0, y, 0.01, 0.3).unwrap();
            // Different operation order, same mathematics: rounding only.
            for i in 0..n {
                assert!((structured.state()[i] - dense.state()[i]).abs() < 1e-10, "t {t} x{i}");
                assert!((structured.gain()[i] - dense.gain()[i]).abs() < 1e-12, "t {t} l{i}");
            }
            for k in 0..n * n {
                assert!((structured.covariance()[k] - dense.covariance()[k]).abs() < 1e-11, "t {t} P[{k}]");
            }
        }
    }
}

#[test]
fn c_prime_is_the_characteristic_polynomial_of_the_filter() {
    for model in models() {
        for ratio in [2.4, 120.0, 6000.0] {
            let f = steady(&model, 0.3 / ratio, 0.3);
            let mut c = vec![0.0; innovations_len(&model)];
            innovations_polynomial(&model, f.gain(), &mut c);
            let eig = Schur::new(closed_loop(&model, f.gain())).complex_eigenvalues();
            let roots: Vec<_> = eig.iter().copied().collect();
            // z^N det(zI − Φ(I−LH)) in z^-1: the monic characteristic polynomial's coefficients.
            let char_poly = poly::from_roots(&roots);
            for k in 0..char_poly.len() {
                let got = c.get(k).copied().unwrap_or(0.0);
                // Coefficients of a polynomial are well conditioned in the matrix even where a
                // multiple root at zero is not: 1e-9.
                assert!(
                    (got - char_poly[k]).abs() < 1e-9,
                    "{model:?} ratio {ratio}: C'[{k}] {got} vs {}",
                    char_poly[k]
                );
            }
            // The poles of G_f are inside the unit circle (a stabilising gain).
            assert!(roots.iter().all(|r| r.norm() < 1.0), "{roots:?}");
        }
    }
}

#[test]
fn g_f_has_unit_steady_state_gain_for_every_model_ratio_and_horizon() {
    for model in models() {
        for ratio in [0.1, 2.4, 120.0, 6000.0, 1e6] {
            let f = steady(&model, 1.0 / ratio, 1.0);
            let mut gf = ResidualFilter::new(&model, 15).unwrap();
            for j in 1..=15 {
                gf.compute(&model, f.gain(), j).unwrap();
                let g1 = gf.dc_gain();
                // F(1) = C'(1) holds by construction up to a few ulps of the coefficients.
                assert!((g1 - 1.0).abs() < 1e-9, "{model:?} ratio {ratio} j {j}: G_f(1) = {g1}");
            }
        }
    }
}

#[test]
fn the_printed_e_and_f_of_a1_8_are_the_split_for_horizon_d() {
    // Eqs. 4.2.19-20: E = 1 + K2, F = K1 Δ + D. They satisfy C' = E AΔ + z^-d̂ F, i.e. they are
    // E_d̂, F_d̂, not the E_{d̂+1}, F_{d̂+1} that eq. 4.2.18 asks for.
    for model in models().into_iter().filter(|m| m.delay() >= 1) {
        let f = steady(&model, 0.01, 1.0);
        let (n, d, l) = (model.order(), model.delay(), f.gain());
        let k1: Vec<f64> = (0..n).map(|k| l[n - k]).collect();
        let d_poly: Vec<f64> = (0..=n).map(|k| if k == 0 { 0.0 } else { l[0] * model.xi()[n - k] }).collect();
        let printed_f = poly::add(&poly::delta(&k1), &d_poly);
        let printed_e: Vec<f64> = (0..d).map(|m| if m == 0 { 1.0 } else { l[n + d - m] }).collect();
        let mut gf = ResidualFilter::new(&model, d + 1).unwrap();
        gf.compute(&model, l, d).unwrap();
        for (k, &want) in printed_f.iter().enumerate() {
            assert!((gf.numerator()[k] - want).abs() < 1e-12, "{model:?}: F_d[{k}]");
        }
        assert!(gf.numerator()[printed_f.len()..].iter().all(|v| v.abs() < 1e-12));
        for (k, &want) in printed_e.iter().enumerate() {
            assert!((gf.e()[k] - want).abs() < 1e-12, "{model:?}: E_d[{k}]");
        }
        gf.compute(&model, l, d + 1).unwrap();
        let differs = gf
            .numerator()
            .iter()
            .zip(printed_f.iter().chain(std::iter::repeat(&0.0)))
            .any(|(a, b)| (a - b).abs() > 1e-6);
        assert!(differs, "F_(d+1) is not the printed F");
    }
}

/// y(t) of y = z^-d B/A u + offset(t), the difference equation written out.
fn simulate(a: &[f64], b: &[f64], d: usize, u: &[f64], y_rest: f64, u_rest: f64) -> Vec<f64> {
    // Deviations from the rest point (u_rest, y_rest), which has A(1) y = B(1) u plus an offset.
    let mut y: Vec<f64> = Vec::with_capacity(u.len());
    for t in 0..u.len() {
        let mut acc = 0.0;
        for (i, bi) in b.iter().enumerate() {
            let k = t as isize - d as isize - i as isize;
            acc += bi * if k >= 0 { u[k as usize] - u_rest } else { 0.0 };
        }
        for (i, ai) in a.iter().enumerate() {
            let k = t as isize - 1 - i as isize;
            acc -= ai * if k >= 0 { y[k as usize] - y_rest } else { 0.0 };
        }
        y.push(y_rest + acc);
    }
    y
}

fn input(t: usize) -> f64 {
    2.0 + (t / 9 % 3) as f64 - 0.7 * ((t * 7919) % 13 < 6) as u8 as f64
}

#[test]
fn noise_free_predictions_equal_the_simulated_model_output() {
    for model in models() {
        let (d, l) = (model.delay(), 15);
        let (a, b) = (model.a().to_vec(), model.b().to_vec());
        let u: Vec<f64> = (0..200).map(input).collect();
        // At rest at y = 5 with u = u(0) before t = 0 (x0 takes the offset A(1) 5 − B(1) u(0)).
        let y = simulate(&a, &b, d, &u, 5.0, u[0]);
        let mut f = Mkfp::new(model.clone(), 3.0);
        assert!(f.start_at_rest(u[0], 0.0, y[0]));
        let mut scratch = vec![0.0; model.states()];
        for t in 0..u.len() - l - 1 {
            f.step(u[t], 0.0, y[t], 0.01, 0.3).unwrap();
            assert!(f.innovation().abs() < 1e-9, "{model:?} t {t}: innovation {}", f.innovation());
            // Ŷ(t+j|t) with the actual inputs U(t+i) = u(t+i+1).
            scratch.copy_from_slice(f.state());
            for j in 1..=l {
                f.model().advance(&mut scratch, u[t + j], 0.0);
                let want = y[t + j];
                assert!((scratch[model.output_state()] - want).abs() < 1e-9, "{model:?} t {t} j {j}");
            }
        }
    }
}

#[test]
fn from_a_wrong_start_the_noise_free_prediction_error_dies_out() {
    for model in models() {
        let u: Vec<f64> = (0..1500).map(input).collect();
        let y = simulate(model.a(), model.b(), model.delay(), &u, 5.0, 2.0);
        let f_steady = steady(&model, 0.01, 0.3);
        let mut f = Mkfp::new(model.clone(), 3.0);
        f.set_state(&vec![0.0; model.states()], f_steady.covariance()).unwrap();
        let mut dare = Dare::new(model.states());
        f.use_steady_state(&mut dare, 0.01, 0.3).unwrap();
        let mut last = f64::NAN;
        for t in 0..u.len() {
            f.step_steady(u[t], 0.0, y[t]).unwrap();
            last = f.innovation();
        }
        // The error decays at the filter's poles (< 0.9 in modulus here).
        assert!(last.abs() < 1e-8, "{model:?}: innovation after 1500 steps {last}");
    }
}

#[test]
fn the_state_prediction_equals_the_g_f_form_of_eq_4_2_25() {
    // Ŷ(t+j|t) = z^-d̂ B/A U(t+j−1) + G_{f,j}(y(t) − z^-d̂ B/A u(t)), both parts run through
    // `Filter` from rest, against the state-space prediction of the steady filter from X̂ = 0.
    for model in models() {
        let f0 = steady(&model, 0.0025, 0.3);
        let (d, t_end) = (model.delay(), 400);
        let a_poly: Vec<f64> = std::iter::once(1.0).chain(model.a().iter().copied()).collect();
        let mut noise = MeasurementNoise::new(0.5, 3, 0).unwrap();
        let u: Vec<f64> = (0..t_end + 20).map(input).collect();
        let y: Vec<f64> = (0..t_end).map(|t| (t as f64 * 0.05).sin() * 3.0 + noise.sample()).collect();
        // m(t) = B/A u(t), the undelayed model output.
        let mut model_filter = Filter::new(model.b(), &a_poly, 0).unwrap();
        let m: Vec<f64> = u.iter().map(|&v| model_filter.step(v)).collect();
        for j in [1, d.max(1), d + 1, d + 3] {
            let mut gf = ResidualFilter::new(&model, j).unwrap();
            gf.compute(&model, f0.gain(), j).unwrap();
            let mut g = Filter::new(gf.numerator(), gf.c_prime(), 0).unwrap();
            let mut f = f0.clone();
            f.set_state(&vec![0.0; model.states()], f0.covariance()).unwrap();
            let mut scratch = vec![0.0; model.states()];
            for t in 0..t_end {
                f.step_steady(u[t], 0.0, y[t]).unwrap();
                let residual = y[t] - if t >= d { m[t - d] } else { 0.0 };
                let filtered = g.step(residual);
                let model_term = if t + j >= d { m[t + j - d] } else { 0.0 };
                scratch.copy_from_slice(f.state());
                for i in 0..j {
                    f.model().advance(&mut scratch, u[t + i + 1], 0.0);
                }
                let from_state = scratch[model.output_state()];
                let from_gf = model_term + filtered;
                assert!((from_state - from_gf).abs() < 1e-9, "{model:?} j {j} t {t}: {from_state} vs {from_gf}");
            }
        }
    }
}

#[test]
fn the_optimal_filter_has_white_innovations_of_the_predicted_variance() {
    // Data from the model itself (η1 into x0, η2 on y): the steady filter at the true R1, R2 is
    // optimal, its innovations white with variance H M Hᵀ + R2.
    let (a1, b1) = thesis_process();
    let mut model = MkfpModel::new(1, 6);
    model.set_a(&[a1]);
    model.set_b(&[b1]);
    let (r1, r2) = (0.0025, 0.3);
    let mut f = steady(&model, r1, r2);
    let mut eta1 = MeasurementNoise::new(r1.sqrt(), 5, 0).unwrap();
    let mut eta2 = MeasurementNoise::new(r2.sqrt(), 5, 1).unwrap();
    let mut x = vec![0.0; model.states()];
    let (t_end, skip) = (40_000, 200);
    let mut omega = Vec::with_capacity(t_end);
    for t in 0..t_end {
        let u = input(t);
        model.advance(&mut x, u, 0.0);
        x[0] += eta1.sample();
        let y = x[model.output_state()] + eta2.sample();
        f.step_steady(u, 0.0, y).unwrap();
        omega.push(f.innovation());
    }
    let w = &omega[skip..];
    let n = w.len() as f64;
    let mean = w.iter().sum::<f64>() / n;
    let var = w.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    let l = model.output_state();
    let mut dare = Dare::new(model.states());
    let mut g = Mkfp::new(model.clone(), 3.0);
    g.use_steady_state(&mut dare, r1, r2).unwrap();
    let s = dare.solution()[l * model.states() + l] + r2;
    // Sample variance of 40 000 white samples: relative standard error √(2/n) = 0.7 %; 3 %.
    assert!((var / s - 1.0).abs() < 0.03, "innovation variance {var}, predicted {s}");
    for lag in 1..=8 {
        let rho = w.iter().zip(&w[lag..]).map(|(a, b)| (a - mean) * (b - mean)).sum::<f64>() / (n * var);
        // White: each ρ has standard error 1/√n = 0.005; 4 standard errors.
        assert!(rho.abs() < 4.0 / n.sqrt(), "lag {lag}: autocorrelation {rho}");
    }
}

#[test]
fn a_failed_step_leaves_the_filter_as_it_was() {
    let model = models().remove(3);
    let mut f = Mkfp::new(model.clone(), 3.0);
    f.step(1.0, 0.0, 0.5, 0.01, 0.3).unwrap();
    let (x, p) = (f.state().to_vec(), f.covariance().to_vec());
    assert_eq!(f.step(1.0, 0.0, f64::NAN, 0.01, 0.3), Err(MkfpFault::NonFiniteState));
    assert_eq!(f.step(f64::INFINITY, 0.0, 0.5, 0.01, 0.3), Err(MkfpFault::NonFiniteState));
    // A negative R2 makes the innovation variance negative: not a covariance.
    assert_eq!(f.step(1.0, 0.0, 0.5, 0.01, -50.0), Err(MkfpFault::CovarianceNotPositiveDefinite));
    // A negative R1 larger than M[0][0] makes P indefinite.
    assert_eq!(f.step(1.0, 0.0, 0.5, -1e3, 0.3), Err(MkfpFault::CovarianceNotPositiveDefinite));
    assert_eq!((f.state(), f.covariance()), (&x[..], &p[..]));
    assert_eq!(f.step_steady(1.0, 0.0, f64::NAN), Err(MkfpFault::NonFiniteState));
    assert_eq!(f.state(), &x[..]);
}

#[test]
fn the_steady_state_is_refused_when_x0_does_not_reach_the_output() {
    let mut model = models().remove(4);
    model.set_xi(&[0.0, 0.0, 0.0]);
    let mut f = Mkfp::new(model.clone(), 3.0);
    let mut dare = Dare::new(model.states());
    let before = f.gain().to_vec();
    assert!(matches!(f.use_steady_state(&mut dare, 0.01, 0.3), Err(crate::ControlError::Numerical(_))));
    assert_eq!(f.gain(), &before[..]);
    assert!(f.use_steady_state(&mut dare, 0.0, 0.3).is_err(), "R1 = 0");
}

#[test]
fn the_measured_disturbance_enters_with_its_own_delay() {
    // y = z^-2 0.5/(1 - 0.8 z^-1) u + z^-4 (0.3 + 0.1 z^-1)/(1 - 0.8 z^-1) v: column c shifted
    // by dv − d̂ = 2, so n = max(1, 2 + 2) = 4 with A and B zero-padded.
    let mut model = MkfpModel::new(4, 2);
    model.set_a(&[-0.8]);
    model.set_b(&[0.5]);
    model.set_c(&[0.3, 0.1], 2);
    let u: Vec<f64> = (0..80).map(input).collect();
    let v: Vec<f64> = (0..80).map(|t| ((t * 31) % 7) as f64 - 3.0).collect();
    let yu = simulate(&[-0.8], &[0.5], 2, &u, 0.0, 0.0);
    let yv = simulate(&[-0.8], &[0.3, 0.1], 4, &v, 0.0, 0.0);
    let mut x = vec![0.0; model.states()];
    // The state after the time update at t holds the model's y(t).
    for t in 0..u.len() {
        model.advance(&mut x, u[t], v[t]);
        let want = yu[t] + yv[t];
        assert!((x[model.output_state()] - want).abs() < 1e-12, "t {t}: {} vs {want}", x[model.output_state()]);
    }
}

/// The gains of the Kalman recursion in Joseph's form, P = (I − K H) M (I − K H)ᵀ + K R2 Kᵀ,
/// with dense products (nalgebra): a sum of two symmetric products, which rounding does not
/// take far from definite, as the reference for an ill-conditioned covariance.
fn joseph_gains(model: &MkfpModel, p0: f64, r1: f64, r2: f64, steps: usize) -> Vec<Vec<f64>> {
    let n = model.states();
    let mut phi = vec![0.0; n * n];
    model.dense_phi(&mut phi);
    let phi = DMatrix::from_row_slice(n, n, &phi);
    let mut q: DMatrix<f64> = DMatrix::zeros(n, n);
    q[(0, 0)] = r1;
    let l = model.output_state();
    let mut p: DMatrix<f64> = DMatrix::identity(n, n) * p0;
    let mut gains = Vec::new();
    for _ in 0..steps {
        let m: DMatrix<f64> = &phi * &p * phi.transpose() + &q;
        let s = m[(l, l)] + r2;
        let k: nalgebra::DVector<f64> = m.column(l) / s;
        let mut i_kh: DMatrix<f64> = DMatrix::identity(n, n);
        for i in 0..n {
            i_kh[(i, l)] -= k[i];
        }
        p = &i_kh * m * i_kh.transpose() + (&k * k.transpose()) * r2;
        gains.push(k.iter().copied().collect());
    }
    gains
}

#[test]
fn an_ill_conditioned_covariance_stays_a_covariance_where_the_plain_update_loses_it() {
    // R2/R1 = 1e10 from P(0) = 1e6 I: P's condition number passes 1e16 within a few samples.
    let (r1, r2, p0) = (1e-10, 1.0, 1e6);
    let mut losses = 0;
    for model in models() {
        let (n, steps) = (model.states(), 3000);
        let (mut factored, mut plain) = (Mkfp::new(model.clone(), p0), DenseMkfp::new(n, p0));
        let (mut plain_failed, mut packed) = (false, vec![0.0; n * n]);
        let reference = joseph_gains(&model, p0, r1, r2, steps);
        for (t, want) in reference.iter().enumerate() {
            factored.step(0.0, 0.0, 0.0, r1, r2).unwrap_or_else(|e| panic!("{model:?} t {t}: {e}"));
            plain_failed |= plain.step(factored.model(), 0.0, 0.0, 0.0, r1, r2).is_err();
            let scale = want.iter().fold(0.0f64, |m, g| m.max(g.abs()));
            for (i, (g, w)) in factored.gain().iter().zip(want).enumerate() {
                assert!((g - w).abs() <= 1e-6 * scale, "{model:?} t {t}: l{i} {g} against Joseph's {w}");
            }
            factored.packed_factors(&mut packed);
            assert!((0..n).all(|i| packed[i * n + i] >= 0.0), "{model:?} t {t}: D not a variance: {packed:?}");
        }
        losses += usize::from(plain_failed);
    }
    // The test means something: the plain update M − L H M does lose definiteness here.
    assert!(losses >= 1, "the plain update failed on {losses} models");
}
