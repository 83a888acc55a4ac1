//! The covariance of a recursive least-squares estimator and its update with forgetting,
//!
//! ```text
//! k(t) = P φ / (λ + φᵀ P φ)                                 gain  (P = P(t−1))
//! P(t) = [P − P φ φᵀ P / (λ + φᵀ P φ)] / λ                  eq. 4.3.7 without its index shift
//! ```
//!
//! kept either as Bierman's factors P = U D Uᵀ (U unit upper triangular, D diagonal; thesis
//! section 4.3.3 feature 3) or as the plain symmetric matrix, for comparison. Both give the same
//! gain and the same P to rounding; the factored form keeps P symmetric and positive definite by
//! construction (D > 0), where the plain form's subtraction can lose it when P is ill-conditioned.
//!
//! Bierman's measurement update (Bierman 1977, *Factorization Methods for Discrete Sequential
//! Estimation*, ch. V) of `P − P φ φᵀ P/(r + φᵀ P φ)` with `r = λ`, followed by D ← D/λ, is the
//! update above: with f = Uᵀφ, g = D f and α₀ = λ, for j = 1..n
//!
//! ```text
//! α_j = α_{j−1} + f_j g_j,    d_j ← d_j α_{j−1}/α_j,    u_ij ← u_ij − (f_j/α_{j−1}) k_i,
//! k_i ← k_i + u_ij g_j (old u_ij, i < j),    k_j = g_j;    gain = k/α_n,  α_n = λ + φᵀPφ.
//! ```
//!
//! A step computes [`Covariance::prepare`] (φᵀPφ, which the forgetting policies need before λ is
//! chosen) and then [`Covariance::update`]; neither allocates.

use crate::error::ControlError;

/// How the covariance is kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Factorization {
    /// Bierman's P = U D Uᵀ.
    Udu,
    /// The plain symmetric matrix P.
    Plain,
}

/// Why a covariance can no longer be trusted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CovarianceFault {
    /// A D element (UDU) or diagonal element (plain) is not positive, or not finite: P is no
    /// longer positive definite.
    NotPositiveDefinite {
        /// The index of the element.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// The trace is not finite.
    TraceNotFinite,
}

impl std::fmt::Display for CovarianceFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CovarianceFault::NotPositiveDefinite { index, value } => {
                write!(f, "the covariance is no longer positive definite (element {index} of its diagonal is {value})")
            }
            CovarianceFault::TraceNotFinite => write!(f, "the covariance's trace is not finite"),
        }
    }
}

/// P, as UDU factors or plain, with the scratch a step needs.
#[derive(Debug, Clone, PartialEq)]
pub struct Covariance {
    kind: Factorization,
    n: usize,
    /// UDU: U row-major n×n (unit diagonal stored, strict lower part zero). Plain: P row-major.
    m: Vec<f64>,
    /// UDU: D. Plain: empty.
    d: Vec<f64>,
    /// UDU: f = Uᵀφ. Plain: φ.
    f: Vec<f64>,
    /// UDU: g = D f. Plain: g = P φ.
    g: Vec<f64>,
    /// P φ (UDU: U g), when asked for.
    pphi: Vec<f64>,
    /// φᵀ P φ of the prepared regressor.
    s: f64,
}

impl Covariance {
    /// P = p0·I for `n` parameters. `p0` must be positive and finite.
    pub fn new(kind: Factorization, n: usize, p0: f64) -> Result<Covariance, ControlError> {
        super::positive("p0", p0)?;
        let d = if kind == Factorization::Udu { vec![0.0; n] } else { Vec::new() };
        let mut c = Covariance {
            kind,
            n,
            m: vec![0.0; n * n],
            d,
            f: vec![0.0; n],
            g: vec![0.0; n],
            pphi: vec![0.0; n],
            s: 0.0,
        };
        c.reset(p0);
        Ok(c)
    }

