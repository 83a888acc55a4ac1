//! The augmented process of the Robust Adaptive Controller (thesis sections 3.4 and 3.5.3):
//! `Z = P Y + Q U(t−k)` for a process `A y = B U(t−1−d)`, with rational weightings
//! `P = Pn/Pd`, `Q = Qn/Qd` and a model delay `k` (the RAC's d̂, counting the hold).
//!
//! Multiplying out (eq. 3.5.4, the delay mismatch of eq. 3.5.4's B' kept):
//!
//! ```text
//! A' = Pd Qd A
//! B' = Pn Qd z^-e B + Pd Qn A        e = (1 + d) − k, the samples the model delay is short by
//! C' = Pn Qd C                      (the RAC takes C = T, its T-filter)
//! ```
//!
//! so `Z(t) = B'/A' U(t−k) + C'/(A'Δ) ξ(t)`. The minimum-variance controller on Z inverts B',
//! so B''s zeros must be stable (assumption A3). With `Q = λΔ/Qd` they are the roots of
//! `B'(λ) = Pn Qd z^-e B + λ Pd Δ A`, linear in λ: [`ZeroLocus`] follows them and finds the
//! smallest λ beyond which all are stable by bisection on the crossing of the unit circle.
//!
//! [`controller_orders`] gives the number of F' and G coefficients the RAC estimates: from
//! eq. 3.5.5 with `deg E = k − 1`, `deg F = max(deg A', deg C' − k)` (the thesis prints
//! `max(deg C' − 1, deg A')`, right only for k = 1), `F = F'Δ + C'(1)` (deg F' = deg F − 1) and
//! `G = E B'` (deg G = k − 1 + deg B').

use nalgebra::Complex;

use crate::error::ControlError;
use crate::poly;

/// Degree of an ascending polynomial given by its coefficient count (its padded length).
fn degree(len: usize) -> usize {
    len.saturating_sub(1)
}

/// `A'` and `B'` (ascending) of the augmented process, for `a` = A including its leading 1,
/// `b` = B, and `e` samples of delay the model does not know about.
pub fn augmented_polynomials(
    a: &[f64],
    b: &[f64],
    e: usize,
    p: (&[f64], &[f64]),
    q: (&[f64], &[f64]),
) -> (Vec<f64>, Vec<f64>) {
    let ((pn, pd), (qn, qd)) = (p, q);
    let a_aug = poly::mul(&poly::mul(pd, qd), a);
    let mut delayed_b = vec![0.0; e];
    delayed_b.extend_from_slice(b);
    let b_aug = poly::add(&poly::mul(&poly::mul(pn, qd), &delayed_b), &poly::mul(&poly::mul(pd, qn), a));
    (a_aug, b_aug)
}

/// The augmented process as a transfer function from U(t) to Z(t), delays as leading zeros:
/// numerator `z^-(1+d) Pn Qd B + z^-k Pd Qn A`, denominator `A' = Pd Qd A`, for the process
/// `A y = B U(t−1−d)` (`a` with its leading 1) and a model delay `k` (either may be the longer).
/// The lengths depend only on the inputs' lengths.
pub fn augmented_transfer(
    a: &[f64],
    b: &[f64],
    d: usize,
    k: usize,
    p: (&[f64], &[f64]),
    q: (&[f64], &[f64]),
) -> (Vec<f64>, Vec<f64>) {
    let ((pn, pd), (qn, qd)) = (p, q);
    let shifted = |delay: usize, c: Vec<f64>| {
        let mut out = vec![0.0; delay];
        out.extend(c);
        out
    };
    let process = shifted(1 + d, poly::mul(&poly::mul(pn, qd), b));
    let weighting = shifted(k, poly::mul(&poly::mul(pd, qn), a));
    (poly::add(&process, &weighting), poly::mul(&poly::mul(pd, qd), a))
}

