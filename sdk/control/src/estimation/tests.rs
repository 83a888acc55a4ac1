//! The estimator against independent computations: the batch (regularised, weighted) least-squares
//! solution by SVD for the recursion, simulated plants of known parameters for convergence, the
//! Cramér–Rao scale σ² P for noisy estimates, and long runs without excitation for robustness.

use super::*;
use nalgebra::{DMatrix, DVector};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_distr::{Distribution, StandardNormal, Uniform};

/// A plant `A y = z^-d B u + z^-dv C v + η` in the ACT's convention (u(t) = U(t−1)).
#[derive(Clone)]
struct Plant {
    a: Vec<f64>,
    b: Vec<f64>,
    d: usize,
    c: Vec<f64>,
    dv: usize,
}

impl Plant {
    fn structure(&self) -> ArxStructure {
        ArxStructure { na: self.a.len(), nb: self.b.len(), delay: self.d, nc: self.c.len(), delay_v: self.dv }
    }

    fn theta(&self) -> Vec<f64> {
        [self.a.clone(), self.b.clone(), self.c.clone()].concat()
    }

    /// y(t) = −Σ a_i y(t−i) + Σ_j b_j u(t−d−j) + Σ_j c_j v(t−dv−j) + η(t), at rest before t = 0.
    fn simulate(&self, u: &[f64], v: &[f64], eta: &[f64]) -> Vec<f64> {
        let at = |x: &[f64], k: isize| if k >= 0 { x[k as usize] } else { 0.0 };
        let mut y = vec![0.0; u.len()];
        for t in 0..u.len() {
            let ti = t as isize;
            let mut acc = eta[t];
            for (i, ai) in self.a.iter().enumerate() {
                acc -= ai * at(&y, ti - 1 - i as isize);
            }
            for (j, bj) in self.b.iter().enumerate() {
                acc += bj * at(u, ti - (self.d + j) as isize);
            }
            for (j, cj) in self.c.iter().enumerate() {
                acc += cj * at(v, ti - (self.dv + j) as isize);
            }
            y[t] = acc;
        }
        y
    }
}

/// First order with dead time: thermocouple 1 of the CSTH at 8 s with two samples of delay.
fn fopdt() -> Plant {
    let a1 = (-8.0f64 / 70.0).exp();
    Plant { a: vec![-a1], b: vec![0.76 * (1.0 - a1)], d: 2, c: vec![], dv: 0 }
}

/// A second-order process with a zero, no dead time beyond the hold.
fn second_order() -> Plant {
    Plant { a: vec![-1.5, 0.7], b: vec![1.0, 0.5], d: 0, c: vec![], dv: 0 }
}

/// The Rohrs process (eq. 3.6.1) sampled at 0.3 s: exact ZOH, dead time 0.3 s = one sample.
fn rohrs() -> Plant {
    let g = crate::ContinuousTf::new(&[458.0], &[1.0, 31.0, 259.0, 229.0]).unwrap();
    let m = g.discretize_zoh(0.3, 0.3).unwrap();
    let folded = m.folded_num();
    let lead = folded.iter().take_while(|x| **x == 0.0).count();
    Plant { a: m.den()[1..].to_vec(), b: folded[lead..].to_vec(), d: lead - 1, c: vec![], dv: 0 }
}

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random binary sequence ±amplitude, each value held for 1–3 samples.
fn prbs(n: usize, amplitude: f64, seed: u64) -> Vec<f64> {
    let mut r = rng(seed);
    let hold = Uniform::new_inclusive(1usize, 3).unwrap();
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let g: f64 = StandardNormal.sample(&mut r);
        let level = amplitude * g.signum();
        for _ in 0..hold.sample(&mut r) {
            out.push(level);
        }
    }
    out.truncate(n);
    out
}

fn gaussian(n: usize, std: f64, seed: u64) -> Vec<f64> {
    let mut r = rng(seed);
    (0..n)
        .map(|_| {
            let g: f64 = StandardNormal.sample(&mut r);
            std * g
        })
        .collect()
}

/// η = T/Δ w: equation noise that the band-pass Δ/T makes white again.
fn carima_noise(w: &[f64], t: &[f64]) -> Vec<f64> {
    let mut eta = vec![0.0; w.len()];
    for k in 0..w.len() {
        let mut acc = if k > 0 { eta[k - 1] } else { 0.0 };
        for (i, ti) in t.iter().enumerate() {
            if k >= i {
                acc += ti * w[k - i];
            }
        }
        eta[k] = acc;
    }
    eta
}

/// Settings with every protection off: plain RLS with constant λ.
fn bare(factorization: Factorization, lambda: f64) -> RlsSettings {
    RlsSettings {
        p0: 10.0,
        factorization,
        forgetting: Forgetting::Constant { lambda },
        trace_max: None,
        trace_reset: None,
        trace_fault: f64::INFINITY,
        normalization: None,
        dead_zone: None,
    }
}

fn estimator(plant: &Plant, filter: DataFilter, settings: RlsSettings) -> ArxEstimator {
    ArxEstimator::new(plant.structure(), filter, &vec![0.0; plant.structure().len()], settings, 3).unwrap()
}

