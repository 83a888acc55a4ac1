//! Real polynomials as plain coefficient slices.
//!
//! Two orderings occur in this crate and the function names say which one
//! they expect, because mixing them up is the classic bug:
//!
//! * **ascending** — `c[0] + c[1] x + c[2] x^2 + ...`. Discrete transfer
//!   functions store N(z^-1), D(z^-1) this way with `x = z^-1`.
//! * **descending** — `c[0] x^n + c[1] x^(n-1) + ... + c[n]` (numpy /
//!   Matlab `roots`, `polyval`). Continuous transfer functions in `s` and
//!   positive-power polynomials in `z` are stored this way.
//!
//! Note that `z^n · c(z^-1)` with `n = c.len() - 1` has *the same coefficient
//! list* read in descending powers of z; [`to_positive_powers`] makes that
//! explicit (and pads for a larger power).

use nalgebra::{Complex, DMatrix, Schur};

use crate::error::ControlError;

/// Sum of two ascending polynomials (the shorter one is zero-padded).
pub fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = a.len().max(b.len());
    (0..n).map(|i| a.get(i).copied().unwrap_or(0.0) + b.get(i).copied().unwrap_or(0.0)).collect()
}

/// `a - b` for ascending polynomials.
pub fn sub(a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = a.len().max(b.len());
    (0..n).map(|i| a.get(i).copied().unwrap_or(0.0) - b.get(i).copied().unwrap_or(0.0)).collect()
}

/// Product (convolution) of two polynomials. Works for either ordering as
/// long as both use the same one. Empty input gives an empty result.
pub fn mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    if a.is_empty() || b.is_empty() {
        return Vec::new();
    }
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, &ai) in a.iter().enumerate() {
        for (j, &bj) in b.iter().enumerate() {
            out[i + j] += ai * bj;
        }
    }
    out
}

/// `c` without its trailing zero coefficients (an ascending polynomial's true degree); at
/// least one coefficient is kept.
pub fn trim(c: &[f64]) -> &[f64] {
    let end = c.iter().rposition(|&x| x != 0.0).map_or(1, |i| i + 1);
    &c[..end.min(c.len())]
}

/// The value at z^-1 = 1 (the steady-state gain of a polynomial in z^-1): the sum of the
/// coefficients.
pub fn at_one(c: &[f64]) -> f64 {
    c.iter().sum()
}

/// `Δ c = (1 - z^-1) c(z^-1)`, ascending.
pub fn delta(c: &[f64]) -> Vec<f64> {
    mul(c, &[1.0, -1.0])
}

/// Evaluate an ascending polynomial `Σ c[k] x^k` at a complex `x` (Horner).
pub fn eval_ascending(c: &[f64], x: Complex<f64>) -> Complex<f64> {
    c.iter().rev().fold(Complex::new(0.0, 0.0), |acc, &ck| acc * x + ck)
}

/// Evaluate a descending polynomial `c[0] x^n + ... + c[n]` at complex `x`.
pub fn eval_descending(c: &[f64], x: Complex<f64>) -> Complex<f64> {
    c.iter().fold(Complex::new(0.0, 0.0), |acc, &ck| acc * x + ck)
}

/// Evaluate a polynomial in z^-1 (ascending, `c(z^-1)`) at the point `z`.
///
/// `z` must be non-zero; at `z = 0` the result is infinite/NaN as the
/// mathematics says.
pub fn eval_z_inv(c: &[f64], z: Complex<f64>) -> Complex<f64> {
    eval_ascending(c, z.inv())
}

/// Descending coefficients in z of `z^power · c(z^-1)`.
///
/// `power` must be at least `c.len() - 1` (otherwise the result is not a
/// polynomial); larger values append zeros, i.e. roots at the origin.
///
/// # Panics
/// If `power + 1 < c.len()`.
pub fn to_positive_powers(c: &[f64], power: usize) -> Vec<f64> {
    assert!(power + 1 >= c.len(), "z^{power} · c(z^-1) is not a polynomial for c of length {}", c.len());
    let mut out = c.to_vec();
    out.resize(power + 1, 0.0);
    out
}

