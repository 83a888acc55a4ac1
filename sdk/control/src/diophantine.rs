//! The Diophantine identity of predictive control, `C(z^-1) = E(z^-1) D(z^-1) + z^-k F(z^-1)`,
//! solved by long division of C by D in ascending powers of z^-1.
//!
//! Every k-step predictor in the thesis rests on it: RAC's eq. 3.5.5 (D = A'Δ), the least-squares
//! predictor's eq. 4.2.29 (D = AΔ, C = T), the MKFP's eq. 4.2.18 (C = the innovations polynomial),
//! and GPC's j-step predictions for every j of the horizon. E holds the first k terms of the
//! series C/D (the noise terms the prediction cannot know), F the remainder, shifted by k: with
//! `deg D = n` and `deg C = m`, `E` has k coefficients and `deg F = max(n - 1, m - k)`.
//!
//! Because E(1)·D(1) = 0 when D contains Δ, F(1) = C(1) then: the identity behind the offset-free
//! splits `F = F'Δ + C'(1)` (eq. 3.5.15) and `G_f(1) = 1` (eq. 4.2.26).
//!
//! [`LongDivision`] advances one k at a time without allocating, so an adaptive controller can
//! produce `E_j, F_j` for j = 1..N2 every sample from one buffer.

use crate::error::{ControlError, check_finite};

/// `E` and `F` of `C = E D + z^-k F`, ascending powers of z^-1.
#[derive(Debug, Clone, PartialEq)]
pub struct Diophantine {
    /// k coefficients: the first k terms of the power series C/D.
    pub e: Vec<f64>,
    /// The remainder: `max(len D, len C) - 1` coefficients (at least one), zero-padded where
    /// `deg F = max(deg D - 1, deg C - k)` is shorter.
    pub f: Vec<f64>,
}

/// Solve `C = E D + z^-k F` for `E` (k coefficients) and `F`.
///
/// `d[0]` must be non-zero (D is the denominator of a causal model) and `k >= 1`.
pub fn diophantine(c: &[f64], d: &[f64], k: usize) -> Result<Diophantine, ControlError> {
    let mut division = LongDivision::new(c, d, k)?;
    for _ in 0..k {
        division.advance();
    }
    Ok(Diophantine { e: division.quotient().to_vec(), f: division.remainder().to_vec() })
}

/// Long division of `C` by `D` in ascending powers of z^-1, one quotient term at a time: after
/// `j` calls of [`advance`](Self::advance), `quotient()` is `E_j` and `remainder()` is `F_j` of
/// `C = E_j D + z^-j F_j`. Allocates only in [`new`](Self::new).
#[derive(Debug, Clone)]
pub struct LongDivision {
    d: Vec<f64>,
    /// `C - E_j D`, unshifted: its first `j` entries are zero (up to rounding, and set to zero).
    rest: Vec<f64>,
    quotient: Vec<f64>,
    j: usize,
    max_k: usize,
    /// Length of every `F_j`: `max(len D, len C) - 1`, the longest any j needs, zero-padded, so
    /// every horizon has one shape.
    f_len: usize,
}

impl LongDivision {
    /// Prepare to divide `c` by `d` for up to `max_k` quotient terms.
    pub fn new(c: &[f64], d: &[f64], max_k: usize) -> Result<LongDivision, ControlError> {
        if c.is_empty() {
            return Err(ControlError::EmptyCoefficients { what: "Diophantine C" });
        }
        if d.is_empty() {
            return Err(ControlError::EmptyCoefficients { what: "Diophantine D" });
        }
        check_finite("Diophantine C", c)?;
        check_finite("Diophantine D", d)?;
        if d[0] == 0.0 {
            return Err(ControlError::ZeroLeadingDenominator);
        }
        if max_k == 0 {
            return Err(ControlError::InvalidParameter {
                name: "k",
                value: 0.0,
                reason: "the prediction horizon k must be at least 1",
            });
        }
        let f_len = (d.len() - 1).max(c.len().saturating_sub(1)).max(1);
        let rest_len = max_k + f_len;
        let mut rest = vec![0.0; rest_len.max(c.len())];
        rest[..c.len()].copy_from_slice(c);
        Ok(LongDivision { d: d.to_vec(), rest, quotient: Vec::with_capacity(max_k), j: 0, max_k, f_len })
    }

    /// Start again with a new `C` and `D` of the same lengths as at creation, without
    /// allocating (an adaptive model changes its coefficients, not its orders).
    pub fn reset(&mut self, c: &[f64], d: &[f64]) -> Result<(), ControlError> {
        if d.len() != self.d.len()
            || c.len() > self.f_len + 1
            || d[0] == 0.0
            || !c.iter().chain(d).all(|x| x.is_finite())
        {
            return Err(ControlError::InvalidParameter {
                name: "Diophantine",
                value: d.len() as f64,
                reason: "C and D must be finite and keep the lengths they were created with, with d[0] != 0",
            });
        }
        self.d.copy_from_slice(d);
        self.rest.iter_mut().for_each(|r| *r = 0.0);
        self.rest[..c.len()].copy_from_slice(c);
        self.quotient.clear();
        self.j = 0;
        Ok(())
    }

