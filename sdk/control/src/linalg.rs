//! Small dense linear algebra on row-major `n × n` (or `r × c`) slices, without allocating: the
//! working parts of the Riccati solver and of the Kalman filter's dense reference, which run on
//! buffers sized once.

/// `out = a · b` with `a` of `r × k` and `b` of `k × c`.
pub(crate) fn mul(a: &[f64], b: &[f64], out: &mut [f64], r: usize, k: usize, c: usize) {
    for i in 0..r {
        let row = &mut out[i * c..(i + 1) * c];
        row.fill(0.0);
        for (p, &aip) in a[i * k..(i + 1) * k].iter().enumerate() {
            if aip != 0.0 {
                for (o, &bpj) in row.iter_mut().zip(&b[p * c..(p + 1) * c]) {
                    *o += aip * bpj;
                }
            }
        }
    }
}

/// `out = aᵀ · b` with `a` of `k × r` and `b` of `k × c`.
pub(crate) fn mul_tn(a: &[f64], b: &[f64], out: &mut [f64], k: usize, r: usize, c: usize) {
    out[..r * c].fill(0.0);
    for p in 0..k {
        for i in 0..r {
            let api = a[p * r + i];
            if api != 0.0 {
                for (o, &bpj) in out[i * c..(i + 1) * c].iter_mut().zip(&b[p * c..(p + 1) * c]) {
                    *o += api * bpj;
                }
            }
        }
    }
}

/// `out = a · bᵀ` with `a` of `r × k` and `b` of `c × k`.
pub(crate) fn mul_nt(a: &[f64], b: &[f64], out: &mut [f64], r: usize, k: usize, c: usize) {
    for i in 0..r {
        let ai = &a[i * k..(i + 1) * k];
        for j in 0..c {
            out[i * c + j] = ai.iter().zip(&b[j * k..(j + 1) * k]).map(|(x, y)| x * y).sum();
        }
    }
}

/// LU factorisation with partial pivoting of the `n × n` matrix `w`, in place; `piv[i]` is the
/// row swapped into row i. `false` when a pivot is zero (singular to working precision).
pub(crate) fn lu_factor(w: &mut [f64], piv: &mut [usize], n: usize) -> bool {
    for col in 0..n {
        let (mut best, mut best_abs) = (col, w[col * n + col].abs());
        for row in col + 1..n {
            let v = w[row * n + col].abs();
            if v > best_abs {
                (best, best_abs) = (row, v);
            }
        }
        piv[col] = best;
        if !(best_abs > 0.0) {
            return false;
        }
        if best != col {
            for j in 0..n {
                w.swap(col * n + j, best * n + j);
            }
        }
        let pivot = w[col * n + col];
        for row in col + 1..n {
            let f = w[row * n + col] / pivot;
            w[row * n + col] = f;
            if f != 0.0 {
                for j in col + 1..n {
                    w[row * n + j] -= f * w[col * n + j];
                }
            }
        }
    }
    true
}

/// Solve `W X = B` in place (`B` of `n × m`, overwritten by X) with the factors of [`lu_factor`].
pub(crate) fn lu_solve(w: &[f64], piv: &[usize], b: &mut [f64], n: usize, m: usize) {
    for col in 0..n {
        if piv[col] != col {
            for j in 0..m {
                b.swap(col * m + j, piv[col] * m + j);
            }
        }
    }
    // Forward: L has a unit diagonal.
    for i in 0..n {
        for p in 0..i {
            let f = w[i * n + p];
            if f != 0.0 {
                for j in 0..m {
                    b[i * m + j] -= f * b[p * m + j];
                }
            }
        }
    }
    for i in (0..n).rev() {
        for p in i + 1..n {
            let f = w[i * n + p];
            if f != 0.0 {
                for j in 0..m {
                    b[i * m + j] -= f * b[p * m + j];
                }
            }
        }
        let d = w[i * n + i];
        for j in 0..m {
            b[i * m + j] /= d;
        }
    }
}

/// `a = (a + aᵀ)/2` for a square `n × n` matrix.
pub(crate) fn symmetrize(a: &mut [f64], n: usize) {
    for i in 0..n {
        for j in i + 1..n {
            let v = 0.5 * (a[i * n + j] + a[j * n + i]);
            a[i * n + j] = v;
            a[j * n + i] = v;
        }
    }
}

/// The largest absolute entry; NaN when any entry is NaN.
pub(crate) fn max_abs(a: &[f64]) -> f64 {
    a.iter().fold(0.0, |m: f64, &x| if x.is_nan() || m.is_nan() { f64::NAN } else { m.max(x.abs()) })
}