/// Roots of a descending real polynomial (same convention as `numpy.roots`).
///
/// Leading zero coefficients lower the degree (no roots "at infinity" are
/// reported); trailing zero coefficients give roots exactly at 0. The rest
/// are eigenvalues of the companion matrix, balanced first (as LAPACK does
/// for numpy) and then polished by guarded Newton steps on the original
/// polynomial. An all-zero or constant polynomial has no roots.
///
/// Roots are returned in no particular order; conjugate pairs come out as
/// exact conjugates.
pub fn roots(desc: &[f64]) -> Result<Vec<Complex<f64>>, ControlError> {
    crate::error::check_finite("polynomial", desc)?;
    let start = match desc.iter().position(|&c| c != 0.0) {
        Some(s) => s,
        None => return Ok(Vec::new()),
    };
    let p = &desc[start..];
    let end = p.iter().rposition(|&c| c != 0.0).unwrap_or(0);
    let n_zero = p.len() - 1 - end;
    let core = &p[..=end];
    let mut out = vec![Complex::new(0.0, 0.0); n_zero];
    let deg = core.len() - 1;
    if deg == 0 {
        return Ok(out);
    }
    if deg == 1 {
        out.push(Complex::new(-core[1] / core[0], 0.0));
        return Ok(out);
    }
    // Companion matrix: first row -c[1..]/c[0], ones on the sub-diagonal.
    let mut m = DMatrix::<f64>::zeros(deg, deg);
    for j in 0..deg {
        m[(0, j)] = -core[j + 1] / core[0];
    }
    for i in 1..deg {
        m[(i, i - 1)] = 1.0;
    }
    balance(&mut m);
    let schur = Schur::try_new(m, f64::EPSILON, 10_000)
        .ok_or(ControlError::Numerical("companion-matrix eigenvalues did not converge"))?;
    let mut r: Vec<Complex<f64>> = schur.complex_eigenvalues().iter().copied().collect();
    polish(core, &mut r);
    out.extend(r);
    Ok(out)
}

/// Monic descending polynomial with the given roots, `Π (x - r_i)`,
/// returning real parts only. Intended for root sets that are closed under
/// conjugation (the imaginary parts then cancel up to rounding).
pub fn from_roots(r: &[Complex<f64>]) -> Vec<f64> {
    let mut c = vec![Complex::new(1.0, 0.0)];
    for &ri in r {
        let mut next = vec![Complex::new(0.0, 0.0); c.len() + 1];
        for (k, &ck) in c.iter().enumerate() {
            next[k] += ck;
            next[k + 1] -= ck * ri;
        }
        c = next;
    }
    c.iter().map(|x| x.re).collect()
}