fn delta() -> DataFilter {
    DataFilter::BandPass(vec![1.0])
}

/// Δ/T x, at rest before the first sample (x(−1) = x(0)), computed by arrays.
fn band_pass(x: &[f64], t: &[f64]) -> Vec<f64> {
    let mut f = vec![0.0; x.len()];
    for k in 1..x.len() {
        let mut acc = x[k] - x[k - 1];
        for (i, ti) in t.iter().enumerate().skip(1) {
            if k >= i {
                acc -= ti * f[k - i];
            }
        }
        f[k] = acc / t[0];
    }
    f
}

/// φ(t) of the module docs from filtered arrays.
fn regressor(s: &ArxStructure, yf: &[f64], uf: &[f64], vf: &[f64], t: usize) -> Vec<f64> {
    let at = |x: &[f64], k: isize| if k >= 0 { x[k as usize] } else { 0.0 };
    let ti = t as isize;
    let mut phi = Vec::new();
    phi.extend((1..=s.na).map(|i| -at(yf, ti - i as isize)));
    phi.extend((0..s.nb).map(|j| at(uf, ti - (s.delay + j) as isize)));
    phi.extend((0..s.nc).map(|j| at(vf, ti - (s.delay_v + j) as isize)));
    phi
}

/// The weighted, regularised least-squares solution by SVD: minimise
/// λ^N (θ−θ0)ᵀ(θ−θ0)/p0 + Σ_i λ^(N−i) (y_i − φ_iᵀθ)² over the N rows; also (MᵀM)^-1 = P.
fn batch(rows: &[(Vec<f64>, f64)], theta0: &[f64], p0: f64, lambda: f64) -> (DVector<f64>, DMatrix<f64>) {
    let n = theta0.len();
    let big_n = rows.len();
    let mut m = DMatrix::zeros(n + big_n, n);
    let mut r = DVector::zeros(n + big_n);
    let prior = (lambda.powi(big_n as i32) / p0).sqrt();
    for i in 0..n {
        m[(i, i)] = prior;
        r[i] = prior * theta0[i];
    }
    for (k, (phi, y)) in rows.iter().enumerate() {
        let w = lambda.powi((big_n - 1 - k) as i32).sqrt();
        for j in 0..n {
            m[(n + k, j)] = w * phi[j];
        }
        r[n + k] = w * y;
    }
    let theta = m.clone().svd(true, true).solve(&r, 1e-300).unwrap();
    let p = (m.transpose() * &m).try_inverse().unwrap();
    (theta, p)
}

