//! The time-varying filter's covariance kept as its UD factors, P = U D Uᵀ: U unit upper
//! triangular, D diagonal and never negative (Thornton 1976, Bierman 1977).
//!
//! The plain measurement update P = M − L H M subtracts nearly equal matrices. On the adaptive
//! loop of Fig. 4.18, where the estimated model moves fast and P's condition number reaches
//! ~1e11, its rounding left P indefinite and faulted the filter (docs/thesis-notes.md). The
//! factors never form that difference:
//!
//! - **time update** (Thornton's modified weighted Gram–Schmidt): M = Φ P Φᵀ + Ξ R1 Ξᵀ is
//!   W D̃ Wᵀ with W = [Φ U | Ξ] and D̃ = diag(D, R1). Orthogonalising W's rows from the last up,
//!   in the inner product weighted by D̃, gives M's factors; each new d is a weighted sum of
//!   squares, so it cannot come out negative.
//! - **measurement update**: with H = e_{N−1} and U unit upper triangular, H U = e_{N−1}ᵀ, so
//!   H M Hᵀ = d_{N−1}, L = U e_{N−1} d_{N−1}/s with s = d_{N−1} + R2, and
//!   P = U (D − d_{N−1}² e_{N−1} e_{N−1}ᵀ/s) Uᵀ: only d_{N−1} changes, to d_{N−1} R2/s. This is
//!   Bierman's update for this H, where it reduces to one line.
//!
//! Both are allocation-free; a step is O(N³) against the plain form's O(N²), about a
//! microsecond for the orders the ACTs use.

use super::model::MkfpModel;

/// How negative, relative to the largest variance, a pivot of the covariance's Cholesky
/// factorisation may be and still count as a zero variance: far above the rounding of ~1e-15
/// per step, far below any real loss of definiteness.
pub(crate) const PSD_TOLERANCE: f64 = 1e-9;

/// The factors of an N × N covariance: `u` row-major with its unit diagonal and zeros below it,
/// `d` the diagonal of D.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Ud {
    n: usize,
    u: Vec<f64>,
    d: Vec<f64>,
}

impl Ud {
    /// The factors of p0 I.
    pub fn scaled_identity(n: usize, p0: f64) -> Ud {
        let mut ud = Ud { n, u: vec![0.0; n * n], d: vec![0.0; n] };
        ud.set_scaled_identity(p0);
        ud
    }

    pub fn set_scaled_identity(&mut self, p0: f64) {
        let n = self.n;
        self.u.fill(0.0);
        for i in 0..n {
            self.u[i * n + i] = 1.0;
        }
        self.d.fill(p0);
    }

    /// Whether every factor is finite and D is not negative: the factors of a covariance.
    pub fn is_covariance(&self) -> bool {
        self.d.iter().all(|&d| d >= 0.0 && d.is_finite()) && self.u.iter().all(|u| u.is_finite())
    }

    /// Factor the symmetric `p` (row-major N × N). A pivot within the tolerance of the
    /// positive-semi-definiteness test ([`PSD_TOLERANCE`] of the largest variance) is a zero
    /// variance, as there; false when `p` is not positive semi-definite or not finite, and then
    /// the factors are left half-made (factor into a spare).
    pub fn factor(&mut self, p: &[f64]) -> bool {
        let n = self.n;
        let scale = (0..n).map(|i| p[i * n + i]).fold(0.0, f64::max);
        if !scale.is_finite() || p.iter().any(|v| !v.is_finite()) {
            return false;
        }
        let (zero, off_zero) = (PSD_TOLERANCE * scale, PSD_TOLERANCE.sqrt() * scale);
        let f = self;
        f.u.fill(0.0);
        // Column j of U from the columns to its right: p_ij = Σ_{k≥j} u_ik d_k u_jk.
        for j in (0..n).rev() {
            let mut dj = p[j * n + j];
            for k in j + 1..n {
                dj -= f.u[j * n + k] * f.u[j * n + k] * f.d[k];
            }
            // Written so that NaN fails.
            if !(dj >= -zero) {
                return false;
            }
            let dj = if dj > zero { dj } else { 0.0 };
            f.d[j] = dj;
            f.u[j * n + j] = 1.0;
            for i in 0..j {
                let mut c = p[i * n + j];
                for k in j + 1..n {
                    c -= f.u[i * n + k] * f.u[j * n + k] * f.d[k];
                }
                if dj == 0.0 && !(c.abs() <= off_zero) {
                    return false;
                }
                f.u[i * n + j] = if dj > 0.0 { c / dj } else { 0.0 };
            }
        }
        true
    }

