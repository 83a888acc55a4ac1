//! The Kalman filter of eqs. 4.2.4–4.2.8 on the MKFP model, with the time update first (the
//! input read at tick t is u(t) = U(t−1), docs/adaptive.md):
//!
//! ```text
//! X̄(t) = Φ X̂(t−1) + Λ u(t)             M(t) = Φ P(t−1) Φᵀ + Ξ R1 Ξᵀ      (4.2.7, 4.2.8)
//! L(t) = M Hᵀ (H M Hᵀ + R2)⁻¹          ω(t) = y(t) − H X̄(t)               (4.2.4)
//! X̂(t) = X̄(t) + L ω(t)                 P(t) = M − L H M                   (4.2.5, 4.2.6)
//! ```
//!
//! The covariance is carried as its UD factors (`ud`), updated without ever forming
//! M − L H M, so it stays positive semi-definite to rounding however ill-conditioned it gets;
//! P itself is formed from them after each step for [`Mkfp::covariance`]. A step is computed
//! into spare buffers and kept only when the new state is finite and the factors are a
//! covariance's (finite, D not negative): a failed step leaves the filter as it was.
//!
//! The steady-state filter uses a fixed gain from the Riccati equation
//! ([`Mkfp::use_steady_state`]) and only updates the state.

use super::model::MkfpModel;
use super::ud::{Scratch, Ud};
use crate::error::ControlError;
use crate::linalg;
use crate::riccati::Dare;

/// Why a step was not kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MkfpFault {
    /// The new state estimate has a NaN or infinite entry.
    NonFiniteState,
    /// The new covariance is not positive semi-definite (or the innovation variance not
    /// positive): with the factored update, only from noise variances that are no variances
    /// or from non-finite numbers in the model.
    CovarianceNotPositiveDefinite,
}

impl std::fmt::Display for MkfpFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            MkfpFault::NonFiniteState => "the state estimate is not finite",
            MkfpFault::CovarianceNotPositiveDefinite => "the state covariance is not positive (semi-)definite",
        })
    }
}

/// The filter: model, state X̂(t|t), covariance P(t|t), gain, and the buffers a step needs.
#[derive(Debug, Clone)]
pub struct Mkfp {
    model: MkfpModel,
    /// X̂(t|t).
    x: Vec<f64>,
    /// X̄(t) of the last step, then the candidate X̂.
    prior: Vec<f64>,
    /// P(t|t), formed from `ud`.
    p: Vec<f64>,
    /// P(t|t)'s factors: what the time-varying steps update.
    ud: Ud,
    /// The factors of a step not yet kept, or of a covariance being factored.
    ud_next: Ud,
    /// Scratch: [Φ U | Ξ] (N (N + 1)), Φ for the Riccati equation, its solution.
    w: Vec<f64>,
    m: Vec<f64>,
    col: Vec<f64>,
    phi_col: Vec<f64>,
    /// L(t), or the steady-state gain.
    gain: Vec<f64>,
    /// The gain of a step not yet kept.
    candidate_gain: Vec<f64>,
    innovation: f64,
}

impl Mkfp {
    /// A filter for `model`, at state 0 with covariance `p0 I`.
    pub fn new(model: MkfpModel, p0: f64) -> Mkfp {
        let n = model.states();
        let mut f = Mkfp {
            model,
            x: vec![0.0; n],
            prior: vec![0.0; n],
            p: vec![0.0; n * n],
            ud: Ud::scaled_identity(n, p0),
            ud_next: Ud::scaled_identity(n, p0),
            w: vec![0.0; n * (n + 1)],
            m: vec![0.0; n * n],
            col: vec![0.0; n],
            phi_col: vec![0.0; n],
            gain: vec![0.0; n],
            candidate_gain: vec![0.0; n],
            innovation: 0.0,
        };
        f.reset_covariance(p0);
        f
    }

    /// The state-space model the filter runs on.
    pub fn model(&self) -> &MkfpModel {
        &self.model
    }

    /// The model, to change its coefficients (they take effect at the next step).
    pub fn model_mut(&mut self) -> &mut MkfpModel {
        &mut self.model
    }