/// Coefficient counts of the polynomials a RAC instance is built from (their padded lengths:
/// the orders an on-line change may use). `q_num = 0` stands for Q = 0, which adds nothing to B'.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WeightingLengths {
    /// Coefficients of P's numerator.
    pub p_num: usize,
    /// Coefficients of P's denominator.
    pub p_den: usize,
    /// Coefficients of Q's numerator (0: Q = 0).
    pub q_num: usize,
    /// Coefficients of Q's denominator.
    pub q_den: usize,
    /// Coefficients of the T filter's numerator.
    pub t_num: usize,
}

/// `(n_f, n_g)`: how many coefficients F' and G have for a model of orders `na` (A) and `nb`
/// (B's coefficient count), model delay `k >= 1` (with the hold) and weightings of these lengths.
pub fn controller_orders(na: usize, nb: usize, k: usize, w: WeightingLengths) -> (usize, usize) {
    let deg_a = degree(w.p_den) + degree(w.q_den) + na;
    let deg_c = degree(w.t_num) + degree(w.p_num) + degree(w.q_den);
    let deg_f = deg_a.max(deg_c.saturating_sub(k));
    let deg_pqb = degree(nb) + degree(w.p_num) + degree(w.q_den);
    let deg_b = if w.q_num == 0 { deg_pqb } else { deg_pqb.max(degree(w.p_den) + degree(w.q_num) + na) };
    // F' has deg F coefficients (degree deg F − 1); G has deg G + 1 = k + deg B'.
    (deg_f, k + deg_b)
}

/// Zeros in the z-plane of the polynomial `c(z^-1)` (ascending): the roots of `z^n c(z^-1)`.
/// `None` when `c[0] = 0` while some later coefficient is not: the degree drops and a zero has
/// gone to infinity (a leading coefficient of zero, which a minimum-variance law divides by).
pub fn zeros_of(c: &[f64]) -> Result<Option<Vec<Complex<f64>>>, ControlError> {
    let c = poly::trim(c);
    if c.len() > 1 && c[0] == 0.0 {
        return Ok(None);
    }
    poly::roots(c).map(Some)
}

/// The largest modulus of the zeros of `c(z^-1)`; infinite when a zero is at infinity, 0 when
/// there are none.
pub fn max_zero_modulus(c: &[f64]) -> Result<f64, ControlError> {
    Ok(match zeros_of(c)? {
        None => f64::INFINITY,
        Some(z) => z.iter().map(|z| z.norm()).fold(0.0, f64::max),
    })
}

/// `B'(λ) = base + λ·slope`: the augmented numerator for `Q = λΔ/Qd`.
#[derive(Debug, Clone, PartialEq)]
pub struct ZeroLocus {
    /// `Pn Qd z^-e B`.
    pub base: Vec<f64>,
    /// `Pd Δ A`.
    pub slope: Vec<f64>,
}

/// One point of a locus.
#[derive(Debug, Clone, PartialEq)]
pub struct LocusPoint {
    /// The weighting's gain λ of this point.
    pub lambda: f64,
    /// The zeros; `None`: one went to infinity (see [`zeros_of`]).
    pub zeros: Option<Vec<Complex<f64>>>,
    /// The largest modulus among the zeros (infinite when one went to infinity).
    pub max_modulus: f64,
}

/// Where the largest zero modulus crosses 1 between two grid points, found by bisection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// The λ at which the largest modulus is 1.
    pub lambda: f64,
    /// True when the zeros are all stable just above `lambda`.
    pub becomes_stable: bool,
}

impl ZeroLocus {
    /// For the process `A y = B U(t−1−d)` (`a` with its leading 1), a RAC with model delay `k`
    /// (so `e = 1 + d − k` must be >= 0), `P = Pn/Pd` and `Q = λΔ/Qd`.
    pub fn new(
        a: &[f64],
        b: &[f64],
        d: usize,
        k: usize,
        p: (&[f64], &[f64]),
        qd: &[f64],
    ) -> Result<Self, ControlError> {
        if k == 0 || k > d + 1 {
            return Err(ControlError::InvalidParameter {
                name: "model delay",
                value: k as f64,
                reason: "the model delay (with the hold) must be at least 1 and at most the process's",
            });
        }
        for (what, c) in [("A", a), ("B", b), ("P numerator", p.0), ("P denominator", p.1), ("Q denominator", qd)] {
            if c.is_empty() {
                return Err(ControlError::EmptyCoefficients { what });
            }
            crate::error::check_finite(what, c)?;
        }
        let (_, base) = augmented_polynomials(a, b, 1 + d - k, p, (&[0.0], qd));
        let slope = poly::mul(p.1, &poly::delta(a));
        Ok(ZeroLocus { base, slope })
    }