    /// P = U D Uᵀ into `p` (row-major N × N), exactly symmetric.
    pub fn covariance(&self, p: &mut [f64]) {
        let n = self.n;
        for i in 0..n {
            for j in i..n {
                // u_ik = 0 for k < i and u_jk = 0 for k < j ≥ i: the terms from k = j.
                let mut s = 0.0;
                for k in j..n {
                    s += self.u[i * n + k] * self.d[k] * self.u[j * n + k];
                }
                p[i * n + j] = s;
                p[j * n + i] = s;
            }
        }
    }

    /// The time update into `next`: the factors of Φ U D Uᵀ Φᵀ + r1 e0 e0ᵀ (Ξ = e0, eq. 4.2.8).
    /// `w` holds N (N + 1) numbers.
    pub fn time_update(&self, model: &MkfpModel, r1: f64, next: &mut Ud, w: &mut [f64], scratch: Scratch<'_>) {
        let n = self.n;
        let m = n + 1;
        let Scratch { col, phi_col } = scratch;
        // W = [Φ U | e0], a row per state.
        for j in 0..n {
            for (i, c) in col.iter_mut().enumerate() {
                *c = self.u[i * n + j];
            }
            model.phi_mul(col, phi_col);
            for (i, &v) in phi_col.iter().enumerate() {
                w[i * m + j] = v;
            }
        }
        for i in 0..n {
            w[i * m + n] = if i == 0 { 1.0 } else { 0.0 };
        }
        let weight = |k: usize| if k < n { self.d[k] } else { r1 };
        for j in (0..n).rev() {
            let (above, rest) = w.split_at_mut(j * m);
            let wj = &rest[..m];
            let dj: f64 = wj.iter().enumerate().map(|(k, &v)| weight(k) * v * v).sum();
            next.d[j] = dj;
            next.u[j * n + j] = 1.0;
            for i in j + 1..n {
                next.u[i * n + j] = 0.0;
            }
            for i in 0..j {
                let wi = &mut above[i * m..(i + 1) * m];
                let uij = if dj != 0.0 {
                    wi.iter().zip(wj).enumerate().map(|(k, (&a, &b))| weight(k) * a * b).sum::<f64>() / dj
                } else {
                    0.0
                };
                next.u[i * n + j] = uij;
                for (a, &b) in wi.iter_mut().zip(wj) {
                    *a -= uij * b;
                }
            }
        }
    }

    /// The measurement update for y = x_{N−1} + η2 of variance `r2`: the gain L into `gain`;
    /// returns s = H M Hᵀ + r2 (the innovation's variance). A caller keeps the result only when
    /// s is positive and the factors remain a covariance.
    pub fn measure_last(&mut self, r2: f64, gain: &mut [f64]) -> f64 {
        let n = self.n;
        let last = n - 1;
        let dl = self.d[last];
        let s = dl + r2;
        for (i, g) in gain.iter_mut().enumerate() {
            *g = self.u[i * n + last] * dl / s;
        }
        self.d[last] = dl * r2 / s;
        s
    }

    /// U and D in one N × N matrix: D on the diagonal, U's strict upper triangle above it, zeros
    /// below (the saved form).
    pub fn packed(&self, out: &mut [f64]) {
        out.copy_from_slice(&self.u);
        for i in 0..self.n {
            out[i * self.n + i] = self.d[i];
        }
    }