    /// X̂(t|t).
    pub fn state(&self) -> &[f64] {
        &self.x
    }

    /// X̄(t), the a priori state of the last step.
    pub fn prior(&self) -> &[f64] {
        &self.prior
    }

    /// P(t|t), row-major N × N.
    pub fn covariance(&self) -> &[f64] {
        &self.p
    }

    /// The gain of the last step (L(t), or the steady-state gain).
    pub fn gain(&self) -> &[f64] {
        &self.gain
    }

    /// ω(t) = y(t) − H X̄(t) of the last step.
    pub fn innovation(&self) -> f64 {
        self.innovation
    }

    /// P = p0 I.
    pub fn reset_covariance(&mut self, p0: f64) {
        linalg::set_identity(&mut self.p, self.model.states());
        self.p.iter_mut().for_each(|v| *v *= p0);
        self.ud.set_scaled_identity(p0);
    }

    /// Put the state at rest at (u, v, y) ([`MkfpModel::rest_state`]); `false` (state
    /// unchanged) when Σξ = 0.
    pub fn start_at_rest(&mut self, u: f64, v: f64, y: f64) -> bool {
        if self.model.rest_state(u, v, y, &mut self.prior).is_none() {
            return false;
        }
        self.x.copy_from_slice(&self.prior);
        true
    }

    /// Replace state and covariance (its factors made from it). Lengths must be N and N²;
    /// refused, nothing changed, when `p` is not a covariance (not symmetric positive
    /// semi-definite and finite).
    pub fn set_state(&mut self, x: &[f64], p: &[f64]) -> Result<(), MkfpFault> {
        if !self.ud_next.factor(p) {
            return Err(MkfpFault::CovarianceNotPositiveDefinite);
        }
        std::mem::swap(&mut self.ud, &mut self.ud_next);
        self.x.copy_from_slice(x);
        self.ud.covariance(&mut self.p);
        Ok(())
    }

    /// The covariance's factors in one N × N matrix: D on the diagonal, U's strict upper
    /// triangle above it, zeros below: what a saved state keeps, so that a restored filter
    /// continues bit for bit.
    pub fn packed_factors(&self, out: &mut [f64]) {
        self.ud.packed(out);
    }

    /// Replace state, covariance (as [`Mkfp::packed_factors`] gave it) and gain (the gain may
    /// be the steady-state one). Lengths must be N, N² and N; refused, nothing changed, when
    /// the factors are no covariance's.
    pub fn restore(&mut self, x: &[f64], factors: &[f64], gain: &[f64]) -> Result<(), MkfpFault> {
        if !self.ud_next.set_packed(factors) {
            return Err(MkfpFault::CovarianceNotPositiveDefinite);
        }
        std::mem::swap(&mut self.ud, &mut self.ud_next);
        self.x.copy_from_slice(x);
        self.gain.copy_from_slice(gain);
        self.ud.covariance(&mut self.p);
        Ok(())
    }

    /// One step of the time-varying filter with the input u(t) = U(t−1), the measured
    /// disturbance v(t) and the measurement y(t). Allocation-free; on a fault nothing changes.
    pub fn step(&mut self, u: f64, v: f64, y: f64, r1: f64, r2: f64) -> Result<(), MkfpFault> {
        self.prior.copy_from_slice(&self.x);
        self.model.advance(&mut self.prior, u, v);
        let scratch = Scratch { col: &mut self.col, phi_col: &mut self.phi_col };
        self.ud.time_update(&self.model, r1, &mut self.ud_next, &mut self.w, scratch);
        let s = self.ud_next.measure_last(r2, &mut self.candidate_gain);
        if !(s > 0.0 && s.is_finite() && self.ud_next.is_covariance()) {
            return Err(MkfpFault::CovarianceNotPositiveDefinite);
        }
        let omega = y - self.prior[self.model.output_state()];
        if !self.candidate_state_ok(omega, &self.candidate_gain) {
            return Err(MkfpFault::NonFiniteState);
        }
        std::mem::swap(&mut self.gain, &mut self.candidate_gain);
        self.commit(omega);
        std::mem::swap(&mut self.ud, &mut self.ud_next);
        self.ud.covariance(&mut self.p);
        Ok(())
    }