fn p_matrix(est: &ArxEstimator) -> DMatrix<f64> {
    let n = est.theta().len();
    let mut p = vec![0.0; n * n];
    est.rls().covariance().matrix(&mut p);
    DMatrix::from_row_slice(n, n, &p)
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn the_recursion_is_the_weighted_regularised_batch_least_squares_solution() {
    let plant = Plant { a: vec![-1.2, 0.4], b: vec![0.5, 0.3], d: 1, c: vec![], dv: 0 };
    let n_samples = 400;
    let u = prbs(n_samples, 1.0, 1);
    let eta = carima_noise(&gaussian(n_samples, 0.1, 2), &[1.0]);
    let y = plant.simulate(&u, &vec![0.0; n_samples], &eta);
    let (yf, uf) = (band_pass(&y, &[1.0]), band_pass(&u, &[1.0]));
    let s = plant.structure();
    for factorization in [Factorization::Udu, Factorization::Plain] {
        for lambda in [1.0, 0.97] {
            for normalization in [None, Some(1.0)] {
                let settings = RlsSettings { normalization, ..bare(factorization, lambda) };
                let mut est = estimator(&plant, delta(), settings);
                let mut rows = Vec::new();
                for t in 0..n_samples {
                    let update = est.step(y[t], u[t], 0.0, true);
                    let phi = regressor(&s, &yf, &uf, &[], t);
                    assert_eq!(est.regressor(), &phi[..], "t = {t}: the regressor of the docs");
                    if t < s.warm_up() {
                        assert_eq!(update.outcome, Outcome::Idle, "t = {t}: warming up");
                        continue;
                    }
                    assert_eq!(update.outcome, Outcome::Updated);
                    let n = normalization.map_or(1.0, |c| phi.iter().fold(c, |m, p| m.max(p.abs())));
                    rows.push((phi.iter().map(|p| p / n).collect::<Vec<_>>(), yf[t] / n));
                }
                let (theta, p) = batch(&rows, &[0.0; 4], 10.0, lambda);
                // Both routes solve the same well-conditioned problem (cond(M) about 10 here):
                // they agree to a few hundred ulps of the largest value.
                let what = format!("{factorization:?}, lambda {lambda}, normalization {normalization:?}");
                eprintln!(
                    "{what}: theta off by {:e}, P by {:e}",
                    max_abs_diff(est.theta(), theta.as_slice()),
                    (p_matrix(&est) - &p).abs().max() / p.abs().max()
                );
                assert!(
                    max_abs_diff(est.theta(), theta.as_slice()) < 1e-12,
                    "{what}: theta {:?} vs {theta}",
                    est.theta()
                );
                let pe = p_matrix(&est);
                assert!((pe - &p).abs().max() < 1e-12 * p.abs().max(), "{what}: P");
            }
        }
    }
}

/// Run `plant` under PRBS (no noise) and return the estimator.
fn identify(plant: &Plant, settings: RlsSettings, n_samples: usize, seed: u64) -> ArxEstimator {
    let u = prbs(n_samples, 1.0, seed);
    let v = prbs(n_samples, 1.0, seed + 100);
    let v = if plant.c.is_empty() { vec![0.0; n_samples] } else { v };
    let y = plant.simulate(&u, &v, &vec![0.0; n_samples]);
    let mut est = estimator(plant, delta(), settings);
    for t in 0..n_samples {
        est.step(y[t], u[t], v[t], true);
    }
    est
}

#[test]
fn without_noise_the_estimate_is_the_truth_but_for_the_forgotten_prior() {
    // Noise-free, the regularised solution is θ̂ − θ = λ^N P(t) P0^-1 (θ0 − θ) exactly (the data
    // term is satisfied by θ itself). With λ = 0.95 over 1500 updates λ^N = 4e-34: θ̂ is θ to
    // rounding. Rounding: the recursion is a contraction for the error (λ < 1 only re-weights),
    // so each sample adds a few ulps of |θ| scaled by cond(P)·|φ|; 1e-10 leaves a margin of a
    // hundred over the worst measured (Rohrs, whose a3 = −9e-5 makes P ill-conditioned).
    let with_v = Plant { c: vec![-0.06, 0.02], dv: 1, ..fopdt() };
    for plant in [fopdt(), second_order(), rohrs(), with_v] {
        for factorization in [Factorization::Udu, Factorization::Plain] {
            let settings = RlsSettings { normalization: Some(1.0), ..bare(factorization, 0.95) };
            let est = identify(&plant, settings, 1500, 7);
            let err = max_abs_diff(est.theta(), &plant.theta());
            eprintln!("{:?} {factorization:?}: theta off by {err:e}", plant.structure());
            assert!(
                err < 1e-10,
                "{:?} {factorization:?}: {:?} vs {:?} ({err:e})",
                plant.structure(),
                est.theta(),
                plant.theta()
            );
        }
    }
    // With λ = 1 the prior is forgotten as 1/N only, and the identity holds as stated.
    let plant = second_order();
    let est = identify(&plant, bare(Factorization::Udu, 1.0), 500, 3);
    let predicted = p_matrix(&est) * DVector::from_iterator(4, plant.theta().iter().map(|t| -t / 10.0));
    let err: Vec<f64> = est.theta().iter().zip(&plant.theta()).map(|(e, t)| e - t).collect();
    assert!(max_abs_diff(&err, predicted.as_slice()) < 1e-12, "{err:?} vs P P0^-1 (θ0 − θ) = {predicted}");
    assert!(err.iter().any(|e| e.abs() > 1e-6), "the prior is still visible at N = 500: {err:?}");
}

#[test]
fn with_noise_the_error_is_within_the_cramer_rao_scale() {
    // Equation noise T/Δ w (the CARIMA disturbance) with w white, σ = 0.1: on Δ/T-filtered data
    // the regression error is w, least squares is unbiased, and cov(θ̂) ≈ σ² P (P without
    // normalisation is (P0^-1 + Σ φφᵀ)^-1, the Cramér–Rao bound for Gaussian w). The prior adds
    // the bias P P0^-1 (θ0 − θ). Bound: bias + 4 standard deviations per parameter (seeded: the
    // draw is fixed; a 4σ bound would fail for 6e-5 of the seeds).
    let sigma = 0.1;
    for (plant, t_poly) in [(fopdt(), vec![1.0]), (second_order(), vec![1.0, -0.8]), (rohrs(), vec![1.0])] {
        for factorization in [Factorization::Udu, Factorization::Plain] {
            let n_samples = 5000;
            let u = prbs(n_samples, 1.0, 11);
            let eta = carima_noise(&gaussian(n_samples, sigma, 12), &t_poly);
            let y = plant.simulate(&u, &vec![0.0; n_samples], &eta);
            let mut est = estimator(&plant, DataFilter::BandPass(t_poly.clone()), bare(factorization, 1.0));
            for t in 0..n_samples {
                est.step(y[t], u[t], 0.0, true);
            }
            let p = p_matrix(&est);
            let truth = plant.theta();
            let bias = &p * DVector::from_iterator(truth.len(), truth.iter().map(|t| -t / 10.0));
            for i in 0..truth.len() {
                let err = (est.theta()[i] - truth[i]).abs();
                let bound = bias[i].abs() + 4.0 * sigma * p[(i, i)].sqrt();
                eprintln!(
                    "{:?} {factorization:?} theta[{i}]: {err:e} of {:e} sigmas",
                    plant.structure(),
                    err / (sigma * p[(i, i)].sqrt())
                );
                assert!(
                    err < bound,
                    "{:?} T = {t_poly:?}: theta[{i}] off by {err:e}, bound {bound:e}",
                    plant.structure()
                );
            }
        }
    }
}

/// Every configuration of the 10⁶-sample test: forgetting policy × factorization × dead-zone ×
/// normalisation, with the default trace bound.
fn configurations() -> Vec<(String, RlsSettings)> {
    let mut out = Vec::new();
    let policies = [
        ("constant 0.98", Forgetting::Constant { lambda: 0.98 }),
        ("ydstie", Forgetting::Ydstie { sigma: 1.0, lambda_min: 0.9 }),
        ("constant trace", Forgetting::ConstantTrace { target: 20.0, lambda_min: 0.9 }),
    ];
    for (name, forgetting) in policies {
        for factorization in [Factorization::Udu, Factorization::Plain] {
            for dead_zone in [None, Some(DeadZone { lower: 0.05, upper: 5.0 })] {
                for normalization in [None, Some(1.0)] {
                    let settings = RlsSettings {
                        forgetting,
                        factorization,
                        dead_zone,
                        normalization,
                        trace_max: Some(DEFAULT_TRACE_MAX),
                        trace_fault: DEFAULT_TRACE_FAULT,
                        ..bare(factorization, 1.0)
                    };
                    let label = format!(
                        "{name}, {factorization:?}, dead-zone {}, normalization {}",
                        dead_zone.is_some(),
                        normalization.is_some()
                    );
                    out.push((label, settings));
                }
            }
        }
    }
    out
}

/// One estimator through: 2000 samples of PRBS with bounded noise, the input then held at
/// `level` for 300 samples (the plant settles: 34 time constants), then `silent` samples of the
/// settled output with the noise (uniform ±0.005) going on, with bursts of 3 outliers of +40
/// every 50 000 samples when `bursts`. Every sample is checked for finite outputs, no fault and
/// a trace within the bound. Returns the estimator and θ, P at the start of the silence.
fn silent_run(settings: RlsSettings, level: f64, bursts: bool, silent: usize) -> (ArxEstimator, Vec<f64>, Vec<f64>) {
    let plant = fopdt();
    let (excite, settle) = (2000, 300);
    let u: Vec<f64> = prbs(excite, 1.0, 4).into_iter().chain(std::iter::repeat_n(level, settle)).collect();
    let y = plant.simulate(&u, &vec![0.0; u.len()], &vec![0.0; u.len()]);
    let settled = y[y.len() - 1];
    let mut est = estimator(&plant, delta(), settings);
    let mut noise = rng(5);
    let noise_dist = Uniform::new_inclusive(-0.005, 0.005).unwrap();
    let trace_bound = settings.trace_max.unwrap();
    let (mut theta_at_silence, mut p_at_silence) = (Vec::new(), Vec::new());
    for t in 0..excite + settle + silent {
        let quiet = t >= excite + settle;
        if t == excite + settle {
            theta_at_silence = est.theta().to_vec();
            p_at_silence = p_matrix(&est).as_slice().to_vec();
        }
        let k = t.saturating_sub(excite + settle) % 50_000;
        let spike = if bursts && quiet && (49_990..49_993).contains(&k) { 40.0 } else { 0.0 };
        let (yt, ut) = if quiet { (settled, level) } else { (y[t], u[t]) };
        let update = est.step(yt + noise_dist.sample(&mut noise) + spike, ut, 0.0, true);
        assert!(update.error.is_finite() && update.lambda.is_finite(), "t = {t}: {update:?}");
        let trace = est.rls().trace();
        // The bound holds to rounding: λ is the root of trace P(t) = bound.
        assert!(trace.is_finite() && trace <= trace_bound * (1.0 + 1e-12), "t = {t}: trace {trace}");
        assert!(est.fault().is_none(), "t = {t}: {:?}", est.fault());
    }
    assert!(est.theta().iter().all(|v| v.is_finite()));
    (est, theta_at_silence, p_at_silence)
}

#[test]
fn a_million_samples_without_excitation_and_with_outlier_bursts_stay_finite_bounded_and_the_dead_zone_keeps_theta() {
    // 10⁶ silent samples per configuration and level. The control crate is optimised in the dev
    // profile (Cargo.toml): about 0.35 µs a sample, 18 s of CPU for the 24 configurations × 2 levels
    // (and the dead-zone-off twins of 10⁵); unoptimised it was 2 µs a sample and minutes.
    const SILENT: usize = 1_000_000;
    let configs = configurations();
    std::thread::scope(|scope| {
        for half in configs.chunks(configs.len() / 2) {
            scope.spawn(move || {
                for (label, settings) in half {
                    // Held at a constant level (the plant settles at 0.76 × level) and at zero.
                    for level in [3.0, 0.0] {
                        let (est, theta0, p0) = silent_run(*settings, level, true, SILENT);
                        if settings.dead_zone.is_some() {
                            // The noise, ±0.005 through (1 − z^-1)(1 + a1 z^-1), stays within
                            // 0.005 × (1 + 1.89 + 0.89) = 0.019 < db_l = 0.05 once converged, so
                            // no silent sample updates, and the bursts are rejected: θ and P are
                            // exactly as at the start of the silence.
                            assert_eq!(est.theta(), &theta0[..], "{label}, level {level}: theta moved");
                            assert_eq!(p_matrix(&est).as_slice(), &p0[..], "{label}, level {level}: P moved");
                        } else {
                            // Without it the outliers are learnt from; the twin without bursts
                            // (a tenth as long, which contains two bursts' worth of time) shows
                            // them move θ, which is why the dead-zone is there.
                            let (calm, calm0, _) = silent_run(*settings, level, false, 100_000);
                            let (bursty, ..) = silent_run(*settings, level, true, 100_000);
                            assert_ne!(calm.theta(), bursty.theta(), "{label}, level {level}");
                            // And the noise alone moves it (drift: learning from nothing),
                            // where the dead-zone's runs above stay bit for bit.
                            assert_ne!(calm.theta(), &calm0[..], "{label}, level {level}: no drift?");
                        }
                    }
                }
            });
        }
    });
}

#[test]
fn udu_and_plain_give_the_same_estimate_and_covariance_to_rounding() {
    // Same data, every forgetting policy, with normalisation and dead-zone: the two forms are
    // one recursion in exact arithmetic. Measured difference after 3000 noisy samples: about
    // 1e-14 of |θ| and of max |P|; the bound leaves a factor of a hundred.
    let plant = second_order();
    let n_samples = 3000;
    let u = prbs(n_samples, 1.0, 21);
    let y: Vec<f64> = plant
        .simulate(&u, &vec![0.0; n_samples], &vec![0.0; n_samples])
        .iter()
        .zip(gaussian(n_samples, 0.05, 22))
        .map(|(y, e)| y + e)
        .collect();
    for (label, settings) in configurations() {
        if settings.factorization == Factorization::Plain {
            continue;
        }
        let run = |factorization| {
            let mut est = estimator(&plant, delta(), RlsSettings { factorization, ..settings });
            let outcomes: Vec<Outcome> = (0..n_samples).map(|t| est.step(y[t], u[t], 0.0, true).outcome).collect();
            (est, outcomes)
        };
        let ((udu, o1), (plain, o2)) = (run(Factorization::Udu), run(Factorization::Plain));
        assert_eq!(o1, o2, "{label}: the same samples updated");
        let theta_diff = max_abs_diff(udu.theta(), plain.theta());
        let (p1, p2) = (p_matrix(&udu), p_matrix(&plain));
        let p_diff = (&p1 - &p2).abs().max() / p1.abs().max();
        assert!(theta_diff < 1e-12 && p_diff < 1e-12, "{label}: theta {theta_diff:e}, P {p_diff:e}");
    }
}

#[test]
fn a_non_finite_sample_faults_freezes_theta_and_clearing_restarts_the_histories() {
    let plant = fopdt();
    let n_samples = 400;
    let u = prbs(n_samples, 1.0, 31);
    let y = plant.simulate(&u, &vec![0.0; n_samples], &vec![0.0; n_samples]);
    let mut est = estimator(&plant, delta(), bare(Factorization::Udu, 0.98));
    for t in 0..200 {
        est.step(y[t], u[t], 0.0, true);
    }
    let frozen = est.theta().to_vec();
    assert_eq!(est.step(f64::NAN, u[200], 0.0, true).outcome, Outcome::Faulted);
    assert_eq!(est.fault(), Some(Fault::Data));
    for t in 201..300 {
        assert_eq!(est.step(y[t], u[t], 0.0, true).outcome, Outcome::Faulted, "latched");
    }
    assert_eq!(est.theta(), &frozen[..], "theta frozen while faulted");
    let trace = est.rls().trace();
    est.clear_fault();
    assert_eq!(est.rls().trace(), trace, "a data fault keeps P");
    // The histories restarted at the first finite sample (t = 201) and are warm by now.
    assert_eq!(est.step(y[300], u[300], 0.0, true).outcome, Outcome::Updated);
    // Cleared at once, the first update waits for the warm-up after the restart.
    est.step(f64::NAN, u[301], 0.0, true);
    est.clear_fault();
    let warm_up = plant.structure().warm_up();
    for t in 302..302 + warm_up {
        assert_eq!(est.step(y[t], u[t], 0.0, true).outcome, Outcome::Idle, "t = {t}");
    }
    assert_eq!(est.step(y[302 + warm_up], u[302 + warm_up], 0.0, true).outcome, Outcome::Updated);
    assert!(est.step(1.0, f64::INFINITY, 0.0, true).outcome == Outcome::Faulted, "u is checked too");
    assert!(est.step(1.0, 1.0, f64::NAN, true).outcome == Outcome::Faulted, "and v");
}

#[test]
fn a_covariance_fault_freezes_theta_and_clearing_restarts_from_p0() {
    // A covariance that lost positive definiteness (D or P's diagonal ≤ 0), planted through the
    // state, is caught at the next update.
    for factorization in [Factorization::Udu, Factorization::Plain] {
        let plant = fopdt();
        let mut est = identify(&plant, bare(factorization, 0.98), 100, 41);
        let theta = est.theta().to_vec();
        let mut s = est.state();
        // Layout: version, θ (2), covariance (3: U's u12 then D1, D2, or P11, P12, P22), ...
        let first_diagonal = if factorization == Factorization::Udu { 4 } else { 3 };
        s[first_diagonal] = -1.0;
        est.set_state(&s).unwrap();
        let update = est.step(1.0, 1.0, 0.0, true);
        assert_eq!(update.outcome, Outcome::Faulted, "{factorization:?}");
        assert!(matches!(est.fault(), Some(Fault::Covariance(CovarianceFault::NotPositiveDefinite { .. }))));
        assert_eq!(est.theta(), &theta[..], "theta frozen");
        est.clear_fault();
        assert_eq!(p_matrix(&est), DMatrix::identity(2, 2) * 10.0, "{factorization:?}: P = P0");
        assert!(est.fault().is_none());
    }
    // A trace past trace_fault: λ = 0.9 with no excitation and no protection.
    let settings = RlsSettings { trace_fault: 1e6, ..bare(Factorization::Udu, 0.9) };
    let mut est = estimator(&fopdt(), delta(), settings);
    let mut t = 0;
    while est.fault().is_none() {
        est.step(0.0, 0.0, 0.0, true);
        t += 1;
    }
    // trace 20/0.9^k passes 10^6 at update k = ceil(ln(5e4)/ln(1/0.9)) = 103, the samples
    // counted from 1 after the warm-up of 3.
    assert_eq!(t, 3 + 103, "the sample that passed the bound");
    assert!(matches!(est.fault(), Some(Fault::Trace(tr)) if tr > 1e6));
    est.clear_fault();
    assert_eq!(est.rls().trace(), 20.0);
}

#[test]
fn padasips_blow_up_is_reproduced_unprotected_caught_by_the_fault_and_prevented_by_each_protection() {
    // matousc89/padasip#5: RLS with forgetting μ = 0.99 on a zero input reached 1e224 and then
    // NaN, because P ← P/μ each sample when x = 0. The same estimator here with no protection
    // and the fault bound out of the way (trace_fault = f64::MAX): trace P = 20/0.99^k passes
    // 1e224 at update k = ln(1e224/20)/ln(1/0.99) ≈ 51 021 and overflows at ≈ 70 324, where
    // the fault stops it before anything non-finite comes out.
    let unprotected = RlsSettings { trace_fault: f64::MAX, ..bare(Factorization::Udu, 0.99) };
    let mut est = estimator(&fopdt(), delta(), unprotected);
    let (mut passed_1e224, mut t) = (None, 0usize);
    while est.fault().is_none() {
        let update = est.step(0.0, 0.0, 0.0, true);
        assert!(update.error.is_finite() && est.theta().iter().all(|v| v.is_finite()));
        if passed_1e224.is_none() && est.rls().trace() > 1e224 {
            passed_1e224 = Some(t);
        }
        t += 1;
        assert!(t < 100_000, "no fault");
    }
    let updates = |trace: f64| (trace / 20.0).ln() / (1.0f64 / 0.99).ln();
    let passed = passed_1e224.expect("the trace passed 1e224") as f64;
    // Within two samples of the analytic count (the warm-up of 3 before the first update).
    assert!((passed - 3.0 - updates(1e224)).abs() < 2.0, "passed 1e224 at {passed}");
    assert!((t as f64 - 3.0 - updates(f64::MAX)).abs() < 2.0, "faulted at {t}: {:?}", est.fault());
    assert_eq!(est.theta(), &[0.0, 0.0], "theta frozen at its last (finite) value");

    // Each protection alone, over the same 10⁵ zero samples.
    let dead_zone = RlsSettings { dead_zone: Some(DeadZone::THESIS), ..unprotected };
    let bound = RlsSettings { trace_max: Some(1e4), ..unprotected };
    let ydstie = RlsSettings { forgetting: Forgetting::THESIS, ..unprotected };
    let constant_trace =
        RlsSettings { forgetting: Forgetting::ConstantTrace { target: 20.0, lambda_min: 0.9 }, ..unprotected };
    for (label, settings, expected_trace) in [
        ("dead-zone (P untouched)", dead_zone, 20.0),
        ("trace bound", bound, 1e4),
        ("Ydstie (no error, no forgetting)", ydstie, 20.0),
        ("constant trace", constant_trace, 20.0),
    ] {
        let mut est = estimator(&fopdt(), delta(), settings);
        for _ in 0..100_000 {
            est.step(0.0, 0.0, 0.0, true);
        }
        assert!(est.fault().is_none(), "{label}");
        let trace = est.rls().trace();
        assert!((trace - expected_trace).abs() <= 1e-9 * expected_trace, "{label}: trace {trace}");
    }
    // Normalisation alone does not: x = 0 gives n = c and P/λ all the same. It bounds what a
    // large signal does to θ, not what silence does to P.
    let normalized = RlsSettings { normalization: Some(1.0), trace_fault: 1e10, ..unprotected };
    let mut est = estimator(&fopdt(), delta(), normalized);
    for _ in 0..100_000 {
        est.step(0.0, 0.0, 0.0, true);
    }
    assert!(matches!(est.fault(), Some(Fault::Trace(_))));
}

#[test]
fn outliers_are_kept_out_of_theta_and_of_later_regressors_and_a_lasting_change_is_accepted() {
    let plant = fopdt();
    let settings =
        RlsSettings { dead_zone: Some(DeadZone { lower: 0.0, upper: 2.0 }), ..bare(Factorization::Udu, 0.98) };
    let n_samples = 2000;
    let u = prbs(n_samples, 1.0, 51);
    let y = plant.simulate(&u, &vec![0.0; n_samples], &vec![0.0; n_samples]);
    let mut clean = estimator(&plant, delta(), settings);
    let mut spiked = estimator(&plant, delta(), settings);
    let mut in_history = Vec::new();
    for t in 0..n_samples {
        let spike = if (1500..1503).contains(&t) { 50.0 } else { 0.0 };
        let a = clean.step(y[t], u[t], 0.0, true);
        let b = spiked.step(y[t] + spike, u[t], 0.0, true);
        if spike != 0.0 {
            assert_eq!((a.outcome, b.outcome), (Outcome::Updated, Outcome::Outlier), "t = {t}");
            // The filtered value entering y's history is the prediction, not the spike.
            in_history.push((t, b.prediction));
        }
        if t == 1503 {
            // The regressor holds −prediction where the spike would have been.
            assert_eq!(spiked.regressor()[0], -in_history[2].1);
        }
    }
    // Noise-free and converged by t = 1500 (0.98^1500 = 7e-14: the prior is forgotten), the prediction equals
    // the clean measurement to rounding, so the spiked run learns what the clean one learns.
    assert!(max_abs_diff(clean.theta(), spiked.theta()) < 1e-12, "{:?} vs {:?}", clean.theta(), spiked.theta());
    assert!(max_abs_diff(spiked.theta(), &plant.theta()) < 1e-10);

    // A lasting change (the gain quadruples at t = 300, errors past the upper bound): after
    // outlier_limit = 3 rejected samples the fourth is accepted, y's history is rebuilt from the
    // measurements, and the estimator converges to the new process.
    let changed = Plant { b: vec![plant.b[0] * 4.0], ..plant.clone() };
    let mut y2 = vec![0.0; n_samples];
    for t in 1..n_samples {
        let b = if t < 300 { plant.b[0] } else { changed.b[0] };
        let u_delayed = if t >= plant.d { u[t - plant.d] } else { 0.0 };
        y2[t] = -plant.a[0] * y2[t - 1] + b * u_delayed;
    }
    let big = RlsSettings { dead_zone: Some(DeadZone { lower: 0.0, upper: 0.05 }), ..settings };
    let mut est = ArxEstimator::new(plant.structure(), delta(), &plant.theta(), big, 3).unwrap();
    let outcomes: Vec<Outcome> = (0..n_samples).map(|t| est.step(y2[t], u[t], 0.0, true).outcome).collect();
    let first = outcomes.iter().position(|o| *o == Outcome::Outlier).expect("the change is seen");
    assert!(first >= 300, "no outlier before the change: {first}");
    // Runs of consecutive outliers: at most limit + 1 = 4 (the fourth is the accepted change,
    // after which the upper bound is lifted), and at least one run reached it.
    let runs: Vec<usize> = outcomes.split(|o| *o != Outcome::Outlier).map(|r| r.len()).filter(|l| *l > 0).collect();
    assert!(runs.iter().all(|l| *l <= 4) && runs.contains(&4), "outlier runs {runs:?}");
    assert!(max_abs_diff(est.theta(), &changed.theta()) < 1e-10, "{:?} vs {:?}", est.theta(), changed.theta());
}

#[test]
fn constant_trace_keeps_the_trace_the_bound_caps_it_and_resetting_wakes_p_up() {
    let plant = second_order();
    let n_samples = 2000;
    let u = prbs(n_samples, 1.0, 61);
    let y = plant.simulate(&u, &vec![0.0; n_samples], &carima_noise(&gaussian(n_samples, 0.05, 62), &[1.0]));
    let run = |settings: RlsSettings, each: &mut dyn FnMut(&ArxEstimator, &Update)| {
        let mut est = estimator(&plant, delta(), settings);
        for t in 0..n_samples {
            let update = est.step(y[t], u[t], 0.0, true);
            each(&est, &update);
        }
        est
    };
    // Constant trace at 40 = trace P0: every update keeps it (λ within (0.5, 1] here).
    let ct = RlsSettings {
        forgetting: Forgetting::ConstantTrace { target: 40.0, lambda_min: 0.5 },
        ..bare(Factorization::Udu, 1.0)
    };
    run(ct, &mut |est, u| {
        if u.lambda > 0.5 {
            assert!((est.rls().trace() - 40.0).abs() < 1e-11, "trace {}", est.rls().trace());
        }
    });
    // λ = 0.8 winds P up in the directions a slow input (a PRBS bit every 50 samples) leaves
    // unexcited; the bound holds the trace at 100.
    let mut at_bound = 0;
    let capped = RlsSettings { trace_max: Some(100.0), ..bare(Factorization::Plain, 0.8) };
    let slow: Vec<f64> = (0..n_samples).map(|t| u[t / 50]).collect();
    let y_slow = plant.simulate(&slow, &vec![0.0; n_samples], &carima_noise(&gaussian(n_samples, 0.05, 63), &[1.0]));
    let mut est = estimator(&plant, delta(), capped);
    for t in 0..n_samples {
        let u = est.step(y_slow[t], slow[t], 0.0, true);
        let est = &est;
        let trace = est.rls().trace();
        assert!(trace <= 100.0 * (1.0 + 1e-12), "trace {trace}");
        if u.outcome == Outcome::Updated && u.lambda > 0.8 {
            at_bound += 1;
            assert!((trace - 100.0).abs() < 1e-10, "raised λ {} puts the trace at the bound: {trace}", u.lambda);
        }
    }
    assert!(at_bound > 100, "the bound was active: {at_bound}");
    // With λ = 1 the trace falls as 1/N: reset to P0 whenever it drops below 1.
    let mut resets = 0;
    let resetting = RlsSettings { trace_reset: Some(1.0), ..bare(Factorization::Udu, 1.0) };
    let mut last = f64::INFINITY;
    run(resetting, &mut |est, u| {
        let trace = est.rls().trace();
        if u.outcome == Outcome::Reset {
            resets += 1;
            assert!(last >= 1.0 && trace == 40.0, "reset from {last} to {trace}");
        } else {
            assert!(trace >= 1.0);
        }
        last = trace;
    });
    assert!(resets >= 2, "{resets} resets");
}

#[test]
fn ydstie_lambda_is_the_formula_on_the_normalised_error() {
    let plant = fopdt();
    let settings = RlsSettings {
        forgetting: Forgetting::Ydstie { sigma: 0.05, lambda_min: 0.6 },
        normalization: Some(1.0),
        ..bare(Factorization::Udu, 1.0)
    };
    let n_samples = 300;
    let u = prbs(n_samples, 5.0, 71);
    let y = plant.simulate(&u, &vec![0.0; n_samples], &carima_noise(&gaussian(n_samples, 0.2, 72), &[1.0]));
    let mut est = estimator(&plant, delta(), settings);
    let mut clamped = 0;
    for t in 0..n_samples {
        let p = p_matrix(&est);
        let update = est.step(y[t], u[t], 0.0, true);
        if update.outcome != Outcome::Updated {
            continue;
        }
        let phi = est.regressor();
        let n = phi.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        let x = DVector::from_iterator(2, phi.iter().map(|v| v / n));
        let s = (x.transpose() * &p * &x)[0];
        let en = update.error / n;
        let expected = (1.0 - en * en / (0.05 * (1.0 + s))).clamp(0.6, 1.0);
        clamped += usize::from(expected == 0.6);
        assert!((update.lambda - expected).abs() < 1e-13, "t = {t}: {} vs {expected}", update.lambda);
    }
    assert!(clamped > 0, "λ_min was reached");
}

#[test]
fn a_restored_estimator_continues_bit_for_bit() {
    let plant = Plant { c: vec![0.3], dv: 1, ..second_order() };
    let settings = RlsSettings { dead_zone: Some(DeadZone { lower: 0.01, upper: 3.0 }), ..RlsSettings::THESIS };
    let n_samples = 600;
    let u = prbs(n_samples, 1.0, 81);
    let v = prbs(n_samples, 1.0, 82);
    let y = plant.simulate(&u, &v, &carima_noise(&gaussian(n_samples, 0.05, 83), &[1.0, -0.5]));
    for factorization in [Factorization::Udu, Factorization::Plain] {
        let settings = RlsSettings { factorization, ..settings };
        let filter = DataFilter::BandPass(vec![1.0, -0.5]);
        let make = || ArxEstimator::new(plant.structure(), filter.clone(), &[0.0; 5], settings, 2).unwrap();
        let mut a = make();
        for t in 0..300 {
            // A spike run left pending at the save.
            let spike = if t >= 298 { 40.0 } else { 0.0 };
            a.step(y[t] + spike, u[t], v[t], true);
        }
        let mut b = make();
        b.set_state(&a.state()).unwrap();
        for t in 300..n_samples {
            let (ua, ub) = (a.step(y[t], u[t], v[t], true), b.step(y[t], u[t], v[t], true));
            assert_eq!(format!("{ua:?}"), format!("{ub:?}"), "{factorization:?} t = {t}");
        }
        assert_eq!(a.state(), b.state());
        assert!(b.set_state(&a.state()[1..]).is_err());
    }
}
