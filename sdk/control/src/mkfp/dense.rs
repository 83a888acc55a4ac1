//! The same Kalman filter step written the "algorithmic" way, with dense Φ, Λ, H, Ξ and
//! general matrix products (O(N³) per step), as a reference: the tests check the structured
//! filter against it, and the benchmark times the two side by side (section 4.5.2's speed-up).
//! Allocation-free after [`DenseMkfp::new`].

use super::filter::MkfpFault;
use super::model::MkfpModel;
use crate::linalg;

/// A dense-matrix MKFP filter.
#[derive(Debug, Clone)]
pub struct DenseMkfp {
    n: usize,
    phi: Vec<f64>,
    lambda_u: Vec<f64>,
    lambda_v: Vec<f64>,
    h: Vec<f64>,
    x: Vec<f64>,
    prior: Vec<f64>,
    p: Vec<f64>,
    m: Vec<f64>,
    t: Vec<f64>,
    hm: Vec<f64>,
    chol: Vec<f64>,
    gain: Vec<f64>,
}

impl DenseMkfp {
    /// A filter of N = `states` states at state 0, covariance `p0 I`.
    pub fn new(states: usize, p0: f64) -> DenseMkfp {
        let z = |k: usize| vec![0.0; k];
        let mut h = z(states);
        h[states - 1] = 1.0;
        let mut p = z(states * states);
        linalg::set_identity(&mut p, states);
        p.iter_mut().for_each(|v| *v *= p0);
        DenseMkfp {
            n: states,
            phi: z(states * states),
            lambda_u: z(states),
            lambda_v: z(states),
            h,
            x: z(states),
            prior: z(states),
            p,
            m: z(states * states),
            t: z(states * states),
            hm: z(states),
            chol: z(states * states),
            gain: z(states),
        }
    }

    /// The state estimate X̂(t|t).
    pub fn state(&self) -> &[f64] {
        &self.x
    }

    /// Set the state estimate (of length N).
    pub fn set_state(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
    }

    /// The covariance P(t|t), row-major N × N.
    pub fn covariance(&self) -> &[f64] {
        &self.p
    }

    /// The Kalman gain of the last step.
    pub fn gain(&self) -> &[f64] {
        &self.gain
    }

    /// M = Φ P Φᵀ + Ξ R1 Ξᵀ (eq. 4.2.8) with Φ rebuilt from `model` and dense products; the
    /// result in [`DenseMkfp::prior_covariance`].
    pub fn covariance_time_update(&mut self, model: &MkfpModel, r1: f64) {
        let n = self.n;
        model.dense_phi(&mut self.phi);
        linalg::mul(&self.phi, &self.p, &mut self.t, n, n, n);
        linalg::mul_nt(&self.t, &self.phi, &mut self.m, n, n, n);
        self.m[0] += r1;
    }

    /// M of the last time update.
    pub fn prior_covariance(&self) -> &[f64] {
        &self.m
    }

    /// One step with `model` (whose N must match): Φ and Λ rebuilt from it, then eqs.
    /// 4.2.7–4.2.8 and 4.2.4–4.2.6 with dense products.
    pub fn step(&mut self, model: &MkfpModel, u: f64, v: f64, y: f64, r1: f64, r2: f64) -> Result<(), MkfpFault> {
        let n = self.n;
        self.covariance_time_update(model, r1);
        model.dense_inputs(&mut self.lambda_u, &mut self.lambda_v);
        // X̄ = Φ X̂ + Λ u.
        linalg::mul(&self.phi, &self.x, &mut self.prior, n, n, 1);
        for i in 0..n {
            self.prior[i] += self.lambda_u[i] * u + self.lambda_v[i] * v;
        }
        // L = M Hᵀ / (H M Hᵀ + R2).
        linalg::mul(&self.h, &self.m, &mut self.hm, 1, n, n);
        let s: f64 = self.hm.iter().zip(&self.h).map(|(a, b)| a * b).sum::<f64>() + r2;
        if !(s > 0.0 && s.is_finite()) {
            return Err(MkfpFault::CovarianceNotPositiveDefinite);
        }
        linalg::mul(&self.m, &self.h, &mut self.gain, n, n, 1);
        self.gain.iter_mut().for_each(|g| *g /= s);
        // P = M − L H M.
        linalg::mul(&self.gain, &self.hm, &mut self.t, n, 1, n);
        for (t, m) in self.t.iter_mut().zip(&self.m) {
            *t = m - *t;
        }
        linalg::symmetrize(&mut self.t, n);
        if !linalg::is_positive_semidefinite(&self.t, &mut self.chol, n, super::ud::PSD_TOLERANCE) {
            return Err(MkfpFault::CovarianceNotPositiveDefinite);
        }
        let yhat: f64 = self.h.iter().zip(&self.prior).map(|(a, b)| a * b).sum();
        let omega = y - yhat;
        for i in 0..n {
            self.prior[i] += self.gain[i] * omega;
        }
        if !self.prior.iter().all(|v| v.is_finite()) {
            return Err(MkfpFault::NonFiniteState);
        }
        std::mem::swap(&mut self.x, &mut self.prior);
        std::mem::swap(&mut self.p, &mut self.t);
        Ok(())
    }
}