/// Parlett–Reinsch balancing by powers of two (exact in floating point):
/// a diagonal similarity that equalises row and column norms, which makes the
/// eigenvalues of badly scaled companion matrices much more accurate.
fn balance(m: &mut DMatrix<f64>) {
    let n = m.nrows();
    let radix = 2.0_f64;
    let mut converged = false;
    let mut sweeps = 0;
    while !converged && sweeps < 100 {
        converged = true;
        sweeps += 1;
        for i in 0..n {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in 0..n {
                if j != i {
                    c += m[(j, i)].abs();
                    r += m[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            // Find f = 2^k with c·f ≈ r/f (within a factor of the radix).
            let mut f = 1.0;
            let mut cf = c;
            while cf < r / radix {
                f *= radix;
                cf = c * f * f;
            }
            while cf > r * radix {
                f /= radix;
                cf = c * f * f;
            }
            if c * f + r / f < 0.95 * s {
                converged = false;
                for j in 0..n {
                    m[(i, j)] /= f;
                    m[(j, i)] *= f;
                }
            }
        }
    }
}

/// A few guarded Newton steps per root on the original polynomial. A step is
/// taken only if it reduces |p| and moves the root less than half the
/// distance to its nearest neighbour, so clustered roots cannot swap.
fn polish(desc: &[f64], r: &mut [Complex<f64>]) {
    let deriv: Vec<f64> = {
        let n = desc.len() - 1;
        desc[..n].iter().enumerate().map(|(k, &c)| c * (n - k) as f64).collect()
    };
    for idx in 0..r.len() {
        let nearest = r
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != idx)
            .map(|(_, &x)| (x - r[idx]).norm())
            .fold(f64::INFINITY, f64::min);
        let mut x = r[idx];
        let mut px = eval_descending(desc, x).norm();
        for _ in 0..3 {
            let dp = eval_descending(&deriv, x);
            if dp.norm() == 0.0 {
                break;
            }
            let step = eval_descending(desc, x) / dp;
            let cand = x - step;
            let pc = eval_descending(desc, cand).norm();
            let improves = pc < px; // false for NaN as well
            if !improves || (cand - r[idx]).norm() > 0.5 * nearest {
                break;
            }
            x = cand;
            px = pc;
        }
        r[idx] = x;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(re: f64, im: f64) -> Complex<f64> {
        Complex::new(re, im)
    }

    #[test]
    fn add_sub_mul() {
        assert_eq!(add(&[1.0, 2.0], &[3.0]), vec![4.0, 2.0]);
        assert_eq!(sub(&[1.0], &[3.0, 1.0]), vec![-2.0, -1.0]);
        // (1 + x)(1 - x) = 1 - x^2
        assert_eq!(mul(&[1.0, 1.0], &[1.0, -1.0]), vec![1.0, 0.0, -1.0]);
        assert!(mul(&[], &[1.0]).is_empty());
    }

    #[test]
    fn evaluation_orders() {
        // 1 + 2x + 3x^2 at x = j  -> 1 - 3 + 2j
        assert_eq!(eval_ascending(&[1.0, 2.0, 3.0], c(0.0, 1.0)), c(-2.0, 2.0));
        // x^2 + 2x + 3 at x = j -> 2 + 2j
        assert_eq!(eval_descending(&[1.0, 2.0, 3.0], c(0.0, 1.0)), c(2.0, 2.0));
        // 1 - 0.5 z^-1 at z = 2 -> 0.75
        assert_eq!(eval_z_inv(&[1.0, -0.5], c(2.0, 0.0)), c(0.75, 0.0));
        assert_eq!(to_positive_powers(&[1.0, -0.5], 3), vec![1.0, -0.5, 0.0, 0.0]);
    }

    #[test]
    fn roots_handle_leading_and_trailing_zeros() {
        // 0·x^4 + x^3 - 3x^2 + 2x + 0 = x (x-1)(x-2)
        let mut r = roots(&[0.0, 1.0, -3.0, 2.0, 0.0]).unwrap();
        r.sort_by(|a, b| a.re.total_cmp(&b.re));
        assert_eq!(r.len(), 3);
        assert_eq!(r[0], c(0.0, 0.0));
        assert!((r[1] - c(1.0, 0.0)).norm() < 1e-14);
        assert!((r[2] - c(2.0, 0.0)).norm() < 1e-14);
        assert!(roots(&[0.0, 0.0]).unwrap().is_empty());
        assert!(roots(&[5.0]).unwrap().is_empty());
        assert_eq!(roots(&[2.0, -1.0]).unwrap(), vec![c(0.5, 0.0)]);
    }

    #[test]
    fn roots_of_badly_scaled_polynomial() {
        // (x - 1e-4)(x - 1)(x - 1e3): coefficients span many decades.
        let p = from_roots(&[c(1e-4, 0.0), c(1.0, 0.0), c(1e3, 0.0)]);
        let mut r = roots(&p).unwrap();
        r.sort_by(|a, b| a.re.total_cmp(&b.re));
        for (got, want) in r.iter().zip([1e-4, 1.0, 1e3]) {
            assert!((got.re - want).abs() <= 1e-12 * want, "{got} vs {want}");
            assert_eq!(got.im, 0.0);
        }
    }

    #[test]
    fn complex_roots_are_conjugate() {
        // x^2 - x + 0.5 -> 0.5 ± 0.5j
        let r = roots(&[1.0, -1.0, 0.5]).unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(r[0], r[1].conj());
        assert!((r[0].re - 0.5).abs() < 1e-15 && (r[0].im.abs() - 0.5).abs() < 1e-15);
        let back = from_roots(&r);
        for (a, b) in back.iter().zip([1.0, -1.0, 0.5]) {
            assert!((a - b).abs() < 1e-15);
        }
    }

    #[test]
    fn roots_reject_non_finite() {
        assert!(roots(&[1.0, f64::NAN]).is_err());
    }
}