    /// The factors from [`Ud::packed`]'s form; false, unchanged, when they are no covariance's
    /// (a negative or non-finite d, a non-finite or non-zero entry below the diagonal).
    pub fn set_packed(&mut self, packed: &[f64]) -> bool {
        let n = self.n;
        let below_zero = (0..n).all(|i| (0..i).all(|j| packed[i * n + j] == 0.0));
        let finite = packed.iter().all(|v| v.is_finite());
        let d_ok = (0..n).all(|i| packed[i * n + i] >= 0.0);
        if !(below_zero && finite && d_ok) {
            return false;
        }
        self.u.copy_from_slice(packed);
        for i in 0..n {
            self.d[i] = packed[i * n + i];
            self.u[i * n + i] = 1.0;
        }
        true
    }
}

/// The time update's vectors of N numbers.
pub(crate) struct Scratch<'a> {
    pub col: &'a mut [f64],
    pub phi_col: &'a mut [f64],
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 × 4 covariance of rank 3: B Bᵀ with B's rows for the states (the third a zero
    /// variance, as a state the noise never reaches).
    fn rank_three() -> Vec<f64> {
        let b = [[1.0, 0.5, -0.2], [0.3, 2.0, 0.1], [0.0, 0.0, 0.0], [-0.4, 0.2, 0.7]];
        let mut p = vec![0.0; 16];
        for i in 0..4 {
            for j in 0..4 {
                p[i * 4 + j] = (0..3).map(|k| b[i][k] * b[j][k]).sum();
            }
        }
        p
    }

    #[test]
    fn a_covariance_is_its_factors_product_and_an_indefinite_matrix_has_none() {
        let p = rank_three();
        let mut ud = Ud::scaled_identity(4, 1.0);
        assert!(ud.factor(&p));
        assert!(ud.is_covariance());
        let mut back = vec![0.0; 16];
        ud.covariance(&mut back);
        for (a, b) in back.iter().zip(&p) {
            assert!((a - b).abs() < 1e-14, "{back:?} against {p:?}");
        }
        // U is unit upper triangular, and the zero variance's pivot is exactly zero.
        let mut packed = vec![0.0; 16];
        ud.packed(&mut packed);
        assert_eq!(packed[2 * 4 + 2], 0.0);
        assert!((0..4).all(|i| (0..i).all(|j| packed[i * 4 + j] == 0.0)));
        // Saved and restored: the same factors, bit for bit.
        let mut restored = Ud::scaled_identity(4, 3.0);
        assert!(restored.set_packed(&packed));
        assert_eq!(restored, ud);
        // diag(1, −1) is no covariance; nor a NaN; nor packed factors with a negative d.
        assert!(!Ud::scaled_identity(2, 1.0).factor(&[1.0, 0.0, 0.0, -1.0]));
        assert!(!Ud::scaled_identity(2, 1.0).factor(&[1.0, f64::NAN, f64::NAN, 1.0]));
        packed[0] = -1e-3;
        assert!(!restored.set_packed(&packed));
        assert_eq!(restored, ud, "a refused restore changes nothing");
    }

    #[test]
    fn the_measurement_update_is_the_plain_one_for_the_last_state() {
        // P = M − M e eᵀ M/s with e the last state, against the factors' one-line update.
        let m = rank_three();
        let r2 = 0.3;
        let mut ud = Ud::scaled_identity(4, 1.0);
        assert!(ud.factor(&m));
        let mut gain = [0.0; 4];
        let s = ud.measure_last(r2, &mut gain);
        assert!((s - (m[15] + r2)).abs() < 1e-14);
        let mut p = vec![0.0; 16];
        ud.covariance(&mut p);
        for i in 0..4 {
            assert!((gain[i] - m[i * 4 + 3] / s).abs() < 1e-14, "L{i}");
            for j in 0..4 {
                let plain = m[i * 4 + j] - m[i * 4 + 3] * m[j * 4 + 3] / s;
                assert!((p[i * 4 + j] - plain).abs() < 1e-14, "P[{i}][{j}] {} against {plain}", p[i * 4 + j]);
            }
        }
    }
}