    /// How the covariance is stored and updated (UDU or plain).
    pub fn factorization(&self) -> Factorization {
        self.kind
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the covariance has order 0.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// P = p0·I (U = I, D = p0).
    pub fn reset(&mut self, p0: f64) {
        let n = self.n;
        self.m.fill(0.0);
        for i in 0..n {
            self.m[i * n + i] = if self.kind == Factorization::Udu { 1.0 } else { p0 };
        }
        self.d.fill(p0);
    }

    /// Prepare an update with regressor `phi`: returns s = φᵀ P φ. Does not change P.
    #[allow(clippy::needless_range_loop)] // matrix indices read clearer than zipped iterators
    pub fn prepare(&mut self, phi: &[f64]) -> f64 {
        let n = self.n;
        assert_eq!(phi.len(), n, "regressor length");
        let mut s = 0.0;
        match self.kind {
            Factorization::Udu => {
                for j in 0..n {
                    // f_j = φ_j + Σ_{i<j} u_ij φ_i
                    let mut fj = phi[j];
                    for i in 0..j {
                        fj += self.m[i * n + j] * phi[i];
                    }
                    self.f[j] = fj;
                    self.g[j] = self.d[j] * fj;
                    s += fj * self.g[j];
                }
            }
            Factorization::Plain => {
                self.f.copy_from_slice(phi);
                for i in 0..n {
                    let row = &self.m[i * n..(i + 1) * n];
                    self.g[i] = row.iter().zip(phi).map(|(p, x)| p * x).sum();
                }
                s = phi.iter().zip(&self.g).map(|(x, g)| x * g).sum();
            }
        }
        self.s = s;
        s
    }

    /// ‖P φ‖² of the prepared regressor (the constant-trace policy and the trace bound need it).
    pub fn pphi_norm_squared(&mut self) -> f64 {
        let n = self.n;
        match self.kind {
            Factorization::Udu => {
                for i in 0..n {
                    // (U g)_i = g_i + Σ_{j>i} u_ij g_j
                    let mut h = self.g[i];
                    for j in i + 1..n {
                        h += self.m[i * n + j] * self.g[j];
                    }
                    self.pphi[i] = h;
                }
            }
            Factorization::Plain => self.pphi.copy_from_slice(&self.g),
        }
        self.pphi.iter().map(|h| h * h).sum()
    }

    /// Update P with forgetting factor `lambda` for the prepared regressor and write the gain
    /// k = P φ/(λ + φᵀ P φ) into `gain`.
    #[allow(clippy::needless_range_loop)]
    pub fn update(&mut self, lambda: f64, gain: &mut [f64]) {
        let n = self.n;
        assert_eq!(gain.len(), n, "gain length");
        match self.kind {
            Factorization::Udu => {
                let mut alpha = lambda;
                for j in 0..n {
                    let (fj, gj) = (self.f[j], self.g[j]);
                    let alpha_prev = alpha;
                    alpha = alpha_prev + fj * gj;
                    self.d[j] *= alpha_prev / alpha;
                    let p = -fj / alpha_prev;
                    for (i, ki) in gain.iter_mut().enumerate().take(j) {
                        let u = self.m[i * n + j];
                        self.m[i * n + j] = u + *ki * p;
                        *ki += u * gj;
                    }
                    gain[j] = gj;
                }
                for k in gain.iter_mut() {
                    *k /= alpha;
                }
                for d in &mut self.d {
                    *d /= lambda;
                }
            }
            Factorization::Plain => {
                let alpha = lambda + self.s;
                // Reciprocals: n(n+1) divisions would cost more than the rest of the update.
                let (inv_alpha, inv_lambda) = (1.0 / alpha, 1.0 / lambda);
                for i in 0..n {
                    let gi = self.g[i];
                    gain[i] = gi * inv_alpha;
                    let ki = gi * inv_alpha;
                    for j in i..n {
                        let p = (self.m[i * n + j] - ki * self.g[j]) * inv_lambda;
                        self.m[i * n + j] = p;
                        self.m[j * n + i] = p;
                    }
                }
            }
        }
    }

    /// trace P.
    pub fn trace(&self) -> f64 {
        let n = self.n;
        match self.kind {
            // P_jj... Σ_j tr(d_j u_j u_jᵀ) = Σ_j d_j Σ_{i<=j} u_ij².
            Factorization::Udu => {
                (0..n).map(|j| self.d[j] * (0..=j).map(|i| self.m[i * n + j].powi(2)).sum::<f64>()).sum()
            }
            Factorization::Plain => (0..n).map(|i| self.m[i * n + i]).sum(),
        }
    }

    /// The positive-definiteness checks a step can afford: D (UDU) or P's diagonal (plain)
    /// positive and finite, and a finite `trace` (this covariance's [`Covariance::trace`],
    /// which catches a non-finite U).
    pub fn check(&self, trace: f64) -> Result<(), CovarianceFault> {
        let n = self.n;
        let diagonal = (0..n).map(|i| if self.kind == Factorization::Udu { self.d[i] } else { self.m[i * n + i] });
        for (index, value) in diagonal.enumerate() {
            if !(value > 0.0 && value.is_finite()) {
                return Err(CovarianceFault::NotPositiveDefinite { index, value });
            }
        }
        if !trace.is_finite() {
            return Err(CovarianceFault::TraceNotFinite);
        }
        Ok(())
    }

    /// P as a full row-major n×n matrix into `out` (UDU: multiplied out).
    pub fn matrix(&self, out: &mut [f64]) {
        let n = self.n;
        assert_eq!(out.len(), n * n, "matrix length");
        match self.kind {
            Factorization::Udu => {
                for i in 0..n {
                    for k in i..n {
                        let p: f64 = (k..n).map(|j| self.m[i * n + j] * self.d[j] * self.m[k * n + j]).sum();
                        out[i * n + k] = p;
                        out[k * n + i] = p;
                    }
                }
            }
            Factorization::Plain => out.copy_from_slice(&self.m),
        }
    }

    /// The factors U (row-major, unit upper triangular) and D; `None` for a plain covariance.
    pub fn factors(&self) -> Option<(&[f64], &[f64])> {
        (self.kind == Factorization::Udu).then_some((&self.m, &self.d))
    }

    /// Numbers in [`Covariance::state`]: n(n+1)/2.
    pub fn state_len(&self) -> usize {
        self.n * (self.n + 1) / 2
    }

    /// The state for saving: UDU: U's strict upper triangle row by row, then D; plain: P's upper
    /// triangle (diagonal included) row by row.
    pub fn state(&self, out: &mut Vec<f64>) {
        let n = self.n;
        match self.kind {
            Factorization::Udu => {
                for i in 0..n {
                    out.extend_from_slice(&self.m[i * n + i + 1..(i + 1) * n]);
                }
                out.extend_from_slice(&self.d);
            }
            Factorization::Plain => {
                for i in 0..n {
                    out.extend_from_slice(&self.m[i * n + i..(i + 1) * n]);
                }
            }
        }
    }

    /// Restore what [`Covariance::state`] wrote (exactly [`Covariance::state_len`] numbers).
    pub fn set_state(&mut self, s: &[f64]) -> Result<(), ControlError> {
        if s.len() != self.state_len() {
            return Err(ControlError::StateLength { expected: self.state_len(), got: s.len() });
        }
        crate::error::check_finite("covariance state", s)?;
        let n = self.n;
        let mut next = s.iter().copied();
        match self.kind {
            Factorization::Udu => {
                self.m.fill(0.0);
                for i in 0..n {
                    self.m[i * n + i] = 1.0;
                    for j in i + 1..n {
                        self.m[i * n + j] = next.next().unwrap_or(0.0);
                    }
                }
                for d in &mut self.d {
                    *d = next.next().unwrap_or(0.0);
                }
            }
            Factorization::Plain => {
                for i in 0..n {
                    for j in i..n {
                        let p = next.next().unwrap_or(0.0);
                        self.m[i * n + j] = p;
                        self.m[j * n + i] = p;
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// P − Pφφᵀ P/(λ + φᵀPφ), all over λ, computed directly from a full P.
    fn direct(p: &[f64], phi: &[f64], lambda: f64) -> (Vec<f64>, Vec<f64>) {
        let n = phi.len();
        let pphi: Vec<f64> = (0..n).map(|i| (0..n).map(|j| p[i * n + j] * phi[j]).sum()).collect();
        let s: f64 = phi.iter().zip(&pphi).map(|(a, b)| a * b).sum();
        let gain = pphi.iter().map(|v| v / (lambda + s)).collect();
        let p_new = (0..n * n).map(|k| (p[k] - pphi[k / n] * pphi[k % n] / (lambda + s)) / lambda).collect();
        (gain, p_new)
    }

    #[test]
    fn both_forms_give_the_textbook_update_to_rounding() {
        let n = 4;
        for kind in [Factorization::Udu, Factorization::Plain] {
            let mut c = Covariance::new(kind, n, 10.0).unwrap();
            let mut p = vec![0.0; n * n];
            let mut gain = vec![0.0; n];
            for t in 0..40 {
                let phi: Vec<f64> = (0..n).map(|i| ((t * 7 + i * 3) % 11) as f64 / 5.0 - 1.0).collect();
                let lambda = if t % 3 == 0 { 0.97 } else { 1.0 };
                c.matrix(&mut p);
                let (gain_ref, p_ref) = direct(&p, &phi, lambda);
                let s = c.prepare(&phi);
                let s_ref: f64 = (0..n).map(|i| (0..n).map(|j| phi[i] * p[i * n + j] * phi[j]).sum::<f64>()).sum();
                assert!((s - s_ref).abs() <= 1e-12 * s_ref.abs().max(1.0), "{kind:?} t = {t}: s");
                let q = c.pphi_norm_squared();
                let q_ref: f64 = gain_ref.iter().map(|k| (k * (lambda + s_ref)).powi(2)).sum();
                assert!((q - q_ref).abs() <= 1e-11 * q_ref.max(1.0), "{kind:?} t = {t}: |P phi|^2 {q} vs {q_ref}");
                c.update(lambda, &mut gain);
                c.matrix(&mut p);
                let scale = p_ref.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                for k in 0..n * n {
                    assert!(
                        (p[k] - p_ref[k]).abs() <= 1e-12 * scale,
                        "{kind:?} t = {t}: P[{k}] {} vs {}",
                        p[k],
                        p_ref[k]
                    );
                }
                for i in 0..n {
                    assert!((gain[i] - gain_ref[i]).abs() <= 1e-12 * gain_ref[i].abs().max(1e-3), "{kind:?} gain");
                }
                let trace: f64 = (0..n).map(|i| p[i * n + i]).sum();
                assert!((c.trace() - trace).abs() <= 1e-12 * trace);
                c.check(c.trace()).unwrap();
            }
        }
    }

    #[test]
    fn the_state_round_trips_and_a_bad_diagonal_is_caught() {
        for kind in [Factorization::Udu, Factorization::Plain] {
            let mut c = Covariance::new(kind, 3, 2.0).unwrap();
            let mut gain = [0.0; 3];
            c.prepare(&[1.0, -0.5, 0.25]);
            c.update(0.9, &mut gain);
            let mut s = Vec::new();
            c.state(&mut s);
            assert_eq!(s.len(), c.state_len());
            let mut d = Covariance::new(kind, 3, 1.0).unwrap();
            d.set_state(&s).unwrap();
            let (mut pc, mut pd) = ([0.0; 9], [0.0; 9]);
            c.matrix(&mut pc);
            d.matrix(&mut pd);
            assert_eq!(pc, pd);
            // The first diagonal element (D[0], P[0][0]) is the last or first state number.
            let at = if kind == Factorization::Udu { 3 } else { 0 };
            s[at] = -1.0;
            d.set_state(&s).unwrap();
            assert_eq!(d.check(d.trace()), Err(CovarianceFault::NotPositiveDefinite { index: 0, value: -1.0 }));
        }
        assert!(Covariance::new(Factorization::Udu, 2, 0.0).is_err());
    }
}