    /// `B'(λ)`.
    pub fn numerator(&self, lambda: f64) -> Vec<f64> {
        let scaled: Vec<f64> = self.slope.iter().map(|c| lambda * c).collect();
        poly::add(&self.base, &scaled)
    }

    /// The zeros of the augmented numerator at `lambda`.
    pub fn at(&self, lambda: f64) -> Result<LocusPoint, ControlError> {
        let zeros = zeros_of(&self.numerator(lambda))?;
        let max_modulus = match &zeros {
            None => f64::INFINITY,
            Some(z) => z.iter().map(|z| z.norm()).fold(0.0, f64::max),
        };
        Ok(LocusPoint { lambda, zeros, max_modulus })
    }

    /// Every crossing of the unit circle by the largest zero between neighbouring points of
    /// `grid` (increasing), each located by bisection to the resolution of f64.
    pub fn crossings(&self, grid: &[f64]) -> Result<Vec<Crossing>, ControlError> {
        let stable = |l: f64| -> Result<bool, ControlError> { Ok(self.at(l)?.max_modulus < 1.0) };
        let mut out = Vec::new();
        let mut prev: Option<(f64, bool)> = None;
        for &l in grid {
            let s = stable(l)?;
            if let Some((lp, sp)) = prev
                && s != sp
            {
                let (mut lo, mut hi) = (lp, l);
                // Bisect until the interval cannot shrink: ~60 steps for any f64 interval.
                loop {
                    let mid = 0.5 * (lo + hi);
                    if mid <= lo || mid >= hi {
                        break;
                    }
                    if stable(mid)? == sp {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                out.push(Crossing { lambda: if s { hi } else { lo }, becomes_stable: s });
            }
            prev = Some((l, s));
        }
        Ok(out)
    }

    /// The smallest λ of the grid's range beyond which every zero is stable up to the grid's
    /// end: `Some(grid start)` when stable throughout, `None` when unstable at the end.
    pub fn threshold(&self, grid: &[f64]) -> Result<Option<f64>, ControlError> {
        let Some(&last) = grid.last() else { return Ok(None) };
        if self.at(last)?.max_modulus >= 1.0 {
            return Ok(None);
        }
        Ok(Some(self.crossings(grid)?.last().map_or(grid[0], |c| c.lambda)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_augmented_polynomials_multiply_out_eq_3_5_4() {
        // A = 1 - 0.7 z^-1, B = 0.9 + 1.5 z^-1, P = 1, Q = λΔ with λ = 2, no mismatch:
        // B' = B + 2 Δ A = 2.9 + (1.5 - 3.4) z^-1 + 1.4 z^-2.
        let (a, b) = ([1.0, -0.7], [0.9, 1.5]);
        let (a_aug, b_aug) = augmented_polynomials(&a, &b, 0, (&[1.0], &[1.0]), (&[2.0, -2.0], &[1.0]));
        assert_eq!(a_aug, [1.0, -0.7]);
        let want = [2.9, -1.9, 1.4];
        assert!(b_aug.iter().zip(want).all(|(x, w)| (x - w).abs() < 1e-15), "{b_aug:?}");
    }

    #[test]
    fn the_transfer_function_is_z_to_the_minus_k_times_b_prime_over_a_prime() {
        // The same process seen with the model delay k = 1 (two samples short): the transfer
        // function's numerator is z^-1 B' with B' = z^-2 B + Q A.
        let (a, b, q) = ([1.0, -0.7], [0.9, 1.5], ([2.0, -2.0], [1.0]));
        let (num, den) = augmented_transfer(&a, &b, 2, 1, (&[1.0], &[1.0]), (&q.0, &q.1));
        let (_, b_aug) = augmented_polynomials(&a, &b, 2, (&[1.0], &[1.0]), (&q.0, &q.1));
        assert_eq!(num[0], 0.0);
        assert_eq!(&num[1..], &b_aug[..]);
        assert_eq!(den, [1.0, -0.7]);
    }

    #[test]
    fn controller_orders_follow_the_degrees() {
        let plain = WeightingLengths { p_num: 1, p_den: 1, q_num: 0, q_den: 1, t_num: 1 };
        // Rohrs model, orders 3/3, k = 1, P = 1, Q = 0: deg F = 3, G = E B with deg 2.
        assert_eq!(controller_orders(3, 3, 1, plain), (3, 3));
        // A constant Q (length 1) adds Pd Qn A of degree 3 to B'.
        assert_eq!(controller_orders(3, 3, 1, WeightingLengths { q_num: 1, ..plain }), (3, 4));
        // Q = 5Δ: deg B' = max(2, 1 + 3) = 4, G has 5.
        assert_eq!(controller_orders(3, 3, 1, WeightingLengths { q_num: 2, ..plain }), (3, 5));
        // CSTH run 7: na = 1, nb = 2, k = 5, P = 3(1 - 0.66 z^-1), Q = 3Δ/(1 - 0.7 z^-1):
        // deg A' = 2, deg C' = 2 (< k), deg B' = max(1 + 1 + 1, 0 + 1 + 1) = 3.
        let run7 = WeightingLengths { p_num: 2, p_den: 1, q_num: 2, q_den: 2, t_num: 1 };
        assert_eq!(controller_orders(1, 2, 5, run7), (2, 8));
        // A long T with k = 1: deg F = deg C' - 1 when that is larger than deg A' (the thesis's
        // max(δC' - 1, δA') holds for k = 1).
        assert_eq!(controller_orders(1, 1, 1, WeightingLengths { t_num: 4, ..plain }), (2, 1));
        assert_eq!(controller_orders(1, 1, 2, WeightingLengths { t_num: 4, ..plain }), (1, 2));
    }

    #[test]
    fn the_first_order_case_i_crosses_where_the_zero_reaches_minus_one() {
        // B'(λ) = (0.9 + λ) + (1.5 - 1.7λ) z^-1 + 0.7λ z^-2: a zero at z = -1 when
        // (0.9 + λ) - (1.5 - 1.7λ) + 0.7λ = 0, i.e. λ = 0.6/3.4; the product of the zeros,
        // 0.7λ/(0.9 + λ), stays below 1, so this is the only crossing.
        let locus = ZeroLocus::new(&[1.0, -0.7], &[0.9, 1.5], 2, 3, (&[1.0], &[1.0]), &[1.0]).unwrap();
        let grid: Vec<f64> = (0..=600).map(|i| i as f64 * 0.01).collect();
        let t = locus.threshold(&grid).unwrap().unwrap();
        assert!((t - 0.6 / 3.4).abs() < 1e-12, "{t}");
        assert_eq!(locus.crossings(&grid).unwrap().len(), 1);
    }

    #[test]
    fn a_zero_at_infinity_counts_as_unstable() {
        // λ = 0 with a mismatch: B' = z^-2 B has a zero leading coefficient.
        let locus = ZeroLocus::new(&[1.0, -0.7], &[0.9, 1.5], 2, 1, (&[1.0], &[1.0]), &[1.0]).unwrap();
        let p = locus.at(0.0).unwrap();
        assert!(p.zeros.is_none() && p.max_modulus.is_infinite());
        assert!(ZeroLocus::new(&[1.0], &[1.0], 0, 2, (&[1.0], &[1.0]), &[1.0]).is_err(), "model delay too long");
    }
}