    /// One step of the steady-state filter (the gain set by [`Mkfp::use_steady_state`]); the
    /// covariance stays at the steady state.
    pub fn step_steady(&mut self, u: f64, v: f64, y: f64) -> Result<(), MkfpFault> {
        let l = self.model.output_state();
        self.prior.copy_from_slice(&self.x);
        self.model.advance(&mut self.prior, u, v);
        let omega = y - self.prior[l];
        if !self.candidate_state_ok(omega, &self.gain) {
            return Err(MkfpFault::NonFiniteState);
        }
        self.commit(omega);
        Ok(())
    }

    /// Whether X̄ + L ω is finite.
    fn candidate_state_ok(&self, omega: f64, gain: &[f64]) -> bool {
        omega.is_finite() && self.prior.iter().zip(gain).all(|(&xb, &g)| (xb + g * omega).is_finite())
    }

    /// X̂ = X̄ + L ω with the gain now in `self.gain`.
    fn commit(&mut self, omega: f64) {
        for ((x, &xb), &g) in self.x.iter_mut().zip(&self.prior).zip(&self.gain) {
            *x = xb + g * omega;
        }
        self.innovation = omega;
    }

    /// Solve the steady-state filter for the current model (the DARE of eq. 4.2.9 with Ξ R1 Ξᵀ,
    /// in `dare`, a workspace of order N) and use it: the gain of eq. 4.2.10, and P(t|t) at its
    /// steady state. Allocation-free. On an error the filter is unchanged.
    pub fn use_steady_state(&mut self, dare: &mut Dare, r1: f64, r2: f64) -> Result<(), ControlError> {
        let big_n = self.model.states();
        let l = self.model.output_state();
        assert_eq!(dare.order(), big_n, "a Riccati workspace of order N");
        if !(r1 > 0.0 && r2 > 0.0 && r1.is_finite() && r2.is_finite()) {
            return Err(ControlError::InvalidParameter {
                name: "R1, R2",
                value: if r1 > 0.0 { r2 } else { r1 },
                reason: "noise variances must be positive and finite",
            });
        }
        {
            // Filter form: A = Φᵀ, G = Hᵀ H / R2, Q = Ξ R1 Ξᵀ.
            let (a, g, q) = dare.problem_mut();
            self.model.dense_phi(&mut self.w);
            for i in 0..big_n {
                for j in 0..big_n {
                    a[i * big_n + j] = self.w[j * big_n + i];
                }
            }
            g.fill(0.0);
            g[l * big_n + l] = 1.0 / r2;
            q.fill(0.0);
            q[0] = r1;
        }
        let m = dare.solve()?;
        let s = m[l * big_n + l] + r2;
        self.m.copy_from_slice(m);
        // P(t|t) of the steady state, and its factors, from which a time-varying filter would
        // go on (M's factors updated as a step does: P exactly symmetric, definite to rounding).
        if !self.ud_next.factor(&self.m) {
            return Err(ControlError::InvalidParameter {
                name: "R1, R2",
                value: r2 / r1,
                reason: "the Riccati solution is not a covariance",
            });
        }
        for i in 0..big_n {
            self.gain[i] = self.m[i * big_n + l] / s;
        }
        self.ud_next.measure_last(r2, &mut self.candidate_gain);
        std::mem::swap(&mut self.ud, &mut self.ud_next);
        self.ud.covariance(&mut self.p);
        Ok(())
    }

    /// Ŷ(t+j|t) for j = 1..=out.len() from X̂(t|t), with the inputs held at u (and v) from U(t)
    /// on: out[j−1] = H x after j time updates. `scratch` holds N numbers. O(N) per step ahead.
    pub fn predict_held(&self, u: f64, v: f64, scratch: &mut [f64], out: &mut [f64]) {
        scratch.copy_from_slice(&self.x);
        let l = self.model.output_state();
        for y in out.iter_mut() {
            self.model.advance(scratch, u, v);
            *y = scratch[l];
        }
    }
}