    /// One more quotient term: from `E_j, F_j` to `E_{j+1}, F_{j+1}`.
    ///
    /// # Panics
    /// Beyond the `max_k` terms the division was created for.
    pub fn advance(&mut self) {
        assert!(self.j < self.max_k, "long division created for {} terms", self.max_k);
        let j = self.j;
        let q = self.rest[j] / self.d[0];
        for (i, &di) in self.d.iter().enumerate() {
            if let Some(r) = self.rest.get_mut(j + i) {
                *r -= q * di;
            }
        }
        // Exactly zero by construction; rounding would otherwise leave a residue.
        self.rest[j] = 0.0;
        self.quotient.push(q);
        self.j += 1;
    }

    /// How many quotient terms have been taken (the current k).
    pub fn k(&self) -> usize {
        self.j
    }

    /// `E_k`: the k quotient terms so far.
    pub fn quotient(&self) -> &[f64] {
        &self.quotient
    }

    /// `F_k`, zero-padded to `max(len C, len D) - 1` coefficients (at least one).
    pub fn remainder(&self) -> &[f64] {
        &self.rest[self.j..self.j + self.f_len]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::poly;

    /// `E D + z^-k F`, to compare with C.
    fn recompose(e: &[f64], d: &[f64], f: &[f64], k: usize) -> Vec<f64> {
        let mut shifted = vec![0.0; k];
        shifted.extend_from_slice(f);
        poly::add(&poly::mul(e, d), &shifted)
    }

    fn assert_close(a: &[f64], b: &[f64], tol: f64) {
        let n = a.len().max(b.len());
        for i in 0..n {
            let (x, y) = (a.get(i).copied().unwrap_or(0.0), b.get(i).copied().unwrap_or(0.0));
            assert!((x - y).abs() <= tol, "coefficient {i}: {x} vs {y}\n{a:?}\n{b:?}");
        }
    }

    #[test]
    fn the_identity_holds_for_a_carima_model_at_every_horizon() {
        // D = A Δ with A = 1 - 0.9 z^-1; C = T = (1 - 0.8 z^-1)^2.
        let d = poly::mul(&[1.0, -0.9], &[1.0, -1.0]);
        let c = poly::mul(&[1.0, -0.8], &[1.0, -0.8]);
        for k in 1..=12 {
            let s = diophantine(&c, &d, k).unwrap();
            assert_eq!(s.e.len(), k);
            assert_eq!(s.f.len(), 2, "deg F = deg(AΔ) - 1 + 1 = 2 coefficients");
            assert_close(&recompose(&s.e, &d, &s.f, k), &c, 1e-13);
            // F(1) = C(1), since D(1) = 0.
            let (f1, c1): (f64, f64) = (s.f.iter().sum(), c.iter().sum());
            assert!((f1 - c1).abs() < 1e-13, "k = {k}: F(1) = {f1}, C(1) = {c1}");
        }
    }

    #[test]
    fn e_is_the_impulse_response_of_c_over_d() {
        // C/D = 1/(1 - 0.5 z^-1): E_k = 1, 0.5, 0.25, ...; F_k = 0.5^k.
        let s = diophantine(&[1.0], &[1.0, -0.5], 5).unwrap();
        assert_close(&s.e, &[1.0, 0.5, 0.25, 0.125, 0.0625], 0.0);
        assert_close(&s.f, &[0.03125], 0.0);
    }

    #[test]
    fn a_numerator_longer_than_the_horizon_keeps_its_tail_in_f() {
        // deg C = 4 > k + deg D - 1: F takes the part of C beyond z^-k.
        let c = [1.0, 0.3, -0.2, 0.1, 0.05];
        let d = [1.0, -0.7];
        let s = diophantine(&c, &d, 2).unwrap();
        assert_eq!(s.f.len(), 4);
        assert_close(&recompose(&s.e, &d, &s.f, 2), &c, 1e-15);
    }

    #[test]
    fn the_long_division_steps_through_all_horizons_and_restarts_without_allocating() {
        let d = poly::mul(&[1.0, -1.2, 0.35], &[1.0, -1.0]);
        let c = [1.0, -0.8];
        let mut div = LongDivision::new(&c, &d, 10).unwrap();
        for k in 1..=10 {
            div.advance();
            let direct = diophantine(&c, &d, k).unwrap();
            assert_eq!(div.quotient(), &direct.e[..]);
            assert_eq!(div.remainder(), &direct.f[..]);
        }
        let (c2, d2) = ([1.0, -0.5], poly::mul(&[1.0, -0.9, 0.2], &[1.0, -1.0]));
        div.reset(&c2, &d2).unwrap();
        div.advance();
        div.advance();
        let direct = diophantine(&c2, &d2, 2).unwrap();
        assert_eq!(div.quotient(), &direct.e[..]);
        assert_eq!(div.remainder(), &direct.f[..]);
    }

    #[test]
    fn bad_inputs_are_refused_with_a_reason() {
        assert!(matches!(diophantine(&[1.0], &[0.0, 1.0], 1), Err(ControlError::ZeroLeadingDenominator)));
        assert!(diophantine(&[1.0], &[1.0], 0).is_err());
        assert!(diophantine(&[], &[1.0], 1).is_err());
        assert!(matches!(diophantine(&[f64::NAN], &[1.0], 1), Err(ControlError::NonFinite { .. })));
    }
}