/// Whether the symmetric `n × n` matrix `a` is positive semi-definite to within rounding: a
/// Cholesky factorisation in `scratch` (`n × n`) in which a pivot may vanish (≤ `tol` times the
/// largest diagonal entry) only where the rest of its column vanishes with it, and no pivot is
/// below −`tol` times the largest diagonal entry. Exact zero variances are legitimate in a
/// Kalman filter: a state the noise never reaches (e.g. the top of a companion block whose A
/// has a lower order than B) is known exactly.
pub(crate) fn is_positive_semidefinite(a: &[f64], scratch: &mut [f64], n: usize, tol: f64) -> bool {
    let scale = (0..n).map(|i| a[i * n + i]).fold(0.0, f64::max);
    if !scale.is_finite() {
        return false;
    }
    let (zero, off_zero) = (tol * scale, tol.sqrt() * scale);
    let l = &mut scratch[..n * n];
    for j in 0..n {
        let (done, rest) = l.split_at_mut(j * n + j);
        let lj = &done[j * n..j * n + j];
        let d = a[j * n + j] - dot(lj, lj);
        // Written so that NaN fails every test.
        if !(d >= -zero) {
            return false;
        }
        let pivot = if d > zero { d.sqrt() } else { 0.0 };
        rest[0] = pivot;
        let inv = if pivot > 0.0 { 1.0 / pivot } else { 0.0 };
        for i in j + 1..n {
            let li = &rest[(i - j) * n - j..(i - j) * n - j + j];
            let c = a[i * n + j] - dot(li, lj);
            if pivot == 0.0 && !(c.abs() <= off_zero) {
                return false;
            }
            rest[(i - j) * n] = c * inv;
        }
    }
    true
}

fn dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}

/// The `n × n` identity, written into `a`.
pub(crate) fn set_identity(a: &mut [f64], n: usize) {
    a[..n * n].fill(0.0);
    for i in 0..n {
        a[i * n + i] = 1.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_and_the_lu_solve_agree_with_hand_computed_values() {
        let a = [1.0, 2.0, 3.0, 4.0]; // [[1, 2], [3, 4]]
        let b = [0.5, -1.0, 2.0, 1.0];
        let mut out = [0.0; 4];
        mul(&a, &b, &mut out, 2, 2, 2);
        assert_eq!(out, [4.5, 1.0, 9.5, 1.0]);
        mul_tn(&a, &b, &mut out, 2, 2, 2);
        assert_eq!(out, [6.5, 2.0, 9.0, 2.0]);
        mul_nt(&a, &b, &mut out, 2, 2, 2);
        assert_eq!(out, [-1.5, 4.0, -2.5, 10.0]);
        // A zero leading pivot forces a row swap.
        let mut w = [0.0, 2.0, 1.0, 1.0];
        let mut piv = [0; 2];
        assert!(lu_factor(&mut w, &mut piv, 2));
        let mut x = [2.0, 3.0]; // [[0, 2], [1, 1]] x = [2, 3] -> x = [2, 1]
        lu_solve(&w, &piv, &mut x, 2, 1);
        assert!((x[0] - 2.0).abs() < 1e-15 && (x[1] - 1.0).abs() < 1e-15, "{x:?}");
        let mut singular = [1.0, 2.0, 2.0, 4.0];
        assert!(!lu_factor(&mut singular, &mut piv, 2));
    }

    #[test]
    fn semi_definiteness_is_decided_by_the_cholesky_pivots() {
        let mut scratch = [0.0; 9];
        let psd = |a: &[f64], n| is_positive_semidefinite(a, &mut [0.0; 9], n, 1e-12);
        assert!(psd(&[2.0, 1.0, 1.0, 2.0], 2));
        assert!(!psd(&[1.0, 2.0, 2.0, 1.0], 2), "eigenvalues 3 and -1");
        assert!(psd(&[1.0, 0.0, 0.0, 0.0], 2), "a zero variance with a zero covariance");
        assert!(!psd(&[0.0, 0.5, 0.5, 1.0], 2), "a zero variance with a non-zero covariance");
        assert!(!psd(&[f64::NAN, 0.0, 0.0, 1.0], 2));
        // Rank 2 of 3: [1, 1, 0] and [0, 1, 1] outer products; and it minus a little of e2.
        let rank2 = [1.0, 1.0, 0.0, 1.0, 2.0, 1.0, 0.0, 1.0, 1.0];
        assert!(is_positive_semidefinite(&rank2, &mut scratch, 3, 1e-12));
        let mut indefinite = rank2;
        indefinite[4] -= 1e-6;
        assert!(!is_positive_semidefinite(&indefinite, &mut scratch, 3, 1e-12));
    }
}
