//! The discrete algebraic Riccati equation (DARE), in the control form `scipy.linalg.
//! solve_discrete_are` solves:
//!
//! ```text
//! Aᵀ X A − X − Aᵀ X B (R + Bᵀ X B)⁻¹ Bᵀ X A + Q = 0,   equivalently   X = Aᵀ X (I + G X)⁻¹ A + Q,
//! G = B R⁻¹ Bᵀ
//! ```
//!
//! A steady-state Kalman filter's a priori covariance M solves it with A = Φᵀ, B = Hᵀ, R = R2
//! and Q = Ξ R1 Ξᵀ (eq. 4.2.9 of the thesis prints R1 where Ξ R1 Ξᵀ belongs); the filter is
//! then L = M Hᵀ (H M Hᵀ + R2)⁻¹ (eq. 4.2.10).
//!
//! Solved by the structure-preserving doubling algorithm (SDA; E. K.-W. Chu, H.-Y. Fan and
//! W.-W. Lin, Linear Algebra Appl. 396, 2005):
//!
//! ```text
//! A₀ = A, G₀ = G, H₀ = Q;   W = I + G_k H_k
//! A_{k+1} = A_k W⁻¹ A_k,   G_{k+1} = G_k + A_k W⁻¹ G_k A_kᵀ,   H_{k+1} = H_k + A_kᵀ H_k W⁻¹ A_k
//! ```
//!
//! H_k is the Riccati recursion's value after 2^k steps from X = Q, so it converges
//! quadratically to the stabilising solution when one exists. The answer is then checked
//! rather than trusted: its residual must be at rounding level and the closed loop
//! (I + G X)⁻¹ A must be stable (its powers, by repeated squaring, must vanish). A problem with
//! no stabilising solution (a mode on or outside the unit circle that the output does not see,
//! or one on the unit circle the noise does not reach) is refused with that reason.
//!
//! [`Dare`] owns every buffer, so repeated solves of one order do not allocate.

use nalgebra::DMatrix;

use crate::error::{ControlError, check_finite};
use crate::linalg;

/// Doublings before giving up: 2^64 steps of the recursion.
const MAX_DOUBLINGS: usize = 64;
/// Relative change of H_k, in its largest entry, at which the doubling has converged.
const CONVERGED: f64 = 1e-14;
/// Largest relative residual accepted: well above the ~1e-15 the converged SDA leaves, well
/// below any error that would change a Kalman gain visibly.
const MAX_RESIDUAL: f64 = 1e-9;
/// Squarings of the closed loop tried when deciding its stability: a spectral radius of
/// 1 − 1e-12 still decays below the threshold within them.
const MAX_SQUARINGS: usize = 60;

const NO_STABILISING_SOLUTION: &str = "the Riccati equation has no stabilising solution: a mode on or outside the \
     unit circle is not seen by the output, or one on the unit circle is not driven by the noise";

/// A workspace for the DARE of order n: set the problem through [`Dare::problem_mut`], then
/// [`Dare::solve`].
#[derive(Debug, Clone)]
pub struct Dare {
    n: usize,
    a0: Vec<f64>,
    g0: Vec<f64>,
    q0: Vec<f64>,
    a: Vec<f64>,
    g: Vec<f64>,
    h: Vec<f64>,
    w: Vec<f64>,
    x1: Vec<f64>,
    x2: Vec<f64>,
    t: Vec<f64>,
    piv: Vec<usize>,
    iterations: usize,
    residual: f64,
}

impl Dare {
    /// A workspace for `n × n` problems (all buffers allocated here).
    pub fn new(n: usize) -> Dare {
        let z = || vec![0.0; n * n];
        Dare {
            n,
            a0: z(),
            g0: z(),
            q0: z(),
            a: z(),
            g: z(),
            h: z(),
            w: z(),
            x1: z(),
            x2: z(),
            t: z(),
            piv: vec![0; n],
            iterations: 0,
            residual: f64::NAN,
        }
    }

    /// The order n.
    pub fn order(&self) -> usize {
        self.n
    }

    /// The problem's A, G = B R⁻¹ Bᵀ and Q, row-major `n × n`, to be filled in before
    /// [`Dare::solve`]. G and Q must be symmetric positive semi-definite.
    pub fn problem_mut(&mut self) -> (&mut [f64], &mut [f64], &mut [f64]) {
        (&mut self.a0, &mut self.g0, &mut self.q0)
    }

