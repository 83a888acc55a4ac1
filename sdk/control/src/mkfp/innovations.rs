//! The innovations model of the MKFP (Appendix 1) and its residual filters G_f.
//!
//! With a constant gain L, the filter is X̂(t) = Φ X̂(t−1) + Λ u(t) + L ω(t), ω the innovation,
//! and forward substitution through the rows of Φ gives (derivation in docs/mkfp.md)
//!
//! ```text
//! A x̂_n      = z^-1 B u + K1 ω + D ω/Δ,       K1 = l_n + l_{n−1} z^-1 + … + l_1 z^-(n−1)
//!                                               D  = l_0 (ξ_n z^-1 + … + ξ_1 z^-n)
//! y           = z^-d̂ x̂_n + E0 ω,              E0 = 1 + l_{n+d̂−1} z^-1 + … + l_{n+1} z^-(d̂−1)   (d̂ ≥ 1)
//!                                               E0 = 1 − l_n                                   (d̂ = 0)
//! y           = z^-(d̂+1) B/A u + C'/(AΔ) ω,   C' = E0 AΔ + z^-d̂ (K1 Δ + D)                   (A1.8)
//! ```
//!
//! C' is monic and equals z^-N det(zI − Φ(I − LH)), so its roots are the filter's poles.
//! (l_{n+d̂} cancels: A1.8's range l_0 … l_{n+d̂−1} is right.) The j-step prediction splits
//! C' = E_j AΔ + z^-j F_j (a Diophantine identity) and gives
//!
//! ```text
//! Ŷ(t+j|t) = z^-d̂ B/A U(t+j−1) + G_{f,j} (y(t) − z^-d̂ B/A u(t)),    G_{f,j} = F_j / C'
//! ```
//!
//! with G_{f,j}(1) = F_j(1)/C'(1) = 1 because AΔ vanishes at z = 1. For j = d̂ the split is the
//! one A1.8 writes, E_d̂ = E0 and F_d̂ = K1Δ + D (the thesis's eqs. 4.2.19–4.2.20): that G_f turns
//! the residual into x̂_n(t|t), the undelayed model output. The thesis's d̂+1-step predictor
//! (eqs. 4.2.17–4.2.25) needs F_{d̂+1}, not the printed K1Δ + D (docs/thesis-notes.md).

use super::model::MkfpModel;
use crate::diophantine::LongDivision;
use crate::error::ControlError;

/// Number of coefficients of C' as [`innovations_polynomial`] writes it: N for d̂ ≥ 1 (the
/// z^-N coefficient vanishes identically), N + 1 for d̂ = 0.
pub fn innovations_len(model: &MkfpModel) -> usize {
    if model.delay() >= 1 { model.states() } else { model.states() + 1 }
}

/// `out = A Δ` (n + 2 coefficients).
pub fn a_delta(model: &MkfpModel, out: &mut [f64]) {
    let a = model.a();
    let coef = |k: usize| if k == 0 { 1.0 } else { a.get(k - 1).copied().unwrap_or(0.0) };
    out[0] = 1.0;
    for k in 1..=model.order() + 1 {
        out[k] = coef(k) - coef(k - 1);
    }
}

/// C'(z^-1) of the innovations model for the gain `l` (N numbers), written into `out`
/// ([`innovations_len`] coefficients, ascending powers of z^-1). Allocation-free.
pub fn innovations_polynomial(model: &MkfpModel, l: &[f64], out: &mut [f64]) {
    let (n, d) = (model.order(), model.delay());
    let (a, xi) = (model.a(), model.xi());
    let out = &mut out[..innovations_len(model)];
    out.fill(0.0);
    let ad = |k: usize| {
        let coef = |k: usize| if k == 0 { 1.0 } else { a.get(k - 1).copied().unwrap_or(0.0) };
        if k == 0 { 1.0 } else { coef(k) - coef(k - 1) }
    };
    // E0 A Δ.
    let e0 = |m: usize| match (d, m) {
        (0, _) => 1.0 - l[n],
        (_, 0) => 1.0,
        (_, m) => l[n + d - m],
    };
    for m in 0..d.max(1) {
        let e = e0(m);
        for k in 0..=n + 1 {
            out[m + k] += e * ad(k);
        }
    }
    // z^-d̂ (K1 Δ + D): K1_k = l_{n−k} (k < n), D_k = l_0 ξ_{n+1−k} (k = 1..n).
    let k1 = |k: usize| if k < n { l[n - k] } else { 0.0 };
    for k in 0..=n {
        let k1_delta = k1(k) - if k >= 1 { k1(k - 1) } else { 0.0 };
        let dk = if k >= 1 { l[0] * xi[n - k] } else { 0.0 };
        out[d + k] += k1_delta + dk;
    }
}

/// The residual filters G_{f,j} = F_j/C' of one model: C' and AΔ for a gain, and F_j by long
/// division for any horizon up to the one it was made for. Allocation-free after
/// [`ResidualFilter::new`].
#[derive(Debug, Clone)]
pub struct ResidualFilter {
    c_prime: Vec<f64>,
    a_delta: Vec<f64>,
    division: LongDivision,
    max_horizon: usize,
}

impl ResidualFilter {
    /// Buffers for `model`'s orders and horizons 1..=`max_horizon`.
    pub fn new(model: &MkfpModel, max_horizon: usize) -> Result<ResidualFilter, ControlError> {
        let mut c_prime = vec![0.0; innovations_len(model)];
        c_prime[0] = 1.0;
        let mut a_delta = vec![0.0; model.order() + 2];
        self::a_delta(model, &mut a_delta);
        let division = LongDivision::new(&c_prime, &a_delta, max_horizon.max(1))?;
        Ok(ResidualFilter { c_prime, a_delta, division, max_horizon: max_horizon.max(1) })
    }

    /// Compute C' for `model` (of the orders given at creation) and the gain `l`, and F_j for
    /// horizon `j` (1..=max horizon).
    pub fn compute(&mut self, model: &MkfpModel, l: &[f64], j: usize) -> Result<(), ControlError> {
        if !(1..=self.max_horizon).contains(&j) {
            return Err(ControlError::InvalidParameter {
                name: "G_f horizon",
                value: j as f64,
                reason: "outside 1..=the largest horizon the filter was made for",
            });
        }
        innovations_polynomial(model, l, &mut self.c_prime);
        a_delta(model, &mut self.a_delta);
        self.division.reset(&self.c_prime, &self.a_delta)?;
        for _ in 0..j {
            self.division.advance();
        }
        Ok(())
    }

    /// C'(z^-1), the denominator of every G_{f,j} (ascending powers of z^-1).
    pub fn c_prime(&self) -> &[f64] {
        &self.c_prime
    }

    /// A Δ of the last [`ResidualFilter::compute`].
    pub fn a_delta(&self) -> &[f64] {
        &self.a_delta
    }

    /// F_j of the last [`ResidualFilter::compute`], the numerator of G_{f,j}.
    pub fn numerator(&self) -> &[f64] {
        self.division.remainder()
    }

    /// E_j: the first j terms of C'/(AΔ) (the weights of the future innovations in the j-step
    /// prediction error).
    pub fn e(&self) -> &[f64] {
        self.division.quotient()
    }

    /// G_{f,j}(1) = F_j(1)/C'(1) (1 exactly, up to rounding, for a stabilising gain).
    pub fn dc_gain(&self) -> f64 {
        self.numerator().iter().sum::<f64>() / self.c_prime.iter().sum::<f64>()
    }
}