    /// Solve the problem set in [`Dare::problem_mut`]; the stabilising solution X, row-major.
    pub fn solve(&mut self) -> Result<&[f64], ControlError> {
        let n = self.n;
        check_finite("Riccati A", &self.a0)?;
        check_finite("Riccati G", &self.g0)?;
        check_finite("Riccati Q", &self.q0)?;
        self.a.copy_from_slice(&self.a0);
        self.g.copy_from_slice(&self.g0);
        self.h.copy_from_slice(&self.q0);
        linalg::symmetrize(&mut self.g, n);
        linalg::symmetrize(&mut self.h, n);
        self.iterations = 0;
        self.residual = f64::NAN;
        let mut converged = false;
        while self.iterations < MAX_DOUBLINGS {
            self.iterations += 1;
            // W = I + G H, factored; X1 = W⁻¹ A, X2 = W⁻¹ G.
            linalg::mul(&self.g, &self.h, &mut self.w, n, n, n);
            for i in 0..n {
                self.w[i * n + i] += 1.0;
            }
            if !linalg::lu_factor(&mut self.w, &mut self.piv, n) {
                return Err(ControlError::Numerical("Riccati doubling: I + G H became singular"));
            }
            self.x1.copy_from_slice(&self.a);
            linalg::lu_solve(&self.w, &self.piv, &mut self.x1, n, n);
            self.x2.copy_from_slice(&self.g);
            linalg::lu_solve(&self.w, &self.piv, &mut self.x2, n, n);
            // G += A X2 Aᵀ.
            linalg::mul(&self.a, &self.x2, &mut self.t, n, n, n);
            linalg::mul_nt(&self.t, &self.a, &mut self.x2, n, n, n);
            for (g, d) in self.g.iter_mut().zip(&self.x2) {
                *g += d;
            }
            // H += Aᵀ H X1, keeping the change to judge convergence.
            linalg::mul(&self.h, &self.x1, &mut self.t, n, n, n);
            linalg::mul_tn(&self.a, &self.t, &mut self.x2, n, n, n);
            let change = linalg::max_abs(&self.x2);
            for (h, d) in self.h.iter_mut().zip(&self.x2) {
                *h += d;
            }
            // A = A X1.
            linalg::mul(&self.a, &self.x1, &mut self.t, n, n, n);
            std::mem::swap(&mut self.a, &mut self.t);
            linalg::symmetrize(&mut self.g, n);
            linalg::symmetrize(&mut self.h, n);
            let size = linalg::max_abs(&self.h);
            if !(size.is_finite() && change.is_finite()) {
                return Err(ControlError::Numerical(NO_STABILISING_SOLUTION));
            }
            if change <= CONVERGED * size.max(f64::MIN_POSITIVE) {
                converged = true;
                break;
            }
        }
        if !converged {
            return Err(ControlError::Numerical(NO_STABILISING_SOLUTION));
        }
        self.check_solution()?;
        Ok(&self.h)
    }

    /// The residual and the closed loop's stability at the solution in `h`.
    fn check_solution(&mut self) -> Result<(), ControlError> {
        let n = self.n;
        // Z = (I + G X)⁻¹ A, the closed loop.
        linalg::mul(&self.g0, &self.h, &mut self.w, n, n, n);
        for i in 0..n {
            self.w[i * n + i] += 1.0;
        }
        if !linalg::lu_factor(&mut self.w, &mut self.piv, n) {
            return Err(ControlError::Numerical(NO_STABILISING_SOLUTION));
        }
        self.x1.copy_from_slice(&self.a0);
        linalg::lu_solve(&self.w, &self.piv, &mut self.x1, n, n);
        // Residual Aᵀ X Z + Q − X.
        linalg::mul(&self.h, &self.x1, &mut self.t, n, n, n);
        linalg::mul_tn(&self.a0, &self.t, &mut self.x2, n, n, n);
        for ((r, q), x) in self.x2.iter_mut().zip(&self.q0).zip(&self.h) {
            *r += q - x;
        }
        self.residual = linalg::max_abs(&self.x2) / linalg::max_abs(&self.h).max(1.0);
        if !(self.residual <= MAX_RESIDUAL) {
            return Err(ControlError::Numerical(NO_STABILISING_SOLUTION));
        }
        // Stability of Z: its repeated squares must vanish.
        let scale = linalg::max_abs(&self.x1).max(1.0);
        for _ in 0..MAX_SQUARINGS {
            let size = linalg::max_abs(&self.x1);
            if size <= 1e-12 * scale {
                return Ok(());
            }
            if !(size <= 1e12 * scale) {
                break;
            }
            linalg::mul(&self.x1, &self.x1, &mut self.t, n, n, n);
            std::mem::swap(&mut self.x1, &mut self.t);
        }
        Err(ControlError::Numerical(NO_STABILISING_SOLUTION))
    }

    /// The last solution (row-major), valid after a successful [`Dare::solve`].
    pub fn solution(&self) -> &[f64] {
        &self.h
    }

    /// Doublings the last solve took.
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// The last solution's residual, relative to its largest entry (at least 1).
    pub fn residual(&self) -> f64 {
        self.residual
    }
}

/// The stabilising solution X of `Aᵀ X A − X − Aᵀ X B (R + Bᵀ X B)⁻¹ Bᵀ X A + Q = 0` (the
/// arguments of `scipy.linalg.solve_discrete_are(a, b, q, r)`): A `n × n`, B `n × m`, Q `n × n`
/// symmetric positive semi-definite, R `m × m` symmetric positive definite.
pub fn solve_dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, ControlError> {
    let n = a.nrows();
    let m = b.ncols();
    let shape_error = |reason| ControlError::InvalidParameter { name: "Riccati", value: n as f64, reason };
    if a.ncols() != n || b.nrows() != n || q.shape() != (n, n) || r.shape() != (m, m) {
        return Err(shape_error("A must be n x n, B n x m, Q n x n and R m x m"));
    }
    let r_inv = r
        .clone()
        .try_inverse()
        .ok_or(ControlError::Numerical("Riccati: R is singular (it must be positive definite)"))?;
    let g = b * r_inv * b.transpose();
    let mut dare = Dare::new(n);
    {
        let (pa, pg, pq) = dare.problem_mut();
        // Row-major copies (nalgebra stores columns).
        for i in 0..n {
            for j in 0..n {
                pa[i * n + j] = a[(i, j)];
                pg[i * n + j] = g[(i, j)];
                pq[i * n + j] = q[(i, j)];
            }
        }
    }
    let x = dare.solve()?;
    Ok(DMatrix::from_row_slice(n, n, x))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scalar_equation_has_the_closed_form_root() {
        // x = a² x r/(r + b² x) + q, i.e. b² x² + (r - a² r - q b²) x - q r = 0: positive root.
        let (a, b, q, r) = (1.2f64, 0.5f64, 2.0f64, 3.0f64);
        let (qa, qb, qc) = (b * b, r - a * a * r - q * b * b, -q * r);
        let expected = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
        let x = solve_dare(
            &DMatrix::from_element(1, 1, a),
            &DMatrix::from_element(1, 1, b),
            &DMatrix::from_element(1, 1, q),
            &DMatrix::from_element(1, 1, r),
        )
        .unwrap();
        assert!((x[(0, 0)] - expected).abs() < 1e-12 * expected, "{} vs {expected}", x[(0, 0)]);
    }

    #[test]
    fn an_unstable_mode_the_input_cannot_reach_is_refused() {
        // A = diag(1.5, 0.5), B reaches only the stable mode: no stabilising solution.
        let a = DMatrix::from_row_slice(2, 2, &[1.5, 0.0, 0.0, 0.5]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::identity(1, 1);
        assert!(matches!(solve_dare(&a, &b, &q, &r), Err(ControlError::Numerical(_))));
    }

    #[test]
    fn a_mode_on_the_unit_circle_that_q_does_not_weigh_is_refused() {
        // An integrator with Q = 0 on it: the recursion stays at the boundary.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.5]);
        let b = DMatrix::from_row_slice(2, 1, &[1.0, 1.0]);
        let q = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 1.0]);
        let r = DMatrix::identity(1, 1);
        assert!(solve_dare(&a, &b, &q, &r).is_err());
    }

    #[test]
    fn bad_shapes_and_values_are_refused_with_a_reason() {
        let a = DMatrix::identity(2, 2);
        let b = DMatrix::from_row_slice(2, 1, &[1.0, 0.0]);
        let r = DMatrix::identity(1, 1);
        assert!(matches!(solve_dare(&a, &b, &DMatrix::identity(3, 3), &r), Err(ControlError::InvalidParameter { .. })));
        let q = DMatrix::from_row_slice(2, 2, &[f64::NAN, 0.0, 0.0, 1.0]);
        assert!(matches!(solve_dare(&a, &b, &q, &r), Err(ControlError::NonFinite { .. })));
    }
}
